"""The reactive tracing diagram: a PR2 (or any 7-DOF arm) traces a Lissajous curve.

Notation: W world (robot base), E end-effector frame, T tool tip (``X_ET``), P plate
(``X_WP``), C contact frame. Positions [m], angles [rad], time [s].

Two modes of joint-level tracking of the controller's ``commanded_velocity``:

  * ``kinematic`` -- ideal velocity tracking: the joint positions are the integral of the
    command (Drake's ``Integrator``); the plant only draws the arm
    (``MultibodyPositionToGeometryPose``).
  * ``dynamic`` -- a discrete ``MultibodyPlant`` (time step from the config) with gravity;
    the command is integrated into a desired state ``[q_d, qdot_cmd]`` that Drake's
    ``InverseDynamicsController`` tracks with joint torques (applied as generalized forces).

Everything is logged with ``VectorLogSink`` at the control rate: positions, commanded
and measured velocities, the reference, the tool position, the measures and the
controller's status.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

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
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Integrator, LogVectorOutput, Multiplexer
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from diagrams.config import Config, ConfigError
from systems.kinematics import ArmKinematics, KinematicsError, add_arm_model, unknown_frame_error
from systems.lissajous_reference import LissajousParameters, LissajousReference, lissajous_point
from systems.measure_evaluator import MEASURE_NAMES, MeasureEvaluator
from systems.measures import MeasureCache
from systems.qp_controller import STATUS_NAMES, TaskQpController, TaskQpParameters

__all__ = [
    "LOG_NAMES",
    "MakeTracingDiagram",
    "TracingRun",
    "controller_parameters",
    "lissajous_parameters",
    "simulate",
]

#: The loggers of the diagram (subsystems named "<name>_logger"), at the control rate.
LOG_NAMES = (
    "position",
    "commanded_velocity",
    "velocity",
    "reference",
    "p_WT",
    "measures",
    "status",
)


def lissajous_parameters(config: Config) -> LissajousParameters:
    li = config.lissajous
    return LissajousParameters(li.a, li.b, li.omega_x, li.omega_y, li.delta_x, li.delta_y)


def controller_parameters(config: Config) -> TaskQpParameters:
    c = config.controller
    return TaskQpParameters(
        method=c.method,
        feedforward=c.feedforward,
        formulation=c.formulation,
        control_period=config.control_period,
        w_alpha=c.w_alpha,
        w_beta=c.w_beta,
        joint_velocity_weight=c.joint_velocity_weight,
        k0=c.k0,
        b0=c.b0,
        w0=c.w0,
        k1=c.k1,
        w1=c.w1,
        k2=c.k2,
        b2=c.b2,
        w2=c.w2,
        position_limit_margin=c.position_limit_margin,
        velocity_limit_scale=c.velocity_limit_scale,
        active_tolerance=c.active_tolerance,
        eps_abs=c.solver.eps_abs,
        eps_rel=c.solver.eps_rel,
        max_iter=c.solver.max_iter,
        polishing=c.solver.polishing,
    )


# --------------------------------------------------------------------- builders
def AddArmAndPlate(plant: MultibodyPlant, config: Config) -> None:
    """Parses the arm into ``plant`` and draws the plate and the tool (visual only)."""
    try:
        add_arm_model(plant, config.model_path, base_frame=config.arm.base_frame or None)
    except KinematicsError as e:
        raise arm_config_error(config, e) from None
    if not plant.HasFrameNamed(config.arm.end_effector_frame):
        raise arm_config_error(config, unknown_frame_error(plant, config.arm.end_effector_frame))
    size = np.asarray(config.plate.size, float)
    # The plate's top face is its x-y plane (z_P = 0), the box hangs below it.
    X_PB = RigidTransform([0.0, 0.0, -size[2] / 2])
    plant.RegisterVisualGeometry(
        plant.world_body(),
        config.X_WP @ X_PB,
        Box(*size),
        "working_plate",
        np.array([0.80, 0.75, 0.62, 1.0]),
    )
    frame_E = plant.GetFrameByName(config.arm.end_effector_frame)
    X_BE = frame_E.GetFixedPoseInBodyFrame()
    plant.RegisterVisualGeometry(
        frame_E.body(),
        X_BE @ config.X_ET,
        Sphere(0.008),
        "tool_tip",
        np.array([0.95, 0.15, 0.10, 1.0]),
    )


def arm_config_error(config: Config, e: KinematicsError) -> ConfigError:
    """A KinematicsError as a ConfigError naming the arm field and its value."""
    value = getattr(config.arm, e.subject, config.arm.model)
    return ConfigError(f"arm.{e.subject} = {value!r}: {e}")


def arm_kinematics(config: Config) -> ArmKinematics:
    """The arm of ``config`` in a plant of its own; model errors as ConfigError."""
    try:
        return ArmKinematics.from_file(
            config.model_path,
            config.arm.end_effector_frame,
            config.X_ET,
            base_frame=config.arm.base_frame or None,
        )
    except KinematicsError as e:
        raise arm_config_error(config, e) from None


def check_arm(config: Config) -> ArmKinematics:
    """Loads the arm of ``config`` and checks the fields that need it (frames, joints,
    initial positions); raises ConfigError naming the field."""
    kin = arm_kinematics(config)
    check_initial_positions(config, kin)
    return kin


def check_initial_positions(config: Config, kin: ArmKinematics) -> np.ndarray:
    """``arm.initial_positions`` [rad] as an array: the arm's length, within its limits."""
    q0 = np.asarray(config.arm.initial_positions, dtype=float)
    n = kin.num_joints
    if q0.shape != (n,):
        raise ConfigError(
            f"arm.initial_positions has {q0.size} entries: the arm has {n} joints "
            f"({', '.join(kin.joint_names)})"
        )
    lower, upper = kin.position_lower_limits, kin.position_upper_limits
    for i in range(n):
        if not lower[i] <= q0[i] <= upper[i]:
            raise ConfigError(
                f"arm.initial_positions[{i}] = {q0[i]} ({kin.joint_names[i]}): "
                f"must be within [{lower[i]}, {upper[i]}] rad"
            )
    return q0


