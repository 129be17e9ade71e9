"""Reliability of runs and of the command line: bad input gets a one-line error and exit
status 2; hard tasks run to the end with warnings and nothing non-finite; faults fall
back safely and are counted; Ctrl-C stops cleanly; outputs are never half-written or
overwritten; parallel runs do not interfere; long runs have bounded memory. (The
measures' properties over random configurations: tests/systems/test_measure_properties.py.)"""

import json
import math
import re
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import pytest
from helpers import (
    PRISMATIC_URDF,
    REDRES,
    ROOT,
    assert_same_run,
    recording_commands,
    redres,
)

from redres.diagrams import run as run_module
from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import simulate
from redres.models.descriptions import resolve_package_directory

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

# ------------------------------------------------------------ bad input, exit 2


def _bad_inputs(tmp):
    (tmp / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    (tmp / "prismatic.urdf").write_text(PRISMATIC_URDF)
    (tmp / "malformed.yaml").write_text("controller: {method: [0\n")
    (tmp / "uses_package.urdf").write_text(
        PRISMATIC_URDF.replace(
            '<link name="base"/>',
            '<link name="base"><visual><geometry><mesh filename="package://nowhere/m.stl"/>'
            "</geometry></visual></link>",
        )
    )
    erd = resolve_package_directory("pip:example-robot-data")
    pr2 = erd / "robots" / "pr2_description" / "urdf" / "pr2.urdf"
    return [
        # (yaml, expected message)
        ("lissajous: {a: 0}", "lissajous.a = 0.0: must be > 0"),
        ("lissajous: {omega_y: .nan}", "lissajous.omega_y = nan: must be a finite number"),
        ("controller: {control_rate: -200}", "controller.control_rate = -200.0: must be > 0"),
        ("controller: {b2: 1.2}", "controller.b2 = 1.2: must be in (0, 1]"),
        ("controller: {b0: -0.1}", "controller.b0 = -0.1: must be >= 0"),
        ("controller: {w2: -1}", "controller.w2 = -1.0: must be > 0"),
        ("controller: {method: 5}", "controller.method = 5: must be one of 0, 1, 2"),
        ("simulation: {duration: -3}", "simulation.duration = -3.0: must be > 0"),
        (
            "simulation: {mode: dynamic, time_step: 0.0007}",
            "the control period 1/controller.control_rate = 0.005 s must be a whole multiple",
        ),
        ("controler: {method: 1}", "unknown key 'controler'"),
        (
            "arm: {initial_positions: [0, 0, 0]}",
            "arm.initial_positions has 3 entries: the arm has 7 joints",
        ),
        (
            "arm: {initial_positions: [0, 0, 0, 0.5, 0, 0, 0]}",
            "arm.initial_positions[3] = 0.5 (l_elbow_flex_joint): must be within [-2.3213, 0.0]",
        ),
        ("arm: {model: nowhere.urdf}", "arm.model = 'nowhere.urdf': model file not found"),
        (f"arm: {{model: {tmp / 'broken.urdf'}}}", "could not parse model file"),
        (
            "arm: {end_effector_frame: gripper}",
            "arm.end_effector_frame = 'gripper': unknown end-effector frame 'gripper'",
        ),
        ("arm: {base_frame: plinth}", "arm.base_frame = 'plinth': unknown base frame 'plinth'"),
        (
            f"arm: {{model: {tmp / 'prismatic.urdf'}, end_effector_frame: carriage, "
            "initial_positions: [0.5]}",
            "arm.model = '" + str(tmp / "prismatic.urdf") + "': joint 'slide' is of type",
        ),
        # ---- published descriptions
        (  # the official PR2 file, with no map for its package
            f"arm: {{model: {pr2}, base_frame: base_link}}",
            f"arm.packages = {{}}: package 'example-robot-data' of "
            f"'package://example-robot-data/robots/pr2_description/meshes/base_v0/base.stl' "
            f"(in {pr2}) is not known: map it to its folder with arm.packages:",
        ),
        (
            f"arm: {{model: {tmp / 'uses_package.urdf'}, end_effector_frame: carriage, "
            "locked_positions: {slide: 0.5}, initial_positions: [0.5]}",
            "package 'nowhere' of 'package://nowhere/m.stl' (in " + str(tmp / "uses_package.urdf"),
        ),
        ("arm: {model: 'package://nowhere/robot.urdf'}", "arm.packages = {}: package 'nowhere'"),
        (
            "arm: {packages: {tools: /no/such/folder}}",
            "arm.packages = {'tools': '/no/such/folder'}: package 'tools': no such directory",
        ),
        (
            "arm: {packages: {tools: 'pip:no-such-distribution'}}",
            "the Python distribution 'no-such-distribution' is not installed",
        ),
        ("arm: {packages: {tools: ''}}", "arm.packages.tools is empty"),
        (
            "arm: {locked_positions: {elbow: 0}}",
            "arm.locked_positions = {'elbow': 0.0}: unknown joint 'elbow'; the model's moving "
            "joints: l_elbow_flex_joint",
        ),
        (
            "arm: {locked_positions: {l_elbow_flex_joint: 0.5}}",
            "joint 'l_elbow_flex_joint' = 0.5: must be within [-2.3213, 0.0] rad",
        ),
        ("arm: {locked_positions: [elbow]}", "arm.locked_positions = ['elbow']: must be a mapping"),
        (  # the official PR2 with its torso free: a prismatic joint on the chain
            "arm: {model: 'package://example-robot-data/robots/pr2_description/urdf/pr2.urdf', "
            "packages: {example-robot-data: 'pip:example-robot-data'}, base_frame: base_link}",
            "joint 'torso_lift_joint' is of type 'prismatic': ArmKinematics supports revolute "
            "joints only (hold it fixed with locked_positions)",
        ),
        (
            "arm: {initial_positions: automatic}",
            "arm.initial_positions = 'automatic': must be a list of joint positions [rad] or "
            "'auto'",
        ),
        (
            "arm: {initial_positions: auto}\nplate: {xyz: [2.0, 0.3, 0.65]}",
            "arm.initial_positions = 'auto': no start posture found from 17 seeds: the tool tip "
            "cannot reach p_WC(0)",
        ),
        (  # a wrist held straight cannot turn the tool to an upside-down plate
            "arm: {initial_positions: auto, locked_positions: {l_wrist_flex_joint: 0, "
            "l_wrist_roll_joint: 0, l_forearm_roll_joint: 0}}\nplate: {rpy: [3.14159, 0, 0]}",
            "arm.initial_positions = 'auto': no start posture found from 17 seeds: the tool tip "
            "reaches p_WC(0) but z_T cannot be within 15 deg of the plate normal there",
        ),
        (
            "arm: {start_eta0: 0.5}",
            "arm.start_eta0 = 0.5: not reachable: no posture with eta0 = 0.5 (within 0.001) was "
            "found; the largest eta0 found with the tool there is 0.131",
        ),
        ("arm: {start_eta0: -1}", "arm.start_eta0 = -1.0: must be > 0"),
    ]


BAD_INPUT_COUNT = 32


def test_every_bad_input_is_checked(tmp_path):
    assert len(_bad_inputs(tmp_path)) == BAD_INPUT_COUNT


@pytest.mark.parametrize("index", range(BAD_INPUT_COUNT))
def test_bad_configuration_exits_2_with_one_line(tmp_path, index, redres_main):
    text, message = _bad_inputs(tmp_path)[index]
    config = tmp_path / "config.yaml"
    config.write_text(text + "\n")
    proc = redres_main(
        "trace", "--config", config, "--duration", "1", "--no-record", "--out", tmp_path / "out"
    )
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("INFO:drake")]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("redres trace: error: ")
    assert message in lines[0], lines[0]
    # Nothing written: the output directory is made only after the model has loaded.
    assert not (tmp_path / "out").exists()


