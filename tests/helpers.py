"""What the tests share: the two arms (the PR2 and a differently built iiwa-like arm),
random configurations within their limits, small models, and ``redres`` run as a user
runs it (a subprocess with the installed package)."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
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


ROOT = Path(__file__).resolve().parents[1]


#: ``redres`` as the installed package runs it; ``-P``: the working directory (the
#: checkout) is not put on sys.path.
REDRES = [sys.executable, "-P", "-m", "redres.diagrams.cli"]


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


def listening_addresses(process) -> set[tuple[str, int]]:
    """``(ip, port)`` of every listening TCP socket of ``process`` (a psutil.Process)
    and of its descendants, at this instant (processes that end meanwhile are skipped)."""
    import psutil

    try:
        procs = [process, *process.children(recursive=True)]
    except psutil.Error:
        return set()
    out = set()
    for p in procs:
        try:
            for c in p.net_connections(kind="inet"):
                if c.status == psutil.CONN_LISTEN:
                    out.add((c.laddr.ip, c.laddr.port))
        except psutil.Error:
            continue
    return out


def recording_objects(html: str) -> dict[str, dict]:
    """The objects a Meshcat recording (``meshcat.StaticHtml()``) sets, by path: each a
    dict with its ``type`` and, for lines, its ``color`` as (r, g, b) in 0..255. (The
    recording embeds Meshcat's commands as base64 msgpack.)"""
    import base64
    import re

    import msgpack

    out: dict[str, dict] = {}
    for chunk in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        try:
            message = msgpack.unpackb(base64.b64decode(chunk), raw=False, strict_map_key=False)
        except (ValueError, msgpack.UnpackException):
            continue
        if not isinstance(message, dict) or message.get("type") != "set_object":
            continue
        obj = message.get("object") or {}
        entry = {"type": (obj.get("object") or {}).get("type")}
        for material in obj.get("materials") or []:
            if "color" in material:
                c = int(material["color"])
                entry["color"] = ((c >> 16) & 255, (c >> 8) & 255, c & 255)
        out[message["path"]] = entry
    return out
