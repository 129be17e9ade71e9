"""The arm of a run's configuration: its model parsed into a plant, checked against the
configuration, and its kinematics.

Every error names the configuration field and its value (``ConfigError``), e.g.
``arm.end_effector_frame = 'gripper': unknown end-effector frame 'gripper'; ...``.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from redres.diagrams.config import Config, ConfigError
from redres.systems.kinematics import (
    ArmKinematics,
    KinematicsError,
    add_arm_model,
    unknown_frame_error,
)

__all__ = [
    "AddArmModel",
    "arm_config_error",
    "arm_kinematics",
    "check_arm",
    "check_initial_positions",
]


def arm_config_error(config: Config, e: KinematicsError) -> ConfigError:
    """A KinematicsError as a ConfigError naming the arm field and its value."""
    value = getattr(config.arm, e.subject, config.arm.model)
    return ConfigError(f"arm.{e.subject} = {value!r}: {e}")


def AddArmModel(plant: MultibodyPlant, config: Config) -> None:
    """Parses the arm of ``config`` into ``plant`` (not finalized), its base welded to W."""
    try:
        add_arm_model(plant, config.model_path, base_frame=config.arm.base_frame or None)
    except KinematicsError as e:
        raise arm_config_error(config, e) from None
    if not plant.HasFrameNamed(config.arm.end_effector_frame):
        raise arm_config_error(config, unknown_frame_error(plant, config.arm.end_effector_frame))


def arm_kinematics(config: Config, plant: MultibodyPlant | None = None) -> ArmKinematics:
    """The kinematics of the arm of ``config``: of ``plant`` (finalized, holding the arm)
    or, by default, of a plant of its own. Model errors are ConfigErrors."""
    try:
        if plant is None:
            plant = MultibodyPlant(0.0)
            AddArmModel(plant, config)
            plant.Finalize()
        kin = ArmKinematics(plant, config.arm.end_effector_frame, config.X_ET)
    except KinematicsError as e:
        raise arm_config_error(config, e) from None
    if plant.num_positions() != kin.num_joints:
        raise ConfigError(
            f"arm.model = {config.arm.model!r}: the model has {plant.num_positions()} "
            f"positions but only {kin.num_joints} joints lead to "
            f"{config.arm.end_effector_frame!r}; every moving joint must be on that chain"
        )
    return kin


def check_initial_positions(config: Config, kin: ArmKinematics) -> np.ndarray:
    """``arm.initial_positions`` [rad] as an array: the arm's length, within its limits."""
    q0 = np.asarray(config.arm.initial_positions, dtype=float)
    n = kin.num_joints
    if q0.shape != (n,):
        raise ConfigError(
            f"arm.initial_positions has {q0.size} entries: the arm has {n} joints "
            f"({', '.join(kin.joint_names)})"
        )
    lower, upper = kin.position_lower_limits, kin.position_upper_limits
    for i in range(n):
        if not lower[i] <= q0[i] <= upper[i]:
            raise ConfigError(
                f"arm.initial_positions[{i}] = {q0[i]} ({kin.joint_names[i]}): "
                f"must be within [{lower[i]}, {upper[i]}] rad"
            )
    return q0


def check_arm(config: Config) -> ArmKinematics:
    """Loads the arm of ``config`` and checks the fields that need it (frames, joints,
    initial positions); raises ConfigError naming the field."""
    kin = arm_kinematics(config)
    check_initial_positions(config, kin)
    return kin