def test_a_rejected_run_leaves_its_output_directory_usable(tmp_path, redres_main):
    bad = tmp_path / "bad.yaml"
    bad.write_text("arm: {model: nowhere.urdf}\n")
    out = tmp_path / "out"
    assert redres_main("trace", "--config", bad, "--out", out).returncode == 2
    assert not out.exists() or not [p for p in out.iterdir() if not p.name.startswith(".")]
    proc = redres_main("trace", "--duration", "1", "--no-record", "--out", out)
    assert proc.returncode == 0, proc.stderr


def test_malformed_yaml_and_missing_file(tmp_path, redres_main):
    _bad_inputs(tmp_path)
    proc = redres_main("trace", "--config", tmp_path / "malformed.yaml", "--out", tmp_path / "o")
    assert proc.returncode == 2 and "malformed YAML (line" in proc.stderr
    proc = redres_main("optimize", "--measure", "eta0", "--config", tmp_path / "none.yaml")
    assert proc.returncode == 2 and "configuration file not found" in proc.stderr


def test_debug_shows_the_traceback(tmp_path):
    proc = redres("--debug", "trace", "--config", tmp_path / "none.yaml")
    assert proc.returncode != 0 and "Traceback" in proc.stderr


# ------------------------------------------------------------------ hard tasks
def _hard(**changes) -> Config:
    c = Config()
    c.simulation.duration = 8.0
    for dotted, value in changes.items():
        section, key = dotted.split("__")
        setattr(getattr(c, section), key, value)
    return c


