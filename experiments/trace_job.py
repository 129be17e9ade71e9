"""One ``redres trace`` run written to its output directory (also what each job of
``redres compare``, ``sweep`` and ``reproduce`` does).

Files of ``--out DIR``, in the order they are written:
  * ``logs.npz`` -- every logged signal over time, streamed to disk as the run goes
    (``diagrams.logs``), with column names and the config;
  * ``summary.json`` -- the run's summary, as soon as the logs are whole; its
    ``pictures`` block (``experiments.pictures``) lists the pictures below as missing;
  * ``recording.html`` -- the Meshcat recording (self-contained, opens in a browser);
  * ``tool_path.png``, ``constraints.png``, ``ratios.png`` -- the plots (from a
    decimated copy of the logs of at most ``PLOT_SAMPLES`` samples);
  * ``summary.json`` again, its ``pictures`` block saying which were drawn.

A run stopped by a stop signal (Ctrl-C; SIGTERM, SIGHUP from the command line) during
the simulation (``complete: false``) writes its logs -- uncompressed, a copy instead of a
deflate -- and its summary, and neither its plots nor its recording, so that the command
returns within a second of the signal (on a long run the deflate, the plots and the
recording's page each take longer than that). One that arrives after the simulation
finished keeps the run ``complete: true``: the logs are written (stored uncompressed if
the signal came during their deflate), then the summary, and the pictures not drawn yet
are listed missing. ``redres plots DIR`` (:func:`trace_pictures` from ``logs.npz``)
draws them afterwards.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from redres.diagrams.arm import LoadedArm, load_arm
from redres.diagrams.builders import column_names
from redres.diagrams.config import Config, dump_config, parse_config
from redres.diagrams.drawing import ClearScene
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.logs import LogChunk, NpzLogWriter, RunLogs
from redres.diagrams.obstacles import log_names as collision_log_names
from redres.diagrams.run import TracingRun, simulate
from redres.diagrams.scenario import Scenario
from redres.experiments.outputs import (
    atomic_write_text,
    check_free_space,
    output_error,
    write_json,
)
from redres.experiments.pictures import RECORDING, draw_pictures, with_pictures_missing

__all__ = [
    "DecimatedLogSink",
    "TRACE_FILES",
    "trace_output_bytes",
    "estimate_output_bytes",
    "logs_config",
    "logs_pictures",
    "recording_meshcat",
    "run_trace",
    "trace_pictures",
    "write_plots_from_logs",
]

#: The files a run writes into its ``--out`` (summary.json first: a run removes them in
#: this order before it writes).
TRACE_FILES = (
    "summary.json",
    "logs.npz",
    "recording.html",
    "tool_path.png",
    "constraints.png",
    "ratios.png",
    "collision.png",
)
#: The plots are drawn from at most this many samples per signal.
PLOT_SAMPLES = 20_000
#: Bytes of a recording per frame and drawn body, with a margin over the recordings of
#: the PR2 models (ours and the official one).
RECORDING_BYTES_PER_BODY_FRAME = 250
#: Bytes of a recording besides its frames: Meshcat's page, and the meshes it embeds
#: (per byte of their OBJ and MTL files, with a margin over the Panda's recording).
RECORDING_PAGE_BYTES = 3e6
RECORDING_BYTES_PER_MESH_BYTE = 1.5


_RECORDER = threading.local()


def recording_meshcat():
    """The headless Meshcat (bound to the loopback interface) in which this thread
    records its runs, cleared of the last run's scene (``drawing.ClearScene``): one per
    thread, made at the first recorded run. Each Meshcat is a server with a port and a
    thread of its own, and a diagram that holds one is never freed (a Python
    ``LeafSystem`` keeps its diagram alive in pydrake: RobotLocomotion/drake#22515, #23161), so a
    new Meshcat per run would leave a server -- its thread, its port, its scene -- per
    recorded run behind on a Dask worker (memory and a thread per run; none with this
    one)."""
    meshcat = getattr(_RECORDER, "meshcat", None)
    if meshcat is None:
        from pydrake.geometry import Meshcat, MeshcatParams

        # Not Drake's "Meshcat listening for connections at ...": nobody is meant to
        # connect to a recording's server (``--live`` prints the URL of its own).
        drake_log = logging.getLogger("drake")
        level = drake_log.level
        drake_log.setLevel(max(level, logging.WARNING))
        try:
            meshcat = _RECORDER.meshcat = Meshcat(MeshcatParams(host="localhost"))
        finally:
            drake_log.setLevel(level)
    ClearScene(meshcat)
    return meshcat


class DecimatedLogSink:
    """Keeps every k-th sample of the logs, k doubling whenever more than
    ``max_samples`` would be kept: bounded memory, uniform in time."""

    def __init__(self, columns: dict[str, list[str]], max_samples: int = PLOT_SAMPLES) -> None:
        self._columns = columns
        self._max = max_samples
        self._every = 1
        self._seen = 0
        self._time: list[np.ndarray] = []
        self._signals: dict[str, list[np.ndarray]] = {name: [] for name in columns}

    def add(self, chunk: LogChunk) -> None:
        first = (-self._seen) % self._every
        self._seen += chunk.time.size
        # Copies, not views: a view would keep the whole chunk alive.
        self._time.append(chunk.time[first :: self._every].copy())
        for name in self._columns:
            self._signals[name].append(chunk.signals[name][first :: self._every].copy())
        if sum(a.size for a in self._time) > self._max:
            self._compact()

    def _compact(self) -> None:
        time_ = np.concatenate(self._time)
        signals = {n: np.concatenate(v) for n, v in self._signals.items()}
        # Samples kept so far sit at indices 0, k, 2k, ...: keep the even ones.
        self._time = [time_[::2]]
        self._signals = {n: [a[::2]] for n, a in signals.items()}
        self._every *= 2

    def logs(self) -> RunLogs:
        time_ = np.concatenate(self._time) if self._time else np.zeros(0)
        signals = {
            n: np.concatenate(v) if v else np.zeros((0, len(self._columns[n])))
            for n, v in self._signals.items()
        }
        return RunLogs(time_, signals, self._columns)


class _Tee:
    def __init__(self, *sinks) -> None:
        self._sinks = sinks

    def add(self, chunk: LogChunk) -> None:
        for sink in self._sinks:
            sink.add(chunk)


def trace_output_bytes(config: Config, record: bool, runs: int = 1) -> float:
    """The estimate of ``estimate_output_bytes`` for ``runs`` runs of ``config``, before
    their jobs resolve their scenarios (the arm's description read here for it)."""
    return runs * _output_bytes(config, load_arm(config.arm), record)


def scenario_output_bytes(scenario: Scenario, record: bool) -> float:
    """The estimate of ``estimate_output_bytes`` for a run of ``scenario``."""
    return _output_bytes(scenario.config, scenario.arm, record)


def _output_bytes(config: Config, arm: LoadedArm, record: bool) -> float:
    drawn = arm.drawn_bodies + 1  # and the plate and tool tip, on W and E
    return estimate_output_bytes(config, arm.kin.num_joints, record, drawn, arm.model.meshes.bytes)


def estimate_output_bytes(
    config: Config,
    num_joints: int,
    record: bool,
    drawn_bodies: int = 16,
    mesh_bytes: int = 0,
) -> float:
    """A generous estimate of what a run writes [bytes]: the raw log parts and the
    compressed logs.npz (at most as large) at the control rate, and the recording of
    ``drawn_bodies`` bodies whose mesh files hold ``mesh_bytes``."""
    columns = sum(len(c) for c in column_names(num_joints, collision_log_names(config)).values())
    columns += 1
    samples = config.simulation.duration * config.controller.control_rate + 1
    total = 2.0 * samples * columns * 8
    if record:
        frames = config.simulation.duration * config.recording.frames_per_second
        total += frames * RECORDING_BYTES_PER_BODY_FRAME * max(drawn_bodies, 1)
        total += RECORDING_PAGE_BYTES + RECORDING_BYTES_PER_MESH_BYTE * mesh_bytes
    return total + 5e6  # plots, summary


def trace_pictures(logs: RunLogs, config: Config, out: Path) -> dict[str, Callable]:
    """The plots of a run (file name -> what draws it into ``out``) from its ``logs``
    (every signal, or a decimated copy: at most ``PLOT_SAMPLES`` samples are drawn)."""
    # matplotlib (slow to import) only when the run is over: not before the first tick.
    from redres.experiments.plots import (
        plot_collision,
        plot_constraints,
        plot_ratios,
        plot_tool_path,
    )

    runs = [(f"method {config.controller.method}", logs, config)]
    pictures = {
        "tool_path.png": lambda: plot_tool_path(runs, out / "tool_path.png"),
        "constraints.png": lambda: plot_constraints(runs, out / "constraints.png"),
        "ratios.png": lambda: plot_ratios(runs, out / "ratios.png"),
    }
    if "collision" in logs.columns:
        pictures["collision.png"] = lambda: plot_collision(logs, config, out / "collision.png")
    return pictures


def _plot_names(config: Config) -> list[str]:
    names = ["tool_path.png", "constraints.png", "ratios.png"]
    return names + (["collision.png"] if collision_log_names(config) else [])


#: The summary's warning of a run stopped during its simulation, whose plots and
#: recording are not written.
INTERRUPTED_OUTPUTS = (
    "the run was interrupted: its plots and recording were not written (so that Ctrl-C "
    "returns at once); `redres plots DIR` draws the plots from DIR/logs.npz"
)


def logs_config(path: str | Path) -> Config:
    """The configuration a run's ``logs.npz`` stores (the one it ran)."""
    with np.load(path) as data:
        return parse_config(str(data["config_yaml"]), f"{path} (config_yaml)")


def logs_pictures(out: str | Path) -> dict[str, Callable]:
    """:func:`trace_pictures` of the run whose outputs are in ``out``, drawn from its
    ``logs.npz`` (every k-th sample, at most ``PLOT_SAMPLES``) and the configuration
    stored in it (``redres plots``), read when the first is drawn."""
    out = Path(out)
    path = out / "logs.npz"
    config = logs_config(path)
    loaded = []

    def logs() -> RunLogs:
        if not loaded:
            loaded.append(RunLogs.load(path, max_samples=PLOT_SAMPLES))
        return loaded[0]

    return {
        name: (lambda name=name: trace_pictures(logs(), config, out)[name]())
        for name in _plot_names(config)
    }


def write_plots_from_logs(out: str | Path) -> list[Path]:
    """Draws the plots of the run whose outputs are in ``out`` from its ``logs.npz``
    (:func:`logs_pictures`; what ``redres plots`` does for a run, which also writes the
    summary's pictures block); returns the paths written."""
    return [draw() for draw in logs_pictures(out).values()]


def run_trace(
    scenario: Scenario,
    out: Path,
    record: bool = True,
    progress: Callable[[float, float], None] | None = None,
    meshcat=None,
    live: bool = False,
    summary_only: bool = False,
    runner: Callable[..., TracingRun] = simulate,
    final_out: Path | None = None,
) -> TracingRun:
    """Simulates ``scenario`` (recorded in this thread's headless Meshcat,
    :func:`recording_meshcat`, when ``record``, or in ``meshcat`` when given) and
    writes every output into ``out``, which must exist (an earlier run's files in it,
    ``TRACE_FILES``, removed first). With ``live`` (and
    ``meshcat``), the run is shown in ``meshcat`` as it goes (``simulate``). Raises
    OutputError when the outputs would not fit on the disk (checked before the run) or
    cannot be written (a picture that cannot: after summary.json says it is missing).
    The results (logs.npz, summary.json) are written before the pictures (the module
    docstring); a stop signal while they are written is taken once they are whole, one
    while the pictures are drawn ends the drawing. With ``summary_only`` only
    summary.json is written (no logs, no
    plots, no recording: what a ``TraceJob(summary_only=True)`` keeps). ``runner`` runs
    the diagram (``simulate``'s arguments; e.g. ``diagrams.bus_run.run_on_bus``, the
    robot on the bus). ``final_out``: where the files will be when ``out`` is a
    temporary folder (a job's), for the summary's ``redres plots`` command."""
    config = scenario.config
    n = scenario.kin.num_joints
    check_free_space(out, scenario_output_bytes(scenario, record), "this run's outputs")
    # An earlier run's files in ``out`` (``--force``) go, not only those this run writes
    # again: a recording beside a run without one would belong to another run.
    for name in TRACE_FILES:
        try:
            (out / name).unlink(missing_ok=True)
        except OSError as e:
            raise output_error(out / name, e, "remove") from None
    if summary_only:
        with StopOnInterrupt():  # the summary is written whole, whatever comes
            run = simulate(scenario, progress=progress, log_sink=_Tee())
            write_json(out / "summary.json", run.summary.to_json())
        return run
    if record and meshcat is None:
        meshcat = recording_meshcat()
    columns = column_names(n, collision_log_names(config))
    try:
        writer = NpzLogWriter(out / "logs.npz", columns, dump_config(config))
    except OSError as e:
        raise output_error(out / "logs.npz", e) from None
    plots = DecimatedLogSink(columns)
    # From here to the summary written, a stop signal is a request: the simulation
    # stops at its next chunk (or does not start), the results are written whole.
    with StopOnInterrupt() as stop:
        try:
            run = runner(
                scenario,
                meshcat=meshcat,
                progress=progress,
                log_sink=_Tee(writer, plots),
                live=live,
                record_interrupted=False,
                defer_recording=True,
            )
            writer.close(compress=run.complete, stop=lambda: stop.requested)
        except OSError as e:
            writer.abort()
            raise output_error(out / "logs.npz", e) from None
        except BaseException:
            writer.abort()
            raise
        if not run.complete and run.stop_kind is None:  # stopped (drive says why else)
            run.summary.warnings.append(INTERRUPTED_OUTPUTS)
        names = ([RECORDING] if record else []) + _plot_names(config)
        shown = final_out or out
        summary = with_pictures_missing(run.summary.to_json(), shown, names)
        write_json(out / "summary.json", summary)
    if not run.complete or stop.requested:
        return run
    pictures = {}
    if run.recording_pending:  # first: only this run can make it
        pictures[RECORDING] = lambda: atomic_write_text(out / RECORDING, run.finish_recording())
    pictures |= trace_pictures(plots.logs(), config, out)
    draw_pictures(out / "summary.json", summary, pictures, shown)
    return run
