"""Running a tracing diagram: Drake's Simulator in chunks, the logs drained into a sink,
the summary accumulated, Ctrl-C handled between chunks, the recording finished.

Notation: W world, T tool tip. Positions [m], time [s].
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram

from redres.diagrams.builders import LOG_NAMES, BuildTracingDiagram, column_names
from redres.diagrams.config import Config
from redres.diagrams.drawing import DrawMovingCurve, DrawToolPath, FinishRecording
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.logs import LogChunk, MemoryLogSink, RunLogs
from redres.diagrams.obstacles import CollisionSummary
from redres.diagrams.scenario import Scenario, resolve_scenario
from redres.diagrams.summary import RunSummary, SummaryAccumulator
from redres.systems.measure_evaluator import P_WT_COLUMNS

__all__ = ["CHUNK_WALL_TIME", "TracingRun", "simulate"]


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


class _LogDrain:
    """Empties the diagram's loggers into a chunk (their memory does not grow)."""

    def __init__(self, diagram: Diagram, context) -> None:
        names = LOG_NAMES
        if diagram.HasSubsystemNamed("collision_logger"):
            names += ("collision",)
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


_P_WT = P_WT_COLUMNS

#: Target wall time of one simulation chunk [s]: Ctrl-C and progress are handled
#: between chunks, so both react within about this long, whatever the duration.
CHUNK_WALL_TIME = 0.25


def simulate(
    config: Config | Scenario,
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
    scenario = resolve_scenario(config)
    # The scenario's config: the summary records the start posture the run had.
    config = scenario.config
    built = BuildTracingDiagram(scenario, meshcat)
    diagram = built.diagram
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    if live and meshcat is None:
        raise ValueError("simulate(live=True) needs a meshcat to show the run in")
    visualizer = diagram.GetSubsystemByName("meshcat_visualizer") if meshcat else None
    if visualizer is not None:
        visualizer.StartRecording(set_transforms_while_recording=live)
    n = diagram.GetSubsystemByName("measure_evaluator").num_joints
    collision = collision_names = None
    if diagram.HasSubsystemNamed("collision_evaluator"):
        evaluator = diagram.GetSubsystemByName("collision_evaluator")
        collision_names = evaluator.log_names
        collision = CollisionSummary(evaluator, config.controller.collision.safety_distance)
    memory = None
    if log_sink is None:
        memory = log_sink = MemoryLogSink(column_names(n, collision_names))
    summary = SummaryAccumulator(config, scenario.model)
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
    with StopOnInterrupt() as stop:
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
