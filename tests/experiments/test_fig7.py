"""Fig. 7 where posture could matter (experiments.reproduce.fig7): the conditions
as planned (nothing is run), the tool started off the curve, the plain-words paragraph on
synthetic verdicts, the bounds' tolerance on runs of the default reproduction, and the
plan's cost estimate."""

import dataclasses
import json

import numpy as np
import pytest
from helpers import DATA as TEST_DATA
from plans import FAKE_CALIBRATION, planned_jobs

from redres.diagrams.arm import arm_kinematics
from redres.diagrams.config import Config, ConfigError
from redres.diagrams.reference import resolve_reference
from redres.experiments.engine import ClimbJob, TraceJob
from redres.experiments.reproduce import cost as reproduce_cost
from redres.experiments.reproduce import fig7, judge
from redres.experiments.reproduce import settings as reproduce_settings
from redres.experiments.reproduce.claims import (
    DIRECTION_ONLY,
    INCONCLUSIVE,
    NEGLIGIBLE,
    NOT_REPRODUCED,
    OPPOSITE,
    REPRODUCED,
    ConditionData,
    claim_fig7_bounds_hold,
)
from redres.experiments.reproduce.fig7 import TOOL_OFFSET
from redres.experiments.sweep import apply_overrides

DATA = TEST_DATA / "fig7_bounds_runs.json"


def _plan(settings, tmp_path, monkeypatch) -> list:
    return planned_jobs(monkeypatch, tmp_path / "rep", settings, calibration=FAKE_CALIBRATION)


SMALL = reproduce_settings.ReproduceSettings(
    starts=2,
    starts_duration=1.0,
    climb_starts=1,
    climb_iterations=10,
    condition_starts=2,
    grid={},
    paper_start=False,
    measure_points=(),
    precise_solver=False,
    fig7_grid={
        TOOL_OFFSET: [5.0],
        "controller.k1": [20.0],
        "controller.b0": [0.06],
        "controller.feedforward": [True],
        "simulation.mode": ["dynamic"],
    },
    fig7_factorial={"controller.w1": [1e3, 1e5], "controller.w_alpha": [20.0, 2000.0]},
    condition_duration=0.5,
)


# ------------------------------------------------------------------ planning
def test_the_conditions_are_planned_with_their_overrides_and_duration(tmp_path, monkeypatch):
    jobs = _plan(SMALL, tmp_path, monkeypatch)
    traces = [j for j in jobs if isinstance(j, TraceJob)]
    by_folder: dict[str, list] = {}
    for j in traces:
        if "conditions" in j.out.parts:
            by_folder.setdefault(j.out.parts[j.out.parts.index("conditions") + 1], []).append(j)
    expected = {
        "base",  # the study's own base runs, at the conditions' duration
        "tool_offset_mm_5",
        "k1_20",
        "b0_0.06",
        "feedforward_True",
        "mode_dynamic",
        "w1_1000__w_alpha_20",
        "w1_1000__w_alpha_2000",
        "w1_100000__w_alpha_20",
        "w1_100000__w_alpha_2000",
    }
    assert set(by_folder) == expected
    for folder, js in by_folder.items():
        assert len(js) == 2 * 3, folder  # condition_starts x methods 0, 1, 2
        assert {j.config.controller.method for j in js} == {0, 1, 2}
        assert all(j.config.simulation.duration == 0.5 for j in js), folder
    c = {f: js[0].config for f, js in by_folder.items()}
    assert c["k1_20"].controller.k1 == 20.0
    assert c["b0_0.06"].controller.b0 == 0.06
    assert c["feedforward_True"].controller.feedforward is True
    assert c["mode_dynamic"].simulation.mode == "dynamic"
    assert (
        c["w1_100000__w_alpha_20"].controller.w1,
        c["w1_100000__w_alpha_20"].controller.w_alpha,
    ) == (1e5, 20.0)
    assert (
        c["base"].controller.k1 == Config().controller.k1 and not c["base"].controller.feedforward
    )
    # The main starts keep their duration.
    starts = [j for j in traces if "starts" in j.out.parts]
    assert starts and all(j.config.simulation.duration == 1.0 for j in starts)
    # The transient: the same starts, the tool 5 mm off the curve's start.
    kin = arm_kinematics(Config())
    base = {j.out.parent.name: j for j in by_folder["base"] if j.config.controller.method == 0}
    for j in by_folder["tool_offset_mm_5"]:
        q, q_base = (
            j.config.arm.initial_positions,
            base[j.out.parent.name].config.arm.initial_positions,
        )
        p, p0 = kin.evaluate(np.array(q)).p_WT, kin.evaluate(np.array(q_base)).p_WT
        assert abs(np.linalg.norm(p - p0) - 5e-3) < 1e-8
    # Nothing climbs in these conditions (the climbs are Figs. 2, 4, 5's).
    climbs = [j for j in jobs if isinstance(j, ClimbJob)]
    assert not any("conditions" in j.out.parts for j in climbs)


