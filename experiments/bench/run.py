"""``redres bench``: every section measured in one run, into bench.json, and bench.md
from it (``tables``); ``--only bus``: the bus section alone.

A stop signal (Ctrl-C, SIGTERM, SIGHUP) ends the section being measured: bench.json is
written with the sections measured before it and ``"complete": false`` (bench.md, which
needs every section, is not), and the command exits as stopped."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from redres.diagrams.interrupt import StopOnInterrupt
from redres.experiments.bench import bus, collision, peers, pose, precision
from redres.experiments.bench.size import BenchSize
from redres.experiments.bench.tables import benchmarks_markdown, bus_markdown
from redres.experiments.bench.timings import (
    osqp_settings,
    simulation_benchmarks,
    startup_benchmarks,
    timings_section,
)
from redres.experiments.outputs import atomic_write_text, write_json
from redres.experiments.progress import SectionProgress
from redres.experiments.provenance import provenance

__all__ = ["run_bench", "run_bus_bench"]


def _sections(size: BenchSize) -> dict[str, Callable[[], dict]]:
    """bench.json's sections, in its order: name -> what measures it (its keys)."""
    return {
        "per-call timings": lambda: timings_section(size),
        "OSQP settings": lambda: {
            "osqp_settings": osqp_settings(size.osqp_states, size.osqp_rounds)
        },
        "simulation": lambda: {"simulation": simulation_benchmarks(size, jobs=2)},
        "collision": lambda: {
            "collision": collision.collision_benchmarks(
                size.collision_states, size.collision_rounds
            )
        },
        "start-up": lambda: {"startup": startup_benchmarks(size.startup_rounds)},
        # The peers users would weigh, each beside our TaskQp tick on the same states.
        "peers": lambda: {"peers": peers.bench_section(size)},
        # The pose task's tick beside Drake's DifferentialInverseKinematicsSystem's.
        "pose": lambda: {"pose": pose.pose_section(size)},
        # drive against robot-sim over memq and UDP at 200 Hz and 1 kHz.
        "bus": lambda: {"bus": bus.bus_section(size.quick, duration_s=size.bus_s)},
        # OSQP's command against the exact solution of the same rows, tick by tick.
        "precision": lambda: {"precision": precision.precision_section(size)},
    }


def run_bench(out: Path, size: BenchSize) -> dict:
    """Runs every benchmark at ``size`` (``size.FULL``, or ``size.QUICK`` with
    ``--quick``); writes ``bench.json`` and ``bench.md`` into ``out`` (only the sections
    measured, in bench.json, ``"complete": false``, after a stop signal)."""
    started = time.perf_counter()
    data = {"provenance": provenance()}
    sections = _sections(size)
    complete = True
    with SectionProgress("bench", len(sections)) as progress:
        try:
            for name, measure in sections.items():
                progress(name)
                data |= measure()
            progress.done()
        except KeyboardInterrupt:  # the section being measured is given up
            complete = False
    data["bench_wall_s"] = time.perf_counter() - started
    data["complete"] = complete
    with StopOnInterrupt():  # written whole, whatever comes
        write_json(out / "bench.json", data)
        if complete:
            atomic_write_text(out / "bench.md", benchmarks_markdown(data))
    return data


def run_bus_bench(out: Path, quick: bool) -> dict:
    """``redres bench --only bus``: the bus section alone (``bus.bus_section``) with its
    own provenance; writes ``bench_bus.json`` and ``bench_bus.md`` into ``out``."""
    started = time.perf_counter()
    data = {"provenance": provenance(), "quick": quick, "bus": bus.bus_section(quick)}
    data["bench_wall_s"] = time.perf_counter() - started
    with StopOnInterrupt():  # written whole, whatever comes
        write_json(out / "bench_bus.json", data)
        atomic_write_text(out / "bench_bus.md", bus_markdown(data))
    return data