def AddReferenceAndController(
    builder: DiagramBuilder, config: Config, kin: ArmKinematics
) -> tuple[LissajousReference, TaskQpController, MeasureEvaluator]:
    """The three systems of the paper, wired to each other (not yet to the arm)."""
    reference = builder.AddNamedSystem(
        "lissajous_reference", LissajousReference(lissajous_parameters(config), config.X_WP)
    )
    params = controller_parameters(config)
    # One memo of each tick's measures for both systems (they evaluate the same q).
    cache = MeasureCache(kin)
    controller = builder.AddNamedSystem(
        "task_qp_controller", TaskQpController(kin, params, measure_cache=cache)
    )
    c = config.controller
    w_beta = None if c.method != 1 else c.w_beta
    evaluator = builder.AddNamedSystem(
        "measure_evaluator",
        MeasureEvaluator(kin, c.w_alpha, w_beta, c.formulation, measure_cache=cache),
    )
    for name in ("p_WC", "v_WC", "R_WC"):
        builder.Connect(reference.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("p_WC", "R_WC"):
        builder.Connect(reference.GetOutputPort(name), evaluator.GetInputPort(name))
    return reference, controller, evaluator


def MakeTracingDiagram(config: Config, meshcat: Meshcat | None = None) -> Diagram:
    """Builds the closed-loop tracing diagram for ``config`` (kinematic or dynamic mode).

    Named subsystems: ``plant`` (dynamic mode), ``scene_graph``, ``lissajous_reference``,
    ``task_qp_controller``, ``measure_evaluator``, the loggers ``<name>_logger`` for
    LOG_NAMES, and ``meshcat_visualizer`` when ``meshcat`` is given.
    """
    builder = DiagramBuilder()
    mode = config.simulation.mode
    if mode == "dynamic":
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.simulation.time_step)
        plant.set_name("plant")
    else:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant = MultibodyPlant(config.simulation.time_step)
        plant.set_name("plant")
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    AddArmAndPlate(plant, config)
    plant.Finalize()
    try:
        kin = ArmKinematics(plant, config.arm.end_effector_frame, config.X_ET)
    except KinematicsError as e:
        raise arm_config_error(config, e) from None
    if plant.num_positions() != kin.num_joints:
        raise ConfigError(
            f"arm.model = {config.arm.model!r}: the model has {plant.num_positions()} "
            f"positions but only {kin.num_joints} joints lead to "
            f"{config.arm.end_effector_frame!r}; every moving joint must be on that chain"
        )
    q0 = check_initial_positions(config, kin)
    n = kin.num_joints
    reference, controller, evaluator = AddReferenceAndController(builder, config, kin)
    command = controller.GetOutputPort("commanded_velocity")

    if mode == "kinematic":
        # Ideal velocity tracking: q is the integral of the command.
        arm = builder.AddNamedSystem("kinematic_arm", Integrator(n))
        arm.set_default_integral_value(q0)
        builder.Connect(command, arm.get_input_port())
        position = arm.get_output_port()
        velocity = command
        to_pose = builder.AddNamedSystem(
            "position_to_geometry_pose", MultibodyPositionToGeometryPose(plant)
        )
        builder.Connect(position, to_pose.get_input_port())
        builder.Connect(
            to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
        )
    else:
        plant.SetDefaultPositions(q0)
        desired = builder.AddNamedSystem("desired_position", Integrator(n))
        desired.set_default_integral_value(q0)
        builder.Connect(command, desired.get_input_port())
        mux = builder.AddNamedSystem("desired_state", Multiplexer([n, n]))
        builder.Connect(desired.get_output_port(), mux.GetInputPort("u0"))
        builder.Connect(command, mux.GetInputPort("u1"))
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
        position = split.GetOutputPort("y0")
        velocity = split.GetOutputPort("y1")

    builder.Connect(position, controller.GetInputPort("position"))
    builder.Connect(position, evaluator.GetInputPort("position"))

    period = config.control_period
    ref_mux = builder.AddNamedSystem("reference_vector", Multiplexer([3, 3, 9]))
    for i, name in enumerate(("p_WC", "v_WC", "R_WC")):
        builder.Connect(reference.GetOutputPort(name), ref_mux.GetInputPort(f"u{i}"))
    sources = {
        "position": position,
        "commanded_velocity": command,
        "velocity": velocity,
        "reference": ref_mux.get_output_port(),
        "p_WT": evaluator.GetOutputPort("p_WT"),
        "measures": evaluator.GetOutputPort("measures"),
        "status": controller.GetOutputPort("status"),
    }
    for name in LOG_NAMES:
        logger = LogVectorOutput(sources[name], builder, period)
        logger.set_name(f"{name}_logger")

    if meshcat is not None:
        DrawTaskInMeshcat(meshcat, config, kin, q0)
        params = MeshcatVisualizerParams()
        params.publish_period = 1.0 / config.recording.frames_per_second
        params.role = Role.kIllustration
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params).set_name(
            "meshcat_visualizer"
        )
    diagram = builder.Build()
    diagram.set_name("tracing")
    return diagram


