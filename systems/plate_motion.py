"""A moving workpiece: the plate's pose and spatial velocity as signals of the diagram.

Notation (SI units): ``W`` world, ``P`` the plate, ``P0`` its rest pose. The plate
oscillates about its rest pose::

    X_WP(t) = X_WP0 X_P0P(t),   X_P0P(t) = (RollPitchYaw(rpy s), xyz s),   s = sin(omega t)

with the amplitudes ``xyz`` [m] and ``rpy`` [rad] and the angular frequency ``omega``
[rad/s]. Its spatial velocity in W, ``V_WP = (w_WP, v_WP)``, is the exact derivative:
``w_WP = R_WP0 E(rpy s) rpy s'`` (E maps roll-pitch-yaw rates to the angular velocity
in the parent frame) and ``v_WP = R_WP0 xyz s'``, ``s' = omega cos(omega t)``.

``PlateMotion`` publishes them on ports that the ``LissajousReference`` reads, and the
pose of the plate's geometry for SceneGraph, so that the plate is drawn where it is.
Any other source of a plate pose (a perception pipeline, say) can drive the reference
the same way.
"""

import copy
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    ProximityProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import Context, LeafSystem, ValueProducer

from redres.systems import _fast_kernels
from redres.systems.checks import check_finite, check_vector

__all__ = [
    "ZERO_3",
    "PlateFollower",
    "PlateMotion",
    "PlateMotionParameters",
    "plate_pose",
    "write_contact_reference",
]

#: The name of the plate's frame in SceneGraph (and of its path in Meshcat).
PLATE_FRAME = "plate"


@dataclass
class PlateMotionParameters:
    """The plate's oscillation about its rest pose (the ``plate.motion`` section); all
    zero (the default): a plate at rest."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # [m] amplitude
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # [rad] amplitude
    omega: float = 0.0  # [rad/s]

    @property
    def moving(self) -> bool:
        return self.omega != 0.0 and any(v != 0.0 for v in (*self.xyz, *self.rpy))

    def validate(self, prefix: str = "plate.motion") -> None:
        check_vector(self.xyz, 3, f"{prefix}.xyz")
        check_vector(self.rpy, 3, f"{prefix}.rpy")
        check_finite(self.omega, f"{prefix}.omega")


def plate_pose(
    t: float, X_WP0: RigidTransform, motion: PlateMotionParameters
) -> tuple[RigidTransform, SpatialVelocity]:
    """``(X_WP, V_WP)`` at time ``t`` [s] (the formulas of the module docstring)."""
    s = math.sin(motion.omega * t)
    ds = motion.omega * math.cos(motion.omega * t)
    rpy = np.asarray(motion.rpy, dtype=float)
    xyz = np.asarray(motion.xyz, dtype=float)
    angles = RollPitchYaw(rpy * s)
    X_P0P = RigidTransform(angles, xyz * s)
    R_WP0 = X_WP0.rotation().matrix()
    w_P0P = angles.CalcAngularVelocityInParentFromRpyDt(rpy * ds)
    V_WP = SpatialVelocity(R_WP0 @ w_P0P, R_WP0 @ (xyz * ds))
    return X_WP0 @ X_P0P, V_WP


class PlateMotion(LeafSystem):
    """The plate's pose and spatial velocity over time, and its geometry's pose.

    .. pydrake_system::

        name: PlateMotion
        output_ports:
        - X_WP
        - V_WP
        - geometry_pose

    A plate at rest (``motion.moving`` False) is a constant source: its rest pose and a
    zero velocity at every time. ``X_WP`` (RigidTransform) and ``V_WP`` (SpatialVelocity,
    in W) for the reference;
    ``geometry_pose`` (FramePoseVector) for ``scene_graph``'s source port of this
    system (``source_id``), where the constructor registered the plate's box (its top
    face the plate's x-y plane) on a frame named "plate".
    """

    def __init__(
        self,
        X_WP0: RigidTransform,
        motion: PlateMotionParameters,
        scene_graph: SceneGraph | None = None,
        size=(0.4, 0.4, 0.01),
        proximity: bool = False,
    ) -> None:
        """``proximity``: the box has the proximity role too (``geometry_id``), for the
        distances of ``systems.collision``."""
        super().__init__()
        self._X_WP0 = RigidTransform(X_WP0)
        self._motion = copy.deepcopy(motion)  # the caller's object may change later
        # At rest, the pose is the rest pose and the velocity zero, at every time.
        self._at_rest = None if self._motion.moving else plate_pose(0.0, X_WP0, self._motion)
        self._frame_id = None
        self.source_id = None
        self.geometry_id = None
        if scene_graph is not None:
            self.source_id = scene_graph.RegisterSource("plate_motion")
            self._frame_id = scene_graph.RegisterFrame(self.source_id, GeometryFrame(PLATE_FRAME))
            size = np.asarray(size, dtype=float)
            box = GeometryInstance(RigidTransform([0.0, 0.0, -size[2] / 2]), Box(*size), "box")
            box.set_illustration_properties(
                MakePhongIllustrationProperties(np.array([0.80, 0.75, 0.62, 1.0]))
            )
            if proximity:
                box.set_proximity_properties(ProximityProperties())
            self.geometry_id = scene_graph.RegisterGeometry(self.source_id, self._frame_id, box)
        # At rest the outputs depend on nothing: Drake computes them once per context.
        depends = {self.nothing_ticket() if self._at_rest is not None else self.time_ticket()}
        self.DeclareAbstractOutputPort(
            "X_WP",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_pose,
            prerequisites_of_calc=depends,
        )
        self.DeclareAbstractOutputPort(
            "V_WP",
            lambda: AbstractValue.Make(SpatialVelocity.Zero()),
            self._calc_velocity,
            prerequisites_of_calc=depends,
        )
        self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: AbstractValue.Make(FramePoseVector()),
            self._calc_geometry,
            prerequisites_of_calc=depends,
        )

    @property
    def rest_pose(self) -> RigidTransform:
        """``X_WP0``: the plate's pose at rest (the centre of its motion)."""
        return RigidTransform(self._X_WP0)

    def _pose(self, context: Context) -> tuple[RigidTransform, SpatialVelocity]:
        if self._at_rest is not None:
            return self._at_rest
        return plate_pose(context.get_time(), self._X_WP0, self._motion)

    def _calc_pose(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self._pose(context)[0])

    def _calc_velocity(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self._pose(context)[1])

    def _calc_geometry(self, context: Context, output: AbstractValue) -> None:
        poses = FramePoseVector()
        if self._frame_id is not None:
            poses.set_value(self._frame_id, self.get_output_port(0).Eval(context))
        output.set_value(poses)


