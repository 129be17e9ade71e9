"""The paper's QP velocity controller as a discrete Drake system.

Notation: W world (robot base), E end-effector, T tool tip, P plate, C contact frame
(x_C curve tangent, z_C plate normal). Positions [m], angles [rad], time [s].

Methods (paper, Sec. VI-B):
  * 0 -- fulfil the constraints (singular region, tracking, orientation cone) only;
  * 1 -- also optimise eta3 with fixed weights ``w_alpha = w_beta`` (200);
  * 2 -- also optimise eta3 with ``w_alpha`` = 200 and ``w_beta = (1 - cos(phi)) w_alpha``
    computed every tick.

The QP (see ``systems.qp_terms``) is built once with Drake's ``MathematicalProgram``;
each tick updates its coefficients in place and solves it with Drake's ``OsqpSolver``.
The previous solution is passed as the initial guess (Drake 1.51's OsqpSolver sets OSQP
up anew on every call and does not use it; it is passed so that a solver that warm-starts
will).

Safe fallback: when an input is not finite, the solver fails, or its solution is not
finite, the command is **zero joint velocity** (hold still), the tick is counted in the
status (``fallback_count``) and nothing non-finite ever leaves the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import (
    MathematicalProgram,
    MathematicalProgramResult,
    OsqpSolver,
    SolverOptions,
)
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.kinematics import ArmKinematics
from systems.measures import MeasureCache, computed_weight
from systems.qp_terms import (
    JointLimitBounds,
    JointVelocityCost,
    OrientationRow,
    QpTerm,
    SingularityRow,
    TaskMeasureCost,
    Tick,
    TrackingRow,
)

__all__ = ["STATUS_NAMES", "TaskQpController", "TaskQpParameters", "TaskQpSolver"]


@dataclass(frozen=True)
class TaskQpParameters:
    """Gains [1/s], bounds, weights and limits of the QP (see diagrams.config for the
    defaults and the reasons behind them)."""

    method: int = 2
    feedforward: bool = False
    formulation: str = "velocity"
    control_period: float = 0.005  # [s]
    w_alpha: float = 200.0
    w_beta: float = 200.0
    joint_velocity_weight: float = 1000.0  # [s^2/rad^2]
    k0: float = 1.0
    b0: float = 0.03
    w0: float = 1e8
    k1: float = 5.0
    w1: float = 1e7
    k2: float = 1.0
    b2: float = float(np.cos(np.pi / 6))
    w2: float = 1e7
    position_limit_margin: float = 0.02  # [rad]
    velocity_limit_scale: float = 1.0
    active_tolerance: float = 1e-6
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000
    polishing: bool = True

    def __post_init__(self) -> None:
        if self.method not in (0, 1, 2):
            raise ValueError(f"method = {self.method}: must be 0, 1 or 2")
        if self.formulation not in ("velocity", "force"):
            raise ValueError(f"formulation = {self.formulation!r}: must be 'velocity' or 'force'")
        if not self.control_period > 0:
            raise ValueError(f"control_period = {self.control_period}: must be > 0")


#: The entries of the controller's ``status`` output, in order.
STATUS_NAMES = (
    "solver_success",  # 1 when OSQP solved this tick's QP
    "fallback",  # 1 when this tick's command is the safe zero-velocity fallback
    "fallback_count",  # fallback ticks so far
    "nu0",  # slack of the singular-region row [1/s]
    "nu1_norm",  # |slack| of the tracking row [m/s]
    "nu2",  # slack of the orientation row [1/s]
    "singularity_row_active",  # 1 when the eta0 row is at its bound
    "orientation_row_active",  # 1 when the eta2 row is at its bound
    "joint_limits_active",  # how many joint velocity/position bounds are at their bound
    "solver_iterations",  # OSQP iterations
    "w_beta",  # this tick's weight of beta_z (0 for method 0, which has no eta3 term)
)
_S = {name: i for i, name in enumerate(STATUS_NAMES)}


def _all_finite(*arrays: np.ndarray) -> bool:
    """True when every entry is finite (a sum of squares overflows only for entries
    beyond 1e150, which are treated as not finite: the safe fallback)."""
    total = 0.0
    for a in arrays:
        flat = a.ravel()
        total += flat @ flat
    return bool(np.isfinite(total))


class TaskQpSolver:
    """The QP and its solve, usable without a Drake context (tests, benchmarks, scripts).

    ``solve(q, p_WC, v_WC, R_WC)`` returns ``(qdot [rad/s], status)`` for one tick.
    """

    def __init__(
        self,
        kin: ArmKinematics,
        params: TaskQpParameters,
        solver=None,
        measure_cache: MeasureCache | None = None,
    ) -> None:
        self._kin = kin
        self._measures = MeasureCache(kin) if measure_cache is None else measure_cache
        self._params = params
        n = kin.num_joints
        self._n = n
        self._solver = OsqpSolver() if solver is None else solver
        self._options = SolverOptions()
        sid = OsqpSolver.id()
        self._options.SetOption(sid, "eps_abs", params.eps_abs)
        self._options.SetOption(sid, "eps_rel", params.eps_rel)
        self._options.SetOption(sid, "max_iter", int(params.max_iter))
        self._options.SetOption(sid, "polishing", int(params.polishing))
        self._result = MathematicalProgramResult()

        prog = MathematicalProgram()
        qdot = prog.NewContinuousVariables(n, "qdot")
        self._prog = prog
        vmax = params.velocity_limit_scale * kin.velocity_limits
        self._bounds = JointLimitBounds(
            prog,
            qdot,
            kin.position_lower_limits,
            kin.position_upper_limits,
            vmax,
            params.position_limit_margin,
        )
        terms: list[QpTerm] = [
            JointVelocityCost(prog, qdot, params.joint_velocity_weight),
            SingularityRow(prog, qdot, params.k0, params.b0, params.w0),
            TrackingRow(prog, qdot, params.k1, params.w1, params.feedforward),
            OrientationRow(prog, qdot, params.k2, params.b2, params.w2),
            self._bounds,
        ]
        if params.method in (1, 2):
            terms.append(TaskMeasureCost(prog, qdot, params.w_alpha, params.formulation))
        self._terms = terms
        self._qdot_index = np.asarray(prog.FindDecisionVariableIndices(qdot))
        self._x_guess = np.zeros(prog.num_vars())
        # Where each piece's reports go in the status vector.
        self._reporters = [term for term in terms if term.report_names]
        self._report_index = np.array(
            [_S[name] for term in self._reporters for name in term.report_names], dtype=int
        )

    @property
    def prog(self) -> MathematicalProgram:
        return self._prog

    @property
    def params(self) -> TaskQpParameters:
        return self._params

    @property
    def num_joints(self) -> int:
        return self._n

    def w_beta(self, cos_phi: float) -> float:
        """This tick's weight of beta_z: fixed (method 1) or computed (method 2)."""
        p = self._params
        if p.method == 2:
            return computed_weight(p.w_alpha, cos_phi)
        return p.w_beta if p.method == 1 else 0.0

    def solve(
        self,
        q: np.ndarray,
        p_WC: np.ndarray,
        v_WC: np.ndarray,
        R_WC: np.ndarray,
        previous_fallbacks: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One tick: joint velocities [rad/s] (n,) and the status vector (STATUS_NAMES)."""
        status = np.zeros(len(STATUS_NAMES))
        status[_S["fallback_count"]] = previous_fallbacks
        if not _all_finite(q, p_WC, v_WC, R_WC):
            return self._fallback(status)
        kin, measures = self._measures.get(q, R_WC)
        w_beta = self.w_beta(measures.cos_phi)
        tick = Tick(q, kin, measures, p_WC, v_WC, R_WC, w_beta, self._params.control_period)
        for term in self._terms:
            term.update(tick)
        status[_S["w_beta"]] = w_beta
        try:
            self._solver.Solve(self._prog, self._x_guess, self._options, self._result)
        except Exception:  # a solver that throws is a failed tick, never a crash
            return self._fallback(status)
        result = self._result
        if not result.is_success():
            return self._fallback(status)
        x = result.get_x_val()
        if not np.isfinite(x @ x):
            return self._fallback(status)
        self._x_guess = x
        # OSQP meets bounds to its tolerance; the command meets them exactly.
        qdot = np.minimum(np.maximum(x[self._qdot_index], self._bounds.lb), self._bounds.ub)
        status[_S["solver_success"]] = 1.0
        status[_S["solver_iterations"]] = result.get_solver_details().iter
        tol = self._params.active_tolerance
        values: list[float] = []
        for term in self._reporters:
            values.extend(term.report(x, tol))
        status[self._report_index] = values
        return qdot, status

    def _fallback(self, status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        status[_S["fallback"]] = 1.0
        status[_S["fallback_count"]] += 1.0
        status[_S["solver_success"]] = 0.0
        self._x_guess = np.zeros_like(self._x_guess)
        return np.zeros(self._n), status


class TaskQpController(LeafSystem):
    """The QP velocity controller: a periodic discrete update at the control rate.

    .. pydrake_system::

        name: TaskQpController
        input_ports:
        - position
        - p_WC
        - v_WC
        - R_WC
        output_ports:
        - commanded_velocity
        - status

    ``position``: the arm's joint positions q [rad] (n). ``p_WC`` [m], ``v_WC`` [m/s]:
    the contact reference in W. ``R_WC``: the contact frame, its columns x_C, y_C, z_C
    stacked (9). ``commanded_velocity``: qdot [rad/s] (n), held between ticks (zero
    before the first tick). ``status``: see ``STATUS_NAMES``.
    """

    def __init__(
        self,
        kin: ArmKinematics,
        params: TaskQpParameters,
        solver=None,
        measure_cache: MeasureCache | None = None,
    ) -> None:
        """``measure_cache``: share one with the diagram's MeasureEvaluator (see
        ``systems.measures.MeasureCache``); by default the controller has its own."""
        super().__init__()
        self._qp = TaskQpSolver(kin, params, solver, measure_cache)
        n = kin.num_joints
        self._position_port = self.DeclareVectorInputPort("position", n)
        self._p_WC_port = self.DeclareVectorInputPort("p_WC", 3)
        self._v_WC_port = self.DeclareVectorInputPort("v_WC", 3)
        self._R_WC_port = self.DeclareVectorInputPort("R_WC", 9)
        self._command_index = self.DeclareDiscreteState(n)
        self._status_index = self.DeclareDiscreteState(len(STATUS_NAMES))
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=params.control_period, offset_sec=0.0, update=self._update
        )
        self.DeclareStateOutputPort("commanded_velocity", self._command_index)
        self.DeclareStateOutputPort("status", self._status_index)

    @property
    def qp(self) -> TaskQpSolver:
        return self._qp

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        q = self._position_port.Eval(context)
        p_WC = self._p_WC_port.Eval(context)
        v_WC = self._v_WC_port.Eval(context)
        R_WC = np.reshape(self._R_WC_port.Eval(context), (3, 3), order="F")
        previous = context.get_discrete_state(self._status_index).GetAtIndex(_S["fallback_count"])
        qdot, status = self._qp.solve(q, p_WC, v_WC, R_WC, previous)
        discrete_state.get_mutable_vector(self._command_index).SetFromVector(qdot)
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)


def status_index(name: str) -> int:
    """Index of ``name`` in the status vector."""
    return _S[name]