def DrawTaskInMeshcat(meshcat: Meshcat, config: Config, kin: ArmKinematics, q0) -> None:
    """Draws the reference curve on the plate and aims the camera at the arm and plate."""
    meshcat.SetLine(
        "/task/reference_curve", reference_polyline(config), 3.0, Rgba(0.1, 0.3, 0.9, 1.0)
    )
    p_WP = config.X_WP.translation()
    p_WT0 = kin.tool_pose(q0).translation()
    # The base of the arm (W's origin), its tool and the plate in view: look at their
    # middle from the front-left and above, from 1.6 times their spread.
    points = np.vstack((np.zeros(3), p_WT0, p_WP))
    target = points.mean(axis=0)
    spread = max(float(np.max(np.linalg.norm(points - target, axis=1))), 0.3)
    direction = np.array([1.0, 0.8, 0.6]) / np.linalg.norm([1.0, 0.8, 0.6])
    meshcat.SetCameraPose(target + 1.6 * spread * direction + np.array([0, 0, 0.2]), target)


def FinishRecording(meshcat: Meshcat, diagram: Diagram, p_WT: np.ndarray) -> str:
    """Draws the tool's path, publishes the recording; returns the self-contained HTML."""
    if p_WT.shape[0] >= 2:
        meshcat.SetLine(
            "/task/tool_path", np.ascontiguousarray(p_WT.T), 2.0, Rgba(0.9, 0.1, 0.1, 1)
        )
    visualizer = diagram.GetSubsystemByName("meshcat_visualizer")
    visualizer.PublishRecording()
    return meshcat.StaticHtml()


