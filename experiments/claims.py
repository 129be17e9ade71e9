"""The paper's claims, one function each, judged by one rule on runs from random starts.

**The rule.** A comparative claim is judged on its paired effect over the random start
postures: for each start, the difference d of the two quantities the claim compares
(e.g. the rms tracking error of method 1 minus that of method 0, from the same start).
With n usable starts, mean(d) and the 95 % interval mean(d) +- t(0.975, n - 1) s / sqrt(n)
(Student's t, s the sample standard deviation with ddof = 1); ``agree`` counts the
starts that go the paper's way. The claim **holds** when the interval excludes zero in
the paper's direction, **does not hold** when it excludes zero the other way, and is
**inconclusive** otherwise; it is **not comparable** when fewer than ``MIN_STARTS``
starts are usable or our model cannot say. A run that did not complete, or in which any
tick fell back to zero velocity, is never used: its pair is left out and counted.

Claims of another shape use the same interval: the weight ratio of Fig. 8 (the paper's
0.15, read as 0.15 +- 0.05) holds when the 95 % interval of its mean lies inside
[0.10, 0.20] and does not hold when it lies outside. The bounds of Fig. 7 hold when every
usable run stays above each bound minus a tolerance derived from the solver's (OSQP's
``eps_abs`` on the row's rate [1/s], over the row's time constant 1/k [s]); a run that
starts inside the singular region can only approach b0 from below (the row asks for
d(eta0)/dt >= k0 (b0 - eta0)), so it is judged on its final value: has it recovered?

Each claim function takes a condition's ``ConditionData`` and returns its ``Claim``.
No parameter is tuned to reach a number of the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

__all__ = [
    "CLAIMS",
    "FAILS",
    "HOLDS",
    "INCONCLUSIVE",
    "MIN_STARTS",
    "NOT_COMPARABLE",
    "PAPER",
    "Claim",
    "ConditionData",
    "Effect",
    "evaluate_claims",
    "paired_effect",
    "verdict_of",
]

HOLDS = "holds"
FAILS = "does not hold"
INCONCLUSIVE = "inconclusive"
NOT_COMPARABLE = "not comparable"
VERDICTS = (HOLDS, FAILS, INCONCLUSIVE, NOT_COMPARABLE)

#: Fewer usable starts than this: not comparable (no interval worth the name).
MIN_STARTS = 3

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
#: The reading of "w_beta is about 0.15 w_alpha".
WEIGHT_RATIO_RANGE = (0.10, 0.20)


@dataclass
class Effect:
    """A paired effect over the starts (or a mean, for the weight ratio)."""

    mean: float | None
    ci95: tuple[float, float] | None
    n: int
    agree: int
    excluded: int = 0  # starts left out: a run incomplete or with fallback ticks


@dataclass
class Claim:
    key: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str
    reason: str
    effect: Effect | None = None

    def to_json(self) -> dict:
        return asdict(self)


@dataclass
class ConditionData:
    """What a condition's claims are judged on.

    Attributes:
      runs: per start, per method ("0", "1", "2", "diffik"), the run's metrics (see
        ``compare.STARTS_METRICS``), or None when the run failed.
      climbs: per start, per climb ("eta0_analytic", "eta0_numeric", "alpha_x_analytic",
        ...), the climb's optimize.json, or None; empty when the condition has no climbs.
      bounds: ``{"b0", "b2", "tolerance_eta0", "tolerance_eta2"}``.
    """

    runs: list[dict] = field(default_factory=list)
    climbs: list[dict] = field(default_factory=list)
    bounds: dict = field(default_factory=dict)


def paired_effect(differences: Sequence[float | None], direction: float, excluded: int = 0):
    """The effect of the rule: mean, 95 % Student-t interval, n, and how many
    differences go the paper's way (``direction`` +1: positive, -1: negative)."""
    d = np.asarray([x for x in differences if x is not None], dtype=float)
    n = int(d.size)
    agree = int(np.count_nonzero(direction * d > 0))
    if n == 0:
        return Effect(None, None, 0, 0, excluded)
    mean = float(d.mean())
    if n < 2:
        return Effect(mean, None, n, agree, excluded)
    half = float(stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n))
    return Effect(mean, (mean - half, mean + half), n, agree, excluded)


