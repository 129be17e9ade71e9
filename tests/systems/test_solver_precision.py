"""The precise solver setting (``OsqpSettings.precise()``): scaling every cost weight of
the QP by one factor poses the same QP, so its commands agree to the solver's tolerance.
And ``polish_active``: the command on a tick with a row at its bound is the exact
solution of the QP (against daqp's active set with its KKT conditions checked,
``experiments.bench.precision.exact_solution``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from controller_checks import CONFIG, Q0, task_state
from helpers import ARM_CASES, random_configurations
from pydrake.math import RotationMatrix

from redres.diagrams.config import ConfigError, parse_data
from redres.experiments.bench.precision import TickQp, exact_solution, program_qp
from redres.systems import _fast_kernels
from redres.systems import measures as m
from redres.systems.kinematics import ArmKinematics
from redres.systems.qp_controller import ControllerConfig, OsqpSettings, TaskQp, status_index

WEIGHTS = ("w_alpha", "w_beta", "joint_velocity_weight", "w0", "w1", "w2")


@pytest.fixture(scope="module")
def kin():
    case = ARM_CASES["pr2"]
    return ArmKinematics.from_file(case.path, case.frame, case.X_ET)


def _scaled(params: ControllerConfig, factor: float) -> ControllerConfig:
    return dataclasses.replace(params, **{k: factor * getattr(params, k) for k in WEIGHTS})


def _states(kin, count=6, seed=3):
    """Postures near the default start, the reference a few mm off the tool tip; then one
    inside the singular region (eta0 < b0: the eta0 row and its slack w0 act) and one with
    the plate normal 40 degrees from z_T (outside the 30-degree cone: w2 acts)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q = Q0 + rng.uniform(-0.2, 0.2, size=Q0.size)
        p_WC = kin.evaluate(q).p_WT + rng.uniform(-0.005, 0.005, size=3)
        out.append(task_state(kin, q, p_WC, rng.uniform(-0.02, 0.02, size=3)))
    for q in random_configurations(kin, 400, seed):
        if kin.within_limits(q, -0.05) and 0.005 < m.manipulability(kin.evaluate(q).J) < 0.02:
            out.append(task_state(kin, q, kin.evaluate(q).p_WT, np.zeros(3), _cone(kin, q, 0.0)))
            break
    else:
        raise AssertionError("no posture inside the singular region found")
    out.append(task_state(kin, Q0, kin.evaluate(Q0).p_WT, np.zeros(3), _cone(kin, Q0, 40.0)))
    return out


def _cone(kin, q, degrees):
    """R_WC whose z_C is ``degrees`` from the tool's z_T."""
    R_WT = kin.evaluate(q).R_WT
    return R_WT @ RotationMatrix.MakeXRotation(np.radians(degrees)).matrix()


def _command(kin, params, state):
    qdot, status = TaskQp(kin, params).solve(state)  # from zero each time: no warm start
    assert status[status_index("solver_success")] == 1 and status[status_index("fallback")] == 0
    return qdot


def test_the_precise_setting():
    p = OsqpSettings.precise()
    assert (p.eps_abs, p.eps_rel, p.polishing, p.check_termination) == (1e-7, 1e-7, True, 1)
    options = p.solver_options().options["OSQP"]
    assert options["check_termination"] == 1 and options["polishing"] == 1
    # The default leaves OSQP's own check (every 25 iterations) alone, as it always was.
    assert "check_termination" not in OsqpSettings().solver_options().options["OSQP"]
    with pytest.raises(ValueError, match="solver.check_termination = 0: must be >= 1"):
        OsqpSettings(check_termination=0).validate("controller.solver")


@pytest.mark.parametrize("method", [0, 1, 2])
@pytest.mark.parametrize("factor", [0.1, 10.0])
def test_scaling_every_cost_weight_gives_the_same_command(kin, method, factor):
    base = dataclasses.replace(CONFIG.controller, method=method, solver=OsqpSettings.precise())
    worst = 0.0
    for state in _states(kin):
        a = _command(kin, base, state)
        b = _command(kin, _scaled(base, factor), state)
        worst = max(worst, float(np.abs(a - b).max() / max(1e-3, np.abs(a).max())))
    print(f"method {method}, x{factor}: largest relative difference {worst:.2e}")
    assert worst < 1e-8  # measured: <= 2.4e-10 precise; up to 9e-6 with the default setting


def test_with_the_default_setting_the_scaled_qp_stops_elsewhere(kin):
    """What the precise setting is for: at OSQP's default tolerances (1e-4, a check every
    25 iterations) the same QP scaled by 10 gives commands apart by more than the bound
    above (9e-6 relative measured here)."""
    base = dataclasses.replace(CONFIG.controller, method=2)
    worst = max(
        float(np.abs(_command(kin, base, s) - _command(kin, _scaled(base, 10.0), s)).max())
        / max(1e-3, float(np.abs(_command(kin, base, s)).max()))
        for s in _states(kin)
    )
    assert worst > 1e-8


# ------------------------------------------------------- polish_active: the exact solution
def _polished(hessian, b, A, lower, upper, x, tolerance):
    """``_fast_kernels.qp_polish`` on these rows (no equality flagged): (found, x)."""
    out = np.full(len(x), np.nan)
    found = _fast_kernels.qp_polish(
        np.asarray(hessian, float), np.asarray(b, float), np.asarray(A, float),
        np.asarray(lower, float), np.asarray(upper, float), np.zeros(len(lower), dtype=bool),
        np.asarray(x, float), tolerance, 2 * len(lower), out,
    )  # fmt: skip
    return found, out


