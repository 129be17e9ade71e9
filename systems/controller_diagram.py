"""A velocity controller on a user's own ``MultibodyPlant``, as one subsystem with
Drake-shaped ports: the measure evaluator, the controller, and the collision evaluator
together (``diagrams.task_controller.AddTaskController`` builds ours; the peers'
``Add...`` functions theirs, ``systems.peers``).

Notation (Drake monogram, SI units): W the world frame, F the tool frame the user names
(a frame of the plant), T the tool tip, ``X_FT`` T's pose in F. Positions [m] and [rad],
velocities [m/s] and [rad/s].

The ports, whatever the configuration (an input not connected has its default)::

    position (the plant's whole q)           --> +-------------------+ --> commanded_velocity
    the task's inputs (reference, or         --> |                   | --> status
      desired_pose and desired_velocity)         | ControllerDiagram | --> measures
    query_object, V_WO, X_WO, V_WP (optional) -> |                   | --> task_state
                                                 +-------------------+ --> collision
                                                                       --> collision_state

``commanded_velocity`` holds the velocities of the active DoFs (``active_dof``, a
``pydrake.planning.DofMask`` over the plant's velocities: the chain's joints from the
world to F), in the plant's order: ``active_dof.GetSelectedToFullIndex()`` says where
each sits in the plant's velocities (``diagrams.AddActiveDofScatter`` spreads it into
a whole-plant vector with Drake's ``Selector``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.planning import DofMask
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from redres.systems.collision import (
    COLLISION_LOG_NAMES,
    CollisionEvaluator,
    CollisionPairs,
    CollisionState,
)
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_evaluator import MeasureEvaluator
from redres.systems.measures import Formulation, TaskMeasureWeights
from redres.systems.obstacles import ObstacleSource
from redres.systems.plate_motion import PlateMotion
from redres.systems.tasks import Task

__all__ = [
    "COLLISION_INPUTS",
    "CollisionSetup",
    "ControllerDiagram",
    "NoCollision",
    "add_controller_diagram",
    "chain_dof_mask",
    "resolve_tool_frame",
]

#: The input ports that carry the collision rows' inputs (each always declared).
COLLISION_INPUTS = ("query_object", "V_WO", "X_WO", "V_WP")


@dataclass(frozen=True)
class CollisionSetup:
    """What the collision rows need from the user's diagram: SceneGraph, the checked
    pairs, the obstacles' origin bounds, the plate's geometry ids."""

    scene_graph: SceneGraph
    pairs: CollisionPairs
    origin_bounds: Sequence | None = None
    plate_ids: list = field(default_factory=list)


class NoCollision(LeafSystem):
    """The collision evaluator's ports when nothing is checked, so that the controller's
    ports exist whatever the configuration.

    .. pydrake_system::

        name: NoCollision
        input_ports:
        - query_object (unused)
        - V_WO (unused)
        - X_WO (unused)
        - V_WP (unused)
        output_ports:
        - collision_state
        - collision

    ``collision_state``: an empty ``CollisionState`` (no pair near); ``collision``:
    ``COLLISION_LOG_NAMES``, the minimum distance inf, no pair."""

    def __init__(self, num_joints: int) -> None:
        super().__init__()
        self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        self.DeclareAbstractInputPort("V_WO", AbstractValue.Make([SpatialVelocity.Zero()]))
        self.DeclareAbstractInputPort("X_WO", AbstractValue.Make([RigidTransform()]))
        self.DeclareAbstractInputPort("V_WP", AbstractValue.Make(SpatialVelocity.Zero()))
        nothing = CollisionState.empty(num_joints)
        log = np.array([np.inf, -1.0, -1.0, 0.0, 0.0])
        assert log.size == len(COLLISION_LOG_NAMES)
        constant = {self.nothing_ticket()}
        self.DeclareAbstractOutputPort(
            "collision_state",
            lambda: AbstractValue.Make(CollisionState.empty(num_joints)),
            lambda context, output: output.set_value(nothing),
            prerequisites_of_calc=constant,
        )
        self.DeclareVectorOutputPort(
            "collision",
            log.size,
            lambda context, output: output.SetFromVector(log),
            prerequisites_of_calc=constant,
        )


def chain_dof_mask(kinematics: ArmKinematics) -> DofMask:
    """The DofMask (over the plant's velocities) of the chain's joints."""
    selected = np.zeros(kinematics.plant.num_velocities(), dtype=bool)
    selected[kinematics.velocity_indices] = True
    return DofMask(selected.tolist())


def _check_active_dof(active_dof: DofMask | None, kinematics: ArmKinematics) -> DofMask:
    """``active_dof`` if it is the chain's mask (None: the chain's); else a ValueError
    saying what is supported."""
    if np.any(np.diff(kinematics.velocity_indices) <= 0):  # Drake numbers a path base first
        raise ValueError(
            f"the chain's velocities {list(kinematics.velocity_indices)} are not in the "
            "plant's order: the commanded velocities could not be the active DoFs' in order"
        )
    chain = chain_dof_mask(kinematics)
    if active_dof is None:
        return chain
    if not isinstance(active_dof, DofMask):
        raise ValueError(f"active_dof must be a pydrake.planning.DofMask, not {active_dof!r}")
    nv = kinematics.plant.num_velocities()
    if active_dof.size() != nv:
        raise ValueError(
            f"active_dof has size {active_dof.size()}: it must cover the plant's {nv} velocities"
        )
    if active_dof != chain:
        raise ValueError(
            f"active_dof selects the velocities {list(active_dof.GetSelectedToFullIndex())}: "
            f"the controller commands exactly the joints on the chain from the world to "
            f"the tool frame, {sorted(int(i) for i in kinematics.velocity_indices)} "
            f"({', '.join(kinematics.joint_names)}); pass active_dof=None (or that mask)"
        )
    return chain


def resolve_tool_frame(
    plant: MultibodyPlant, tool_frame: Frame | str, model_instance: ModelInstanceIndex | None
) -> Frame:
    """``tool_frame`` (a Frame, or its name looked up in ``model_instance`` when given)."""
    if isinstance(tool_frame, Frame):
        if model_instance is not None and tool_frame.model_instance() != model_instance:
            raise ValueError(
                f"tool_frame {tool_frame.name()!r} is not in model instance "
                f"{plant.GetModelInstanceName(model_instance)!r}"
            )
        return tool_frame
    if model_instance is None:
        if not plant.HasFrameNamed(tool_frame):
            raise ValueError(f"tool_frame {tool_frame!r}: the plant has no frame of that name")
        return plant.GetFrameByName(tool_frame)
    if not plant.HasFrameNamed(tool_frame, model_instance):
        raise ValueError(
            f"tool_frame {tool_frame!r}: model instance "
            f"{plant.GetModelInstanceName(model_instance)!r} has no frame of that name"
        )
    return plant.GetFrameByName(tool_frame, model_instance)


def _scene_graph_of(builder: DiagramBuilder, plant: MultibodyPlant) -> SceneGraph | None:
    """The SceneGraph in ``builder`` that ``plant`` is registered with (None: none)."""
    if not plant.geometry_source_is_registered():
        return None
    source = plant.get_source_id()
    for system in builder.GetSystems():
        if isinstance(system, SceneGraph) and system.model_inspector().SourceIsRegistered(source):
            return system
    return None


def _in_builder(builder: DiagramBuilder, system) -> bool:
    return any(s is system for s in builder.GetSystems())


def wants_collision(collision, obstacles: ObstacleSource | None, plate: PlateMotion | None) -> bool:
    """Whether the distances are checked (``collision``: a ``CollisionParameters``):
    obstacles, self-collision, or the plate (with its proximity geometry)."""
    has_obstacles = obstacles is not None and bool(obstacles.geometry_ids)
    has_plate = collision.plate and plate is not None and plate.geometry_id is not None
    return has_obstacles or collision.self_collision or has_plate


def _collision_setup(
    builder, plant, frame: Frame, collision, obstacles, plate, plant_contact
) -> CollisionSetup:
    scene_graph = _scene_graph_of(builder, plant)
    if scene_graph is None:
        raise ValueError(
            "controller.collision asks for collision rows, but the plant is not "
            "registered with a SceneGraph in this builder (AddMultibodyPlantSceneGraph)"
        )
    if plant_contact is None:
        plant_contact = plant.time_step() > 0 and _in_builder(builder, plant)
    plate_ids = []
    if collision.plate and plate is not None and plate.geometry_id is not None:
        plate_ids.append(plate.geometry_id)
    pairs = CollisionPairs(
        plant, scene_graph, collision, frame.body().name(),
        obstacles.geometry_ids if obstacles is not None else (),
        obstacles.names if obstacles is not None else (),
        plate_ids, plant_contact=plant_contact,
    )  # fmt: skip
    bounds = obstacles.origin_bounds if obstacles is not None else None
    return CollisionSetup(scene_graph, pairs, bounds, plate_ids)


class ControllerDiagram(Diagram):
    """The measure evaluator, a velocity controller and the collision evaluator, as one
    subsystem on a user's plant (the module docstring's ports).

    Attributes:
      kinematics: the chain's ``ArmKinematics``, read from the user's plant.
      task: the task (``systems.tasks``) whose inputs the subsystem exports.
      active_dof: the ``DofMask`` of the commanded velocities (the chain's joints).
      position_indices: where the chain's q sits in the plant's positions (n,).
      velocity_indices: where its qdot sits in the plant's velocities (n,).
      measure_evaluator, controller: the two systems inside.
      collision_evaluator: the ``CollisionEvaluator`` inside (None without collision:
        a ``NoCollision`` then holds the collision ports).
      has_collision: whether the distances are checked.
      method: the controller's method (``controller.method``).
    """

    def __init__(
        self,
        kinematics: ArmKinematics,
        task: Task,
        evaluator: MeasureEvaluator,
        control_name: str,
        control: LeafSystem,
        active_dof: DofMask,
        collision_params=None,
        collision: CollisionSetup | None = None,
        method=None,
    ) -> None:
        super().__init__()
        self.kinematics = kinematics
        self.task = task
        self.active_dof = active_dof
        self.position_indices = kinematics.position_indices
        self.velocity_indices = kinematics.velocity_indices
        self.method = method
        builder = DiagramBuilder()
        evaluator = builder.AddNamedSystem("measure_evaluator", evaluator)
        control = builder.AddNamedSystem(control_name, control)
        builder.Connect(evaluator.GetOutputPort("task_state"), control.GetInputPort("task_state"))
        position = builder.ExportInput(evaluator.GetInputPort("position"), "position")
        for name in task.inputs:
            builder.ExportInput(evaluator.GetInputPort(name), name)
        builder.ExportOutput(control.GetOutputPort("commanded_velocity"), "commanded_velocity")
        builder.ExportOutput(control.GetOutputPort("status"), "status")
        builder.ExportOutput(evaluator.GetOutputPort("measures"), "measures")
        builder.ExportOutput(evaluator.GetOutputPort("task_state"), "task_state")
        self.collision_evaluator = None
        if collision is not None:
            checker = builder.AddNamedSystem(
                "collision_evaluator",
                CollisionEvaluator(
                    kinematics.plant, collision.pairs, collision_params,
                    self.position_indices, self.velocity_indices,
                    origin_bounds=collision.origin_bounds, whole_positions=True,
                ),
            )  # fmt: skip
            builder.ConnectInput(position, checker.GetInputPort("position"))
            if control.HasInputPort("collision_state"):
                builder.Connect(
                    checker.GetOutputPort("collision_state"),
                    control.GetInputPort("collision_state"),
                )
            self.collision_evaluator = checker
        else:
            checker = builder.AddNamedSystem("no_collision", NoCollision(kinematics.num_joints))
        for name in COLLISION_INPUTS:  # to the evaluator, and to a controller that reads it
            index = builder.ExportInput(checker.GetInputPort(name), name)
            if control.HasInputPort(name):
                builder.ConnectInput(index, control.GetInputPort(name))
        builder.ExportOutput(checker.GetOutputPort("collision_state"), "collision_state")
        builder.ExportOutput(checker.GetOutputPort("collision"), "collision")
        self.has_collision = collision is not None
        self.measure_evaluator = evaluator
        self.controller = control
        builder.BuildInto(self)

    @property
    def num_joints(self) -> int:
        """How many velocities are commanded (the chain's joints)."""
        return self.kinematics.num_joints

    @property
    def joint_names(self) -> list[str]:
        """The chain's joints, base to tip."""
        return self.kinematics.joint_names


#: ``make_control(kinematics, collision)`` -> ``(name, system)``: the controller system
#: (input ``task_state``, outputs ``commanded_velocity`` and ``status``; with
#: ``collision``, an input ``collision_state``) and its subsystem name.
MakeControl = Callable[[ArmKinematics, bool], tuple[str, LeafSystem]]


def add_controller_diagram(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    make_control: MakeControl,
    *,
    tool_frame: Frame | str,
    X_FT: RigidTransform | None,
    task: Task,
    collision,
    weights: TaskMeasureWeights,
    formulation: Formulation,
    measure_point: str = "tool",
    model_instance: ModelInstanceIndex | None = None,
    active_dof: DofMask | None = None,
    obstacles: ObstacleSource | None = None,
    plate: PlateMotion | None = None,
    plant_contact: bool | None = None,
    name: str = "task_controller",
    diagram_type: type = ControllerDiagram,
    method=None,
) -> ControllerDiagram:
    """A ``diagram_type`` (a :class:`ControllerDiagram`) on the chain from the world to
    ``tool_frame`` of ``plant``, added to ``builder`` as ``name``, its collision inputs
    connected (SceneGraph's query, the obstacles' and the plate's velocities and poses).

    ``collision``: the ``CollisionParameters`` of which pairs are checked (with obstacles,
    ``self_collision`` or ``plate``); ``weights`` and ``formulation``: the logged eta3's.

    Raises:
      ValueError: the plant is not finalized, the frame is unknown, ``active_dof`` is
        not the chain's, or collision rows lack a SceneGraph.
      KinematicsError: a chain joint is not revolute.
    """
    if not plant.is_finalized():
        raise ValueError("the controller needs a finalized MultibodyPlant (call Finalize)")
    frame = resolve_tool_frame(plant, tool_frame, model_instance)
    kinematics = ArmKinematics(plant, frame, X_FT)
    mask = _check_active_dof(active_dof, kinematics)
    setup = None
    if wants_collision(collision, obstacles, plate):
        setup = _collision_setup(builder, plant, frame, collision, obstacles, plate, plant_contact)
    evaluator = MeasureEvaluator(
        kinematics, weights.w_alpha, weights.w_beta, formulation, measure_point, task,
        whole_plant=True,
    )  # fmt: skip
    control_name, control = make_control(kinematics, setup is not None)
    system = builder.AddNamedSystem(
        name,
        diagram_type(
            kinematics, task, evaluator, control_name, control, mask, collision, setup, method
        ),
    )
    if setup is not None:
        builder.Connect(
            setup.scene_graph.get_query_output_port(), system.GetInputPort("query_object")
        )
        if obstacles is not None:
            builder.Connect(obstacles.GetOutputPort("V_WO"), system.GetInputPort("V_WO"))
        if setup.plate_ids:
            builder.Connect(plate.GetOutputPort("V_WP"), system.GetInputPort("V_WP"))
    if obstacles is not None and (setup is not None or system.controller.HasInputPort("X_WO")):
        builder.Connect(obstacles.GetOutputPort("X_WO"), system.GetInputPort("X_WO"))
    return system
