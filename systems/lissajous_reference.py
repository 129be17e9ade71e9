"""The reference: a Lissajous curve on the plate, with its contact frame.

Notation (SI units):

  * ``W`` -- world frame (robot base).
  * ``P`` -- the working plate (the paper's F_w); its x-y plane is the surface and its z
    axis the surface normal. ``X_WP`` is its pose in W (static).
  * ``C`` -- the contact frame on the curve: origin ``p_WC`` on the curve, x = the curve
    tangent, z = the plate normal, y = z x x.

The curve, in P (paper, Sec. VI-B)::

    x_P(t) = a cos(omega_x t - delta_x),   y_P(t) = b cos(omega_y t - delta_y),   z_P = 0.

With the paper's values (a = b = 0.1 m, omega_x = 0.03, omega_y = 0.02 rad/s) it closes
after 2 pi / gcd(omega_x, omega_y) = 628.3 s and its speed never vanishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem

__all__ = ["LissajousParameters", "LissajousReference", "lissajous_point"]


@dataclass(frozen=True)
class LissajousParameters:
    """The curve on the plate. Amplitudes [m], frequencies [rad/s], phases [rad]."""

    a: float = 0.1
    b: float = 0.1
    omega_x: float = 0.03
    omega_y: float = 0.02
    delta_x: float = 0.7853
    delta_y: float = 0.0

    def period(self) -> float:
        """Time [s] after which the curve closes (inf if the frequencies are incommensurate
        to 1e-9, or both zero)."""
        wx, wy = abs(self.omega_x), abs(self.omega_y)
        if wx == 0 and wy == 0:
            return np.inf
        # Both frequencies are multiples of g: find g by the Euclidean algorithm.
        x, y = max(wx, wy), min(wx, wy)
        while y > 1e-9 * max(wx, wy):
            x, y = y, x % y
        return 2 * np.pi / x


def lissajous_point(
    t: float, params: LissajousParameters, X_WP: RigidTransform
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns ``(p_WC [m], v_WC [m/s], R_WC)`` of the reference at time ``t`` [s].

    ``R_WC`` has columns x_C (the unit tangent), y_C = z_C x x_C and z_C (the plate
    normal). Where the speed vanishes (only for degenerate curves, e.g. an omega of 0 or
    a cusp), the tangent is the limit of the tangent as time approaches t from below:
    minus the unit acceleration; if the acceleration vanishes too, x_P.
    """
    return _lissajous_point(
        t, params, X_WP.rotation().matrix(), np.asarray(X_WP.translation(), dtype=float)
    )


def _lissajous_point(t: float, p: LissajousParameters, R_WP: np.ndarray, p_WP: np.ndarray):
    sx = p.omega_x * t - p.delta_x
    sy = p.omega_y * t - p.delta_y
    cx, sx_ = math.cos(sx), math.sin(sx)
    cy, sy_ = math.cos(sy), math.sin(sy)
    p_P = np.array([p.a * cx, p.b * cy, 0.0])
    v_P = np.array([-p.a * p.omega_x * sx_, -p.b * p.omega_y * sy_, 0.0])
    speed = math.hypot(v_P[0], v_P[1])
    scale = abs(p.a * p.omega_x) + abs(p.b * p.omega_y)
    if speed > 1e-12 * scale:
        tx, ty = v_P[0] / speed, v_P[1] / speed
    else:
        ax, ay = -p.a * p.omega_x**2 * cx, -p.b * p.omega_y**2 * cy
        norm = math.hypot(ax, ay)
        tx, ty = (-ax / norm, -ay / norm) if norm > 0 else (1.0, 0.0)
    # In P, z = (0, 0, 1) and x = (tx, ty, 0): y = z x x = (-ty, tx, 0).
    R_PC = np.array([[tx, -ty, 0.0], [ty, tx, 0.0], [0.0, 0.0, 1.0]])
    return p_WP + R_WP @ p_P, R_WP @ v_P, R_WP @ R_PC


class LissajousReference(LeafSystem):
    """The Lissajous contact reference as a Drake system (no state, no inputs).

    .. pydrake_system::

        name: LissajousReference
        output_ports:
        - p_WC
        - v_WC
        - R_WC

    ``p_WC`` [m] and ``v_WC`` [m/s] are 3-vectors in W. ``R_WC`` is a 9-vector: the
    columns x_C, y_C, z_C of the contact frame stacked (``R_WC.flatten(order="F")``).
    """

    def __init__(self, params: LissajousParameters, X_WP: RigidTransform) -> None:
        super().__init__()
        self._params = params
        self._X_WP = RigidTransform(X_WP)
        self._R_WP = X_WP.rotation().matrix()
        self._p_WP = np.asarray(X_WP.translation(), dtype=float).copy()
        self._cache_time: float | None = None
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.DeclareVectorOutputPort("p_WC", 3, self._calc_p_WC)
        self.DeclareVectorOutputPort("v_WC", 3, self._calc_v_WC)
        self.DeclareVectorOutputPort("R_WC", 9, self._calc_R_WC)

    @property
    def params(self) -> LissajousParameters:
        return self._params

    @property
    def X_WP(self) -> RigidTransform:
        return RigidTransform(self._X_WP)

    def _point(self, context: Context):
        t = context.get_time()
        if self._cache_time != t:
            self._cache = _lissajous_point(t, self._params, self._R_WP, self._p_WP)
            self._cache_time = t
        return self._cache

    def _calc_p_WC(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._point(context)[0])

    def _calc_v_WC(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._point(context)[1])

    def _calc_R_WC(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._point(context)[2].flatten(order="F"))