def test_the_polish_corrects_a_wrong_active_set_to_the_box_qps_solution():
    """min sum h_i/2 x_i^2 + b_i x_i on a box: x* = clip(-b/h, lower, upper), each
    coordinate on its own. The guess has x_0 at its upper bound although -b_0/h_0 is
    inside (its multiplier has the wrong sign: it must leave), x_1 inside although -b_1/h_1
    is below the box (the solution violates it: it must join), x_2 rightly at its lower
    bound."""
    h = np.array([2.0, 4.0, 1.0])
    b = np.array([-0.6, 8.0, 3.0])  # -b/h = 0.3 (inside), -2 (below), -3 (below)
    lower, upper = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    exact = np.clip(-b / h, lower, upper)  # [0.3, -1, -1]
    found, x = _polished(h, b, np.eye(3), lower, upper, [1.0, 0.0, -1.0], 1e-6)
    assert found
    np.testing.assert_allclose(x, exact, rtol=0, atol=1e-15)


def test_the_polish_leaves_a_solution_off_its_bounds_alone():
    found, x = _polished([1.0, 1.0], [0.1, -0.2], np.eye(2), [-1.0, -1.0], [1.0, 1.0],
                         [-0.1, 0.2], 1e-6)  # fmt: skip
    assert not found and np.all(np.isnan(x))  # out not written


def test_the_polish_gives_daqps_solution_of_random_qps_from_near_it():
    """Random strictly convex QPs with general rows (two-sided, one-sided, one equality):
    from daqp's solution perturbed by 1e-6 (OSQP's kind of error), the polish finds it
    again, its KKT conditions met to rounding."""
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(200):
        n, m = 5, 7
        h = rng.uniform(0.5, 2e3, n)
        b = rng.normal(size=n) * 10
        A = rng.normal(size=(m, n))
        x_feasible = rng.normal(size=n) * 0.1
        Ax = A @ x_feasible
        lower = Ax - rng.uniform(0.0, 0.2, m)
        upper = Ax + rng.uniform(0.0, 0.2, m)
        upper[1], lower[2] = np.inf, -np.inf  # one-sided rows
        lower[3] = upper[3] = Ax[3]  # an equality (x_feasible stays feasible)
        qp = TickQp(np.diag(h), b, A, lower, upper, n)
        exact = exact_solution(qp)
        if not exact.active.any():
            continue
        assert exact.kkt < 1e-12
        guess = exact.x + rng.normal(size=n) * 1e-6
        out = np.full(n, np.nan)
        equality = qp.equality
        found = _fast_kernels.qp_polish(h, b, A, lower, upper, equality, guess, 1e-4, 2 * m, out)
        assert found
        np.testing.assert_allclose(
            out, exact.x, rtol=0, atol=1e-12 * max(1.0, np.abs(exact.x).max())
        )
        checked += 1
    assert checked > 100


def _exact_command(kin, qp: TaskQp) -> np.ndarray:
    """The exact solution's command of the QP ``qp`` last solved (daqp's active set, its
    KKT system solved and checked: experiments.bench.precision)."""
    solution = exact_solution(program_qp(qp.program, qp.num_joints))
    assert solution.kkt < 1e-12
    return solution.x[: qp.num_joints]


def test_polish_active_gives_the_exact_command_where_a_row_is_at_its_bound(kin):
    """The states of ``_states`` inside the singular region (the eta0 row at its bound)
    and outside the cone (the eta2 row): with polish_active the command is the exact
    solution's; with the default setting it is not (the reason for the option)."""
    base = dataclasses.replace(CONFIG.controller, method=2)
    polished = dataclasses.replace(base, solver=OsqpSettings(polish_active=True))
    rows = ("singularity_row_active", "orientation_row_active", "joint_limits_active")
    worst_default = 0.0
    active_states = 0
    for state in _states(kin):
        qp = TaskQp(kin, polished)
        qdot, status = qp.solve(state)
        exact = _exact_command(kin, qp)
        default_qp = TaskQp(kin, base)
        default_qdot, default_status = default_qp.solve(state)
        scale = max(1e-3, np.abs(exact).max())
        if any(default_status[status_index(r)] for r in rows):
            active_states += 1
            assert np.abs(qdot - exact).max() / scale < 1e-12
            worst_default = max(worst_default, float(np.abs(default_qdot - exact).max()) / scale)
        else:  # no row at a bound: the polish does nothing
            np.testing.assert_array_equal(qdot, default_qdot)
    assert active_states == 2
    assert worst_default > 1e-6


def test_polish_active_is_a_checked_key():
    assert OsqpSettings().polish_active is False and OsqpSettings().polish_tolerance is None
    assert OsqpSettings(polish_active=True).polish_tolerance == pytest.approx(2e-4)
    with pytest.raises(
        ValueError, match=r"controller.solver.polish_active = 1: must be true or false"
    ):
        OsqpSettings(polish_active=1).validate("controller.solver")
    with pytest.raises(
        ConfigError, match=r"controller.solver.polish_active = 3: must be true or false"
    ):
        parse_data("controller: {solver: {polish_active: 3}}")
