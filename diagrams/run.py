"""Running a tracing diagram: Drake's Simulator in chunks, the logs drained into a sink,
the summary accumulated, Ctrl-C handled between chunks, the recording finished.

Notation: W world, T tool tip. Positions [m], time [s].
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram

from redres.diagrams.builders import BuildTracingDiagram, TracingDiagram, column_names
from redres.diagrams.config import Config
from redres.diagrams.drawing import DrawMovingCurve, DrawToolPath, FinishRecording
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.logs import LogChunk, MemoryLogSink, RunLogs
from redres.diagrams.obstacles import CollisionSummary
from redres.diagrams.scenario import Scenario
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
      recording_html: the Meshcat recording (when recorded; with ``defer_recording``,
        once :meth:`finish_recording` has made it).
      stop_kind, stop_reason: why a run on the bus stopped early ("lost": the
        watchdog; "bad": a bad status) and the one line that says so; else None.
    """

    config: Config
    summary: RunSummary
    logs: RunLogs | None
    complete: bool
    wall_time_s: float
    recording_html: str | None = None
    stop_kind: str | None = None
    stop_reason: str | None = None
    _make_recording: Callable[[], str] | None = field(default=None, repr=False)

    @property
    def recording_pending(self) -> bool:
        """Whether the recording's page is still to be made (``defer_recording``)."""
        return self._make_recording is not None

    def finish_recording(self) -> str | None:
        """The recording's page (``recording_html``), made now if it is pending: a run
        simulated with ``defer_recording`` keeps its frames in its Meshcat until then,
        so call this before that Meshcat records another run."""
        if self._make_recording is not None:
            make, self._make_recording = self._make_recording, None
            self.recording_html = make()
        return self.recording_html

    def keep_recording(self, make: Callable[[], str], defer: bool) -> None:
        """``make()`` makes the page: now, or at :meth:`finish_recording` when ``defer``."""
        self._make_recording = make
        if not defer:
            self.finish_recording()


class _LogDrain:
    """Empties the diagram's loggers into a chunk (their memory does not grow)."""

    def __init__(self, loggers: dict, context) -> None:
        self._logs = {name: logger.FindMutableLog(context) for name, logger in loggers.items()}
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


class _RunOutputs:
    """Where each chunk of a run goes: the log sink (memory by default), the summary,
    the collision summary, the tool's path for the recording (redrawn live)."""

    def __init__(self, built: TracingDiagram, log_sink, live_meshcat) -> None:
        scenario = built.scenario
        config = scenario.config
        n = built.controller.num_joints
        self.collision = None
        collision_names = None
        evaluator = built.collision_evaluator
        self._loggers = built.loggers
        if evaluator is not None:
            collision_names = evaluator.log_names
            safety = config.controller.collision.safety_distance
            self.collision = CollisionSummary(evaluator, safety)
        self.memory = None
        if log_sink is None:
            self.memory = log_sink = MemoryLogSink(column_names(n, collision_names))
        self._sink = log_sink
        self.summary = SummaryAccumulator(
            config, scenario.reference, scenario.model, scenario.kin.velocity_limits
        )
        self.tool_path = _ToolPath(config.recording.frames_per_second, config.control_period)
        self._live = live_meshcat
        self._drain: _LogDrain | None = None

    def start(self, context) -> None:
        self._drain = _LogDrain(self._loggers, context)

    def drain_loggers(self) -> None:
        """The loggers' samples since the last call, to every output."""
        chunk = self._drain.take()
        self._sink.add(chunk)
        m = chunk.signals["measures"]
        self.summary.add(
            chunk.time, m, chunk.signals["status"], chunk.signals["commanded_velocity"]
        )
        if self.collision is not None:
            self.collision.add(chunk.signals["collision"])
        self.tool_path.add(m[:, _P_WT])
        if self._live is not None:
            DrawToolPath(self._live, self.tool_path.points())

    def drain_final(self, diagram: Diagram, context) -> None:
        """The final state too (the status of the last tick is published at the end
        time), unless the loggers' periodic publish already fell on it."""
        if self._drain.last_time < context.get_time() - 1e-9:
            diagram.ForcedPublish(context)
            self.drain_loggers()

    def finish(self, config: Config, complete: bool, wall: float) -> TracingRun:
        finished = self.summary.finish(complete, wall)
        if self.collision is not None:
            finished.collision = self.collision.to_json()
        return TracingRun(
            config=config,
            summary=finished,
            logs=self.memory.logs() if self.memory is not None else None,
            complete=complete,
            wall_time_s=wall,
        )


