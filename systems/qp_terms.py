"""The pieces of the controller's QP and the one program that stacks them.

Notation: W world, T tool tip, C contact frame (x_C curve tangent, z_C plate normal).
``qdot`` [rad/s] are the joint velocities the QP decides; the slacks ``nu0`` [1/s],
``nu1`` [m/s] and ``nu2`` [1/s] relax the rows they belong to.

The QP (the paper's Sec. IV with our slacks; the README's "The controller")::

    minimise   c^T qdot + qdot^T Q qdot + w0 nu0^2 + w1 |nu1|^2 + w2 nu2^2
    subject to grad(eta0)^T qdot + nu0 >= -k0 (eta0 - b0)          SingularityRow
               J_t qdot + nu1 = -k1 (p_WT - p_WC) [+ v_WC]            TrackingRows
               grad(eta2)^T qdot + nu2 >= -k2 (eta2 - b2)           OrientationRow
               q + dt qdot within the position limits, |qdot| <= v_max  JointLimitRows
               [|qdot - u1| <= a dt, |qdot - 2 u1 + u2| <= j dt^2: the same box tightened]

Each row piece is a small class whose ``fill`` is a pure function of the tick's
``TaskState``: it writes its rows ``lower <= A qdot + nu <= upper`` into the views it is
given (``rows`` returns them freshly allocated, for tests). The Hessian of
``qdot^T Q qdot`` is constant (``joint_velocity_weight``, given to ``StackedQp``); cost
pieces give this tick's linear term ``c`` (``TaskMeasureCost``, ``GradientCost``).
``StackedQp`` owns the one ``MathematicalProgram``: one ``LinearConstraint`` holding
every row (the joint limits included), one ``QuadraticCost`` (slack weights on its
diagonal, the linear term folded in), both built once and updated in place each tick,
and the solver options. Adding a row means writing one class and listing it where the
controller builds its program.

Drake's ``QuadraticCost`` means ``0.5 x^T H x + b^T x``: hence the factors 2 below.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.solvers import (
    MathematicalProgram,
    MathematicalProgramResult,
    OsqpSolver,
    SolverOptions,
)

from redres.systems import _fast_kernels
from redres.systems.measures import Formulation, TaskMeasureWeights
from redres.systems.task_state import TaskState

__all__ = [
    "ConstraintRows",
    "FusedTaskRows",
    "GradientCost",
    "JointLimitRows",
    "LinearCost",
    "OrientationRow",
    "QpSolution",
    "RowValues",
    "SingularityRow",
    "StackedQp",
    "TaskMeasureCost",
    "TrackingRows",
]


class RowValues(NamedTuple):
    """Rows ``lower <= A qdot + nu <= upper`` of one piece (``A`` (k, n) on qdot only,
    ``lower`` and ``upper`` (k,)); a tuple, so that ``A, lower, upper = values``."""

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class ConstraintRows:
    """A block of rows of the stacked constraint.

    A piece writes its rows either in place (:meth:`fill`, the pieces of the paper's
    recipe) or returns them (:meth:`rows`, simpler for a row of one's own): write one of
    the two, the other follows. A piece is also an entry of a ``systems.ingredients.
    Recipe`` as it is: :meth:`build` calls :meth:`bind` once, when a controller is built
    from the recipe, and returns the piece itself.

    Attributes:
      size: the number of rows.
      equality: True when ``lower == upper`` (equality rows are never "active").
      slack_weight: ``w`` of the slack cost ``w |nu|^2`` (one slack per row); None:
        hard rows, no slack.
      slack_status, active_status: the status entries this piece reports (the slack's
        value -- or norm, for several rows -- and whether, or how many of, its rows are
        at a bound); None: not reported.
    """

    size: int = 1
    equality: bool = False
    slack_weight: float | None = None
    slack_status: str | None = None
    active_status: str | None = None
    #: True when ``A`` never changes: the stack writes it once and then calls
    #: ``fill_bounds`` (this tick's ``lower`` and ``upper``) only.
    constant_A: bool = False

    def fill(
        self, state: TaskState, dt: float, A: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        """Writes this tick's rows: ``A`` (size, n) on qdot, ``lower``, ``upper`` (size,)
        (by default, those :meth:`rows` returns)."""
        if type(self).rows is ConstraintRows.rows:
            raise NotImplementedError(f"{type(self).__name__}: write fill() or rows()")
        A_, lower_, upper_ = self.rows(state, dt)
        A[:] = A_
        lower[:] = lower_
        upper[:] = upper_

    def fill_bounds(
        self, state: TaskState, dt: float, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        """This tick's bounds only (pieces with ``constant_A``)."""
        raise NotImplementedError

    def rows(self, state: TaskState, dt: float) -> RowValues:
        """This tick's rows ``(A, lower, upper)`` (by default, those :meth:`fill`
        writes, in new arrays): ``A`` (size, n) on the chain's qdot [rad/s] and the bounds
        in the same units as ``A qdot``; ``-inf``/``inf`` for a side without a bound. Read
        the tick from ``state`` (``TaskState``: ``q``, ``positions``, ``kinematics``,
        ``measures``, ``reference``, ``collision``); ``dt`` [s] is the control period."""
        if type(self).fill is ConstraintRows.fill:
            raise NotImplementedError(f"{type(self).__name__}: write fill() or rows()")
        n = state.q.size
        A = np.zeros((self.size, n))
        lower = np.zeros(self.size)
        upper = np.zeros(self.size)
        self.fill(state, dt, A, lower, upper)
        return RowValues(A, lower, upper)

    def bind(self, setup) -> None:
        """Called once when a controller is built with this piece in its recipe, with
        the ``systems.ingredients.IngredientSetup`` (the plant, the chain's kinematics,
        the control period): the place to make a plant Context of one's own. Nothing by
        default."""

    def build(self, setup) -> list:
        """As a recipe's entry: :meth:`bind`, then this piece itself."""
        self.bind(setup)
        return [self]


class _BarrierRow(ConstraintRows):
    """``g^T qdot + nu >= -k (eta - b)``: a first-order barrier keeping eta above b.

    Its formula is the compiled ``_fast_kernels.barrier_row``, of :meth:`arguments`:
    ``fill`` and the fused ``FusedTaskRows.write`` both call it with them."""

    def __init__(self, gain: float, bound: float, slack_weight: float) -> None:
        self.gain = gain  # [1/s]
        self.bound = bound
        self.slack_weight = slack_weight

    def measure(self, state: TaskState) -> tuple[np.ndarray, float]:
        """``(grad(eta), eta)`` this row keeps above its bound."""
        raise NotImplementedError

    def arguments(self, state: TaskState) -> tuple:
        """``barrier_row``'s arguments before the outputs: gradient, value, gain, bound."""
        gradient, value = self.measure(state)
        return gradient, value, self.gain, self.bound

    def fill(self, state, dt, A, lower, upper) -> None:
        _fast_kernels.barrier_row(*self.arguments(state), A, lower, upper, 0)


class SingularityRow(_BarrierRow):
    """Out of the singular region: ``grad(eta0)^T qdot + nu0 >= -k0 (eta0 - b0)``."""

    slack_status = "nu0"
    active_status = "singularity_row_active"

    def measure(self, state):
        m = state.measures
        return m.eta0_gradient, m.eta0


class OrientationRow(_BarrierRow):
    """z_T in the cone about z_C: ``-z_C^T [z_T]x J_w qdot + nu2 >= -k2 (eta2 - b2)``
    (a static plate)."""

    slack_status = "nu2"
    active_status = "orientation_row_active"

    def measure(self, state):
        m = state.measures
        return m.eta2_gradient, m.eta2


class TrackingRows(ConstraintRows):
    """The tool tip follows the curve: ``J_t qdot + nu1 = -k1 (p_WT - p_WC) [+ v_WC]``.

    ``slack_weight`` None makes them hard equalities (``J_t qdot = ...``).
    """

    size = 3
    equality = True
    slack_status = "nu1_norm"

    def __init__(self, gain: float, slack_weight: float | None, feedforward: bool) -> None:
        self.gain = gain  # [1/s]; may be changed between ticks
        self.slack_weight = slack_weight
        self.feedforward = feedforward

    def arguments(self, state: TaskState) -> tuple:
        """The tracking kernels' arguments before the outputs: J, p_WT, the reference's
        15-vector (``ContactReference.vector``: p_WC, v_WC first), gain, feed-forward."""
        kin = state.kinematics
        return kin.J, kin.p_WT, state.reference.vector, self.gain, self.feedforward

    def fill(self, state, dt, A, lower, upper) -> None:
        _fast_kernels.reference_tracking_rows(*self.arguments(state), A, lower, upper, 0)


class JointLimitRows(ConstraintRows):
    """Hard bounds on qdot: ``|qdot| <= v_max`` [rad/s] and ``q + dt qdot`` within the
    position limits [rad] shrunk by ``margin``. Both are clipped to [-v_max, v_max], so
    that a q already outside a limit asks for the fastest allowed return, and the box is
    never empty (where the margins leave no room, the joint stands still between them).

    With an acceleration limit ``a`` [rad/s^2] or a jerk limit ``j`` [rad/s^3] (per
    joint; inf: none), the same box is tightened -- no extra rows -- by the previous
    command ``u1`` and the one before it ``u2`` (:meth:`set_previous_commands`, before
    every fill): ``|qdot - u1| / dt <= a`` and ``|qdot - 2 u1 + u2| / dt^2 <= j``, and the
    position bound becomes the braking speed (the joint can still stop at ``a`` before
    the limit). The box is never empty there either; what gives where two bounds exclude
    each other (``_fast_kernels.rate_limited_bounds``): the velocity limit always holds,
    the acceleration window wins over the jerk window, and both win over the position
    bound (the command is then the one nearest it: braking as hard as allowed; the
    margin takes the overshoot). The slacked rows (singular region, tracking,
    orientation, collision) give before any of these: their slacks absorb what the box
    forbids, so the QP stays feasible."""

    active_status = "joint_limits_active"
    constant_A = True

    def __init__(
        self, lower, upper, velocity_limits, margin: float, acceleration_limits=None,
        jerk_limits=None,
    ) -> None:  # fmt: skip
        self._lower = np.asarray(lower, float) + margin
        self._upper = np.asarray(upper, float) - margin
        self._vmax = np.asarray(velocity_limits, float)
        self.size = self._vmax.size
        self._identity = np.eye(self.size)
        n = self.size
        self.rate_limited = acceleration_limits is not None or jerk_limits is not None
        self._accel = _per_joint(acceleration_limits, n)
        self._jerk = _per_joint(jerk_limits, n)
        self._u1 = np.zeros(n)
        self._u2 = np.zeros(n)
        self._dt = None  # the period the steps a dt, j dt^2 below are of
        self._accel_step = self._jerk_step = None

    def _steps(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(a dt, j dt^2)`` [rad/s], computed once per period."""
        if dt != self._dt:
            self._dt = dt
            self._accel_step = self._accel * dt
            self._jerk_step = self._jerk * (dt * dt)
        return self._accel_step, self._jerk_step

    @property
    def acceleration_limits(self) -> np.ndarray:
        """[rad/s^2] (n,), inf where none."""
        return self._accel.copy()

    @property
    def jerk_limits(self) -> np.ndarray:
        """[rad/s^3] (n,), inf where none."""
        return self._jerk.copy()

    def set_previous_commands(self, u1: np.ndarray, u2: np.ndarray) -> None:
        """The previous command ``u1`` and the one before it ``u2`` [rad/s] (n,), which
        the next fill's rate limits start from (copied: scratch of one tick)."""
        self._u1[:] = u1
        self._u2[:] = u2

    def command_window(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [rad/s] of the commands the velocity, acceleration and jerk
        limits allow after the previous commands (no position bound: for a tick whose
        state is not usable, e.g. a fallback)."""
        lb = np.empty(self.size)
        ub = np.empty(self.size)
        _fast_kernels.command_window(self._vmax, *self._steps(dt), self._u1, self._u2, lb, ub)
        return lb, ub

    def arguments(self, state: TaskState, dt: float) -> tuple:
        """``joint_limit_bounds``' arguments before the outputs: the position limits less
        the margin [rad], v_max [rad/s], q [rad], dt [s] (the box without rate limits)."""
        return self._lower, self._upper, self._vmax, state.q, dt

    def fill(self, state, dt, A, lower, upper) -> None:
        A[:] = self._identity
        self.fill_bounds(state, dt, lower, upper)

    def fill_bounds(self, state, dt, lower, upper) -> None:
        if self.rate_limited:
            _fast_kernels.rate_limited_bounds(
                *self.arguments(state, dt), self._accel, *self._steps(dt), self._u1,
                self._u2, lower, upper,
            )  # fmt: skip
            return
        _fast_kernels.joint_limit_bounds(*self.arguments(state, dt), lower, upper)


def _per_joint(limits, n: int) -> np.ndarray:
    """A limit given as one value or one per joint, as (n,); None: inf (none)."""
    if limits is None:
        return np.full(n, np.inf)
    out = np.broadcast_to(np.asarray(limits, float), (n,)).copy()
    if not np.all(out > 0):
        raise ValueError(f"rate limits must be > 0, got {out}")
    return out


class LinearCost:
    """A linear cost ``c^T qdot`` of the QP: :meth:`linear_term` gives this tick's ``c``
    (n,) [cost per rad/s] from the tick's ``TaskState``. A recipe's entry as it is
    (:meth:`bind` once, then the cost itself), as ``ConstraintRows``."""

    def linear_term(self, state: TaskState) -> np.ndarray:
        raise NotImplementedError

    def bind(self, setup) -> None:
        """Called once when a controller is built from a recipe holding this cost."""

    def build(self, setup) -> list:
        self.bind(setup)
        return [self]


class GradientCost(LinearCost):
    """``c^T qdot`` with ``c = -weight * gradient``: moves qdot up a measure's gradient.
    ``gradient`` [per rad] is set between ticks."""

    def __init__(self, weight: float = 1.0) -> None:
        self.weight = weight
        self.gradient: np.ndarray | None = None

    def linear_term(self, state: TaskState) -> np.ndarray:
        return -self.weight * self.gradient


class TaskMeasureCost(LinearCost):
    """``c^T qdot`` from the task measure eta3 (methods 1 and 2; absent in method 0).

    ``velocity`` formulation: ``c = -grad(eta3)``, eta3 = w_alpha alpha_x + w_beta beta_z
    is maximised. ``force``: ``c = +grad(eta3)``, eta3 = w_alpha gamma_x + w_beta gamma_z
    is minimised (the paper's surrogate). The weights are held constant in the gradient;
    ``weights.w_beta_at(cos_phi)`` gives this tick's weight of beta_z.
    """

    def __init__(self, weights: TaskMeasureWeights, formulation: Formulation) -> None:
        self.weights = weights
        self.w_alpha = weights.w_alpha
        self.formulation = formulation
        self._sign = -1.0 if formulation == "velocity" else 1.0
        self._velocity = formulation == "velocity"

    def terms(self, state: TaskState) -> tuple:
        """``(wa, a, wb, b)`` of ``c = wa a + wb b``: ``wa = -/+ w_alpha``, ``a``
        grad(alpha_x) (or grad(gamma_x)), ``wb = -/+ w_beta``, ``b`` grad(beta_z) (or
        grad(gamma_z))."""
        m = state.measures
        sign = self._sign
        if self._velocity:
            a, b = m.alpha_x_gradient, m.beta_z_gradient
        else:
            a, b = m.gamma_x_gradient, m.gamma_z_gradient
        return sign * self.w_alpha, a, sign * self.weights.w_beta_at(m.cos_phi), b

    def linear_term(self, state: TaskState) -> np.ndarray:
        """``c = -/+ (w_alpha grad(alpha_x) + w_beta grad(beta_z))`` (or the gammas)."""
        wa, a, wb, b = self.terms(state)
        c = np.empty(a.shape[0])
        _fast_kernels.weighted_sum(wa, a, wb, b, c)
        return c


class FusedTaskRows:
    """The controller's four pieces -- ``SingularityRow``, ``TrackingRows``,
    ``OrientationRow``, ``JointLimitRows``, the first in its stack, in this order -- and
    its task-measure cost (or none), written in one compiled call
    (``_fast_kernels.task_rows``, made of the same row kernels as the pieces' ``fill``):
    ``StackedQp`` calls :meth:`write` after its first update instead of their writers,
    one crossing into compiled code a tick instead of one per piece."""

    num_pieces = 4

    @classmethod
    def fuse(cls, rows: Sequence[ConstraintRows], costs: Sequence) -> FusedTaskRows | None:
        """The block of a stack whose first rows are exactly this block's pieces, in its
        order, and whose only cost (if any) is a ``TaskMeasureCost``; None for any other
        stack (its pieces are then written one by one). The types must be exact: a
        subclass may write its rows otherwise, so it is written by its own ``fill``."""
        types = tuple(type(piece) for piece in rows[: cls.num_pieces])
        if types != (SingularityRow, TrackingRows, OrientationRow, JointLimitRows):
            return None
        if len(costs) > 1 or (costs and type(costs[0]) is not TaskMeasureCost):
            return None
        return cls(*rows[: cls.num_pieces], costs[0] if costs else None)

    def __init__(
        self,
        singularity: SingularityRow,
        tracking: TrackingRows,
        orientation: OrientationRow,
        limits: JointLimitRows,
        cost: TaskMeasureCost | None = None,
    ) -> None:
        self.pieces = (singularity, tracking, orientation, limits)
        self.cost = cost
        self._none = np.zeros(0)

    def write(self, state: TaskState, dt: float, A, lower, upper, c) -> None:
        """This tick's rows of the four pieces into the stack's ``A`` (its first rows),
        ``lower``, ``upper``; the cost's linear term into ``c`` (qdot's part of it)."""
        singularity, tracking, orientation, limits = self.pieces
        if self.cost is None:
            wa, a, wb, b, c = 0.0, self._none, 0.0, self._none, self._none
        else:
            wa, a, wb, b = self.cost.terms(state)
        # Each piece hands the kernel of its own formula its arguments (``arguments``).
        _fast_kernels.task_rows(
            *singularity.arguments(state), *tracking.arguments(state),
            *orientation.arguments(state), *limits.arguments(state, dt),
            A, lower, upper, wa, a, wb, b, c,
        )  # fmt: skip
        if limits.rate_limited:  # the joint limits' bounds again, tightened
            n = state.q.size
            limits.fill_bounds(state, dt, lower[5 : 5 + n], upper[5 : 5 + n])


@dataclass
class QpSolution:
    """One solve of a StackedQp: ``x`` = [qdot, slacks], success, OSQP's iterations."""

    success: bool
    x: np.ndarray | None
    iterations: int


class StackedQp:
    """The one program: variables ``x = [qdot (n), the slacks of the slacked pieces]``,
    one LinearConstraint of every piece's rows, one QuadraticCost with Hessian
    ``diag(2 Q, 2 w ...)`` and this tick's linear term on qdot.

    ``update(state, dt)`` fills and writes the coefficients in place; ``solve(guess)``
    runs OSQP through Drake with the options set on the program, from ``guess`` (Drake 1.51's
    OsqpSolver warm-starts from the initial guess: measured in ``redres bench``);
    ``solve_command(...)`` solves, clamps the command and gives every piece's status
    entries (``report_names``) in one compiled pass.

    The program holds no value that outlives a tick: the rows, the cost and the result
    are scratch, written in full before every solve. The guess -- the previous tick's
    solution -- is the caller's to keep (the controller keeps it in its Context's
    discrete state), so that two contexts of one diagram never share it.
    """

    def __init__(
        self,
        num_joints: int,
        rows: Sequence[ConstraintRows],
        joint_velocity_weight,
        linear_costs: Sequence = (),
        solver_options: SolverOptions | None = None,
        solver=None,
        block: FusedTaskRows | None = None,
    ) -> None:
        self._n = num_joints
        self._pieces = list(rows)
        self._costs = list(linear_costs)
        if block is not None and (
            tuple(self._pieces[: block.num_pieces]) != block.pieces
            or self._costs != ([] if block.cost is None else [block.cost])
        ):
            raise ValueError("block: its pieces must be the stack's first, its cost its only one")
        self._block = block
        hessian = self._lay_out_rows(joint_velocity_weight)
        self._build_program(hessian, solver_options, solver)
        self._lay_out_report()

    def _lay_out_rows(self, joint_velocity_weight) -> np.ndarray:
        """The stacked rows and each piece's views of them, its slacks' columns (the
        identity, set once); returns the Hessian's diagonal (2 Q, then 2 w per slack)."""
        n = self._n
        slack_sizes = [p.size if p.slack_weight is not None else 0 for p in self._pieces]
        nx = n + sum(slack_sizes)
        m = sum(p.size for p in self._pieces)
        self.num_vars = nx
        self._A = np.zeros((m, nx))
        self._lower = np.zeros(m)
        self._upper = np.zeros(m)
        hessian = np.zeros(nx)
        hessian[:n] = 2.0 * np.broadcast_to(np.asarray(joint_velocity_weight, float), (n,))
        self._views = []
        self._slacks: list[slice | None] = []
        row, col = 0, n
        for piece, k in zip(self._pieces, slack_sizes, strict=True):
            rows_ = slice(row, row + piece.size)
            self._views.append((self._A[rows_, :n], self._lower[rows_], self._upper[rows_]))
            if k:
                cols = slice(col, col + k)
                self._A[rows_, cols] = np.eye(k)
                hessian[cols] = 2.0 * piece.slack_weight
                self._slacks.append(cols)
                col += k
            else:
                self._slacks.append(None)
            row += piece.size
        self._equality = np.concatenate([np.full(p.size, p.equality) for p in self._pieces])
        # Each piece's writer and the views it writes (a constant A written once: at
        # the first update, then only its bounds); set at the first update.
        self._writers: list | None = None
        return hessian

    def _build_program(self, hessian: np.ndarray, solver_options, solver) -> None:
        """The one MathematicalProgram: a constant QuadraticCost, the linear term a
        LinearCost of its own (updated each tick without the Hessian), one
        LinearConstraint of every row."""
        nx = self.num_vars
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(nx, "x")
        self.prog = prog
        self._hessian = hessian  # its diagonal (the polish's)
        self._H = np.diag(hessian)
        self._b = np.zeros(nx)
        self._c = self._b[: self._n]  # the linear term on qdot (a view of b)
        prog.AddQuadraticCost(self._H, np.zeros(nx), x, is_convex=True)
        self._cost = prog.AddLinearCost(self._b, 0.0, x).evaluator() if self._costs else None
        self._constraint = prog.AddLinearConstraint(self._A, self._lower, self._upper, x)
        self._constraint_evaluator = self._constraint.evaluator()
        self._solver = OsqpSolver() if solver is None else solver
        self._options = SolverOptions() if solver_options is None else solver_options
        # On the program, not passed to each Solve: Drake reads them there just the same
        # (the same solutions to the bit), without a copy of the options per solve.
        prog.SetSolverOptions(self._options)
        self._result = MathematicalProgramResult()
        self._zero = np.zeros(nx)

    def _lay_out_report(self) -> None:
        """What the report reads: each reported slack's columns (hard rows: none, reported
        as 0) and, for each row, the reporting piece it belongs to (-1: none)."""
        slack_reports = [
            (p.slack_status, cols)
            for p, cols in zip(self._pieces, self._slacks, strict=True)
            if p.slack_status is not None
        ]
        reporting = [p for p in self._pieces if p.active_status is not None]
        self._report_names = [name for name, _ in slack_reports]
        self._report_names += [p.active_status for p in reporting]
        self._slack_start = np.array(
            [c.start if c else 0 for _, c in slack_reports], dtype=np.int64
        )
        self._slack_size = np.array(
            [c.stop - c.start if c else 0 for _, c in slack_reports], dtype=np.int64
        )
        self._row_group = np.concatenate(
            [
                np.full(p.size, reporting.index(p) if p in reporting else -1, dtype=np.int64)
                for p in self._pieces
            ]
        )

    @property
    def pieces(self) -> list[ConstraintRows]:
        return list(self._pieces)

    @property
    def result(self) -> MathematicalProgramResult:
        """The last solve's result (scratch: the next solve writes over it); e.g. its
        ``get_solver_details()``, OSQP's iterations, residuals and multipliers."""
        return self._result

    @property
    def A(self) -> np.ndarray:
        """This tick's stacked rows (m, num_vars); read only."""
        return self._A

    @property
    def lower(self) -> np.ndarray:
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        return self._upper

    def update(self, state: TaskState, dt: float) -> None:
        """Every piece writes this tick's rows and linear term; the program gets them.
        (A piece whose ``A`` is constant writes it at the first update, then only its
        bounds; with a ``block``, its pieces and cost are written by it from the second
        update on.)"""
        block = self._block
        if self._writers is None:
            for piece, (A, lower, upper) in zip(self._pieces, self._views, strict=True):
                piece.fill(state, dt, A, lower, upper)
            self._writers = [
                (piece.fill_bounds, views[1:]) if piece.constant_A else (piece.fill, views)
                for piece, views in zip(self._pieces, self._views, strict=True)
            ][0 if block is None else block.num_pieces :]
            block = None  # this first linear term from the costs themselves
        else:
            if block is not None:
                block.write(state, dt, self._A, self._lower, self._upper, self._c)
            for write, views in self._writers:
                write(state, dt, *views)
        self._constraint_evaluator.UpdateCoefficients(self._A, self._lower, self._upper)
        if self._costs:
            if block is None:
                c = self._c
                c[:] = self._costs[0].linear_term(state)
                for cost in self._costs[1:]:
                    c += cost.linear_term(state)
            self._cost.UpdateCoefficients(self._b, 0.0)

    def _run(self, guess: np.ndarray | None):
        """OSQP from ``guess`` (None: zero): its x (a new array) on success, else None
        (a solver that throws or fails)."""
        result = self._result
        try:
            self._solver.Solve(self.prog, self._zero if guess is None else guess, None, result)
        except Exception:
            return None
        return result.get_x_val() if result.is_success() else None

    def _iterations(self) -> int:
        return int(self._result.get_solver_details().iter)

    def solve(self, guess: np.ndarray | None = None) -> QpSolution:
        """Solves from ``guess`` (``num_vars``; None: from zero); a solver that throws,
        fails or returns a non-finite solution is a failed solve."""
        x = self._run(guess)
        if x is None or not _fast_kernels.all_finite(x):
            return QpSolution(False, None, 0)
        return QpSolution(True, x, self._iterations())

    def polish(self, x: np.ndarray, tolerance: float) -> bool:
        """Replaces ``x`` (a solution of this tick's QP) in place by the exact solution
        on the rows it has at a bound (within ``tolerance``, relative to ``max(1, |bound|)``),
        their KKT system solved (``_fast_kernels.qp_polish``: the set corrected one row
        at a time by the multipliers' signs and the rows violated, each row may join and
        leave once: at most twice as many solves as rows); True when it did, False (``x``
        unchanged) when no inequality row is at a bound or the set did not settle."""
        return _fast_kernels.qp_polish(
            self._hessian, self._b, self._A, self._lower, self._upper, self._equality, x,
            tolerance, 2 * self._A.shape[0], x,
        )  # fmt: skip

    def solve_command(
        self,
        guess: np.ndarray | None,
        bounds: tuple[np.ndarray, np.ndarray],
        tolerance: float,
        out: np.ndarray,
        at: np.ndarray,
        polish: float | None = None,
    ):
        """:meth:`solve`, then the command and the report in one compiled pass:
        ``(qdot, x, iterations)`` -- qdot the first n entries of x clamped to ``bounds``
        (lower, upper); the report written into ``out[at]``, entry j (named by
        ``report_names[j]``) to ``out[at[j]]``: each reported piece's slack (its value, or
        its norm for several rows), then how many of its inequality rows are at a bound
        (within ``tolerance``, relative to ``max(1, |bound|)``) -- or None for a failed solve
        (a solver that throws or fails, or an x not finite). With ``polish`` (a
        tolerance), a solution with a row at a bound is first :meth:`polish`-ed."""
        x = self._run(guess)
        if x is None:
            return None
        if polish is not None and _fast_kernels.all_finite(x):
            self.polish(x, polish)
        qdot = np.empty(self._n)
        if not _fast_kernels.qp_command(
            self._A, x, self._lower, self._upper, tolerance, self._equality, self._row_group,
            self._slack_start, self._slack_size, out, at, bounds[0], bounds[1], qdot,
        ):  # fmt: skip
            return None
        return qdot, x, self._iterations()

    def qdot_bounds(self, piece: ConstraintRows) -> tuple[np.ndarray, np.ndarray]:
        """This tick's (lower, upper) of ``piece`` (e.g. the joint limits)."""
        i = self._pieces.index(piece)
        _, lower, upper = self._views[i]
        return lower, upper

    @property
    def report_names(self) -> list[str]:
        """The names of the report's entries (:meth:`solve_command`), in order."""
        return list(self._report_names)
