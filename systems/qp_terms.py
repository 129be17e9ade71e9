"""The pieces of the controller's QP, each a small class that adds its own variables,
cost or constraint to a Drake ``MathematicalProgram`` once, and updates its coefficients
in place every tick.

Notation: W world, T tool tip, C contact frame (x_C curve tangent, z_C plate normal).
``qdot`` [rad/s] are the joint velocities the QP decides; the slacks ``nu0`` [1/s],
``nu1`` [m/s] and ``nu2`` [1/s] relax the rows they belong to.

The QP of method.md (Drake's ``AddQuadraticCost(Q, b, x)`` means ``0.5 x^T Q x + b^T x``,
hence the factors 2)::

    minimise   c^T qdot + qdot^T Q qdot + w0 nu0^2 + w1 |nu1|^2 + w2 nu2^2
    subject to grad(eta0)^T qdot + nu0 >= -k0 (eta0 - b0)          SingularityRow
               J_t qdot + nu1 = -k1 (p_WT - p_WC) [+ v_WC]            TrackingRow
               grad(eta2)^T qdot + nu2 >= -k2 (eta2 - b2)           OrientationRow
               position and velocity limits on qdot                 JointLimitBounds

``c`` comes from the task measure eta3 (TaskMeasureCost) and ``Q`` from
JointVelocityCost. Adding a row means adding a class here and listing it in the
controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from systems.kinematics import ArmKinematicsResult
from systems.measures import TaskMeasures

__all__ = [
    "JointLimitBounds",
    "JointVelocityCost",
    "OrientationRow",
    "QpTerm",
    "SingularityRow",
    "GradientCost",
    "TaskMeasureCost",
    "Tick",
    "TrackingRow",
]


@dataclass
class Tick:
    """What every piece may read at one control tick.

    Attributes:
      q: joint positions [rad] (n,).
      kin: tool pose, J and dJ/dq at q.
      measures: the measures and their gradients at q for this tick's directions.
      p_WC: contact reference position [m]; v_WC: its velocity [m/s]; R_WC: its frame.
      w_beta: this tick's weight of beta_z in eta3 (fixed or computed).
      dt: control period [s].
    """

    q: np.ndarray
    kin: ArmKinematicsResult
    measures: TaskMeasures
    p_WC: np.ndarray
    v_WC: np.ndarray
    R_WC: np.ndarray
    w_beta: float
    dt: float


class QpTerm:
    """A piece of the QP. Subclasses add their bindings in ``__init__``."""

    #: Names of the values ``report`` returns, in order (entries of the status).
    report_names: tuple[str, ...] = ()

    def update(self, tick: Tick) -> None:
        """Writes this tick's coefficients into the program, in place."""

    def report(self, x: np.ndarray, tolerance: float) -> tuple[float, ...]:
        """Slack values and how many inequality rows are at their bound (within
        ``tolerance``, relative) at the solution ``x``, as named by ``report_names``."""
        return ()


def _slack(prog: MathematicalProgram, size: int, name: str, weight: float):
    """A slack variable of ``size`` with the cost ``weight |nu|^2``."""
    nu = prog.NewContinuousVariables(size, name)
    prog.AddQuadraticCost(2.0 * weight * np.eye(size), np.zeros(size), nu, is_convex=True)
    return nu


class JointVelocityCost(QpTerm):
    """``qdot^T Q qdot`` with a constant positive diagonal ``Q`` [s^2/rad^2]."""

    def __init__(self, prog: MathematicalProgram, qdot, weights: np.ndarray) -> None:
        weights = np.broadcast_to(np.asarray(weights, dtype=float), (len(qdot),))
        prog.AddQuadraticCost(np.diag(2.0 * weights), np.zeros(len(qdot)), qdot, is_convex=True)


class GradientCost(QpTerm):
    """``c^T qdot`` with ``c = -weight * gradient``: moves qdot up a measure's gradient.

    ``set_gradient(g)`` writes this tick's gradient [per rad] in place.
    """

    def __init__(self, prog: MathematicalProgram, qdot, weight: float = 1.0) -> None:
        self._weight = weight
        self._evaluator = prog.AddLinearCost(np.zeros(len(qdot)), 0.0, qdot).evaluator()

    def set_gradient(self, gradient: np.ndarray) -> None:
        self._evaluator.UpdateCoefficients(-self._weight * gradient, 0.0)


class TaskMeasureCost(GradientCost):
    """``c^T qdot`` from the task measure eta3 (methods 1 and 2; absent in method 0).

    ``velocity`` formulation: ``c = -grad(eta3)``, eta3 = w_alpha alpha_x + w_beta beta_z
    is maximised. ``force``: ``c = +grad(eta3)``, eta3 = w_alpha gamma_x + w_beta gamma_z
    is minimised (the paper's surrogate). The weights are held constant in the gradient.
    """

    def __init__(self, prog: MathematicalProgram, qdot, w_alpha: float, formulation: str):
        super().__init__(prog, qdot, 1.0 if formulation == "velocity" else -1.0)
        self._w_alpha = w_alpha
        self._formulation = formulation

    def update(self, tick: Tick) -> None:
        self.set_gradient(
            tick.measures.eta3_gradient(self._w_alpha, tick.w_beta, self._formulation)
        )


