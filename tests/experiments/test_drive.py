"""``redres drive`` against ``redres robot-sim``: two processes on UDP multicast with
ttl=0 (loopback; a port of its own per test), the Lissajous curve traced from the
robot's own status, and each fault of the hardware section as written (lost robot,
bad status, late and missing statuses).

The test process listens on the bus too (``BusListener``): the commands drive sent,
the statuses robot-sim sent.
"""

import json
import os
import random
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from drake import lcmt_panda_command, lcmt_panda_status
from helpers import REDRES, ROOT
from panda_statuses import bad_statuses
from pydrake.lcm import DrakeLcm

pytestmark = pytest.mark.slow

PANDA = ROOT / "models" / "panda_lcm.yaml"
#: How long the Panda's drive may take to start (imports, the arm, the diagram) [s].
START_TIMEOUT = 60.0


def _url(port: int) -> str:
    return f"udpm://239.241.129.92:{port}?ttl=0"


@pytest.fixture
def bus(tmp_path):
    """A bus of this test's own (a port no other test of this run uses) and the
    --config file that puts drive and robot-sim on it."""
    port = random.Random(f"{os.getpid()} {time.time()}").randrange(20200, 29000)
    path = tmp_path / "bus.yaml"
    path.write_text(f'hardware:\n  lcm_url: "{_url(port)}"\n')
    return _url(port), path


class BusListener:
    """The commands and statuses on ``url``, in a thread (perf_counter time of arrival,
    message)."""

    def __init__(self, url: str) -> None:
        self.commands: list[tuple[float, lcmt_panda_command]] = []
        self.statuses: list[tuple[float, lcmt_panda_status]] = []
        self._lcm = DrakeLcm(url)
        self._lcm.Subscribe(
            "PANDA_COMMAND",
            lambda m: self.commands.append((time.perf_counter(), lcmt_panda_command.decode(m))),
        )
        self._lcm.Subscribe(
            "PANDA_STATUS",
            lambda m: self.statuses.append((time.perf_counter(), lcmt_panda_status.decode(m))),
        )
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            self._lcm.HandleSubscriptions(5)

    def publish(self, channel: str, message) -> None:
        self._lcm.Publish(channel, message.encode())

    def wait_for_commands(self, n: int, timeout: float = START_TIMEOUT) -> None:
        deadline = time.perf_counter() + timeout
        while len(self.commands) < n:
            assert time.perf_counter() < deadline, f"{len(self.commands)} commands seen"
            time.sleep(0.02)

    def close(self) -> None:
        self._stop = True
        self._thread.join()


