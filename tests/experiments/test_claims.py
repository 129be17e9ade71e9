"""The verdict rule (experiments.claims) on constructed data: every branch of the
two-tier rule, Holm's adjustment, the paired-starts path of every claim, and runs that
must not be used."""

import json
import math

import numpy as np
import pytest
from claims_data import BOUNDS, _climbs, _run, _starts
from scipy import stats

from redres.experiments.reproduce.claims import (
    ALPHA,
    DIRECTION_ONLY,
    INCONCLUSIVE,
    MARGINS,
    NEGLIGIBLE,
    NOT_COMPARABLE,
    NOT_REPRODUCED,
    OPPOSITE,
    PAPER_RELATIVE,
    REPRODUCED,
    ConditionData,
    comparative_verdict,
    direction_p,
    evaluate_claims,
    holm,
    paired_effect,
    rule_text,
)

HOLDS, FAILS = REPRODUCED, NOT_REPRODUCED  # the labels of claims about a value


def _claims(data: ConditionData) -> dict:
    return {c.key: c for c in evaluate_claims(data)}


# ------------------------------------------------------------------- the rule
def test_the_interval_is_students_t_with_the_sample_std():
    d = np.array([0.3, 0.5, 0.1, 0.4, 0.2])
    b = np.array([1.0, 2.0, 0.5, -1.0, 4.0])  # |B| is the reference
    e = paired_effect(d, +1, references=b)
    half = stats.t.ppf(0.975, 4) * d.std(ddof=1) / math.sqrt(5)
    assert e.mean == pytest.approx(0.3) and e.n == 5 and e.agree == 5
    assert e.ci95 == pytest.approx((0.3 - half, 0.3 + half))
    r = d / np.abs(b)
    half_r = stats.t.ppf(0.975, 4) * r.std(ddof=1) / math.sqrt(5)
    assert e.relative.mean == pytest.approx(r.mean())
    assert e.relative.ci95 == pytest.approx((r.mean() - half_r, r.mean() + half_r))
    # A zero reference cannot give a relative effect: left out and counted.
    e = paired_effect([0.1, 0.2, 0.3], +1, references=[1.0, 0.0, 1.0])
    assert e.n == 2 and e.excluded == 1


@pytest.mark.parametrize("direction", [+1, -1])
def test_the_direction_test_is_the_one_sided_t_test(direction):
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = rng.normal(0.02, 0.05, size=rng.integers(3, 12))
        side = "greater" if direction > 0 else "less"
        expected = stats.ttest_1samp(r, 0.0, alternative=side).pvalue
        assert direction_p(r, direction) == pytest.approx(expected, rel=1e-10)
    assert direction_p([0.1], +1) is None
    assert direction_p([0.1, 0.1, 0.1], +1) == 0.0 and direction_p([0.1, 0.1], -1) == 1.0


def test_holms_adjustment_step_down_and_monotone():
    p = [0.01, 0.04, 0.03, 0.005, None]
    # Sorted: 0.005 (x4), 0.01 (x3), 0.03 (x2), 0.04 (x1), each at least the one before.
    assert holm(p) == pytest.approx([0.03, 0.06, 0.06, 0.02, None][:4] + [None])
    assert holm([0.5, 0.9]) == [1.0, 1.0]
    assert holm([]) == [] and holm([None]) == [None]
    assert holm([0.2]) == [0.2]


def _effect(r, direction=+1):
    """An effect whose relative values are r (B = 1 at every start)."""
    return paired_effect(list(r), direction, references=[1.0] * len(r))


def _verdict(r, direction=+1, margin=0.01, paper=None, p=None):
    e = _effect(r, direction)
    if p is None:
        p = e.p_direction
    return comparative_verdict(e, direction, margin, paper, p)[0]


# Relative effects around +20 %, tight; around +0.1 %, tight; straddling zero.
UP = [0.18, 0.22, 0.2, 0.19, 0.21, 0.2]
TINY = [0.001, 0.0012, 0.0008, 0.001, 0.0011]
NOISY = [0.3, -0.5, 0.1, -0.2, 0.2]


