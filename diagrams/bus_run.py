"""Running the tracing diagram against a robot on the LCM bus (``redres drive``).

The diagram is ``BuildTracingDiagram``'s with ``hardware.AddPandaOnBus`` as its arm.
Each control tick k (period h = 1 / ``hardware.rate_hz``) waits until the wall clock
reaches k h and a status newer than the last one used has arrived, advances the diagram
to k h (the controller's update reads the status's q), and publishes the command. The
watchdog: a command is published only if the status it was computed from is at most
``hardware.expire_s`` old (its age: since it was received, plus how late it arrived
when its ``utime`` is this host's clock); otherwise the run stops commanding at once and
raises ``RobotLostError``. A bad status (``hardware.check_status``) raises ``BadStatusError``
before its command is published. Ctrl-C: a zero-velocity command is published last.

The same outputs as ``run.simulate`` (``_RunOutputs``: logs, summary, recording), the
summary's ``hardware`` block added. Time [s]; latency [us].
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from drake import lcmt_panda_command, lcmt_panda_status
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from redres.diagrams.builders import BuildTracingDiagram
from redres.diagrams.config import Config, ConfigError
from redres.diagrams.drawing import FinishRecording
from redres.diagrams.hardware import AddPandaOnBus, PandaBus, check_status
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.reference import resolve_reference
from redres.diagrams.run import TracingRun, _Recording, _RunOutputs
from redres.diagrams.scenario import Scenario, resolve_scenario

__all__ = [
    "BadStatusError",
    "RobotLostError",
    "StatusWatch",
    "drive_scenario",
    "first_status",
    "run_on_bus",
]

#: How long ``first_status`` waits for the robot [s].
FIRST_STATUS_TIMEOUT = 5.0


class RobotLostError(RuntimeError):
    """No fresh status: the watchdog stopped commanding."""


class BadStatusError(ValueError):
    """A status message we do not command from (NaN, joint count, limits, mode)."""


class StatusWatch:
    """The status channel watched from Python: the latest message, when it arrived
    (``time.perf_counter``), how late (when its ``utime`` is this host's wall clock),
    the counts of received, late (arrived more than ``late_s`` after it was taken)
    and missing (gaps in the robot's ``robot_utime``, a clock of ``status_period``
    steps) ones."""

    def __init__(
        self, lcm: DrakeLcm, channel: str, late_s: float, status_period: float, expire_s: float
    ) -> None:
        self.channel = channel
        self.expire_s = expire_s
        self.fresh_at = -np.inf  # perf_counter time of the last status at most expire_s old
        self.latest: lcmt_panda_status | None = None
        self.received_at = -np.inf
        self.transport_s = 0.0
        self.received = 0
        self.late = 0
        self.missing = 0
        self._late_s = late_s
        self._period_us = status_period * 1e6
        self._counted_from: int | None = None  # [us] the robot_utime gaps are counted from
        self._subscription = lcm.Subscribe(channel, self._on_message)

    def _on_message(self, data: bytes) -> None:
        now_wall = time.time()
        self.received_at = time.perf_counter()
        message = lcmt_panda_status.decode(data)
        transport = now_wall - message.utime * 1e-6
        self.transport_s = transport if 0.0 <= transport < 10.0 else 0.0
        if self.transport_s > self._late_s:
            self.late += 1
        if self.transport_s <= self.expire_s:
            self.fresh_at = self.received_at
        if self._counted_from is not None:
            gap = message.robot_utime - self._counted_from  # the robot's clock
            self.missing += max(0, int(round(gap / self._period_us)) - 1)
        self._counted_from = message.robot_utime
        self.latest = message
        self.received += 1

    def age(self, now: float | None = None) -> float:
        """[s] How old the latest status is (inf: none yet)."""
        now = time.perf_counter() if now is None else now
        return now - self.received_at + self.transport_s

    def silence(self, now: float) -> float:
        """[s] Since the last status that was at most ``expire_s`` old when it came."""
        return now - self.fresh_at

    def reset_counts(self) -> None:
        """The counts from now on (the run's own): the gaps counted from the next status
        (not from the last one before, after which a socket whose buffer filled while
        the diagram was built dropped the statuses of that time)."""
        self.received = self.late = self.missing = 0
        self._counted_from = None

    def restart(self, now: float) -> None:
        """The robot gets ``expire_s`` from ``now`` to send a fresh status."""
        self.fresh_at = max(self.fresh_at, now)


#: Handles a bus's messages for at most this many milliseconds (``DrakeLcm``'s
#: ``HandleSubscriptions``, or a loop's own: ``run_on_bus``'s ``handle``).
Handle = Callable[[int], object]


def first_status(
    lcm: DrakeLcm,
    watch: StatusWatch,
    timeout: float = FIRST_STATUS_TIMEOUT,
    handle: Handle | None = None,
):
    """The robot's first status (RobotLostError when none comes within ``timeout`` [s]);
    ``handle`` as ``run_on_bus``'s."""
    handle = handle or lcm.HandleSubscriptions
    deadline = time.perf_counter() + timeout
    while watch.latest is None:
        if time.perf_counter() > deadline:
            raise RobotLostError(f"no status on {watch.channel} within {timeout:g} s")
        handle(50)
    return watch.latest


def drive_scenario(config: Config, status: lcmt_panda_status, source: str) -> Scenario:
    """The run of ``config`` from the robot's posture in ``status``: the control rate
    ``hardware.rate_hz``, the start posture the status's q, the plate moved (not turned)
    so that the curve starts where the tool is. BadStatusError for a status we do not
    command from."""
    config = copy.deepcopy(config)
    hardware = config.hardware
    if hardware.rate_hz is not None:
        config.controller.control_rate = hardware.rate_hz
    config.simulation.time_step = config.control_period
    config.simulation.mode = "kinematic"
    from redres.diagrams.arm import load_arm

    kin = load_arm(config.arm).kin
    problem = check_status(status, kin.position_lower_limits, kin.position_upper_limits)
    if problem is not None:
        raise BadStatusError(f"bad status on {hardware.status_channel}: {problem}")
    q = np.asarray(status.joint_position, dtype=float)
    config.arm.initial_positions = q.tolist()
    p_WT = kin.evaluate(q).p_WT
    p_WC0 = config.X_WP.multiply(resolve_reference(config).points_P(2)[0])
    config.plate.xyz = (np.asarray(config.plate.xyz) + (p_WT - p_WC0)).tolist()
    try:
        return resolve_scenario(config, source)
    except ConfigError as e:
        raise BadStatusError(f"bad status on {hardware.status_channel}: {e}") from None


def _lost_message(watch: StatusWatch, now: float) -> str:
    return (
        f"robot lost: the last status on {watch.channel} is {watch.age(now):.3f} s old "
        f"(hardware.expire_s = {watch.expire_s:g} s); stopped commanding"
    )


#: The zero-velocity command that ends a run is sent this many times (one datagram may
#: be lost on a busy bus; the driver takes each as the same command).
ZERO_REPEATS = 3


def _publish_zero(bus: PandaBus, channel: str, n: int) -> None:
    message = lcmt_panda_command()
    message.control_mode_expected = lcmt_panda_status.CONTROL_MODE_VELOCITY
    message.num_joint_position = 0
    message.num_joint_velocity = n
    message.joint_velocity = [0.0] * n
    message.num_joint_torque = 0
    for _ in range(ZERO_REPEATS):
        message.utime = int(time.time() * 1e6)  # the driver's clock
        bus.lcm.Publish(channel, message.encode())
        time.sleep(0.001)


def _latency(samples: list[float]) -> dict:
    if not samples:
        return {"p50": None, "p99": None, "max": None}
    us = 1e6 * np.asarray(samples)
    return {
        "p50": float(np.percentile(us, 50)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


def _within(samples: list[float], period: float) -> float | None:
    """The fraction of ``samples`` [s] at most ``period`` [s] (None: no samples)."""
    if not samples:
        return None
    return float(np.mean(np.asarray(samples) <= period))


@dataclass
class _BusCounts:
    """What a run on the bus counts, for its summary's ``hardware`` block."""

    latencies: list[float] = field(default_factory=list)  # [s] status received to sent
    ticks: list[float] = field(default_factory=list)  # [s] the diagram's tick
    sent: int = 0
    withheld: int = 0  # computed from a status that grew too old: not sent
    watchdog_stops: int = 0

    def hardware(self, watch: StatusWatch, period: float) -> dict:
        return {
            "status_received": watch.received,
            "status_late": watch.late,
            "status_missing": watch.missing,
            "watchdog_stops": self.watchdog_stops,
            "commands_withheld": self.withheld,
            "commands_sent": self.sent,
            "latency_us": _latency(self.latencies),
            "tick_us": _latency(self.ticks),
            "tick_within_period": _within(self.ticks, period),
            "latency_within_period": _within(self.latencies, period),
        }


@dataclass
class _Bus:
    """The diagram's side of the bus: its command publisher (and its context), and the
    in-process bus its commands go through to be stamped and sent on ``lcm``."""

    bus: PandaBus
    inner: DrakeLcm
    publisher_context: object = None

    def send(self) -> None:
        self.bus.command_publisher.ForcedPublish(self.publisher_context)
        self.inner.HandleSubscriptions(0)  # stamped and sent on


def _build_on_bus(scenario: Scenario, meshcat: Meshcat | None, lcm: DrakeLcm):
    """The tracing diagram with the robot on ``lcm`` as its arm, and its ``_Bus``:
    ``PandaCommandSender``'s commands go to an in-process bus, where each is stamped
    with this host's wall clock and published on ``lcm``."""
    config = scenario.config
    hardware = config.hardware
    inner = DrakeLcm("memq://")

    def forward(data: bytes) -> None:
        message = lcmt_panda_command.decode(data)
        message.utime = int(time.time() * 1e6)
        lcm.Publish(hardware.command_channel, message.encode())

    inner.Subscribe(hardware.command_channel, forward)
    buses: list[PandaBus] = []

    def add_arm(builder, collision):
        ports, bus = AddPandaOnBus(
            builder,
            lcm,
            inner,
            hardware,
            config.arm,
            scenario.kin.num_joints,
            config.simulation.time_step,
            collision,
        )
        buses.append(bus)
        return ports

    built = BuildTracingDiagram(scenario, meshcat, add_arm=add_arm)
    return built, _Bus(buses[0], inner)


def _wait_for_own_status(watch: StatusWatch, handle: Handle) -> None:
    """The subscriber system, built after the first status came, gets a status of its
    own before the run starts (the loggers' first sample is the robot's q)."""
    received = watch.received
    watch.restart(time.perf_counter())
    while watch.received == received:
        handle(1)
        if watch.silence(time.perf_counter()) > FIRST_STATUS_TIMEOUT:
            raise RobotLostError(f"no status on {watch.channel} since the first one")


def _wait_for_tick(watch: StatusWatch, handle: Handle, due: float, used, expire: float, stop):
    """Handles the bus until the tick's time ``due`` has come and a fresh status newer
    than ``used`` (the last tick's) has arrived; the watchdog's message when the robot
    went silent for ``expire`` [s] first, else None (also after Ctrl-C)."""
    while True:
        now = time.perf_counter()
        if now >= due and watch.latest is not used and watch.age(now) <= expire:
            return None
        if watch.silence(now) > expire:
            return _lost_message(watch, now)
        if stop.requested:
            return None
        # Blocks up to 1 ms (LCM's granularity; a zero timeout may leave messages
        # waiting), so only when the tick cannot go yet.
        handle(1)


@dataclass
class _Loop:
    """The ticks of a run on the bus (module docstring)."""

    scenario: Scenario
    simulator: Simulator
    bus: _Bus
    watch: StatusWatch
    handle: Handle
    outputs: _RunOutputs
    recording: _Recording
    progress: Callable[[float, float], None] | None
    counts: _BusCounts

    def run(self, start: float, stop) -> tuple[str | None, str | None]:
        """Ticks from ``start`` (``time.perf_counter``) until the run's duration, Ctrl-C
        (``stop``), a lost robot or a bad status: (the watchdog's message, the bad
        status's)."""
        config = self.scenario.config
        hardware = config.hardware
        period, duration, expire = (
            config.control_period,
            config.simulation.duration,
            hardware.expire_s,
        )
        kin = self.scenario.kin
        watch, counts = self.watch, self.counts
        watch.restart(start)
        chunk_ticks = max(1, round(0.25 / period))
        used = None  # the status the last tick used
        k = 0
        while k * period < duration - 1e-12 and not stop.requested:
            k += 1
            lost = _wait_for_tick(watch, self.handle, start + k * period, used, expire, stop)
            if lost is not None:
                return lost, None
            if stop.requested:
                break
            status = watch.latest
            problem = check_status(status, kin.position_lower_limits, kin.position_upper_limits)
            if problem is not None:
                return None, f"bad status on {hardware.status_channel}: {problem}"
            received, transport = watch.received_at, watch.transport_s
            began = time.perf_counter()
            self.simulator.AdvanceTo(k * period)
            counts.ticks.append(time.perf_counter() - began)
            used = status
            # The silence is counted while we wait: a long tick is not the robot's.
            watch.restart(time.perf_counter())
            if time.perf_counter() - received + transport > expire:
                counts.withheld += 1
                continue
            self.bus.send()
            counts.latencies.append(time.perf_counter() - received)
            counts.sent += 1
            if k % chunk_ticks == 0:
                self.outputs.drain_loggers()
                self.recording.after_chunk(k, k * period, self.outputs.summary)
                if self.progress is not None:
                    self.progress(k * period, duration)
        return None, None


def run_on_bus(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    log_sink=None,
    live: bool = False,
    record_interrupted: bool = True,
    defer_recording: bool = False,
    *,
    lcm: DrakeLcm,
    watch: StatusWatch,
    handle: Handle | None = None,
) -> TracingRun:
    """Drives the robot on ``lcm`` through ``scenario`` (``drive_scenario``) for
    ``simulation.duration`` [s] of wall time; the arguments (``record_interrupted`` and
    ``defer_recording`` too) as ``run.simulate``'s. ``watch`` has seen the first status. Raises
    RobotLostError (the partial run in its ``run`` attribute), BadStatusError; returns
    ``complete = False`` after Ctrl-C. ``handle(ms)`` handles the bus while the loop
    waits (by default ``lcm.HandleSubscriptions``; another, e.g., also steps a robot
    simulated in this thread on a ``memq://`` bus: ``experiments.bench.bus``)."""
    config = scenario.config
    handle = handle or lcm.HandleSubscriptions
    built, bus = _build_on_bus(scenario, meshcat, lcm)
    simulator = Simulator(built.diagram)
    period = config.control_period
    recording = _Recording(built.visualizer, live, config.recording.max_duration, period)
    outputs = _RunOutputs(built, log_sink, meshcat if live else None)
    context = simulator.get_context()
    bus.publisher_context = bus.bus.command_publisher.GetMyContextFromRoot(context)
    outputs.start(context)
    _wait_for_own_status(watch, handle)
    simulator.Initialize()
    watch.reset_counts()
    counts = _BusCounts()
    start = time.perf_counter()
    loop = _Loop(scenario, simulator, bus, watch, handle, outputs, recording, progress, counts)
    with StopOnInterrupt() as stop:
        lost, bad = loop.run(start, stop)
        interrupted = stop.requested
    if lost is not None:
        counts.watchdog_stops += 1
    elif counts.sent:
        # The run over, stopped (Ctrl-C) or refused a bad status, with the robot still
        # there: the last command says stand still.
        _publish_zero(bus.bus, config.hardware.command_channel, scenario.kin.num_joints)
        counts.sent += 1
    outputs.drain_loggers()
    wall = time.perf_counter() - start
    behind = wall - context.get_time()
    if behind > 0.05 * max(context.get_time(), 1.0):
        outputs.summary.warn(
            f"the ticks fell {behind:.1f} s behind real time over {context.get_time():g} s: "
            f"{1 / period:g} Hz (hardware.rate_hz) is more than this machine kept up with"
        )
    recording.stop()
    complete = lost is None and bad is None and not interrupted
    run = outputs.finish(config, complete, wall)
    run.summary.hardware = counts.hardware(watch, period)
    if meshcat is not None and (complete or record_interrupted):
        points = outputs.tool_path.points()
        run.keep_recording(
            lambda: FinishRecording(meshcat, built.visualizer, points), defer_recording
        )
    run.stop_reason = lost or bad
    run.stop_kind = "lost" if lost else ("bad" if bad else None)
    return run