HARD_TASKS = {
    # the whole curve beyond the arm's reach
    "out_of_reach": (dict(plate__xyz=[1.6, 0.3, 0.65]), ["tool was more than", "eta0 was below"]),
    # a curve 0.9 m wide: parts beyond reach, the arm stretched through singular regions
    "partly_out_of_reach": (dict(lissajous__a=0.45), ["tool was more than", "eta0 was below"]),
    # the plate upside down: z_T must turn through 180 deg to get into the cone
    "orientation": (dict(plate__rpy=[math.pi, 0.0, 0.0]), ["eta2 was below"]),
    # started stretched out: eta0 = 0
    "singular_start": (dict(arm__initial_positions=[0.0] * 7), ["eta0 was below"]),
}


@pytest.mark.parametrize("name", sorted(HARD_TASKS))
def test_hard_tasks_complete_with_warnings_and_nothing_non_finite(name):
    changes, expected = HARD_TASKS[name]
    run = simulate(resolve_scenario(_hard(**changes)))
    s = run.summary
    assert run.complete and s.complete
    for key, value in run.logs.items():
        assert np.all(np.isfinite(value)), key
    json.dumps(s.to_json(), allow_nan=False)  # no NaN or inf anywhere in the summary
    text = " ".join(s.warnings)
    for phrase in expected:
        assert phrase in text, s.warnings
    # the slacks took what could not be done, and no tick needed the fallback
    assert s.solver.fallback_ticks == 0


def test_hard_task_through_the_cli_exits_0(tmp_path, redres_main):
    config = tmp_path / "far.yaml"
    config.write_text("plate: {xyz: [1.6, 0.3, 0.65]}\n")
    proc = redres_main(
        "trace", "--config", config, "--duration", "2", "--no-record", "--out", tmp_path / "o"
    )
    assert proc.returncode == 0, proc.stderr
    assert "warning:" in proc.stdout
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["warnings"]


# ----------------------------------------------------------------------- faults
class _FlakySolver:
    """OSQP, except that every fifth call fails."""

    def __init__(self):
        from pydrake.solvers import OsqpSolver

        self._osqp = OsqpSolver()
        self.calls = 0

    def Solve(self, prog, guess, options, result):
        from pydrake.solvers import SolutionResult

        self.calls += 1
        if self.calls % 5 == 0:
            result.set_solution_result(SolutionResult.kIterationLimit)
            return
        self._osqp.Solve(prog, guess, options, result)


def test_injected_solver_failures_in_the_loop_are_counted_and_safe(monkeypatch):
    import redres.systems.qp_controller as qc

    solver = _FlakySolver()
    original = qc.TaskQp.__init__

    def init(self, kin, params, solver_arg=None, *rest):
        original(self, kin, params, solver, *rest)

    monkeypatch.setattr(qc.TaskQp, "__init__", init)
    run = simulate(resolve_scenario(_hard(simulation__duration=2.0)))
    s = run.summary
    assert s.solver.fallback_ticks == s.solver.failures == 400 // 5
    assert any("fell back to zero velocity" in w for w in s.warnings)
    assert run.logs.column("status", "fallback_count")[-1] == 80
    # a fallback tick commands exactly zero
    fallback = run.logs.column("status", "fallback")[1:] == 1
    np.testing.assert_array_equal(run.logs["commanded_velocity"][1:][fallback], 0.0)
    assert np.all(np.isfinite(run.logs["commanded_velocity"]))