@pytest.mark.parametrize(
    "r, direction, paper, verdict",
    [
        ([0.3, 0.5], +1, None, NOT_COMPARABLE),  # fewer than three starts
        ([], +1, None, NOT_COMPARABLE),
        (TINY, +1, 0.59, NEGLIGIBLE),  # inside +-1 %, though it excludes zero
        ([-x for x in TINY], -1, None, NEGLIGIBLE),
        (UP, +1, None, REPRODUCED),  # the direction, no number to compare the size with
        (UP, +1, 0.168, REPRODUCED),  # the interval overlaps [8.4 %, 33.6 %]
        (UP, +1, 0.1, REPRODUCED),  # about [19 %, 21 %] overlaps [5 %, 20 %]
        (UP, +1, 1.70, DIRECTION_ONLY),  # 20 % against 170 %: below [85 %, 340 %]
        (UP, +1, 0.05, DIRECTION_ONLY),  # 20 % against 5 %: above [2.5 %, 10 %]
        ([-x for x in UP], -1, None, REPRODUCED),
        ([-x for x in UP], +1, None, OPPOSITE),  # the interval excludes zero the other way
        (UP, -1, None, OPPOSITE),
        (NOISY, +1, None, INCONCLUSIVE),  # straddles zero
        (NOISY, +1, 0.5, INCONCLUSIVE),
    ],
)
def test_every_branch_of_the_rule(r, direction, paper, verdict):
    assert _verdict(r, direction, paper=paper) == verdict


def test_the_direction_test_decides_with_the_adjusted_p():
    """The same effect: reproduced when the adjusted p passes, inconclusive when Holm's
    adjustment lifts it above ALPHA. (The one-sided test at 5 % is the 90 % interval's:
    here it passes while the two-sided 95 % interval still reaches below zero.)"""
    r = [0.05, 0.01, 0.08, 0.02, 0.04, -0.01]
    e = _effect(r)
    assert e.p_direction < ALPHA and e.relative.ci95[0] < 0
    assert comparative_verdict(e, +1, 0.01, None, e.p_direction)[0] == REPRODUCED
    assert comparative_verdict(e, +1, 0.01, None, 0.2)[0] == INCONCLUSIVE
    assert comparative_verdict(e, +1, 0.01, None, None)[0] == INCONCLUSIVE
    # The margin is the claim's: the effect is negligible only if the whole interval lies
    # inside +-eps (its high end is 6.5 %).
    assert comparative_verdict(e, +1, 0.05, None, e.p_direction)[0] == REPRODUCED
    assert comparative_verdict(e, +1, 0.2, None, e.p_direction)[0] == NEGLIGIBLE


def test_the_factor_against_the_paper():
    e = _effect(UP)
    verdict, k = comparative_verdict(e, +1, 0.01, 1.70, e.p_direction)
    assert verdict == DIRECTION_ONLY and k == pytest.approx(0.2 / 1.70)


def test_the_papers_relative_effects_and_the_margins():
    assert PAPER_RELATIVE["fig2_eta0_rises"] == pytest.approx(1.70, abs=0.005)
    assert PAPER_RELATIVE["fig4_analytic_beats_numeric"] == pytest.approx(0.59, abs=0.005)
    assert PAPER_RELATIVE["fig5_alpha_x"] == pytest.approx(0.168, abs=0.0005)
    assert PAPER_RELATIVE["fig5_alpha_z"] == pytest.approx(0.094, abs=0.0005)
    assert PAPER_RELATIVE["fig5_beta_z"] == pytest.approx(0.097, abs=0.0005)
    for key in ("fig7_tracking_method_1", "fig8_alpha_x", "fig8_beta_z"):
        assert PAPER_RELATIVE[key] is None
    assert (
        MARGINS["fig7_tracking_method_2"] == 0.05 and MARGINS["fig4_analytic_beats_numeric"] == 0.01
    )
    text = rule_text()
    for label in (NOT_COMPARABLE, NEGLIGIBLE, REPRODUCED, DIRECTION_ONLY, OPPOSITE, INCONCLUSIVE):
        assert f"**{label}**" in text
    assert "1 %" in text and "5 %" in text and "+170 %" in text and "+59 %" in text