def verdict_of(effect: Effect, direction: float) -> str:
    """holds / does not hold / inconclusive / not comparable, by the rule."""
    if effect.n < MIN_STARTS or effect.ci95 is None:
        return NOT_COMPARABLE
    lo, hi = effect.ci95
    if direction > 0:
        return HOLDS if lo > 0 else (FAILS if hi < 0 else INCONCLUSIVE)
    return HOLDS if hi < 0 else (FAILS if lo > 0 else INCONCLUSIVE)


def _fmt_effect(e: Effect, scale: float = 1.0, unit: str = "") -> str:
    if e.mean is None:
        return "no usable start"
    text = f"mean {scale * e.mean:+.4g}{unit}"
    if e.ci95 is not None:
        text += f" (95 % CI {scale * e.ci95[0]:+.3g} … {scale * e.ci95[1]:+.3g})"
    text += f", {e.agree} of {e.n} starts the paper's way"
    if e.excluded:
        text += f", {e.excluded} left out (incomplete or fell back)"
    return text


def _usable(run: dict | None) -> bool:
    return run is not None and bool(run.get("complete", True)) and not run["fallback_ticks"]


def _pairs(data: ConditionData, a: str, b: str, metric: str) -> tuple[list, int]:
    """``run[b][metric] - run[a][metric]`` per start where both runs are usable."""
    out, excluded = [], 0
    for start in data.runs:
        ra, rb = start.get(a), start.get(b)
        if _usable(ra) and _usable(rb) and ra[metric] is not None and rb[metric] is not None:
            out.append(rb[metric] - ra[metric])
        else:
            excluded += 1
    return out, excluded


def _climb_pairs(data: ConditionData, uses: Sequence[str], value: Callable[[dict], float]):
    """``value(climbs of a start)`` per start whose climbs ``uses`` all ran; and how many
    of those climbs stopped at their iteration cap."""
    out, excluded, capped = [], 0, 0
    for climbs in data.climbs:
        if not climbs or any(climbs.get(k) is None for k in uses):
            excluded += 1
            continue
        capped += sum(1 for k in uses if climbs[k]["stopped_because"] == "max_iterations")
        out.append(value(climbs))
    return out, excluded, capped


def _capped_note(capped: int) -> str:
    if not capped:
        return ""
    return (
        f" {capped} of the climbs stopped at their iteration cap (their value is a lower "
        "bound of the maximum they climbed to)."
    )


def _comparative(key, figure, claim, paper, effect, direction, reason, scale=1.0, unit=""):
    return Claim(
        key, figure, claim, paper, _fmt_effect(effect, scale, unit),
        verdict_of(effect, direction), reason, effect,
    )  # fmt: skip


# ---------------------------------------------------------------- static climbs
def claim_fig2_eta0_rises(data: ConditionData) -> Claim | None:
    if not data.climbs:
        return None
    diffs, excluded, capped = _climb_pairs(
        data,
        ["eta0_analytic"],
        lambda c: c["eta0_analytic"]["final"]["eta0"] - c["eta0_analytic"]["initial"]["eta0"],
    )
    return _comparative(
        "fig2_eta0_rises",
        "Fig. 2",
        "Maximising eta0 alone raises it well above the start (0.023 -> 0.062).",
        f"{PAPER['fig2_eta0_initial']} -> {PAPER['fig2_eta0_maximised']} "
        f"(+{PAPER['fig2_eta0_maximised'] - PAPER['fig2_eta0_initial']:.3f})",
        paired_effect(diffs, +1, excluded),
        +1,
        "The difference is final minus initial eta0 of the analytic climb (the tool held, as "
        "in Fig. 4), from each start. Absolute values are on our model's scale (primitive "
        "links, torso down), not the paper's." + _capped_note(capped),
    )