def test_non_finite_reference_in_the_loop_falls_back(monkeypatch):
    """A reference that turns NaN for a while: zero commands, counted, then recovery."""
    import redres.systems.lissajous_reference as lr

    original = lr.lissajous_vector

    def flaky(t, params, R_WP, p_WP, w_WP, v_WP, out):
        original(t, params, R_WP, p_WP, w_WP, v_WP, out)
        if 0.5 <= t < 0.6:
            out[0:3] = np.nan

    monkeypatch.setattr(lr, "lissajous_vector", flaky)
    run = simulate(resolve_scenario(_hard(simulation__duration=1.5)))
    s = run.summary
    assert s.solver.fallback_ticks == 20  # 0.1 s at 200 Hz
    assert np.all(np.isfinite(run.logs["commanded_velocity"]))
    assert np.all(np.isfinite(run.logs["position"]))


def test_ctrl_c_stops_cleanly_and_writes_what_ran(long_run):
    """Ctrl-C to a recorded run under way (the long run below): exit 130, the logs and
    the summary of what ran, nothing half-written."""
    out = long_run.out
    assert long_run.status == 130, long_run.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["duration_s"] < LONG_DURATION
    # Not the recording nor the plots: Ctrl-C returns at once (test_interrupt_latency).
    assert not (out / "recording.html").exists() and not list(out.glob("*.png"))
    assert any("plots and recording were not written" in w for w in s["warnings"])
    logs = np.load(out / "logs.npz")
    assert logs["time"][-1] == pytest.approx(s["duration_s"], abs=0.01)
    assert not list(out.glob(".*.redres-tmp-*"))


