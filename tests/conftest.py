"""Shared fixtures: the two arms and a record of the worst oracle errors."""

from __future__ import annotations

import os
from collections import defaultdict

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


def pytest_configure(config):
    """With pytest-xdist (``-n``), the controller compiles the numba kernels of a tick once
    (``@njit(cache=True)``, cached beside systems/_fast_kernels.py) before the workers
    start, so that the workers, and the redres processes and Dask workers the tests start,
    load them from the cache: from a clean clone each of them compiled them itself (tens
    of seconds before a first short run, against about a second from the cache). With
    the cache already there it starts the workers at once."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", default=None):
        return
    if _tick_kernels_cached():
        return  # a warm cache: the workers load it, nothing to wait for here
    from redres.diagrams.config import Config
    from redres.diagrams.run import simulate
    from redres.diagrams.scenario import resolve_scenario

    c = Config()
    c.simulation.duration = 0.05  # [s] 10 ticks
    simulate(resolve_scenario(c))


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
