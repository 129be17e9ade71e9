"""Shared fixtures: the two arms (the PR2 and a differently built iiwa-like arm),
random configurations within their limits, and a record of the worst oracle errors."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from models import IIWA14_LIKE, PR2_LEFT_ARM
from systems.kinematics import ArmKinematics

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
