"""The velocity controllers a tracing diagram can hold, one variant per
``controller.method``, each with its own parameter type.

A variant turns the run's ``controller`` section (``TaskQpParameters``) into its own
parameters once (``parameters``) and builds its system from them (``make``); the diagram
builder looks the method up here and never tests the method itself. Every controller
has the same ports: input ``task_state`` (the MeasureEvaluator's ``TaskState``), outputs
``commanded_velocity`` [rad/s] and ``status`` (``qp_controller.STATUS_NAMES``).

Adding a controller means writing its system and parameter type and listing it in
``CONTROLLERS`` (and its method name in ``qp_controller.METHODS``, which the
configuration accepts).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

from pydrake.systems.framework import LeafSystem

from redres.systems.diffik_controller import DiffIkController, DiffIkParameters
from redres.systems.kinematics import ArmKinematics
from redres.systems.qp_controller import METHODS, TaskQpController, TaskQpParameters

__all__ = ["CONTROLLERS", "ControllerVariant", "arm_description", "controller_variant"]


@dataclass(frozen=True)
class ControllerVariant:
    """One kind of controller.

    Attributes:
      name: the controller's subsystem name in a diagram.
      parameters: the variant's own parameters, from the ``controller`` section (a copy:
        editing the section afterwards changes nothing built from them).
      make: builds the controller system from the arm's kinematics and those parameters.
      collision: ``make`` takes ``collision=True`` (a ``collision_state`` input and the
        collision rows, ``systems.collision``).
    """

    name: str
    parameters: Callable[[TaskQpParameters], object]
    make: Callable[..., LeafSystem]
    collision: bool = False
    # The peers that load the arm's description themselves (into Drake's planning
    # RobotDiagram, into Pinocchio) and start at the start posture: ``make(kin,
    # parameters, scenario)`` with the run's resolved scenario (``config``, ``q0``).
    needs_scenario: bool = False


def arm_description(config) -> dict:
    """The arm's description as ``models.descriptions.add_arm_model`` takes it."""
    arm = config.arm
    return dict(
        model=config.model_path,
        end_effector_frame=arm.end_effector_frame,
        X_ET=config.X_ET,
        base_frame=arm.base_frame or None,
        locked_positions=arm.locked_positions,
        packages=arm.packages,
    )


def _make_diffik_system(kin: ArmKinematics, controller: TaskQpParameters, scenario) -> LeafSystem:
    """Drake's DifferentialInverseKinematicsSystem: the arm loaded again into its own
    RobotDiagram; the task frame the plate at rest; the start posture the nominal one."""
    from redres.systems.diffik_system_controller import DiffIkSystemArm, DiffIkSystemController

    config = scenario.config
    arm = DiffIkSystemArm(**arm_description(config))
    # The obstacles, when the rows are on: Drake's CollisionConstraint on the same shapes.
    obstacles = config.obstacles if controller.collision.enabled else []
    return DiffIkSystemController(
        arm, controller.diffik_system, controller, scenario.q0, config.X_WP.rotation(),
        obstacles,
    )  # fmt: skip


def _make_pink(kin: ArmKinematics, controller: TaskQpParameters, scenario) -> LeafSystem:
    """pink on the arm loaded by Pinocchio (the ``peers`` extra), from the start posture."""
    from redres.systems.pink_controller import PinkController, PinocchioArm

    arm = PinocchioArm(**arm_description(scenario.config))
    # The obstacles, when the rows are on: pink's SelfCollisionBarrier on the same shapes.
    obstacles = scenario.config.obstacles if controller.collision.enabled else []
    return PinkController(arm, controller.pink, controller, scenario.q0, obstacles)


_TASK_QP = ControllerVariant("task_qp_controller", copy.deepcopy, TaskQpController, collision=True)

#: The variant of each ``controller.method``.
CONTROLLERS: dict[int | str, ControllerVariant] = {
    0: _TASK_QP,
    1: _TASK_QP,
    2: _TASK_QP,
    "diffik": ControllerVariant(
        "diffik_controller", DiffIkParameters.from_controller, DiffIkController
    ),
    "diffik_system": ControllerVariant(
        "diffik_system_controller", copy.deepcopy, _make_diffik_system, needs_scenario=True
    ),
    "pink": ControllerVariant("pink_controller", copy.deepcopy, _make_pink, needs_scenario=True),
}

assert set(CONTROLLERS) == set(METHODS), "every method the configuration accepts has a variant"


def controller_variant(method: int | str) -> ControllerVariant:
    """The variant of ``method`` (one of ``qp_controller.METHODS``)."""
    try:
        return CONTROLLERS[method]
    except KeyError:
        raise ValueError(
            f"controller.method = {method!r}: must be one of {', '.join(map(str, METHODS))}"
        ) from None
