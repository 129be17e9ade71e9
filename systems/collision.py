"""Collision avoidance as rows of the QP: velocity dampers on signed distances.

Notation (Drake monogram, SI units): W world; for a pair of geometries (A, B) with
signed distance ``d`` [m] (negative when they overlap), ``Ca`` and ``Cb`` their witness
points (on A and on B) and ``n = nhat_BA_W`` the unit direction in W along which ``d``
grows fastest when A moves (from B towards A). Then

    d' = n^T (v_WCa - v_WCb) = n^T (J_WCa - J_WCb) qdot + n^T (u_WCa - u_WCb)

with ``J_WC`` [m/rad] the translational Jacobian of a witness point fixed on an arm link
(zero on anything else) and ``u_WC`` [m/s] the velocity of a witness point fixed on a
moving obstacle or plate, ``u_WC = v_WO + w_WO x (p_WC - p_WO)`` (zero on the arm: its
velocity is the decision). The velocity damper of Faverjon and Tournassoud (as NEO uses
it) keeps ``d`` above the safety distance ``d_s``::

    n^T (J_WCa - J_WCb) qdot + nu_c >= -gain (d - d_s) - n^T (u_WCa - u_WCb)

one row per pair within the influence distance, each with its slack ``nu_c`` [m/s]
weighted above tracking's, so that when the rows and the curve conflict the arm stays
apart and the tracking error shows it.

``CollisionEvaluator`` computes, once per tick and through its ports, the pairs within
the influence distance from SceneGraph's ``QueryObject``
(``ComputeSignedDistancePairwiseClosestPoints(influence_distance)``: the broad phase culls
every pair farther apart, so a tick with nothing near costs one broad-phase pass), drops
the pairs that are not checked (adjacent links, the gripper against the plate, ...), and
publishes a ``CollisionState``: each pair's distance, its row's gradient
``n^T (J_WCa - J_WCb)`` and the obstacle-velocity term, closest first.
``CollisionRows`` is the block of rows of ``systems.qp_terms``: a fixed number of rows
(``max_rows``) so that the stacked QP keeps its size; rows without a pair are
``0 qdot + nu_c >= -inf``, trivially satisfied.
"""

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    GeometryId,
    GeometrySet,
    QueryObject,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from redres.systems.checks import check_nonnegative, check_positive
from redres.systems.qp_terms import ConstraintRows

__all__ = [
    "COLLISION_LOG_NAMES",
    "CollisionEvaluator",
    "CollisionParameters",
    "CollisionPairs",
    "CollisionRows",
    "CollisionState",
]


@dataclass
class CollisionParameters:
    """Collision avoidance (the ``controller.collision`` section). Distances are
    monitored and reported whenever the diagram has something to check (obstacles,
    ``self_collision`` or ``plate``); ``enabled`` adds the rows to the QP."""

    enabled: bool = True  # the rows in the QP (else: distances monitored only)
    influence_distance: float = 0.10  # [m] pairs closer than this get a row
    safety_distance: float = 0.02  # [m] the distance the rows keep
    gain: float = 1.0  # [1/s] how fast a pair may close in on the safety distance
    self_collision: bool = False  # the arm's non-adjacent links against each other
    # The arm against the plate (the links in plate_excluded_links, by default the
    # gripper -- the end effector's body and every body welded to it -- excluded).
    plate: bool = False
    plate_excluded_links: list[str] = field(default_factory=list)
    # Links this many joints apart or fewer are not checked against each other (1: a
    # link and its parent; bodies welded together are one link). 2 by default: the PR2
    # model's primitives two joints apart (about its wrist, elbow and shoulder) are
    # within a few centimetres of each other in ordinary postures.
    adjacent_links: int = 2
    # Pairs never checked, by link or obstacle name (e.g. [[l_shoulder_pan_link,
    # l_upper_arm_roll_link]]).
    excluded_pairs: list[list[str]] = field(default_factory=list)
    # The rows' number, fixed so that the QP keeps its size: the closest pairs get one.
    max_rows: int = 8
    # [s^2/m^2] the slacks' weight, above tracking's w1 (1e7): when the rows and the
    # curve conflict, the curve gives.
    slack_weight: float = 1e9

    def validate(self, prefix: str = "controller.collision") -> None:
        """Raises ValueError naming the first field out of range."""
        check_positive(self.influence_distance, f"{prefix}.influence_distance")
        check_nonnegative(self.safety_distance, f"{prefix}.safety_distance")
        if not self.safety_distance < self.influence_distance:
            raise ValueError(
                f"{prefix}.safety_distance = {self.safety_distance}: must be < "
                f"influence_distance ({self.influence_distance} m)"
            )
        check_positive(self.gain, f"{prefix}.gain")
        check_positive(self.slack_weight, f"{prefix}.slack_weight")
        if not isinstance(self.max_rows, int) or self.max_rows < 1:
            raise ValueError(f"{prefix}.max_rows = {self.max_rows}: must be an integer >= 1")
        if not isinstance(self.adjacent_links, int) or self.adjacent_links < 0:
            raise ValueError(
                f"{prefix}.adjacent_links = {self.adjacent_links}: must be an integer >= 0"
            )
        for i, pair in enumerate(self.excluded_pairs):
            if len(pair) != 2 or not all(isinstance(name, str) for name in pair):
                raise ValueError(
                    f"{prefix}.excluded_pairs[{i}] = {pair}: must be two link or obstacle names"
                )


