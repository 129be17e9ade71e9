"""Faults injected at named instants of a command's life, deterministically: at the
instant, the process sends itself a signal (``os.kill(os.getpid(), SIG)``) -- no timing,
no sleeping -- or a write fails with ``OSError(ENOSPC)``. The instants are hooks on the
functions each phase runs (nothing in the code under test knows about them):

* ``start`` -- the configuration being resolved (``resolve_scenario``: the arm loaded,
  the start posture solved), before the output directory is touched;
* ``diagram`` -- the simulation's diagram being built (``BuildTracingDiagram``), the
  output directory ready, before the first tick;
* ``simulation`` -- after the first chunk of the simulation (``_RunOutputs.drain_loggers``);
  for ``optimize``, at its fifth step (``ClimbProgress``);
* ``after`` -- the simulation just over (``_RunOutputs.finish`` returned); the climb
  over (``optimize._result``);
* ``jobs`` -- the engine's commands (compare, sweep, reproduce), when their first job has
  finished (``JobProgress``); ``jobs-done``: all over (``Engine.run`` or
  ``SerialEngine.run`` returned);
* ``logs`` -- logs.npz being assembled, after its first array (``NpzLogWriter._member``);
* ``write:NAME`` (``write:NAME#K``: its K-th write) -- the file NAME being written
  (``atomic_write``, the results and the pictures): SIGKILL leaves its temporary file
  half-written; another signal is sent before its bytes are.

``arm(monkeypatch, instant, sig)`` sets it up in this process; a subprocess started with
``REDRES_TEST_FAULT=INSTANT:SIGNAL`` through ``fault_cli.py`` sets it up in itself.
``SerialEngine`` runs the engine's jobs one after the other in this process (no Dask),
for the instants that do not need a cluster.
"""

from __future__ import annotations

import errno
import os
import signal
from collections.abc import Callable
from pathlib import Path

__all__ = ["FullDisk", "SerialEngine", "arm", "arm_from_environment", "use_serial_engine"]


def _fire(fault) -> None:
    """``fault``: a signal's number (sent to this process), None (a full disk: ENOSPC
    raised), an OSError (raised) or a function (called)."""
    if fault is None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    if isinstance(fault, OSError):
        raise fault
    if callable(fault):
        fault()
        return
    os.kill(os.getpid(), fault)


def _before(target, name: str, sig, when: Callable[..., bool] = lambda *a, **k: True):
    original = getattr(target, name)

    def hooked(*args, **kwargs):
        if when(*args, **kwargs):
            _fire(sig)
        return original(*args, **kwargs)

    return hooked


def _after(target, name: str, sig, when: Callable[..., bool] = lambda *a, **k: True):
    original = getattr(target, name)

    def hooked(*args, **kwargs):
        result = original(*args, **kwargs)
        if when(*args, **kwargs):
            _fire(sig)
        return result

    return hooked


class _Count:
    """True at the ``n``-th call whose arguments ``match``."""

    def __init__(self, n: int = 1, match: Callable[..., bool] = lambda *a, **k: True) -> None:
        self.n, self.match, self.seen = n, match, 0

    def __call__(self, *args, **kwargs) -> bool:
        if not self.match(*args, **kwargs):
            return False
        self.seen += 1
        return self.seen == self.n


def _hooks(instant: str, sig: int | None) -> list[tuple[object, str, object]]:
    """(object, attribute, replacement) of each hook of ``instant``."""
    from redres.diagrams import logs, run, scenario
    from redres.experiments import engine, optimize, outputs, plots, progress

    if instant == "start":
        return [(scenario, "resolve_scenario", _before(scenario, "resolve_scenario", sig))]
    if instant == "diagram":
        return [(run, "BuildTracingDiagram", _before(run, "BuildTracingDiagram", sig))]
    if instant == "simulation":
        first = _Count(1)
        fifth = _Count(1, lambda self, iterations, value: iterations >= 5)
        outputs_, climb = run._RunOutputs, progress.ClimbProgress
        return [
            (outputs_, "drain_loggers", _after(outputs_, "drain_loggers", sig, first)),
            (climb, "__call__", _before(climb, "__call__", sig, fifth)),
        ]
    if instant == "after":
        return [
            (run._RunOutputs, "finish", _after(run._RunOutputs, "finish", sig)),
            (optimize, "_result", _after(optimize, "_result", sig)),
        ]
    if instant == "jobs":
        one_done = _Count(1, lambda self, done, total: done >= 1)
        jobs = progress.JobProgress
        return [(jobs, "__call__", _before(jobs, "__call__", sig, one_done))]
    if instant == "jobs-done":
        return [
            (engine.Engine, "run", _after(engine.Engine, "run", sig)),
            (SerialEngine, "run", _after(SerialEngine, "run", sig)),
        ]
    if instant == "logs":
        second = _Count(2)
        member = logs.NpzLogWriter._member
        return [(logs.NpzLogWriter, "_member", staticmethod(_before_fn(member, sig, second)))]
    if instant.startswith("write:"):
        name, _, k = instant[len("write:") :].partition("#")
        count = _Count(int(k or 1), lambda path, write: Path(path).name == name)
        return [
            (module, "atomic_write", _write_hook(module.atomic_write, sig, count))
            for module in (outputs, plots)
        ]
    raise ValueError(f"unknown instant {instant!r}")


