"""``redres drive`` and ``redres robot-sim``: the commands of the robot on the LCM bus.

``drive`` waits for the robot's first status, builds the run from it
(``diagrams.bus_run.drive_scenario``), runs it (``run_on_bus``) and writes the outputs of
``redres trace`` (``trace_job.run_trace``). Exit status: 0 done; 1 the robot lost (the
watchdog stopped commanding; the partial outputs written, ``complete: false``); 2 bad
input or a bad status (no motion commanded from it); 130, 143, 129 stopped by Ctrl-C,
SIGTERM, SIGHUP (a zero-velocity command published last).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path

from pydrake.lcm import DrakeLcm

from redres.diagrams.bus_run import (
    BadStatusError,
    Handle,
    RobotLostError,
    StatusWatch,
    drive_scenario,
    first_status,
    run_on_bus,
)
from redres.diagrams.config import Config
from redres.diagrams.run import TracingRun
from redres.experiments.progress import TraceProgress
from redres.experiments.trace_job import run_trace

__all__ = ["drive", "hardware_line", "run_drive"]


def hardware_line(hardware: dict) -> str:
    """summary.json's ``hardware`` block in one line."""
    lat = hardware["latency_us"]

    def us(x):
        return "n/a" if x is None else f"{x:.0f}"

    return (
        f"hardware: {hardware['status_received']} statuses received "
        f"({hardware['status_late']} late, {hardware['status_missing']} missing), "
        f"{hardware['commands_sent']} commands sent, {hardware['watchdog_stops']} watchdog "
        f"stops, latency p50 / p99 / max {us(lat['p50'])} / {us(lat['p99'])} / "
        f"{us(lat['max'])} us"
    )


def drive(
    config: Config,
    out: Path,
    record: bool,
    source: str,
    lcm: DrakeLcm | None = None,
    handle: Handle | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[int, TracingRun | None]:
    """Drives the robot of ``config.hardware`` on ``lcm`` (by default a new
    ``DrakeLcm(hardware.lcm_url)``; a ``memq://`` bus is the object, so a robot in
    this process needs this one) with ``handle`` handling it while the loop waits
    (``run_on_bus``'s), showing ``progress`` (``run_trace``'s); returns the exit status
    and the run (None when none started: no first status, or a bad one; the reason
    printed). ``out`` has been checked (``prepare_output_directory``)."""
    hardware = config.hardware
    lcm = lcm or DrakeLcm(hardware.lcm_url)
    rate = hardware.rate_hz or config.controller.control_rate
    watch = StatusWatch(
        lcm,
        hardware.status_channel,
        1.0 / rate,
        1.0 / hardware.status_rate_hz,
        hardware.expire_s,
    )
    try:
        status = first_status(lcm, watch, handle=handle)
        scenario = drive_scenario(config, status, source)
    except RobotLostError as e:
        print(f"redres drive: {e}", file=sys.stderr)
        return 1, None
    except BadStatusError as e:
        print(f"redres drive: error: {e}", file=sys.stderr)
        return 2, None
    print(
        f"redres drive: the robot on {hardware.status_channel} ({hardware.lcm_url}); "
        f"commanding {hardware.command_channel} at {rate:g} Hz for "
        f"{scenario.config.simulation.duration:g} s; the curve starts at the tool",
        file=sys.stderr,
        flush=True,
    )
    runner = functools.partial(run_on_bus, lcm=lcm, watch=watch, handle=handle)
    run = run_trace(scenario, out, record=record, progress=progress, runner=runner)
    if run.stop_kind == "lost":
        return 1, run
    if run.stop_kind == "bad":
        return 2, run
    return (0 if run.complete else 130), run


def run_drive(config: Config, out: Path, record: bool, source: str, table) -> int:
    """Drives the robot of ``config.hardware`` (:func:`drive`) and prints the summary
    (``table(summary)`` formats it for the terminal); returns the exit status."""
    with TraceProgress("drive") as progress:
        code, run = drive(config, out, record, source, progress=progress)
    if run is None:
        return code
    print(table(run.summary))
    print(hardware_line(run.summary.hardware))
    print(f"outputs in {out}/", flush=True)
    if run.stop_kind == "lost":
        print(f"redres drive: {run.stop_reason}", file=sys.stderr)
    elif run.stop_kind == "bad":
        print(f"redres drive: error: {run.stop_reason}", file=sys.stderr)
    return code
