"""The reference: a Lissajous curve on the plate, with its contact frame.

Notation (SI units):

  * ``W`` -- world frame (robot base).
  * ``P`` -- the working plate (the paper's F_w); its x-y plane is the surface and its z
    axis the surface normal. ``X_WP`` is its pose in W, ``V_WP`` its spatial velocity
    (``w_WP`` [rad/s], ``v_WP`` [m/s] of P's origin, both in W).
  * ``C`` -- the contact frame on the curve: origin ``p_WC`` on the curve, x = the curve
    tangent, z = the plate normal, y = z x x.

The curve, in P (paper, Sec. VI-B)::

    x_P(t) = a cos(omega_x t - delta_x),   y_P(t) = b cos(omega_y t - delta_y),   z_P = 0.

With the paper's values (a = b = 0.1 m, omega_x = 0.03, omega_y = 0.02 rad/s) it closes
after 2 pi / gcd(omega_x, omega_y) = 628.3 s and its speed never vanishes.

In W, for a plate that may move: ``p_WC = p_WP + R_WP p_PC``, ``R_WC = R_WP R_PC`` and the
total derivative ``v_WC = v_WP + w_WP x (R_WP p_PC) + R_WP v_PC``.
"""

import copy
import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import BasicVector, Context

from redres.systems.checks import check_finite, check_positive
from redres.systems.plate_motion import ZERO_3, PlateFollower, write_contact_reference
from redres.systems.task_state import REFERENCE_SIZE, ContactReference

__all__ = ["LissajousParameters", "LissajousReference", "lissajous_point", "lissajous_points_P"]


@dataclass
class LissajousParameters:
    """The reference curve on the plate's x-y plane (paper, Sec. VI-B; its values)."""

    a: float = 0.1  # [m] amplitude along x_P
    b: float = 0.1  # [m] amplitude along y_P
    omega_x: float = 0.03  # [rad/s]
    omega_y: float = 0.02  # [rad/s]
    delta_x: float = 0.7853  # [rad]
    delta_y: float = 0.0  # [rad]

    def validate(self, prefix: str = "lissajous") -> None:
        """Raises ValueError naming the first field out of range."""
        check_positive(self.a, f"{prefix}.a")
        check_positive(self.b, f"{prefix}.b")
        for name in ("omega_x", "omega_y", "delta_x", "delta_y"):
            check_finite(getattr(self, name), f"{prefix}.{name}")
        if self.omega_x == 0 and self.omega_y == 0:
            raise ValueError(f"{prefix}.omega_x = {prefix}.omega_y = 0: the curve would not move")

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
    t: float,
    params: LissajousParameters,
    X_WP: RigidTransform,
    V_WP: SpatialVelocity | None = None,
) -> ContactReference:
    """The reference (``p_WC`` [m], ``v_WC`` [m/s], ``R_WC``) at time ``t`` [s], on a
    plate at ``X_WP`` moving with ``V_WP`` (None: at rest).

    ``R_WC`` has columns x_C (the unit tangent of the curve on the plate),
    y_C = z_C x x_C and z_C (the plate normal). Where the speed along the curve vanishes
    (only for degenerate curves, e.g. an omega of 0 or a cusp), the tangent is the limit
    of the tangent as time approaches t from below: minus the unit acceleration; if the
    acceleration vanishes too, x_P.
    """
    out = np.empty(REFERENCE_SIZE)
    w, v = (_ZERO, _ZERO) if V_WP is None else (V_WP.rotational(), V_WP.translational())
    lissajous_vector(t, params, X_WP.rotation().matrix(), np.asarray(X_WP.translation()), w, v, out)
    return ContactReference.from_vector(out)


def lissajous_points_P(ts: np.ndarray, params: LissajousParameters) -> np.ndarray:
    """The curve's points ``p_PC`` (N, 3) [m] in P at the times ``ts`` (N,) [s], in one
    array operation: what a drawing or the curve's length needs (thousands of points),
    where :func:`lissajous_point`'s frame and velocity, one time at a time, are not."""
    ts = np.asarray(ts, dtype=float)
    x = params.a * np.cos(params.omega_x * ts - params.delta_x)
    y = params.b * np.cos(params.omega_y * ts - params.delta_y)
    return np.column_stack([x, y, np.zeros_like(ts)])


_ZERO = ZERO_3  # the plate at rest (PlateFollower)


def lissajous_vector(
    t: float,
    p: LissajousParameters,
    R_WP: np.ndarray,
    p_WP: np.ndarray,
    w_WP: np.ndarray,
    v_WP: np.ndarray,
    out: np.ndarray,
) -> None:
    """Writes ``[p_WC, v_WC, x_C, y_C, z_C]`` into ``out`` (15,) (the formulas of the
    module docstring, in scalar arithmetic: this runs every tick)."""
    sx = p.omega_x * t - p.delta_x
    sy = p.omega_y * t - p.delta_y
    cx, sx_ = math.cos(sx), math.sin(sx)
    cy, sy_ = math.cos(sy), math.sin(sy)
    x, y = p.a * cx, p.b * cy  # p_PC [m]
    vx, vy = -p.a * p.omega_x * sx_, -p.b * p.omega_y * sy_  # v_PC [m/s]
    speed = math.hypot(vx, vy)
    scale = abs(p.a * p.omega_x) + abs(p.b * p.omega_y)
    if speed > 1e-12 * scale:
        tx, ty = vx / speed, vy / speed
    else:
        ax, ay = -p.a * p.omega_x**2 * cx, -p.b * p.omega_y**2 * cy
        norm = math.hypot(ax, ay)
        tx, ty = (-ax / norm, -ay / norm) if norm > 0 else (1.0, 0.0)
    write_contact_reference(R_WP, p_WP, w_WP, v_WP, (x, y), (vx, vy), (tx, ty), out)


class LissajousReference(PlateFollower):
    """The Lissajous contact reference as a Drake system (no state).

    .. pydrake_system::

        name: LissajousReference
        input_ports:
        - X_WP (optional)
        - V_WP (optional)
        output_ports:
        - reference

    ``X_WP`` (RigidTransform) and ``V_WP`` (SpatialVelocity, in W) are the plate's pose
    and spatial velocity, e.g. from a ``PlateMotion`` source or a perception pipeline;
    left unconnected, the plate stands still at the ``X_WP`` given here. ``reference``
    (15): ``p_WC`` [m], ``v_WC`` [m/s] (the total derivative, plate motion included) and
    the columns x_C, y_C, z_C of ``R_WC``, all in W (``ContactReference.to_vector``).
    One wide port: Drake computes it once per tick for every reader.
    """

    def __init__(self, params: LissajousParameters, X_WP: RigidTransform) -> None:
        super().__init__(X_WP)
        self._params = copy.deepcopy(params)  # the caller's object may change later
        self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, self._calc_reference)

    @property
    def params(self) -> LissajousParameters:
        """A copy of the curve's parameters."""
        return copy.deepcopy(self._params)

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        R_WP, p_WP, w_WP, v_WP = self._plate(context)
        lissajous_vector(
            context.get_time(), self._params, R_WP, p_WP, w_WP, v_WP, output.get_mutable_value()
        )
