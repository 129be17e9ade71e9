"""``redres bench``'s bus section: ``redres drive`` against
``redres robot-sim`` on this machine, over two transports and at two control rates.

Each case drives the Panda of ``models/panda_lcm.yaml`` as ``redres drive --no-record``
does (``experiments.drive.drive``, in this process: the logs written in chunks, the
plots after the run) for a few seconds of wall time at ``hardware.rate_hz``, against
robot-sim publishing the status at 1 kHz, and keeps the ``hardware`` block of its
summary: the latency from a status received to its command published [us] (it
includes the wait for the tick's time: a status that came early waits), the diagram's
tick [us], the fractions of them within one control period (1 / rate), the real-time
factor achieved, the counts; and the machine's load average beside them
(``os.getloadavg``, before and after the case), since another process on the machine
lengthens every figure. Only what was measured is written; nothing here is asserted.

The transports, and what each measures:

* ``udpm``: robot-sim in a process of its own (``redres robot-sim``), drive in this one,
  on a UDP multicast bus of the case's own (ttl=0: the loopback; a port of
  :data:`PORTS`, a range the tests do not use): the two processes as a user runs them
  on one machine, the kernel between them.
* ``memq``: both in this process and thread on one ``DrakeLcm("memq://")`` (LCM's
  in-process bus is the object: two processes cannot share it). drive's loop, where it
  waits for the bus, steps robot-sim (``robot_sim.RobotSim.poll``: the statuses due
  published, the plant advanced when its millisecond came) and then handles the bus.
  No socket, no kernel, no second process; but robot-sim runs only while drive waits,
  so a status falls due during a tick is taken and sent after it (late by up to a
  tick), and robot-sim's step is in drive's wall time. It measures drive's loop with
  the transport taken out, not the transport's cost alone. (robot-sim in a thread of
  its own was tried first: the two threads hand the interpreter lock to each other at
  Python's switch interval, and the statuses arrived in gaps of several switch
  intervals: that measured the interpreter's scheduling, not the bus.)
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

from pydrake.lcm import DrakeLcm

from redres.diagrams.config import Config, load_config, validate_config
from redres.models import model_path

__all__ = ["TRANSPORTS", "RATES_HZ", "bus_section", "bus_table", "bus_sentence"]

#: The transports measured (the module docstring says what each measures).
TRANSPORTS = ("memq", "udpm")
#: [Hz] The control rates measured (``hardware.rate_hz``): the default and the robot's.
RATES_HZ = (200.0, 1000.0)
#: The UDP ports of the udpm cases (the tests take theirs from 20200 to 29000).
PORTS = (29100, 29900)
#: [s] How long robot-sim may take to publish its first status (a process starting).
ROBOT_START_TIMEOUT = 60.0

WHAT = {
    "udpm": (
        "robot-sim a process of its own, drive in the bench's process, UDP multicast "
        "with ttl=0 (the loopback) between them"
    ),
    "memq": (
        "robot-sim and drive in one process and thread on one DrakeLcm('memq://'): "
        "drive's loop steps robot-sim while it waits for the bus, so a status that falls "
        "due during a tick is sent after it; drive's loop with the transport taken out, "
        "not the transport's cost alone"
    ),
}


def _panda() -> Path:
    return model_path("panda_lcm.yaml")


def _config(url: str, rate_hz: float, duration_s: float, files: list[Path]) -> Config:
    """The Panda of models/panda_lcm.yaml on ``url`` at ``rate_hz`` [Hz] for
    ``duration_s`` [s]."""
    config = load_config([str(f) for f in files])
    config.hardware.lcm_url = url
    config.hardware.rate_hz = rate_hz
    config.simulation.duration = duration_s
    validate_config(config, "the bus bench")
    return config


def _drive(
    config: Config, lcm: DrakeLcm | None, handle=None
) -> tuple[int, dict | None, dict | None]:
    """``redres drive --no-record`` in this process into a temporary folder: the exit
    status, the summary's ``hardware`` block and the summary (None: no run started)."""
    from redres.experiments.drive import drive

    with tempfile.TemporaryDirectory(prefix="redres-bus-") as tmp:
        code, run = drive(config, Path(tmp), False, "the bus bench", lcm=lcm, handle=handle)
    if run is None:
        return code, None, None
    return code, run.summary.hardware, run.summary.to_json()