@dataclass(slots=True)
class CollisionState:
    """The pairs within the influence distance at one tick, closest first.

    Attributes:
      distance: signed distances d [m] (k,).
      gradient: ``n^T (J_WCa - J_WCb)`` [m/rad] (r, n), for the r = min(k, max_rows)
        closest pairs (those that get a row): d' = gradient qdot + velocity.
      velocity: ``n^T (u_WCa - u_WCb)`` [m/s] (r,): what the obstacles' (or the
        plate's) own motion adds to d'.
      names: (A, B) per pair: link, obstacle or "plate" names.
      groups: per pair, what it is reported under: the obstacle's name, "plate" or "self".
      p_WCa, p_WCb: the witness points in W [m] (k, 3).
      ids: (id_A, id_B) per pair, SceneGraph's GeometryIds.
      valid: False when the positions were not finite (no pairs).
    """

    distance: np.ndarray
    gradient: np.ndarray
    velocity: np.ndarray
    names: list[tuple[str, str]]
    groups: list[str]
    p_WCa: np.ndarray
    p_WCb: np.ndarray
    ids: list[tuple[GeometryId, GeometryId]] = field(default_factory=list)
    valid: bool = True

    @classmethod
    def empty(cls, num_joints: int, valid: bool = True) -> "CollisionState":
        return cls(
            np.zeros(0), np.zeros((0, num_joints)), np.zeros(0), [], [],
            np.zeros((0, 3)), np.zeros((0, 3)), [], valid,
        )  # fmt: skip

    @property
    def num_pairs(self) -> int:
        return int(self.distance.size)

    @property
    def min_distance(self) -> float:
        """[m]; inf when no pair is within the influence distance."""
        return float(self.distance[0]) if self.distance.size else math.inf


# --------------------------------------------------------------------- the scene
@dataclass(frozen=True)
class _Geometry:
    """What a geometry is: ``kind`` "arm" (on a moving link), "robot" (on a body welded
    to W: the arm's base, a torso), "obstacle", "plate"; ``label`` its link's or
    obstacle's name; ``link`` its link group (bodies welded together), -1 off the arm."""

    kind: str
    label: str
    body: int = -1
    link: int = -1
    obstacle: int = -1
    X_BG: RigidTransform | None = None  # its pose in its body (arm) or frame


def _link_groups(plant: MultibodyPlant) -> tuple[dict[int, int], dict[int, set[int]]]:
    """Each body's link group (bodies welded together share one: the group of its
    lowest body index) and the groups joined by a (non-weld) joint."""
    group = {}
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if i not in group:
            welded = [int(b.index()) for b in plant.GetBodiesWeldedTo(body)]
            for j in welded:
                group[j] = min(welded)
    neighbours: dict[int, set[int]] = {g: set() for g in group.values()}
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        a = group[int(joint.parent_body().index())]
        b = group[int(joint.child_body().index())]
        if a != b:
            neighbours[a].add(b)
            neighbours[b].add(a)
    return group, neighbours


