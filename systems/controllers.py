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

__all__ = ["CONTROLLERS", "ControllerVariant", "controller_variant"]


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
    make: Callable[[ArmKinematics, object], LeafSystem]
    collision: bool = False


_TASK_QP = ControllerVariant("task_qp_controller", copy.deepcopy, TaskQpController, True)

#: The variant of each ``controller.method``.
CONTROLLERS: dict[int | str, ControllerVariant] = {
    0: _TASK_QP,
    1: _TASK_QP,
    2: _TASK_QP,
    "diffik": ControllerVariant(
        "diffik_controller", DiffIkParameters.from_controller, DiffIkController
    ),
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
