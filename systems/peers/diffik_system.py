"""Drake's ``DifferentialInverseKinematicsSystem`` on the paper's task, as a peer of the QP.

Notation: W world (robot base), E end-effector frame, T tool tip, C contact frame (x_C
curve tangent, z_C plate normal), P the plate at rest; Drake's own names: the task frame
(here ``redres_task``, fixed in W with the plate's rest orientation R_WP) and the goal
frame G (here ``redres_tool_tip``, T fixed on E at X_ET).

Drake 1.51's ``DifferentialInverseKinematicsSystem`` (pydrake.multibody.inverse_kinematics)
builds, on every evaluation of its ``commanded_velocity`` output, a MathematicalProgram
from a ``Recipe`` of ingredients and solves it with OSQP. It is configured here as a
Drake user would configure it for this task, each choice for a reason:

  * **Desired velocities, not poses** (``desired_cartesian_velocities``): the task is a
    moving point and a direction, and the QP peers track ``v = k1 (p_WC - p_WT)
    [+ v_WC]``; the same law (the controller section's ``k1`` and ``feedforward``) is
    handed to Drake, so that every method tracks with the same gain. The angular part is
    ``w = k1 (z_T x z_C)``: z_T turned onto z_C at the same rate, as for ``diffik``
    (DiffIK cannot state the paper's 30-degree cone, an inequality; its axis is the
    nearest task it can state). Both are expressed in the task frame.
  * **Task frame = the plate at rest** (``redres_task``, R_WP): the axis masks of
    Drake's costs select components of V_TG expressed in the task frame, so the mask
    ``[1, 1, 0, 1, 1, 1]`` (order ``[wx, wy, wz, vx, vy, vz]``) leaves the rotation
    about the plate normal z_P = z_C free (``free_rotation_about_normal``). On a moving
    plate the freed axis is the rest normal (the task frame is welded to W).
  * **LeastSquaresCost** ``G |S (Vd_TG - J v)|^2`` with ``G = cartesian_qp_weight`` =
    100 and **JointCenteringCost** ``|P (v - K (q_nominal - q))|^2`` (P the null space
    of ``S J``, K = ``posture_gain`` [1/s]) with the same mask: Drake's documentation
    advises weighting the primary cost about 100 times the centering cost and giving
    both the same masks. The nominal posture (``nominal_posture`` port) is the start
    posture: the redundancy is spent returning to it (Drake's suggested "home" posture).
  * **JointVelocityLimitConstraint** with the model's position and velocity limits (the
    velocity limits scaled by ``controller.velocity_limit_scale``), ``min_margin`` =
    ``controller.position_limit_margin`` (the velocity toward a limit is zero that close
    to it, as the QP's margin) and ``influence_margin`` (Drake's default 0.1 rad: full
    speed beyond it). This is Drake's way to respect position limits: it attenuates the
    velocity bound near a limit; no row on ``q + dt qdot``.
  * **CartesianVelocityLimitConstraint** only when ``cartesian_velocity_limit`` is
    given (the slow curve needs none).
  * **CollisionConstraint** when the run has obstacles and ``controller.collision``'s
    rows are on (``enabled``): the description's collision shapes (loaded as the
    diagram loads them) and the obstacles (``systems.peers.obstacles``: welded at rest,
    on six joints of their own when they move, posed from the ``X_WO`` input each
    tick) are the checker's geometry; Drake keeps every robot-obstacle pair within
    ``influence_distance`` above ``safety_distance``, one step ahead
    (``phi_s <= phi + dphi/dq v dt``). Without ``self_collision`` the robot's own pairs
    are filtered out of the checker (the diagram's rows check none either); with it,
    the checker's own filters apply (adjacent bodies, the description's filter groups),
    not ``adjacent_links``. The plate is not in the checker. Drake's constraint has no
    term for an obstacle's own velocity (the QP rows' ``n^T u``): a moving obstacle
    closes in by what it moves in a tick before the next one pushes back (the obstacles
    how-to gives the demo's figures). The tracking is a cost weighted
    ``cartesian_qp_weight`` against the posture's: at Drake's advised 100, the tool
    leaves the curve while the elbow dodges (far less at 1e4).
  * A ``SceneGraphCollisionChecker`` of the arm alone (Drake's system requires one; it
    holds the plant), with one implicit context (the controller calls it from one
    thread).

Why a LeafSystem around Drake's system, not a Diagram with Drake's system in it: Drake's
system is stateless and computes its output on every evaluation (in a continuous-time
diagram, at every integrator step), and throws on a non-finite position. The wrapper
(``DiffIkSystemController``, a ``VelocityController`` like the other methods) evaluates
it once per control tick, on its own private Context whose input ports are fixed once
and updated in place (no new values are allocated per tick), holds the command, and keeps
the status (STATUS_NAMES, the fallback count in the Context). The private Context holds
only input values and caches, no state: Drake's system has none.

Status: Drake's system reports no solver status; when OSQP fails it logs a warning and
commands zero velocity. A tick whose command is exactly zero while the desired velocity
is not is counted as that fallback (``solver_success`` 0, ``fallback`` 1). A non-finite
task state, or an evaluation that throws, commands zero velocity, counted as a fallback.
``joint_limits_active`` counts the joints at their (attenuated) velocity bound.

OSQP's "Polishing not needed" line: Drake's system solves with OSQP's polishing on
(its options are fixed inside it), and OSQP then prints that line on stdout on every
tick where no bound is active. The controller sends file descriptor 1 to /dev/null
around each evaluation (flushing C's stdio before restoring it), so that a run's
output stays clean; ``quiet=False`` leaves stdout alone (benchmarks measure both).
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsSystem
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import FixedOffsetFrame
from pydrake.planning import (
    CollisionCheckerParams,
    DofMask,
    JointLimits,
    RobotDiagramBuilder,
    SceneGraphCollisionChecker,
)
from pydrake.systems.framework import BusValue

from redres.models.descriptions import add_arm_model
from redres.systems.kinematics import ArmKinematics
from redres.systems.obstacles import ObstacleParameters
from redres.systems.peers.obstacles import ObstacleBodies, PeerController, add_obstacle_bodies
from redres.systems.peers.parameters import DiffIkSystemParameters
from redres.systems.qp_controller import (
    ColdStartTick,
    ControllerConfig,
)
from redres.systems.task_state import TaskState

__all__ = [
    "DiffIkSystemController",
    "DiffIkSystemParameters",
    "DiffIkSystemTick",
    "DiffIkSystemArm",
    "active_joint_limits",
    "base_recipe",
    "make_diffik_system",
]

_DiffIk = DifferentialInverseKinematicsSystem

#: The goal frame G (the tool tip T) and the task frame added to the controller's plant.
TOOL_FRAME = "redres_tool_tip"
TASK_FRAME = "redres_task"


@dataclass
class DiffIkSystemArm:
    """Where the arm's description is, to load it into the controller's own plant the
    way the diagram loads it (``models.descriptions.add_arm_model``)."""

    model: str | Path
    end_effector_frame: str
    X_ET: RigidTransform
    base_frame: str | None = None
    locked_positions: dict[str, float] | None = None
    packages: dict[str, str] | None = None


def make_diffik_system(
    arm: DiffIkSystemArm,
    params: DiffIkSystemParameters,
    controller: ControllerConfig,
    R_WP: RotationMatrix,
    obstacles: Sequence[ObstacleParameters] = (),
) -> tuple[DifferentialInverseKinematicsSystem, list[int], str, ObstacleBodies | None]:
    """Drake's system for ``arm`` (see the module docstring): the system, where each of
    the arm's chain joints (base to tip) sits in its plant's q and v, the goal frame's
    scoped name, and the obstacles' bodies (None without obstacles). With
    ``obstacles``, the arm's collision shapes and the obstacles (``systems.peers.obstacles``)
    are collision geometry of its plant and a CollisionConstraint
    (``controller.collision``'s safety and influence distances) keeps them apart."""
    builder = RobotDiagramBuilder(time_step=0.0)
    plant = builder.plant()
    model = add_arm_model(
        plant,
        arm.model,
        base_frame=arm.base_frame,
        end_effector_frame=arm.end_effector_frame,
        locked_positions=arm.locked_positions,
        packages=arm.packages,
        collision=bool(obstacles),
    )
    frame_E = plant.GetFrameByName(arm.end_effector_frame)
    tool = plant.AddFrame(FixedOffsetFrame(TOOL_FRAME, frame_E, RigidTransform(arm.X_ET)))
    task = plant.AddFrame(FixedOffsetFrame(TASK_FRAME, plant.world_frame(), RigidTransform(R_WP)))
    bodies = add_obstacle_bodies(plant, obstacles) if obstacles else None
    plant.Finalize()
    chain = ArmKinematics(plant, frame_E).joints
    index = [j.position_start() for j in chain]
    extra = 0 if bodies is None else 6 * len(bodies.moving)
    if (
        plant.num_positions() != len(chain) + extra
        or plant.num_velocities() != plant.num_positions()
        or sorted(index) != list(range(len(chain)))
    ):
        raise ValueError(
            f"arm.model = {str(arm.model)!r}: diffik_system needs a plant whose positions "
            f"are the arm's {len(chain)} joints (it has {plant.num_positions() - extra})"
        )
    if bodies is not None:
        bodies.finalize()
    robot = builder.Build()
    checker = SceneGraphCollisionChecker(
        CollisionCheckerParams(
            model=robot,
            robot_model_instances=list(model.instances),
            edge_step_size=0.05,  # [rad] unused: no edge is checked
            env_collision_padding=0.0,
            implicit_context_parallelism=_one_thread(),
        )
    )
    plant = checker.plant()
    n = plant.num_positions()
    if bodies is not None and not controller.collision.self_collision:
        # The arm against the obstacles only (as the diagram's rows without
        # self_collision): every pair of the robot's bodies filtered.
        robot_bodies = [b for i in model.instances for b in plant.GetBodyIndices(i)]
        for a_index, a in enumerate(robot_bodies):
            for b in robot_bodies[a_index + 1 :]:
                checker.SetCollisionFilteredBetween(a, b, True)
    # The limits of the active dofs (the arm's; with moving obstacles the plant has
    # their joints too, after the arm's).
    limits = active_joint_limits(plant, np.arange(len(index)), controller.velocity_limit_scale)
    goal = tool.scoped_name().to_string()
    mask = [1.0, 1.0, 0.0 if params.free_rotation_about_normal else 1.0, 1.0, 1.0, 1.0]
    recipe = base_recipe(params, controller, limits, {goal: mask})
    if params.cartesian_velocity_limit:
        recipe.AddIngredient(
            _DiffIk.CartesianVelocityLimitConstraint(
                _DiffIk.CartesianVelocityLimitConstraint.Config(
                    V_next_TG_limit=np.asarray(params.cartesian_velocity_limit, dtype=float)
                )
            )
        )
    if bodies is not None:
        c = controller.collision
        recipe.AddIngredient(
            _DiffIk.CollisionConstraint(
                _DiffIk.CollisionConstraint.Config(
                    safety_distance=c.safety_distance, influence_distance=c.influence_distance
                )
            )
        )
    active = np.zeros(n, dtype=bool)
    active[index] = True
    dofs = DofMask(n, True) if bodies is None else DofMask(list(active))
    inf = np.inf
    system = _DiffIk(
        recipe=recipe,
        task_frame=task.scoped_name().to_string(),
        collision_checker=checker,
        active_dof=dofs,
        time_step=controller.control_period,
        K_VX=1.0,  # unused: desired velocities, not poses
        Vd_TG_limit=SpatialVelocity([inf, inf, inf], [inf, inf, inf]),
    )
    return system, index, goal, bodies


def active_joint_limits(plant, dofs: np.ndarray, velocity_scale: float) -> JointLimits:
    """Drake's ``JointLimits`` of the DoFs ``dofs`` of ``plant``: its position limits and
    ``velocity_scale`` times its velocity limits (no acceleration limit)."""
    return JointLimits(
        position_lower=plant.GetPositionLowerLimits()[dofs],
        position_upper=plant.GetPositionUpperLimits()[dofs],
        velocity_lower=velocity_scale * plant.GetVelocityLowerLimits()[dofs],
        velocity_upper=velocity_scale * plant.GetVelocityUpperLimits()[dofs],
        acceleration_lower=np.full(len(dofs), -np.inf),
        acceleration_upper=np.full(len(dofs), np.inf),
    )


def base_recipe(
    params: DiffIkSystemParameters,
    controller: ControllerConfig,
    limits: JointLimits,
    masks: dict | None = None,
) -> DifferentialInverseKinematicsSystem.Recipe:
    """The ingredients every configuration of Drake's system here has (the module
    docstring): the LeastSquaresCost (``cartesian_qp_weight``) and the
    JointCenteringCost (``posture_gain``) with the same axis masks (None: none), and the
    JointVelocityLimitConstraint of ``limits``."""
    masks = {} if masks is None else masks
    recipe = _DiffIk.Recipe()
    recipe.AddIngredient(
        _DiffIk.LeastSquaresCost(
            _DiffIk.LeastSquaresCost.Config(
                cartesian_qp_weight=params.cartesian_qp_weight, cartesian_axis_masks=masks
            )
        )
    )
    recipe.AddIngredient(
        _DiffIk.JointCenteringCost(
            _DiffIk.JointCenteringCost.Config(
                posture_gain=params.posture_gain, cartesian_axis_masks=masks
            )
        )
    )
    recipe.AddIngredient(
        _DiffIk.JointVelocityLimitConstraint(
            _DiffIk.JointVelocityLimitConstraint.Config(
                min_margin=controller.position_limit_margin,
                influence_margin=params.influence_margin,
            ),
            limits,
        )
    )
    return recipe


def _one_thread():
    from pydrake.common import Parallelism

    return Parallelism(1)


class _QuietStdout:
    """File descriptor 1 sent to /dev/null while inside (C's stdio flushed first and on
    the way out, so that nothing OSQP printed leaks out later)."""

    def __init__(self) -> None:
        self._devnull = os.open(os.devnull, os.O_WRONLY)
        self._fflush = ctypes.CDLL(None).fflush
        self._saved = -1

    def __enter__(self) -> None:
        self._fflush(None)
        self._saved = os.dup(1)
        os.dup2(self._devnull, 1)

    def __exit__(self, *exc) -> None:
        self._fflush(None)
        os.dup2(self._saved, 1)
        os.close(self._saved)


class DiffIkSystemTick(ColdStartTick):
    """One tick of Drake's system without a Drake Context of ours (tests, benchmarks):
    ``solve(state)`` returns ``(qdot [rad/s], status)`` with STATUS_NAMES.

    ``nominal_posture`` [rad] (n, chain order): the JointCenteringCost's posture (the
    start posture). ``quiet``: see the module docstring. ``obstacles``: the obstacles
    Drake's CollisionConstraint keeps the arm from (``make_diffik_system``); the moving
    ones' poses are given before each tick (``set_obstacle_poses``), at their rest
    poses until then."""

    def __init__(
        self,
        arm: DiffIkSystemArm,
        params: DiffIkSystemParameters,
        controller: ControllerConfig,
        nominal_posture: np.ndarray,
        R_WP: RotationMatrix | None = None,
        quiet: bool = True,
        obstacles: Sequence[ObstacleParameters] = (),
    ) -> None:
        params = copy.deepcopy(params)
        controller = copy.deepcopy(controller)
        params.validate()
        params.check_against(controller, "controller.diffik_system")
        self._params = params
        R_WP = RotationMatrix() if R_WP is None else RotationMatrix(R_WP)
        self.system, index, goal, self._bodies = make_diffik_system(
            arm, params, controller, R_WP, obstacles
        )
        n = len(index)
        self._n = n
        self._index = np.asarray(index, dtype=int)
        nominal = np.asarray(nominal_posture, dtype=float)
        if nominal.shape != (n,) or not np.all(np.isfinite(nominal)):
            raise ValueError(f"nominal_posture = {nominal}: must be {n} finite joint positions")
        self._k1 = controller.k1
        self._feedforward = controller.feedforward
        self._R_PW = R_WP.inverse().matrix()
        self._goal = goal
        plant = self.system.plant()
        self._q_lower = plant.GetPositionLowerLimits()[self._index]
        self._q_upper = plant.GetPositionUpperLimits()[self._index]
        self._v_max = controller.velocity_limit_scale * np.minimum(
            -plant.GetVelocityLowerLimits()[self._index],
            plant.GetVelocityUpperLimits()[self._index],
        )
        self._min_margin = controller.position_limit_margin
        self._influence = params.influence_margin
        self._inv_span = 1.0 / (params.influence_margin - controller.position_limit_margin)
        self._tol = 1e-6 * np.maximum(1.0, self._v_max)  # a bound within this is active
        self._value_type = Value[SpatialVelocity]
        # The private Context: every input fixed once, then updated in place each tick
        # (the handles below point into it: fixing one of its inputs again would free
        # what they point to, so the Context stays private).
        self._context = self.system.CreateDefaultContext()
        q_full = np.zeros(self.system.plant().num_positions())
        q_full[self._index] = nominal
        if self._bodies is not None:
            self._bodies.write_positions(q_full, [o.X_WO0 for o in obstacles])
        self.system.get_input_port_nominal_posture().FixValue(self._context, q_full)
        # Every tick asks each FixedInputPortValue for its data anew: GetMutableData() is
        # what tells the Context's caches (the plant context, the desires) that the value
        # changed; writing into data fetched once would leave them stale.
        self._position = self.system.get_input_port_position().FixValue(self._context, q_full)
        bus = BusValue()
        bus.Set(goal, Value(SpatialVelocity(np.zeros(3), np.zeros(3))))
        self._desired = self.system.get_input_port_desired_cartesian_velocities().FixValue(
            self._context, bus
        )
        self._output = self.system.get_output_port_commanded_velocity()
        self._q_full = q_full
        self._quiet = _QuietStdout() if quiet else None

    @property
    def parameters(self) -> DiffIkSystemParameters:
        """A copy of the parameters the system was built with."""
        return copy.deepcopy(self._params)

    @property
    def has_moving_obstacles(self) -> bool:
        return self._bodies is not None and bool(self._bodies.moving)

    def set_obstacle_poses(self, X_WO: Sequence[RigidTransform]) -> None:
        """The obstacles' poses (one per obstacle, in W) for the next ticks: the moving
        ones' joint positions of the private Context's ``position`` input (scratch,
        written before each tick as the arm's positions are)."""
        if self.has_moving_obstacles:
            self._bodies.write_positions(self._q_full, X_WO)

    @property
    def num_joints(self) -> int:
        return self._n

    def desired_velocity(self, state: TaskState) -> tuple[np.ndarray, np.ndarray]:
        """``(w, v)`` [rad/s, m/s]: the tool tip's desired spatial velocity in the task
        frame (see the module docstring)."""
        kin = state.kinematics
        ref = state.reference
        v = self._k1 * (ref.p_WC - kin.p_WT)
        if self._feedforward:
            v = v + ref.v_WC
        z_T, z_C = kin.R_WT[:, 2], ref.z_C
        w = self._k1 * np.array(
            (
                z_T[1] * z_C[2] - z_T[2] * z_C[1],
                z_T[2] * z_C[0] - z_T[0] * z_C[2],
                z_T[0] * z_C[1] - z_T[1] * z_C[0],
            )
        )
        R_PW = self._R_PW
        return R_PW @ w, R_PW @ v

    def step(self, state: TaskState, previous_fallbacks: float, guess=None):
        """One tick as VelocityController calls it: ``(qdot, status, None)``."""
        status = self.new_status(previous_fallbacks)
        # (A sum is finite only if every entry is; an overflow is a fallback too.)
        q = state.q
        if not state.valid or not math.isfinite(q.sum()):
            return self._fallback(status)
        w, v = self.desired_velocity(state)
        if not math.isfinite(w.sum() + v.sum()):
            return self._fallback(status)
        q_full = self._q_full
        q_full[self._index] = q
        self._position.GetMutableData().get_mutable_value().SetFromVector(q_full)
        self._desired.GetMutableData().get_mutable_value().Set(
            self._goal, self._value_type(SpatialVelocity(w, v))
        )
        try:
            if self._quiet is None:
                command = self._output.Eval(self._context)
            else:
                with self._quiet:
                    command = self._output.Eval(self._context)
        except Exception:  # a solver that throws is a failed tick, never a crash
            return self._fallback(status)
        qdot = np.asarray(command, dtype=float)[self._index]
        if not math.isfinite(qdot.sum()):
            return self._fallback(status)
        if not qdot.any() and (w.any() or v.any()):
            # Drake's own fallback: OSQP failed and the system commanded zero.
            return self._fallback(status)
        return qdot, self.solved(status, np.count_nonzero(self._at_bound(q, qdot))), None

    def velocity_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joint velocity bounds [rad/s] Drake's JointVelocityLimitConstraint
        applies at ``q`` (attenuated near the nearer position limit)."""
        lower_margin = q - self._q_lower
        upper_margin = self._q_upper - q
        near_upper = upper_margin < lower_margin
        # scale = clamp((margin - min_margin) / (influence - min_margin), 0, 1) of the
        # nearer limit; the other bound is the model's.
        margin = np.where(near_upper, upper_margin, lower_margin)
        scale = np.minimum(np.maximum((margin - self._min_margin) * self._inv_span, 0.0), 1.0)
        v_max = self._v_max
        upper = np.where(near_upper, v_max * scale, v_max)
        lower = np.where(near_upper, -v_max, -v_max * scale)
        return lower, upper

    def _at_bound(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        # Most ticks no joint is within influence_margin of a limit: the bounds are the
        # model's (3 ufuncs instead of the attenuation's dozen).
        if min((q - self._q_lower).min(), (self._q_upper - q).min()) >= self._influence:
            return np.abs(qdot) >= self._v_max - self._tol
        lower, upper = self.velocity_bounds(q)
        at = qdot <= lower + self._tol
        at |= qdot >= upper - self._tol
        return at

    def _fallback(self, status: np.ndarray):
        return np.zeros(self._n), self.fell_back(status), None


class DiffIkSystemController(PeerController):
    """Drake's ``DifferentialInverseKinematicsSystem`` on the paper's task
    (``controller.method: diffik_system``), with the QP controller's ports.

    .. pydrake_system::

        name: DiffIkSystemController
        input_ports:
        - task_state
        - X_WO (moving obstacles)
        output_ports:
        - commanded_velocity
        - status

    ``task_state``: the MeasureEvaluator's ``TaskState``. ``commanded_velocity``: qdot
    [rad/s] (n), held between ticks (zero before the first). ``status``: STATUS_NAMES
    (success, fallbacks and their count, the joints at their velocity bound; no slacks
    nor iterations: Drake's system reports none). Configuration and status: see the
    module docstring. With moving ``obstacles``, one more input ``X_WO`` (their poses,
    a list of RigidTransform, as ``systems.obstacles.ObstacleSource`` gives them; read
    at each tick).
    """

    def __init__(
        self,
        arm: DiffIkSystemArm,
        params: DiffIkSystemParameters,
        controller: ControllerConfig,
        nominal_posture: np.ndarray,
        R_WP: RotationMatrix | None = None,
        obstacles: Sequence[ObstacleParameters] = (),
    ) -> None:
        tick = DiffIkSystemTick(arm, params, controller, nominal_posture, R_WP, obstacles=obstacles)
        super().__init__(tick, controller.control_period)