def _hops(neighbours: dict[int, set[int]], start: int) -> dict[int, int]:
    """Joints between link group ``start`` and every other (breadth first)."""
    hops = {start: 0}
    queue = deque([start])
    while queue:
        g = queue.popleft()
        for h in neighbours[g]:
            if h not in hops:
                hops[h] = hops[g] + 1
                queue.append(h)
    return hops


class CollisionPairs:
    """Which geometry pairs of a scene are checked, and what each geometry is.

    Built once from the finalized ``plant`` (registered with ``scene_graph``), the
    obstacles' GeometryIds (in the order of the ``V_WO`` input) and names, and the
    plate's GeometryIds. It also tells ``scene_graph`` never to compute the pairs that
    concern no arm link (an obstacle against the torso, the plate or another obstacle),
    so that its broad phase drops them; every other choice is made here, on the pairs
    the query returns, so that the dynamic plant's own contact is left as it was. The
    checked pairs that SceneGraph filters (a description's own collision filter groups,
    e.g. the PR2 model's self-collision filter; with ``plant_contact``, every pair of an
    obstacle or the plate) are queried one by one (``explicit_pairs``), after a cull on
    bounding spheres.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        params: CollisionParameters,
        end_effector_body: str | None = None,
        obstacle_ids: Sequence[GeometryId] = (),
        obstacle_names: Sequence[str] = (),
        plate_ids: Sequence[GeometryId] = (),
        plant_contact: bool = False,
    ) -> None:
        """``plant_contact``: the plant computes contact from ``scene_graph`` (a discrete
        plant in the diagram). It cannot take contact with geometry it does not own, so
        the obstacles and the plate are then filtered against every geometry in
        SceneGraph and their checked pairs queried one by one."""
        inspector = scene_graph.model_inspector()
        group, neighbours = _link_groups(plant)
        geometries = _collect_geometries(
            plant, inspector, group, obstacle_ids, obstacle_names, list(plate_ids)
        )
        self.geometries = geometries
        # The plate's excluded links: named, or the end effector's body and its welds.
        excluded_links = set(params.plate_excluded_links)
        if not excluded_links and end_effector_body is not None:
            body = plant.GetBodyByName(end_effector_body)
            excluded_links = {b.name() for b in plant.GetBodiesWeldedTo(body)}
        excluded = {frozenset(p) for p in params.excluded_pairs}
        hops = {g: _hops(neighbours, g) for g in set(group.values())}
        self._groups: dict[tuple[GeometryId, GeometryId], str] = {}
        ids = list(geometries)
        for a_index, a_id in enumerate(ids):
            for b_id in ids[a_index + 1 :]:
                g = self._pair_group(
                    geometries[a_id], geometries[b_id], params, excluded_links, excluded, hops
                )
                if g is not None:
                    self._groups[(a_id, b_id)] = g
                    self._groups[(b_id, a_id)] = g
        _filter_movable(scene_graph, geometries, plant_contact)
        # The checked pairs SceneGraph filters, and each geometry's bounding radius [m]
        # about its own origin.
        self.explicit_pairs = [
            (a, b) for (a, b) in self._groups if a < b and inspector.CollisionFiltered(a, b)
        ]
        self.bounding_radius = {
            gid: _bounding_radius(inspector.GetShape(gid)) for gid in geometries
        }
        # The arm's reach (a sphere holding it at every configuration): the evaluator
        # skips SceneGraph's query when every obstacle is beyond it and nothing else is
        # checked (``obstacles_only``).
        self.reach = _reach_sphere(plant, geometries, self.bounding_radius)
        self.obstacles_only = all(g not in ("plate", "self") for g in self._groups.values())
        self.obstacle_radius = [self.bounding_radius[gid] for gid in obstacle_ids]
        self.obstacle_names = list(obstacle_names)
        self._plate = params.plate and bool(plate_ids)
        self._self = params.self_collision
        self.labels = sorted({g.label for g in geometries.values()})

    @staticmethod
    def _pair_group(a, b, params, plate_excluded, excluded, hops) -> str | None:
        if a.kind != "arm" and b.kind != "arm":
            return None
        if frozenset((a.label, b.label)) in excluded:
            return None
        if a.kind == "arm" and b.kind == "arm" or {a.kind, b.kind} == {"arm", "robot"}:
            if not params.self_collision or a.link == b.link:
                return None
            if hops[a.link].get(b.link, math.inf) <= params.adjacent_links:
                return None
            return "self"
        other, arm = (b, a) if a.kind == "arm" else (a, b)
        if other.kind == "obstacle":
            return other.label
        if other.kind == "plate":
            if not params.plate or arm.label in plate_excluded:
                return None
            return "plate"
        return None

    def group(self, id_A: GeometryId, id_B: GeometryId) -> str | None:
        """What the pair is reported under (an obstacle's name, "plate", "self"), or None
        when it is not checked."""
        return self._groups.get((id_A, id_B))

    @property
    def report_groups(self) -> list[str]:
        """The groups reported: every obstacle, then "plate" (``params.plate``, with a
        plate geometry) and "self" (``params.self_collision``) -- from the parameters
        alone, so that a run's log columns are known before its diagram is built
        (``collision_log_names``)."""
        return collision_report_groups(self.obstacle_names, self._plate, self._self)


def _collect_geometries(
    plant: MultibodyPlant, inspector, group, obstacle_ids, obstacle_names, plate_ids: list
) -> dict[GeometryId, _Geometry]:
    """Every collision geometry the evaluator knows: the plant's bodies' (those welded to
    the world "robot", the others "arm"; the plate's left out), then the obstacles and
    the plate, each with its pose in its frame."""
    fixed = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    geometries: dict[GeometryId, _Geometry] = {}
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        kind = "robot" if i in fixed else "arm"
        for gid in plant.GetCollisionGeometriesForBody(body):
            if gid in plate_ids:
                continue
            geometries[gid] = _Geometry(
                kind, body.name(), i, group[i], -1, inspector.GetPoseInFrame(gid)
            )
    for k, (gid, name) in enumerate(zip(obstacle_ids, obstacle_names, strict=True)):
        geometries[gid] = _Geometry("obstacle", name, obstacle=k, X_BG=_frame_pose(inspector, gid))
    for gid in plate_ids:
        geometries[gid] = _Geometry("plate", "plate", X_BG=_frame_pose(inspector, gid))
    return geometries


def _filter_movable(scene_graph: SceneGraph, geometries: dict, plant_contact: bool) -> None:
    """SceneGraph never checks the obstacles and the plate against anything but the
    arm's links (with ``plant_contact``, against nothing: their pairs are queried one by
    one, since the plant cannot take contact with geometry it does not own)."""
    not_arm = [gid for gid, g in geometries.items() if g.kind != "arm"]
    movable = [gid for gid, g in geometries.items() if g.kind in ("obstacle", "plate")]
    if movable:
        others = list(geometries) if plant_contact else not_arm
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(GeometrySet(movable), GeometrySet(others))
        )


def _geometry_tables(plant: MultibodyPlant, pairs: CollisionPairs):
    """Per geometry: its body's frame and its pose in it as ``(R_BG, p_BG)`` (the arm's),
    and F's origin in G, p_GFo [m] (the obstacles', the plate's)."""
    X_BG = {
        gid: (g.X_BG.rotation().matrix(), np.asarray(g.X_BG.translation()))
        for gid, g in pairs.geometries.items()
        if g.kind == "arm"
    }
    body_frames = {
        gid: plant.get_body(BodyIndex(g.body)).body_frame()
        for gid, g in pairs.geometries.items()
        if g.kind == "arm"
    }
    p_GFo = {
        gid: g.X_BG.inverse().translation()
        for gid, g in pairs.geometries.items()
        if g.kind in ("obstacle", "plate")
    }
    return X_BG, body_frames, p_GFo


