"""Ctrl-C returns at once: each long command, interrupted while it
runs, exits within ``LATENCY_S`` of the signal, with status 130 and what it must write
already written -- the data, with ``"complete": false`` -- and the figures of the
interrupted run not drawn.

The signal goes to the command's whole process group, as a terminal's Ctrl-C does (the
Dask workers get it too). The latency is measured from the signal to the command's exit
(a timed test: the bound is the promise to the user, from the signal; each test prints
its latency).
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import REDRES, ROOT

pytestmark = pytest.mark.slow

#: The bound of the issue [s], from the signal to the command's exit.
LATENCY_S = 1.0
#: A progress line's elapsed time (tqdm's mm:ss or h:mm:ss) of at least 8 s.
AT_LEAST_8_S = r"(?:00:(?:0[89]|[1-5]\d)|(?:0[1-9]|[1-5]\d):\d\d|\d+:\d\d:\d\d)"


class Interrupted:
    """``redres ARGS`` in a process group of its own, its stderr read line by line;
    ``interrupt()`` sends SIGINT to the group (a terminal's Ctrl-C) and returns the
    seconds from the signal to the command's exit."""

    def __init__(self, *args) -> None:
        self.proc = subprocess.Popen(
            [*REDRES, *map(str, args)],
            cwd=ROOT,
            env={**os.environ, "MPLBACKEND": "Agg"},
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.stderr: list[str] = []
        self._lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self._lines.put(line)
        self._lines.put(None)

    def wait_for(self, pattern: str, timeout: float = 240) -> re.Match:
        """The first stderr line from now on that matches ``pattern``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self._lines.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                break
            if line is None:
                raise AssertionError(f"ended before {pattern!r}: {self.tail()}")
            self.stderr.append(line)
            match = re.search(pattern, line)
            if match:
                return match
        raise AssertionError(f"no line matching {pattern!r} in {timeout} s: {self.tail()}")

    def interrupt(self) -> float:
        sent = time.monotonic()
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=120)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        latency = time.monotonic() - sent
        while (line := self._lines.get(timeout=10)) is not None:
            self.stderr.append(line)
        return latency

    def group_is_gone(self, timeout: float = 3.0) -> bool:
        """No process of the command's group (e.g. a Dask worker) outlives it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                os.killpg(self.proc.pid, 0)
            except ProcessLookupError:
                return True
            time.sleep(0.05)
        return False

    def tail(self) -> str:
        return "".join(self.stderr)[-2000:]

    def check(self, latency: float) -> None:
        """Exit status 130, within the bound, no traceback, nothing left running."""
        print(f"{self.proc.args[len(REDRES)]}: {latency:.3f} s from SIGINT to exit")
        assert self.proc.returncode == 130, self.tail()
        assert latency <= LATENCY_S, f"{latency:.3f} s from SIGINT to exit: {self.tail()}"
        assert "Traceback" not in self.tail() and "WARNING" not in self.tail(), self.tail()
        assert self.group_is_gone(), "a process of the command outlived it"


def _no_temporaries(out: Path) -> None:
    """Nothing half-written: no temporary file or job folder left."""
    left = [p for p in out.rglob(".*") if p.name != ".redres-output"]
    assert not left, left


def _pictures(out: Path) -> list[Path]:
    return sorted(out.rglob("*.png"))


def test_trace_returns_within_a_second_with_its_logs_and_summary(tmp_path):
    out = tmp_path / "trace"
    run = Interrupted("trace", "--duration", "100000", "--out", out)
    run.wait_for(rf"^trace \[.*\[{AT_LEAST_8_S}<")  # 8 s into the run
    latency = run.interrupt()
    run.check(latency)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["duration_s"] < 100000
    assert any("plots and recording were not written" in w for w in s["warnings"])
    with np.load(out / "logs.npz") as logs:
        assert logs["time"][-1] == pytest.approx(s["duration_s"], abs=0.01)
        assert logs["measures"].shape[0] == logs["time"].size > 1
    assert not _pictures(out) and not (out / "recording.html").exists()
    _no_temporaries(out)
    # The plots, later, from the logs.
    from redres.experiments.trace_job import write_plots_from_logs

    drawn = write_plots_from_logs(out)
    assert drawn and all(p.read_bytes()[:4] == b"\x89PNG" for p in drawn)


def _dask_outputs_interrupted(out: Path, data: dict, runs: list[Path], finished=()) -> None:
    """No figure of the interrupted command; a picture only in the folder of a run that
    finished before the signal (its folder is put in place whole, result file and all:
    ``finished``); a run cut short keeps no summary (its job's files are removed), so
    none is mistaken for a finished run."""
    assert data["complete"] is False
    for picture in _pictures(out):
        assert picture.parent in finished, picture
    assert not [p for p in runs if (p / "summary.json").exists() and p not in finished]
    _no_temporaries(out)


def test_compare_returns_within_a_second_with_its_comparison(tmp_path):
    out = tmp_path / "compare"
    run = Interrupted(
        "compare", "--duration", "20000", "--no-record", "--workers", "2", "--out", out
    )
    run.wait_for(r"^compare \[")
    time.sleep(3.0)  # both workers inside a run
    latency = run.interrupt()
    run.check(latency)
    data = json.loads((out / "comparison.json").read_text())
    assert data["methods"] == {"0": None, "1": None, "2": None}
    assert "| interrupted | interrupted | interrupted |" in (out / "comparison.md").read_text()
    _dask_outputs_interrupted(out, data, [out / f"method_{k}" for k in range(3)])


def test_sweep_returns_within_a_second_with_its_table(tmp_path):
    out = tmp_path / "sweep"
    run = Interrupted(
        "sweep",
        "--duration",
        "20000",
        "--no-record",
        "--workers",
        "2",
        "--grid",
        "controller.k1=2,3,4",
        "--out",
        out,
    )
    run.wait_for(r"^sweep \[")
    time.sleep(3.0)
    latency = run.interrupt()
    run.check(latency)
    data = json.loads((out / "sweep.json").read_text())
    assert [r["status"] for r in data["runs"]] == ["missing"] * 3
    assert len((out / "sweep.csv").read_text().splitlines()) == 4  # header and 3 runs
    _dask_outputs_interrupted(out, data, list((out / "runs").glob("*")))


def test_reproduce_returns_within_a_second_with_its_report(tmp_path):
    out = tmp_path / "reproduce"
    run = Interrupted("reproduce", "--workers", "2", "--out", out)
    run.wait_for(r"^reproduce \[")
    time.sleep(3.0)
    latency = run.interrupt()
    run.check(latency)
    data = json.loads((out / "reproduce.json").read_text())
    assert data["claims"] and "Interrupted (Ctrl-C)" in (out / "REPORT.md").read_text()
    compare = json.loads((out / "compare" / "comparison.json").read_text())
    starts = json.loads((out / "starts" / "starts.json").read_text())
    assert compare["complete"] is False and starts["complete"] is False
    runs = [*out.rglob("method_*"), *out.rglob("optimize_*")]
    # On a fast machine a short job of the default start may finish within the first
    # seconds: kept whole, and counted (in comparison.json, reproduce.json) as finished.
    finished = [out / "compare" / f"method_{k}" for k, s in compare["methods"].items() if s]
    finished += [out / f"optimize_{k}" for k, c in data["optimize"].items() if c]
    _dask_outputs_interrupted(out, data, runs, finished)


def test_optimize_returns_within_a_second_with_where_the_climb_was(tmp_path):
    out = tmp_path / "optimize"
    # Steps of 1e-5 rad: many thousands before the climb would end by itself.
    run = Interrupted(
        "optimize",
        "--measure",
        "eta0",
        "--gradient",
        "numeric",
        "--numeric-method",
        "fixed_step",
        "--step",
        "1e-5",
        "--max-iterations",
        "100000000",
        "--out",
        out,
    )
    steps = int(run.wait_for(r"^optimize eta0: ([1-9]\d*) steps").group(1))
    latency = run.interrupt()
    run.check(latency)
    data = json.loads((out / "optimize.json").read_text())
    assert data["complete"] is False and data["stopped_because"] == "interrupted"
    assert data["iterations"] >= steps and data["final"]["eta0"] > data["initial"]["eta0"]
    assert data["tool_displacement_m"] < 1e-6
    assert not _pictures(out)
    _no_temporaries(out)
