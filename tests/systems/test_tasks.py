"""The tasks (systems/tasks.py), each alone: the pose task's rows against Drake's own
kinematics (``CalcJacobianSpatialVelocity``, ``CalcRelativeTransform``) and rotation
math (``RotationMatrix.ToAngleAxis``); the task frame each task hands the measures, from
its input ports; the plate task's rows are the paper's tracking rows with the
controller's gains; settings out of range are named."""

import math
import re

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import JacobianWrtVariable

from redres.systems import _fast_kernels
from redres.systems.measure_evaluator import MeasureEvaluator
from redres.systems.qp_controller import ControllerConfig
from redres.systems.qp_terms import TrackingRows
from redres.systems.task_state import ContactReference, evaluate_task_state
from redres.systems.tasks import (
    PlateTask,
    PointTask,
    PosePositionRows,
    PoseTarget,
    PoseTask,
)


def _random_rotations(rng, count):
    return [RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3))) for _ in range(count)]


def test_the_rotation_vector_is_drakes_angle_and_axis():
    """theta a of R_d R^T at random rotations, near the identity and near a half turn
    (where Shepperd's branches switch), against ``RotationMatrix.ToAngleAxis``."""
    rng = np.random.default_rng(3)
    cases = []
    for R in _random_rotations(rng, 40):
        cases.append((R, RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)))))
    for angle in (1e-9, 1e-5, 0.3, np.pi - 1e-4, np.pi - 1e-8):
        for axis in np.eye(3).tolist() + [rng.normal(size=3).tolist()]:
            a = np.asarray(axis) / np.linalg.norm(axis)
            R = _random_rotations(rng, 1)[0]
            cases.append((R, RotationMatrix(AngleAxis(angle, a)).multiply(R)))
    out = np.empty(3)
    for R, R_d in cases:
        _fast_kernels.rotation_vector(R_d.matrix(), R.matrix(), out)
        aa = R_d.multiply(R.inverse()).ToAngleAxis()
        expected = aa.angle() * aa.axis()
        if aa.angle() > np.pi - 1e-6:  # a half turn: the axis' sign is either
            assert np.linalg.norm(out) == pytest.approx(aa.angle(), abs=1e-7)
            assert abs(abs(out @ aa.axis()) - np.linalg.norm(out)) < 1e-6
            continue
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def arm(pr2):
    """The PR2's plant, a context, its tool frame, X_ET and kinematics."""
    config, kin, q0 = pr2
    plant = kin.plant
    return plant, plant.CreateDefaultContext(), kin.end_effector_frame, kin.X_ET, kin, q0


def _target(rng, X_WT: RigidTransform):
    """A desired pose near X_WT (2 cm, up to 0.6 rad away) and a desired velocity."""
    p = X_WT.translation() + rng.uniform(-0.02, 0.02, 3)
    R = RotationMatrix(AngleAxis(rng.uniform(0.0, 0.6), _unit(rng.normal(size=3))))
    return RigidTransform(R.multiply(X_WT.rotation()), p), rng.normal(size=3), rng.normal(size=3)


def _unit(v):
    return v / np.linalg.norm(v)