def test_without_a_condition_duration_the_base_runs_serve_the_study(tmp_path, monkeypatch):
    settings = dataclasses.replace(
        SMALL, condition_duration=None, fig7_factorial={}, starts_duration=20.0
    )
    jobs = _plan(settings, tmp_path, monkeypatch)
    durations: dict[str, set] = {}
    for j in jobs:
        if isinstance(j, TraceJob) and "conditions" in j.out.parts:
            folder = j.out.parts[j.out.parts.index("conditions") + 1]
            durations.setdefault(folder, set()).add(j.config.simulation.duration)
    assert "base" not in durations
    # The transient runs TRANSIENT_S = 10 s, every other condition the starts' 20 s.
    assert durations.pop("tool_offset_mm_5") == {fig7.TRANSIENT_S} == {10.0}
    assert all(d == {20.0} for d in durations.values()), durations


def test_the_study_reads_its_own_base_runs():
    d = {"runs": {"base": ["long"], reproduce_settings.STUDY_BASE: ["short"]}}
    assert judge.study_runs(d, "base") == ["short"]
    assert judge.study_runs({"runs": {"base": ["long"]}}, "base") == ["long"]
    assert judge.study_runs(d, reproduce_settings.STUDY_BASE) == ["short"]


def test_full_and_default_settings():
    assert set(reproduce_settings.FULL.fig7_grid) == set(fig7.FIG7_KEYS)
    assert set(reproduce_settings.FULL.fig7_factorial) == {"controller.w1", "controller.w_alpha"}
    assert reproduce_settings.FULL.condition_duration == pytest.approx(628.3 / 3, abs=0.1)
    assert reproduce_settings.DEFAULT.fig7_grid == {TOOL_OFFSET: [5.0]}
    assert reproduce_settings.DEFAULT.condition_duration is None
    names = fig7.fig7_conditions({}, reproduce_settings.FULL.fig7_factorial)
    assert len(names) == 4 and all(len(p) == 2 for p in names.values())


# ------------------------------------------------------------------ the tool off the curve
def test_offset_start_moves_the_tool_across_the_curve_and_keeps_its_orientation():
    config = Config()
    kin = arm_kinematics(config)
    q0 = np.array(config.arm.initial_positions)
    r0 = kin.evaluate(q0)
    ref = resolve_reference(config).point(0.0)
    for mm in (1.0, 5.0, 20.0):
        q = fig7.offset_start(config, q0, 1e-3 * mm)
        r = kin.evaluate(q)
        d = r.p_WT - r0.p_WT
        assert abs(np.linalg.norm(d) - 1e-3 * mm) < 1e-9
        assert abs(d @ ref.z_C) < 1e-9  # in the plate's plane
        assert abs(d @ ref.v_WC) < 1e-9 * np.linalg.norm(ref.v_WC)  # across the tangent
        assert np.abs(r.R_WT - r0.R_WT).max() < 1e-9
        assert kin.within_limits(q)


def test_a_bad_offset_is_a_config_error():
    config = Config()
    q0 = np.array(config.arm.initial_positions)
    for bad in (0.0, -1.0, 150.0, "5"):
        with pytest.raises(ConfigError, match="start.tool_offset_mm"):
            fig7.condition_starts(config, {TOOL_OFFSET: bad}, [q0])
    with pytest.raises(ConfigError, match="start.tool_offset_mm = 2000"):
        fig7.offset_start(config, q0, 2.0)  # 2 m: out of reach
    assert fig7.condition_starts(config, {"controller.k1": 1.0}, [q0])[0] is q0


# ------------------------------------------------------------------ the paragraph
def _study(verdicts1: dict, verdicts2: dict, conditions: dict) -> dict:
    def claim(verdicts):
        return {
            "verdicts": verdicts,
            "effects": {
                n: {
                    "mean": 0.01,
                    "ci95": [0.0, 0.02],
                    "n": 6,
                    "agree": 3,
                    "relative": {
                        "mean": -0.12 if v == REPRODUCED else 0.01,
                        "ci95": [-0.2, -0.04] if v == REPRODUCED else [-0.01, 0.03],
                    },
                }
                for n, v in verdicts.items()
            },
        }

    return {
        "conditions": {
            "claims": {
                "fig7_tracking_method_1": claim(verdicts1),
                "fig7_tracking_method_2": claim(verdicts2),
            }
        },
        "data": {"conditions": conditions},
    }


