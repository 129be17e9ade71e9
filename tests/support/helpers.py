"""What the tests share: the two arms (the PR2 and a differently built iiwa-like arm),
random configurations within their limits, small models, ``redres`` run as a user
runs it (a subprocess with the installed package, waited for or watched while it runs),
and the addresses a running process tree listens on."""

from __future__ import annotations

import base64
import ipaddress
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from redres.models import IIWA14_LIKE, PR2_LEFT_ARM
from redres.systems.kinematics import ArmKinematics

#: A one-joint model whose joint is prismatic, for the "not revolute" errors.
PRISMATIC_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="carriage">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
</robot>
"""

NUM_RANDOM_CONFIGURATIONS = 40
ORACLE_TOLERANCE = 1e-10  # relative, against exact (AutoDiffXd) oracles


@dataclass(frozen=True)
class ArmCase:
    name: str
    path: str
    frame: str
    X_ET: RigidTransform


ARM_CASES = {
    # The paper's tool: p_ET = [0.05, 0, 0] m, R_ET = Rz(pi/12).
    "pr2": ArmCase(
        "pr2",
        str(PR2_LEFT_ARM),
        "l_gripper_tool_frame",
        RigidTransform(RotationMatrix.MakeZRotation(np.pi / 12), [0.05, 0.0, 0.0]),
    ),
    # A tool with an offset along every axis and a general rotation.
    "iiwa": ArmCase(
        "iiwa",
        str(IIWA14_LIKE),
        "tool_frame",
        RigidTransform(RollPitchYaw(0.3, -0.2, 0.5), [0.02, -0.01, 0.04]),
    ),
}


def random_configurations(kin: ArmKinematics, count: int, seed: int) -> np.ndarray:
    """``count`` configurations [rad] uniformly within the limits (continuous: +-pi)."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(kin.position_lower_limits), kin.position_lower_limits, -np.pi)
    upper = np.where(np.isfinite(kin.position_upper_limits), kin.position_upper_limits, np.pi)
    return rng.uniform(lower, upper, size=(count, kin.num_joints))


ROOT = Path(__file__).resolve().parents[2]


def load_example(name: str):
    """The user's script ``docs/examples/<name>.py``, imported as a module (its
    functions called by the tests that hold what it prints)."""
    import importlib.util

    path = ROOT / "docs" / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_example", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


#: The tests' folder and their committed data.
TESTS = ROOT / "tests"
DATA = TESTS / "data"


#: ``redres`` as the installed package runs it; ``-P``: the working directory (the
#: checkout) is not put on sys.path.
REDRES = [sys.executable, "-P", "-m", "redres.experiments.cli"]