def _memq_case(rate_hz: float, duration_s: float) -> tuple[int, dict | None, dict | None]:
    """robot-sim and drive in this thread, one memq bus: robot-sim stepped whenever
    drive's loop waits for the bus."""
    from redres.diagrams.scenario import resolve_scenario
    from redres.experiments.robot_sim import RobotSim

    config = _config("memq://", rate_hz, duration_s, [_panda()])
    lcm = DrakeLcm("memq://")
    robot = RobotSim(resolve_scenario(config), lcm)

    def handle(timeout_ms: int) -> int:
        """What ``lcm.HandleSubscriptions(timeout_ms)`` is on a bus of another
        process: robot-sim's due work, the messages handled, else a sleep until
        robot-sim's next status (at most ``timeout_ms`` [ms])."""
        wait = robot.poll()
        handled = lcm.HandleSubscriptions(0)
        if not handled:
            time.sleep(min(wait, timeout_ms * 1e-3))
        return handled

    return _drive(config, lcm, handle)


def _wait_for_status(url: str, channel: str, proc: subprocess.Popen) -> None:
    """Until robot-sim's first status is on ``url`` (RuntimeError when it exits or
    none comes within ``ROBOT_START_TIMEOUT``)."""
    listener = DrakeLcm(url)
    seen: list[bytes] = []
    listener.Subscribe(channel, seen.append)
    deadline = time.perf_counter() + ROBOT_START_TIMEOUT
    while not seen:
        if proc.poll() is not None:
            raise RuntimeError(f"redres robot-sim exited {proc.returncode}: {proc.stderr.read()}")
        if time.perf_counter() > deadline:
            raise RuntimeError(f"no status from redres robot-sim within {ROBOT_START_TIMEOUT:g} s")
        listener.HandleSubscriptions(50)


def _udpm_case(rate_hz: float, duration_s: float) -> tuple[int, dict | None, dict | None]:
    """robot-sim a process of its own, drive in this one, a UDP multicast bus (ttl=0)."""
    port = random.Random(f"{os.getpid()} {time.time()}").randrange(*PORTS)
    url = f"udpm://239.241.129.92:{port}?ttl=0"
    with tempfile.TemporaryDirectory(prefix="redres-bus-") as tmp:
        bus = Path(tmp) / "bus.yaml"
        bus.write_text(f'hardware:\n  lcm_url: "{url}"\n')
        config = _config(url, rate_hz, duration_s, [_panda(), bus])
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "redres.experiments.cli",
                "robot-sim",
                "--config",
                str(_panda()),
                "--config",
                str(bus),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        try:
            _wait_for_status(url, config.hardware.status_channel, proc)
            return _drive(config, None)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            proc.stderr.close()


#: The counts of the summary's ``hardware`` block a case keeps.
_COUNTS = (
    "status_received",
    "status_late",
    "status_missing",
    "commands_sent",
    "commands_withheld",
    "watchdog_stops",
)


def _load() -> list[float]:
    return [float(x) for x in os.getloadavg()]


def bus_case(transport: str, rate_hz: float, duration_s: float) -> dict:
    """One case: ``transport`` (``TRANSPORTS``), ``rate_hz`` [Hz], ``duration_s`` [s]
    of driving; the figures of its summary, the load average before and after."""
    if transport not in WHAT:
        raise ValueError(f"transport = {transport!r}: must be one of {', '.join(TRANSPORTS)}")
    before = _load()
    started = time.perf_counter()
    run = _memq_case if transport == "memq" else _udpm_case
    code, hw, summary = run(rate_hz, duration_s)
    case = {
        "transport": transport,
        "rate_hz": rate_hz,
        "period_us": 1e6 / rate_hz,
        "duration_s": duration_s,
        "exit_status": code,
        "case_wall_s": time.perf_counter() - started,
        "load_average_before": before,
        "load_average_after": _load(),
    }
    if hw is None:
        case["complete"] = False
        return case
    case.update(
        {
            "complete": summary["complete"],
            "ticks": summary["ticks"],
            "real_time_factor": summary["real_time_factor"],
            "latency_us": hw["latency_us"],
            "tick_us": hw["tick_us"],
            "tick_within_period": hw["tick_within_period"],
            "latency_within_period": hw["latency_within_period"],
            **{k: hw[k] for k in _COUNTS},
            "warnings": summary["warnings"],
        }
    )
    return case