def claim_fig4_analytic_beats_numeric(data: ConditionData) -> Claim | None:
    if not data.climbs:
        return None
    diffs, excluded, capped = _climb_pairs(
        data,
        ["eta0_analytic", "eta0_numeric"],
        lambda c: c["eta0_analytic"]["final"]["eta0"] - c["eta0_numeric"]["final"]["eta0"],
    )
    finals = [c["eta0_analytic"]["final"]["eta0"] for c in data.climbs if c.get("eta0_analytic")]
    size = ""
    if diffs and finals:
        share = 100 * float(np.mean(diffs)) / float(np.mean(finals))
        paper = 100 * (PAPER["fig4_eta0_analytic"] / PAPER["fig4_eta0_numeric"] - 1)
        size = f" The mean gap is {share:.3g} % of eta0 (the paper's: {paper:.0f} %)."
    return _comparative(
        "fig4_analytic_beats_numeric",
        "Fig. 4",
        "With the tool held, the analytic gradient reaches a larger eta0 than forward "
        "differences with a fixed step of 0.01 rad.",
        f"{PAPER['fig4_eta0_analytic']} vs {PAPER['fig4_eta0_numeric']}",
        paired_effect(diffs, +1, excluded),
        +1,
        "The difference is the analytic climb's final eta0 minus the numeric climb's, from "
        "each start. Both climbs take the same QP steps with backtracking and stop when no "
        "step along their gradient improves eta0; the forward-difference error (O(0.01) "
        "rad) shows only as the gap between the two optima." + size + _capped_note(capped),
    )


def _fig5(name: str) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.climbs:
            return None
        diffs, excluded, capped = _climb_pairs(
            data,
            [f"{name}_analytic", "eta0_analytic"],
            lambda c: c[f"{name}_analytic"]["final"][name] - c["eta0_analytic"]["final"][name],
        )
        pd, pe = PAPER[f"fig5_{name}"]
        return _comparative(
            f"fig5_{name}",
            "Fig. 5",
            f"Maximising {name} directly (tool held) gives a larger {name} than the eta0 "
            "optimum does.",
            f"{pd} vs {pe} ({pd - pe:+.4f})",
            paired_effect(diffs, +1, excluded),
            +1,
            f"The difference is {name} at the end of its own climb minus {name} at the end "
            "of the eta0 climb, from each start (values on our model's scale)."
            + _capped_note(capped),
        )

    claim.__name__ = f"claim_fig5_{name}"
    return claim


# ---------------------------------------------------------------- the tracing task
def claim_fig7_bounds_hold(data: ConditionData) -> Claim | None:
    if not data.runs:
        return None
    b = data.bounds
    tol0, tol2 = b["tolerance_eta0"], b["tolerance_eta2"]
    counted = excluded = inside = violated = 0
    worst0 = worst2 = 0.0
    for start in data.runs:
        for k in ("0", "1", "2"):
            r = start.get(k)
            if not _usable(r):
                excluded += 1
                continue
            counted += 1
            started_inside = r["eta0_initial"] < b["b0"]
            inside += started_inside
            eta0_min = r["eta0_final"] if started_inside else r["eta0_min"]
            eta2_min = r["eta2_final"] if started_inside else r["eta2_min"]
            if eta0_min is None or eta2_min is None:
                excluded += 1
                counted -= 1
                continue
            worst0 = max(worst0, b["b0"] - eta0_min)
            worst2 = max(worst2, b["b2"] - eta2_min)
            violated += eta0_min < b["b0"] - tol0 or eta2_min < b["b2"] - tol2
    if counted < MIN_STARTS:
        verdict = NOT_COMPARABLE
    else:
        verdict = FAILS if violated else HOLDS
    ours = (
        f"{counted - violated} of {counted} runs within the bounds (largest undershoots: eta0 "
        f"{max(worst0, 0.0):.2e}, eta2 {max(worst2, 0.0):.2e}; tolerances {tol0:.0e}, "
        f"{tol2:.0e})"
    )
    return Claim(
        "fig7_bounds_hold",
        "Fig. 7",
        "The eta0 and eta2 bounds hold for all three methods.",
        "all three methods within the bounds",
        ours,
        verdict,
        f"Every usable run of methods 0, 1 and 2 is counted ({excluded} left out: "
        f"incomplete or fell back); {inside} started inside the singular region (eta0 < b0 = "
        f"{b['b0']:g}) and are judged on their final value (the row lifts eta0 towards b0 "
        "exponentially, from below). The rows are slack-relaxed and solved to OSQP's "
        "tolerance, hence the stated tolerances.",
    )