def _before_fn(function, sig, when: _Count):
    def hooked(*args, **kwargs):
        if when(*args, **kwargs):
            _fire(sig)
        return function(*args, **kwargs)

    return hooked


def _write_hook(atomic_write, sig, when: _Count):
    """``atomic_write`` with the fault at the write ``when`` picks: SIGKILL once half the
    temporary file is written (what the kernel would leave of a write cut short), any
    other signal or the full disk before its bytes are."""

    def hooked(path, write):
        if not when(path, write):
            return atomic_write(path, write)

        def faulty(tmp: Path) -> None:
            if sig == signal.SIGKILL:
                write(tmp)
                size = tmp.stat().st_size
                with open(tmp, "r+b") as f:
                    f.truncate(size // 2)
            _fire(sig)
            write(tmp)

        return atomic_write(path, faulty)

    return hooked


def arm(monkeypatch, instant: str, sig) -> None:
    """The fault at ``instant`` in this process: ``sig`` a signal's number, or None
    (``OSError(ENOSPC)`` raised there), an OSError (raised), a function (called)."""
    for target, name, replacement in _hooks(instant, sig):
        monkeypatch.setattr(target, name, replacement)


def arm_from_environment() -> None:
    """``REDRES_TEST_FAULT=INSTANT:SIGNAL`` (e.g. ``write:summary.json:SIGKILL``) set up in
    this process; ``REDRES_TEST_ENGINE=serial``: the engine's commands run their jobs
    with :class:`SerialEngine`."""
    text = os.environ.get("REDRES_TEST_FAULT")
    if text:
        instant, _, name = text.rpartition(":")
        for target, attr, replacement in _hooks(instant, signal.Signals[name].value):
            setattr(target, attr, replacement)
    if os.environ.get("REDRES_TEST_ENGINE") == "serial":
        use_serial_engine(setattr)


def use_serial_engine(patch) -> None:
    """The command line's engine replaced by :class:`SerialEngine` (``patch`` is
    ``setattr`` or a monkeypatch's)."""
    from redres.experiments import cli

    patch(cli, "_engine", lambda args: SerialEngine())


class SerialEngine:
    """The engine's interface (``experiments.engine.Engine``) without Dask: each job run
    in this process, one after the other, its files put in place as a local cluster's
    worker does (``run_job``). For the instants after the jobs: a stop signal is
    taken between jobs."""

    workers = 1
    description = {"scheduler": "serial (tests)", "workers": 1}

    def __enter__(self) -> SerialEngine:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def run(self, jobs, on_done=None, progress=None):
        from redres.diagrams.interrupt import StopOnInterrupt
        from redres.experiments.engine import JobOutcome, run_job

        outcomes = [JobOutcome(job) for job in jobs]
        with StopOnInterrupt() as stop:
            if progress is not None:
                progress(0, len(jobs))
            for i, outcome in enumerate(outcomes):
                if stop.requested:
                    break
                try:
                    files = run_job(outcome.job, shared_filesystem=True)
                    outcome.summary = outcome.job.result(files[outcome.job.result_file])
                except Exception as e:
                    outcome.error = f"{type(e).__name__}: {e}"
                if on_done is not None:
                    on_done(outcome)
                if progress is not None:
                    progress(i + 1, len(jobs))
            if progress is not None:
                progress.close()
        return outcomes, not stop.requested


class FullDisk:
    """``open`` for the streamed logs' raw files on a disk that fills up after
    ``capacity`` bytes: from then on a write raises ENOSPC and what it left in Python's
    buffer cannot be flushed either, so that ``close()`` raises ENOSPC again (closing
    the file) -- what a real disk does to ``diagrams.logs``' writer."""

    def __init__(self, capacity: int) -> None:
        self.left = capacity

    def __call__(self, path, mode="r", *args, **kwargs):
        return _FillingFile(self, open(path, mode, *args, **kwargs))


class _FillingFile:
    def __init__(self, disk: FullDisk, file) -> None:
        self._disk, self._file, self._unflushed = disk, file, False

    def write(self, data: bytes) -> int:
        if len(data) > self._disk.left:
            self._unflushed = True  # a buffered writer keeps what it could not write
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._disk.left -= len(data)
        return self._file.write(data)

    def close(self) -> None:
        self._file.close()
        if self._unflushed:
            self._unflushed = False  # once: closed now
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._file, name)