# -------------------------------------------------------- outputs and parallel
def test_parallel_runs_into_different_directories_do_not_interfere(tmp_path, redres_main):
    procs = [
        subprocess.Popen(
            [
                *REDRES,
                "trace",
                "--duration",
                "2",
                "--method",
                str(k),
                "--out",
                str(tmp_path / name),
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, k in (("run1", 1), ("run1_again", 1), ("run2", 2))
    ]
    # Two identical runs and a third, all at once, each recorded in a Meshcat server of
    # its own process (a port taken twice would fail a run), none printing its address.
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [o[1][-500:] for o in outs]
    assert not any("Meshcat listening" in err for _, err in outs)
    recordings = [
        recording_commands((tmp_path / name / "recording.html").read_text())
        for name in ("run1", "run1_again", "run2")
    ]
    assert recordings[0] == recordings[1] != recordings[2]
    a = json.loads((tmp_path / "run1" / "summary.json").read_text())
    single = redres_main(  # the same run alone, in this process
        "trace", "--duration", "2", "--method", "2", "--no-record", "--out", tmp_path / "alone"
    )
    assert single.returncode == 0
    b = json.loads((tmp_path / "run2" / "summary.json").read_text())
    a2 = json.loads((tmp_path / "run1_again" / "summary.json").read_text())
    assert_same_run(a, a2)
    c = json.loads((tmp_path / "alone" / "summary.json").read_text())
    assert a["method"] == 1 and b["method"] == 2
    assert_same_run(b, c)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    from redres.experiments.outputs import atomic_write

    target = tmp_path / "x.json"
    target.write_text("old")

    def failing(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, failing)
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


# ------------------------------------------------------------------- long runs
#: The long run's simulated duration [s]: far beyond what it runs before Ctrl-C.
LONG_DURATION = 100000


@dataclass
class LongRun:
    """What the long run left: its output folder, its progress lines on stderr (each
    with the time.time() it was read), the resident memory [B] at 220 s and at 420 s of
    simulated time, the seconds from Ctrl-C to its exit, its exit status and stderr."""

    out: Path
    progress: list[tuple[float, str]]
    rss: tuple[int, int]
    latency: float
    status: int
    stderr: str


@pytest.fixture(scope="module")
def long_run(tmp_path_factory) -> LongRun:
    """``redres trace --duration 100000``, recorded (the recording stops at
    recording.max_duration, here 30 s), its progress read on a pipe and its memory
    sampled until 420 s of simulated time, then Ctrl-C: one run that the memory, the
    steady-progress and the Ctrl-C tests read."""
    tmp = tmp_path_factory.mktemp("long")
    config = tmp / "long.yaml"
    config.write_text("recording: {max_duration: 30}\n")
    out = tmp / "long"
    proc = subprocess.Popen(
        [*REDRES, "trace", "--config", str(config), "--duration", str(LONG_DURATION)]
        + ["--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[tuple[float, str]] = []
    try:
        p = psutil.Process(proc.pid)
        _wait_for_simulated_time(proc, 220.0, lines)
        first = p.memory_info().rss
        _wait_for_simulated_time(proc, 420.0, lines)
        second = p.memory_info().rss
    finally:
        sent = time.time()
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=120)
    latency = time.time() - sent
    stderr = "".join(line for _, line in lines) + rest
    progress = [(t, line) for t, line in lines if line.startswith("trace [")]
    return LongRun(out, progress, (first, second), latency, proc.returncode, stderr)


def test_memory_stays_flat_over_a_long_run(long_run):
    """A run far longer than its recording: the resident memory of the process, sampled
    at 220 s and at 420 s of simulated time (read off its progress lines, so that the
    window is the same on a slow machine and a fast one: 40 000 log samples, 5.8 MB of
    logs at the control rate), grows by less than 4 MB. What is held grows with
    nothing: the logs go to disk chunk by chunk, the summary is incremental, the plots'
    copy is decimated to at most 20 000 samples (9.4 MB: full at 100 s, halved, full
    again at 200 s, and so on, in the same array), the recording stops at
    recording.max_duration (here 30 s), and the tool path drawn in it keeps 8 points per
    simulated second. Before 200 s the process grows by design (the plots' copy filling
    up), so the window is read in simulated time: sampled by wall time instead, it fell
    before 200 s on a slower machine and saw that growth."""
    assert long_run.status == 130, long_run.stderr[-2000:]
    first, second = long_run.rss
    growth_mb = (second - first) / 1e6
    assert growth_mb < 4.0, (first / 1e6, second / 1e6)
    s = json.loads((long_run.out / "summary.json").read_text())
    assert any("recording covers the first 30 s" in w for w in s["warnings"])


def _wait_for_simulated_time(proc, t: float, lines: list, timeout: float = 300.0) -> None:
    """Reads the process's progress lines ("trace [...]  t = <s> / ...") until one says
    its simulated time is at least ``t`` [s]; what it read is appended to ``lines``."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        read = _wait_for_progress(proc, "trace [", deadline - time.time())
        lines += read
        for _, line in read:
            match = re.search(r"t =\s*([0-9.]+) /", line)
            if match and float(match.group(1)) >= t:
                return
    raise AssertionError(f"the run did not reach {t} s of simulated time in {timeout} s")


def _wait_for_progress(proc, text: str, timeout: float = 120.0) -> list[tuple[float, str]]:
    """Reads the process's stderr until a line with ``text``; returns (time, line)s."""
    lines = []
    deadline = time.time() + timeout
    while time.time() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append((time.time(), line))
        if text in line:
            return lines
    raise AssertionError(f"no progress line with {text!r}: {lines[-5:]}")


def test_ctrl_c_stops_a_very_long_run_within_seconds_with_steady_progress(long_run):
    """The long run (420 s simulated, many seconds of wall time, before Ctrl-C): the
    progress, on a pipe, is a line at least every 2 s from the first on; Ctrl-C stops
    the run within a few seconds: the loop checks between chunks of ~0.25 s of wall
    time, then the outputs of what ran are written (the bound, 10 s, is loose: a loaded
    machine may be slow)."""
    assert long_run.status == 130
    assert long_run.latency < 10.0, long_run.latency
    gaps = np.diff([t for t, _ in long_run.progress])
    assert len(long_run.progress) >= 3 and np.max(gaps) < 3.5, gaps
    s = json.loads((long_run.out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["duration_s"] < LONG_DURATION


def test_the_run_does_not_depend_on_how_it_is_chunked(monkeypatch):
    """Chunks are sized by wall time, so they differ from machine to machine and run to
    run; they end on control ticks, so the trajectory is the same to the bit."""
    config = Config()
    config.simulation.duration = 2.0  # [s]
    runs = []
    for chunk_wall_time in (0.25, 1e-4, 3.7e-3):  # [s]: ~every tick, odd sizes, the default
        monkeypatch.setattr(run_module, "CHUNK_WALL_TIME", chunk_wall_time)
        runs.append(simulate(resolve_scenario(config)).logs)
    for logs in runs[1:]:
        for name in ("time", "position", "commanded_velocity", "measures"):
            np.testing.assert_array_equal(logs[name], runs[0][name], err_msg=name)