def _fig7_tracking(method: str) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.runs:
            return None
        diffs, excluded = _pairs(data, "0", method, "tracking_error_rms_mm")
        return _comparative(
            f"fig7_tracking_method_{method}",
            "Fig. 7",
            f"Method {method} has a smaller tracking error |eta1| than method 0.",
            f"method {method} below method 0",
            paired_effect(diffs, -1, excluded),
            -1,
            f"The difference is the rms tracking error of method {method} minus that of "
            "method 0 from the same start [mm]. Without feed-forward the tool lags the curve "
            "by about |v_C| / k1 in every method; the methods differ by how the posture terms "
            "interact with the tracking row.",
            unit=" mm",
        )

    claim.__name__ = f"claim_fig7_tracking_method_{method}"
    return claim


def claim_fig8_weight_ratio(data: ConditionData) -> Claim | None:
    if not data.runs:
        return None
    values, excluded = [], 0
    for start in data.runs:
        r = start.get("2")
        if _usable(r) and r["w_beta_over_w_alpha_mean"] is not None:
            values.append(r["w_beta_over_w_alpha_mean"])
        else:
            excluded += 1
    lo_ok, hi_ok = WEIGHT_RATIO_RANGE
    e = paired_effect(values, +1, excluded)
    e.agree = sum(1 for v in values if lo_ok <= v <= hi_ok)
    if e.n < MIN_STARTS or e.ci95 is None:
        verdict = NOT_COMPARABLE
    elif lo_ok <= e.ci95[0] and e.ci95[1] <= hi_ok:
        verdict = HOLDS
    elif e.ci95[1] < lo_ok or e.ci95[0] > hi_ok:
        verdict = FAILS
    else:
        verdict = INCONCLUSIVE
    ours = "no usable start" if e.mean is None else f"mean {e.mean:.4f}"
    if e.ci95 is not None:
        ours += f" (95 % CI {e.ci95[0]:.4f} … {e.ci95[1]:.4f}), {e.agree} of {e.n} in range"
    return Claim(
        "fig8_weight_ratio",
        "Fig. 8",
        "With method 2, w_beta is about 0.15 w_alpha (cos(phi) about 0.85).",
        f"{PAPER['fig8_w_beta_over_w_alpha']}",
        ours,
        verdict,
        f"The run's mean of w_beta / w_alpha = 1 - cos(phi) for method 2 from each start, read "
        f"against [{lo_ok}, {hi_ok}]. cos(phi) depends on the arm's geometry along the run.",
        e,
    )


def _fig8_ratio(name: str, direction: float) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.runs:
            return None
        diffs, excluded = _pairs(data, "1", "2", f"{name}_mean")
        word = "bigger" if direction > 0 else "smaller"
        return _comparative(
            f"fig8_{name}",
            "Fig. 8",
            f"Method 2 gives a {word} {name} than method 1.",
            f"method 2 {'above' if direction > 0 else 'below'} method 1",
            paired_effect(diffs, direction, excluded),
            direction,
            f"The difference is the run's mean {name} of method 2 minus that of method 1 from "
            "the same start.",
        )

    claim.__name__ = f"claim_fig8_{name}"
    return claim


#: Every claim, in the report's order.
CLAIMS: tuple[Callable[[ConditionData], Claim | None], ...] = (
    claim_fig2_eta0_rises,
    claim_fig4_analytic_beats_numeric,
    _fig5("alpha_x"),
    _fig5("alpha_z"),
    _fig5("beta_z"),
    claim_fig7_bounds_hold,
    _fig7_tracking("1"),
    _fig7_tracking("2"),
    claim_fig8_weight_ratio,
    _fig8_ratio("alpha_x", +1),
    _fig8_ratio("beta_z", -1),
)


def evaluate_claims(data: ConditionData) -> list[Claim]:
    """Every claim whose experiment ran in this condition, in the report's order."""
    return [c for c in (claim(data) for claim in CLAIMS) if c is not None]
