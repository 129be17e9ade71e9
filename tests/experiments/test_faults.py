"""Nothing a run produced is lost, whatever instant a signal or a fault hits: each
command stopped by SIGINT, SIGTERM or SIGHUP at instants over its whole life (while it
starts, in the simulation, just after it, while its results are written, while its
pictures are drawn), killed by SIGKILL while it writes, or given a full disk -- and each
time what is on disk checked: every results file and picture there is whole (the JSON
parse, the npz load, the PNGs end with their last chunk), a finished simulation is kept
``complete: true``, an unfinished one ``complete: false``, the pictures block says
which pictures are missing, and ``redres plots`` draws them.

The instants are deterministic (``faults``: the process signals itself at a named hook,
no timing). SIGINT, SIGTERM and SIGHUP are sent in this process (``redres_main``); the
engine's commands run their jobs with ``faults.SerialEngine`` here (the stop of a real
cluster: the subprocess tests below, test_sweep.py and test_interrupt_latency.py).
SIGKILL, which ends the process, in subprocesses (``fault_cli.py``), marked slow.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import faults
import numpy as np
import pytest
from faults import SerialEngine, use_serial_engine
from helpers import PIXEL, ROOT, TESTS, figures_as_pixels

from redres.models.files import is_temporary

SIGINT, SIGTERM, SIGHUP, SIGKILL = signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGKILL
#: The exit status of a command stopped by each signal (the shell's 128 + number).
STATUS = {SIGINT: 130, SIGTERM: 143, SIGHUP: 129}
PLOTS = ["tool_path.png", "constraints.png", "ratios.png"]
#: A short run: what is checked does not depend on its length.
TRACE = ("trace", "--duration", "0.5")


# ------------------------------------------------------------------- on disk
def _final_files(out: Path) -> list[Path]:
    """The files under their final names (none inside a temporary folder)."""
    return [
        p
        for p in out.rglob("*")
        if p.is_file() and not any(is_temporary(q) for q in [p, *p.relative_to(out).parents])
    ]


def assert_whole(out: Path) -> None:
    """Every results file and picture under its final name in ``out`` is whole."""
    for p in _final_files(out):
        if p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".npz":
            with np.load(p) as z:
                for name in z.files:
                    z[name]
        elif p.suffix == ".png":
            assert p.read_bytes().endswith(b"IEND\xaeB`\x82"), p
        elif p.suffix == ".html":
            assert p.read_text().rstrip().endswith("</html>"), p


def temporaries(out: Path) -> list[Path]:
    return sorted(p for p in out.rglob("*") if is_temporary(p))


def pictures_of(results: Path) -> dict:
    """The pictures block of a results file, checked against the disk: what it says is
    drawn is there."""
    block = json.loads(results.read_text())["pictures"]
    for name in block["drawn"]:
        assert (results.parent / name).is_file(), name
    assert block["command"] == f"redres plots {results.parent}"
    return block


def stopped_by(proc, sig) -> None:
    """The exit status of ``sig``, no traceback."""
    assert proc.returncode == STATUS[sig], proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]


@pytest.fixture
def fault():
    """``fault(instant, sig)`` arms a fault (``faults.arm``) until ``fault.undo()`` or
    the test's end."""
    patch = pytest.MonkeyPatch()

    def armed(instant: str, sig) -> None:
        faults.arm(patch, instant, sig)

    armed.undo = patch.undo
    yield armed
    patch.undo()


# --------------------------------------------------------------------- trace
def _trace(redres_main, out: Path, *args):
    return redres_main(*TRACE, "--out", out, *args)