CONDITIONS = {
    "base": {},
    "w1=1000": {"controller.w1": 1e3},
    "tool_offset_mm=5": {TOOL_OFFSET: 5.0},
    "mode=dynamic": {"simulation.mode": "dynamic"},
    "w1=1000, w_alpha=2000": {"controller.w1": 1e3, "controller.w_alpha": 2000.0},
}


def test_the_paragraph_when_every_condition_is_negligible():
    v = {n: NEGLIGIBLE for n in CONDITIONS}
    (text,) = fig7.fig7_paragraph(_study(v, v, CONDITIONS))
    assert "Method 1 tracks within ±5 % of method 0's rms in all 5 conditions" in text
    assert "Method 2 tracks within" in text
    assert "no condition of this study reproduces Fig. 7's claim" in text
    assert "tool_offset_mm=5; mode=dynamic; w1=1000, w_alpha=2000" in text
    assert "were not run" not in text


def test_the_paragraph_names_where_the_claim_is_reproduced_and_where_it_is_opposite():
    v1 = {n: NEGLIGIBLE for n in CONDITIONS} | {"tool_offset_mm=5": REPRODUCED, "w1=1000": OPPOSITE}
    v2 = {n: NEGLIGIBLE for n in CONDITIONS} | {
        "mode=dynamic": DIRECTION_ONLY,
        "base": INCONCLUSIVE,
    }
    (text,) = fig7.fig7_paragraph(_study(v1, v2, CONDITIONS))
    assert (
        "Method 1 tracks better than method 0 (reproduced) in 1 of 5: tool_offset_mm=5 (-12 %"
        in text
    )
    assert "tracks worse than method 0 (opposite) in 1 of 5: w1=1000" in text
    assert (
        "Method 2 tracks better, by another size than the paper's (direction only) in 1 of 5: "
        "mode=dynamic" in text
    )
    assert "is undecided (inconclusive) in 1 of 5: base" in text
    assert "(negligible) in 3 of 5: base; mode=dynamic; w1=1000, w_alpha=2000." in text
    assert "supported only in: mode=dynamic; tool_offset_mm=5 (2 of them where posture" in text
    assert "no condition of this study reproduces" not in text


def test_the_paragraph_says_when_the_posture_conditions_did_not_run():
    conditions = {"base": {}, "w1=1000": {"controller.w1": 1e3}}
    v = {n: NEGLIGIBLE for n in conditions}
    (text,) = fig7.fig7_paragraph(_study(v, v, conditions))
    assert "were not run here" in text and "--full" in text
    assert "(not run)" in text


# ------------------------------------------------------------------ the bounds' tolerance
def _bounds_verdicts(tolerance):
    """fig7_bounds_hold per condition of the default reproduction's runs."""
    data = json.loads(DATA.read_text())
    out = {}
    for name, c in data["conditions"].items():
        config = apply_overrides(Config(), c["params"])
        claim = claim_fig7_bounds_hold(ConditionData(c["runs"], [], tolerance(config)))
        out[name] = claim.verdict
    return out


def _old_tolerance(config):
    c = config.controller
    return {
        "b0": c.b0,
        "b2": c.b2,
        "tolerance_eta0": c.solver.eps_abs / c.k0,
        "tolerance_eta2": c.solver.eps_abs / c.k2,
    }


def test_the_derived_tolerance_judges_the_default_and_the_precise_solver_alike():
    new = _bounds_verdicts(fig7.bounds_tolerances)
    assert new["base"] == new["solver=precise"] == REPRODUCED
    # The undershoot comes from the slack (it scales with Q): within the derived tolerance.
    assert new["joint_velocity_weight=10000"] == new["joint_velocity_weight=100"] == REPRODUCED
    # The tolerance of eps_abs / k alone made both of these fail (the test can fail).
    old = _bounds_verdicts(_old_tolerance)
    assert old["solver=precise"] == NOT_REPRODUCED and old["base"] == REPRODUCED
    assert old["joint_velocity_weight=10000"] == NOT_REPRODUCED


def test_the_derived_tolerance_still_fails_a_real_violation():
    data = json.loads(DATA.read_text())["conditions"]["base"]
    runs = json.loads(json.dumps(data["runs"]))
    runs[2]["1"]["eta0_min"] = 0.03 - 1e-3  # a millimetre-scale breach of b0 = 0.03
    claim = claim_fig7_bounds_hold(ConditionData(runs, [], fig7.bounds_tolerances(Config())))
    assert claim.verdict == NOT_REPRODUCED


