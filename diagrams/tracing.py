"""The reactive tracing diagram: a PR2 (or any 7-DOF arm) traces a Lissajous curve.

Notation: W world (robot base), E end-effector frame, T tool tip (``X_ET``), P plate
(``X_WP``), C contact frame. Positions [m], angles [rad], time [s].

Data flows reference -> measure evaluator -> QP controller -> arm::

    lissajous_reference --reference--> measure_evaluator --task_state--> task_qp_controller
    arm --position--> measure_evaluator; task_qp_controller --commanded_velocity--> arm

Two modes of joint-level tracking of the controller's ``commanded_velocity``:

  * ``kinematic`` -- ideal velocity tracking: the joint positions are the integral of the
    command (Drake's ``Integrator``); the plant only draws the arm
    (``MultibodyPositionToGeometryPose``).
  * ``dynamic`` -- a discrete ``MultibodyPlant`` (time step from the config) with gravity;
    the command is integrated into a desired state ``[q_d, qdot_cmd]`` that Drake's
    ``InverseDynamicsController`` tracks with joint torques (applied as generalized forces).

Every signal is logged with ``VectorLogSink`` at the control rate; ``simulate`` drains the
logs chunk by chunk into a sink (memory or ``logs.npz``) and the incremental summary.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Box,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, Integrator, LogVectorOutput, Multiplexer
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from redres.diagrams.arm import AddArmModel, arm_kinematics, start_posture, with_start_posture
from redres.diagrams.config import Config, validate_config
from redres.diagrams.logs import LogChunk, MemoryLogSink, RunLogs
from redres.diagrams.obstacles import AddObstaclesAndCollision, CollisionSummary, has_collision
from redres.diagrams.summary import RunSummary, SummaryAccumulator
from redres.systems.descriptions import ArmModel
from redres.systems.diffik_controller import DiffIkController
from redres.systems.kinematics import ArmKinematics
from redres.systems.lissajous_reference import LissajousReference, lissajous_point
from redres.systems.measure_evaluator import MEASURE_NAMES, MeasureEvaluator
from redres.systems.plate_motion import PLATE_FRAME, PlateMotion
from redres.systems.qp_controller import STATUS_NAMES, TaskQpController, VelocityController

__all__ = [
    "LOG_NAMES",
    "AddArm",
    "AddLoggers",
    "AddPlateMotion",
    "AddReferenceAndController",
    "AddVisualization",
    "DrawToolPath",
    "FinishRecording",
    "BuildTracingDiagram",
    "MakeTracingDiagram",
    "TracingDiagram",
    "TracingRun",
    "column_names",
    "reference_polyline",
    "simulate",
]

#: The loggers of the diagram (subsystems named "<name>_logger"), at the control rate.
LOG_NAMES = ("position", "commanded_velocity", "velocity", "reference", "measures", "status")


def column_names(n: int, collision: list[str] | None = None) -> dict[str, list[str]]:
    """The column names of each logged signal, for an arm of n joints (and the
    ``collision`` signal's, when the diagram checks distances)."""
    joints = [f"q{i}" for i in range(n)]
    extra = {"collision": list(collision)} if collision else {}
    return extra | {
        "position": joints,
        "commanded_velocity": joints,
        "velocity": joints,
        "reference": ["p_WC_x", "p_WC_y", "p_WC_z", "v_WC_x", "v_WC_y", "v_WC_z"]
        + [f"R_WC_{c}{r}" for c in "xyz" for r in "xyz"],
        "measures": list(MEASURE_NAMES),
        "status": list(STATUS_NAMES),
    }


# --------------------------------------------------------------------- builders
@dataclass
class ArmPorts:
    """What ``AddArm`` returns: the plant, its kinematics, and the arm's ports."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    kin: ArmKinematics
    q0: np.ndarray
    position: OutputPort  # q [rad]
    velocity: OutputPort  # qdot [rad/s]
    command: object  # the InputPort of the commanded velocity [rad/s]
    model: ArmModel | None = None  # what the description loaded (warnings, locked joints)


def _add_task_geometry(plant: MultibodyPlant, config: Config) -> None:
    """Draws the plate (at rest; a moving plate is drawn by ``AddPlateMotion``) and the
    tool tip (visual only)."""
    if not config.plate.motion.moving:
        size = np.asarray(config.plate.size, float)
        # The plate's top face is its x-y plane (z_P = 0), the box hangs below it.
        X_PB = RigidTransform([0.0, 0.0, -size[2] / 2])
        plant.RegisterVisualGeometry(
            plant.world_body(), config.X_WP @ X_PB, Box(*size), "working_plate",
            np.array([0.80, 0.75, 0.62, 1.0]),
        )  # fmt: skip
    frame_E = plant.GetFrameByName(config.arm.end_effector_frame)
    plant.RegisterVisualGeometry(
        frame_E.body(), frame_E.GetFixedPoseInBodyFrame() @ config.X_ET, Sphere(0.008),
        "tool_tip", np.array([0.95, 0.15, 0.10, 1.0]),
    )  # fmt: skip


def AddArm(builder: DiagramBuilder, config: Config) -> ArmPorts:
    """The arm in ``config.simulation.mode``, with its plant and scene graph; its
    ``command`` input is not yet connected."""
    mode = config.simulation.mode
    if mode == "dynamic":
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.simulation.time_step)
    else:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant = MultibodyPlant(config.simulation.time_step)
        # Named before it registers, so that the scene graph's ports are plant_pose and
        # plant_configuration in both modes.
        plant.set_name("plant")
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    plant.set_name("plant")
    model = AddArmModel(plant, config)
    _add_task_geometry(plant, config)
    plant.Finalize()
    kin = arm_kinematics(config, plant)
    q0 = start_posture(config, kin)
    n = kin.num_joints
    if mode == "kinematic":
        # Ideal velocity tracking: q is the integral of the command.
        arm = builder.AddNamedSystem("kinematic_arm", Integrator(n))
        arm.set_default_integral_value(q0)
        to_pose = builder.AddNamedSystem(
            "position_to_geometry_pose", MultibodyPositionToGeometryPose(plant)
        )
        builder.Connect(arm.get_output_port(), to_pose.get_input_port())
        builder.Connect(
            to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
        )
        # The command fans out to the integrator and (as the velocity) to the loggers.
        command = builder.AddNamedSystem("command", Demultiplexer([n]))
        builder.Connect(command.get_output_port(0), arm.get_input_port())
        return ArmPorts(
            plant, scene_graph, kin, q0, arm.get_output_port(), command.get_output_port(0),
            command.get_input_port(), model,
        )  # fmt: skip
    plant.SetDefaultPositions(q0)
    desired = builder.AddNamedSystem("desired_position", Integrator(n))
    desired.set_default_integral_value(q0)
    command = builder.AddNamedSystem("command", Demultiplexer([n]))
    builder.Connect(command.get_output_port(0), desired.get_input_port())
    mux = builder.AddNamedSystem("desired_state", Multiplexer([n, n]))
    builder.Connect(desired.get_output_port(), mux.GetInputPort("u0"))
    builder.Connect(command.get_output_port(0), mux.GetInputPort("u1"))
    jc = config.simulation.joint_control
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
        plant, scene_graph, kin, q0, split.GetOutputPort("y0"), split.GetOutputPort("y1"),
        command.get_input_port(), model,
    )  # fmt: skip


@dataclass
class TaskSystems:
    reference: LissajousReference
    evaluator: MeasureEvaluator
    controller: VelocityController  # TaskQpController, or DiffIkController for "diffik"


def AddReferenceAndController(
    builder: DiagramBuilder, config: Config, kin: ArmKinematics
) -> TaskSystems:
    """The paper's three systems, wired reference -> evaluator -> controller (the
    evaluator's ``position`` input and the controller's output are left to the caller)."""
    reference = builder.AddNamedSystem(
        "lissajous_reference", LissajousReference(config.lissajous, config.X_WP)
    )
    c = config.controller
    evaluator = builder.AddNamedSystem(
        "measure_evaluator",
        MeasureEvaluator(kin, c.w_alpha, c.w_beta if c.method == 1 else None, c.formulation),
    )
    if c.method == "diffik":
        controller = builder.AddNamedSystem("diffik_controller", DiffIkController(kin, c))
    else:
        controller = builder.AddNamedSystem(
            "task_qp_controller", TaskQpController(kin, c, collision=has_collision(config))
        )
    builder.Connect(reference.GetOutputPort("reference"), evaluator.GetInputPort("reference"))
    builder.Connect(evaluator.GetOutputPort("task_state"), controller.GetInputPort("task_state"))
    return TaskSystems(reference, evaluator, controller)


def AddPlateMotion(
    builder: DiagramBuilder, config: Config, scene_graph: SceneGraph, reference
) -> PlateMotion | None:
    """A moving plate (``plate.motion``): its pose and velocity drive the reference, its
    box is drawn where it is. None for a plate at rest (the reference's plate inputs are
    left unconnected: it uses the rest pose)."""
    motion = config.plate.motion
    if not motion.moving:
        return None
    plate = builder.AddNamedSystem(
        "plate_motion", PlateMotion(config.X_WP, motion, scene_graph, config.plate.size)
    )
    builder.Connect(plate.GetOutputPort("X_WP"), reference.GetInputPort("X_WP"))
    builder.Connect(plate.GetOutputPort("V_WP"), reference.GetInputPort("V_WP"))
    builder.Connect(
        plate.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(plate.source_id)
    )
    return plate


def AddLoggers(builder: DiagramBuilder, sources: dict[str, OutputPort], period: float) -> dict:
    """A ``VectorLogSink`` named ``<name>_logger`` per source, publishing every period."""
    loggers = {}
    for name, port in sources.items():
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"{name}_logger")
        loggers[name] = logger
    return loggers


def AddVisualization(
    builder: DiagramBuilder,
    scene_graph: SceneGraph,
    meshcat: Meshcat,
    config: Config,
    p_WT0,
    p_WB: np.ndarray | None = None,
) -> MeshcatVisualizer:
    """The Meshcat visualizer (illustration role, at the recording's frame rate), the
    reference curve drawn in blue and the camera aimed at the arm and plate.

    ``p_WT0``: the tool tip at the start [m]; ``p_WB`` (k, 3): the origins of the robot's
    drawn bodies at the start [m], kept in view too (a whole robot, not only its arm).
    """
    params = MeshcatVisualizerParams()
    params.publish_period = 1.0 / config.recording.frames_per_second
    params.role = Role.kIllustration
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    visualizer.set_name("meshcat_visualizer")
    if not config.plate.motion.moving:  # (a moving plate's curve: DrawMovingCurve)
        meshcat.SetLine("/task/reference_curve", reference_polyline(config), 3.0, CURVE_COLOR)
    p_WP = config.X_WP.translation()
    # The base of the arm (W's origin), its tool and the plate in view: look at their
    # middle from the front-left and above, from 1.6 times their spread.
    points = np.vstack((np.zeros(3), p_WT0, p_WP))
    target = points.mean(axis=0)
    if p_WB is not None and len(p_WB):
        points = np.vstack((points, p_WB))
    spread = max(float(np.max(np.linalg.norm(points - target, axis=1))), 0.3)
    direction = np.array([1.0, 0.8, 0.6]) / np.linalg.norm([1.0, 0.8, 0.6])
    meshcat.SetCameraPose(target + 1.6 * spread * direction + np.array([0, 0, 0.2]), target)
    return visualizer


def _drawn_bodies(arm: ArmPorts) -> np.ndarray:
    """The origins [m] in W of the bodies of the robot that have visual geometry, at q0."""
    plant = arm.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, arm.q0)
    world = int(plant.world_body().index())
    points = [
        plant.EvalBodyPoseInWorld(context, plant.get_body(i)).translation()
        for i in (BodyIndex(k) for k in range(plant.num_bodies()))
        if int(i) != world and plant.GetVisualGeometriesForBody(plant.get_body(i))
    ]
    return np.array(points).reshape(-1, 3)


def MakeTracingDiagram(config: Config, meshcat: Meshcat | None = None) -> Diagram:
    """Builds the closed-loop tracing diagram for ``config`` (validated first).

    Named subsystems: ``plant`` (dynamic mode), ``scene_graph``, ``lissajous_reference``,
    ``measure_evaluator``, ``task_qp_controller`` (or ``diffik_controller`` for the method
    "diffik"), ``kinematic_arm`` or the dynamic
    mode's ``joint_controller``, the loggers ``<name>_logger`` for LOG_NAMES, and
    ``meshcat_visualizer`` when ``meshcat`` is given.
    """
    return BuildTracingDiagram(config, meshcat).diagram


@dataclass
class TracingDiagram:
    """The tracing diagram and what its arm loaded (``ArmPorts``: the start posture
    ``q0`` and the description's ``model`` report)."""

    diagram: Diagram
    arm: ArmPorts


def BuildTracingDiagram(config: Config, meshcat: Meshcat | None = None) -> TracingDiagram:
    """:func:`MakeTracingDiagram`, with the arm's start posture and model report."""
    validate_config(config)
    builder = DiagramBuilder()
    arm = AddArm(builder, config)
    task = AddReferenceAndController(builder, config, arm.kin)
    AddPlateMotion(builder, config, arm.scene_graph, task.reference)
    collision = AddObstaclesAndCollision(builder, config, arm, task.controller)
    command = task.controller.GetOutputPort("commanded_velocity")
    builder.Connect(command, arm.command)
    builder.Connect(arm.position, task.evaluator.GetInputPort("position"))
    sources = {
        "position": arm.position,
        "commanded_velocity": command,
        "velocity": arm.velocity,
        "reference": task.reference.GetOutputPort("reference"),
        "measures": task.evaluator.GetOutputPort("measures"),
        "status": task.controller.GetOutputPort("status"),
    }
    if collision is not None:
        sources["collision"] = collision[1].GetOutputPort("collision")
    AddLoggers(builder, sources, config.control_period)
    if meshcat is not None:
        p_WT0 = arm.kin.evaluate(arm.q0).p_WT
        AddVisualization(builder, arm.scene_graph, meshcat, config, p_WT0, _drawn_bodies(arm))
    diagram = builder.Build()
    diagram.set_name("tracing")
    return TracingDiagram(diagram, arm)


#: The reference curve is drawn in blue, the tool's path in red.
CURVE_COLOR = Rgba(0.1, 0.3, 0.9, 1.0)
TOOL_PATH_COLOR = Rgba(0.9, 0.1, 0.1, 1.0)


def DrawMovingCurve(meshcat: Meshcat, config: Config) -> None:
    """A moving plate's curve, drawn in the plate's frame under the visualizer's path of
    that frame, so that it moves with the plate (live and in the recording). Call it
    after the simulator's initialization (the visualizer clears its path then)."""
    X_PW = config.X_WP.inverse()
    curve_P = X_PW.multiply(reference_polyline(config))
    meshcat.SetLine(f"/drake/visualizer/{PLATE_FRAME}/reference_curve", curve_P, 3.0, CURVE_COLOR)


def DrawToolPath(meshcat: Meshcat, p_WT: np.ndarray) -> None:
    """Draws the tool's path, positions ``p_WT`` (N, 3) [m] in W, as a red line
    (``/task/tool_path``, replaced on each call); nothing for fewer than two points."""
    if p_WT.shape[0] >= 2:
        meshcat.SetLine("/task/tool_path", np.ascontiguousarray(p_WT.T), 2.0, TOOL_PATH_COLOR)


def FinishRecording(meshcat: Meshcat, diagram: Diagram, p_WT: np.ndarray) -> str:
    """Draws the tool's path in red, publishes the recording; returns the self-contained
    HTML."""
    DrawToolPath(meshcat, p_WT)
    diagram.GetSubsystemByName("meshcat_visualizer").PublishRecording()
    return meshcat.StaticHtml()


def reference_polyline(config: Config, num_points: int = 2000) -> np.ndarray:
    """Points (3, N) [m] in W of one closed period of the reference curve (or of the
    run) on the plate at rest."""
    params = config.lissajous
    period = params.period()
    span = period if math.isfinite(period) else config.simulation.duration
    ts = np.linspace(0.0, span, num_points)
    X_WP = config.X_WP
    return np.column_stack([lissajous_point(t, params, X_WP).p_WC for t in ts])


# ------------------------------------------------------------------- simulation
@dataclass
class TracingRun:
    """What a simulation produced.

    Attributes:
      summary: the run's summary (``RunSummary``).
      logs: the logged signals (``RunLogs``) when they were kept in memory, else None.
      complete: False when the run was stopped (Ctrl-C) before ``duration``.
      recording_html: the Meshcat recording (when recorded).
    """

    config: Config
    summary: RunSummary
    logs: RunLogs | None
    complete: bool
    wall_time_s: float
    recording_html: str | None = None


class _StopOnInterrupt:
    """While active, Ctrl-C (SIGINT) only asks the simulation loop to stop after the
    current chunk: no exception is raised inside Drake's C++ (or a system's callback)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def _handler(self, signum, frame) -> None:
        self.requested = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


class _LogDrain:
    """Empties the diagram's loggers into a chunk (their memory does not grow)."""

    def __init__(self, diagram: Diagram, context) -> None:
        names = LOG_NAMES + (
            ("collision",) if diagram.HasSubsystemNamed("collision_logger") else ()
        )
        self._logs = {
            name: diagram.GetSubsystemByName(f"{name}_logger").FindMutableLog(context)
            for name in names
        }
        self.last_time = -math.inf  # [s] of the last sample taken

    def take(self) -> LogChunk:
        signals = {}
        times = None
        for name, log in self._logs.items():
            if times is None:
                times = log.sample_times().copy()
            signals[name] = log.data().T.copy()
            log.Clear()
        if times.size:
            self.last_time = float(times[-1])
        return LogChunk(times, signals)


class _ToolPath:
    """The tool tip's positions [m] at about the recording's frame rate (for the red
    path drawn in the recording): one sample in ``every``."""

    def __init__(self, frames_per_second: float, period: float) -> None:
        self._every = max(1, int(round(1.0 / (frames_per_second * period))))
        self._seen = 0
        self._points: list[np.ndarray] = []

    def add(self, p_WT: np.ndarray) -> None:
        first = (-self._seen) % self._every
        self._points.append(p_WT[first :: self._every].copy())  # not a view of the chunk
        self._seen += p_WT.shape[0]

    def points(self) -> np.ndarray:
        return np.concatenate(self._points) if self._points else np.zeros((0, 3))


_P_WT = slice(MEASURE_NAMES.index("p_WT_x"), MEASURE_NAMES.index("p_WT_z") + 1)

#: Target wall time of one simulation chunk [s]: Ctrl-C and progress are handled
#: between chunks, so both react within about this long, whatever the duration.
CHUNK_WALL_TIME = 0.25


def simulate(
    config: Config,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    log_sink=None,
    live: bool = False,
) -> TracingRun:
    """Runs ``config`` with Drake's Simulator; returns the summary (and the logs).

    With ``meshcat``, the run is recorded. With ``live`` too, the scene in ``meshcat``
    also moves as the run goes and the tool's path is redrawn after every chunk, for a
    browser that watches it; the pace is the config's
    ``simulation.simulator.target_realtime_rate`` (Drake's; 0: as fast as it goes).
    ``progress(t, duration)`` is called after every chunk of simulated time (each about
    ``CHUNK_WALL_TIME`` of wall time). ``log_sink`` (``add(chunk)``) receives the logs as
    they come; by default they are kept in memory and returned in ``TracingRun.logs``.
    Ctrl-C stops the run cleanly between chunks: what was simulated is returned with
    ``complete = False``.
    """
    built = BuildTracingDiagram(config, meshcat)
    diagram = built.diagram
    # The summary records the start posture the run had (solved for "auto").
    config = with_start_posture(config, built.arm.q0)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    if live and meshcat is None:
        raise ValueError("simulate(live=True) needs a meshcat to show the run in")
    visualizer = diagram.GetSubsystemByName("meshcat_visualizer") if meshcat else None
    if visualizer is not None:
        visualizer.StartRecording(set_transforms_while_recording=live)
    n = diagram.GetSubsystemByName("measure_evaluator").num_joints
    collision = None
    if diagram.HasSubsystemNamed("collision_evaluator"):
        evaluator = diagram.GetSubsystemByName("collision_evaluator")
        collision = CollisionSummary(evaluator, config.controller.collision.safety_distance)
    memory = None
    if log_sink is None:
        memory = log_sink = MemoryLogSink(
            column_names(n, evaluator.log_names if collision else None)
        )
    summary = SummaryAccumulator(config, built.arm.model)
    tool_path = _ToolPath(config.recording.frames_per_second, config.control_period)
    context = simulator.get_context()
    drain = _LogDrain(diagram, context)

    def hand_over() -> None:
        chunk = drain.take()
        log_sink.add(chunk)
        m = chunk.signals["measures"]
        summary.add(chunk.time, m, chunk.signals["status"])
        if collision is not None:
            collision.add(chunk.signals["collision"])
        tool_path.add(m[:, _P_WT])
        if live:
            DrawToolPath(meshcat, tool_path.points())

    duration = config.simulation.duration
    period = config.control_period
    recording_ends = config.recording.max_duration
    start = time.perf_counter()
    simulator.Initialize()
    if meshcat is not None and config.plate.motion.moving:
        DrawMovingCurve(meshcat, config)
    # Chunks end on control ticks (k h, where Drake stops for the controller's update
    # anyway), so the integration steps, and so the run's numbers, do not depend on how
    # fast the machine went (the chunks are sized by wall time).
    recording_tick = math.ceil(recording_ends / period - 1e-9)
    with _StopOnInterrupt() as stop:
        ticks = 20  # control ticks per chunk, adapted to CHUNK_WALL_TIME
        k = 0
        t = 0.0
        try:
            while t < duration - 1e-12 and not stop.requested:
                k += ticks
                # Each chunk ends at the recording's end too (once), so that it ends there.
                if visualizer is not None:
                    k = min(k, recording_tick)
                t = min(duration, k * period)
                began = time.perf_counter()
                simulator.AdvanceTo(t)
                spent = time.perf_counter() - began
                hand_over()
                if visualizer is not None and k >= recording_tick:
                    visualizer.StopRecording()
                    recording_tick = math.inf
                    summary.warn(
                        f"the recording covers the first {t:g} s of the run "
                        "(recording.max_duration)"
                    )
                if progress is not None:
                    progress(t, duration)
                ticks = min(max(round(ticks * CHUNK_WALL_TIME / max(spent, 1e-6)), 1), 4 * ticks)
        except KeyboardInterrupt:
            stop.requested = True
    complete = not stop.requested
    # Log the final state too (the status of the last tick is published at the end
    # time), unless the loggers' periodic publish already fell on it.
    if drain.last_time < context.get_time() - 1e-9:
        diagram.ForcedPublish(context)
        hand_over()
    wall = time.perf_counter() - start
    if visualizer is not None and math.isfinite(recording_tick):
        visualizer.StopRecording()
    finished = summary.finish(complete, wall)
    if collision is not None:
        finished.collision = collision.to_json()
    run = TracingRun(
        config=config,
        summary=finished,
        logs=memory.logs() if memory is not None else None,
        complete=complete,
        wall_time_s=wall,
    )
    if meshcat is not None:
        run.recording_html = FinishRecording(meshcat, diagram, tool_path.points())
    return run