def test_the_pose_rows_are_drakes_jacobian_and_the_pose_error(arm):
    """At random configurations and targets: A of the position rows is J_v of Drake's
    ``CalcJacobianSpatialVelocity`` at T, of the orientation rows J_w; their bounds are
    v_d + k_p (p_d - p_WT) and w_d + k_R theta a (Drake's pose and angle-axis), both
    equalities; the corrections clipped to their limits when longer."""
    plant, context, frame_E, X_ET, kin, q0 = arm
    W = plant.world_frame()
    rng = np.random.default_rng(11)
    task = PoseTask(PoseTask.Config(max_position_correction=np.inf,
                                    max_orientation_correction=np.inf))  # fmt: skip
    clipped = PoseTask()
    c = clipped.config
    for _ in range(12):
        q = q0 + rng.uniform(-0.4, 0.4, q0.size)
        plant.SetPositions(context, q)
        X_WT = plant.CalcRelativeTransform(context, W, frame_E) @ X_ET
        J = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, frame_E, X_ET.translation(), W, W
        )
        X_WTd, v_d, w_d = _target(rng, X_WT)
        reference = ContactReference(X_WTd.translation(), v_d, np.eye(3))
        state = evaluate_task_state(kin.chain, q, reference)
        state.target = PoseTarget(X_WTd.rotation().matrix(), w_d)
        aa = X_WTd.rotation().multiply(X_WT.rotation().inverse()).ToAngleAxis()
        e_R = aa.angle() * aa.axis()
        e_p = X_WTd.translation() - X_WT.translation()
        position, orientation = task.rows(ControllerConfig())
        A, lower, upper = position.rows(state, 0.005)
        np.testing.assert_allclose(A, J[3:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(lower, v_d + task.config.position_gain * e_p, atol=1e-12)
        np.testing.assert_array_equal(lower, upper)
        A, lower, upper = orientation.rows(state, 0.005)
        np.testing.assert_allclose(A, J[:3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(lower, w_d + task.config.orientation_gain * e_R, atol=1e-10)
        np.testing.assert_array_equal(lower, upper)
        # clipped: the correction's norm at most its limit, along the error
        position, orientation = clipped.rows(ControllerConfig())
        for rows, e, gain, limit, v in (
            (position, e_p, c.position_gain, c.max_position_correction, v_d),
            (orientation, e_R, c.orientation_gain, c.max_orientation_correction, w_d),
        ):
            _, lower, _ = rows.rows(state, 0.005)
            correction = gain * e
            scale = min(1.0, limit / np.linalg.norm(correction))
            np.testing.assert_allclose(lower, v + scale * correction, rtol=0, atol=1e-10)
    assert position.equality and orientation.equality
    assert position.slack_weight == c.position_slack_weight
    assert orientation.slack_weight == c.orientation_slack_weight


def _evaluate(task, kin, q, fixes: dict):
    """The task state a MeasureEvaluator with ``task`` publishes for ``fixes``
    (input name -> value)."""
    evaluator = MeasureEvaluator(kin, task=task)
    context = evaluator.CreateDefaultContext()
    evaluator.GetInputPort("position").FixValue(context, q)
    for name, value in fixes.items():
        evaluator.GetInputPort(name).FixValue(context, value)
    return evaluator.GetOutputPort("task_state").Eval(context)


def test_the_pose_tasks_frame(arm):
    """p_WC, v_WC the desired pose's and velocity's; z_C the desired z_T; x_C along the
    desired velocity, T's fallback axis below the floor (and when the velocity input is
    not connected: zero), or a fixed axis of T; the target the desired R and w."""
    plant, context, frame_E, X_ET, kin, q0 = arm
    X = RigidTransform(RotationMatrix(RollPitchYaw(0.3, -0.2, 1.1)), [0.6, 0.2, 0.7])
    R = X.rotation().matrix()
    V = SpatialVelocity([0.1, -0.2, 0.3], [0.0, 0.03, -0.04])
    state = _evaluate(PoseTask(), kin, q0, {"desired_pose": X, "desired_velocity": V})
    ref = state.reference
    np.testing.assert_array_equal(ref.p_WC, X.translation())
    np.testing.assert_array_equal(ref.v_WC, V.translational())
    np.testing.assert_allclose(ref.x_C, _unit(V.translational()), atol=1e-15)
    np.testing.assert_array_equal(ref.z_C, R[:, 2])
    np.testing.assert_allclose(ref.R_WC[:, 1], _unit(np.cross(R[:, 2], ref.x_C)), atol=1e-15)
    np.testing.assert_array_equal(state.target.R_WTd, R)
    np.testing.assert_array_equal(state.target.w_WTd, V.rotational())
    assert state.valid
    # unconnected velocity: zero, x_C the fallback (T's x by default)
    state = _evaluate(PoseTask(), kin, q0, {"desired_pose": X})
    np.testing.assert_array_equal(state.reference.v_WC, np.zeros(3))
    np.testing.assert_array_equal(state.reference.x_C, R[:, 0])
    np.testing.assert_array_equal(state.target.w_WTd, np.zeros(3))
    slow = SpatialVelocity([0.0, 0.0, 0.0], [0.0, 5e-5, 0.0])  # below the 1e-4 m/s floor
    task = PoseTask(PoseTask.Config(alpha_fallback_axis="y"))
    state = _evaluate(task, kin, q0, {"desired_pose": X, "desired_velocity": slow})
    np.testing.assert_array_equal(state.reference.x_C, R[:, 1])
    task = PoseTask(PoseTask.Config(alpha_direction="z"))
    state = _evaluate(task, kin, q0, {"desired_pose": X, "desired_velocity": V})
    np.testing.assert_array_equal(state.reference.x_C, R[:, 2])
    # A non-finite desired velocity: the tick's state is invalid (the controller holds).
    for bad in (SpatialVelocity([np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]),
                SpatialVelocity([0.0, 0.0, 0.0], [0.0, np.inf, 0.0])):  # fmt: skip
        state = _evaluate(PoseTask(), kin, q0, {"desired_pose": X, "desired_velocity": bad})
        assert not state.valid


def test_the_measures_of_the_pose_task_are_those_of_its_frame(arm):
    """The ratios and the cone of a pose task's tick are the paper's measures against
    x_C and z_C of its frame (the same compiled evaluation as the plate task's)."""
    plant, context, frame_E, X_ET, kin, q0 = arm
    X = RigidTransform(RotationMatrix(RollPitchYaw(0.3, -0.2, 1.1)), [0.6, 0.2, 0.7])
    V = SpatialVelocity([0.0, 0.0, 0.0], [0.0, 0.03, -0.04])
    state = _evaluate(PoseTask(), kin, q0, {"desired_pose": X, "desired_velocity": V})
    same = evaluate_task_state(kin.chain, q0, state.reference)
    assert state.measures.alpha_x == same.measures.alpha_x
    assert state.measures.eta2 == same.measures.eta2
    from redres.systems import measures as m

    r = kin.evaluate(q0)
    x_C = _unit(V.translational())
    assert state.measures.alpha_x == pytest.approx(
        m.velocity_transmission_ratio(r.J_t, x_C), rel=1e-10
    )
    z_d = X.rotation().matrix()[:, 2]
    assert state.measures.eta2 == pytest.approx(r.R_WT[:, 2] @ z_d, abs=1e-14)


def test_the_point_tasks_frame_and_rows(arm):
    plant, context, frame_E, X_ET, kin, q0 = arm
    task = PointTask(PointTask.Config(axis=[0.0, 0.0, 2.0], alpha_fallback=[0.0, 1.0, 0.0]))
    p, v = np.array([0.6, 0.2, 0.7]), np.array([0.0, 0.03, -0.04])
    state = _evaluate(task, kin, q0, {"desired_position": p, "desired_velocity": v})
    np.testing.assert_array_equal(state.reference.p_WC, p)
    np.testing.assert_allclose(state.reference.x_C, _unit(v), atol=1e-15)
    np.testing.assert_array_equal(state.reference.z_C, [0.0, 0.0, 1.0])
    state = _evaluate(task, kin, q0, {"desired_position": p})
    np.testing.assert_array_equal(state.reference.x_C, [0.0, 1.0, 0.0])
    (rows,) = task.rows(ControllerConfig())
    assert isinstance(rows, PosePositionRows) and rows.gain == task.config.gain


def test_the_plate_task_is_the_papers_tracking_with_the_controllers_gains():
    controller = ControllerConfig(k1=7.0, w1=3e6, feedforward=True)
    (rows,) = PlateTask().rows(controller)
    assert type(rows) is TrackingRows
    assert (rows.gain, rows.slack_weight, rows.feedforward) == (7.0, 3e6, True)
    (rows,) = PlateTask(PlateTask.Config(gain=2.0, feedforward=False)).rows(controller)
    assert (rows.gain, rows.slack_weight, rows.feedforward) == (2.0, 3e6, False)
    assert PlateTask.inputs == ("reference",)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PoseTask(PoseTask.Config(position_gain=-1.0)),
         "PoseTask.Config.position_gain = -1.0: must be >= 0"),
        (lambda: PoseTask(PoseTask.Config(orientation_slack_weight=0.0)),
         "PoseTask.Config.orientation_slack_weight = 0.0: must be > 0"),
        (lambda: PoseTask(PoseTask.Config(max_position_correction=0.0)),
         "PoseTask.Config.max_position_correction = 0.0: must be > 0 (inf: no clip)"),
        (lambda: PoseTask(PoseTask.Config(alpha_direction="w")),
         "PoseTask.Config.alpha_direction = 'w': must be one of 'velocity', 'x', 'y', 'z'"),
        (lambda: PointTask(PointTask.Config(axis=[0.0, 0.0, 0.0])),
         "PointTask.Config.axis = [0.0, 0.0, 0.0]: must not be zero"),
        (lambda: PlateTask(PlateTask.Config(slack_weight=-2.0)),
         "PlateTask.Config.slack_weight = -2.0: must be > 0"),
        (lambda: PoseTask(PoseTask.Config(singular_region_slack_weight=0.0)),
         "PoseTask.Config.singular_region_slack_weight = 0.0: must be > 0"),
        (lambda: PointTask(PointTask.Config(singular_region_slack_weight=-1.0)),
         "PointTask.Config.singular_region_slack_weight = -1.0: must be > 0"),
    ],
)  # fmt: skip
def test_a_setting_out_of_range_is_named(make, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        make()


def test_a_half_turn_error_is_corrected_at_the_clip():
    """The orientation rows at a target half a turn away: a rotation vector of norm pi,
    clipped to the limit (finite, never NaN)."""
    J = np.zeros((6, 7))
    A, lower, upper = np.zeros((3, 7)), np.zeros(3), np.zeros(3)
    R = np.eye(3)
    R_d = RotationMatrix(AngleAxis(math.pi, [0.0, 0.0, 1.0])).matrix()
    _fast_kernels.pose_orientation_rows(J, R, R_d, np.zeros(3), 20.0, 0.5, A, lower, upper, 0)
    assert np.all(np.isfinite(lower)) and np.linalg.norm(lower) == pytest.approx(0.5)
