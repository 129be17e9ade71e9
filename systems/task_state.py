"""The values that flow through the tracing diagram's ports, and the pure function that
evaluates one tick's task state.

Notation (Drake monogram notation, SI units):

  * ``W`` -- the world frame (the robot base).
  * ``T`` -- the tool tip.
  * ``C`` -- the contact frame on the reference curve: origin ``p_WC``, x = the curve
    tangent ``x_C``, z = the plate normal ``z_C``, y = z x x.

``ContactReference`` is what the reference publishes (a 15-vector on its ``reference``
port); ``TaskState`` is what the measure evaluator publishes once per tick (an abstract
value on its ``task_state`` port): the arm's kinematics at q, every measure and gradient
the QP needs, and the reference they were evaluated against. The QP controller reads
nothing else, so each tick's kinematics and measures are computed once, by the
evaluator, and cached by Drake for every reader of the port.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview

from redres.systems import _fast_kernels
from redres.systems.kinematics import ArmKinematicsResult, KinematicChain
from redres.systems.measure_point import task_state_at
from redres.systems.measures import TaskMeasures, choose_task_measures

__all__ = [
    "REFERENCE_NAMES",
    "REFERENCE_SIZE",
    "ContactReference",
    "ReferenceView",
    "TaskState",
    "evaluate_task_state",
]

#: Size of the reference vector: p_WC (3), v_WC (3), the columns of R_WC (9).
REFERENCE_SIZE = 15
#: The entries of the reference vector, in order: p_WC [m], v_WC [m/s], then R_WC column
#: by column (``R_WC_xy``: column x_C, row y -- the y component of x_C in W).
REFERENCE_NAMES = ("p_WC_x", "p_WC_y", "p_WC_z", "v_WC_x", "v_WC_y", "v_WC_z") + tuple(
    f"R_WC_{c}{r}" for c in "xyz" for r in "xyz"
)
#: The reference vector by name: ``ReferenceView(reference).p_WC_x`` (Drake's namedview).
ReferenceView = namedview("ReferenceView", REFERENCE_NAMES)


class ContactReference:
    """The contact reference at one instant, held as the 15-vector of the ``reference``
    port: ``[p_WC, v_WC, x_C, y_C, z_C]``.

    Attributes (views of that vector):
      p_WC: position of C in W [m], shape (3,).
      v_WC: its velocity in W [m/s], shape (3,) (the total derivative).
      R_WC: orientation of C in W, shape (3, 3): columns x_C, y_C, z_C.
    """

    __slots__ = ("_v",)

    def __init__(self, p_WC: np.ndarray, v_WC: np.ndarray, R_WC: np.ndarray) -> None:
        v = np.empty(REFERENCE_SIZE)
        v[0:3] = p_WC
        v[3:6] = v_WC
        v[6:15] = np.asarray(R_WC, dtype=float).ravel(order="F")
        self._v = v

    @classmethod
    def from_vector(cls, v: np.ndarray) -> ContactReference:
        """The reference whose vector is (a copy of) ``v``."""
        v = np.array(v, dtype=float)
        if v.shape != (REFERENCE_SIZE,):
            raise ValueError(f"a reference vector has {REFERENCE_SIZE} entries, got {v.shape}")
        return cls.of_port_value(v)

    @classmethod
    def of_port_value(cls, v: np.ndarray) -> ContactReference:
        """The reference held in ``v`` itself, not a copy: ``v`` must be a (15,) float
        array nobody else writes, as a ``reference`` port's ``Eval`` returns."""
        reference = cls.__new__(cls)
        reference._v = v
        return reference

    def to_vector(self) -> np.ndarray:
        """``[p_WC, v_WC, x_C, y_C, z_C]`` (15,), the layout of the ``reference`` port."""
        return self._v.copy()

    @property
    def vector(self) -> np.ndarray:
        """The (15,) vector this reference holds, not a copy (read only, for the
        compiled kernels that take the whole reference)."""
        return self._v

    @property
    def p_WC(self) -> np.ndarray:
        return self._v[0:3]

    @property
    def v_WC(self) -> np.ndarray:
        return self._v[3:6]

    @property
    def R_WC(self) -> np.ndarray:
        return self._v[6:15].reshape(3, 3, order="F")

    @property
    def x_C(self) -> np.ndarray:
        """The curve tangent (unit, in W)."""
        return self._v[6:9]

    @property
    def z_C(self) -> np.ndarray:
        """The plate normal (unit, in W)."""
        return self._v[12:15]

    def __repr__(self) -> str:
        return f"ContactReference(p_WC={self.p_WC}, v_WC={self.v_WC}, R_WC={self.R_WC})"