#: The zero vector a ``PlateFollower`` gives for a plate that does not turn or move (read
#: only; compare with ``is`` to skip the terms of the plate's motion).
ZERO_3 = np.zeros(3)
ZERO_3.flags.writeable = False


class PlateFollower(LeafSystem):
    """A system that follows the plate: the optional inputs ``X_WP`` (RigidTransform) and
    ``V_WP`` (SpatialVelocity, in W) -- left unconnected, the plate stands still at the
    pose given to the constructor -- and ``_plate(context)``, the plate's ``(R_WP, p_WP,
    w_WP, v_WP)`` as arrays, with ``ZERO_3`` for a zero velocity.

    ``_plate`` is a cache entry that depends on the two inputs only: a plate at rest (a
    ``PlateMotion`` at rest depends on nothing) is read once per context, not each tick.
    """

    def __init__(self, X_WP: RigidTransform) -> None:
        super().__init__()
        self._X_WP = RigidTransform(X_WP)
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WP", AbstractValue.Make(RigidTransform())
        )
        self._velocity_port = self.DeclareAbstractInputPort(
            "V_WP", AbstractValue.Make(SpatialVelocity.Zero())
        )
        at_rest = (self._X_WP.rotation().matrix().copy(), self._X_WP.translation().copy())
        self._at_rest = at_rest
        self._plate_entry = self.DeclareCacheEntry(
            description="plate kinematics",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make((at_rest[0], at_rest[1], ZERO_3, ZERO_3)).Clone,
                calc=self._calc_plate,
            ),
            prerequisites_of_calc={
                self.input_port_ticket(self._pose_port.get_index()),
                self.input_port_ticket(self._velocity_port.get_index()),
            },
        )

    @property
    def X_WP(self) -> RigidTransform:
        """The plate's pose when the ``X_WP`` input is not connected."""
        return RigidTransform(self._X_WP)

    def _calc_plate(self, context: Context, value: AbstractValue) -> None:
        R_WP, p_WP = self._at_rest
        w_WP = v_WP = ZERO_3
        if self._pose_port.HasValue(context):
            X_WP = self._pose_port.Eval(context)
            R_WP, p_WP = X_WP.rotation().matrix(), X_WP.translation()
        if self._velocity_port.HasValue(context):
            V_WP = self._velocity_port.Eval(context)
            w, v = V_WP.rotational(), V_WP.translational()
            if w.any():
                w_WP = w
            if v.any():
                v_WP = v
        value.set_value((R_WP, p_WP, w_WP, v_WP))

    def _plate(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self._plate_entry.Eval(context)


def write_contact_reference(
    R_WP: np.ndarray,
    p_WP: np.ndarray,
    w_WP: np.ndarray,
    v_WP: np.ndarray,
    p_PC: tuple[float, float],
    v_PC: tuple[float, float],
    t_PC: tuple[float, float],
    out: np.ndarray,
) -> None:
    """Writes ``[p_WC, v_WC, x_C, y_C, z_C]`` into ``out`` (15,) for a point on the plate
    at ``p_PC`` (x, y) [m] moving at ``v_PC`` [m/s] with the unit tangent ``t_PC``, all in
    P, on the plate at ``(R_WP, p_WP)`` moving with ``(w_WP, v_WP)`` (``ZERO_3``: not).

    ``p_WC = p_WP + R_WP p_PC``; ``v_WC = v_WP + w_WP x (R_WP p_PC) + R_WP v_PC``;
    x_C = R_WP (tx, ty, 0), y_C = R_WP (-ty, tx, 0) (z x x), z_C = R_WP (0, 0, 1). One
    compiled call (``_fast_kernels.contact_reference``): this runs every tick."""
    x, y = p_PC
    vx, vy = v_PC
    tx, ty = t_PC
    _fast_kernels.contact_reference(
        R_WP, p_WP, w_WP, v_WP, x, y, vx, vy, tx, ty, w_WP is not ZERO_3, out
    )
