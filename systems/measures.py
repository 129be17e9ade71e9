"""The paper's measures and their analytic gradients, as pure numpy functions.

Notation: ``J = [J_t; J_w]`` (6 x n) is the tool-tip Jacobian in the world W (see
``systems.kinematics``); ``H`` (n x 6 x n) is its derivative, ``H[i] = dJ/dq_i``.
``J_part`` is ``J_t`` or ``J_w`` (3 x n) and ``H_part`` the matching (n x 3 x n) slice
(``H[:, :3]`` or ``H[:, 3:]``). ``u`` is a unit direction expressed in W. The contact
frame C has x = curve tangent ``x_C`` and z = plate normal ``z_C``; ``z_T`` is the tool's z.

Measures (Yoshikawa 1985; Chiu 1988; the paper, Secs. IV-V):

  * ``eta0 = sqrt(det(J J^T))`` -- manipulability, the product of J's singular values.
  * ``alpha_u = (u^T (J_t J_t^T)^-1 u)^(-1/2)`` -- velocity transmission ratio along u
    [m/rad] (``beta_u``, the same with ``J_w`` [1]).
  * ``gamma_u = (u^T (J_t J_t^T) u)^(-1/2)`` -- force transmission ratio along u.
  * ``cos(phi) = ||P_t P_w||_2`` -- cosine of the minimal principal angle between the row
    spaces of ``J_t`` and ``J_w`` in joint space; ``w_beta = (1 - cos(phi)) w_alpha``.
  * ``eta2 = z_T . z_C`` -- the orientation measure.
  * ``eta3`` -- the task measure, in two formulations: ``velocity``
    (``w_alpha alpha_x + w_beta beta_z``, to maximise) and ``force``
    (``w_alpha gamma_x + w_beta gamma_z``, the paper's surrogate, to minimise).

Everything goes through a singular value decomposition; no matrix is inverted.

Behaviour at and near singular configurations (documented, finite, never NaN):
  singular values below ``SINGULAR_VALUE_FLOOR`` times the largest one are raised to that
  floor before they divide anything. So ``eta0`` is exactly 0 on a rank-deficient ``J``
  (it is a product of the unfloored values); there, eta0 is at its minimum and not
  differentiable (like |x| at 0), and the gradient returned is finite and bounded by
  ``prod(nonzero s) ||H_i||_2`` but its direction is arbitrary; ``alpha_u`` tends to 0
  (at most the floor over the component of u in the lost direction) with a finite
  gradient; ``gamma_u`` is at most
  ``1 / (SINGULAR_VALUE_FLOOR * ||J_part||_2)`` when ``J_part^T u`` vanishes; a row space
  of dimension 0 gives ``cos(phi) = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = [
    "SINGULAR_VALUE_FLOOR",
    "TaskMeasures",
    "computed_weight",
    "evaluate_task_measures",
    "force_transmission_ratio",
    "force_transmission_ratio_gradient",
    "manipulability",
    "manipulability_gradient",
    "orientation_measure",
    "orientation_measure_gradient",
    "principal_angle_cosine",
    "task_measure",
    "task_measure_gradient",
    "velocity_transmission_ratio",
    "velocity_transmission_ratio_gradient",
]

Formulation = Literal["velocity", "force"]

#: Relative floor on singular values before they divide (see the module docstring).
SINGULAR_VALUE_FLOOR = 1e-12
#: Singular values below this fraction of the largest do not span a row space.
RANK_TOLERANCE = 1e-10
_TINY = 1e-300


# --------------------------------------------------------------------------- helpers
def _svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.linalg.svd(A, full_matrices=False)


def _floored(s: np.ndarray) -> np.ndarray:
    """Singular values raised to the floor, so that they can divide."""
    smax = s[0] if s.size else 0.0
    return np.maximum(s, SINGULAR_VALUE_FLOOR * smax + _TINY)


def _contract(H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """``g_i = sum(H[i] * K)`` for every i: the directional derivative of a linear form."""
    n = H.shape[0]
    return H.reshape(n, -1) @ K.ravel()


def _prod_except_each(s: np.ndarray) -> np.ndarray:
    """``c_k = prod_{l != k} s_l``, without dividing (exact when some s_l are 0)."""
    m = s.size
    left = np.ones(m)
    right = np.ones(m)
    left[1:] = np.cumprod(s[:-1])
    right[:-1] = np.cumprod(s[::-1][:-1])[::-1]
    return left * right


def _check_unit(u: np.ndarray) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.shape != (3,):
        raise ValueError(f"direction u must have shape (3,), got {u.shape}")
    norm = np.linalg.norm(u)
    if not np.isfinite(norm) or abs(norm - 1.0) > 1e-6:
        raise ValueError(f"direction u must be a unit vector, got |u| = {norm}")
    return u


# ------------------------------------------------------------------ manipulability
def _manipulability_svd(m: int, s: np.ndarray) -> float:
    # J J^T (m x m) is singular when J has fewer columns than rows.
    return float(np.prod(s)) if s.size == m else 0.0


def _manipulability_gradient_svd(m, U, s, Vt, H) -> np.ndarray:
    if s.size < m:
        return np.zeros(H.shape[0])
    # d eta0 = sum_k (prod_{l != k} s_l) d s_k, with d s_k = u_k^T dJ v_k.
    K = (U * _prod_except_each(s)) @ Vt
    return _contract(H, K)


def manipulability(J: np.ndarray) -> float:
    """``eta0 = sqrt(det(J J^T))``: the product of the singular values of ``J`` (6 x n)."""
    J = np.asarray(J, dtype=float)
    return _manipulability_svd(J.shape[0], np.linalg.svd(J, compute_uv=False))


def manipulability_gradient(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``d eta0 / dq`` (n,) [1/rad]; equals ``0.5 eta0 tr(mu^-1 dmu_i)``, ``mu = J J^T``."""
    J = np.asarray(J, dtype=float)
    U, s, Vt = _svd(J)
    return _manipulability_gradient_svd(J.shape[0], U, s, Vt, np.asarray(H, dtype=float))


