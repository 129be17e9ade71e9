"""pink (differential IK on Pinocchio) on the paper's task, as a peer of the QP controller.

Notation: W world (robot base), E end-effector frame, T tool tip, C contact frame (x_C
curve tangent, z_C plate normal). Positions [m], angles [rad], time [s].

The arm is loaded by Pinocchio (``pin``) from the same description as Drake's plant
(``PinocchioArm``): the file the configuration names (``package://`` resolved as for
Drake), every joint that our Drake plant welds (``models.descriptions``:
``ArmModel.locked_positions``, the joints off the chain and those named in
``arm.locked_positions``) locked at the same position with Pinocchio's
``buildReducedModel``, W at the same base frame, and the tool tip T added as a frame on
E at X_ET. Continuous joints are Pinocchio's unit-circle joints (nq 2, nv 1): q is
mapped joint by joint.

pink is configured as its users configure it (its README's arm examples), for this
task, each choice for a reason:

  * **FrameTask** on T, target the pose ``(R_target, p_target)`` with ``p_target = p_WC
    [+ v_WC / k1]`` and ``R_target`` = R_WT turned by the smallest rotation that takes
    z_T onto z_C. Task gain ``k1 dt`` (pink's gain is the fraction of the error removed
    per step: ``J v = gain e / dt``, so the position converges as ``k1 (p_WC - p_WT)``,
    the same law as every method; the feed-forward enters as the shifted target, which
    gives exactly ``+ v_WC``). Position cost 1 [cost/m]; orientation cost
    ``[1, 1, 0]`` [cost/rad] in T's own axes: pink's FrameTask weighs the error twist in
    the frame's local axes, so the third zero leaves the rotation about z_T free -- the
    nearest pink allows to "about z_C" (z_T is held near z_C by the same task). pink's
    frame error is the SE(3) logarithm, so a rotation error also bends the translational
    error a little (exactly the position error when the orientation error is zero).
  * **PostureTask** at the start posture, cost 1e-3 [cost/rad] (pink's examples) and
    gain ``posture_gain dt`` (a 1 s time constant, as Drake's system's centering).
    Unlike Drake's JointCenteringCost it is not projected on the null space: it bends
    the tracking by about the cost ratio.
  * **ConfigurationLimit** (pink's, ``config_limit_gain`` 0.5) on the model's limits
    less ``controller.position_limit_margin``, and **VelocityLimit** on the model's
    velocity limits times ``controller.velocity_limit_scale``. ``safety_break`` off: a
    posture between the reduced limit and the model's limit is steered back, not an
    error.
  * Solver **daqp** through qpsolvers (pink's recommended default for small dense
    problems); damping 1e-12 (pink's default).
  * **SelfCollisionBarrier** when the run has obstacles and ``controller.collision``'s
    rows are on: Pinocchio's collision model of the same description (its collision
    shapes on the reduced model) with the obstacles on the universe, the pairs every
    arm geometry against every obstacle (``systems.peers.obstacles.PinkObstacles``),
    ``d_min`` the safety distance, gains ``barrier_gain`` and
    ``barrier_safe_displacement_gain`` (``controller.pink``: why ours are not pink's
    defaults is measured there). Moving obstacles are posed from the ``X_WO`` input
    each tick.

Safe fallback: a non-finite task state, pink's ``NoSolutionFound`` or any exception, or
a non-finite velocity commands zero, counted as a fallback (STATUS_NAMES).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from redres.models.descriptions import add_arm_model, resolve_model_uri
from redres.systems.obstacles import ObstacleParameters
from redres.systems.peers.obstacles import PeerController, PinkObstacles
from redres.systems.peers.parameters import PinkParameters
from redres.systems.qp_controller import (
    ColdStartTick,
    ControllerConfig,
)
from redres.systems.task_state import TaskState

__all__ = ["PinkController", "PinkParameters", "PinkTick", "PinocchioArm"]


TOOL_FRAME = "redres_tool_tip"


def _import_pin():
    try:
        import pinocchio as pin
    except ImportError:
        raise ImportError(
            "the pink peer needs the 'peers' extra: pip install -e '.[peers]'"
        ) from None
    return pin


class PinocchioArm:
    """The arm of a description in Pinocchio, joints locked as in our Drake plant.

    ``q`` [rad] is always in our chain order (base to tip, ``joint_names``);
    ``to_pinocchio(q)`` gives Pinocchio's configuration vector."""

    def __init__(
        self,
        model: str | Path,
        end_effector_frame: str,
        X_ET: RigidTransform,
        base_frame: str | None = None,
        locked_positions: dict[str, float] | None = None,
        packages: dict[str, str] | None = None,
    ) -> None:
        pin = _import_pin()
        self._pin = pin
        # The locked joints and W's frame exactly as our Drake plant has them.
        plant = MultibodyPlant(0.0)
        arm = add_arm_model(
            plant,
            model,
            base_frame=base_frame,
            end_effector_frame=end_effector_frame,
            locked_positions=locked_positions,
            packages=packages,
        )
        plant.Finalize()
        from redres.systems.kinematics import ArmKinematics

        chain = ArmKinematics(plant, end_effector_frame).joint_names
        path = resolve_model_uri(str(model), packages)
        full = pin.buildModelFromUrdf(str(path))
        q_ref = pin.neutral(full)
        lock_ids = []
        for name, value in arm.locked_positions.items():
            if not full.existJointName(name):
                raise ValueError(f"Pinocchio's model of {path} has no joint '{name}'")
            jid = full.getJointId(name)
            _set_joint(full.joints[jid], q_ref, value)
            lock_ids.append(jid)
        reduced = pin.buildReducedModel(full, lock_ids, q_ref)
        self.path = path  # the description (its collision shapes: systems.peers.obstacles)
        names = [reduced.names[i] for i in range(1, reduced.njoints)]
        if sorted(names) != sorted(chain):
            raise ValueError(f"Pinocchio's reduced model has joints {names}, our chain {chain}")
        ee_id = reduced.getFrameId(end_effector_frame)
        if ee_id >= len(reduced.frames):
            raise ValueError(f"Pinocchio's model of {path} has no frame '{end_effector_frame}'")
        ee = reduced.frames[ee_id]
        X_ET_se3 = pin.SE3(RigidTransform(X_ET).GetAsMatrix4())
        tool = pin.Frame(
            TOOL_FRAME, ee.parentJoint, ee_id, ee.placement * X_ET_se3, pin.FrameType.OP_FRAME
        )
        self.tool_id = reduced.addFrame(tool)
        self.model = reduced
        self.data = reduced.createData()
        self.joint_names = list(chain)
        self._joints = [reduced.joints[reduced.getJointId(name)] for name in chain]
        self.v_index = np.array([j.idx_v for j in self._joints], dtype=int)
        for joint in self._joints:
            _set_joint(joint, np.zeros(reduced.nq), 0.0)  # every chain joint can be mapped
        plain = [i for i, j in enumerate(self._joints) if j.nq == 1]
        circle = [i for i, j in enumerate(self._joints) if j.nq == 2]
        self._chain_plain = np.array(plain, dtype=int)
        self._q_plain = np.array([self._joints[i].idx_q for i in plain], dtype=int)
        self._chain_circle = np.array(circle, dtype=int)
        self._q_cos = np.array([self._joints[i].idx_q for i in circle], dtype=int)
        self._q_sin = self._q_cos + 1
        # W: our base frame (Drake welds it at W's origin); Pinocchio's universe is the
        # file's root. X_UW is fixed (every joint between them is locked).
        self._X_WU = pin.SE3.Identity()
        if arm.base_frame:
            base_id = reduced.getFrameId(arm.base_frame)
            if base_id >= len(reduced.frames):
                raise ValueError(f"Pinocchio's model of {path} has no frame '{arm.base_frame}'")
            pin.framesForwardKinematics(reduced, self.data, pin.neutral(reduced))
            self._X_WU = self.data.oMf[base_id].inverse()
        self._R_WU = self._X_WU.rotation.copy()

    @property
    def num_joints(self) -> int:
        return len(self._joints)

    @property
    def X_WU(self):
        """Pose of Pinocchio's universe U in our W (a ``pin.SE3``)."""
        return self._X_WU.copy()

    def to_pinocchio(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's configuration vector of our ``q`` [rad] (chain order): a
        revolute joint's angle, a continuous joint's (cos, sin)."""
        out = self._pin.neutral(self.model) if out is None else out
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self._joints),):
            raise ValueError(f"q must have shape ({len(self._joints)},), got {q.shape}")
        out[self._q_plain] = q[self._chain_plain]
        angles = q[self._chain_circle]
        out[self._q_cos] = np.cos(angles)
        out[self._q_sin] = np.sin(angles)
        return out

    def tool_pose(self, q: np.ndarray) -> RigidTransform:
        """``X_WT`` by Pinocchio at ``q`` [rad]."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, self.to_pinocchio(q))
        X = self._X_WU * self.data.oMf[self.tool_id]
        return RigidTransform(X.homogeneous)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J = [J_t; J_w]`` (6, n) of T in W by Pinocchio, columns in chain order."""
        pin = self._pin
        qp = self.to_pinocchio(q)
        J = pin.computeFrameJacobian(
            self.model, self.data, qp, self.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        R = self._R_WU
        return np.vstack((R @ J[:3], R @ J[3:]))[:, self.v_index]


def _set_joint(joint, q: np.ndarray, value: float) -> None:
    """One joint's entries of Pinocchio's q: a revolute or prismatic value, or the
    (cos, sin) of a continuous (unit-circle) joint."""
    if joint.nq == 1:
        q[joint.idx_q] = value
    elif joint.nq == 2 and joint.nv == 1:
        q[joint.idx_q] = np.cos(value)
        q[joint.idx_q + 1] = np.sin(value)
    else:
        raise ValueError(f"joint '{joint.shortname()}' with nq {joint.nq} cannot be mapped")


class PinkTick(ColdStartTick):
    """One pink tick without a Drake Context (tests, benchmarks): ``solve(state)``
    returns ``(qdot [rad/s], status)`` with STATUS_NAMES (no slacks nor iterations)."""

    def __init__(
        self,
        arm: PinocchioArm,
        params: PinkParameters,
        controller: ControllerConfig,
        nominal_posture: np.ndarray,
        obstacles: Sequence[ObstacleParameters] = (),
    ) -> None:
        """``obstacles``: kept away by pink's SelfCollisionBarrier
        (``systems.peers.obstacles.PinkObstacles``); the moving ones are posed before each
        tick (``set_obstacle_poses``), at their rest poses until then."""
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        pin = _import_pin()
        self._pin = pin
        self._pink = pink
        params = copy.deepcopy(params)
        controller = copy.deepcopy(controller)
        params.validate()
        self._params = params
        self.arm = arm
        n = arm.num_joints
        self._n = n
        nominal = np.asarray(nominal_posture, dtype=float)
        if nominal.shape != (n,) or not np.all(np.isfinite(nominal)):
            raise ValueError(f"nominal_posture = {nominal}: must be {n} finite joint positions")
        dt = controller.control_period
        self._dt = dt
        self._k1 = controller.k1
        self._feedforward = controller.feedforward
        # The model the limits read: the model's limits less the margin, the velocity
        # limits scaled (a copy: PinocchioArm's model keeps the description's limits).
        model = pin.Model(arm.model)
        # Only one-coordinate joints with finite limits: a continuous joint's (cos, sin)
        # have the bounds +-1 of the unit circle, not angles.
        margin = controller.position_limit_margin
        upper, lower = model.upperPositionLimit.copy(), model.lowerPositionLimit.copy()
        for joint in model.joints[1:]:
            i = joint.idx_q
            if joint.nq == 1 and upper[i] < 1e20 and lower[i] > -1e20:
                upper[i] -= margin
                lower[i] += margin
        model.upperPositionLimit, model.lowerPositionLimit = upper, lower
        model.velocityLimit = controller.velocity_limit_scale * model.velocityLimit
        self.model = model
        self.obstacles = None
        self._barriers = None
        self._moving = any(o.motion.moving for o in obstacles)
        collision = {}
        if obstacles:
            self.obstacles = PinkObstacles(arm, obstacles, controller.collision, params)
            self._barriers = [self.obstacles.barrier]
            collision = dict(
                collision_model=self.obstacles.model, collision_data=self.obstacles.data
            )
        self.configuration = pink.Configuration(
            model, model.createData(), arm.to_pinocchio(nominal), **collision
        )
        orientation = [params.orientation_cost] * 3
        if params.free_rotation_about_z:
            orientation[2] = 0.0
        self.frame_task = FrameTask(
            TOOL_FRAME,
            position_cost=params.position_cost,
            orientation_cost=orientation,
            gain=min(1.0, controller.k1 * dt),
        )
        self.posture_task = PostureTask(
            cost=params.posture_cost, gain=min(1.0, params.posture_gain * dt)
        )
        self.posture_task.set_target(arm.to_pinocchio(nominal))
        self.tasks = [self.frame_task, self.posture_task]
        self.limits = [
            ConfigurationLimit(model, config_limit_gain=params.config_limit_gain),
            VelocityLimit(model),
        ]
        self._v_max = model.velocityLimit[arm.v_index]
        self._q_lower = model.lowerPositionLimit
        self._q_upper = model.upperPositionLimit
        self._q_pin = arm.to_pinocchio(nominal)
        self._R_UW = arm.X_WU.rotation.T.copy()
        self._p_WU = arm.X_WU.translation.copy()
        self._solver = params.solver
        self._damping = params.damping

    @property
    def parameters(self) -> PinkParameters:
        return copy.deepcopy(self._params)

    @property
    def has_moving_obstacles(self) -> bool:
        return self._moving

    def set_obstacle_poses(self, X_WO: Sequence[RigidTransform]) -> None:
        """The obstacles' poses (one per obstacle, in W) for the next ticks (scratch of
        the collision model, written before each tick as the arm's q is)."""
        if self.obstacles is not None:
            self.obstacles.set_poses(X_WO)

    @property
    def num_joints(self) -> int:
        return self._n

    def target(self, state: TaskState):
        """The FrameTask's target pose of T in Pinocchio's universe (a ``pin.SE3``)."""
        kin = state.kinematics
        ref = state.reference
        p = ref.p_WC
        if self._feedforward and self._k1 > 0:
            p = p + ref.v_WC / self._k1
        R_WT = kin.R_WT
        R_target = _turn_onto(R_WT[:, 2], ref.z_C) @ R_WT
        R_UW = self._R_UW
        return self._pin.SE3(R_UW @ R_target, R_UW @ (p - self._p_WU))

    def step(self, state: TaskState, previous_fallbacks: float, guess=None):
        """One tick as VelocityController calls it: ``(qdot, status, None)``."""
        status = self.new_status(previous_fallbacks)
        if not state.valid or not np.all(np.isfinite(state.q)):
            return self._fallback(status)
        try:
            target = self.target(state)
            q_pin = self.arm.to_pinocchio(state.q, self._q_pin)
            self.configuration.update(q_pin)
            self.frame_task.set_target(target)
            v = self._pink.solve_ik(
                self.configuration,
                self.tasks,
                self._dt,
                solver=self._solver,
                damping=self._damping,
                limits=self.limits,
                barriers=self._barriers,
                safety_break=False,
            )
        except Exception:  # NoSolutionFound, or anything else: a failed tick
            return self._fallback(status)
        qdot = np.asarray(v, dtype=float)[self.arm.v_index]
        if not np.all(np.isfinite(qdot)):
            return self._fallback(status)
        tol = 1e-6 * np.maximum(1.0, self._v_max)
        at_limit = np.abs(qdot) >= self._v_max - tol
        return qdot, self.solved(status, np.count_nonzero(at_limit)), None

    def _fallback(self, status: np.ndarray):
        return np.zeros(self._n), self.fell_back(status), None


def _turn_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking the unit vector a onto the unit vector b
    (Rodrigues' formula; the cross product written out: np.cross costs far more here)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    k0, k1, k2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    s = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    c = a0 * b0 + a1 * b1 + a2 * b2
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite: a half turn about an axis perpendicular to a.
        perp = np.array([0.0, a2, -a1]) if abs(a0) < 0.9 else np.array([-a2, 0.0, a0])
        k = perp / np.linalg.norm(perp)
        return 2.0 * np.outer(k, k) - np.eye(3)
    k0, k1, k2 = k0 / s, k1 / s, k2 / s
    K = np.array(((0.0, -k2, k1), (k2, 0.0, -k0), (-k1, k0, 0.0)))
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


class PinkController(PeerController):
    """pink on the paper's task (``controller.method: pink``), with the QP controller's
    ports.

    .. pydrake_system::

        name: PinkController
        input_ports:
        - task_state
        - X_WO (moving obstacles)
        output_ports:
        - commanded_velocity
        - status

    ``task_state``: the MeasureEvaluator's ``TaskState``. ``commanded_velocity``: qdot
    [rad/s] (n), held between ticks (zero before the first). ``status``: STATUS_NAMES
    (success, fallbacks and their count, joints at their velocity limit). The pink
    Configuration is a per-tick scratch (updated from the task state's q every tick):
    no state lives outside the Context.
    """

    def __init__(
        self,
        arm: PinocchioArm,
        params: PinkParameters,
        controller: ControllerConfig,
        nominal_posture: np.ndarray,
        obstacles: Sequence[ObstacleParameters] = (),
    ) -> None:
        tick = PinkTick(arm, params, controller, nominal_posture, obstacles)
        super().__init__(tick, controller.control_period)