def _reach_sphere(plant: MultibodyPlant, geometries: dict, radius: dict):
    """``(p_WA, R)``: a sphere in W holding every arm geometry at every configuration of
    a serial chain of revolute joints -- centred on the first joint's origin (fixed: its
    parent is welded to W), its radius the joint-to-joint lengths along the chain, then
    the geometry's centre from its link's joint and its bounding radius. None when the
    moving joints are not such a chain."""
    group, _ = _link_groups(plant)
    fixed = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
    joints = [j for j in joints if j.num_positions() > 0]
    if not joints or any(j.num_positions() != 1 or "revolute" not in j.type_name() for j in joints):
        return None
    by_parent = {group[int(j.parent_body().index())]: j for j in joints}
    if len(by_parent) != len(joints):
        return None  # a branch: not a serial chain
    first = [j for j in joints if int(j.parent_body().index()) in fixed]
    if len(first) != 1:
        return None
    context = plant.CreateDefaultContext()

    def p_W(frame) -> np.ndarray:
        return np.asarray(frame.CalcPoseInWorld(context).translation())

    p_WA = p_W(first[0].frame_on_parent())
    reach = {}  # link group (a joint's child) -> (the joint's origin in W, reach to it)
    joint, length = first[0], 0.0
    while joint is not None:
        origin = p_W(joint.frame_on_child())
        child = group[int(joint.child_body().index())]
        reach[child] = (origin, length)
        joint = by_parent.get(child)
        if joint is not None:
            length += float(np.linalg.norm(p_W(joint.frame_on_parent()) - origin))
    R = 0.0
    for gid, g in geometries.items():
        if g.kind != "arm":
            continue
        if g.link not in reach:
            return None
        origin, length = reach[g.link]
        X_WB = plant.get_body(BodyIndex(g.body)).body_frame().CalcPoseInWorld(context)
        p_WG = np.asarray(X_WB.multiply(g.X_BG.translation()))
        R = max(R, length + float(np.linalg.norm(p_WG - origin)) + radius[gid])
    return p_WA, R