# --------------------------------------------------- the tracing claims, paired
def _tracking_data(delta_1, delta_2, n=8, spread=0.01, seed=0):
    rng = np.random.default_rng(seed)

    def start(i):
        base = 0.5 + 0.1 * rng.normal()
        return {
            "0": _run(tracking_error_rms_mm=base),
            "1": _run(tracking_error_rms_mm=base + delta_1 + spread * rng.normal()),
            "2": _run(tracking_error_rms_mm=base + delta_2 + spread * rng.normal()),
        }

    return ConditionData(runs=_starts(n, start), bounds=BOUNDS)


def test_tracking_claims_follow_the_paired_differences_not_the_spread_of_starts():
    """Starts differ by 0.1 mm among themselves; methods 1 and 2 by -0.05 mm from method
    0 at each start: the pairs decide."""
    c = _claims(_tracking_data(-0.05, +0.05))
    assert c["fig7_tracking_method_1"].verdict == REPRODUCED  # -10 %, beyond eps = 5 %
    assert c["fig7_tracking_method_2"].verdict == OPPOSITE
    e = c["fig7_tracking_method_1"].effect
    assert e.n == 8 and e.agree == 8 and e.ci95[1] < 0 and e.relative.ci95[1] < -0.05
    # Within +-1 % of method 0, tightly: evidence of no effect, not "inconclusive".
    assert (
        _claims(_tracking_data(-0.002, 0.002, spread=0.001))["fig7_tracking_method_1"].verdict
        == NEGLIGIBLE
    )
    assert (
        _claims(_tracking_data(0.0, 0.0, spread=0.05))["fig7_tracking_method_1"].verdict
        == INCONCLUSIVE
    )


def test_runs_that_fell_back_or_did_not_complete_are_never_used():
    data = _tracking_data(-0.05, -0.05)
    data.runs[0]["1"]["fallback_ticks"] = 3
    data.runs[1]["0"]["complete"] = False
    data.runs[2]["2"] = None  # failed
    c = _claims(data)
    assert c["fig7_tracking_method_1"].effect.n == 6
    assert c["fig7_tracking_method_1"].effect.excluded == 2
    assert c["fig7_tracking_method_2"].effect.n == 6
    assert "left out" in c["fig7_tracking_method_1"].ours
    # When too few are left, the claim cannot be judged.
    for start in data.runs[3:]:
        start["0"]["fallback_ticks"] = 1
    assert _claims(data)["fig7_tracking_method_1"].verdict == NOT_COMPARABLE


@pytest.mark.parametrize(
    "alpha_delta, beta_delta, alpha_verdict, beta_verdict",
    [
        (+0.01, -0.04, REPRODUCED, REPRODUCED),
        (-0.01, +0.04, OPPOSITE, OPPOSITE),
        (+0.001, -0.004, NEGLIGIBLE, NEGLIGIBLE),
    ],
)
def test_fig8_ratios_of_method_2_against_method_1(
    alpha_delta, beta_delta, alpha_verdict, beta_verdict
):
    rng = np.random.default_rng(1)

    def start(i):
        a, b = 0.45 + 0.05 * rng.normal(), 1.7 + 0.1 * rng.normal()
        return {
            "1": _run(alpha_x_mean=a, beta_z_mean=b),
            "2": _run(
                alpha_x_mean=a + alpha_delta + 1e-3 * rng.normal(),
                beta_z_mean=b + beta_delta + 1e-3 * rng.normal(),
            ),
            "0": _run(),
        }

    c = _claims(ConditionData(runs=_starts(10, start), bounds=BOUNDS))
    assert c["fig8_alpha_x"].verdict == alpha_verdict
    assert c["fig8_beta_z"].verdict == beta_verdict