@pytest.mark.parametrize("sig", [SIGTERM, SIGINT])
def test_trace_stopped_while_it_starts_writes_nothing(tmp_path, fault, redres_main, sig):
    fault("start", sig)
    proc = _trace(redres_main, tmp_path / "out", "--no-record")
    stopped_by(proc, sig)
    assert f"interrupted ({signal.Signals(sig).name})" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_trace_stopped_while_its_diagram_is_built_writes_an_empty_run(tmp_path, fault, redres_main):
    """The output directory ready, the simulation not started: it does not start, and what
    a stopped run writes is written (no tick: the initial state alone)."""
    fault("diagram", SIGTERM)
    out = tmp_path / "out"
    stopped_by(_trace(redres_main, out, "--no-record"), SIGTERM)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["duration_s"] == 0.0 and s["ticks"] == 1
    with np.load(out / "logs.npz") as logs:
        assert logs["time"].size >= 1 and not np.any(logs["time"])  # t = 0 only
    assert not temporaries(out)
    assert_whole(out)


@pytest.mark.parametrize("sig", [SIGTERM, SIGHUP])
def test_trace_stopped_in_the_simulation_keeps_what_ran(tmp_path, fault, redres_main, sig):
    fault("simulation", sig)
    out = tmp_path / "out"
    stopped_by(_trace(redres_main, out, "--no-record"), sig)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["duration_s"] < 0.5
    with np.load(out / "logs.npz") as logs:
        assert logs["time"][-1] == pytest.approx(s["duration_s"], abs=1e-9)
    assert pictures_of(out / "summary.json")["missing"] == PLOTS
    assert not list(out.glob("*.png")) and not temporaries(out)
    assert_whole(out)


@pytest.mark.parametrize(
    "instant, sig",
    [("after", SIGTERM), ("after", SIGINT), ("logs", SIGTERM), ("write:summary.json", SIGTERM)],
)
def test_trace_stopped_after_its_simulation_keeps_it_complete(
    tmp_path, fault, redres_main, instant, sig
):
    """Just after the simulation, while the logs are assembled, while the summary is
    written: the run stays complete, its results are written whole (the signal taken
    once they are), the pictures are not drawn."""
    fault(instant, sig)
    out = tmp_path / "out"
    stopped_by(_trace(redres_main, out, "--no-record"), sig)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and s["duration_s"] == pytest.approx(0.5)
    assert not any("interrupted" in w for w in s["warnings"])
    with zipfile.ZipFile(out / "logs.npz") as z:
        methods = {i.compress_type for i in z.infolist()}
    # A signal before or during the deflate: the arrays stored instead (a copy, at once).
    stored = instant != "write:summary.json"
    assert methods == {zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED}
    assert pictures_of(out / "summary.json")["missing"] == PLOTS
    assert not list(out.glob("*.png")) and not temporaries(out)
    assert_whole(out)


@pytest.mark.parametrize(
    "instant, sig, drawn",
    [
        ("write:recording.html", SIGTERM, []),
        ("write:ratios.png", SIGINT, ["recording.html", "tool_path.png", "constraints.png"]),
        ("write:summary.json#2", SIGTERM, ["recording.html", *PLOTS]),
    ],
)
def test_trace_stopped_while_its_pictures_are_drawn_says_which_are_missing(
    tmp_path, fault, redres_main, instant, sig, drawn
):
    """The pictures after the results, the recording first (only the run makes it): a
    signal among them ends the drawing, the summary says which are missing, and
    ``redres plots`` draws the plots."""
    fault(instant, sig)
    out = tmp_path / "out"
    stopped_by(_trace(redres_main, out), sig)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True
    block = pictures_of(out / "summary.json")
    everything = ["recording.html", *PLOTS]
    assert block["drawn"] == drawn
    assert block["missing"] == [n for n in everything if n not in drawn]
    assert sorted(p.name for p in _final_files(out) if p.suffix not in (".json", "")) == sorted(
        ["logs.npz", *drawn]
    )
    assert not temporaries(out)
    assert_whole(out)
    fault.undo()
    again = redres_main("plots", out)
    assert again.returncode == 0, again.stderr
    block = pictures_of(out / "summary.json")
    if "recording.html" in drawn:
        assert block["missing"] == []
    else:
        assert block["missing"] == ["recording.html"] and "only a run makes it" in again.stderr
    assert all((out / name).is_file() for name in PLOTS)
    assert_whole(out)


