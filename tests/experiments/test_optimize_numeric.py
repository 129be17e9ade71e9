"""The readings of Fig. 4's numeric method (``redres optimize --numeric-method``): the
fixed-length steps, the coordinate search, each holding the tool and improving its
measure, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from redres.diagrams.arm import arm_kinematics, start_posture
from redres.diagrams.config import Config
from redres.experiments import optimize as o
from redres.systems.measure_point import resolve_measure_point


@pytest.fixture(scope="module")
def start():
    config = Config()
    kin = arm_kinematics(config)
    q0 = start_posture(config, kin)
    x_C, z_C = o.task_directions(config)
    return kin, q0, x_C, z_C


def _tool_moved(kin, q, q0) -> float:
    return float(np.linalg.norm(kin.evaluate(q).p_WT - kin.evaluate(q0).p_WT))


@pytest.mark.parametrize("measure", ["eta0", "alpha_x"])
def test_a_fixed_step_has_length_delta_theta_along_the_numeric_gradient(start, measure):
    kin, q0, x_C, z_C = start
    one = o.fixed_step_climb(kin, q0, x_C, z_C, measure, step=0.01, max_iterations=1)
    dq = one.final_positions - q0
    # 0.01 rad, up to the re-projection of the tool (second order in the step).
    assert np.linalg.norm(dq) == pytest.approx(0.01, rel=1e-3)
    assert _tool_moved(kin, one.final_positions, q0) < 1e-9
    assert one.final[measure] > one.initial[measure]
    # Along the forward-difference gradient, as far as holding the tool allows.
    g = o.numeric_gradient(kin, q0, measure, x_C, z_C, 0.01)
    assert dq @ g > 0
    assert one.numeric_method == "fixed_step" and one.gradient == "numeric"


def test_the_fixed_step_climb_stops_when_a_step_no_longer_improves(start):
    kin, q0, x_C, z_C = start
    r = o.fixed_step_climb(kin, q0, x_C, z_C, "eta0", step=0.01, max_iterations=2000)
    assert r.stopped_because == "no_improvement"
    assert all(b > a for a, b in zip(r.history, r.history[1:], strict=False))
    assert r.tool_displacement_m < 1e-9
    # The next step (the one that was not taken) does not improve eta0.
    again = o.fixed_step_climb(kin, r.final_positions, x_C, z_C, "eta0", max_iterations=5)
    assert again.iterations == 1 and again.final["eta0"] == r.final["eta0"]


def test_a_coordinate_move_changes_one_joint_by_delta_theta_and_holds_the_tool(start):
    kin, q0, x_C, z_C = start
    one = o.coordinate_search(kin, q0, x_C, z_C, "eta0", step=0.01, max_iterations=1)
    dq = one.final_positions - q0
    assert one.final["eta0"] > one.initial["eta0"]
    assert _tool_moved(kin, one.final_positions, q0) <= 1e-10
    # The moved joint is the one changed by exactly +-0.01 rad (the others re-project).
    assert np.any(np.isclose(np.abs(dq), 0.01, rtol=0, atol=1e-15))
    assert one.numeric_method == "coordinate"


def test_the_coordinate_search_ends_where_no_single_joint_move_improves(start):
    kin, q0, x_C, z_C = start
    r = o.coordinate_search(kin, q0, x_C, z_C, "beta_z", step=0.01, max_iterations=3000)
    assert r.stopped_because == "no_improvement" and r.final["beta_z"] > r.initial["beta_z"]
    q, p0 = r.final_positions, kin.evaluate(q0).p_WT
    best = r.final["beta_z"]
    for i in range(q.size):
        for sign in (1.0, -1.0):
            c = q.copy()
            c[i] += sign * 0.01
            c = o._reproject(kin, c, p0, i)
            if c is not None and kin.within_limits(c, tolerance=-0.02):  # the margin
                assert o.measure_values(kin, c, x_C, z_C)["beta_z"] <= best + 1e-15


def test_the_climbs_take_the_measures_at_the_measure_point(start):
    kin, q0, x_C, z_C = start
    point = resolve_measure_point(kin, "l_wrist_roll_link")
    at_tool = o.measure_values(kin, q0, x_C, z_C)
    at_wrist = o.measure_values(kin, q0, x_C, z_C, point)
    assert at_wrist["eta0"] == pytest.approx(at_tool["eta0"], rel=1e-9)
    assert abs(at_wrist["alpha_x"] - at_tool["alpha_x"]) > 1e-3
    g = o.analytic_gradient(kin, q0, "alpha_x", x_C, z_C, point)
    num = o.numeric_gradient(kin, q0, "alpha_x", x_C, z_C, 1e-7, point)
    np.testing.assert_allclose(g, num, atol=1e-5)
    r = o.climb(kin, q0, x_C, z_C, "alpha_x", max_iterations=30, point=point)
    assert r.measure_point == "l_wrist_roll_link" and r.final["alpha_x"] > r.initial["alpha_x"]


@pytest.mark.parametrize("method", ["fixed_step", "coordinate"])
def test_the_cli_runs_each_reading(method, tmp_path, redres_main):
    out = tmp_path / method
    proc = redres_main(
        "optimize",
        "--measure",
        "eta0",
        "--gradient",
        "numeric",
        "--numeric-method",
        method,
        "--max-iterations",
        "20",
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads((out / "optimize.json").read_text())
    assert data["numeric_method"] == method and data["gradient"] == "numeric"
    assert data["final"]["eta0"] > data["initial"]["eta0"]
    assert data["tool_displacement_m"] < 1e-6


def test_an_unknown_numeric_method_exits_2(tmp_path, redres_main):
    proc = redres_main(
        "optimize",
        "--measure",
        "eta0",
        "--gradient",
        "numeric",
        "--numeric-method",
        "newton",
        "--out",
        tmp_path / "o",
    )
    assert proc.returncode == 2 and "--numeric-method" in proc.stderr
    assert not (tmp_path / "o").exists()
