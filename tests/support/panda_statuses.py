"""Panda statuses (Drake's ``lcmt_panda_status``) for the tests of the bus: a good one and
a bad one per fault ``drive`` must refuse. Positions [rad]."""

from __future__ import annotations

from drake import lcmt_panda_status


def bad_statuses() -> tuple[lcmt_panda_status, dict]:
    """A good Panda status at a posture within the limits, and one bad status per
    case (``nan``, ``joint_count``, ``limits``, ``mode``) with the words its error must
    hold."""
    good = lcmt_panda_status()
    good.num_joints = 7
    q = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]
    for name in (
        "joint_position",
        "joint_position_desired",
        "joint_velocity",
        "joint_velocity_desired",
        "joint_acceleration_desired",
        "joint_torque",
        "joint_torque_desired",
        "joint_torque_external",
    ):
        setattr(good, name, [0.0] * 7)
    good.joint_position = list(q)
    good.robot_mode = lcmt_panda_status.kMove
    cases = {}
    m = lcmt_panda_status.decode(good.encode())
    m.joint_position = [*q[:3], float("nan"), *q[4:]]
    cases["nan"] = (m, "joint_position[3] = nan")
    m = lcmt_panda_status.decode(good.encode())
    m.num_joints = 6
    for name in (
        "joint_position",
        "joint_velocity",
        "joint_position_desired",
        "joint_velocity_desired",
        "joint_acceleration_desired",
        "joint_torque",
        "joint_torque_desired",
        "joint_torque_external",
    ):
        setattr(m, name, getattr(m, name)[:6])
    cases["joint_count"] = (m, "6 joints in the status, the arm has 7")
    m = lcmt_panda_status.decode(good.encode())
    m.joint_position = [*q[:3], 0.5, *q[4:]]  # joint 4 of the Panda: [-3.0718, -0.0698]
    cases["limits"] = (m, "joint_position[3] = 0.5 rad outside")
    m = lcmt_panda_status.decode(good.encode())
    m.robot_mode = lcmt_panda_status.kReflex
    cases["mode"] = (m, "robot_mode = Reflex")
    return good, cases
