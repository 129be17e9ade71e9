"""The verdicts of a reproduction from its reproduce.json data: the claims on the base
condition's runs (``reproduce.claims``: one rule for all), the same claims in every
condition of the conditions study, and in the other formulation."""

from __future__ import annotations

from redres.experiments.reproduce.claims import REPRODUCED, ConditionData, evaluate_claims
from redres.experiments.reproduce.settings import (
    FIG4_READINGS,
    PAPER_START,
    STUDY_BASE,
    condition_name,
)

__all__ = ["fig4_finals", "judge", "study_runs"]


def study_runs(d: dict, name: str) -> list:
    """A condition's runs in the conditions study: the base's are its own runs at the
    conditions' duration where they ran (``STUDY_BASE``)."""
    if name == "base" and d["runs"].get(STUDY_BASE):
        return d["runs"][STUDY_BASE]
    return d["runs"][name]


def _formulation(d: dict, name: str) -> str:
    # A reproduce.json written before the force formulation's condition has none.
    return d.get("formulations", {}).get(name, "velocity")


def judge(data: dict) -> dict:
    """The claims (from the base condition) and the conditions study, from ``data``."""
    d = data["data"]
    base = ConditionData(
        d["runs"]["base"], d["climbs"].get("base", []), d["bounds"]["base"], _formulation(d, "base")
    )
    return {
        "claims": [c.to_json() for c in evaluate_claims(base)],
        "claims_other_formulation": [c.to_json() for c in _other_formulation(d)],
        "conditions": {
            "parameters": _parameters(d["conditions"]),
            "runs": sum(
                1 for runs in d["runs"].values() for s in runs for r in s.values() if r is not None
            ),
            "claims": _conditions_study(d, data["settings"]["condition_starts"]),
        },
    }


def _conditions_study(d: dict, k: int) -> dict:
    """Per claim, its verdict and effect in each condition. Like is compared with like:
    every condition, the base included, on the same first ``k`` starts."""
    verdicts: dict[str, dict] = {}
    for name in d["conditions"]:
        runs = study_runs(d, name)[:k]
        climbs = d["climbs"].get(name, [])[:k]
        data = ConditionData(runs, climbs, d["bounds"][name], _formulation(d, name))
        for c in evaluate_claims(data):
            verdicts.setdefault(c.key, {})[name] = (c.verdict, c.effect)
    study = {}
    for key, by_condition in verdicts.items():
        reproduced = [n for n, (v, _) in by_condition.items() if v == REPRODUCED]
        study[key] = {
            "reproduced": len(reproduced),
            "of": len(by_condition),
            "where": reproduced,
            "verdicts": {n: v for n, (v, _) in by_condition.items()},
            "effects": {n: _effect_record(e) for n, (_, e) in by_condition.items()},
        }
    return study


def _effect_record(e) -> dict | None:
    if e is None:
        return None
    return {
        "mean": e.mean,
        "ci95": e.ci95,
        "n": e.n,
        "agree": e.agree,
        "relative": {"mean": e.relative.mean, "ci95": e.relative.ci95},
    }


def _parameters(conditions: dict) -> dict[str, list]:
    """Each configuration key the study changes, and its values."""
    parameters: dict[str, list] = {}
    for params in conditions.values():
        for k, v in params.items():
            parameters.setdefault(k, []).append(v)
    return parameters


def _other_formulation(d: dict) -> list:
    """The claims in the force formulation beside a velocity base: the tracing claims on
    the force condition's runs, the static claims (no eta3 in them) on the base climbs."""
    force = [n for n, p in d["conditions"].items() if p == {"controller.formulation": "force"}]
    if not force or _formulation(d, "base") != "velocity":
        return []
    name = force[0]
    climbs = d["climbs"].get("base", [])
    return evaluate_claims(ConditionData(d["runs"][name], climbs, d["bounds"][name], "force"))


def _finals(data: dict, condition: str) -> dict[str, list]:
    """Per reading of Fig. 4, per start whose every reading ran, the final eta0."""
    out = {k: [] for k in FIG4_READINGS}
    for climbs in data["data"]["climbs"].get(condition, []):
        if not all(climbs.get(k) for k in FIG4_READINGS):
            continue
        for k in FIG4_READINGS:
            out[k].append(climbs[k]["final"]["eta0"])
    return out


def fig4_finals(data: dict) -> dict[str, dict[str, list]]:
    """Per condition that climbed every reading of Fig. 4 (the base, the paper's start
    posture), ``_finals``; empty when none did."""
    climbed = data["data"]["climbs"]
    conditions = [n for n in ("base", condition_name(PAPER_START)) if n in climbed]
    finals = {n: _finals(data, n) for n in conditions}
    return {n: f for n, f in finals.items() if f["eta0_analytic"]}
