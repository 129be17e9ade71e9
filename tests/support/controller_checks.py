"""Checks of the QP controller shared by its tests (tests/systems/test_qp_controller.py) and by
the sabotages they must catch (tests/end_to_end/test_sabotage.py): each ``check_...`` raises
AssertionError when the controller is wrong. A helper module, not a test module."""

import dataclasses

import numpy as np
import pytest

from redres.diagrams.config import Config
from redres.systems import measures as m
from redres.systems.ingredients import JointLimits, Recipe
from redres.systems.qp_controller import ControllerConfig, OsqpSettings, TaskQp, status_index
from redres.systems.qp_terms import JointLimitRows
from redres.systems.task_state import ContactReference, evaluate_task_state

CONFIG = Config()
Q0 = np.array(CONFIG.arm.initial_positions)
R_WC = np.eye(3)  # x_C = x_W, z_C = z_W: the default plate's frame

#: OSQP solved tightly, for the checks that compare with a closed-form answer (they test
#: the formulation; the default tolerance 1e-4 leaves the command off the QP's solution,
#: far off on a tick with a row at its bound: docs/explanation/data/precision.md).
TIGHT = OsqpSettings(eps_abs=1e-10, eps_rel=1e-10, polishing=True)


def qp_params(**kw) -> ControllerConfig:
    return dataclasses.replace(ControllerConfig(), **kw)


def task_state(kin, q, p_WC, v_WC=np.zeros(3), R_WC=R_WC):  # noqa: B008
    """The evaluator's task state for q [rad] and the reference (p_WC [m], v_WC [m/s])."""
    return evaluate_task_state(kin.chain, q, ContactReference(p_WC, v_WC, R_WC))


def climb(kin, params, steps=40):
    """Ticks with the reference kept at the tool tip: only the posture terms move q.
    Returns per tick the measures (TaskMeasures), the tool position and the status."""
    q = Q0.copy()
    values = []
    qp = TaskQp(kin, params)
    for _ in range(steps):
        r = kin.evaluate(q)
        tm = m.evaluate_task_measures(r.J, r.H, R_WC[:, 0], R_WC[:, 2], r.R_WT[:, 2], False)
        qdot, status = qp.solve(task_state(kin, q, r.p_WT, np.zeros(3), R_WC))
        values.append((tm, r.p_WT.copy(), status))
        assert status[status_index("solver_success")] == 1
        q = q + params.control_period * qdot
    return values


def series(values, name):
    return np.array([getattr(v[0], name) for v in values])


def check_tracking_only_has_the_damped_least_squares_answer(kin):
    """Method 0 with the inequality rows inactive: eliminating nu1 = r - J_t qdot,
    qdot = argmin q |qdot|^2 + w1 |r - J_t qdot|^2 = (q I + w1 J_t^T J_t)^-1 w1 J_t^T r."""
    p = qp_params(method=0, k1=5.0, w1=1e4, joint_velocity_weight=2.0, solver=TIGHT)
    qp = TaskQp(kin, p)
    r = kin.evaluate(Q0)
    e = np.array([0.004, -0.002, 0.003])  # [m] the tool is off the reference by e
    p_WC = r.p_WT - e
    qdot, status = qp.solve(task_state(kin, Q0, p_WC, np.zeros(3), R_WC))
    J = r.J_t
    rhs = -p.k1 * e
    expected = np.linalg.solve(2.0 * np.eye(7) + p.w1 * J.T @ J, p.w1 * J.T @ rhs)
    np.testing.assert_allclose(qdot, expected, rtol=1e-5, atol=1e-9)
    assert status[status_index("solver_success")] == 1
    assert status[status_index("singularity_row_active")] == 0
    assert status[status_index("orientation_row_active")] == 0
    # the slack is what the damping leaves undone
    nu1 = rhs - J @ expected
    assert status[status_index("nu1_norm")] == pytest.approx(np.linalg.norm(nu1), rel=1e-4)


def check_the_beta_term_alone_moves_its_ratio_its_way(kin, formulation, name, rises):
    """w_alpha = 0: only the w_beta term moves the posture; beta_z rises (gamma_z falls).
    A dropped beta term leaves the posture still, a flipped one moves it the other way."""
    values = climb(kin, qp_params(method=1, w_alpha=0.0, w_beta=200.0, formulation=formulation))
    d = np.diff(series(values, name))
    assert np.all(d > 0) if rises else np.all(d < 0), name


