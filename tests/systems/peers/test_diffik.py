"""Drake's DoDifferentialInverseKinematics as a method of our diagram
(systems/peers/diffik.py): the tick is Drake's call on the reference formulas, it
tracks the tool velocity it is asked with the rotation about z_C free, falls back on a
non-finite input, applies what Drake returns when stuck, has the controller's ports, and
tracks within the lag in the loop."""

import copy

import numpy as np
import pytest
from helpers import random_configurations
from peer_states import S
from pydrake.math import RollPitchYaw
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)

from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import simulate
from redres.systems.kinematics import ArmKinematics
from redres.systems.peers.diffik import (
    DiffIkController,
    DiffIkParameters,
    DiffIkTick,
    desired_spatial_velocity,
)
from redres.systems.qp_controller import status_index
from redres.systems.task_state import ContactReference, evaluate_task_state

CONFIG = Config()
Q0 = np.array(CONFIG.arm.initial_positions)


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics.from_file(CONFIG.model_path, CONFIG.arm.end_effector_frame, CONFIG.X_ET)


def _lag(c: Config, speed: float) -> float:
    """The lag [m] of a first-order tracker with gain k1 [1/s] behind a reference moving
    at ``speed`` [m/s]."""
    return speed / c.controller.k1


@pytest.mark.parametrize("feedforward", [False, True])
def test_the_diffik_tick_is_drakes_call_on_the_reference_formulas(pr2, feedforward):
    """DiffIkTick.step builds J and V in C in one matmul (systems.peers.diffik):
    its command is Drake's DoDifferentialInverseKinematics on the module docstring's
    J_C and on ``desired_spatial_velocity``, at random postures and contact frames."""
    from pydrake.math import RollPitchYaw
    from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics

    from redres.systems.peers.diffik import (
        DiffIkParameters,
        DiffIkTick,
        desired_spatial_velocity,
    )

    config, kin, _ = pr2
    controller = copy.deepcopy(config.controller)
    controller.feedforward = feedforward
    tick = DiffIkTick(kin, DiffIkParameters.from_controller(controller))
    rng = np.random.default_rng(21)
    for q in random_configurations(kin, 20, seed=22):
        r = kin.evaluate(q)
        R_WC = RollPitchYaw(rng.uniform(-0.5, 0.5, size=3)).ToRotationMatrix().matrix()
        ref = ContactReference(r.p_WT + 0.01 * rng.normal(size=3), 0.05 * rng.normal(size=3), R_WC)
        state = evaluate_task_state(kin.chain, q, ref)
        R_CW = R_WC.T
        J_C = np.vstack((R_CW @ r.J[3:], R_CW @ r.J[:3]))
        V_C = desired_spatial_velocity(state, controller.k1, feedforward)
        expected = DoDifferentialInverseKinematics(q, np.zeros(len(q)), V_C, J_C, tick.parameters)
        qdot, status = tick.solve(state)
        if expected.joint_velocities is None:
            assert status[S["fallback"]] == 1.0
            continue
        np.testing.assert_allclose(qdot, expected.joint_velocities.ravel(), rtol=0, atol=1e-12)


def test_diffik_tracks_the_tool_velocity_it_is_asked_and_leaves_z_rotation_free(kin):
    """J_t qdot is k1 (p_WC - p_WT); the angular velocity, in C, turns z_T onto z_C at
    rate k1 in x_C and y_C; the rotation about z_C is not constrained."""
    r = kin.evaluate(Q0)
    R_WC = RollPitchYaw(0.2, -0.1, 0.7).ToRotationMatrix().matrix()
    e = np.array([0.002, -0.001, 0.0015])  # [m] tool off the reference
    state = evaluate_task_state(kin.chain, Q0, ContactReference(r.p_WT + e, np.zeros(3), R_WC))
    qdot, status = DiffIkTick(kin, DiffIkParameters.from_controller(CONFIG.controller)).solve(state)
    assert status[status_index("solver_success")] == 1
    k1 = CONFIG.controller.k1
    np.testing.assert_allclose(r.J_t @ qdot, k1 * e, rtol=1e-6, atol=1e-9)
    w_desired = k1 * np.cross(r.R_WT[:, 2], R_WC[:, 2])
    w_C, w_desired_C = R_WC.T @ (r.J_w @ qdot), R_WC.T @ w_desired
    np.testing.assert_allclose(w_C[:2], w_desired_C[:2], rtol=1e-6, atol=1e-9)