# ------------------------------------------------------------------ optimize
OPTIMIZE = ("optimize", "--measure", "eta0", "--max-iterations", "40")


@pytest.mark.parametrize(
    "instant, sig, complete",
    [
        ("start", SIGTERM, None),
        ("simulation", SIGTERM, False),
        ("after", SIGINT, True),
        ("write:optimize.json", SIGTERM, True),
        ("write:posture.png", SIGHUP, True),
    ],
)
def test_optimize_stopped_at_any_instant(tmp_path, fault, redres_main, instant, sig, complete):
    """While it starts: nothing written. In the climb: where it was, ``complete: false``.
    After it, while optimize.json is written, while posture.png is drawn: the climb
    complete, posture.png missing (``redres plots`` draws it)."""
    fault(instant, sig)
    out = tmp_path / "out"
    stopped_by(redres_main(*OPTIMIZE, "--out", out), sig)
    if complete is None:
        assert not out.exists()
        return
    data = json.loads((out / "optimize.json").read_text())
    assert data["complete"] is complete
    assert data["stopped_because"] == ("interrupted" if not complete else "max_iterations")
    assert pictures_of(out / "optimize.json")["missing"] == ["posture.png"]
    assert not (out / "posture.png").exists() and not temporaries(out)
    assert_whole(out)
    if complete:
        fault.undo()
        assert redres_main("plots", out).returncode == 0
        assert pictures_of(out / "optimize.json") == {
            "drawn": ["posture.png"],
            "missing": [],
            "command": f"redres plots {out}",
        }
        assert_whole(out)


# ------------------------------------------ compare, sweep, reproduce (serial)
COMPARE = ("compare", "--methods", "0,2", "--duration", "0.5", "--no-record")
FIGURES = ["fig6_trajectory.png", "fig7_constraints.png", "fig8_ratios.png"]


@pytest.mark.parametrize(
    "instant, sig, drawn",
    [
        ("jobs-done", SIGTERM, None),
        ("write:comparison.json", SIGINT, None),
        ("write:fig7_constraints.png", SIGTERM, ["fig6_trajectory.png"]),
    ],
)
def test_compare_stopped_after_its_runs_keeps_them(
    tmp_path, fault, monkeypatch, quick_figures, redres_main, instant, sig, drawn
):
    """The runs finished: after them and while comparison.json is written, it is written
    whole, complete, the figures not drawn; while they are drawn, those before are kept
    and the rest listed missing."""
    use_serial_engine(monkeypatch.setattr)
    fault(instant, sig)
    out = tmp_path / "out"
    stopped_by(redres_main(*COMPARE, "--out", out), sig)
    data = json.loads((out / "comparison.json").read_text())
    assert data["complete"] is True and all(data["methods"].values())
    block = pictures_of(out / "comparison.json")
    assert block["drawn"] == (drawn or [])
    assert block["missing"] == [f for f in FIGURES if f not in (drawn or [])]
    for k in (0, 2):  # each run whole, its own pictures drawn
        assert pictures_of(out / f"method_{k}" / "summary.json")["missing"] == []
    assert (out / "comparison.md").is_file() and not temporaries(out)
    assert_whole(out)


SWEEP = ("sweep", "--grid", "controller.k1=2,3", "--duration", "0.5", "--no-record")
SWEEP_FIGURES = [
    f"sweep_{m}.png" for m in ("tracking_error_rms_mm", "alpha_x_mean", "beta_z_mean", "eta0_min")
]


