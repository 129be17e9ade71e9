"""Compiled (numba) kernels of the tick: forward kinematics, dJ/dq and the measures.

The kinematics are the product of the chain's transforms (``KinematicChain`` in
``systems.kinematics``); the tests check the pose and J against Drake's
``CalcJacobianSpatialVelocity`` and H against Drake's AutoDiffXd plant. The measures
use closed forms that need no SVD: Cholesky factors of ``J J^T`` (6 x 6) and of
``J_t J_t^T``, ``J_w J_w^T`` (3 x 3). They are valid only where those factors are well
conditioned (every pivot ratio above ``CONDITION_FLOOR``): ``task_measures`` says so
with its ``ok`` flag, and ``systems.measures.evaluate_task_measures`` -- the one
dispatcher -- then uses the SVD-based numpy functions of ``systems.measures`` instead,
whose behaviour at and near singular configurations is documented there. The tests check
both paths against the same oracles.

Formulas (``P`` a 3 x n block of J, ``M = P P^T``, ``u`` a unit direction):

  * ``eta0 = prod(diag(L))`` with ``L L^T = J J^T``; ``d eta0 = sum(dJ * eta0 (J J^T)^-1 J)``;
  * ``m = M^-1 u``, ``alpha = (u . m)^(-1/2)``, ``d alpha = sum(dP * alpha^3 m (P^T m)^T)``;
  * ``g = P^T u``, ``gamma = 1 / |g|``, ``d gamma = sum(dP * -gamma^3 u g^T)``;
  * ``cos(phi)`` = the largest singular value of ``L_t^-1 (J_t J_w^T) L_w^-T``, which is
    ``Q_t^T Q_w`` for the orthonormal row-space bases ``Q = P^T L^-T``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Smallest accepted ratio of the smallest to the largest Cholesky pivot.
CONDITION_FLOOR = 1e-4


@njit(cache=True)
def jacobian_derivative(J: np.ndarray, precedes: np.ndarray) -> np.ndarray:
    """``H[i] = dJ/dq_i`` (n, 6, n) from the columns of J (see systems.kinematics)."""
    n = J.shape[1]
    H = np.zeros((n, 6, n))
    for i in range(n):
        zi0, zi1, zi2 = J[3, i], J[4, i], J[5, i]
        for j in range(n):
            if precedes[i, j]:  # z_i x v_j and z_i x z_j
                a0, a1, a2 = zi0, zi1, zi2
                b0, b1, b2 = J[0, j], J[1, j], J[2, j]
                c0, c1, c2 = J[3, j], J[4, j], J[5, j]
                H[i, 3, j] = a1 * c2 - a2 * c1
                H[i, 4, j] = a2 * c0 - a0 * c2
                H[i, 5, j] = a0 * c1 - a1 * c0
            else:  # z_j x v_i
                a0, a1, a2 = J[3, j], J[4, j], J[5, j]
                b0, b1, b2 = J[0, i], J[1, i], J[2, i]
            H[i, 0, j] = a1 * b2 - a2 * b1
            H[i, 1, j] = a2 * b0 - a0 * b2
            H[i, 2, j] = a0 * b1 - a1 * b0
    return H


@njit(cache=True)
def _cholesky(A: np.ndarray, L: np.ndarray) -> bool:
    """L L^T = A (lower L); False when A is not numerically positive definite enough."""
    m = A.shape[0]
    dmax = 0.0
    dmin = np.inf
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        dmax = max(dmax, d)
        dmin = min(dmin, d)
        for i in range(j + 1, m):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return dmin > CONDITION_FLOOR * dmax


@njit(cache=True)
def _forward(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^-1 B`` by forward substitution (B has columns)."""
    m, k = B.shape
    X = np.empty((m, k))
    for c in range(k):
        for i in range(m):
            t = B[i, c]
            for j in range(i):
                t -= L[i, j] * X[j, c]
            X[i, c] = t / L[i, i]
    return X


