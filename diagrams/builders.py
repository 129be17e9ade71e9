"""The tracing diagram's builders: a 7-DOF arm traces a curve on a plate.

Notation: W world (robot base), E end-effector frame, T tool tip (``X_ET``), P plate
(``X_WP``), C contact frame. Positions [m], angles [rad], time [s].

Data flows plate -> reference -> measure evaluator -> controller -> arm::

    plate_motion --X_WP, V_WP--> lissajous_reference --reference--> measure_evaluator
        (path_reference, the user's path, instead of lissajous_reference with path:)
    measure_evaluator --task_state--> task_qp_controller --commanded_velocity--> arm
    arm --position--> measure_evaluator

Each ``Add...`` builder takes only its own section of a resolved ``Scenario``
(``diagrams.scenario``). Two modes of joint-level tracking of ``commanded_velocity``:

  * ``kinematic`` (``AddKinematicArm``) -- ideal velocity tracking: the joint positions
    are the integral of the command (Drake's ``Integrator``); the plant only draws the
    arm (``MultibodyPositionToGeometryPose``).
  * ``dynamic`` (``AddDynamicArm``) -- a discrete ``MultibodyPlant`` (time step from the
    config) with gravity; the command is integrated into a desired state
    ``[q_d, qdot_cmd]`` that Drake's ``InverseDynamicsController`` tracks with joint
    torques (applied as generalized forces).

Every signal is logged with ``VectorLogSink`` at the control rate (``AddLoggers``);
``diagrams.run.simulate`` runs the diagram.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph, Sphere
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import (
    Demultiplexer,
    Integrator,
    LogVectorOutput,
    Multiplexer,
    PassThrough,
)
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from redres.diagrams.arm import AddArmModel
from redres.diagrams.config import ArmConfig, PlateConfig, SimulationConfig
from redres.diagrams.drawing import AddVisualization, drawn_body_origins
from redres.diagrams.obstacles import AddObstacles, has_collision
from redres.diagrams.scenario import Scenario
from redres.diagrams.task_controller import (
    AddLissajousReference,
    AddPathReference,
    AddTaskController,
    TaskController,
)
from redres.diagrams.witness import AddWitnessSegments
from redres.systems.lissajous_reference import LissajousReference
from redres.systems.measure_evaluator import MEASURE_NAMES
from redres.systems.obstacles import ObstacleSource
from redres.systems.path_reference import PathReference
from redres.systems.peers import AddPeerController
from redres.systems.plate_motion import PlateMotion
from redres.systems.qp_controller import STATUS_NAMES
from redres.systems.task_state import REFERENCE_NAMES
from redres.systems.tasks import PlateTask

__all__ = [
    "LOG_NAMES",
    "AddArm",
    "AddDrawnArm",
    "AddDynamicArm",
    "AddKinematicArm",
    "AddLissajousReference",
    "AddLoggers",
    "AddPathReference",
    "AddPlate",
    "AddTaskController",
    "ArmPorts",
    "BuildTracingDiagram",
    "MakeTracingDiagram",
    "TracingDiagram",
    "column_names",
]

#: The loggers of the diagram (subsystems named "<name>_logger"), at the control rate.
LOG_NAMES = ("position", "commanded_velocity", "velocity", "reference", "measures", "status")


def column_names(n: int, collision: list[str] | None = None) -> dict[str, list[str]]:
    """The column names of each logged signal, for an arm of n joints (and of the
    ``collision`` signal, ``CollisionEvaluator.log_names``, when the diagram has one)."""
    joints = [f"q{i}" for i in range(n)]
    columns = {
        "position": joints,
        "commanded_velocity": joints,
        "velocity": joints,
        "reference": list(REFERENCE_NAMES),
        "measures": list(MEASURE_NAMES),
        "status": list(STATUS_NAMES),
    }
    if collision:
        columns["collision"] = list(collision)
    return columns


# ------------------------------------------------------------------------- arm
@dataclass
class ArmPorts:
    """What ``AddArm`` returns: the plant, its scene graph, and the arm's ports."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    position: OutputPort  # q [rad]
    velocity: OutputPort  # qdot [rad/s]
    command: InputPort  # the commanded velocity [rad/s]