def check_the_linear_term_is_minus_or_plus_the_gradient_of_eta3(kin, method, formulation):
    """c of the QP against the gradient of eta3 from the single (SVD reference)
    functions: c = -grad(eta3) for velocity (maximised), +grad for force (minimised)."""
    p = qp_params(method=method, w_beta=77.0, formulation=formulation)
    qp = TaskQp(kin, p)
    r = kin.evaluate(Q0)
    state = task_state(kin, Q0, r.p_WT)
    c = qp.program._costs[0].linear_term(state)
    cos_phi = m.principal_angle_cosine(r.J_t, r.J_w)
    w_beta = 77.0 if method == 1 else m.computed_weight(p.w_alpha, cos_phi)
    g = m.task_measure_gradient(r.J, r.H, R_WC[:, 0], R_WC[:, 2], p.w_alpha, w_beta, formulation)
    expected = -g if formulation == "velocity" else g
    np.testing.assert_allclose(c, expected, rtol=1e-9, atol=1e-12)


def check_the_status_reports_the_weight_of_beta_z_each_method_uses(kin, method):
    """The fixed w_beta (method 1), (1 - cos phi) w_alpha (method 2, and method 0, whose
    QP has no eta3 term: the weight of the eta3 it logs, one rule for both)."""
    p = qp_params(method=method, w_alpha=200.0, w_beta=123.0)
    values = climb(kin, p, steps=3)
    for tm, _, status in values:
        expected = 123.0 if method == 1 else 200.0 * (1.0 - tm.cos_phi)
        assert status[status_index("w_beta")] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def check_method_2_is_not_method_1(kin):
    """The computed weight (1 - cos phi) w_alpha ~ 6 here, not w_beta = 200: the posture
    moves differently, beta_z less."""
    one = climb(kin, qp_params(method=1), steps=20)
    two = climb(kin, qp_params(method=2), steps=20)
    assert series(two, "beta_z")[-1] < series(one, "beta_z")[-1]
    gain_one = series(one, "beta_z")[-1] - series(one, "beta_z")[0]
    gain_two = series(two, "beta_z")[-1] - series(two, "beta_z")[0]
    assert gain_two < 0.5 * gain_one


def check_position_limits_are_hard(kin):
    """A joint a hair inside its position limit (minus margin), the tracking asking it
    to move past: the velocity limit would let it go 0.53 rad/s x 5 ms = 2.6 mm past, the
    position limit stops it at the margin. (The command lands exactly on it.)"""
    lower = kin.position_lower_limits
    q = Q0.copy()
    q[3] = lower[3] + 0.02 + 1e-4  # [rad] 0.1 mrad inside the margin
    p = qp_params(method=0)
    qp = TaskQp(kin, p)
    r = kin.evaluate(q)
    # The elbow flexes towards its lower limit when the tool is pulled back along -x.
    pull = -np.array([0.05, 0.0, 0.0])
    # The same QP with the position limits 10 rad wider: a JointLimitRows of its own.
    wide = JointLimitRows(
        kin.position_lower_limits - 10.0, kin.position_upper_limits + 10.0,
        kin.velocity_limits, 0.0,
    )  # fmt: skip
    recipe = Recipe([i for i in p.recipe().ingredients if not isinstance(i, JointLimits)])
    unlimited = TaskQp(kin, p, recipe=recipe.add(wide))
    free, _ = unlimited.solve(task_state(kin, q, r.p_WT + pull))
    assert q[3] + p.control_period * free[3] < lower[3] + 0.02  # the tracking would cross
    qdot, status = qp.solve(task_state(kin, q, r.p_WT + pull))
    assert q[3] + p.control_period * qdot[3] >= lower[3] + 0.02 - 1e-12
    assert q[3] + p.control_period * qdot[3] == pytest.approx(lower[3] + 0.02, abs=1e-9)
    assert status[status_index("joint_limits_active")] >= 1


def check_the_climb_holds_the_tool_and_improves_its_measure(kin, q0, x_C, z_C, measure):
    """``redres optimize``'s analytic climb (``experiments.optimize.climb``)."""
    from redres.experiments.optimize import climb as optimize_climb

    r = optimize_climb(kin, q0, x_C, z_C, measure, "analytic", max_iterations=3000)
    assert r.final[measure] > r.initial[measure]
    # The hold row is linear in qdot; a step q += h qdot of the curved map q -> p_WT
    # leaves the tool off by about (1/2) h^2 |qdot|^2 |d2p/dq2| <= 0.5 (0.02 rad)^2
    # (0.5)^2 (1 m) = 5e-5 m, of which the row takes back half each step: at most
    # 1e-4 m. Measured: 1.6e-5 m (beta_z), 1.6e-6 m (eta0), 9e-7 m, 5e-7 m.
    hold_bound = 1e-4  # [m]
    assert r.tool_displacement_m < hold_bound
    p0 = kin.evaluate(q0).p_WT
    assert np.linalg.norm(kin.evaluate(r.final_positions).p_WT - p0) < hold_bound
    assert kin.within_limits(r.final_positions)