def test_diffik_falls_back_on_a_non_finite_input(kin):
    r = kin.evaluate(Q0)
    bad = ContactReference(r.p_WT * np.nan, np.zeros(3), np.eye(3))
    qdot, status = DiffIkTick(kin, DiffIkParameters.from_controller(CONFIG.controller)).solve(
        evaluate_task_state(kin.chain, Q0, bad), previous_fallbacks=2
    )
    np.testing.assert_array_equal(qdot, 0.0)
    assert status[status_index("fallback")] == 1 and status[status_index("fallback_count")] == 3


def test_diffik_applies_the_velocities_drake_returns_when_stuck(kin):
    """A tick of a closed-loop DiffIK run (random start 13 of the reproduction) with the
    elbow at its upper limit less the margin: Drake returns kStuck with scaled-down
    velocities, which are commanded (Drake's DifferentialInverseKinematicsIntegrator
    applies them too), not replaced by the zero fallback."""
    q = np.array([-0.002455696230472365, 0.11891894973248941, 2.5007261225395094, -0.02,
                  2.1698708833309084, -1.909329490005759, 1.440921961037215])  # fmt: skip
    R_WC = np.array([[0.9999494020178563, 0.010059493234326871, 0.0],
                     [-0.010059493234326871, 0.9999494020178563, 0.0],
                     [0.0, 0.0, 1.0]])  # fmt: skip
    reference = ContactReference(
        np.array([0.6918223857769299, 0.3999944875506459, 0.65]),
        np.array([0.0020874363250597302, -2.0999614127127133e-05, 0.0]),
        R_WC,
    )
    state = evaluate_task_state(kin.chain, q, reference)
    tick = DiffIkTick(kin, DiffIkParameters.from_controller(CONFIG.controller))
    # The oracle: Drake's own call on the same inputs.
    J_C = np.vstack((R_WC.T @ state.kinematics.J[3:], R_WC.T @ state.kinematics.J[:3]))
    V_C = desired_spatial_velocity(state, CONFIG.controller.k1, CONFIG.controller.feedforward)
    drake = DoDifferentialInverseKinematics(q, np.zeros(7), V_C, J_C, tick.parameters)
    assert drake.status == DifferentialInverseKinematicsStatus.kStuck
    qdot, status = tick.solve(state)
    np.testing.assert_array_equal(qdot, np.asarray(drake.joint_velocities).ravel())
    assert np.linalg.norm(qdot) > 1e-3  # [rad/s] not the zero fallback
    assert status[status_index("fallback")] == 0
    assert status[status_index("solver_success")] == 0


def test_diffik_has_the_controller_ports(kin):
    dut = DiffIkController(kin, DiffIkParameters.from_controller(CONFIG.controller))
    assert [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())] == [
        "task_state"
    ]
    names = [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())]
    assert names == ["commanded_velocity", "status"]


@pytest.mark.slow
def test_diffik_in_the_loop_tracks_within_the_lag_and_fills_the_same_summary():
    c = copy.deepcopy(CONFIG)
    c.simulation.duration = 8.0
    c.controller.method = "diffik"
    s = simulate(resolve_scenario(c)).summary
    li = c.lissajous
    assert s.method == "diffik" and s.solver.fallback_ticks == 0
    assert s.tracking_error_after_settle_m.max <= 1.05 * _lag(
        c, np.hypot(li.a * li.omega_x, li.b * li.omega_y)
    )
    # z_T is held on z_C: after the settle time the tool points along the normal.
    assert s.eta2.final > 0.9999
    assert s.alpha_x.mean is not None and s.beta_z.mean is not None