@pytest.mark.parametrize(
    "instant, sig, drawn",
    [("write:sweep.json", SIGTERM, []), ("write:sweep_beta_z_mean.png", SIGINT, SWEEP_FIGURES[:2])],
)
def test_sweep_stopped_after_its_runs_resumes_with_its_figures(
    tmp_path, fault, monkeypatch, redres_main, instant, sig, drawn
):
    """A sweep whose runs finished, stopped while its records are written or its figures
    drawn: sweep.json complete, the figures missing; ``--resume`` runs nothing again
    (the runs' files untouched) and draws them."""
    use_serial_engine(monkeypatch.setattr)
    fault(instant, sig)
    out = tmp_path / "out"
    stopped_by(redres_main(*SWEEP, "--out", out), sig)
    data = json.loads((out / "sweep.json").read_text())
    assert data["complete"] is True and [r["status"] for r in data["runs"]] == ["done"] * 2
    block = pictures_of(out / "sweep.json")
    assert block["drawn"] == drawn and block["missing"] == SWEEP_FIGURES[len(drawn) :]
    assert not temporaries(out)
    assert_whole(out)
    runs = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}
    fault.undo()
    again = redres_main(*SWEEP, "--out", out, "--resume")
    assert again.returncode == 0, again.stderr
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")} == runs
    assert pictures_of(out / "sweep.json")["missing"] == []
    assert_whole(out)


@pytest.mark.parametrize("command", ["compare", "sweep", "reproduce"])
def test_the_engines_commands_stopped_while_they_start_write_nothing(
    tmp_path, fault, monkeypatch, redres_main, command
):
    """While the configuration is resolved, before the output directory or a cluster."""
    use_serial_engine(monkeypatch.setattr)
    fault("start", SIGTERM)
    args = {"compare": COMPARE, "sweep": SWEEP, "reproduce": ("reproduce", "--no-record")}
    stopped_by(redres_main(*args[command], "--out", tmp_path / "out"), SIGTERM)
    assert not (tmp_path / "out").exists()


@pytest.fixture
def quick_figures(monkeypatch):
    """Every figure saved as ``PIXEL``; a climb's posture.png (two 3-D panels, the
    slowest of them to build) not built at all, its one pixel written through the same
    atomic write (the instant ``write:posture.png`` stays where it was)."""
    from redres.experiments import optimize, outputs

    figures_as_pixels(monkeypatch)
    monkeypatch.setattr(
        optimize,
        "plot_postures",
        lambda kin, result, path: outputs.atomic_write(path, lambda t: t.write_bytes(PIXEL)),
    )


def _tiny_reproduction(out: Path):
    """``run_reproduce`` of a few short runs and climbs (its structure, not its verdicts)
    on the serial engine, the calibration given, under the command line's signals."""
    from plans import FAKE_CALIBRATION

    from redres.diagrams.config import Config
    from redres.diagrams.interrupt import stop_signals_as_interrupt
    from redres.experiments.reproduce.run import run_reproduce
    from redres.experiments.reproduce.settings import ReproduceSettings

    config = Config()
    config.simulation.duration = 0.3
    settings = ReproduceSettings(
        starts=1,
        starts_duration=0.3,
        climb_starts=1,
        climb_iterations=5,
        condition_starts=1,
        paper_start=False,
        conditions=False,
    )
    with stop_signals_as_interrupt():
        return run_reproduce(
            config, out, SerialEngine(), settings, record=False, calibration=FAKE_CALIBRATION
        )