def _bounding_radius(shape) -> float:
    """The radius [m] of a sphere about the shape's origin holding it (inf: unknown)."""
    offset = 0.0
    if isinstance(shape, Sphere):
        return offset + shape.radius()
    if isinstance(shape, Box):
        return offset + 0.5 * float(np.linalg.norm(shape.size()))
    if isinstance(shape, Cylinder):
        return offset + math.hypot(shape.radius(), 0.5 * shape.length())
    if isinstance(shape, Capsule):
        return offset + shape.radius() + 0.5 * shape.length()
    return math.inf


def _frame_pose(inspector, gid: GeometryId) -> RigidTransform:
    return inspector.GetPoseInFrame(gid)


def collision_report_groups(obstacle_names, plate: bool, self_collision: bool) -> list[str]:
    """The report groups: the obstacles' names, then "plate" and "self" when checked."""
    return list(obstacle_names) + ["plate"] * bool(plate) + ["self"] * bool(self_collision)


def collision_log_names(groups: Sequence[str]) -> list[str]:
    """The CollisionEvaluator's ``collision`` output entries for these report groups."""
    names = list(COLLISION_LOG_NAMES)
    for g in groups:
        names += [f"min_{g}", f"min_{g}_a", f"min_{g}_b"]
    return names


#: The entries of the CollisionEvaluator's ``collision`` output, before one minimum
#: distance per report group (``CollisionEvaluator.log_names``).
COLLISION_LOG_NAMES = (
    "min_distance",  # [m] the closest checked pair's signed distance (inf: none within reach)
    "min_pair_a",  # the closest pair's names, as indices of CollisionEvaluator.labels
    "min_pair_b",
    "pairs",  # how many pairs are within the influence distance
    "rows",  # how many of them get a row (at most max_rows)
)