def redres(
    *args: str, timeout: float = 600, env: dict | None = None
) -> subprocess.CompletedProcess:
    """Runs ``redres ARGS`` in a subprocess (from the checkout's folder)."""
    full_env = {**os.environ, "MPLBACKEND": "Agg", **(env or {})}
    return subprocess.run(
        [*REDRES, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=full_env,
    )


def redres_in_process(capfd, *args: str) -> subprocess.CompletedProcess:
    """Runs ``redres ARGS`` in this process, through the CLI's ``main(argv)`` (what the
    ``redres`` console script calls, ``sys.exit(main())``), from the checkout's folder;
    returns its exit status and what it printed on file descriptors 1 and 2 (``capfd``:
    Drake's C++ output too), as :func:`redres` does. For the checks that need no process
    of their own (exit status, messages, files written); an exception that escapes
    ``main`` (a traceback, in a process) escapes here too, and fails the test. An
    argparse error (``SystemExit``) gives its status, as the process would. With
    ``capfd`` None (a module's fixture) nothing is captured here: stdout and stderr are
    returned empty, and pytest captures what was printed."""
    from redres.experiments.cli import main

    if capfd is not None:
        capfd.readouterr()  # what the test printed before is not the command's
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        try:
            status = main([str(a) for a in args])
        except SystemExit as e:
            status = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        os.chdir(cwd)
        sys.stdout.flush()
        sys.stderr.flush()
    out, err = capfd.readouterr() if capfd is not None else ("", "")
    return subprocess.CompletedProcess([*REDRES, *map(str, args)], status, out, err)


class RunningRedres:
    """``redres ARGS`` started in the background (like ``redres``), its stdout and stderr
    read line by line by two threads, so that a test can wait for a line with a timeout
    while the command runs, interrupt it, and collect what it printed."""

    def __init__(self, *args: str, env: dict | None = None) -> None:
        full_env = {**os.environ, "MPLBACKEND": "Agg", **(env or {})}
        self.proc = subprocess.Popen(
            [*REDRES, *map(str, args)],
            cwd=ROOT,
            env=full_env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: dict[str, list[str]] = {"stdout": [], "stderr": []}
        self._queue: queue.Queue[tuple[str, str | None]] = queue.Queue()
        self._readers = [
            threading.Thread(target=self._read, args=(name, stream), daemon=True)
            for name, stream in (("stdout", self.proc.stdout), ("stderr", self.proc.stderr))
        ]
        for reader in self._readers:
            reader.start()

    def _read(self, name: str, stream) -> None:
        for line in stream:
            self._queue.put((name, line))
        self._queue.put((name, None))

    def wait_for(self, pattern: str, stream: str = "stderr", timeout: float = 120) -> re.Match:
        """The first match of ``pattern`` (a regular expression) in a line of ``stream``
        printed from now on; AssertionError after ``timeout`` seconds or when the command
        ends first."""
        deadline = time.monotonic() + timeout
        regex = re.compile(pattern)
        closed = set()
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no line matching {pattern!r} in {timeout} s: {self}")
            try:
                name, line = self._queue.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                closed.add(name)
                if name == stream or len(closed) == 2:
                    raise AssertionError(f"{stream} closed before {pattern!r}: {self}")
                continue
            self.lines[name].append(line)
            match = regex.search(line) if name == stream else None
            if match:
                return match

    def interrupt(self) -> None:
        """Ctrl-C."""
        self.proc.send_signal(signal.SIGINT)

    def finish(self, timeout: float = 120) -> tuple[int, str, str]:
        """Waits for the command to end (killed after ``timeout``); returns its exit
        status and everything it printed on stdout and stderr."""
        try:
            self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        for reader in self._readers:
            reader.join(timeout=10)
        while not self._queue.empty():
            name, line = self._queue.get()
            if line is not None:
                self.lines[name].append(line)
        return self.proc.returncode, "".join(self.lines["stdout"]), "".join(self.lines["stderr"])

    def __str__(self) -> str:
        return f"stdout: {''.join(self.lines['stdout'])[-1500:]!r}; stderr: " + repr(
            "".join(self.lines["stderr"])[-1500:]
        )


_UUID = rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"


def recording_commands(html: str) -> list[bytes]:
    """The Meshcat commands a recording's page replays, each object's UUID masked (a
    Meshcat numbers its objects; two Meshcats that drew the same scene differ there)."""
    return [
        re.sub(_UUID, b"UUID", base64.b64decode(c))
        for c in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)
    ]


SUMMARY_STATISTICS = ("tracking_error_m", "eta0", "eta2", "alpha_x", "beta_z")


def assert_same_run(a: dict, b: dict) -> None:
    """Two ``summary.json`` of the same configuration describe the same run.

    The trajectory is the same to the bit (a run's chunks end on control ticks whatever
    the machine's speed), so every per-sample figure and the solver's counts are equal; a
    mean or rms is summed chunk by chunk and the chunks are sized by wall time, so those
    agree to rounding (1e-12 relative)."""
    assert a["solver"] == b["solver"]
    for key in SUMMARY_STATISTICS:
        for stat in ("min", "max", "initial", "final"):
            assert a[key][stat] == b[key][stat], (key, stat)
        for stat in ("mean", "rms"):
            assert a[key][stat] == pytest.approx(b[key][stat], rel=1e-12), (key, stat)


def listening_addresses(pid: int) -> set[tuple[str, int]]:
    """The local (address, port) of every socket on which process ``pid`` or any of its
    descendants accepts traffic from others: TCP sockets in LISTEN, and UDP sockets bound
    without a peer. IPv4 and IPv6; addresses as psutil gives them (``"::"``, ``"0.0.0.0"``,
    ``"127.0.0.1"``, ...)."""
    root = psutil.Process(pid)
    found = set()
    for proc in [root, *root.children(recursive=True)]:
        try:
            connections = proc.net_connections(kind="inet")
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue  # a worker that ended meanwhile listens nowhere
        for c in connections:
            tcp_listen = c.type == socket.SOCK_STREAM and c.status == psutil.CONN_LISTEN
            udp_bound = c.type == socket.SOCK_DGRAM and not c.raddr
            if tcp_listen or udp_bound:
                found.add((c.laddr.ip, c.laddr.port))
    return found


def is_loopback(address: str) -> bool:
    """Whether an IPv4 or IPv6 address (an IPv4-mapped IPv6 one too) is a loopback
    address: ``127.0.0.0/8``, ``::1``. The wildcards ``0.0.0.0`` and ``::`` are not."""
    ip = ipaddress.ip_address(address.split("%")[0])
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


def recording_messages(html: str, kind: str) -> list[dict]:
    """The Meshcat commands of type ``kind`` (``set_object``, ``set_animation``, ...) that a
    recording (``meshcat.StaticHtml()``) embeds as base64 msgpack, decoded, in order."""
    import msgpack

    out = []
    for chunk in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        try:
            message = msgpack.unpackb(base64.b64decode(chunk), raw=False, strict_map_key=False)
        except (ValueError, msgpack.UnpackException):
            continue
        if isinstance(message, dict) and message.get("type") == kind:
            out.append(message)
    return out


def recording_objects(html: str) -> dict[str, dict]:
    """The objects a Meshcat recording sets, by path: each a dict with its ``type`` and,
    for lines, its ``color`` as (r, g, b) in 0..255."""
    out: dict[str, dict] = {}
    for message in recording_messages(html, "set_object"):
        obj = message.get("object") or {}
        entry = {"type": (obj.get("object") or {}).get("type")}
        for material in obj.get("materials") or []:
            if "color" in material:
                c = int(material["color"])
                entry["color"] = ((c >> 16) & 255, (c >> 8) & 255, c & 255)
        out[message["path"]] = entry
    return out


#: A PNG of one pixel: what a figure saves to in the tests where what counts is when each
#: picture is written, or the text beside it, not how it looks (matplotlib's rendering of
#: a reproduction's dozens of figures would take most of their time).
PIXEL = bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
    "1f15c4890000000d49444154789c6360000002000001e221bc330000000049454e44ae426082"
)


def figures_as_pixels(monkeypatch) -> None:
    """Every matplotlib figure saved as ``PIXEL`` (through the same call, to the same
    path), without its layout or rendering."""
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: Path(path).write_bytes(PIXEL))
    monkeypatch.setattr(Figure, "tight_layout", lambda self, *a, **k: None)