@pytest.mark.slow
def test_reproduce_stopped_while_its_figures_are_drawn_keeps_its_report(
    tmp_path, fault, quick_figures
):
    """The jobs finished: the comparison, the starts, reproduce.json and REPORT.md are
    written whole and complete before any figure; a signal at the first figure leaves
    the figures listed missing in each results file, and ``redres plots`` draws every
    one of them (the folders too). (A signal after the jobs, before the results: as for
    compare and sweep above, through the same ``StopOnInterrupt`` around the jobs and
    the records.)"""
    instant, sig = "write:fig6_trajectory.png", SIGINT
    from redres.diagrams.interrupt import received_stop_signal

    fault(instant, sig)
    out = tmp_path / "rep"
    data = _tiny_reproduction(out)
    assert received_stop_signal() == sig
    assert data["complete"] is True
    results = [out / "compare" / "comparison.json", out / "starts" / "starts.json"]
    results.append(out / "reproduce.json")
    for path in results:
        assert json.loads(path.read_text())["complete"] is True
        assert pictures_of(path)["missing"], path
    assert "Interrupted" not in (out / "REPORT.md").read_text()
    assert not temporaries(out)
    assert_whole(out)
    from helpers import redres_in_process

    fault.undo()
    proc = redres_in_process(None, "plots", out)
    assert proc.returncode == 0
    for path in results:
        assert pictures_of(path)["missing"] == [], path
    assert_whole(out)


# ----------------------------------------------------------------- full disk
def one_error_line(proc, path: Path, reason: str = "no space left on device") -> None:
    """Exit status 2 and one line naming ``path`` and the reason, no traceback (beside
    the progress bar's lines)."""
    assert proc.returncode == 2, proc.stderr[-3000:]
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("trace [")]
    assert lines == [f"redres trace: error: {path}: cannot write: {reason}"], proc.stderr


def test_a_disk_that_fills_up_while_the_logs_stream_is_one_line(tmp_path, monkeypatch, redres_main):
    """The raw logs' write fails, and so does the flush of what was buffered when the
    writer gives up: still one line, nothing left behind."""
    from redres.diagrams import logs

    monkeypatch.setattr(logs, "open", faults.FullDisk(20_000), raising=False)
    out = tmp_path / "out"
    one_error_line(_trace(redres_main, out, "--no-record"), out / "logs.npz")
    assert sorted(p.name for p in out.iterdir()) == [".redres-output"]


@pytest.mark.parametrize(
    "instant, failed, kept",
    [
        ("logs", "logs.npz", []),
        ("write:summary.json", "summary.json", ["logs.npz"]),
        ("write:constraints.png", "constraints.png", ["logs.npz", "summary.json", "tool_path.png"]),
    ],
)
def test_a_full_disk_while_writing_is_one_line_and_keeps_what_was_whole(
    tmp_path, fault, redres_main, instant, failed, kept
):
    fault(instant, None)
    out = tmp_path / "out"
    one_error_line(_trace(redres_main, out, "--no-record"), out / failed)
    assert sorted(p.name for p in out.iterdir()) == sorted([".redres-output", *kept])
    if "summary.json" in kept:
        assert json.loads((out / "summary.json").read_text())["complete"] is True
        assert "constraints.png" in pictures_of(out / "summary.json")["missing"]
    assert_whole(out)


def test_an_output_directory_that_goes_away_mid_run_is_one_line(tmp_path, fault, redres_main):
    import shutil

    out = tmp_path / "out"
    fault("simulation", lambda: shutil.rmtree(out))
    one_error_line(
        _trace(redres_main, out, "--no-record"), out / "logs.npz", "no such file or directory"
    )