class CollisionEvaluator(LeafSystem):
    """The checked pairs within the influence distance, once per tick.

    .. pydrake_system::

        name: CollisionEvaluator
        input_ports:
        - position
        - query_object
        - V_WO (optional)
        - X_WO (optional)
        - V_WP (optional)
        output_ports:
        - collision_state
        - collision

    ``position``: the arm's q [rad] (n; the plant's whole q with ``whole_positions``),
    the positions SceneGraph's poses were computed from. ``query_object``: SceneGraph's
    QueryObject. ``V_WO``: a list of SpatialVelocity (in W), one per obstacle
    (unconnected: obstacles at rest).
    ``X_WO``: their poses (a list of RigidTransform), for a cull before SceneGraph's
    query: when every obstacle is beyond the arm's reach (``CollisionPairs.reach``) and
    nothing else is checked, SceneGraph is not asked (unconnected: always asked).
    ``V_WP``: the plate's SpatialVelocity (unconnected: at rest). ``collision_state``: a
    ``CollisionState`` (abstract value) for the QP's ``CollisionRows``. ``collision``:
    ``log_names`` -- COLLISION_LOG_NAMES, then per report group its minimum distance
    [m] (inf: none within the influence distance) and that pair's names (indices of
    ``labels``, -1: none), for the loggers and the summary.

    The witness points' Jacobians are computed with the plant in a plant Context held
    in this system's Context (abstract state, used as scratch: set from ``position``
    each time before it is read).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        pairs: CollisionPairs,
        params: CollisionParameters,
        position_indices: Sequence[int] | None = None,
        velocity_indices: Sequence[int] | None = None,
        origin_bounds: Sequence[tuple[np.ndarray, float]] | None = None,
        whole_positions: bool = False,
    ) -> None:
        """``position_indices``, ``velocity_indices``: where the arm's q and qdot sit in
        the plant's (None: the plant's own, in order). ``whole_positions``: the
        ``position`` input carries the plant's whole q (``plant.num_positions()``), set as
        it is (the gradients still the arm's, at ``velocity_indices``).

        ``origin_bounds``: per obstacle, a ball ``(p_WO0 [m], r [m])`` its frame's
        origin never leaves (what the ``X_WO`` input will carry stays in it, e.g.
        ``ObstacleSource.origin_bounds``). When every obstacle is beyond the arm's reach
        wherever it is in its ball and nothing else is checked, no pair can ever come
        near: the outputs then depend on nothing (Drake computes them once per Context)
        and publish that no pair is near -- a run with obstacles far away costs its
        controller about what a run without any does."""
        super().__init__()
        self._plant = plant
        self._pairs = pairs
        self._influence = float(params.influence_distance)
        self._max_rows = int(params.max_rows)
        n = plant.num_positions() if position_indices is None else len(position_indices)
        if whole_positions and velocity_indices is not None:
            n = len(velocity_indices)
        self.num_joints = n
        self._q_index = np.arange(n) if position_indices is None else np.asarray(position_indices)
        self._v_index = np.arange(n) if velocity_indices is None else np.asarray(velocity_indices)
        self._whole_positions = bool(whole_positions)
        self._num_obstacles = len(pairs.obstacle_names)
        self.labels = pairs.labels
        self._label_index = {name: i for i, name in enumerate(self.labels)}
        self.report_groups = pairs.report_groups
        self.log_names = collision_log_names(self.report_groups)
        self._group_index = {
            g: len(COLLISION_LOG_NAMES) + 3 * i for i, g in enumerate(self.report_groups)
        }
        self._nothing, self._nothing_log = self._nothing_near(n)
        self._v_identity = bool(
            self._v_index.size == plant.num_velocities()
            and np.array_equal(self._v_index, np.arange(plant.num_velocities()))
        )
        self._world_frame = plant.world_frame()
        self._X_BG, self._body_frames, self._p_GFo = _geometry_tables(plant, pairs)
        self._position_port = self.DeclareVectorInputPort(
            "position", plant.num_positions() if whole_positions else n
        )
        self._query_port = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self._obstacle_port = self.DeclareAbstractInputPort(
            "V_WO", AbstractValue.Make([SpatialVelocity.Zero()])
        )
        self._obstacle_pose_port = self.DeclareAbstractInputPort(
            "X_WO", AbstractValue.Make([RigidTransform()])
        )
        # The broad phase before the broad phase: obstacles all beyond the arm's reach,
        # nothing else checked -- SceneGraph is not asked (nor its poses updated).
        self._cull = pairs.reach is not None and pairs.obstacles_only and self._num_obstacles > 0
        if self._cull:
            self._p_WA, reach = pairs.reach
            self._clearance = reach + np.asarray(pairs.obstacle_radius) + self._influence
        self._plate_port = self.DeclareAbstractInputPort(
            "V_WP", AbstractValue.Make(SpatialVelocity.Zero())
        )
        self._scratch = self.DeclareAbstractState(AbstractValue.Make(plant.CreateDefaultContext()))
        self.never_near = bool(self._cull and origin_bounds is not None) and all(
            float(np.linalg.norm(np.asarray(p) - self._p_WA)) > clearance + r
            for (p, r), clearance in zip(origin_bounds, self._clearance, strict=True)
        )
        self._declare_outputs(n)

    def _nothing_near(self, n: int) -> tuple[CollisionState, np.ndarray]:
        """What a tick with no pair within reach publishes: the state (read only, shared
        by every Context: a value, not a state) and the log's row."""
        nothing = CollisionState.empty(n)
        for array in (nothing.distance, nothing.gradient, nothing.velocity):
            array.flags.writeable = False
        log = np.full(len(self.log_names), -1.0)
        log[0] = np.inf
        log[3:5] = 0.0
        for j in self._group_index.values():
            log[j] = np.inf
        return nothing, log

    def _declare_outputs(self, n: int) -> None:
        """``collision_state`` and ``collision``: computed each tick, or, when no pair can
        ever come near (``never_near``), the constant ``_nothing_near`` outputs that depend
        on nothing (Drake computes them once per Context)."""
        if self.never_near:
            nothing = {self.nothing_ticket()}
            self._state_port = self.DeclareAbstractOutputPort(
                "collision_state",
                lambda: AbstractValue.Make(CollisionState.empty(n)),
                lambda context, output: output.set_value(self._nothing),
                prerequisites_of_calc=nothing,
            )
            self.DeclareVectorOutputPort(
                "collision",
                len(self.log_names),
                lambda context, output: output.SetFromVector(self._nothing_log),
                prerequisites_of_calc=nothing,
            )
            return
        self._state_port = self.DeclareAbstractOutputPort(
            "collision_state",
            lambda: AbstractValue.Make(CollisionState.empty(n)),
            self._calc_state,
        )
        self.DeclareVectorOutputPort("collision", len(self.log_names), self._calc_log)

    def _all_far(self, X_WO: Sequence[RigidTransform]) -> bool:
        """Every obstacle beyond the arm's reach by its radius and the influence
        distance (``CollisionPairs.reach``)."""
        for X, clearance in zip(X_WO, self._clearance, strict=True):
            d = X.translation() - self._p_WA
            if d @ d <= clearance * clearance:
                return False
        return True

    @property
    def pairs(self) -> CollisionPairs:
        return self._pairs

    def _calc_state(self, context: Context, output: AbstractValue) -> None:
        q = self._position_port.Eval(context)
        n = self.num_joints
        if not math.isfinite(q @ q):
            output.set_value(CollisionState.empty(n, valid=False))
            return
        if self._cull and self._obstacle_pose_port.HasValue(context):
            if self._all_far(self._obstacle_pose_port.Eval(context)):
                output.set_value(self._nothing)
                return
        query = self._query_port.Eval(context)
        found = []
        group_of = self._pairs.group
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._influence):
            g = group_of(pair.id_A, pair.id_B)
            if g is not None and math.isfinite(pair.distance):
                found.append((pair.distance, g, pair))
        radius = self._pairs.bounding_radius
        for a, b in self._pairs.explicit_pairs:
            p_WA = query.GetPoseInWorld(a).translation()
            p_WB = query.GetPoseInWorld(b).translation()
            gap = float(np.linalg.norm(p_WA - p_WB)) - radius[a] - radius[b]
            if gap > self._influence:
                continue
            pair = query.ComputeSignedDistancePairClosestPoints(a, b)
            if pair.distance <= self._influence and math.isfinite(pair.distance):
                found.append((pair.distance, group_of(a, b), pair))
        if not found:
            output.set_value(self._nothing)
            return
        found.sort(key=lambda item: item[0])
        plant = self._plant
        plant_context = context.get_abstract_state(self._scratch).get_value()
        if self._whole_positions:
            plant.SetPositions(plant_context, q)
        else:
            q_full = plant.GetPositions(plant_context)
            q_full[self._q_index] = q
            plant.SetPositions(plant_context, q_full)
        k = len(found)
        r = min(k, self._max_rows)  # the pairs that get a row: their gradients
        distance = np.empty(k)
        gradient = np.zeros((r, n))
        velocity = np.zeros(r)
        p_WCa = np.empty((k, 3))
        p_WCb = np.empty((k, 3))
        names, groups, ids = [], [], []
        geometries = self._pairs.geometries
        frames = self._body_frames
        world = self._world_frame
        kV = JacobianWrtVariable.kV
        # None: the plant's velocities are the arm's, in order (no column to pick).
        v_index = None if self._v_identity else self._v_index
        V_WO = None
        if self._num_obstacles and self._obstacle_port.HasValue(context):
            V_WO = self._obstacle_port.Eval(context)
        V_WP = self._plate_port.Eval(context) if self._plate_port.HasValue(context) else None
        for i, (d, g, pair) in enumerate(found):
            distance[i] = d
            a, b = geometries[pair.id_A], geometries[pair.id_B]
            row = i < r
            nhat = np.asarray(pair.nhat_BA_W) if row else None
            for sign, geometry, gid, p_GC, p_WC in (
                (1.0, a, pair.id_A, pair.p_ACa, p_WCa[i]),
                (-1.0, b, pair.id_B, pair.p_BCb, p_WCb[i]),
            ):
                X_WG = query.GetPoseInWorld(gid)
                p_WC[:] = X_WG.multiply(p_GC)
                if not row:
                    continue
                if geometry.kind == "arm":
                    R_BG, p_BG = self._X_BG[gid]
                    J = plant.CalcJacobianTranslationalVelocity(
                        plant_context, kV, frames[gid], R_BG @ p_GC + p_BG, world, world
                    )
                    if v_index is not None:
                        J = J[:, v_index]
                    gradient[i] += sign * (nhat @ J)
                    continue
                V = None
                if geometry.kind == "obstacle" and V_WO is not None:
                    V = V_WO[geometry.obstacle]
                elif geometry.kind == "plate" and V_WP is not None:
                    V = V_WP
                if V is not None:
                    # The velocity of the point of the frame F at Ca (or Cb):
                    # u = v_WFo + w_WF x (p_WC - p_WFo), the cross product written out.
                    w = V.rotational()
                    x, y, z = p_WC - X_WG.multiply(self._p_GFo[gid])
                    u = V.translational() + np.array(
                        (w[1] * z - w[2] * y, w[2] * x - w[0] * z, w[0] * y - w[1] * x)
                    )
                    velocity[i] += sign * (nhat @ u)
            names.append((a.label, b.label))
            groups.append(g)
            ids.append((pair.id_A, pair.id_B))
        output.set_value(
            CollisionState(distance, gradient, velocity, names, groups, p_WCa, p_WCb, ids)
        )

    def _calc_log(self, context: Context, output: BasicVector) -> None:
        state: CollisionState = self._state_port.Eval(context)
        if not state.num_pairs:
            output.SetFromVector(self._nothing_log)
            return
        v = self._nothing_log.copy()
        v[3] = state.num_pairs
        v[4] = min(state.num_pairs, self._max_rows)
        labels = self._label_index
        # Closest first: each group's first pair is its closest.
        for i, (d, g) in enumerate(zip(state.distance, state.groups, strict=True)):
            j = self._group_index[g]
            if v[j] == np.inf:
                a, b = state.names[i]
                v[j : j + 3] = d, labels[a], labels[b]
        if state.num_pairs:
            a, b = state.names[0]
            v[0:3] = state.distance[0], labels[a], labels[b]
        output.SetFromVector(v)