@pytest.mark.parametrize(
    "ratios, verdict",
    [
        ([0.14, 0.15, 0.16, 0.15, 0.15], HOLDS),  # interval inside [0.10, 0.20]
        ([0.04, 0.05, 0.045, 0.05, 0.047], FAILS),  # entirely below it
        ([0.05, 0.25, 0.10, 0.20, 0.30], INCONCLUSIVE),
        ([0.15, 0.15], NOT_COMPARABLE),
    ],
)
def test_fig8_weight_ratio_against_its_reading(ratios, verdict):
    data = ConditionData(
        runs=[{"2": _run(w_beta_over_w_alpha_mean=r)} for r in ratios], bounds=BOUNDS
    )
    assert _claims(data)["fig8_weight_ratio"].verdict == verdict


def test_bounds_count_every_run_and_judge_inside_starts_on_their_recovery():
    ok = ConditionData(runs=[{k: _run() for k in "012"} for _ in range(4)], bounds=BOUNDS)
    assert _claims(ok)["fig7_bounds_hold"].verdict == HOLDS
    # An undershoot within the solver's tolerance still holds; beyond it, it does not.
    ok.runs[0]["1"]["eta2_min"] = 0.866 - 0.5e-4
    assert _claims(ok)["fig7_bounds_hold"].verdict == HOLDS
    ok.runs[0]["1"]["eta2_min"] = 0.866 - 2e-4
    c = _claims(ok)["fig7_bounds_hold"]
    assert c.verdict == FAILS and "11 of 12 runs" in c.ours
    # A start inside the singular region: judged on its final eta0.
    inside = ConditionData(runs=[{k: _run() for k in "012"} for _ in range(4)], bounds=BOUNDS)
    inside.runs[2]["0"] |= {"eta0_initial": 0.01, "eta0_min": 0.01, "eta0_final": 0.03}
    assert _claims(inside)["fig7_bounds_hold"].verdict == HOLDS
    inside.runs[2]["0"]["eta0_final"] = 0.02
    assert _claims(inside)["fig7_bounds_hold"].verdict == FAILS


# ------------------------------------------------------------ the static claims
STATIC = (
    "fig2_eta0_rises",
    "fig4_analytic_beats_numeric",
    "fig5_alpha_x",
    "fig5_alpha_z",
    "fig5_beta_z",
)


def test_static_claims_from_climbs_of_many_starts():
    # The paper's sizes: eta0 0.11 -> 0.26 (+136 %; paper +170 %), the numeric optimum
    # 0.08 below (+44 %; paper +59 %), the direct climbs +12 % (paper +9.4 ... +16.8 %).
    paper_like = ConditionData(
        climbs=[_climbs(0.15 + 0.002 * i, 0.08 + 0.001 * i, 0.12 + 0.002 * i) for i in range(6)],
        bounds=BOUNDS,
    )
    c = _claims(paper_like)
    for key in STATIC:
        assert c[key].verdict == REPRODUCED, key
        assert c[key].effect.n == 6 and c[key].paper_relative == PAPER_RELATIVE[key]
    # Our sizes: eta0 +10 %, a numeric gap of 0.01 % of eta0 (Fig. 4 negligible), the
    # direct climbs +50 % (three to five times the paper's).
    ours = ConditionData(
        climbs=[_climbs(0.011 + 1e-4 * i, 1e-5 + 1e-6 * i, 0.5 + 0.01 * i) for i in range(6)],
        bounds=BOUNDS,
    )
    c = _claims(ours)
    assert c["fig2_eta0_rises"].verdict == DIRECTION_ONLY
    assert c["fig2_eta0_rises"].factor == pytest.approx(
        0.1 / PAPER_RELATIVE["fig2_eta0_rises"], rel=0.1
    )
    assert "×" in c["fig2_eta0_rises"].ours
    assert c["fig4_analytic_beats_numeric"].verdict == NEGLIGIBLE
    for key in ("fig5_alpha_x", "fig5_alpha_z", "fig5_beta_z"):
        assert c[key].verdict == DIRECTION_ONLY, key
    fails = ConditionData(
        climbs=[_climbs(0.01, -0.02 - 1e-3 * i, -0.05 - 1e-3 * i) for i in range(6)],
        bounds=BOUNDS,
    )
    c = _claims(fails)
    for key in ("fig4_analytic_beats_numeric", "fig5_alpha_x", "fig5_alpha_z", "fig5_beta_z"):
        assert c[key].verdict == OPPOSITE, key