def _add_arm_plant(plant: MultibodyPlant, arm: ArmConfig, collision: bool = False) -> None:
    """The arm's description parsed into ``plant`` (with its primitive collision shapes
    when ``collision``), the tool tip drawn (visual only), the plant finalized."""
    AddArmModel(plant, arm, collision)
    frame_E = plant.GetFrameByName(arm.end_effector_frame)
    plant.RegisterVisualGeometry(
        frame_E.body(), frame_E.GetFixedPoseInBodyFrame() @ arm.tool.X_ET, Sphere(0.008),
        "tool_tip", np.array([0.95, 0.15, 0.10, 1.0]),
    )  # fmt: skip
    plant.Finalize()


def AddDrawnArm(
    builder: DiagramBuilder, arm: ArmConfig, time_step: float, collision: bool = False
) -> tuple[MultibodyPlant, SceneGraph, InputPort]:
    """The arm's plant (named ``plant``) that only draws it: its positions are an input
    (``MultibodyPositionToGeometryPose``, q [rad]), returned unconnected, with the plant
    and its scene graph."""
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(time_step)
    # Named before it registers, so that the scene graph's ports are plant_pose and
    # plant_configuration in both modes.
    plant.set_name("plant")
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    _add_arm_plant(plant, arm, collision)
    to_pose = builder.AddNamedSystem(
        "position_to_geometry_pose", MultibodyPositionToGeometryPose(plant)
    )
    builder.Connect(
        to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
    )
    return plant, scene_graph, to_pose.get_input_port()


def AddKinematicArm(
    builder: DiagramBuilder,
    arm: ArmConfig,
    q0: np.ndarray,
    time_step: float,
    collision: bool = False,
) -> ArmPorts:
    """Ideal velocity tracking: q is the integral of the command, from ``q0`` [rad]; the
    plant (named ``plant``) only draws the arm."""
    plant, scene_graph, drawn_position = AddDrawnArm(builder, arm, time_step, collision)
    n = len(q0)
    integrator = builder.AddNamedSystem("kinematic_arm", Integrator(n))
    integrator.set_default_integral_value(q0)
    builder.Connect(integrator.get_output_port(), drawn_position)
    # The command fans out to the integrator and (as the velocity) to the loggers.
    command = builder.AddNamedSystem("command", PassThrough(n))
    builder.Connect(command.get_output_port(), integrator.get_input_port())
    return ArmPorts(
        plant, scene_graph, integrator.get_output_port(), command.get_output_port(),
        command.get_input_port(),
    )  # fmt: skip


