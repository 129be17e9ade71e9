"""Where the measures' Jacobian is taken: the tool tip T (the default) or the origin of
another frame M of the model (``controller.measure_point``).

Notation: W world, T tool tip, M the measure point (a frame's origin), j a joint of the
chain with unit axis z_j and a point o_j on it, in W. Units: [m], [rad].

The paper writes J as a spatial-velocity Jacobian and says J_be = J_bt, which leaves open
which point's velocity J_t maps to. The measures (eta0, alpha, beta, gamma, cos(phi) and
their gradients) can be taken at M instead of T, with J_w unchanged (the tool's angular
velocity); tracking always stays at T.

``J_M = [J_t(M); J_w]``: the column j of J_t(M) is ``z_j x (p_WM - o_j)`` for the joints
that move M, zero for the others. When M is on the tool's body (welds folded in) every
joint moves it and this is the tool's Jacobian shifted, ``J_t(M) = J_t(T) + [p_WT -
p_WM]x J_w``. eta0 is the same at every point (``det(J J^T)`` is unchanged by that
unit-determinant shift); eta2 uses only z_T and J_w.

The derivative ``H_M[i] = dJ_M/dq_i`` has the closed form of the tool's Jacobian
(``systems.kinematics``) applied to J_M's columns: for i before j, ``z_i x v_j`` and
``z_i x z_j``; otherwise ``z_j x v_i`` (v the columns of J_t(M); zero columns for joints
that do not move M give zero, as they must). So the compiled ``jacobian_derivative`` of
J_M is exact, and the tick pays one more partial forward pass and one dJ/dq.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from redres.systems import _fast_kernels
from redres.systems.kinematics import ArmKinematics, KinematicChain, KinematicsError

__all__ = ["TOOL", "MeasurePoint", "point_jacobian", "resolve_measure_point", "task_state_at"]

#: The default: the measures at the tool tip T (today's behaviour, bitwise unchanged).
TOOL = "tool"


@dataclass(frozen=True)
class MeasurePoint:
    """A frame's origin M on the arm's chain, as the kernels take it.

    Attributes:
      name: the frame's name in the model.
      joints: k, how many of the chain's joints (the first k) move M.
      X_FM: (4, 4) the fixed pose [m] of M in the frame the chain's product reaches after
        joint k - 1 and ``fixed[k]`` (``systems.kinematics.KinematicChain``): joint k's
        frame on its parent for k < n, the tool frame T for k = n.
    """

    name: str
    joints: int
    X_FM: np.ndarray

    def evaluate(self, chain: KinematicChain, q: np.ndarray):
        """``(p_WM (3,), J_M (6, n), H_M (n, 6, n))`` at q [rad]."""
        q = np.ascontiguousarray(q, dtype=float)
        _, J, _ = _fast_kernels.kinematics(chain.fixed, chain.axes, chain.precedes, q)
        p_WM, J_tM = point_jacobian(chain.fixed, chain.axes, q, self.joints, self.X_FM)
        J_M = J.copy()
        J_M[:3] = J_tM
        return p_WM, J_M, _fast_kernels.jacobian_derivative(J_M, chain.precedes)


def resolve_measure_point(
    kin: ArmKinematics, name: str, field: str = "controller.measure_point"
) -> MeasurePoint | None:
    """None for ``"tool"``; else the frame ``name`` of ``kin``'s plant as a MeasurePoint.

    Raises:
      ValueError: the frame is unknown, or it is not moved by a first part of the arm's
        chain (a frame on a branch that other joints move); the message names ``field``.
    """
    if name == TOOL:
        return None
    plant = kin.plant
    if not isinstance(name, str) or not plant.HasFrameNamed(name):
        raise ValueError(
            f"{field} = {name!r}: must be 'tool' or a frame of the model (e.g. "
            f"{', '.join(repr(j.child_body().name()) for j in kin.joints[-2:])})"
        )
    from redres.systems.kinematics import _chain_joints  # the same walk as the chain's

    frame_M = plant.GetFrameByName(name)
    try:
        moving = _chain_joints(plant, frame_M)
    except KinematicsError as e:
        raise ValueError(f"{field} = {name!r}: {e}") from None
    chain_joints = kin.joints
    k = len(moving)
    if k == 0:
        raise ValueError(f"{field} = {name!r}: the frame is not moved by any joint of the arm")
    if [j.index() for j in moving] != [j.index() for j in chain_joints[:k]]:
        raise ValueError(
            f"{field} = {name!r}: the frame is not on the arm's chain (it is moved by "
            f"{', '.join(j.name() for j in moving) or 'no joint'})"
        )
    context = plant.CreateDefaultContext()
    if k == kin.num_joints:  # on the tool's body: M in T
        X_EM = frame_M.CalcPose(context, kin.end_effector_frame)
        X_FM = kin.X_ET.inverse() @ X_EM
    else:  # M in joint k's frame on its parent (the same body, welds folded in)
        X_FM = frame_M.CalcPose(context, chain_joints[k].frame_on_parent())
    return MeasurePoint(name, k, np.ascontiguousarray(X_FM.GetAsMatrix4(), dtype=float))


@njit(cache=True)
def point_jacobian(fixed, axes, q, k, X_FM):
    """``(p_WM (3,), J_t(M) (3, n))``: the chain's product up to joint k - 1 and
    ``fixed[k]``, then X_FM; columns ``z_j x (p_WM - o_j)`` for j < k, zero after."""
    n = q.shape[0]
    T = fixed[0].copy()
    z = np.zeros((n, 3))
    o = np.zeros((n, 3))
    for j in range(k):
        for r in range(3):
            z[j, r] = T[r, 0] * axes[j, 0] + T[r, 1] * axes[j, 1] + T[r, 2] * axes[j, 2]
            o[j, r] = T[r, 3]
        T = _fast_kernels._compose(
            _fast_kernels._compose(T, _fast_kernels._rotation(axes[j], q[j])), fixed[j + 1]
        )
    P = _fast_kernels._compose(T, X_FM)
    p = np.empty(3)
    for r in range(3):
        p[r] = P[r, 3]
    Jt = np.zeros((3, n))
    for j in range(k):
        d0, d1, d2 = p[0] - o[j, 0], p[1] - o[j, 1], p[2] - o[j, 2]
        Jt[0, j] = z[j, 1] * d2 - z[j, 2] * d1
        Jt[1, j] = z[j, 2] * d0 - z[j, 0] * d2
        Jt[2, j] = z[j, 0] * d1 - z[j, 1] * d0
    return p, Jt


@njit(cache=True)
def task_state_at(fixed, axes, precedes, q, reference, k, X_FM):
    """``_fast_kernels.task_state`` with the measures taken at M: ``(finite, X_WT, J, H,
    ok, values, grads, J_M, H_M)``; X_WT, J, H are the tool's (for tracking), the
    measures and their gradients come from J_M, H_M."""
    n = q.shape[0]
    finite = True
    for i in range(n):
        if not math.isfinite(q[i]):
            finite = False
    for i in range(reference.shape[0]):
        if not math.isfinite(reference[i]):
            finite = False
    if not finite:
        z = np.zeros((6, n))
        zh = np.zeros((n, 6, n))
        return False, np.eye(4), z, zh, False, np.zeros(7), np.zeros((6, n)), z, zh
    X, J, H = _fast_kernels.kinematics(fixed, axes, precedes, q)
    _, Jt = point_jacobian(fixed, axes, q, k, X_FM)
    J_M = J.copy()
    for r in range(3):
        for c in range(n):
            J_M[r, c] = Jt[r, c]
    H_M = _fast_kernels.jacobian_derivative(J_M, precedes)
    x_C = reference[6:9].copy()
    z_C = reference[12:15].copy()
    z_T = np.ascontiguousarray(X[:3, 2])
    ok, values, grads = _fast_kernels.task_measures(J_M, H_M, x_C, z_C, z_T, True)
    return True, X, J, H, ok, values, grads, J_M, H_M