# ------------------------------------------------------------- SIGKILL (slow)
def killed(instant: str, *args, engine: str | None = None) -> subprocess.CompletedProcess:
    """``redres ARGS`` in a subprocess that SIGKILLs itself at ``instant``
    (``fault_cli.py``); with ``engine="serial"`` the engine's jobs run in it."""
    env = {
        **os.environ,
        "MPLBACKEND": "Agg",
        "PYTHONPATH": str(TESTS / "support"),
        "REDRES_TEST_FAULT": f"{instant}:SIGKILL",
    }
    if engine:
        env["REDRES_TEST_ENGINE"] = engine
    proc = subprocess.run(
        [sys.executable, "-P", str(TESTS / "support" / "fault_cli.py"), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env=env,
    )
    assert proc.returncode == -SIGKILL, proc.stderr[-3000:]
    return proc


def assert_leftovers_named(out: Path, final: str) -> list[Path]:
    """What the killed run left under temporary names: each named after the final file
    (or folder) it was becoming, ``.NAME.redres-tmp-XXXXXXXX``, NAME matching ``final``
    (a regular expression)."""
    left = temporaries(out)
    assert left, "a run killed while it wrote leaves its temporary file"
    for p in left:
        assert re.fullmatch(rf"\.({final})\.redres-tmp-\w{{8}}", p.name), p
    return left


@pytest.mark.slow
@pytest.mark.parametrize(
    "instant, present",
    [
        ("logs", []),
        ("write:summary.json", ["logs.npz"]),
        ("write:constraints.png", ["logs.npz", "summary.json", "tool_path.png"]),
    ],
)
def test_trace_killed_while_it_writes_leaves_every_file_whole_or_absent(
    tmp_path, redres_main, instant, present
):
    """SIGKILL in the middle of a file's bytes: under its final name each file is whole
    or absent, the temporary one is named after it, and the next run in the directory
    removes it (without --force when nothing else is there)."""
    out = tmp_path / "out"
    killed(instant, *TRACE, "--no-record", "--out", out)
    finals = {p.name for p in _final_files(out)} - {".redres-output"}
    assert finals == set(present)
    assert_leftovers_named(out, "logs.npz|summary.json|" + "|".join(PLOTS))
    assert_whole(out)
    if "summary.json" in present:
        assert json.loads((out / "summary.json").read_text())["complete"] is True
        assert pictures_of(out / "summary.json")["missing"] == PLOTS
    again = _trace(redres_main, out, "--no-record", *(["--force"] if present else []))
    assert again.returncode == 0, again.stderr
    assert not temporaries(out)
    assert_whole(out)


@pytest.mark.slow
def test_a_sweep_killed_mid_run_resumes_without_rerunning_a_finished_run(
    tmp_path, monkeypatch, redres_main
):
    """SIGKILL while the second run's summary is written (its job folder half-written):
    the first run is whole in runs/<id>/, the second has no summary; ``--resume`` runs
    only the second (the first's files untouched) and removes the leftovers."""
    out = tmp_path / "out"
    killed("write:summary.json#2", *SWEEP, "--out", out, engine="serial")
    done = list(out.glob("runs/*/summary.json"))
    assert len(done) == 1 and not (out / "sweep.json").exists()
    assert_leftovers_named(out, "[0-9a-f]{12}|summary.json")  # the run's job folder, in it
    assert_whole(out)
    before = done[0].stat().st_mtime_ns
    use_serial_engine(monkeypatch.setattr)
    again = redres_main(*SWEEP, "--out", out, "--resume")
    assert again.returncode == 0, again.stderr
    assert "1/1 runs" in again.stderr and done[0].stat().st_mtime_ns == before
    data = json.loads((out / "sweep.json").read_text())
    assert data["complete"] and [r["status"] for r in data["runs"]] == ["done"] * 2
    assert not temporaries(out)
    assert_whole(out)


# --------------------------------------------------------------------- bench
def test_bench_stopped_in_a_section_keeps_the_sections_measured(tmp_path, monkeypatch, redres_main):
    """The sections measured before the signal are in bench.json, ``complete: false``;
    bench.md (which needs every section) is not written."""
    from redres.experiments.bench import run as bench_run

    def stopped():
        os.kill(os.getpid(), SIGTERM)
        return {"never": 1}

    sections = {"first": lambda: {"first": {"value": 1.0}}, "second": stopped}
    monkeypatch.setattr(bench_run, "_sections", lambda quick: sections)
    out = tmp_path / "out"
    stopped_by(redres_main("bench", "--quick", "--out", out), SIGTERM)
    data = json.loads((out / "bench.json").read_text())
    assert data["complete"] is False and data["first"] == {"value": 1.0} and "never" not in data
    assert not (out / "bench.md").exists() and not temporaries(out)