def bus_section(
    quick: bool,
    transports: tuple[str, ...] = TRANSPORTS,
    rates_hz: tuple[float, ...] = RATES_HZ,
    duration_s: float | None = None,
) -> dict:
    """``redres bench``'s ``bus``: a case (:func:`bus_case`) per transport and rate,
    each ``duration_s`` [s] of driving (by default 2 s with ``quick``, else 8 s); or why
    it was skipped (the Panda's description, the ``robots`` extra, not installed)."""
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return {"skipped": "the 'robots' extra (example-robot-data) is not installed"}
    duration = duration_s or (2.0 if quick else 8.0)
    cases = [bus_case(t, r, duration) for t in transports for r in rates_hz]
    return {
        "about": (
            "redres drive --no-record (in the bench's process) against redres robot-sim "
            "(the status at 1 kHz), the Panda of models/panda_lcm.yaml; latency: a status "
            "received to its command published, the wait for the tick's time included; "
            "tick: the diagram's tick (the controller's update); within_period: the "
            "fraction at most 1 / rate_hz; load: os.getloadavg() (1, 5, 15 min)"
        ),
        "transports": {t: WHAT[t] for t in transports},
        "cpu_count": os.cpu_count(),
        "duration_s": duration,
        "cases": cases,
    }


def _us(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.0f}"


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def _provenance_line(provenance: dict | None, section: dict) -> str:
    if provenance is None:
        return f"Measured in the same run, on {section['cpu_count']} cores."
    machine = provenance["machine"]
    cpu = machine.get("cpu_model") or machine["processor"]
    dirty = " (dirty)" if provenance["dirty"] else ""
    return (
        f"Measured {provenance['date']} at commit {provenance['commit'][:10]}{dirty} on "
        f"{machine['cpu_count']} cores ({cpu}), Drake {provenance['versions']['drake']} "
        "(`redres bench`, its bus section; `--only bus` runs it alone)."
    )


def bus_table(section: dict, provenance: dict | None = None) -> str:
    """The bus section as Markdown: what was measured, then a row per case; every
    number from ``section`` (``bus_section``'s) and ``provenance`` (its run's, when
    the section was run alone)."""
    if "skipped" in section:
        return f"Not measured: {section['skipped']}."
    lines = [
        _provenance_line(provenance, section) + f" {section['about']}. Each case "
        f"{section['duration_s']:g} s of driving; the load average beside it, measured "
        "before and after the case: the microseconds are this machine's at that load, not "
        "the code's alone.",
        "",
    ]
    lines += [f"* `{t}`: {what}." for t, what in section["transports"].items()]
    lines += [
        "",
        "| transport | rate [Hz] | latency p50 / p99 / max [us] | tick p50 / p99 [us] "
        "| ticks within 1/rate | latencies within 1/rate | real-time factor "
        "| statuses received / late / missing | commands sent | exit | load 1 min "
        "before / after |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in section["cases"]:
        load = f"{c['load_average_before'][0]:.2f} / {c['load_average_after'][0]:.2f}"
        if "latency_us" not in c:
            lines.append(
                f"| {c['transport']} | {c['rate_hz']:g} | no run (exit {c['exit_status']}) "
                f"| | | | | | | {c['exit_status']} | {load} |"
            )
            continue
        lat, tick = c["latency_us"], c["tick_us"]
        lines.append(
            f"| {c['transport']} | {c['rate_hz']:g} | {_us(lat['p50'])} / {_us(lat['p99'])} / "
            f"{_us(lat['max'])} | {_us(tick['p50'])} / {_us(tick['p99'])} | "
            f"{_pct(c['tick_within_period'])} | {_pct(c['latency_within_period'])} | "
            f"{c['real_time_factor']:.2f}x | {c['status_received']} / {c['status_late']} / "
            f"{c['status_missing']} | {c['commands_sent']} | {c['exit_status']} | {load} |"
        )
    return "\n".join(lines) + "\n"


def bus_sentence(data: dict, link: str) -> str:
    """One sentence of the udpm figures of a ``redres bench --only bus`` JSON
    (``{"provenance", "bus"}``) or a bench.json with a ``bus`` section, ending with a
    link to ``link`` (the whole table)."""
    section = data["bus"]
    if "skipped" in section:
        return f"The bus was not measured ({section['skipped']}); see [the benchmarks]({link})."
    p = data["provenance"]
    parts = []
    for c in section["cases"]:
        if c["transport"] != "udpm" or "latency_us" not in c:
            continue
        lat = c["latency_us"]
        parts.append(
            f"at {c['rate_hz']:g} Hz a status received to its command published "
            f"p50 / p99 {_us(lat['p50'])} / {_us(lat['p99'])} us, "
            f"{_pct(c['tick_within_period'])} of the ticks within the period, "
            f"{c['real_time_factor']:.2f}x real time (load {c['load_average_before'][0]:.1f})"
        )
    body = "; ".join(parts) if parts else "no udpm case ran"
    return (
        f"Measured with `redres bench` on {p['date'][:10]} on "
        f"{p['machine']['cpu_count']} cores, robot-sim and drive over UDP on one machine: "
        f"{body}; every case, memq too, with its load: [the benchmarks]({link})."
    )
