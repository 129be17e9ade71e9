"""Shared fixtures: the two arms and a record of the worst oracle errors."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
from helpers import ARM_CASES, ArmCase

from redres.systems.kinematics import ArmKinematics


@pytest.fixture(scope="session", params=sorted(ARM_CASES))
def arm(request) -> tuple[ArmCase, ArmKinematics]:
    case = ARM_CASES[request.param]
    return case, ArmKinematics.from_file(case.path, case.frame, case.X_ET)


_WORST: dict[str, float] = defaultdict(float)


@pytest.fixture(scope="session")
def record_error():
    """``record_error(label, err)`` keeps the worst relative error per label."""

    def record(label: str, err: float) -> None:
        _WORST[label] = max(_WORST[label], err)

    return record


def pytest_terminal_summary(terminalreporter):
    if not _WORST:
        return
    terminalreporter.section("worst relative errors against the oracles")
    for label in sorted(_WORST):
        terminalreporter.write_line(f"{label:60s} {_WORST[label]:.3e}")


_CURRENT_TEST: list = [None]


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """The test being set up or run (before its fixtures, a module's shared runs too)."""
    _CURRENT_TEST[0] = item


@pytest.fixture(scope="session", autouse=True)
def every_run_keeps_its_command_limits():
    """Every run the suite makes in its own processes -- ``simulate``, a run on the LCM
    bus, the CLI run through ``main(argv)``, a module's shared run -- has its commands
    within their limits: summary.json's ``command_limits`` max_ratio at most 1 + the
    solver's relative tolerance. A run that breaks it fails the test that made
    it (or whose fixture did). Runs in other processes (the CLI subprocesses, Dask's
    workers) are held by the tests that start them. A test that makes a run outside the
    limits on purpose says so: ``@pytest.mark.exceeds_command_limits``."""
    from redres.diagrams import run as run_module

    finish = run_module._RunOutputs.finish

    def checked(self, config, complete, wall):
        run = finish(self, config, complete, wall)
        item = _CURRENT_TEST[0]
        if item is not None and item.get_closest_marker("exceeds_command_limits"):
            return run
        bound = 1.0 + config.controller.solver.eps_rel
        for name, value in run.summary.command_limits.items():
            ratio = value.get("max_ratio")
            assert ratio is None or ratio <= bound, (
                f"a run's {name} went to {ratio:.6g} of its limit (at most {bound:g})"
            )
        return run

    patch = pytest.MonkeyPatch()
    patch.setattr(run_module._RunOutputs, "finish", checked)
    yield
    patch.undo()


@pytest.fixture
def redres_main(capfd):
    """``redres_main(*args)``: ``redres ARGS`` run in this process through the CLI's
    ``main(argv)`` (helpers.redres_in_process): the exit status, stdout and stderr of a
    subprocess run, without a process's start-up (Python, Drake, the kernels' cache)."""

    def run(*args):
        from helpers import redres_in_process

        return redres_in_process(capfd, *args)

    return run


#: What the warm-up process runs: 10 ticks of the default run (every kernel of a tick).
_WARM_UP = """
from redres.diagrams.config import Config
from redres.diagrams.run import simulate
from redres.diagrams.scenario import resolve_scenario

c = Config()
c.simulation.duration = 0.05  # [s] 10 ticks
simulate(resolve_scenario(c))
"""

#: The environment variable that tells the workers where the warm-up's end is marked.
_KERNELS_READY = "REDRES_TEST_KERNELS_READY"
_WARM_UP_KEY = pytest.StashKey[tuple]()


def pytest_configure(config):
    """With pytest-xdist (``-n``) and no numba cache of a tick's kernels yet (a clean
    clone), a process of the controller's compiles them once (``@njit(cache=True)``,
    cached beside systems/_fast_kernels.py) while the workers start and collect, and the
    workers wait for it before their first test: the workers, and the redres processes
    and Dask workers the tests start, then load the kernels from the cache, where each
    of them compiled them itself (tens of seconds before a first short run, against
    about a second from the cache). With the cache already there, nothing waits."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", default=None):
        return
    if _tick_kernels_cached():
        return
    folder = Path(tempfile.mkdtemp(prefix="redres-kernels-"))
    ready = folder / "ready"
    with open(folder / "warm_up.log", "wb") as log:
        process = subprocess.Popen(
            [sys.executable, "-P", "-c", _WARM_UP], stdout=log, stderr=subprocess.STDOUT
        )

    def mark_the_end() -> None:  # whatever the end: the workers must not wait forever
        ready.write_text(str(process.wait()))

    threading.Thread(target=mark_the_end, daemon=True).start()
    os.environ[_KERNELS_READY] = str(ready)  # the workers, started after this, inherit it
    config.stash[_WARM_UP_KEY] = (process, folder)


def pytest_unconfigure(config):
    """The warm-up stopped if the session ended first, its folder removed."""
    process, folder = config.stash.get(_WARM_UP_KEY, (None, None))
    if process is not None:
        if process.poll() is None:
            process.kill()
            process.wait()
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_finish(session):
    """A worker waits, once it has collected, for the warm-up to end (compiled or not:
    if not, the worker compiles what it calls itself)."""
    ready = os.environ.get(_KERNELS_READY)
    if ready is None or not hasattr(session.config, "workerinput"):
        return
    while not os.path.exists(ready):
        time.sleep(0.05)


#: The kernels a tick of the default run calls (what ``pytest_configure`` compiles).
_TICK_KERNELS = (
    "task_state_into",
    "task_rows",
    "joint_limit_bounds",
    "qp_command",
    "contact_reference",
    "reference_tracking_rows",
    "weighted_sum",
    "barrier_row",
)


def _tick_kernels_cached() -> bool:
    """Whether each kernel of a tick has numba's cache index on disk. It reads numba's
    private ``_cache`` attributes: any doubt (another numba, no cache) answers False,
    and the kernels are compiled once more as from a clean clone. A stale index (the
    source edited since) is numba's to refresh; the workers then compile that kernel."""
    try:
        from redres.systems import _fast_kernels

        paths = [getattr(_fast_kernels, n)._cache._cache_file._index_path for n in _TICK_KERNELS]
    except (AttributeError, ImportError):
        return False
    return all(os.path.exists(p) for p in paths)