def test_the_slack_share_against_the_qp_it_comes_from():
    """min q |x - x_nom|^2 + w nu^2 s.t. g^T x + nu = d, solved as a linear system, leaves
    nu = rho (d - g^T x_nom) with rho = q / (q + w |g|^2)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        n = 7
        g, x_nom = rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.05
        q, w, d = 10 ** rng.uniform(1, 4), 10 ** rng.uniform(4, 9), rng.normal() * 0.03
        # KKT of the equality-constrained QP in (x, nu, lambda).
        K = np.zeros((n + 2, n + 2))
        K[:n, :n] = 2 * q * np.eye(n)
        K[n, n] = 2 * w
        K[:n, n + 1] = K[n + 1, :n] = g
        K[n, n + 1] = K[n + 1, n] = 1.0
        rhs = np.concatenate([2 * q * x_nom, [0.0, d]])
        nu = np.linalg.solve(K, rhs)[n]
        rho = fig7._row(0.0, 1.0, 1.0, q, w, g @ g, 0.0, 0.0)["rho"]
        assert nu == pytest.approx(rho * (d - g @ x_nom), rel=1e-9, abs=1e-15)


def test_the_tolerance_terms():
    b = fig7.bounds_tolerances(Config(), grad_sq=(7e-3, 0.5))
    d = b["derivation"]["eta0"]
    c = Config().controller
    rho = 1000.0 / (1000.0 + 1e8 * 7e-3)
    assert d["rho"] == pytest.approx(rho)
    assert d["solver"] == pytest.approx(c.solver.eps_abs / c.k0)
    assert d["slack"] == pytest.approx(rho * c.b0 / (1 - rho))
    assert d["tick"] == pytest.approx(c.b0 * b["derivation"]["omega_rad_s"] * 0.005 / 2)
    assert b["tolerance_eta0"] == pytest.approx(d["solver"] + d["slack"] + d["tick"])
    precise = apply_overrides(Config(), reproduce_settings.PRECISE_SOLVER)
    p = fig7.bounds_tolerances(precise, grad_sq=(7e-3, 0.5))["derivation"]["eta0"]
    assert p["slack"] == d["slack"] and p["solver"] == pytest.approx(1e-7)
    assert "eta0:" in fig7.tolerance_text(b) and "slack" in fig7.tolerance_text(b)


def test_grad_sq_near_the_bound_is_the_pr2s():
    g0, g2 = fig7.grad_sq_near_bound(Config())
    assert 1e-3 < g0 < 7e-3  # the 10th percentile; the controller's comment says ~7e-3
    assert 0.05 < g2 < 0.5


# ------------------------------------------------------------------ the cost estimate
def test_the_estimate_counts_every_planned_job_and_grows_with_the_duration(tmp_path, monkeypatch):
    jobs = _plan(SMALL, tmp_path, monkeypatch)
    e = reproduce_cost.estimate(jobs)
    assert e["jobs"] == len(jobs) == sum(e["counts"].values())
    assert e["counts"]["paper's methods, dynamic"] == 2 * 3
    assert e["wall_s"] == pytest.approx(sum(e["cpu_s_by_kind"].values()) / 2, rel=1e-3)
    longer = reproduce_cost.estimate(
        _plan(dataclasses.replace(SMALL, condition_duration=0.9), tmp_path / "b", monkeypatch)
    )
    assert longer["wall_s"] > e["wall_s"]
    assert "Estimated before running" in reproduce_cost.estimate_text(e)


def test_the_committed_full_run_costs_its_time_by_construction():
    k = reproduce_cost.KINEMATIC_S_PER_S * 628.3
    runs = 483 * k + 21 * reproduce_cost.DIFFIK_S_PER_S * 628.3
    assert (runs + 659 * reproduce_cost.JOB_S) / 2 == pytest.approx(5523.31, rel=1e-6)
    assert reproduce_cost.JOB_S == pytest.approx(1.336, abs=1e-3)


@pytest.mark.slow
def test_full_is_sized_to_about_two_hours(tmp_path, monkeypatch):
    e = reproduce_cost.estimate(_plan(reproduce_settings.FULL, tmp_path, monkeypatch))
    assert 1.0 * 3600 < e["wall_s"] < 2.1 * 3600
    whole = reproduce_cost.estimate(
        _plan(
            dataclasses.replace(reproduce_settings.FULL, condition_duration=None),
            tmp_path / "w",
            monkeypatch,
        )
    )
    assert whole["wall_s"] > 2.5 * 3600  # the whole curve in every condition would not fit