class _SlackedInequalityRow(QpTerm):
    """``g^T qdot + nu >= -k (eta - b)`` with the slack cost ``w nu^2``."""

    def __init__(self, prog, qdot, gain: float, bound: float, weight: float, name: str):
        self._gain = gain
        self._bound = bound
        self._n = len(qdot)
        self._nu = _slack(prog, 1, name, weight)
        self._vars = np.concatenate((qdot, self._nu))
        self._A = np.zeros((1, self._n + 1))
        self._A[0, -1] = 1.0
        self._lb = np.zeros(1)
        self._ub = np.full(1, np.inf)
        self._binding = prog.AddLinearConstraint(self._A, self._lb, self._ub, self._vars)
        self._evaluator = self._binding.evaluator()
        self._index = np.asarray(prog.FindDecisionVariableIndices(self._vars))

    def _set(self, gradient: np.ndarray, value: float) -> None:
        self._A[0, : self._n] = gradient
        self._lb[0] = -self._gain * (value - self._bound)
        self._evaluator.UpdateCoefficients(self._A, self._lb, self._ub)

    def report(self, x, tolerance):
        lb = self._lb[0]
        value = float(self._A[0] @ x[self._index])
        return (float(x[self._index[-1]]), float(value - lb <= tolerance * max(1.0, abs(lb))))


class SingularityRow(_SlackedInequalityRow):
    """Keeps eta0 out of the singular region: ``grad(eta0)^T qdot + nu0 >= -k0 (eta0 - b0)``."""

    report_names = ("nu0", "singularity_row_active")

    def __init__(self, prog, qdot, k0: float, b0: float, w0: float) -> None:
        super().__init__(prog, qdot, k0, b0, w0, "nu0")

    def update(self, tick: Tick) -> None:
        self._set(tick.measures.eta0_gradient, tick.measures.eta0)


class OrientationRow(_SlackedInequalityRow):
    """Keeps z_T in the cone about z_C: ``-z_C^T [z_T]x J_w qdot + nu2 >= -k2 (eta2 - b2)``
    (a static plate)."""

    report_names = ("nu2", "orientation_row_active")

    def __init__(self, prog, qdot, k2: float, b2: float, w2: float) -> None:
        super().__init__(prog, qdot, k2, b2, w2, "nu2")

    def update(self, tick: Tick) -> None:
        self._set(tick.measures.eta2_gradient, tick.measures.eta2)


class TrackingRow(QpTerm):
    """The tool tip follows the curve: ``J_t qdot + nu1 = -k1 (p_WT - p_WC) [+ v_WC]``.

    With ``w1 = None`` the row is a hard equality (no slack): ``J_t qdot = ...``.
    """

    report_names = ("nu1_norm",)

    def __init__(self, prog, qdot, k1: float, w1: float | None, feedforward: bool) -> None:
        self.gain = k1  # [1/s]; may be changed between ticks
        self._feedforward = feedforward
        self._n = len(qdot)
        if w1 is None:
            self._nu = None
            self._A = np.zeros((3, self._n))
            variables = qdot
        else:
            self._nu = _slack(prog, 3, "nu1", w1)
            self._A = np.hstack((np.zeros((3, self._n)), np.eye(3)))
            variables = np.concatenate((qdot, self._nu))
        self._binding = prog.AddLinearEqualityConstraint(self._A, np.zeros(3), variables)
        self._evaluator = self._binding.evaluator()
        self._nu_index = (
            None if self._nu is None else np.asarray(prog.FindDecisionVariableIndices(self._nu))
        )

    def update(self, tick: Tick) -> None:
        self._A[:, : self._n] = tick.kin.J_t
        rhs = -self.gain * (tick.kin.p_WT - tick.p_WC)
        if self._feedforward:
            rhs = rhs + tick.v_WC
        self._evaluator.UpdateCoefficients(self._A, rhs)

    def report(self, x, tolerance):
        if self._nu_index is None:
            return (0.0,)
        nu = x[self._nu_index]
        return (float(np.sqrt(nu @ nu)),)


class JointLimitBounds(QpTerm):
    """Hard bounds on qdot: ``|qdot| <= v_max`` and ``q + dt qdot`` within the position
    limits shrunk by ``margin`` [rad]. Both are clipped to [-v_max, v_max], so that a q
    already outside a limit asks for the fastest allowed return and the box is never empty.
    """

    report_names = ("joint_limits_active",)

    def __init__(self, prog, qdot, lower, upper, velocity_limits, margin: float) -> None:
        self._lower = np.asarray(lower, float) + margin
        self._upper = np.asarray(upper, float) - margin
        self._vmax = np.asarray(velocity_limits, float)
        self._neg_vmax = -self._vmax
        self._binding = prog.AddBoundingBoxConstraint(-self._vmax, self._vmax, qdot)
        self._index = np.asarray(prog.FindDecisionVariableIndices(qdot))
        self._scale = np.maximum(1.0, self._vmax)
        self.lb = -self._vmax.copy()
        self.ub = self._vmax.copy()

    def update(self, tick: Tick) -> None:
        # (limit - q) / dt, clipped to [-v_max, v_max]; -inf limits give -v_max.
        lb = (self._lower - tick.q) / tick.dt
        ub = (self._upper - tick.q) / tick.dt
        np.minimum(np.maximum(lb, self._neg_vmax, out=lb), self._vmax, out=lb)
        np.minimum(np.maximum(ub, self._neg_vmax, out=ub), self._vmax, out=ub)
        crossed = lb > ub  # only when the margins leave no room: stand still between them
        if crossed.any():
            mid = 0.5 * (lb + ub)
            lb = np.where(crossed, mid, lb)
            ub = np.where(crossed, mid, ub)
        self.lb, self.ub = lb, ub
        self._binding.evaluator().set_bounds(lb, ub)

    def report(self, x, tolerance):
        qdot = x[self._index]
        scale = tolerance * self._scale
        active = (qdot - self.lb <= scale) | (self.ub - qdot <= scale)
        return (float(np.count_nonzero(active)),)