def test_holm_over_the_claims_of_a_condition():
    """The three Fig. 5 claims at one-sided p = 0.02 each alone, beside two strong ones:
    after Holm's adjustment over the condition's five (x3 for the third smallest) none of
    the three passes, so each is inconclusive where alone it would be reproduced."""
    z = np.array([-1.5, -0.5, 0.5, 1.5])
    z /= z.std(ddof=1)
    t = stats.t.isf(0.02, 3)
    gains = 0.12 + (2 * 0.12 / t) * z  # mean 12 %, t statistic t
    climbs = [_climbs(0.15 + 0.001 * i, 0.08 + 0.001 * i, g) for i, g in enumerate(gains)]
    c = _claims(ConditionData(climbs=climbs, bounds=BOUNDS))
    raw = {k: c[k].effect.p_direction for k in STATIC}
    adjusted = {k: c[k].p_adjusted for k in STATIC}
    assert adjusted == pytest.approx(dict(zip(STATIC, holm([raw[k] for k in STATIC]), strict=True)))
    for k in STATIC:
        assert adjusted[k] >= raw[k]
    alone = [k for k in STATIC if raw[k] < ALPHA]
    lifted = [k for k in alone if adjusted[k] >= ALPHA]
    assert lifted, (raw, adjusted)  # the data are built so that Holm changes the test
    for k in lifted:
        assert c[k].verdict == INCONCLUSIVE, (k, c[k].verdict)
        assert comparative_verdict(c[k].effect, +1, c[k].margin, None, raw[k])[0] == REPRODUCED


def test_every_claim_in_json_carries_the_rules_fields():
    data = _tracking_data(-0.05, +0.05)
    data.climbs = [_climbs(0.15 + 0.002 * i, 0.08, 0.12 + 0.002 * i) for i in range(6)]
    data.formulation = "force"
    claims = [json.loads(json.dumps(c.to_json())) for c in evaluate_claims(data)]
    assert len(claims) == 11
    for c in claims:
        assert {
            "verdict",
            "effect",
            "paper_relative",
            "margin",
            "p_adjusted",
            "formulation",
        } <= set(c), c["key"]
        assert c["formulation"] == "force"
        if c["key"] != "fig7_bounds_hold":
            assert {"mean", "ci95"} <= set(c["effect"]["relative"]), c["key"]
        if c["kind"] == "comparative":
            assert c["margin"] == MARGINS[c["key"]] and c["p_adjusted"] is not None
    assert claims[1]["paper_relative"] == pytest.approx(0.587, abs=1e-3)


def test_a_climb_stopped_at_its_cap_is_reported():
    data = ConditionData(climbs=[_climbs(0.01, 1e-3, 0.02, capped=True) for _ in range(4)])
    reason = _claims(data)["fig5_alpha_z"].reason
    assert "4 of the climbs stopped at their iteration cap" in reason  # its own, per start
    assert "iteration cap" not in _claims(data)["fig4_analytic_beats_numeric"].reason


def test_the_direction_test_is_on_the_differences_not_on_r():
    """Fig. 2's shape: eta0 rises at every start by about 0.05, from 0.1 or, at two starts
    inside the singular region, from 0.003 (r = +1700 %). The t-test of r would not pass
    (its spread); the paired test of the differences does."""
    d = [0.05, 0.055, 0.045, 0.05, 0.052, 0.048, 0.05, 0.051, 0.049, 0.05]
    b = [0.1] * 8 + [0.003, 0.003]
    e = paired_effect(d, +1, references=b)
    r = np.asarray(d) / np.asarray(b)
    assert direction_p(r, +1) > 0.05 and e.p_direction < 1e-9
    assert comparative_verdict(e, +1, 0.01, None, e.p_direction)[0] == REPRODUCED