@dataclass(slots=True)
class TaskState:
    """Everything the QP needs at one tick, evaluated once.

    Attributes:
      kinematics: tool pose, J and dJ/dq at the arm's q.
      measures: every measure with its gradient, for the directions x_C and z_C of
        ``reference`` (``TaskMeasures``).
      reference: the contact reference of this tick.
      valid: False when an input was not finite; the kinematics and measures are then
        NaN and a controller must not use them (it falls back safely).
      collision: the tick's ``systems.collision.CollisionState`` (the pairs near the
        arm), set by a controller that reads a ``collision_state`` port; None: none.
      positions: the plant's whole q [rad, m] (``plant.num_positions()``), as the
        controller's ``position`` input carries it, for ingredients that read joints off
        the chain or the plant itself; None when the evaluator reads the chain's q only.
      target: what the task hands its own rows beyond ``reference`` (``systems.tasks``:
        the pose task's desired orientation and angular velocity); None: nothing.

    (The static climbs of ``redres optimize`` build states with ``measures`` None: their
    QP pieces read only the kinematics and the reference.)
    """

    kinematics: ArmKinematicsResult
    measures: TaskMeasures
    reference: ContactReference
    valid: bool = True
    collision: object | None = None
    positions: np.ndarray | None = None
    target: object | None = None

    @classmethod
    def placeholder(cls, num_joints: int) -> TaskState:
        """An invalid state of an n-joint arm (the model value of ``task_state`` ports)."""
        zero = ContactReference(np.zeros(3), np.zeros(3), np.eye(3))
        return _invalid(num_joints, np.zeros(num_joints), zero)

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad]."""
        return self.kinematics.q


def _invalid(n: int, q: np.ndarray, reference: ContactReference) -> TaskState:
    nan = np.full
    kin = ArmKinematicsResult(
        q=np.array(q, dtype=float),
        p_WT=nan(3, np.nan),
        R_WT=nan((3, 3), np.nan),
        J=nan((6, n), np.nan),
        H=nan((n, 6, n), np.nan),
    )
    g = nan(n, np.nan)
    measures = TaskMeasures(*([np.nan] * 7), g, g, g, g, g, g)
    return TaskState(kin, measures, reference, valid=False)


def evaluate_task_state(
    chain: KinematicChain, q: np.ndarray, reference: ContactReference, point=None
) -> TaskState:
    """The tick's kinematics and every measure with its gradient at joint positions q
    [rad], in one compiled call (``_fast_kernels.task_state_into``), the measures through the
    one dispatcher between that fast path and the SVD reference
    (``measures.choose_task_measures``). ``point``: None, the measures at the tool tip;
    a ``measure_point.MeasurePoint``, at that frame's origin (the kinematics stay the
    tool's)."""
    q = np.ascontiguousarray(q, dtype=float)
    n = chain.num_joints
    if q.shape != (n,):
        raise ValueError(f"q must have shape ({n},), got {q.shape}")
    if point is None:
        e = np.empty
        p_WT, R_WT, J, H, values, grads = e(3), e((3, 3)), e((6, n)), e((n, 6, n)), e(7), e((6, n))
        code = _fast_kernels.task_state_into(
            chain.fixed, chain.axes, chain.precedes, q, reference.vector,
            p_WT, R_WT, J, H, values, grads,
        )  # fmt: skip
        if code == _fast_kernels.NOT_FINITE:
            return _invalid(n, q, reference)
        ok = code == _fast_kernels.WELL_CONDITIONED
        J_M, H_M = J, H
    else:
        finite, X, J, H, ok, values, grads, J_M, H_M = task_state_at(
            chain.fixed, chain.axes, chain.precedes, q, reference.vector, point.joints, point.X_FM
        )
        if not finite:
            return _invalid(n, q, reference)
        p_WT, R_WT = X[:3, 3], X[:3, :3]
    kin = ArmKinematicsResult(q.copy(), p_WT, R_WT, J, H)
    measures = choose_task_measures(
        ok, values, grads, J_M, H_M, reference.x_C, reference.z_C, R_WT[:, 2]
    )
    return TaskState(kin, measures, reference)