def _start(*args) -> subprocess.Popen:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.Popen(
        [*REDRES, *map(str, args)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.fixture
def robot_sim(bus):
    """Starts ``redres robot-sim`` on the test's bus (extra arguments: ``start(...)``)."""
    procs = []

    def start(*extra):
        proc = _start("robot-sim", "--config", PANDA, "--config", bus[1], *extra)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture
def listener(bus):
    lis = BusListener(bus[0])
    yield lis
    lis.close()


def _drive_args(bus_config, out, duration, *extra) -> list:
    """``redres drive``'s arguments: the Panda on the test's bus, for ``duration`` [s]."""
    config = ["--config", PANDA, "--config", bus_config]
    return ["drive", *config, "--duration", duration, "--out", out, "--no-record", *extra]


def _drive(bus_config, out, duration, *extra) -> subprocess.Popen:
    return _start(*_drive_args(bus_config, out, duration, *extra))


#: A run that finishes: long enough for the statistics after the settle time
#: (``SETTLED``) to cover a second of tracking, which is what they are read for.
RUN_S = 3.0  # [s]
#: The statistics "after settle" from here: 10 of the controller's time constants
#: (0.2 s; the default 5 s is 25).
SETTLED = 2.0  # [s]


def _settled_sooner(tmp_path):
    """The ``--config`` file of a finishing run: its "after settle" statistics from
    ``SETTLED`` on."""
    path = tmp_path / "settle.yaml"
    path.write_text(f"simulation:\n  settle_time: {SETTLED}\n")
    return path


def _summary(out) -> dict:
    return json.loads((out / "summary.json").read_text())


def _within_limits(summary: dict) -> None:
    tolerance = summary["config"]["controller"]["solver"]["eps_rel"]
    for name in ("velocity", "acceleration", "jerk"):
        assert summary["command_limits"][name]["max_ratio"] <= 1.0 + tolerance, name


def test_drive_traces_the_curve_from_the_robots_status(bus, robot_sim, listener, tmp_path):
    sim = robot_sim()
    out = tmp_path / "drive"
    drive = _drive(bus[1], out, RUN_S, "--config", _settled_sooner(tmp_path))
    stdout, stderr = drive.communicate(timeout=120)
    assert drive.returncode == 0, stderr
    s = _summary(out)
    assert s["complete"] and s["duration_s"] == pytest.approx(RUN_S)
    assert s["settle_time_s"] < RUN_S
    assert s["tracking_error_after_settle_m"]["rms"] < 1e-3
    _within_limits(s)
    hw = s["hardware"]
    assert hw["watchdog_stops"] == 0
    assert hw["commands_sent"] >= s["ticks"] * 0.9
    assert hw["status_received"] > 0
    assert hw["latency_us"]["p50"] is not None
    # The logs are the robot's measured positions: statuses robot-sim sent (the
    # listener, a Python thread on a busy machine, misses some of them).
    logs = np.load(out / "logs.npz")
    q_logged = logs["position"][1 :: max(1, len(logs["position"]) // 200)]
    q_sent = np.array([m.joint_position for _, m in listener.statuses])
    gaps = np.min(np.linalg.norm(q_sent[None, :, :] - q_logged[:, None, :], axis=2), axis=1)
    # A logged q that is not the robot's (drive's own integral, say) equals no status
    # to the bit; the share the listener caught was 0.77 on a busy 2-core machine.
    assert np.mean(gaps == 0.0) > 0.5, np.sort(gaps)[::20]
    # The commands drive published are velocity commands, the last one zero.
    last = listener.commands[-1][1]
    assert last.control_mode_expected == lcmt_panda_status.CONTROL_MODE_VELOCITY
    assert last.num_joint_velocity == 7 and not np.any(last.joint_velocity)
    assert "hardware:" in stdout and sim.poll() is None


def test_robot_lost_stops_commanding_and_exits_1(bus, robot_sim, listener, tmp_path):
    sim = robot_sim()
    out = tmp_path / "drive"
    drive = _drive(bus[1], out, 30)
    listener.wait_for_commands(200)
    sim.kill()
    killed = time.perf_counter()
    sim.wait()
    stdout, stderr = drive.communicate(timeout=30)
    exited = time.perf_counter()
    assert drive.returncode == 1, stderr
    assert exited - killed < 1.0 + 0.5  # a second, and the process's exit
    last_line = stderr.strip().splitlines()[-1]
    assert "PANDA_STATUS" in last_line and "s old" in last_line
    # No command after the robot went silent (beyond one in flight).
    last_status = listener.statuses[-1][0]
    late = [t for t, _ in listener.commands if t > last_status + 0.06]
    assert late == []
    s = _summary(out)
    assert s["complete"] is False and s["hardware"]["watchdog_stops"] == 1
    assert (out / "logs.npz").is_file()
    _within_limits(s)


def test_drive_killed_robot_sim_holds(bus, robot_sim, listener, tmp_path):
    robot_sim()
    drive = _drive(bus[1], tmp_path / "drive", 30)
    listener.wait_for_commands(200)
    moving = listener.statuses[-1][1]
    assert np.any(np.abs(moving.joint_velocity) > 0)  # it was moving
    drive.kill()
    killed = time.perf_counter()
    drive.wait()
    time.sleep(0.5)
    held = [m for t, m in listener.statuses if t > killed + 0.05 + 0.05]
    assert len(held) > 100
    for m in held:
        assert not np.any(m.joint_velocity)
    q = np.array([m.joint_position for m in held])
    assert np.ptp(q, axis=0).max() == 0.0


def test_lossy_late_bus_completes_counted(bus, robot_sim, listener, tmp_path):
    robot_sim("--drop-status", "0.1", "--status-delay-ms", "20")
    out = tmp_path / "drive"
    drive = _drive(bus[1], out, RUN_S, "--config", _settled_sooner(tmp_path))
    _, stderr = drive.communicate(timeout=120)
    assert drive.returncode == 0, stderr
    s = _summary(out)
    hw = s["hardware"]
    assert s["complete"] and hw["watchdog_stops"] == 0
    assert s["settle_time_s"] < RUN_S
    # 20 ms late: every status arrives more than a tick (5 ms) after it was taken.
    assert hw["status_late"] >= 0.9 * hw["status_received"]
    assert hw["status_missing"] > 0.05 * hw["status_received"]
    assert s["tracking_error_after_settle_m"]["rms"] < 1e-3
    _within_limits(s)


@pytest.mark.parametrize("case", ["nan", "joint_count", "limits", "mode"])
def test_bad_status_exits_2_and_commands_nothing(bus, listener, tmp_path, redres_main, case):
    """drive in this process (``main(argv)``: its exit status and stderr; it commands
    nothing, so no timing of its own is at stake), the bad status published from a
    thread until it returns."""
    _, cases = bad_statuses()
    message, expected = cases[case]
    out = tmp_path / "drive"
    done = threading.Event()

    def publish() -> None:
        lcm = DrakeLcm(bus[0])
        deadline = time.perf_counter() + START_TIMEOUT
        while not done.is_set() and time.perf_counter() < deadline:
            message.utime = int(time.time() * 1e6)
            lcm.Publish("PANDA_STATUS", message.encode())
            time.sleep(0.001)

    publisher = threading.Thread(target=publish, daemon=True)
    publisher.start()
    try:
        proc = redres_main(*_drive_args(bus[1], out, 5))
    finally:
        done.set()
        publisher.join()
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "PANDA_STATUS" in lines[0]
    time.sleep(0.05)  # a command in flight would have arrived
    assert listener.commands == []


def test_sigterm_publishes_zero_last_and_exits_143(bus, robot_sim, listener, tmp_path):
    """SIGTERM (a service manager's stop) as Ctrl-C: the last command says stand still.
    (SIGINT goes the same way, through the same handler: diagrams/interrupt.py.)"""
    robot_sim()
    out = tmp_path / "drive"
    drive = _drive(bus[1], out, 30)
    listener.wait_for_commands(200)
    assert any(np.any(m.joint_velocity) for _, m in listener.commands)
    drive.send_signal(signal.SIGTERM)
    _, stderr = drive.communicate(timeout=30)
    assert drive.returncode == 143, stderr
    time.sleep(0.2)
    last = listener.commands[-1][1]
    assert last.num_joint_velocity == 7 and not np.any(last.joint_velocity)
    s = _summary(out)
    assert s["complete"] is False
    _within_limits(s)