# ------------------------------------------------------- velocity transmission ratio
def _alpha_svd(U, s, u) -> tuple[float, np.ndarray, np.ndarray]:
    """alpha, and the two vectors its gradient needs (see the derivation below)."""
    if s.size == 0 or s[0] <= 0.0:  # J = 0: no velocity in any direction
        return 0.0, np.zeros(U.shape[0]), np.zeros(s.size)
    sf = _floored(s)
    c = U.T @ u  # components of u along the left singular vectors
    # a = c / s, scaled by the smallest s so that nothing overflows: a_scaled = s_min a.
    s_min = float(sf[-1])
    a_scaled = c * (s_min / sf)
    norm_scaled = float(np.linalg.norm(a_scaled))
    alpha = s_min / norm_scaled  # = 1 / |c / s|
    # grad_i = alpha^3 (U c/s^2)^T H_i (V c/s)  =  p^T H_i q  with
    #   p = U b,  b_k = alpha^2 c_k / s_k^2 = c_k / sum_l (c_l s_k / s_l)^2  (bounded),
    #   q = V a_hat,  a_hat = alpha c / s  (a unit vector).
    ratio = sf[:, None] / sf[None, :]  # [k, l] = s_k / s_l
    b = c / ((c[None, :] * ratio) ** 2).sum(axis=1)
    return alpha, U @ b, a_scaled / norm_scaled


def _alpha_gradient_svd(U, s, Vt, H_part, u) -> np.ndarray:
    _, p, a_hat = _alpha_svd(U, s, u)
    return _contract(H_part, np.outer(p, Vt.T @ a_hat))


def velocity_transmission_ratio(J_part: np.ndarray, u: np.ndarray) -> float:
    """``alpha_u = (u^T (J J^T)^-1 u)^(-1/2)`` for ``J_part`` (3 x n) and unit ``u`` in W.

    With ``J_t`` it is the translational ratio alpha [m/rad]; with ``J_w``, beta [1].
    """
    U, s, _ = _svd(np.asarray(J_part, dtype=float))
    return _alpha_svd(U, s, _check_unit(u))[0]


