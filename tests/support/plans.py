"""What ``redres reproduce`` would run, without running it: its jobs as it hands them to
its engine (the tests of the reproduction's plan)."""

from __future__ import annotations

from pathlib import Path

import pytest

from redres.diagrams.config import Config
from redres.experiments.reproduce import run as reproduce_run
from redres.experiments.reproduce.cost import Calibration

#: A machine whose costs are round numbers: 1 s a tracing job's set-up, 100 us a tick,
#: 1 ms a climb step. A plan given it is not preceded by a calibration (two runs and two
#: climbs in the test's process), which only the printed estimate reads.
FAKE_CALIBRATION = Calibration(setup_s=1.0, tick_s=1e-4, step_s=1e-3)


class PlannedError(Exception):
    """Raised by :class:`RecordingEngine` once it has the jobs: the run stops there."""


class RecordingEngine:
    """An engine that keeps the jobs it is given and runs none of them. ``workers``:
    what the reproduction reads as the engine's size (None: it counts the cores)."""

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None:
            self.workers = workers
        self.jobs: list = []

    def run(self, jobs, *args, **kwargs):
        self.jobs = list(jobs)
        raise PlannedError


def planned_jobs(monkeypatch, out: Path, settings, workers: int | None = None, **kwargs) -> list:
    """The jobs ``run_reproduce(Config(), out, engine, settings, record=False, **kwargs)``
    hands its engine. The output directory is not prepared (the free-space check counts
    every run's logs; a plan writes nothing)."""
    monkeypatch.setattr(reproduce_run, "prepare_output_directory", lambda out, *a, **k: Path(out))
    engine = RecordingEngine(workers)
    with pytest.raises(PlannedError):
        reproduce_run.run_reproduce(Config(), out, engine, settings, record=False, **kwargs)
    return engine.jobs
