"""The verdict rule (experiments.claims) on constructed data: every branch of
the rule, the paired-starts path of every claim, and runs that must not be used."""

import math

import numpy as np
import pytest
from scipy import stats

from redres.experiments.claims import (
    FAILS,
    HOLDS,
    INCONCLUSIVE,
    NOT_COMPARABLE,
    ConditionData,
    evaluate_claims,
    paired_effect,
    verdict_of,
)

BOUNDS = {"b0": 0.03, "b2": 0.866, "tolerance_eta0": 1e-4, "tolerance_eta2": 1e-4}


def _run(**kw) -> dict:
    """A run's metrics (compare.STARTS_METRICS), defaults in range and usable."""
    run = {
        "tracking_error_rms_mm": 0.5,
        "tracking_error_max_mm": 0.7,
        "tracking_error_after_settle_rms_mm": 0.5,
        "eta0_initial": 0.1,
        "eta0_min": 0.09,
        "eta2_min": 0.95,
        "eta0_final": 0.1,
        "eta2_final": 0.99,
        "nu1_norm_max": 1e-5,
        "alpha_x_mean": 0.45,
        "beta_z_mean": 1.7,
        "gamma_x_mean": 2.2,
        "gamma_z_mean": 0.6,
        "cos_phi_mean": 0.85,
        "w_beta_over_w_alpha_mean": 0.15,
        "fallback_ticks": 0,
        "complete": True,
    }
    return run | kw


def _starts(n: int, per_start) -> list[dict]:
    """``per_start(i) -> {method: run}`` for n starts."""
    return [per_start(i) for i in range(n)]


def _climb(measure, initial, final, stopped="no_improvement"):
    values = {"eta0": 0.11, "alpha_x": 0.34, "alpha_z": 0.69, "beta_z": 1.72}
    return {
        "measure": measure,
        "initial": values | {measure: initial},
        "final": values | final,
        "iterations": 100,
        "stopped_because": stopped,
    }


def _climbs(eta0_gain, numeric_gap, direct_gain, capped=False):
    """One start's five climbs: eta0 rises by eta0_gain, the numeric climb ends
    numeric_gap below the analytic one, each direct climb direct_gain above the eta0
    optimum's value of its measure."""
    at_optimum = {"eta0": 0.11 + eta0_gain, "alpha_x": 0.34, "alpha_z": 0.69, "beta_z": 1.72}
    out = {
        "eta0_analytic": _climb("eta0", 0.11, at_optimum),
        "eta0_numeric": _climb(
            "eta0", 0.11, at_optimum | {"eta0": at_optimum["eta0"] - numeric_gap}
        ),
    }
    for name in ("alpha_x", "alpha_z", "beta_z"):
        final = at_optimum | {name: at_optimum[name] + direct_gain}
        out[f"{name}_analytic"] = _climb(
            name, at_optimum[name], final, "max_iterations" if capped else "no_improvement"
        )
    return out


def _claims(data: ConditionData) -> dict:
    return {c.key: c for c in evaluate_claims(data)}


# ------------------------------------------------------------------- the rule
def test_the_interval_is_students_t_with_the_sample_std():
    d = np.array([0.3, 0.5, 0.1, 0.4, 0.2])
    e = paired_effect(d, +1)
    half = stats.t.ppf(0.975, 4) * d.std(ddof=1) / math.sqrt(5)
    assert e.mean == pytest.approx(0.3) and e.n == 5 and e.agree == 5
    assert e.ci95 == pytest.approx((0.3 - half, 0.3 + half))


@pytest.mark.parametrize(
    "diffs, direction, verdict",
    [
        ([0.3, 0.5, 0.1, 0.4, 0.2], +1, HOLDS),  # the interval above zero
        ([0.3, 0.5, 0.1, 0.4, 0.2], -1, FAILS),  # above zero, the paper says below
        ([-0.3, -0.5, -0.1, -0.4], -1, HOLDS),
        ([0.3, -0.5, 0.1, -0.2, 0.2], +1, INCONCLUSIVE),  # the interval straddles zero
        ([0.3, 0.5], +1, NOT_COMPARABLE),  # fewer than three starts
        ([], +1, NOT_COMPARABLE),
    ],
)
def test_every_branch_of_the_rule(diffs, direction, verdict):
    assert verdict_of(paired_effect(diffs, direction), direction) == verdict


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
    assert c["fig7_tracking_method_1"].verdict == HOLDS
    assert c["fig7_tracking_method_2"].verdict == FAILS
    e = c["fig7_tracking_method_1"].effect
    assert e.n == 8 and e.agree == 8 and e.ci95[1] < 0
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
    [(+0.01, -0.02, HOLDS, HOLDS), (-0.01, +0.02, FAILS, FAILS)],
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
def test_static_claims_from_climbs_of_many_starts():
    holds = ConditionData(
        climbs=[_climbs(0.01 + 0.001 * i, 1e-3, 0.02) for i in range(6)], bounds=BOUNDS
    )
    c = _claims(holds)
    for key in ("fig2_eta0_rises", "fig4_analytic_beats_numeric", "fig5_alpha_x",
                "fig5_alpha_z", "fig5_beta_z"):  # fmt: skip
        assert c[key].verdict == HOLDS, key
        assert c[key].effect.n == 6
    fails = ConditionData(
        climbs=[_climbs(0.01, -1e-3 - 1e-4 * i, -0.02 - 1e-3 * i) for i in range(6)],
        bounds=BOUNDS,
    )
    c = _claims(fails)
    for key in ("fig4_analytic_beats_numeric", "fig5_alpha_x", "fig5_alpha_z", "fig5_beta_z"):
        assert c[key].verdict == FAILS, key


def test_a_climb_stopped_at_its_cap_is_reported():
    data = ConditionData(climbs=[_climbs(0.01, 1e-3, 0.02, capped=True) for _ in range(4)])
    reason = _claims(data)["fig5_alpha_z"].reason
    assert "4 of the climbs stopped at their iteration cap" in reason  # its own, per start
    assert "iteration cap" not in _claims(data)["fig4_analytic_beats_numeric"].reason
