"""The paper's claims, one function each, judged by one two-tier rule on runs from random
starts.

**The rule (stated once; the report quotes it).** A comparative claim compares two
quantities from the same start posture: A, the one the paper says is larger (or smaller),
and B, its reference (e.g. the rms tracking error of method 1 and of method 0). Per usable
start its *relative effect* is ``r = (A - B) / |B|``; over the n usable starts, the mean of
r and its 95 % interval ``mean +- t(0.975, n - 1) s / sqrt(n)`` (Student's t, s the sample
standard deviation, ddof = 1). The *direction test* is the one-sided paired t-test of the
differences A - B in the paper's direction (A - B and r have the same sign at every start;
the differences are not dominated by starts whose B is small, as r can be: Fig. 2's r
spans orders of magnitude over the committed run's starts, the largest from starts
inside the singular region); its p values are adjusted by Holm's step-down method over
the comparative claims of one condition, and the test passes when the adjusted p is below
``ALPHA`` = 0.05. ``MARGINS`` fixes the negligibility margin eps of each claim: 1 % for
the transmission ratios and eta0, 5 % of method 0's rms for tracking. The labels, the
first that applies:

  * **not comparable** -- fewer than ``MIN_STARTS`` = 3 usable starts;
  * **negligible** -- the interval of r lies inside [-eps, +eps];
  * **reproduced** -- the direction test passes and, where the paper gives a number r_p
    (``PAPER_RELATIVE``), the interval overlaps [r_p / 2, 2 r_p];
  * **direction only** -- the direction test passes, the size is outside that band (the
    report gives the factor k = mean(r) / r_p);
  * **opposite** -- the interval excludes zero the other way;
  * **inconclusive** -- otherwise.

A claim about a value is **reproduced** or **not reproduced** (or inconclusive, or not
comparable with fewer than 3 usable starts): the weight ratio of Fig. 8 (the paper's
0.15, read as [0.10, 0.20]) is reproduced when the 95 % interval of its mean lies inside
that range and not reproduced when it lies outside; the bounds of Fig. 7 are reproduced
when every usable run stays above each bound minus a tolerance derived from the solver's
(OSQP's ``eps_abs`` on the row's rate [1/s], over the row's time constant 1/k [s]); a run
that starts inside the singular region can only approach b0 from below (the row asks for
d(eta0)/dt >= k0 (b0 - eta0)), so it is judged on its final value: has it recovered?

A run that did not complete, or in which any tick fell back to zero velocity, is never
used: its pair is left out and counted. Each claim function takes a condition's
``ConditionData`` and returns its ``Claim`` (the comparative ones still unjudged);
``evaluate_claims`` adjusts the p values and gives every verdict. No parameter is tuned
to reach a number of the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

__all__ = [
    "ALPHA",
    "CLAIMS",
    "COMPARATIVE_VERDICTS",
    "DIRECTION_ONLY",
    "INCONCLUSIVE",
    "MARGINS",
    "MIN_STARTS",
    "NEGLIGIBLE",
    "NOT_COMPARABLE",
    "NOT_REPRODUCED",
    "OPPOSITE",
    "PAPER",
    "PAPER_RELATIVE",
    "REPRODUCED",
    "VALUE_VERDICTS",
    "VERDICTS",
    "Claim",
    "ConditionData",
    "Effect",
    "Interval",
    "comparative_verdict",
    "direction_p",
    "evaluate_claims",
    "holm",
    "paired_effect",
    "rule_text",
]

NOT_COMPARABLE = "not comparable"
NEGLIGIBLE = "negligible"
REPRODUCED = "reproduced"
DIRECTION_ONLY = "direction only"
OPPOSITE = "opposite"
INCONCLUSIVE = "inconclusive"
NOT_REPRODUCED = "not reproduced"
#: The labels of a comparative claim, in the order the rule tries them.
COMPARATIVE_VERDICTS = (
    NOT_COMPARABLE,
    NEGLIGIBLE,
    REPRODUCED,
    DIRECTION_ONLY,
    OPPOSITE,
    INCONCLUSIVE,
)
#: The labels of a claim about a value.
VALUE_VERDICTS = (REPRODUCED, NOT_REPRODUCED, INCONCLUSIVE, NOT_COMPARABLE)
#: Every label, each once.
VERDICTS = (
    REPRODUCED,
    DIRECTION_ONLY,
    NEGLIGIBLE,
    OPPOSITE,
    NOT_REPRODUCED,
    INCONCLUSIVE,
    NOT_COMPARABLE,
)

#: Fewer usable starts than this: not comparable (no interval worth the name).
MIN_STARTS = 3
#: The direction test's level, after Holm's adjustment over a condition's claims.
ALPHA = 0.05
#: Negligibility margins eps, relative: 1 % for eta0 and the ratios, 5 % of method 0's
#: rms for tracking.
MARGIN_RATIO = 0.01
MARGIN_TRACKING = 0.05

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
FIG5 = ("alpha_x", "alpha_z", "beta_z")
#: The paper's relative effects (A - B) / |B| where it gives numbers (Fig. 2 +170 %,
#: Fig. 4 +59 %, Fig. 5 +16.8 / +9.4 / +9.7 %); the other comparative claims have none.
PAPER_RELATIVE: dict[str, float | None] = {
    "fig2_eta0_rises": PAPER["fig2_eta0_maximised"] / PAPER["fig2_eta0_initial"] - 1,
    "fig4_analytic_beats_numeric": PAPER["fig4_eta0_analytic"] / PAPER["fig4_eta0_numeric"] - 1,
    **{f"fig5_{k}": PAPER[f"fig5_{k}"][0] / PAPER[f"fig5_{k}"][1] - 1 for k in FIG5},
    "fig7_tracking_method_1": None,
    "fig7_tracking_method_2": None,
    "fig8_alpha_x": None,
    "fig8_beta_z": None,
}
#: eps of each comparative claim.
MARGINS: dict[str, float] = {
    k: (MARGIN_TRACKING if k.startswith("fig7_tracking") else MARGIN_RATIO) for k in PAPER_RELATIVE
}
#: The reading of "w_beta is about 0.15 w_alpha".
WEIGHT_RATIO_RANGE = (0.10, 0.20)


def rule_text() -> str:
    """The rule in one paragraph, with the margins (for the report)."""
    return (
        "**The verdict rule.** A comparative claim compares A with its reference B from the "
        "same start; per usable start its relative effect is r = (A − B) / |B|, and over "
        "the starts the mean of r with its 95 % Student-t interval (ddof = 1). The direction "
        "test is the one-sided paired t-test of A − B in the paper's direction, its p "
        "adjusted by Holm's "
        f"method over the comparative claims of the condition, passing at p < {ALPHA:g}. "
        f"Margins ε fixed in code: {100 * MARGIN_RATIO:g} % for eta0 and the ratios, "
        f"{100 * MARGIN_TRACKING:g} % of method 0's rms for tracking. Labels, the first that "
        f"applies: **{NOT_COMPARABLE}** (fewer than {MIN_STARTS} usable starts); "
        f"**{NEGLIGIBLE}** (the interval inside ±ε); **{REPRODUCED}** (the direction test "
        "passes and, where the paper gives a relative effect r_p, the interval overlaps "
        f"[r_p / 2, 2 r_p]); **{DIRECTION_ONLY}** (the direction test passes, the size "
        f"outside that band: ×k = mean / r_p); **{OPPOSITE}** (the interval excludes zero "
        f"the other way); **{INCONCLUSIVE}** otherwise. The paper's r_p: Fig. 2 "
        f"{100 * PAPER_RELATIVE['fig2_eta0_rises']:+.0f} %, Fig. 4 "
        f"{100 * PAPER_RELATIVE['fig4_analytic_beats_numeric']:+.0f} %, Fig. 5 "
        + " / ".join(f"{100 * PAPER_RELATIVE[f'fig5_{k}']:+.1f} %" for k in FIG5)
        + f" (alpha_x, alpha_z, beta_z); none for Figs. 7 and 8. Claims about a value are "
        f"**{REPRODUCED}** / **{NOT_REPRODUCED}** / {INCONCLUSIVE}: the weight ratio of Fig. 8 "
        f"when the 95 % interval of its mean lies inside / outside [{WEIGHT_RATIO_RANGE[0]:.2f},"
        f" {WEIGHT_RATIO_RANGE[1]:.2f}]; the bounds of Fig. 7 when every run stays above them "
        "within the solver's tolerance. Runs that did not complete or fell back are never "
        "used (counted where left out)."
    )


@dataclass
class Interval:
    """A mean and its 95 % interval (None where there are too few values)."""

    mean: float | None
    ci95: tuple[float, float] | None


@dataclass
class Effect:
    """A paired effect over the starts: absolute (``mean``, ``ci95``, in the quantities'
    units) and relative (``relative``: of r = (A - B) / |B|), with the one-sided p of the
    direction test (the paired t-test of A - B; None for the claims about a value)."""

    mean: float | None
    ci95: tuple[float, float] | None
    n: int
    agree: int
    excluded: int = 0  # starts left out: a run incomplete or with fallback ticks
    relative: Interval = field(default_factory=lambda: Interval(None, None))
    p_direction: float | None = None


@dataclass
class Claim:
    key: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str | None
    reason: str
    effect: Effect | None = None
    kind: str = "comparative"  # or "value"
    direction: float = 1.0  # the paper's sign of A - B
    paper_relative: float | None = None
    margin: float | None = None  # eps, relative (None for the bounds: absolute tolerances)
    p_adjusted: float | None = None  # Holm over the condition's comparative claims
    factor: float | None = None  # mean(r) / r_p where the paper gives r_p
    formulation: str = "velocity"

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
      formulation: the condition's ``controller.formulation`` (carried by each claim).
    """

    runs: list[dict] = field(default_factory=list)
    climbs: list[dict] = field(default_factory=list)
    bounds: dict = field(default_factory=dict)
    formulation: str = "velocity"