def velocity_transmission_ratio_gradient(
    J_part: np.ndarray, H_part: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """``d alpha_u / dq`` (n,) = ``0.5 alpha^3 m^T dM_i m``, ``M = J J^T``, ``m = M^-1 u``."""
    U, s, Vt = _svd(np.asarray(J_part, dtype=float))
    return _alpha_gradient_svd(U, s, Vt, np.asarray(H_part, dtype=float), _check_unit(u))


# ---------------------------------------------------------- force transmission ratio
def _gamma(J_part: np.ndarray, u: np.ndarray) -> tuple[float, np.ndarray]:
    g = J_part.T @ u
    norm_g = float(np.linalg.norm(g))
    scale = float(np.linalg.norm(J_part, 2)) if norm_g == 0.0 else norm_g
    gamma = 1.0 / max(norm_g, SINGULAR_VALUE_FLOOR * scale, _TINY)
    return gamma, g


def _gamma_gradient(J_part, H_part, u) -> np.ndarray:
    gamma, g = _gamma(J_part, u)
    return -(gamma**3) * _contract(H_part, np.outer(u, g))


def force_transmission_ratio(J_part: np.ndarray, u: np.ndarray) -> float:
    """``gamma_u = (u^T (J J^T) u)^(-1/2) = 1 / ||J_part^T u||`` (no inverse at all)."""
    return _gamma(np.asarray(J_part, dtype=float), _check_unit(u))[0]


def force_transmission_ratio_gradient(
    J_part: np.ndarray, H_part: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """``d gamma_u / dq`` (n,) = ``-gamma^3 u^T H_i (J_part^T u)``."""
    return _gamma_gradient(
        np.asarray(J_part, dtype=float), np.asarray(H_part, dtype=float), _check_unit(u)
    )


# -------------------------------------------------------------- computable weights
def _row_space_basis(s: np.ndarray, Vt: np.ndarray) -> np.ndarray:
    if s.size == 0 or s[0] <= 0.0:
        return Vt[:0]
    return Vt[s > RANK_TOLERANCE * s[0]]


def _principal_angle_cosine_bases(Q_t: np.ndarray, Q_w: np.ndarray) -> float:
    if Q_t.shape[0] == 0 or Q_w.shape[0] == 0:
        return 0.0
    cos_phi = np.linalg.svd(Q_t @ Q_w.T, compute_uv=False)[0]
    return float(min(max(cos_phi, 0.0), 1.0))


def principal_angle_cosine(J_t: np.ndarray, J_w: np.ndarray) -> float:
    """``cos(phi) = ||P_t P_w||_2`` in [0, 1], phi the minimal principal angle.

    ``P = J^+ J`` projects onto the row space of J in joint space. With orthonormal bases
    ``Q_t, Q_w`` of the two row spaces (from the SVD), ``cos(phi)`` is the largest
    singular value of ``Q_t Q_w^T``. A zero matrix has a zero row space: cos(phi) = 0.
    """
    _, s_t, Vt_t = _svd(np.asarray(J_t, dtype=float))
    _, s_w, Vt_w = _svd(np.asarray(J_w, dtype=float))
    return _principal_angle_cosine_bases(_row_space_basis(s_t, Vt_t), _row_space_basis(s_w, Vt_w))


def computed_weight(w_alpha: float, cos_phi: float) -> float:
    """``w_beta = (1 - cos(phi)) w_alpha`` (paper eq. 15)."""
    return (1.0 - float(cos_phi)) * float(w_alpha)


# --------------------------------------------------------------------- orientation
def orientation_measure(z_T: np.ndarray, z_C: np.ndarray) -> float:
    """``eta2 = z_T . z_C``: cosine of the angle between the tool's z and the normal."""
    return float(np.dot(z_T, z_C))


def orientation_measure_gradient(z_T: np.ndarray, z_C: np.ndarray, J_w: np.ndarray) -> np.ndarray:
    """``d eta2 / dq`` (n,) = ``-z_C^T [z_T]x J_w = (z_T x z_C)^T J_w`` (static plate)."""
    return np.cross(z_T, z_C) @ J_w


# -------------------------------------------------------------------- task measure
def task_measure(
    J: np.ndarray,
    x_C: np.ndarray,
    z_C: np.ndarray,
    w_alpha: float,
    w_beta: float,
    formulation: Formulation = "velocity",
) -> float:
    """``eta3``: ``w_alpha alpha_x + w_beta beta_z`` (velocity, maximise) or
    ``w_alpha gamma_x + w_beta gamma_z`` (force, minimise)."""
    J = np.asarray(J, dtype=float)
    if formulation == "velocity":
        ratio = velocity_transmission_ratio
    elif formulation == "force":
        ratio = force_transmission_ratio
    else:
        raise ValueError(f"formulation must be 'velocity' or 'force', got {formulation!r}")
    return w_alpha * ratio(J[:3], x_C) + w_beta * ratio(J[3:], z_C)


def task_measure_gradient(
    J: np.ndarray,
    H: np.ndarray,
    x_C: np.ndarray,
    z_C: np.ndarray,
    w_alpha: float,
    w_beta: float,
    formulation: Formulation = "velocity",
) -> np.ndarray:
    """``d eta3 / dq`` (n,), the weights held constant (as the paper does for w_beta)."""
    J = np.asarray(J, dtype=float)
    H = np.asarray(H, dtype=float)
    if formulation == "velocity":
        grad = velocity_transmission_ratio_gradient
    elif formulation == "force":
        grad = force_transmission_ratio_gradient
    else:
        raise ValueError(f"formulation must be 'velocity' or 'force', got {formulation!r}")
    return w_alpha * grad(J[:3], H[:, :3], x_C) + w_beta * grad(J[3:], H[:, 3:], z_C)


# ------------------------------------------------------------ everything at once
@dataclass(frozen=True)
class TaskMeasures:
    """Every measure of one tick, from shared decompositions (the controller's hot path).

    Gradients are (n,) arrays [per rad]; they are None when not asked for.
    """

    eta0: float
    eta2: float
    alpha_x: float
    beta_z: float
    gamma_x: float
    gamma_z: float
    cos_phi: float
    eta0_gradient: np.ndarray | None = None
    eta2_gradient: np.ndarray | None = None
    alpha_x_gradient: np.ndarray | None = None
    beta_z_gradient: np.ndarray | None = None
    gamma_x_gradient: np.ndarray | None = None
    gamma_z_gradient: np.ndarray | None = None

    def eta3(self, w_alpha: float, w_beta: float, formulation: Formulation) -> float:
        if formulation == "velocity":
            return w_alpha * self.alpha_x + w_beta * self.beta_z
        return w_alpha * self.gamma_x + w_beta * self.gamma_z

    def eta3_gradient(self, w_alpha: float, w_beta: float, formulation: Formulation):
        if formulation == "velocity":
            return w_alpha * self.alpha_x_gradient + w_beta * self.beta_z_gradient
        return w_alpha * self.gamma_x_gradient + w_beta * self.gamma_z_gradient


def evaluate_task_measures(
    J: np.ndarray,
    H: np.ndarray | None,
    x_C: np.ndarray,
    z_C: np.ndarray,
    z_T: np.ndarray,
    gradients: bool = True,
) -> TaskMeasures:
    """All the measures of one tick (and their gradients, when ``gradients``).

    The same numbers as the single functions above (the tests check it), with each
    decomposition done once: one SVD of J and one batched SVD of ``[J_t, J_w]``.
    """
    U, s, Vt = _svd(J)
    U2, s2, Vt2 = np.linalg.svd(J.reshape(2, 3, -1), full_matrices=False)
    eta0 = _manipulability_svd(6, s)
    alpha_x = _alpha_svd(U2[0], s2[0], x_C)[0]
    beta_z = _alpha_svd(U2[1], s2[1], z_C)[0]
    J_t, J_w = J[:3], J[3:]
    gamma_x = _gamma(J_t, x_C)[0]
    gamma_z = _gamma(J_w, z_C)[0]
    cos_phi = _principal_angle_cosine_bases(
        _row_space_basis(s2[0], Vt2[0]), _row_space_basis(s2[1], Vt2[1])
    )
    eta2 = orientation_measure(z_T, z_C)
    if not gradients:
        return TaskMeasures(eta0, eta2, alpha_x, beta_z, gamma_x, gamma_z, cos_phi)
    H_t, H_w = H[:, :3], H[:, 3:]
    return TaskMeasures(
        eta0,
        eta2,
        alpha_x,
        beta_z,
        gamma_x,
        gamma_z,
        cos_phi,
        eta0_gradient=_manipulability_gradient_svd(6, U, s, Vt, H),
        eta2_gradient=orientation_measure_gradient(z_T, z_C, J_w),
        alpha_x_gradient=_alpha_gradient_svd(U2[0], s2[0], Vt2[0], H_t, x_C),
        beta_z_gradient=_alpha_gradient_svd(U2[1], s2[1], Vt2[1], H_w, z_C),
        gamma_x_gradient=_gamma_gradient(J_t, H_t, x_C),
        gamma_z_gradient=_gamma_gradient(J_w, H_w, z_C),
    )