class CollisionRows(ConstraintRows):
    """One velocity damper per pair, closest first, at most ``size`` of them:
    ``n^T (J_WCa - J_WCb) qdot + nu_c >= -gain (d - d_s) - n^T (u_WCa - u_WCb)``
    (module docstring). The rows beyond the pairs are ``0 qdot + nu_c >= -inf``.

    ``fill`` reads ``state.collision`` (a ``CollisionState``; None: no pairs).
    """

    def __init__(
        self,
        gain: float,
        safety_distance: float,
        slack_weight: float,
        max_rows: int,
        active_status: str | None = None,
    ) -> None:
        self.gain = gain  # [1/s]
        self.safety_distance = safety_distance  # [m]
        self.slack_weight = slack_weight
        self.size = max_rows
        self.active_status = active_status

    @classmethod
    def from_parameters(cls, params: CollisionParameters, active_status: str | None = None):
        return cls(
            params.gain, params.safety_distance, params.slack_weight, params.max_rows,
            active_status,
        )  # fmt: skip

    def fill(self, state, dt, A, lower, upper) -> None:
        A[:] = 0.0
        lower[:] = -np.inf
        upper[:] = np.inf
        collision = state.collision
        if collision is None or not len(collision.velocity):
            return
        k = min(len(collision.velocity), self.size)
        A[:k] = collision.gradient[:k]
        lower[:k] = (
            -self.gain * (collision.distance[:k] - self.safety_distance) - collision.velocity[:k]
        )
