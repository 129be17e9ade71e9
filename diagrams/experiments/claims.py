"""The paper's claims, one function each, judged on what ``redres reproduce`` measured.

A verdict is one of ``holds``, ``does not hold`` or ``not comparable``. Each claim
function takes the collected ``Results`` and returns its ``Claim`` (or None when its
experiment did not run), with the paper's number, ours, and the reason. No parameter is
tuned to reach a number of the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from redres.diagrams.summary import RunSummary

__all__ = ["CLAIMS", "PAPER", "Claim", "Results", "evaluate_claims"]

HOLDS = "holds"
FAILS = "does not hold"
NOT_COMPARABLE = "not comparable"

#: The paper's numbers (method.md, "what it reports").
PAPER = {
    "fig2_eta0_initial": 0.023,
    "fig2_eta0_maximised": 0.062,
    "fig4_eta0_analytic": 0.0886037,
    "fig4_eta0_numeric": 0.0558164,
    "fig5_alpha_x": (0.3225, 0.2762),  # (maximised directly, at the eta0 optimum)
    "fig5_alpha_z": (0.5181, 0.4736),
    "fig5_beta_z": (1.8684, 1.7033),
    "fig8_w_beta_over_w_alpha": 0.15,
}

#: A difference smaller than this, relative, is reported as no difference.
RELATIVE_RESOLUTION = 1e-3

_SAME_SCALE = "Values on our model's scale; the comparison is between our two optima."


@dataclass
class Claim:
    key: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str
    reason: str


@dataclass
class Results:
    """What the claims are judged on.

    Attributes:
      compare: ``{"0": RunSummary, "1": ..., "2": ...}`` (None for a failed run).
      optimize: ``{"eta0_analytic": <optimize.json>, ...}``.
      starts: the data of starts.json, or None.
    """

    compare: dict[str, RunSummary | None]
    optimize: dict[str, dict]
    starts: dict | None = None


def _rel(a: float, b: float) -> float:
    return (a - b) / max(abs(b), 1e-300)


def _larger(a: float, b: float) -> str:
    return HOLDS if _rel(a, b) > RELATIVE_RESOLUTION else FAILS


# ---------------------------------------------------------------- static climbs
def claim_fig2_eta0_rises(r: Results) -> Claim | None:
    e_a = r.optimize.get("eta0_analytic")
    if not e_a:
        return None
    i, f = e_a["initial"]["eta0"], e_a["final"]["eta0"]
    return Claim(
        "fig2_eta0_rises",
        "Fig. 2",
        "Maximising eta0 alone raises it well above the start (0.023 -> 0.062).",
        f"{PAPER['fig2_eta0_initial']} -> {PAPER['fig2_eta0_maximised']} "
        f"(x{PAPER['fig2_eta0_maximised'] / PAPER['fig2_eta0_initial']:.2f})",
        f"{i:.4f} -> {f:.4f} (x{f / i:.3f})",
        _larger(f, i),
        "Absolute values are not comparable: our arm model (primitive links, torso "
        "down) and start posture differ from the paper's PR2 simulation, so eta0 is on "
        "another scale. Only the rise is compared. Here the tool is held fixed while "
        f"eta0 is climbed (as in Fig. 4); the climb ends {100 * _rel(f, i):.1f} % above "
        "the start.",
    )


def claim_fig4_analytic_beats_numeric(r: Results) -> Claim | None:
    e_a, e_n = r.optimize.get("eta0_analytic"), r.optimize.get("eta0_numeric")
    if not (e_a and e_n):
        return None
    a, n_ = e_a["final"]["eta0"], e_n["final"]["eta0"]
    return Claim(
        "fig4_analytic_beats_numeric",
        "Fig. 4",
        "With the tool held, the analytic gradient reaches a larger eta0 than forward "
        "differences with a fixed step of 0.01 rad.",
        f"{PAPER['fig4_eta0_analytic']} vs {PAPER['fig4_eta0_numeric']}",
        f"{a:.6f} vs {n_:.6f} ({100 * _rel(a, n_):+.3f} %)",
        _larger(a, n_),
        "Both climbs use the same QP steps with backtracking and stop when no step "
        "along their gradient improves eta0. The forward-difference error (O(0.01) "
        "rad) does not stop the numeric climb early here: both end at the same "
        "optimum. We think the paper's gap comes from details of its numerical "
        "scheme that it does not give (how steps were taken and when the climb "
        "stopped), not from the gradient as such.",
    )


def _fig5(name: str) -> Callable[[Results], Claim | None]:
    def claim(r: Results) -> Claim | None:
        direct, e_a = r.optimize.get(f"{name}_analytic"), r.optimize.get("eta0_analytic")
        if not (direct and e_a):
            return None
        d, at_eta0 = direct["final"][name], e_a["final"][name]
        pd, pe = PAPER[f"fig5_{name}"]
        return Claim(
            f"fig5_{name}",
            "Fig. 5",
            f"Maximising {name} directly (tool held) gives a larger {name} than the "
            "eta0 optimum does.",
            f"{pd} vs {pe} ({100 * _rel(pd, pe):+.1f} %)",
            f"{d:.4f} vs {at_eta0:.4f} ({100 * _rel(d, at_eta0):+.2f} %)",
            _larger(d, at_eta0),
            _SAME_SCALE,
        )

    claim.__name__ = f"claim_fig5_{name}"
    return claim


# ---------------------------------------------------------------- the tracing task
def claim_fig7_bounds_hold(r: Results) -> Claim | None:
    runs = {k: s for k, s in r.compare.items() if s is not None}
    if not runs:
        return None
    ok = [s.eta0.min >= s.eta0.bound and s.eta2.min >= s.eta2.bound for s in runs.values()]
    mins = ", ".join(
        f"m{k}: eta0 {s.eta0.min:.4f}, eta2 {s.eta2.min:.4f}" for k, s in sorted(runs.items())
    )
    s0 = next(iter(runs.values()))
    b0, b2 = s0.eta0.bound, s0.eta2.bound
    reason = f"Bounds b0 = {b0:g}, b2 = {b2:.4f} (cos 30 deg)."
    if r.starts:
        starts_runs = [
            st["methods"][k]
            for st in r.starts["starts"]
            for k in ("0", "1", "2")
            if st["methods"][k]
        ]
        inside = [x for x in starts_runs if x["eta0_initial"] >= b0]
        held = sum(1 for x in inside if x["eta0_min"] >= b0 and x["eta2_min"] >= b2)
        under0 = max([b0 - x["eta0_min"] for x in inside] + [0.0])
        under2 = max([b2 - x["eta2_min"] for x in inside] + [0.0])
        reason += (
            f" Over the random starts, in the {len(inside)} runs that started outside the "
            f"singular region ({len(starts_runs) - len(inside)} started inside it, eta0 < b0): "
            f"{held} never went below either bound; the largest undershoots were "
            f"{under0:.1e} for eta0 and {under2:.1e} for eta2 -- the rows are soft "
            "(slack-relaxed), so where the eta3 term presses a measure against its bound "
            "it settles that little below it."
        )
    return Claim(
        "fig7_bounds_hold",
        "Fig. 7",
        "The eta0 and eta2 bounds hold for all three methods.",
        "all three methods within the bounds",
        mins,
        HOLDS if ok and all(ok) else FAILS,
        reason,
    )


def claim_fig7_tracking(r: Results) -> Claim | None:
    if not r.compare:
        return None
    s0, s1, s2 = (r.compare.get(k) for k in ("0", "1", "2"))
    if not (s0 and s1 and s2):
        return Claim(
            "fig7_tracking",
            "Fig. 7",
            "Methods 1 and 2 track better than method 0.",
            "",
            "a run failed",
            NOT_COMPARABLE,
            "not all three runs completed",
        )
    e = {k: s.tracking_error_m.rms for k, s in (("0", s0), ("1", s1), ("2", s2))}
    ours = (
        f"rms |eta1|: m0 {1e3 * e['0']:.4f}, m1 {1e3 * e['1']:.4f}, m2 {1e3 * e['2']:.4f} mm "
        f"(m1 {100 * _rel(e['1'], e['0']):+.2f} %, m2 {100 * _rel(e['2'], e['0']):+.2f} %)"
    )
    single = all(_rel(e[k], e["0"]) < -RELATIVE_RESOLUTION for k in ("1", "2"))
    reason = (
        "Without feed-forward the tool lags the curve by about |v_C| / k1 in every method; "
        "the methods differ only by how the joint-velocity cost damps the tracking row, "
        "which depends on alpha_x."
    )
    verdict = HOLDS if single else FAILS
    if r.starts:
        parts = []
        significant = True
        for k in ("1", "2"):
            p = r.starts["paired_tracking_rms"][f"method_{k}_minus_method_0_mm"]
            if not p["starts"]:
                significant = False
                continue
            se = (p["std"] or 0.0) / math.sqrt(p["starts"])
            lower = p["mean"] < -2 * se and p["mean"] < 0
            significant = significant and lower
            parts.append(
                f"method {k} lower in {p['better_in']} of {p['starts']} starts, mean "
                f"difference {p['mean']:+.5f} mm (2 standard errors {2 * se:.5f})"
            )
        ours += "; over random starts: " + "; ".join(parts)
        verdict = HOLDS if single and significant else FAILS
        reason += (
            " Verdict: holds only if both methods are lower in the single run and, over the "
            "random starts, lower on average by more than two standard errors."
        )
    else:
        reason += " Verdict from the single run (a difference below 0.1 % counts as none)."
    return Claim(
        "fig7_tracking",
        "Fig. 7",
        "Methods 1 and 2 have a smaller tracking error |eta1| than method 0.",
        "methods 1 and 2 below method 0",
        ours,
        verdict,
        reason,
    )


def claim_fig8_weight_ratio(r: Results) -> Claim | None:
    s2 = r.compare.get("2")
    if not s2:
        return None
    ratio = s2.w_beta_over_w_alpha.mean
    p = PAPER["fig8_w_beta_over_w_alpha"]
    return Claim(
        "fig8_weight_ratio",
        "Fig. 8",
        "With method 2, w_beta is about 0.15 w_alpha (cos(phi) about 0.85).",
        f"{p}",
        f"{ratio:.4f} (cos(phi) mean {s2.cos_phi.mean:.4f})",
        HOLDS if abs(ratio - p) <= 0.05 else FAILS,
        "Read as 0.15 +- 0.05. cos(phi) depends on the arm's geometry along the "
        "run; on our PR2 model the translational and rotational row spaces are "
        "closer (the minimal principal angle is smaller) than in the paper's run.",
    )


def _paired_starts(starts: dict | None, metric: str, above: bool) -> str:
    """'; over N random starts: method 2 above (below) method 1 in K, mean +x %'."""
    if not starts:
        return ""
    rel = []
    for st in starts["starts"]:
        m1, m2 = st["methods"]["1"], st["methods"]["2"]
        if m1 and m2 and m1[metric] is not None and m2[metric] is not None:
            rel.append(_rel(m2[metric], m1[metric]))
    if not rel:
        return ""
    better = sum(1 for x in rel if (x > 0) == above and x != 0)
    word = "above" if above else "below"
    return (
        f"; over {len(rel)} random starts: method 2 {word} method 1 in {better}, mean "
        f"{100 * sum(rel) / len(rel):+.2f} %"
    )


def _fig8_ratio(name: str, above: bool) -> Callable[[Results], Claim | None]:
    def claim(r: Results) -> Claim | None:
        s2, s1 = r.compare.get("2"), r.compare.get("1")
        if not (s2 and s1):
            return None
        a2, a1 = getattr(s2, name).mean, getattr(s1, name).mean
        rel = _rel(a2, a1)
        word = "bigger" if above else "smaller"
        holds = rel > RELATIVE_RESOLUTION if above else rel < -RELATIVE_RESOLUTION
        return Claim(
            f"fig8_{name}",
            "Fig. 8",
            f"Method 2 gives a {word} {name} than method 1.",
            f"method 2 {'above' if above else 'below'} method 1",
            f"mean {a2:.4f} vs {a1:.4f} ({100 * rel:+.2f} %)"
            + _paired_starts(r.starts, f"{name}_mean", above=above),
            HOLDS if holds else FAILS,
            "Means over the run. The verdict is the paper's single run from the "
            "default start; the random starts are reported beside it.",
        )

    claim.__name__ = f"claim_fig8_{name}"
    return claim


#: Every claim, in the report's order.
CLAIMS: tuple[Callable[[Results], Claim | None], ...] = (
    claim_fig2_eta0_rises,
    claim_fig4_analytic_beats_numeric,
    _fig5("alpha_x"),
    _fig5("alpha_z"),
    _fig5("beta_z"),
    claim_fig7_bounds_hold,
    claim_fig7_tracking,
    claim_fig8_weight_ratio,
    _fig8_ratio("alpha_x", above=True),
    _fig8_ratio("beta_z", above=False),
)


def evaluate_claims(results: Results) -> list[Claim]:
    """Every claim whose experiment ran, in the report's order."""
    return [c for c in (claim(results) for claim in CLAIMS) if c is not None]
