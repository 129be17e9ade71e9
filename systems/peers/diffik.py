"""Drake's own differential IK on the paper's task, as a peer of the QP controller.

Notation: W world, T tool tip, C contact frame (x_C curve tangent, z_C plate normal).

Each tick, the desired spatial velocity of T, expressed in C, is

    v_CT = R_CW (k1 (p_WC - p_WT) [+ v_WC])      the tool on the curve, the QP's gain k1
    w_CT = R_CW (k1 (z_T x z_C))                 z_T turned onto z_C at the same rate

and Drake's ``DoDifferentialInverseKinematics(q, v, V, J, parameters)`` (the overload
that takes the Jacobian, here ``J`` rotated into C) finds the joint velocities, with the
rotation about z_C left free through the end-effector velocity flag
``[1, 1, 0, 1, 1, 1]``, and the joint position and velocity limits of the arm.

Acceleration and jerk limits (``controller.joint_acceleration_limit``,
``joint_jerk_limit``): DiffIK takes acceleration limits of its own
(``set_joint_acceleration_limits``: ``(v_next - v_current) / dt`` within them), with
``v_current`` the previous command; it has no jerk limit, so with one the acceleration
limits passed are narrowed each tick to the jerk window after the previous two commands
(``_fast_kernels.command_window``: the acceleration window wins where the two exclude
each other). DiffIK's position limits stay its own (``q + dt v_next`` within them, not
the QP's braking speed): where they and the acceleration window exclude each other,
DiffIK finds no solution and the tick falls back, braking as hard as the limits allow
(``qp_controller.fallback_command``). Its velocities are clamped into the rate window
(OSQP meets the bounds to its tolerance; the command meets them exactly).

Why this orientation choice: DiffIK tracks a spatial velocity with equality rows; it
cannot express the paper's 30-degree cone (an inequality). Holding z_T on z_C is the
nearest task DiffIK can state (the cone's axis); the tangential tool rotation, which
the paper's task does not constrain either, is left free. A Drake user would write the
same. DiffIK has no singular-region row and no task measure: the comparison with the
QP shows what they buy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)

from redres.systems.kinematics import ArmKinematics
from redres.systems.qp_controller import (
    ColdStartTick,
    ControllerConfig,
    VelocityController,
    fallback_command,
)
from redres.systems.qp_terms import JointLimitRows
from redres.systems.task_state import TaskState

__all__ = ["DiffIkController", "DiffIkParameters", "DiffIkTick", "desired_spatial_velocity"]

_SOLVED = DifferentialInverseKinematicsStatus.kSolutionFound
_NO_SOLUTION = DifferentialInverseKinematicsStatus.kNoSolutionFound


@dataclass(frozen=True)
class DiffIkParameters:
    """What DiffIK takes of a run's ``controller`` section (``controller.method: diffik``):
    the tracking gain and feed-forward, the control rate and the joint limits, as the QP
    has them, so that both controllers get the same task. Frozen: built once from the
    configuration (:meth:`from_controller`) and never changed after."""

    k1: float = 5.0  # [1/s] tracking gain of position and of the z_T alignment
    feedforward: bool = False  # add v_WC to the desired tool velocity
    control_rate: float = 200.0  # [Hz] DiffIK's time step is its period
    position_limit_margin: float = 0.02  # [rad] inside each position limit
    velocity_limit_scale: float = 1.0  # fraction of the model's velocity limits
    # [rad/s^2], [rad/s^3]: one value or one per joint (a tuple); None: no limit.
    joint_acceleration_limit: float | tuple[float, ...] | None = None
    joint_jerk_limit: float | tuple[float, ...] | None = None

    @classmethod
    def from_controller(cls, c: ControllerConfig) -> DiffIkParameters:
        """The DiffIK parameters of a ``controller`` section."""

        def frozen(value):
            return tuple(map(float, value)) if isinstance(value, list) else value

        return cls(
            k1=float(c.k1),
            feedforward=bool(c.feedforward),
            control_rate=float(c.control_rate),
            position_limit_margin=float(c.position_limit_margin),
            velocity_limit_scale=float(c.velocity_limit_scale),
            joint_acceleration_limit=frozen(c.joint_acceleration_limit),
            joint_jerk_limit=frozen(c.joint_jerk_limit),
        )

    @property
    def control_period(self) -> float:
        """[s]"""
        return 1.0 / self.control_rate


def desired_spatial_velocity(state: TaskState, k1: float, feedforward: bool) -> np.ndarray:
    """``V_CT = [w_CT; v_CT]`` (6,) [rad/s; m/s], Drake's order, expressed in C (see the
    module docstring)."""
    kin = state.kinematics
    ref = state.reference
    v = k1 * (ref.p_WC - kin.p_WT)
    if feedforward:
        v = v + ref.v_WC
    z_T, z_C = kin.R_WT[:, 2], ref.z_C
    # z_T x z_C written out (np.cross costs far more on 3-vectors).
    w = k1 * np.array(
        (
            z_T[1] * z_C[2] - z_T[2] * z_C[1],
            z_T[2] * z_C[0] - z_T[0] * z_C[2],
            z_T[0] * z_C[1] - z_T[1] * z_C[0],
        )
    )
    R_CW = ref.R_WC.T
    return np.concatenate((R_CW @ w, R_CW @ v))


class DiffIkTick(ColdStartTick):
    """One DiffIK tick without a Drake context (tests, benchmarks): ``step(state,
    previous_fallbacks, guess)`` returns ``(qdot [rad/s], status, None)`` with the
    controller's STATUS_NAMES (slacks and iterations are 0: DiffIK has none it reports);
    DiffIK has no solver start to carry (``num_guess`` 0). ``solve(state)`` returns
    ``(qdot, status)``."""

    def __init__(self, kin: ArmKinematics, params: DiffIkParameters) -> None:
        n = kin.num_joints
        self._n = n
        self._k1 = params.k1
        self._feedforward = params.feedforward
        p = DifferentialInverseKinematicsParameters(n, n)
        p.set_time_step(params.control_period)
        margin = params.position_limit_margin
        self._lower = kin.position_lower_limits + margin
        self._upper = kin.position_upper_limits - margin
        p.set_joint_position_limits((self._lower, self._upper))
        self._vmax = params.velocity_limit_scale * kin.velocity_limits
        p.set_joint_velocity_limits((-self._vmax, self._vmax))
        # The rotation about z_C (the third angular component in C) is left free.
        p.set_end_effector_velocity_flag([True, True, False, True, True, True])
        self._params = p
        self._dt = params.control_period
        # The rate limits: their window (qp_terms.JointLimitRows, also the fallback's).
        self._rates = JointLimitRows(
            self._lower, self._upper, self._vmax, 0.0, params.joint_acceleration_limit,
            params.joint_jerk_limit,
        )  # fmt: skip
        for name in ("joint_acceleration_limit", "joint_jerk_limit"):
            value = getattr(params, name)
            if isinstance(value, tuple) and len(value) not in (1, n):
                raise ValueError(f"{name} has {len(value)} entries: the arm has {n} joints")
        self.rate_limited = self._rates.rate_limited
        self._jerk_limited = params.joint_jerk_limit is not None
        if self.rate_limited and not self._jerk_limited:
            a = self._rates.acceleration_limits
            p.set_joint_acceleration_limits((-a, a))
        self._zero = np.zeros(n)
        self._J_C = np.zeros((6, n))  # scratch of every tick (Drake copies its inputs)
        self._V_C = np.zeros(6)
        self._v = np.zeros(3)
        self._w = np.zeros(3)
        # A bound is reported active within 1e-9 of it (relative for the velocities).
        self._vmax_active = self._vmax - 1e-9 * np.maximum(1.0, self._vmax)
        self._lower_active = self._lower + 1e-9
        self._upper_active = self._upper - 1e-9

    @property
    def parameters(self) -> DifferentialInverseKinematicsParameters:
        """The DiffIK parameters every tick passes to Drake (time step, joint limits less
        the margin, the end-effector velocity flag)."""
        return self._params

    def step(self, state: TaskState, previous_fallbacks: float, guess=None, previous_commands=None):
        # The hot path, written for Python's overhead (``python -m
        # redres.experiments.bench.peers``: "diffik_tick" against the bare "diffik" call):
        # J_C and V_C written into preallocated arrays (np.matmul's ``out``), the cross
        # product and the limits' tests without temporaries. The same operations as
        # ``desired_spatial_velocity`` and the J_C of the module docstring, so the same
        # numbers to the bit.
        status = self.new_status(previous_fallbacks)
        v_current = self._zero
        if self.rate_limited:
            if previous_commands is None:  # the arm at rest
                previous_commands = (self._zero, self._zero)
            v_current = previous_commands[0]
            self._rates.set_previous_commands(*previous_commands)
        if not state.valid:
            return self._fallback(status)
        kin = state.kinematics
        ref = state.reference
        k1 = self._k1
        J = kin.J
        R_CW = ref.R_WC.T
        J_C, V_C, v, w = self._J_C, self._V_C, self._v, self._w
        # Drake's spatial-velocity rows are [w; v]; ours [J_t; J_w]. Both rotated into C.
        np.matmul(R_CW, J[3:], out=J_C[:3])
        np.matmul(R_CW, J[:3], out=J_C[3:])
        np.subtract(ref.p_WC, kin.p_WT, out=v)
        v *= k1
        if self._feedforward:
            v += ref.v_WC
        R_WT = kin.R_WT
        a0, a1, a2 = R_WT[0, 2], R_WT[1, 2], R_WT[2, 2]  # z_T
        b0, b1, b2 = R_CW[2, 0], R_CW[2, 1], R_CW[2, 2]  # z_C
        w[0] = a1 * b2 - a2 * b1
        w[1] = a2 * b0 - a0 * b2
        w[2] = a0 * b1 - a1 * b0
        w *= k1
        np.matmul(R_CW, w, out=V_C[:3])
        np.matmul(R_CW, v, out=V_C[3:])
        n = self._n
        q = state.q
        if self.rate_limited:
            window = self._rates.command_window(self._dt)
            if self._jerk_limited:  # the acceleration limits narrowed to the jerk window
                self._params.set_joint_acceleration_limits(
                    tuple((w - v_current) / self._dt for w in window)
                )
        try:
            result = DoDifferentialInverseKinematics(q, v_current, V_C, J_C, self._params)
        except Exception:  # a solver that throws is a failed tick, never a crash
            return self._fallback(status)
        # As Drake's DifferentialInverseKinematicsIntegrator: only kNoSolutionFound holds
        # still; kStuck comes with the (scaled-down) velocities DiffIK found, applied.
        result_status = result.status
        qdot = result.joint_velocities
        if result_status == _NO_SOLUTION or qdot is None:
            return self._fallback(status)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        # A sum is finite only if every entry is (an overflow is a fallback too).
        if qdot.shape != (n,) or not math.isfinite(qdot.sum()):
            return self._fallback(status)
        if self.rate_limited:
            qdot = np.clip(qdot, *window)
        q_next = q + self._dt * qdot
        at_limit = np.abs(qdot) >= self._vmax_active
        at_limit |= q_next <= self._lower_active
        at_limit |= q_next >= self._upper_active
        success = float(result_status == _SOLVED)
        return qdot, self.solved(status, np.count_nonzero(at_limit), success), None

    def _fallback(self, status: np.ndarray):
        return fallback_command(self._rates, self._dt), self.fell_back(status), None


class DiffIkController(VelocityController):
    """Drake's differential IK on the paper's task: the QP controller's ports, so that
    it drops into the same diagram (``controller.method: diffik``).

    .. pydrake_system::

        name: DiffIkController
        input_ports:
        - task_state
        output_ports:
        - commanded_velocity
        - status

    ``task_state``: the MeasureEvaluator's ``TaskState`` (J, the tool pose, the
    reference). ``commanded_velocity``: qdot [rad/s] (n), held between ticks.
    ``status``: STATUS_NAMES (DiffIK reports success, fallbacks and active joint limits).
    What each DiffIK status commands, as Drake's ``DifferentialInverseKinematicsIntegrator``
    does: ``kSolutionFound`` its velocities (``solver_success`` 1); ``kStuck`` (it cannot
    follow the desired direction within the limits) the scaled-down velocities it
    returns, ``solver_success`` 0 (counted in the summary's solver failures, not as a
    fallback); ``kNoSolutionFound``, a non-finite input or a solver that throws, zero
    joint velocity, counted as a fallback as for the QP.
    """

    def __init__(self, kin: ArmKinematics, params: DiffIkParameters) -> None:
        super().__init__(DiffIkTick(kin, params), kin.num_joints, params.control_period)