def _interval(d: np.ndarray) -> Interval:
    if d.size == 0:
        return Interval(None, None)
    mean = float(d.mean())
    if d.size < 2:
        return Interval(mean, None)
    half = float(stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size))
    return Interval(mean, (mean - half, mean + half))


def direction_p(r: Sequence[float], direction: float) -> float | None:
    """One-sided p of the one-sample t-test of r in ``direction`` (H1: direction * mean > 0);
    None with fewer than 2 values. Values all equal: 0 when they go the direction's way,
    1 otherwise."""
    r = np.asarray(r, dtype=float)
    if r.size < 2:
        return None
    mean, sd = float(r.mean()), float(r.std(ddof=1))
    if np.ptp(r) == 0.0 or sd == 0.0:
        return 0.0 if direction * mean > 0 else 1.0
    t = direction * mean / (sd / math.sqrt(r.size))
    return float(stats.t.sf(t, r.size - 1))


def holm(p: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down adjustment of the p values (None stays None, not counted)."""
    idx = [i for i, x in enumerate(p) if x is not None]
    m = len(idx)
    out: list[float | None] = [None] * len(p)
    running = 0.0
    for rank, i in enumerate(sorted(idx, key=lambda i: p[i])):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


def paired_effect(
    differences: Sequence[float | None],
    direction: float,
    excluded: int = 0,
    references: Sequence[float | None] | None = None,
) -> Effect:
    """The effect of the rule from per-start differences A - B and their references B
    (``references`` None: the differences are already relative). A start whose B is zero
    or None is left out and counted. ``direction`` +1: the paper says A > B, -1: A < B."""
    if references is None:
        references = [1.0] * len(differences)
    pairs = [(d, b) for d, b in zip(differences, references, strict=True) if d is not None]
    usable = [(d, b) for d, b in pairs if b is not None and b != 0.0]
    excluded += len(pairs) - len(usable)
    d = np.asarray([x for x, _ in usable], dtype=float)
    r = np.asarray([x / abs(b) for x, b in usable], dtype=float)
    absolute = _interval(d)
    return Effect(
        absolute.mean,
        absolute.ci95,
        int(d.size),
        int(np.count_nonzero(direction * d > 0)),
        excluded,
        _interval(r),
        direction_p(d, direction),  # the sign of A - B: the paired t-test on d
    )


def comparative_verdict(
    effect: Effect,
    direction: float,
    margin: float,
    paper_relative: float | None,
    p_adjusted: float | None,
) -> tuple[str, float | None]:
    """The label of the rule (the first that applies) and, where the paper gives r_p,
    the factor mean(r) / r_p."""
    rel = effect.relative
    factor = None
    if paper_relative and rel.mean is not None:
        factor = rel.mean / paper_relative
    if effect.n < MIN_STARTS or rel.ci95 is None:
        return NOT_COMPARABLE, factor
    lo, hi = rel.ci95
    if -margin <= lo and hi <= margin:
        return NEGLIGIBLE, factor
    if p_adjusted is not None and p_adjusted < ALPHA and direction * rel.mean > 0:
        if paper_relative is None:
            return REPRODUCED, factor
        a, b = sorted((paper_relative / 2, 2 * paper_relative))
        return (REPRODUCED if hi >= a and lo <= b else DIRECTION_ONLY), factor
    if (direction > 0 and hi < 0) or (direction < 0 and lo > 0):
        return OPPOSITE, factor
    return INCONCLUSIVE, factor


def _pct(x: float) -> str:
    return f"{100 * x:+.3g} %"


def _fmt_effect(e: Effect, scale: float = 1.0, unit: str = "") -> str:
    if e.mean is None:
        return "no usable start"
    r = e.relative
    text = f"relative {_pct(r.mean)}"
    if r.ci95 is not None:
        text += f" (95 % CI {_pct(r.ci95[0])} … {_pct(r.ci95[1])})"
    text += f"; absolute mean {scale * e.mean:+.4g}{unit}"
    if e.ci95 is not None:
        text += f" (95 % CI {scale * e.ci95[0]:+.3g} … {scale * e.ci95[1]:+.3g})"
    text += f"; {e.agree} of {e.n} starts the paper's way"
    if e.excluded:
        text += f", {e.excluded} left out (incomplete, fell back or a zero reference)"
    return text


def _usable(run: dict | None) -> bool:
    return run is not None and bool(run.get("complete", True)) and not run["fallback_ticks"]


def _pairs(data: ConditionData, a: str, b: str, metric: str) -> tuple[list, list, int]:
    """``run[b][metric] - run[a][metric]`` and ``run[a][metric]`` (the reference) per start
    where both runs are usable."""
    out, refs, excluded = [], [], 0
    for start in data.runs:
        ra, rb = start.get(a), start.get(b)
        if _usable(ra) and _usable(rb) and ra[metric] is not None and rb[metric] is not None:
            out.append(rb[metric] - ra[metric])
            refs.append(ra[metric])
        else:
            excluded += 1
    return out, refs, excluded


def _climb_pairs(
    data: ConditionData,
    uses: Sequence[str],
    value: Callable[[dict], float],
    reference: Callable[[dict], float],
):
    """``value(climbs of a start)`` (a difference A - B) and ``reference(...)`` (B) per
    start whose climbs ``uses`` all ran; and how many of those climbs stopped at their
    iteration cap."""
    out, refs, excluded, capped = [], [], 0, 0
    for climbs in data.climbs:
        if not climbs or any(climbs.get(k) is None for k in uses):
            excluded += 1
            continue
        capped += sum(1 for k in uses if climbs[k]["stopped_because"] == "max_iterations")
        out.append(value(climbs))
        refs.append(reference(climbs))
    return out, refs, excluded, capped


def _capped_note(capped: int) -> str:
    if not capped:
        return ""
    return (
        f" {capped} of the climbs stopped at their iteration cap (their value is a lower "
        "bound of the maximum they climbed to)."
    )


def _comparative(key, figure, claim, paper, effect, direction, reason, scale=1.0, unit=""):
    """A comparative claim, still unjudged (``evaluate_claims`` gives its verdict)."""
    return Claim(
        key,
        figure,
        claim,
        paper,
        _fmt_effect(effect, scale, unit),
        None,
        reason,
        effect,
        kind="comparative",
        direction=direction,
        paper_relative=PAPER_RELATIVE[key],
        margin=MARGINS[key],
    )


# ---------------------------------------------------------------- static climbs
def claim_fig2_eta0_rises(data: ConditionData) -> Claim | None:
    if not data.climbs:
        return None
    diffs, refs, excluded, capped = _climb_pairs(
        data,
        ["eta0_analytic"],
        lambda c: c["eta0_analytic"]["final"]["eta0"] - c["eta0_analytic"]["initial"]["eta0"],
        lambda c: c["eta0_analytic"]["initial"]["eta0"],
    )
    return _comparative(
        "fig2_eta0_rises",
        "Fig. 2",
        "Maximising eta0 alone raises it well above the start (0.023 -> 0.062).",
        f"{PAPER['fig2_eta0_initial']} -> {PAPER['fig2_eta0_maximised']} "
        f"({_pct(PAPER_RELATIVE['fig2_eta0_rises'])})",
        paired_effect(diffs, +1, excluded, refs),
        +1,
        "The relative effect is (final - initial) / initial eta0 of the analytic climb (the "
        "tool held, as in Fig. 4), from each start. Absolute values are on our model's scale "
        "(primitive links, torso down), not the paper's." + _capped_note(capped),
    )


def claim_fig4_analytic_beats_numeric(data: ConditionData) -> Claim | None:
    if not data.climbs:
        return None
    diffs, refs, excluded, capped = _climb_pairs(
        data,
        ["eta0_analytic", "eta0_numeric"],
        lambda c: c["eta0_analytic"]["final"]["eta0"] - c["eta0_numeric"]["final"]["eta0"],
        lambda c: c["eta0_numeric"]["final"]["eta0"],
    )
    return _comparative(
        "fig4_analytic_beats_numeric",
        "Fig. 4",
        "With the tool held, the analytic gradient reaches a larger eta0 than forward "
        "differences with a fixed step of 0.01 rad.",
        f"{PAPER['fig4_eta0_analytic']} vs {PAPER['fig4_eta0_numeric']} "
        f"({_pct(PAPER_RELATIVE['fig4_analytic_beats_numeric'])})",
        paired_effect(diffs, +1, excluded, refs),
        +1,
        "The relative effect is (analytic - numeric) / numeric final eta0, from each start. "
        "Both climbs take the same QP steps with backtracking and stop when no step along "
        "their gradient improves eta0; the forward-difference error (O(0.01) rad) shows only "
        "as the gap between the two optima." + _capped_note(capped),
    )


def _fig5(name: str) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.climbs:
            return None
        diffs, refs, excluded, capped = _climb_pairs(
            data,
            [f"{name}_analytic", "eta0_analytic"],
            lambda c: c[f"{name}_analytic"]["final"][name] - c["eta0_analytic"]["final"][name],
            lambda c: c["eta0_analytic"]["final"][name],
        )
        pd, pe = PAPER[f"fig5_{name}"]
        return _comparative(
            f"fig5_{name}",
            "Fig. 5",
            f"Maximising {name} directly (tool held) gives a larger {name} than the eta0 "
            "optimum does.",
            f"{pd} vs {pe} ({_pct(PAPER_RELATIVE[f'fig5_{name}'])})",
            paired_effect(diffs, +1, excluded, refs),
            +1,
            f"The relative effect is ({name} at the end of its own climb - {name} at the end "
            f"of the eta0 climb) / the latter, from each start (values on our model's scale)."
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
        verdict = NOT_REPRODUCED if violated else REPRODUCED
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
        kind="value",
        formulation=data.formulation,
    )


def _fig7_tracking(method: str) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.runs:
            return None
        diffs, refs, excluded = _pairs(data, "0", method, "tracking_error_rms_mm")
        return _comparative(
            f"fig7_tracking_method_{method}",
            "Fig. 7",
            f"Method {method} has a smaller tracking error |eta1| than method 0.",
            f"method {method} below method 0",
            paired_effect(diffs, -1, excluded, refs),
            -1,
            f"The relative effect is (rms tracking error of method {method} - that of method "
            "0) / that of method 0, from the same start. Without feed-forward the tool lags "
            "the curve by about |v_C| / k1 in every method; the methods differ by how the "
            "posture terms interact with the tracking row.",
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
    paper = PAPER["fig8_w_beta_over_w_alpha"]
    # Absolute: the values themselves; relative: (value - 0.15) / 0.15.
    v = np.asarray(values, dtype=float)
    absolute = _interval(v)
    e = Effect(
        absolute.mean, absolute.ci95, int(v.size), 0, excluded, _interval((v - paper) / paper)
    )
    e.agree = sum(1 for x in values if lo_ok <= x <= hi_ok)
    if e.n < MIN_STARTS or e.ci95 is None:
        verdict = NOT_COMPARABLE
    elif lo_ok <= e.ci95[0] and e.ci95[1] <= hi_ok:
        verdict = REPRODUCED
    elif e.ci95[1] < lo_ok or e.ci95[0] > hi_ok:
        verdict = NOT_REPRODUCED
    else:
        verdict = INCONCLUSIVE
    ours = "no usable start" if e.mean is None else f"mean {e.mean:.4f}"
    if e.ci95 is not None:
        ours += f" (95 % CI {e.ci95[0]:.4f} … {e.ci95[1]:.4f}), {e.agree} of {e.n} in range"
    return Claim(
        "fig8_weight_ratio",
        "Fig. 8",
        "With method 2, w_beta is about 0.15 w_alpha (cos(phi) about 0.85).",
        f"{paper}",
        ours,
        verdict,
        f"The run's mean of w_beta / w_alpha = 1 - cos(phi) for method 2 from each start, read "
        f"against [{lo_ok}, {hi_ok}] (the relative effect: (value - {paper}) / {paper}). "
        "cos(phi) depends on the arm's geometry along the run and on the point J_t is taken "
        "at (controller.measure_point).",
        e,
        kind="value",
        margin=(hi_ok - paper) / paper,
        formulation=data.formulation,
    )


def _fig8_ratio(name: str, direction: float) -> Callable[[ConditionData], Claim | None]:
    def claim(data: ConditionData) -> Claim | None:
        if not data.runs:
            return None
        diffs, refs, excluded = _pairs(data, "1", "2", f"{name}_mean")
        word = "bigger" if direction > 0 else "smaller"
        return _comparative(
            f"fig8_{name}",
            "Fig. 8",
            f"Method 2 gives a {word} {name} than method 1.",
            f"method 2 {'above' if direction > 0 else 'below'} method 1",
            paired_effect(diffs, direction, excluded, refs),
            direction,
            f"The relative effect is (the run's mean {name} of method 2 - that of method 1) / "
            "that of method 1, from the same start.",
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


def _judge(c: Claim) -> None:
    """The verdict of a comparative claim whose p has been adjusted."""
    c.verdict, c.factor = comparative_verdict(
        c.effect, c.direction, c.margin, c.paper_relative, c.p_adjusted
    )
    if c.p_adjusted is not None:
        c.ours += f"; direction p (Holm) {c.p_adjusted:.2g}"
    if c.verdict == DIRECTION_ONLY and c.factor is not None:
        c.ours += f"; ×{c.factor:.3g} the paper's effect"


def evaluate_claims(data: ConditionData) -> list[Claim]:
    """Every claim whose experiment ran in this condition, in the report's order, judged:
    the direction tests' p adjusted by Holm over the condition's comparative claims."""
    claims = [c for c in (claim(data) for claim in CLAIMS) if c is not None]
    comparative = [c for c in claims if c.kind == "comparative"]
    adjusted = holm([c.effect.p_direction for c in comparative])
    for c, p in zip(comparative, adjusted, strict=True):
        c.p_adjusted = p
        c.formulation = data.formulation
        _judge(c)
    return claims