# ------------------------------------------------------------------- simulation
@dataclass
class TracingRun:
    """What a simulation produced.

    Attributes:
      logs: ``name -> array`` with ``time`` (N,) [s] and each LOG_NAMES entry (N, k).
      summary: the run's summary (see ``diagrams.summary``).
      complete: False when the run was interrupted before ``duration``.
    """

    config: Config
    logs: dict[str, np.ndarray]
    summary: dict
    complete: bool
    wall_time_s: float
    column_names: dict[str, list[str]] = field(default_factory=dict)
    recording_html: str | None = None


def _column_names(n: int) -> dict[str, list[str]]:
    joints = [f"q{i}" for i in range(n)]
    return {
        "position": joints,
        "commanded_velocity": joints,
        "velocity": joints,
        "reference": ["p_WC_x", "p_WC_y", "p_WC_z", "v_WC_x", "v_WC_y", "v_WC_z"]
        + [f"R_WC_{c}{r}" for c in "xyz" for r in "xyz"],
        "p_WT": ["p_WT_x", "p_WT_y", "p_WT_z"],
        "measures": list(MEASURE_NAMES),
        "status": list(STATUS_NAMES),
    }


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


def simulate(
    config: Config,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    chunk: float | None = None,
) -> TracingRun:
    """Runs ``config`` with Drake's Simulator; returns the logs and the summary.

    With ``meshcat``, the run is recorded (publish it with ``publish_recording``).
    ``progress(t, duration)`` is called between chunks of simulated time. Ctrl-C
    (KeyboardInterrupt) stops the run cleanly: what was simulated is returned with
    ``complete = False``.
    """
    from diagrams.summary import summarize

    diagram = MakeTracingDiagram(config, meshcat)
    simulator = Simulator(diagram)
    # Continuous states (the integrators) see a command that is constant between
    # ticks: explicit Euler with steps no longer than the shortest period is exact.
    step = config.control_period
    if config.simulation.mode == "dynamic":
        step = min(step, config.simulation.time_step)
    ResetIntegratorFromFlags(simulator, "explicit_euler", step)
    visualizer = diagram.GetSubsystemByName("meshcat_visualizer") if meshcat else None
    if visualizer is not None:
        visualizer.StartRecording(set_transforms_while_recording=False)
    simulator.Initialize()

    duration = config.simulation.duration
    chunk = chunk or max(duration / 200.0, config.control_period)
    complete = True
    start = time.perf_counter()
    with _StopOnInterrupt() as stop:
        try:
            t = 0.0
            while t < duration - 1e-12 and not stop.requested:
                t = min(duration, t + chunk)
                simulator.AdvanceTo(t)
                if progress is not None:
                    progress(t, duration)
        except KeyboardInterrupt:
            stop.requested = True
    complete = not stop.requested
    # Log the final state too (the status of the last tick is published at the end time),
    # unless the loggers' periodic publish already fell on it.
    context = simulator.get_context()
    last = diagram.GetSubsystemByName("status_logger")
    times = last.FindLog(context).sample_times()
    if times.size == 0 or times[-1] < context.get_time() - 1e-9:
        diagram.ForcedPublish(context)
    wall = time.perf_counter() - start
    if visualizer is not None:
        visualizer.StopRecording()

    logs: dict[str, np.ndarray] = {}
    for name in LOG_NAMES:
        logger = diagram.GetSubsystemByName(f"{name}_logger")
        log = logger.FindLog(context)
        if "time" not in logs:
            logs["time"] = log.sample_times().copy()
        logs[name] = log.data().T.copy()
    n = logs["position"].shape[1]
    run = TracingRun(
        config=config,
        logs=logs,
        summary={},
        complete=complete,
        wall_time_s=wall,
        column_names=_column_names(n),
    )
    run.summary = summarize(run)
    if meshcat is not None:
        run.recording_html = FinishRecording(meshcat, diagram, logs["p_WT"])
    return run


def reference_polyline(config: Config, num_points: int = 2000) -> np.ndarray:
    """Points (3, N) [m] of one closed period of the reference curve (or of the run)."""
    params = lissajous_parameters(config)
    period = params.period()
    span = period if math.isfinite(period) else config.simulation.duration
    ts = np.linspace(0.0, span, num_points)
    X_WP = config.X_WP
    return np.column_stack([lissajous_point(t, params, X_WP)[0] for t in ts])