def AddDynamicArm(
    builder: DiagramBuilder,
    arm: ArmConfig,
    q0: np.ndarray,
    simulation: SimulationConfig,
    collision: bool = False,
) -> ArmPorts:
    """A discrete plant with gravity whose joints track ``[q_d, qdot_cmd]`` with Drake's
    ``InverseDynamicsController`` (gains ``simulation.joint_control``); ``q_d`` is the
    integral of the command from ``q0`` [rad]."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, simulation.time_step)
    plant.set_name("plant")
    _add_arm_plant(plant, arm, collision)
    n = len(q0)
    plant.SetDefaultPositions(q0)
    desired = builder.AddNamedSystem("desired_position", Integrator(n))
    desired.set_default_integral_value(q0)
    command = builder.AddNamedSystem("command", PassThrough(n))
    builder.Connect(command.get_output_port(), desired.get_input_port())
    mux = builder.AddNamedSystem("desired_state", Multiplexer([n, n]))
    builder.Connect(desired.get_output_port(), mux.GetInputPort("u0"))
    builder.Connect(command.get_output_port(), mux.GetInputPort("u1"))
    jc = simulation.joint_control
    joint_controller = builder.AddNamedSystem(
        "joint_controller",
        InverseDynamicsController(
            plant, np.full(n, jc.kp), np.full(n, jc.ki), np.full(n, jc.kd), False
        ),
    )
    builder.Connect(
        plant.get_state_output_port(), joint_controller.get_input_port_estimated_state()
    )
    builder.Connect(mux.get_output_port(), joint_controller.get_input_port_desired_state())
    builder.Connect(
        joint_controller.get_output_port_generalized_force(),
        plant.get_applied_generalized_force_input_port(),
    )
    split = builder.AddNamedSystem("state_split", Demultiplexer([n, n]))
    builder.Connect(plant.get_state_output_port(), split.get_input_port())
    return ArmPorts(
        plant, scene_graph, split.GetOutputPort("y0"), split.GetOutputPort("y1"),
        command.get_input_port(),
    )  # fmt: skip


def AddArm(
    builder: DiagramBuilder,
    arm: ArmConfig,
    simulation: SimulationConfig,
    q0: np.ndarray,
    collision: bool = False,
) -> ArmPorts:
    """The arm in ``simulation.mode`` (``AddKinematicArm`` or ``AddDynamicArm``), at
    ``q0`` [rad]; its ``command`` input is not yet connected. ``collision``: with its
    primitive collision shapes."""
    if simulation.mode == "dynamic":
        return AddDynamicArm(builder, arm, q0, simulation, collision)
    return AddKinematicArm(builder, arm, q0, simulation.time_step, collision)


# ------------------------------------------------------------------------ task
def AddPlate(
    builder: DiagramBuilder, plate: PlateConfig, scene_graph: SceneGraph, proximity: bool = False
) -> PlateMotion:
    """The plate: the one source of its pose ``X_WP`` and velocity ``V_WP`` (constant at
    rest, ``plate.motion`` when it moves), its box drawn where it is (and, with
    ``proximity``, a proximity geometry: ``geometry_id``)."""
    source = builder.AddNamedSystem(
        "plate_motion",
        PlateMotion(plate.X_WP, plate.motion, scene_graph, plate.size, proximity),
    )
    builder.Connect(
        source.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source.source_id)
    )
    return source


def AddLoggers(builder: DiagramBuilder, sources: dict[str, OutputPort], period: float) -> dict:
    """A ``VectorLogSink`` named ``<name>_logger`` per source, publishing every period."""
    loggers = {}
    for name, port in sources.items():
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"{name}_logger")
        loggers[name] = logger
    return loggers


# --------------------------------------------------------------------- diagram
@dataclass
class TracingDiagram:
    """The tracing diagram, the scenario it was built from, and its systems.

    Attributes:
      diagram: the built diagram (named ``tracing``). Its exported output ports:
        ``position`` (q [rad]), ``velocity`` (qdot [rad/s]), ``commanded_velocity``
        [rad/s], ``status``, ``measures``, ``reference``, ``X_WP``, ``V_WP`` (the
        plate's pose and velocity), and ``collision`` with collision checking.
      scenario: what it was built from.
      arm: the arm's plant, scene graph and ports (``ArmPorts``).
      plate: the plate's ``PlateMotion``.
      reference: the ``LissajousReference`` or ``PathReference``.
      controller: the ``TaskController`` (measure evaluator, controller, collision), or
        the peer's subsystem with the same ports (``systems.peers``).
      loggers: the ``VectorLogSink`` of each logged signal (LOG_NAMES, ``collision``).
      obstacles: the ``ObstacleSource`` (None without collision checking).
      visualizer: the ``MeshcatVisualizer`` (None without a Meshcat).
    """

    diagram: Diagram
    scenario: Scenario
    arm: ArmPorts
    plate: PlateMotion | None = None
    reference: LissajousReference | PathReference | None = None
    controller: TaskController | None = None
    loggers: dict = field(default_factory=dict)
    obstacles: ObstacleSource | None = None
    visualizer: object | None = None

    @property
    def collision_evaluator(self):
        """The controller's ``CollisionEvaluator`` (None without collision checking)."""
        return self.controller.collision_evaluator


def BuildTracingDiagram(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    add_arm: Callable[[DiagramBuilder, bool], ArmPorts] | None = None,
) -> TracingDiagram:
    """The closed-loop tracing diagram of ``scenario`` (``diagrams.scenario``:
    ``resolve_scenario(config)`` or ``load_scenario(path)``), built from the public
    builders a user's diagram uses: ``AddLissajousReference`` (``AddPathReference``
    with ``path:``) and ``AddTaskController`` with the ``PlateTask`` on the arm's plant
    (a peer's ``controller.method``: ``systems.peers.AddPeerController``, the same
    ports).

    Named subsystems: ``plant``, ``scene_graph``, ``plate_motion``,
    ``lissajous_reference`` (``path_reference``), ``task_controller`` (holding
    ``measure_evaluator``, the controller -- ``task_qp_controller`` or its variant's
    name -- and ``collision_evaluator``), ``kinematic_arm`` or the dynamic mode's
    ``joint_controller``, the loggers ``<name>_logger`` for LOG_NAMES, and
    ``meshcat_visualizer`` when ``meshcat`` is given. With obstacles, self-collision or
    the plate checked (``obstacles.has_collision``): ``obstacle_source`` and
    ``collision_logger`` too. The run loop, the drawing and the summary take the
    systems from the returned fields.

    ``add_arm(builder, collision)`` adds another arm instead of the simulated one (its
    ``ArmPorts``; ``diagrams.hardware``'s robot on the LCM bus).
    """
    config = scenario.config
    builder = DiagramBuilder()
    collision = has_collision(config)
    if add_arm is None:
        arm = AddArm(builder, config.arm, config.simulation, scenario.q0, collision)
    else:
        arm = add_arm(builder, collision)
    plate = AddPlate(
        builder, config.plate, arm.scene_graph, collision and config.controller.collision.plate
    )
    if config.path is None:
        reference = AddLissajousReference(builder, config.lissajous, plate)
    else:  # the user's path; its time law computed once, when the scenario was resolved
        reference = AddPathReference(builder, config.path, plate, law=scenario.reference.law)
    obstacles = AddObstacles(builder, config.obstacles, arm.scene_graph) if collision else None
    where = dict(
        tool_frame=config.arm.end_effector_frame, X_FT=config.X_ET, obstacles=obstacles,
        plate=plate if collision else None, plant_contact=config.simulation.mode == "dynamic",
    )  # fmt: skip
    if config.controller.is_peer:
        controller = AddPeerController(
            builder, arm.plant, controller=config.controller, peer=scenario.peer, **where
        )
    else:
        controller = AddTaskController(
            builder, arm.plant, task=PlateTask(), controller=config.controller, **where
        )
    builder.Connect(reference.GetOutputPort("reference"), controller.GetInputPort("reference"))
    command = controller.GetOutputPort("commanded_velocity")
    builder.Connect(command, arm.command)
    builder.Connect(arm.position, controller.GetInputPort("position"))
    sources = {
        "position": arm.position,
        "commanded_velocity": command,
        "velocity": arm.velocity,
        "reference": reference.GetOutputPort("reference"),
        "measures": controller.GetOutputPort("measures"),
        "status": controller.GetOutputPort("status"),
    }
    if collision:
        sources["collision"] = controller.GetOutputPort("collision")
    loggers = AddLoggers(builder, sources, config.control_period)
    for name, port in sources.items():
        builder.ExportOutput(port, name)
    builder.ExportOutput(plate.GetOutputPort("X_WP"), "X_WP")
    builder.ExportOutput(plate.GetOutputPort("V_WP"), "V_WP")
    visualizer = None
    if meshcat is not None:
        # A moving plate's curve is drawn on the plate once the run starts (drawing).
        curve = None if config.plate.motion.moving else scenario.reference.points_W()
        # The arm's base (W's origin), its tool and the plate in the middle of the view,
        # every drawn body of the robot in it.
        focus = np.vstack(
            (np.zeros(3), scenario.kin.evaluate(scenario.q0).p_WT, config.X_WP.translation())
        )
        visualizer = AddVisualization(
            builder, arm.scene_graph, meshcat, config.recording, curve, focus,
            drawn_body_origins(arm.plant, scenario.q0),
        )  # fmt: skip
        if collision:  # the pairs near the arm: their witness segments (diagrams.witness)
            AddWitnessSegments(
                builder, meshcat, controller, config.controller.collision.max_rows,
                config.recording.frames_per_second,
            )  # fmt: skip
    diagram = builder.Build()
    diagram.set_name("tracing")
    return TracingDiagram(
        diagram, scenario, arm, plate, reference, controller, loggers, obstacles, visualizer
    )


def MakeTracingDiagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Diagram:
    """:func:`BuildTracingDiagram`'s diagram."""
    return BuildTracingDiagram(scenario, meshcat).diagram