@njit(cache=True)
def _backward(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^-T B`` by back substitution."""
    m, k = B.shape
    X = np.empty((m, k))
    for c in range(k):
        for i in range(m - 1, -1, -1):
            t = B[i, c]
            for j in range(i + 1, m):
                t -= L[j, i] * X[j, c]
            X[i, c] = t / L[i, i]
    return X


@njit(cache=True)
def _cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    return _backward(L, _forward(L, B))


@njit(cache=True)
def _gram(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B^T`` (no BLAS: numba's needs SciPy)."""
    m, n = A.shape
    k = B.shape[0]
    G = np.zeros((m, k))
    for i in range(m):
        for j in range(k):
            t = 0.0
            for c in range(n):
                t += A[i, c] * B[j, c]
            G[i, j] = t
    return G


@njit(cache=True)
def _tvec(A: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``A^T u``."""
    m, n = A.shape
    g = np.zeros(n)
    for c in range(n):
        t = 0.0
        for r in range(m):
            t += A[r, c] * u[r]
        g[c] = t
    return g


@njit(cache=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    t = 0.0
    for i in range(a.shape[0]):
        t += a[i] * b[i]
    return t


@njit(cache=True)
def _largest_eigenvalue_sym3(S: np.ndarray) -> float:
    """The largest eigenvalue of a symmetric 3 x 3 matrix (closed form, trigonometric)."""
    p1 = S[0, 1] ** 2 + S[0, 2] ** 2 + S[1, 2] ** 2
    if p1 == 0.0:
        return max(S[0, 0], max(S[1, 1], S[2, 2]))
    q = (S[0, 0] + S[1, 1] + S[2, 2]) / 3.0
    p2 = (S[0, 0] - q) ** 2 + (S[1, 1] - q) ** 2 + (S[2, 2] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (S[0, 0] - q) / p, (S[1, 1] - q) / p, (S[2, 2] - q) / p
    b01, b02, b12 = S[0, 1] / p, S[0, 2] / p, S[1, 2] / p
    det = (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = min(max(det / 2.0, -1.0), 1.0)
    return q + 2.0 * p * math.cos(math.acos(r) / 3.0)


@njit(cache=True)
def _outer(a: np.ndarray, b: np.ndarray, scale: float) -> np.ndarray:
    K = np.empty((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            K[i, j] = scale * a[i] * b[j]
    return K


@njit(cache=True)
def _contract(H: np.ndarray, K: np.ndarray, row0: int, rows: int) -> np.ndarray:
    """``g_i = sum_{r, c} H[i, row0 + r, c] K[r, c]``."""
    n = H.shape[0]
    g = np.zeros(n)
    for i in range(n):
        t = 0.0
        for r in range(rows):
            for c in range(n):
                t += H[i, row0 + r, c] * K[r, c]
        g[i] = t
    return g


@njit(cache=True)
def task_measures(J, H, x_C, z_C, z_T, gradients):
    """``(ok, values, grads)``: values = [eta0, eta2, alpha_x, beta_z, gamma_x, gamma_z,
    cos_phi]; grads (6, n) rows = d[eta0, eta2, alpha_x, beta_z, gamma_x, gamma_z]/dq.
    ``ok`` is False when a factor is ill conditioned (the caller must fall back)."""
    n = J.shape[1]
    values = np.zeros(7)
    grads = np.zeros((6, n))
    L = np.zeros((6, 6))
    if not _cholesky(_gram(J, J), L):
        return False, values, grads
    Jt = np.ascontiguousarray(J[:3])
    Jw = np.ascontiguousarray(J[3:])
    Lt = np.zeros((3, 3))
    Lw = np.zeros((3, 3))
    if not _cholesky(_gram(Jt, Jt), Lt) or not _cholesky(_gram(Jw, Jw), Lw):
        return False, values, grads
    eta0 = 1.0
    for k in range(6):
        eta0 *= L[k, k]
    values[0] = eta0
    values[1] = _dot(z_T, z_C)
    # alpha_x, beta_z
    m_t = _cho_solve(Lt, x_C.reshape(3, 1).copy())[:, 0]
    m_w = _cho_solve(Lw, z_C.reshape(3, 1).copy())[:, 0]
    alpha = 1.0 / math.sqrt(_dot(x_C, m_t))
    beta = 1.0 / math.sqrt(_dot(z_C, m_w))
    values[2] = alpha
    values[3] = beta
    # gamma_x, gamma_z
    g_t = _tvec(Jt, x_C)
    g_w = _tvec(Jw, z_C)
    gamma_x = 1.0 / math.sqrt(_dot(g_t, g_t))
    gamma_z = 1.0 / math.sqrt(_dot(g_w, g_w))
    values[4] = gamma_x
    values[5] = gamma_z
    # cos(phi): the largest singular value of C = Lt^-1 (Jt Jw^T) Lw^-T
    C = _forward(Lt, _gram(Jt, Jw))
    C = _forward(Lw, C.T.copy()).T.copy()
    cos_phi = math.sqrt(max(_largest_eigenvalue_sym3(_gram(C, C)), 0.0))
    values[6] = min(max(cos_phi, 0.0), 1.0)
    if not gradients:
        return True, values, grads
    K0 = _cho_solve(L, J.copy())
    grads[0] = _contract(H, K0, 0, 6) * eta0
    cx = z_T[1] * z_C[2] - z_T[2] * z_C[1]
    cy = z_T[2] * z_C[0] - z_T[0] * z_C[2]
    cz = z_T[0] * z_C[1] - z_T[1] * z_C[0]
    for c in range(n):
        grads[1, c] = cx * Jw[0, c] + cy * Jw[1, c] + cz * Jw[2, c]
    grads[2] = _contract(H, _outer(m_t, _tvec(Jt, m_t), alpha**3), 0, 3)
    grads[3] = _contract(H, _outer(m_w, _tvec(Jw, m_w), beta**3), 3, 3)
    grads[4] = _contract(H, _outer(x_C, g_t, -(gamma_x**3)), 0, 3)
    grads[5] = _contract(H, _outer(z_C, g_w, -(gamma_z**3)), 3, 3)
    return True, values, grads


@njit(cache=True)
def _compose(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B`` for 4 x 4 homogeneous transforms (no BLAS)."""
    C = np.zeros((4, 4))
    for i in range(3):
        for j in range(4):
            t = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
            if j == 3:
                t += A[i, 3]
            C[i, j] = t
    C[3, 3] = 1.0
    return C


@njit(cache=True)
def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """The homogeneous transform of a rotation by ``angle`` about the unit ``axis``."""
    x, y, z = axis[0], axis[1], axis[2]
    c = math.cos(angle)
    s = math.sin(angle)
    k = 1.0 - c
    T = np.zeros((4, 4))
    T[0, 0] = c + x * x * k
    T[0, 1] = x * y * k - z * s
    T[0, 2] = x * z * k + y * s
    T[1, 0] = y * x * k + z * s
    T[1, 1] = c + y * y * k
    T[1, 2] = y * z * k - x * s
    T[2, 0] = z * x * k - y * s
    T[2, 1] = z * y * k + x * s
    T[2, 2] = c + z * z * k
    T[3, 3] = 1.0
    return T


@njit(cache=True)
def forward_kinematics(fixed: np.ndarray, axes: np.ndarray, q: np.ndarray):
    """``(X_WT (4, 4), J (6, n))`` of a revolute chain ``fixed[0] R(a_0, q_0) fixed[1] ...
    R(a_(n-1), q_(n-1)) fixed[n]``; axis a_j is expressed in the frame it rotates about,
    whose origin lies on the axis. J rows ``[J_t; J_w]`` of the chain's end T, in W."""
    n = q.shape[0]
    T = fixed[0].copy()
    z = np.zeros((n, 3))
    o = np.zeros((n, 3))
    for j in range(n):
        for r in range(3):
            z[j, r] = T[r, 0] * axes[j, 0] + T[r, 1] * axes[j, 1] + T[r, 2] * axes[j, 2]
            o[j, r] = T[r, 3]
        T = _compose(_compose(T, _rotation(axes[j], q[j])), fixed[j + 1])
    J = np.zeros((6, n))
    for j in range(n):
        d0, d1, d2 = T[0, 3] - o[j, 0], T[1, 3] - o[j, 1], T[2, 3] - o[j, 2]
        J[0, j] = z[j, 1] * d2 - z[j, 2] * d1
        J[1, j] = z[j, 2] * d0 - z[j, 0] * d2
        J[2, j] = z[j, 0] * d1 - z[j, 1] * d0
        J[3, j] = z[j, 0]
        J[4, j] = z[j, 1]
        J[5, j] = z[j, 2]
    return T, J


@njit(cache=True)
def kinematics(fixed, axes, precedes, q):
    """``(X_WT (4, 4), J (6, n), H (n, 6, n))`` at q: forward_kinematics and dJ/dq."""
    X, J = forward_kinematics(fixed, axes, q)
    return X, J, jacobian_derivative(J, precedes)


@njit(cache=True)
def task_state(fixed, axes, precedes, q, reference):
    """One tick's kinematics and every measure with its gradient, in one call:
    ``(finite, X_WT, J, H, ok, values, grads)`` (see ``kinematics`` and ``task_measures``).

    ``reference`` is the 15-vector ``[p_WC, v_WC, x_C, y_C, z_C]``. ``finite`` is False
    when q or the reference has a non-finite entry (nothing else is then computed);
    ``ok`` is False when a factor is ill conditioned (the caller falls back on the SVD
    code).
    """
    n = q.shape[0]
    finite = True
    for i in range(n):
        if not math.isfinite(q[i]):
            finite = False
    for i in range(reference.shape[0]):
        if not math.isfinite(reference[i]):
            finite = False
    if not finite:
        return (
            False,
            np.eye(4),
            np.zeros((6, n)),
            np.zeros((n, 6, n)),
            False,
            np.zeros(7),
            (np.zeros((6, n))),
        )
    X, J, H = kinematics(fixed, axes, precedes, q)
    x_C = reference[6:9].copy()
    z_C = reference[12:15].copy()
    z_T = np.ascontiguousarray(X[:3, 2])
    ok, values, grads = task_measures(J, H, x_C, z_C, z_T, True)
    return True, X, J, H, ok, values, grads


#: ``task_state_into``'s codes: an input not finite; finite, a factor ill conditioned
#: (the caller falls back on the SVD code); finite and well conditioned.
NOT_FINITE, ILL_CONDITIONED, WELL_CONDITIONED = 0, 1, 2


@njit(cache=True)
def task_state_into(fixed, axes, precedes, q, reference, p_WT, R_WT, J, H, values, grads):
    """:func:`task_state` written into the caller's arrays -- ``p_WT`` (3,), ``R_WT`` (3,
    3), ``J`` (6, n), ``H`` (n, 6, n), ``values`` (7,), ``grads`` (6, n) -- and its
    flags as one code (NOT_FINITE: nothing written; ILL_CONDITIONED; WELL_CONDITIONED).
    Arrays made by the caller and filled here cost less per tick than arrays returned."""
    finite, X, J_, H_, ok, values_, grads_ = task_state(fixed, axes, precedes, q, reference)
    if not finite:
        return NOT_FINITE
    p_WT[:] = X[:3, 3]
    R_WT[:, :] = X[:3, :3]
    J[:, :] = J_
    H[:, :, :] = H_
    values[:] = values_
    grads[:, :] = grads_
    return WELL_CONDITIONED if ok else ILL_CONDITIONED


@njit(cache=True)
def joint_limit_bounds(lower, upper, vmax, q, dt, lb, ub):
    """Writes into ``lb``, ``ub`` the bounds on qdot [rad/s] that keep ``q + dt qdot``
    within [lower, upper] [rad] and ``|qdot| <= vmax``: both clipped to [-vmax, vmax]
    (a q outside a limit asks for the fastest allowed return); where they cross, both
    are their midpoint (the joint stands still between the margins)."""
    for i in range(q.shape[0]):
        lo = (lower[i] - q[i]) / dt  # -inf limits give -vmax
        hi = (upper[i] - q[i]) / dt
        lo = min(max(lo, -vmax[i]), vmax[i])
        hi = min(max(hi, -vmax[i]), vmax[i])
        if lo > hi:
            lo = hi = 0.5 * (lo + hi)
        lb[i] = lo
        ub[i] = hi


@njit(cache=True)
def _braking_speed(distance, accel, dt):
    """[rad/s] The fastest command toward a limit ``distance`` [rad] away (>= 0) from
    which braking at ``accel`` [rad/s^2] a tick stops before it: the largest u with
    ``dt u + u^2 / (2 accel) <= distance`` (its stable root; ``distance / dt`` without an
    acceleration limit or with an infinite distance)."""
    if not (math.isfinite(accel) and math.isfinite(distance)):
        return distance / dt
    step = accel * dt
    return 2.0 * accel * distance / (step + math.sqrt(step * step + 2.0 * accel * distance))


@njit(cache=True)
def _within(lo, hi, wlo, whi):
    """``[lo, hi]`` intersected with the window ``[wlo, whi]``; where they do not meet, the
    window wins: the point of it nearest ``[lo, hi]``."""
    if hi < wlo:
        return wlo, wlo
    if lo > whi:
        return whi, whi
    return max(lo, wlo), min(hi, whi)


@njit(cache=True)
def command_window(vmax, accel_step, jerk_step, u1, u2, lb, ub):
    """Writes into ``lb``, ``ub`` the commands [rad/s] the rate limits allow after the
    previous command ``u1`` and the one before it ``u2``: ``|u| <= vmax``, ``|u - u1| <=
    accel_step`` (a h) and ``|u - 2 u1 + u2| <= jerk_step`` (j h^2); inf: no such limit.
    What gives where two exclude each other: the velocity limit always holds (a ``u1``
    beyond it gives the point of the velocity box nearest the acceleration window);
    the acceleration window wins over the jerk window (the point of the acceleration
    window nearest it: the jerk as small as the acceleration limit allows)."""
    for i in range(u1.shape[0]):
        lo = max(-vmax[i], u1[i] - accel_step[i])
        hi = min(vmax[i], u1[i] + accel_step[i])
        if lo > hi:
            lo = hi = min(max(u1[i], -vmax[i]), vmax[i])
        centre = 2.0 * u1[i] - u2[i]
        lb[i], ub[i] = _within(centre - jerk_step[i], centre + jerk_step[i], lo, hi)


@njit(cache=True)
def rate_limited_bounds(lower, upper, vmax, q, dt, accel, accel_step, jerk_step, u1, u2, lb, ub):
    """The joint-limit bounds on qdot [rad/s] tightened by the acceleration and jerk limits
    (``command_window``): written into ``lb``, ``ub``.

    The position bound toward each limit is the braking speed (``_braking_speed``: the
    joint can still stop before the limit at ``accel``, so that, integrated exactly, the
    position bound and the acceleration window never exclude each other); beyond a limit
    it asks for the return ``(limit - q) / dt``, as ``joint_limit_bounds`` does; where
    the margins cross, the midpoint. Then intersected with the rate window. Where the
    position bound lies outside the rate window (a jerk limit that delays the braking, a
    start beyond the braking speed, a plant that does not integrate the command
    exactly), the position bound gives: the command is the point of the rate window
    nearest it (braking as hard as the rate limits allow)."""
    command_window(vmax, accel_step, jerk_step, u1, u2, lb, ub)
    for i in range(q.shape[0]):
        d_hi = upper[i] - q[i]
        d_lo = q[i] - lower[i]
        hi = _braking_speed(d_hi, accel[i], dt) if d_hi >= 0.0 else d_hi / dt
        lo = -_braking_speed(d_lo, accel[i], dt) if d_lo >= 0.0 else -d_lo / dt
        if lo > hi:
            lo = hi = 0.5 * (lo + hi)
        lb[i], ub[i] = _within(lo, hi, lb[i], ub[i])


@njit(cache=True)
def qp_report(A, x, lower, upper, tolerance, equality, row_group, slack_start, slack_size, out, at):
    """The status of a QP solution ``x`` of ``lower <= A x <= upper``, into the entries
    ``at`` of ``out`` (entry j of the report is ``out[at[j]]``): first the slack of each
    slacked block (its value, or its norm when it has several columns:
    ``x[slack_start[k] : slack_start[k] + slack_size[k]]``; size 0 gives 0), then, per
    row group (``row_group[r]``, -1 for none), how many of its rows are at a finite bound
    within ``tolerance`` relative to max(1, |bound|); equality rows never are."""
    k = slack_start.shape[0]
    for j in range(k):
        t = 0.0
        for c in range(slack_start[j], slack_start[j] + slack_size[j]):
            t += x[c] * x[c]
        if slack_size[j] == 1:
            out[at[j]] = x[slack_start[j]]
        else:
            out[at[j]] = math.sqrt(t)
    for j in range(k, at.shape[0]):
        out[at[j]] = 0.0
    m, n = A.shape
    for r in range(m):
        g = row_group[r]
        if g < 0 or equality[r]:
            continue
        value = 0.0
        for c in range(n):
            value += A[r, c] * x[c]
        lo, hi = lower[r], upper[r]
        if (math.isfinite(lo) and value - lo <= tolerance * max(1.0, abs(lo))) or (
            math.isfinite(hi) and hi - value <= tolerance * max(1.0, abs(hi))
        ):
            out[at[k + g]] += 1.0


@njit(cache=True)
def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the vector ``x`` is finite (the rule a QP solution must meet
    to be used: ``qp_command``, ``StackedQp.solve``)."""
    for c in range(x.shape[0]):
        if not math.isfinite(x[c]):
            return False
    return True


# fmt: off
@njit(cache=True)
def qp_command(A, x, lower, upper, tolerance, equality, row_group, slack_start, slack_size,
               out, at, qdot_lower, qdot_upper, qdot):
    # fmt: on
    """The command of a QP solution ``x``: False when an entry of ``x`` is not finite
    (nothing written); else True, ``qdot`` (n,) = the first n entries of x clamped to
    ``[qdot_lower, qdot_upper]``, and :func:`qp_report` written into ``out``."""
    if not all_finite(x):
        return False
    for i in range(qdot.shape[0]):
        qdot[i] = min(max(x[i], qdot_lower[i]), qdot_upper[i])
    qp_report(A, x, lower, upper, tolerance, equality, row_group, slack_start, slack_size, out, at)
    return True


#: [1] A row off the polished set may exceed its bound by this much (relative to
#: ``max(1, |bound|)``), a multiplier be of the wrong sign by this much (relative to the
#: largest, at least 1): rounding, not a wrong set.
POLISH_ROUNDING = 1e-12


@njit(cache=True)
def _polish_rows(A, lower, upper, equality, x, tolerance, state) -> bool:
    """Each row's side in ``state``: 3 an equality (``equality``, or its bounds equal), 1
    at its lower bound, 2 at its upper (within ``tolerance`` relative to ``max(1, |bound|)``,
    or beyond it), 0 neither; whether any inequality row is at a bound."""
    m, n = A.shape
    found = False
    for r in range(m):
        lo, hi = lower[r], upper[r]
        if equality[r] or lo == hi:
            state[r] = 3
            continue
        value = 0.0
        for c in range(n):
            value += A[r, c] * x[c]
        gap_lo = (value - lo) / max(1.0, abs(lo)) if math.isfinite(lo) else np.inf
        gap_hi = (hi - value) / max(1.0, abs(hi)) if math.isfinite(hi) else np.inf
        state[r] = 0
        if min(gap_lo, gap_hi) <= tolerance:
            state[r] = 1 if gap_lo <= gap_hi else 2
            found = True
    return found


@njit(cache=True)
def qp_polish(hessian, b, A, lower, upper, equality, x, tolerance, passes, out) -> bool:
    """The exact solution of ``min 0.5 x^T diag(hessian) x + b^T x`` subject to ``lower
    <= A x <= upper``, from a solution ``x`` near it, into ``out``; True when found.

    The rows of ``x`` at a bound (within ``tolerance``, relative to ``max(1, |bound|)``, or
    beyond it) and the equalities are the first active set; its KKT system
    ``H x + b + A_W^T mu = 0``, ``A_W x = bound_W`` is solved exactly (H diagonal: through
    the Schur complement ``A_W H^-1 A_W^T`` and its Cholesky factor). Then one change at
    a time, as an active-set method makes them: the row whose multiplier has the most
    wrong sign (mu > 0 at a lower bound, < 0 at an upper) leaves the set; when none has,
    the row the solution violates most joins it; when none is violated, the solution
    meets the KKT conditions and is the QP's (a convex QP: they suffice). False (``out``
    not written) when ``x`` has no inequality row at a bound, when ``passes`` solves do
    not settle the set, or when a Schur complement is not well conditioned
    (``_cholesky``)."""
    m, n = A.shape
    state = np.zeros(m, dtype=np.int64)
    if not _polish_rows(A, lower, upper, equality, x, tolerance, state):
        return False
    inverse = 1.0 / hessian
    rows = np.empty(m, dtype=np.int64)
    solution = np.empty(n)
    for _ in range(passes):
        k = 0
        for r in range(m):
            if state[r] != 0:
                rows[k] = r
                k += 1
        S = np.zeros((k, k))
        rhs = np.empty((k, 1))
        for i in range(k):
            ri = rows[i]
            t = 0.0
            for c in range(n):
                t += A[ri, c] * inverse[c] * b[c]
            rhs[i, 0] = -t - (upper[ri] if state[ri] == 2 else lower[ri])
            for j in range(i + 1):
                rj = rows[j]
                t = 0.0
                for c in range(n):
                    t += A[ri, c] * inverse[c] * A[rj, c]
                S[i, j] = t
                S[j, i] = t
        L = np.zeros((k, k))
        if not _cholesky(S, L):
            return False
        mu = _cho_solve(L, rhs)[:, 0]
        largest = 1.0
        for i in range(k):
            largest = max(largest, abs(mu[i]))
        worst, leaves = POLISH_ROUNDING, -1
        for i in range(k):  # the most wrong sign, relative to the largest multiplier
            side = state[rows[i]]
            wrong = mu[i] if side == 1 else (-mu[i] if side == 2 else 0.0)
            if wrong / largest > worst:
                worst, leaves = wrong / largest, rows[i]
        if leaves >= 0:
            state[leaves] = 0
            continue
        for c in range(n):
            solution[c] = -inverse[c] * b[c]
        for i in range(k):
            for c in range(n):
                solution[c] -= inverse[c] * A[rows[i], c] * mu[i]
        worst, joins, side = POLISH_ROUNDING, -1, 0
        for r in range(m):  # the most violated row off the set
            if state[r] != 0:
                continue
            value = 0.0
            for c in range(n):
                value += A[r, c] * solution[c]
            lo, hi = lower[r], upper[r]
            if math.isfinite(lo) and (lo - value) / max(1.0, abs(lo)) > worst:
                worst, joins, side = (lo - value) / max(1.0, abs(lo)), r, 1
            if math.isfinite(hi) and (value - hi) / max(1.0, abs(hi)) > worst:
                worst, joins, side = (value - hi) / max(1.0, abs(hi)), r, 2
        if joins < 0:
            out[:] = solution
            return True
        state[joins] = side
    return False


# ------------------------------------------------------------- the contact frame
@njit(cache=True)
def contact_reference(R_WP, p_WP, w_WP, v_WP, x, y, vx, vy, tx, ty, turning, out):
    """``[p_WC, v_WC, x_C, y_C, z_C]`` into ``out`` (15,) for the point ``(x, y)`` [m]
    of the plate moving at ``(vx, vy)`` [m/s] with unit tangent ``(tx, ty)``, all in P,
    on the plate at ``(R_WP, p_WP)`` moving with ``(w_WP, v_WP)``; ``turning``: add
    ``w_WP x (R_WP p_PC)`` (see ``plate_motion.write_contact_reference``)."""
    a0, a1, a2 = R_WP[0, 0], R_WP[0, 1], R_WP[0, 2]
    b0, b1, b2 = R_WP[1, 0], R_WP[1, 1], R_WP[1, 2]
    c0, c1, c2 = R_WP[2, 0], R_WP[2, 1], R_WP[2, 2]
    r0, r1, r2 = a0 * x + a1 * y, b0 * x + b1 * y, c0 * x + c1 * y  # R_WP p_PC
    out[0], out[1], out[2] = p_WP[0] + r0, p_WP[1] + r1, p_WP[2] + r2
    u0 = v_WP[0] + a0 * vx + a1 * vy
    u1 = v_WP[1] + b0 * vx + b1 * vy
    u2 = v_WP[2] + c0 * vx + c1 * vy
    if turning:
        u0 += w_WP[1] * r2 - w_WP[2] * r1
        u1 += w_WP[2] * r0 - w_WP[0] * r2
        u2 += w_WP[0] * r1 - w_WP[1] * r0
    out[3], out[4], out[5] = u0, u1, u2
    out[6], out[7], out[8] = a0 * tx + a1 * ty, b0 * tx + b1 * ty, c0 * tx + c1 * ty
    out[9], out[10], out[11] = -a0 * ty + a1 * tx, -b0 * ty + b1 * tx, -c0 * ty + c1 * tx
    out[12], out[13], out[14] = a2, b2, c2


# ------------------------------------------------------------------ the QP's rows
@njit(cache=True)
def barrier_row(gradient, value, gain, bound, A, lower, upper, r):
    """Row ``r``: ``gradient^T qdot >= -gain (value - bound)`` (``A[r, :n]``, its bounds)."""
    for j in range(gradient.shape[0]):
        A[r, j] = gradient[j]
    lower[r] = -gain * (value - bound)
    upper[r] = np.inf


@njit(cache=True)
def tracking_rows(J, p_WT, p_WC, v_WC, gain, feedforward, A, lower, upper, r):
    """Rows ``r .. r+2``: ``J_t qdot = -gain (p_WT - p_WC) [+ v_WC]`` (J's first 3 rows)."""
    for i in range(3):
        for j in range(J.shape[1]):
            A[r + i, j] = J[i, j]
        value = (p_WT[i] - p_WC[i]) * -gain
        if feedforward:
            value += v_WC[i]
        lower[r + i] = value
        upper[r + i] = value


@njit(cache=True)
def reference_tracking_rows(J, p_WT, reference, gain, feedforward, A, lower, upper, r):
    """:func:`tracking_rows` of a reference's 15-vector ``[p_WC, v_WC, x_C, y_C, z_C]``."""
    tracking_rows(J, p_WT, reference[0:3], reference[3:6], gain, feedforward, A, lower, upper, r)


@njit(cache=True)
def weighted_sum(wa, a, wb, b, out):
    """``out = wa a + wb b`` (the task measure's linear term)."""
    for i in range(a.shape[0]):
        out[i] = wa * a[i] + wb * b[i]


# fmt: off
@njit(cache=True)
def task_rows(g0, eta0, k0, b0, J, p_WT, reference, k1, feedforward, g2, eta2, k2, b2,
              q_lower, q_upper, vmax, q, dt, A, lower, upper, wa, a, wb, b, c):
    """The controller's rows in one call, in its order (the singular-region row, the three
    tracking rows, the orientation row, the joint limits' bounds: their constant A is not
    written), and, when ``c`` is not empty, the task measure's linear term into it.
    ``reference``: the 15-vector ``[p_WC, v_WC, x_C, y_C, z_C]``."""
    # fmt: on
    barrier_row(g0, eta0, k0, b0, A, lower, upper, 0)
    reference_tracking_rows(J, p_WT, reference, k1, feedforward, A, lower, upper, 1)
    barrier_row(g2, eta2, k2, b2, A, lower, upper, 4)
    n = q.shape[0]
    joint_limit_bounds(q_lower, q_upper, vmax, q, dt, lower[5 : 5 + n], upper[5 : 5 + n])
    if c.shape[0]:
        weighted_sum(wa, a, wb, b, c)


# ------------------------------------------------------------- the pose task's rows
@njit(cache=True)
def rotation_vector(R_WTd, R_WT, out):
    """``out`` (3,) = theta a, in W, of the rotation ``R_WTd R_WT^T`` that takes T's
    orientation to the desired one (angle theta [rad] in [0, pi] about the unit axis a):
    through its unit quaternion (Shepperd's branches, the one with w >= 0), so that it
    is well defined near theta = 0 and theta = pi."""
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = R_WTd[i, 0] * R_WT[j, 0] + R_WTd[i, 1] * R_WT[j, 1] + R_WTd[i, 2] * R_WT[j, 2]
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w = 0.25 * s
        x, y, z = (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w = (R[2, 1] - R[1, 2]) / s
        x, y, z = 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w = (R[0, 2] - R[2, 0]) / s
        x, y, z = (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w = (R[1, 0] - R[0, 1]) / s
        x, y, z = (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    norm = math.sqrt(x * x + y * y + z * z)
    # theta = 2 atan2(|v|, w); theta / |v| -> 2 / w as |v| -> 0 (w -> 1).
    scale = 2.0 * math.atan2(norm, w) / norm if norm > 1e-150 else 2.0 / w
    out[0], out[1], out[2] = scale * x, scale * y, scale * z


@njit(cache=True)
def _clipped_into(e, limit, out):
    """``out = e`` scaled down to the norm ``limit`` when it is longer (inf: never)."""
    norm = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    s = limit / norm if norm > limit else 1.0
    out[0], out[1], out[2] = s * e[0], s * e[1], s * e[2]


@njit(cache=True)
def pose_position_rows(J, p_WT, reference, gain, limit, A, lower, upper, r):
    """Rows ``r .. r+2``: ``J_t qdot = v_WTd + clip(gain (p_WTd - p_WT), limit)`` --
    the desired velocity fed forward and the position error corrected at ``gain`` [1/s],
    the correction's norm clipped to ``limit`` [m/s]. ``reference``: the task's
    15-vector, p_WTd its first 3 entries, v_WTd the next 3."""
    e = np.empty(3)
    for i in range(3):
        e[i] = gain * (reference[i] - p_WT[i])
    _clipped_into(e, limit, e)
    for i in range(3):
        for j in range(J.shape[1]):
            A[r + i, j] = J[i, j]
        value = reference[3 + i] + e[i]
        lower[r + i] = value
        upper[r + i] = value


@njit(cache=True)
def pose_orientation_rows(J, R_WT, R_WTd, w_WTd, gain, limit, A, lower, upper, r):
    """Rows ``r .. r+2``: ``J_w qdot = w_WTd + clip(gain theta a, limit)``, theta a the
    rotation vector of ``R_WTd R_WT^T`` (``rotation_vector``) in W -- the desired angular
    velocity [rad/s] fed forward, the orientation error corrected at ``gain`` [1/s], the
    correction's norm clipped to ``limit`` [rad/s]."""
    e = np.empty(3)
    rotation_vector(R_WTd, R_WT, e)
    for i in range(3):
        e[i] *= gain
    _clipped_into(e, limit, e)
    for i in range(3):
        for j in range(J.shape[1]):
            A[r + i, j] = J[3 + i, j]
        value = w_WTd[i] + e[i]
        lower[r + i] = value
        upper[r + i] = value
