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

from dataclasses import dataclass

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
from redres.diagrams.config import ArmConfig, Config, PlateConfig, SimulationConfig
from redres.diagrams.drawing import AddVisualization, drawn_body_origins, reference_polyline
from redres.diagrams.obstacles import AddObstaclesAndCollision, has_collision
from redres.diagrams.reference import path_law
from redres.diagrams.scenario import Scenario, resolve_scenario
from redres.diagrams.witness import AddWitnessSegments
from redres.systems.controllers import controller_variant
from redres.systems.kinematics import ArmKinematics
from redres.systems.lissajous_reference import LissajousParameters, LissajousReference
from redres.systems.measure_evaluator import MEASURE_NAMES, MeasureEvaluator
from redres.systems.path_reference import PathParameters, PathReference, PathTimeLaw
from redres.systems.plate_motion import PlateMotion
from redres.systems.qp_controller import STATUS_NAMES, TaskQpParameters

__all__ = [
    "LOG_NAMES",
    "AddArm",
    "AddController",
    "AddDynamicArm",
    "AddPathReference",
    "AddKinematicArm",
    "AddLoggers",
    "AddMeasureEvaluator",
    "AddPlate",
    "AddReference",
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
        "reference": ["p_WC_x", "p_WC_y", "p_WC_z", "v_WC_x", "v_WC_y", "v_WC_z"]
        + [f"R_WC_{c}{r}" for c in "xyz" for r in "xyz"],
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


def AddKinematicArm(
    builder: DiagramBuilder,
    arm: ArmConfig,
    q0: np.ndarray,
    time_step: float,
    collision: bool = False,
) -> ArmPorts:
    """Ideal velocity tracking: q is the integral of the command, from ``q0`` [rad]; the
    plant (named ``plant``) only draws the arm."""
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(time_step)
    # Named before it registers, so that the scene graph's ports are plant_pose and
    # plant_configuration in both modes.
    plant.set_name("plant")
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    _add_arm_plant(plant, arm, collision)
    n = len(q0)
    integrator = builder.AddNamedSystem("kinematic_arm", Integrator(n))
    integrator.set_default_integral_value(q0)
    to_pose = builder.AddNamedSystem(
        "position_to_geometry_pose", MultibodyPositionToGeometryPose(plant)
    )
    builder.Connect(integrator.get_output_port(), to_pose.get_input_port())
    builder.Connect(
        to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
    )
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


def AddReference(
    builder: DiagramBuilder, lissajous: LissajousParameters, plate: PlateMotion
) -> LissajousReference:
    """The Lissajous reference on the plate whose pose and velocity ``plate`` gives."""
    reference = builder.AddNamedSystem(
        "lissajous_reference", LissajousReference(lissajous, plate.rest_pose)
    )
    builder.Connect(plate.GetOutputPort("X_WP"), reference.GetInputPort("X_WP"))
    builder.Connect(plate.GetOutputPort("V_WP"), reference.GetInputPort("V_WP"))
    return reference


def AddPathReference(
    builder: DiagramBuilder,
    path: PathParameters,
    plate: PlateMotion,
    law: PathTimeLaw | None = None,
) -> PathReference:
    """The user's path (``path`` section) as the reference on the plate whose pose and
    velocity ``plate`` gives; ``law``: its time law if already computed."""
    reference = builder.AddNamedSystem(
        "path_reference", PathReference(path, plate.rest_pose, law=law)
    )
    builder.Connect(plate.GetOutputPort("X_WP"), reference.GetInputPort("X_WP"))
    builder.Connect(plate.GetOutputPort("V_WP"), reference.GetInputPort("V_WP"))
    return reference


def AddMeasureEvaluator(
    builder: DiagramBuilder, kin: ArmKinematics, controller: TaskQpParameters
) -> MeasureEvaluator:
    """The measures and gradients of every tick, eta3 weighed as the controller does."""
    weights = controller.measure_weights()
    return builder.AddNamedSystem(
        "measure_evaluator",
        MeasureEvaluator(
            kin, weights.w_alpha, weights.w_beta, controller.formulation, controller.measure_point
        ),
    )


def AddController(
    builder: DiagramBuilder,
    kin: ArmKinematics,
    controller: TaskQpParameters,
    scenario: Scenario | None = None,
    collision: bool = False,
):
    """The controller of ``controller.method`` (``systems.controllers``), built from its
    own parameters and named as its variant says (``task_qp_controller``,
    ``diffik_controller``, ...). The peers that load the arm themselves
    (``diffik_system``, ``pink``) need the run's ``scenario``. ``collision``: a variant
    that has collision rows gets its ``collision_state`` input (the others only have
    their distances monitored)."""
    variant = controller_variant(controller.method)
    params = variant.parameters(controller)
    if variant.needs_scenario:
        if scenario is None:
            raise ValueError(f"controller.method = {controller.method!r} needs the scenario")
        return builder.AddNamedSystem(variant.name, variant.make(kin, params, scenario))
    if collision and variant.collision:
        return builder.AddNamedSystem(variant.name, variant.make(kin, params, collision=True))
    return builder.AddNamedSystem(variant.name, variant.make(kin, params))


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
    """The tracing diagram, the scenario it was built from and its arm's ports."""

    diagram: Diagram
    scenario: Scenario
    arm: ArmPorts


def BuildTracingDiagram(
    scenario: Scenario | Config, meshcat: Meshcat | None = None
) -> TracingDiagram:
    """The closed-loop tracing diagram of ``scenario`` (a ``Config`` is resolved first,
    ``diagrams.scenario.resolve_scenario``).

    Named subsystems: ``plant``, ``scene_graph``, ``plate_motion``,
    ``lissajous_reference`` (``path_reference`` with ``path:``), ``measure_evaluator``,
    the controller (``task_qp_controller`` or its variant's name), ``kinematic_arm`` or
    the dynamic mode's ``joint_controller``, the loggers ``<name>_logger`` for LOG_NAMES,
    and ``meshcat_visualizer`` when ``meshcat`` is given. With obstacles, self-collision
    or the plate checked (``obstacles.has_collision``): ``obstacle_source``,
    ``collision_evaluator`` and ``collision_logger`` too.
    """
    scenario = resolve_scenario(scenario)
    config = scenario.config
    builder = DiagramBuilder()
    collision = has_collision(config)
    arm = AddArm(builder, config.arm, config.simulation, scenario.q0, collision)
    plate = AddPlate(
        builder, config.plate, arm.scene_graph, collision and config.controller.collision.plate
    )
    if config.path is None:
        reference = AddReference(builder, config.lissajous, plate)
    else:  # the user's path; its time law computed when the config was validated
        reference = AddPathReference(builder, config.path, plate, path_law(config))
    evaluator = AddMeasureEvaluator(builder, scenario.kin, config.controller)
    controller = AddController(builder, scenario.kin, config.controller, scenario, collision)
    builder.Connect(reference.GetOutputPort("reference"), evaluator.GetInputPort("reference"))
    builder.Connect(evaluator.GetOutputPort("task_state"), controller.GetInputPort("task_state"))
    command = controller.GetOutputPort("commanded_velocity")
    builder.Connect(command, arm.command)
    builder.Connect(arm.position, evaluator.GetInputPort("position"))
    sources = {
        "position": arm.position,
        "commanded_velocity": command,
        "velocity": arm.velocity,
        "reference": reference.GetOutputPort("reference"),
        "measures": evaluator.GetOutputPort("measures"),
        "status": controller.GetOutputPort("status"),
    }
    if collision:
        collision_evaluator = AddObstaclesAndCollision(
            builder, config, arm, scenario.kin, controller, plate
        )
        sources["collision"] = collision_evaluator.GetOutputPort("collision")
    AddLoggers(builder, sources, config.control_period)
    if meshcat is not None:
        # A moving plate's curve is drawn on the plate once the run starts (drawing).
        curve = None if config.plate.motion.moving else reference_polyline(config)
        # The arm's base (W's origin), its tool and the plate in the middle of the view,
        # every drawn body of the robot in it.
        focus = np.vstack(
            (np.zeros(3), scenario.kin.evaluate(scenario.q0).p_WT, config.X_WP.translation())
        )
        AddVisualization(
            builder, arm.scene_graph, meshcat, config.recording, curve, focus,
            drawn_body_origins(arm.plant, scenario.q0),
        )  # fmt: skip
        if collision:  # the pairs near the arm: their witness segments (diagrams.witness)
            AddWitnessSegments(
                builder, meshcat, collision_evaluator, config.controller.collision.max_rows,
                config.recording.frames_per_second,
            )  # fmt: skip
    diagram = builder.Build()
    diagram.set_name("tracing")
    return TracingDiagram(diagram, scenario, arm)


def MakeTracingDiagram(scenario: Scenario | Config, meshcat: Meshcat | None = None) -> Diagram:
    """:func:`BuildTracingDiagram`'s diagram."""
    return BuildTracingDiagram(scenario, meshcat).diagram
