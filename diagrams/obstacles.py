"""The obstacles and the collision evaluator of a tracing diagram, and the ``collision``
section of its summary.

Wiring (``AddObstaclesAndCollision``)::

    obstacle_source --geometry_pose--> scene_graph --query--> collision_evaluator
    obstacle_source --V_WO--> collision_evaluator; arm --position--> collision_evaluator
    plate_motion --V_WP--> collision_evaluator (controller.collision.plate)
    collision_evaluator --collision_state--> task_qp_controller (when it has the rows)
"""

import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from redres.diagrams.config import Config, ConfigError
from redres.diagrams.drawing import reference_polyline
from redres.systems.collision import (
    CollisionEvaluator,
    CollisionPairs,
    collision_log_names,
    collision_report_groups,
)
from redres.systems.obstacles import ObstacleSource, point_distances

__all__ = [
    "AddObstaclesAndCollision",
    "CollisionSummary",
    "check_obstacles_clear_of_curve",
    "has_collision",
    "log_names",
]


def has_collision(config: Config) -> bool:
    """Whether the diagram checks distances: obstacles, self-collision or the plate."""
    c = config.controller.collision
    return bool(config.obstacles) or c.self_collision or c.plate


def check_obstacles_clear_of_curve(config: Config, source: str = "configuration") -> None:
    """Raises ConfigError when an obstacle at its rest pose overlaps the reference curve
    on the plate at rest (the tool's contact points): the rows and the tracking would
    then conflict for good."""
    if not config.obstacles:
        return
    points = reference_polyline(config, 500)
    for i, obstacle in enumerate(config.obstacles):
        d = point_distances(obstacle, obstacle.X_WO0, points)
        k = int(np.argmin(d))
        if d[k] < 0.0:
            p = ", ".join(f"{v:.3f}" for v in points[:, k])
            raise ConfigError(
                f"{source}: obstacles[{i}].xyz = {list(obstacle.xyz)}: the {obstacle.shape} "
                f"{obstacle.name!r} overlaps the reference curve on the plate (at [{p}] m, "
                f"{-d[k]:.3f} m deep); move it off the curve"
            )


def log_names(config: Config) -> list[str] | None:
    """The columns of the ``collision`` signal a diagram of ``config`` logs (its
    ``collision_evaluator``'s ``log_names``); None when it has none."""
    if not has_collision(config):
        return None
    c = config.controller.collision
    names = [o.name for o in config.obstacles]
    return collision_log_names(collision_report_groups(names, c.plate, c.self_collision))


def AddObstaclesAndCollision(
    builder: DiagramBuilder, config: Config, arm, kin, controller=None, plate=None
) -> CollisionEvaluator:
    """The obstacles (``config.obstacles``, ``obstacle_source``) and the
    ``collision_evaluator``, wired to the arm's ``position`` and ``scene_graph`` (``arm``:
    the builders' ``ArmPorts``, its plant holding the collision shapes), to the
    controller when it has a ``collision_state`` input, and to ``plate`` (the
    ``PlateMotion``: its box a proximity geometry, its ``V_WP``) with
    ``controller.collision.plate``. ``kin``: the arm's kinematics (its joints' indices).
    Call before the diagram is built: it sets SceneGraph's collision filters."""
    params = config.controller.collision
    scene_graph = arm.scene_graph
    source = builder.AddNamedSystem(
        "obstacle_source", ObstacleSource(config.obstacles, scene_graph)
    )
    builder.Connect(
        source.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source.source_id)
    )
    plate_ids = []
    if params.plate and plate is not None and plate.geometry_id is not None:
        plate_ids.append(plate.geometry_id)
    frame_E = arm.plant.GetFrameByName(config.arm.end_effector_frame)
    pairs = CollisionPairs(
        arm.plant, scene_graph, params, frame_E.body().name(), source.geometry_ids,
        source.names, plate_ids, plant_contact=config.simulation.mode == "dynamic",
    )  # fmt: skip
    evaluator = builder.AddNamedSystem(
        "collision_evaluator",
        CollisionEvaluator(
            arm.plant, pairs, params, kin.position_indices, kin.velocity_indices,
            origin_bounds=source.origin_bounds,
        ),
    )  # fmt: skip
    builder.Connect(arm.position, evaluator.GetInputPort("position"))
    builder.Connect(scene_graph.get_query_output_port(), evaluator.GetInputPort("query_object"))
    builder.Connect(source.GetOutputPort("V_WO"), evaluator.GetInputPort("V_WO"))
    builder.Connect(source.GetOutputPort("X_WO"), evaluator.GetInputPort("X_WO"))
    if plate_ids:
        builder.Connect(plate.GetOutputPort("V_WP"), evaluator.GetInputPort("V_WP"))
    if controller is not None and controller.HasInputPort("collision_state"):
        builder.Connect(
            evaluator.GetOutputPort("collision_state"), controller.GetInputPort("collision_state")
        )
    if controller is not None and controller.HasInputPort("X_WO"):  # diffik_system's
        builder.Connect(source.GetOutputPort("X_WO"), controller.GetInputPort("X_WO"))
    return evaluator


class CollisionSummary:
    """The ``collision`` section of summary.json, from the logged ``collision`` signal
    (the CollisionEvaluator's ``log_names`` columns): ``min_distance_m``, ``min_pair``,
    ``active_rows_max``, ``below_safety_ticks`` (ticks whose closest pair was nearer
    than the safety distance) and ``per_obstacle`` (each obstacle, ``plate`` and
    ``self``: ``min_distance_m``, ``min_link``)."""

    def __init__(self, evaluator: CollisionEvaluator, safety_distance: float) -> None:
        self._labels = evaluator.labels
        self._names = evaluator.log_names
        self._groups = evaluator.report_groups
        self._safety = safety_distance
        self._min = math.inf
        self._pair = None
        self._rows = 0
        self._below = 0
        self._per = {g: (math.inf, None) for g in self._groups}

    def _label(self, index: float) -> str | None:
        return self._labels[int(index)] if index >= 0 else None

    def add(self, collision: np.ndarray) -> None:
        """A chunk of the logged signal (N, len(log_names))."""
        if collision.shape[0] == 0:
            return
        d = collision[:, 0]
        self._below += int(np.count_nonzero(d < self._safety))
        self._rows = max(self._rows, int(np.max(collision[:, 4])))
        i = int(np.argmin(d))
        if d[i] < self._min:
            self._min = float(d[i])
            self._pair = [self._label(collision[i, 1]), self._label(collision[i, 2])]
        for g in self._groups:
            j = self._names.index(f"min_{g}")
            k = int(np.argmin(collision[:, j]))
            if collision[k, j] < self._per[g][0]:
                a, b = self._label(collision[k, j + 1]), self._label(collision[k, j + 2])
                link = f"{a}, {b}" if g == "self" else (a if b == g else b)
                self._per[g] = (float(collision[k, j]), link)

    def to_json(self) -> dict:
        """inf (no pair ever within the influence distance) is written as None."""

        def finite(x):
            return x if math.isfinite(x) else None

        return {
            "min_distance_m": finite(self._min),
            "min_pair": self._pair,
            "active_rows_max": self._rows,
            "below_safety_ticks": self._below,
            "per_obstacle": {
                g: {"min_distance_m": finite(d), "min_link": link}
                for g, (d, link) in self._per.items()
            },
        }