class _Recording:
    """The Meshcat recording of a run (``visualizer`` None: none), which ends at the
    control tick ``recording.max_duration`` is on (or with the run)."""

    def __init__(self, visualizer, live: bool, max_duration: float, period: float) -> None:
        self._visualizer = visualizer
        self.end_tick = math.inf
        if visualizer is not None:
            visualizer.StartRecording(set_transforms_while_recording=live)
            self.end_tick = math.ceil(max_duration / period - 1e-9)

    def chunk_end(self, k: int) -> int:
        """Where a chunk that would end at tick ``k`` ends: at the recording's end too."""
        return min(k, self.end_tick)

    def after_chunk(self, k: int, t: float, summary: SummaryAccumulator) -> None:
        if k >= self.end_tick:
            self._visualizer.StopRecording()
            self.end_tick = math.inf
            summary.warn(
                f"the recording covers the first {t:g} s of the run (recording.max_duration)"
            )

    def stop(self) -> None:
        if self._visualizer is not None and math.isfinite(self.end_tick):
            self._visualizer.StopRecording()


def _advance_in_chunks(
    simulator: Simulator,
    duration: float,
    period: float,
    recording: _Recording,
    outputs: _RunOutputs,
    progress: Callable[[float, float], None] | None,
) -> bool:
    """Advances to ``duration`` [s] in chunks of whole control ticks sized to
    CHUNK_WALL_TIME, handing each chunk over; returns False when Ctrl-C stopped it.

    Chunks end on control ticks (k h, where Drake stops for the controller's update
    anyway), so the integration steps, and so the run's numbers, do not depend on how
    fast the machine went (the chunks are sized by wall time)."""
    with StopOnInterrupt() as stop:
        ticks = 20  # control ticks per chunk, adapted to CHUNK_WALL_TIME
        k = 0
        t = 0.0
        try:
            while t < duration - 1e-12 and not stop.requested:
                k = recording.chunk_end(k + ticks)
                t = min(duration, k * period)
                began = time.perf_counter()
                simulator.AdvanceTo(t)
                spent = time.perf_counter() - began
                outputs.drain_loggers()
                recording.after_chunk(k, t, outputs.summary)
                if progress is not None:
                    progress(t, duration)
                ticks = min(max(round(ticks * CHUNK_WALL_TIME / max(spent, 1e-6)), 1), 4 * ticks)
        except KeyboardInterrupt:
            stop.requested = True
    return not stop.requested


def simulate(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    log_sink=None,
    live: bool = False,
    record_interrupted: bool = True,
    defer_recording: bool = False,
) -> TracingRun:
    """Runs ``scenario`` (``diagrams.scenario``: ``resolve_scenario(config)`` or
    ``load_scenario(path)``) with Drake's Simulator; returns the summary (and the logs).

    With ``meshcat``, the run is recorded. With ``live`` too, the scene in ``meshcat``
    also moves as the run goes and the tool's path is redrawn after every chunk, for a
    browser that watches it; the pace is the config's
    ``simulation.simulator.target_realtime_rate`` (Drake's; 0: as fast as it goes).
    ``progress(t, duration)`` is called after every chunk of simulated time (each about
    ``CHUNK_WALL_TIME`` of wall time). ``log_sink`` (``add(chunk)``) receives the logs as
    they come; by default they are kept in memory and returned in ``TracingRun.logs``.
    Ctrl-C stops the run cleanly between chunks: what was simulated is returned with
    ``complete = False`` (and its recording, unless ``record_interrupted`` is False:
    the recording's page takes long to make, and longer with more frames). With
    ``defer_recording`` the page is made by ``run.finish_recording()`` (so that a
    caller can write the run's results before it).
    """
    if live and meshcat is None:
        raise ValueError("simulate(live=True) needs a meshcat to show the run in")
    # The scenario's config: the summary records the start posture the run had.
    config = scenario.config
    built = BuildTracingDiagram(scenario, meshcat)
    diagram = built.diagram
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    period = config.control_period
    recording = _Recording(built.visualizer, live, config.recording.max_duration, period)
    outputs = _RunOutputs(built, log_sink, meshcat if live else None)
    context = simulator.get_context()
    outputs.start(context)
    start = time.perf_counter()
    simulator.Initialize()
    if meshcat is not None and config.plate.motion.moving:
        DrawMovingCurve(meshcat, scenario.reference)
    complete = _advance_in_chunks(
        simulator, config.simulation.duration, period, recording, outputs, progress
    )
    outputs.drain_final(diagram, context)
    wall = time.perf_counter() - start
    recording.stop()
    run = outputs.finish(config, complete, wall)
    if meshcat is not None and (complete or record_interrupted):
        points = outputs.tool_path.points()
        run.keep_recording(
            lambda: FinishRecording(meshcat, built.visualizer, points), defer_recording
        )
    return run
