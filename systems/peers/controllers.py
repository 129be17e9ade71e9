"""The peers on a user's plant, each behind the same ports as our controller
(``systems.controller_diagram.ControllerDiagram``): Drake's differential IK
(``AddDiffIkController``), Drake's ``DifferentialInverseKinematicsSystem``
(``AddDiffIkSystemController``) and pink (``AddPinkController``), on the paper's plate
task; ``AddPeerController`` picks the one a run's ``controller.method`` names.

Each takes what a run's ``controller`` section (``RunControllerConfig``) shares with our
QP -- ``k1``, ``feedforward``, ``control_rate``, the joint limits -- and its own section;
the measures are evaluated (and logged) as for ours, with the section's weights. Drake's
system and pink load the arm's description again into a model of their own
(:class:`PeerModel`): they do not see the user's plant beyond the chain's kinematics the
measures use.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from redres.systems.controller_diagram import ControllerDiagram, add_controller_diagram
from redres.systems.obstacles import ObstacleSource
from redres.systems.peers.diffik import DiffIkController, DiffIkParameters
from redres.systems.peers.parameters import PEER_METHODS, RunControllerConfig
from redres.systems.plate_motion import PlateMotion
from redres.systems.tasks import PlateTask

__all__ = [
    "AddDiffIkController",
    "AddDiffIkSystemController",
    "AddPeerController",
    "AddPinkController",
    "PeerModel",
]


@dataclass(frozen=True)
class PeerModel:
    """What the peers that build a model of their own (``diffik_system``: Drake's
    planning ``RobotDiagram``; ``pink``: a Pinocchio model) need beside the arm's
    kinematics: they load the arm's description file again, so they do not see a
    user's plant, only the arm.

    Attributes:
      description: the arm's description as ``models.descriptions.add_arm_model`` takes
        it: ``model`` (a file or ``package://`` URI), ``end_effector_frame`` (E),
        ``X_ET`` (the tool tip T in E), and optionally ``base_frame``,
        ``locked_positions``, ``packages``.
      q_nominal: the nominal (start) posture [rad], the chain's order.
      R_WP: the task frame's orientation in W (the plate at rest; default: W's).
      obstacles: ``ObstacleParameters`` the peers' own collision constraints keep clear
        of, when ``controller.collision.enabled``.
    """

    description: dict
    q_nominal: np.ndarray
    R_WP: RotationMatrix | None = None
    obstacles: Sequence = ()


def _add(builder, plant, method: str, controller, make, **where) -> ControllerDiagram:
    """The peer of ``method``, ``make(kin, controller)`` -> ``(name, system)``, behind our
    ports; ``controller`` copied (None: the section's defaults), ``where`` the rest of
    ``add_controller_diagram``'s keywords."""
    if controller is None:
        controller = RunControllerConfig(method=method)
    controller = copy.deepcopy(controller)  # editing the caller's section changes nothing
    controller.validate("controller")
    return add_controller_diagram(
        builder, plant, lambda kin, collision: make(kin, controller), task=PlateTask(),
        collision=controller.collision, weights=controller.measure_weights(),
        formulation=controller.formulation, measure_point=controller.measure_point,
        method=method, **where,
    )  # fmt: skip


def AddDiffIkController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    *,
    tool_frame: Frame | str,
    X_FT: RigidTransform | None = None,
    controller: RunControllerConfig | None = None,
    model_instance: ModelInstanceIndex | None = None,
    obstacles: ObstacleSource | None = None,
    plate: PlateMotion | None = None,
    plant_contact: bool | None = None,
    name: str = "task_controller",
) -> ControllerDiagram:
    """Drake's ``DoDifferentialInverseKinematics`` on the plate task
    (``systems.peers.diffik.DiffIkController``, subsystem ``diffik_controller``), on the
    chain from the world to ``tool_frame`` of ``plant``: the ports of
    ``AddTaskController`` with the plate task. ``controller``: the run's section (its
    ``k1``, ``feedforward``, ``control_rate``, joint and rate limits)."""

    def make(kin, section):
        params = DiffIkParameters.from_controller(section)
        return "diffik_controller", DiffIkController(kin, params)

    return _add(
        builder, plant, "diffik", controller, make, tool_frame=tool_frame, X_FT=X_FT,
        model_instance=model_instance, obstacles=obstacles, plate=plate,
        plant_contact=plant_contact, name=name,
    )  # fmt: skip


def AddDiffIkSystemController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    *,
    tool_frame: Frame | str,
    peer: PeerModel,
    X_FT: RigidTransform | None = None,
    controller: RunControllerConfig | None = None,
    model_instance: ModelInstanceIndex | None = None,
    obstacles: ObstacleSource | None = None,
    plate: PlateMotion | None = None,
    plant_contact: bool | None = None,
    name: str = "task_controller",
) -> ControllerDiagram:
    """Drake's ``DifferentialInverseKinematicsSystem`` on the plate task
    (``systems.peers.diffik_system``, subsystem ``diffik_system_controller``), the arm
    loaded again from ``peer.description`` into Drake's own ``RobotDiagram``; the task
    frame ``peer.R_WP``, the nominal posture ``peer.q_nominal``; with
    ``controller.collision.enabled``, Drake's CollisionConstraint on ``peer.obstacles``
    (their poses from the ``X_WO`` input when they move)."""
    from redres.systems.peers.diffik_system import DiffIkSystemArm, DiffIkSystemController

    def make(kin, section):
        arm = DiffIkSystemArm(**peer.description)
        R_WP = RotationMatrix() if peer.R_WP is None else peer.R_WP
        system = DiffIkSystemController(
            arm, section.diffik_system, section, peer.q_nominal, R_WP, _obstacles(peer, section)
        )
        return "diffik_system_controller", system

    return _add(
        builder, plant, "diffik_system", controller, make, tool_frame=tool_frame, X_FT=X_FT,
        model_instance=model_instance, obstacles=obstacles, plate=plate,
        plant_contact=plant_contact, name=name,
    )  # fmt: skip


def AddPinkController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    *,
    tool_frame: Frame | str,
    peer: PeerModel,
    X_FT: RigidTransform | None = None,
    controller: RunControllerConfig | None = None,
    model_instance: ModelInstanceIndex | None = None,
    obstacles: ObstacleSource | None = None,
    plate: PlateMotion | None = None,
    plant_contact: bool | None = None,
    name: str = "task_controller",
) -> ControllerDiagram:
    """pink on Pinocchio (the ``peers`` extra; ``systems.peers.pink``, subsystem
    ``pink_controller``) on the plate task, the arm loaded from ``peer.description``,
    from the nominal posture ``peer.q_nominal``; with ``controller.collision.enabled``,
    pink's SelfCollisionBarrier on ``peer.obstacles``."""
    from redres.systems.peers.pink import PinkController, PinocchioArm

    def make(kin, section):
        arm = PinocchioArm(**peer.description)
        system = PinkController(
            arm, section.pink, section, peer.q_nominal, _obstacles(peer, section)
        )
        return "pink_controller", system

    return _add(
        builder, plant, "pink", controller, make, tool_frame=tool_frame, X_FT=X_FT,
        model_instance=model_instance, obstacles=obstacles, plate=plate,
        plant_contact=plant_contact, name=name,
    )  # fmt: skip


def _obstacles(peer: PeerModel, controller) -> list:
    """The obstacles a peer's own model keeps clear of: the peer's, when the rows are on."""
    return list(peer.obstacles) if controller.collision.enabled else []


def AddPeerController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    *,
    tool_frame: Frame | str,
    controller: RunControllerConfig,
    peer: PeerModel | None = None,
    **kwargs,
) -> ControllerDiagram:
    """The peer ``controller.method`` names (``PEER_METHODS``): ``AddDiffIkController``,
    ``AddDiffIkSystemController`` or ``AddPinkController``, with ``kwargs`` (``X_FT``,
    ``model_instance``, ``obstacles``, ``plate``, ``plant_contact``, ``name``).

    Raises:
      ValueError: the method is not a peer's, or ``diffik_system`` and ``pink`` lack
        ``peer``.
    """
    method = controller.method
    if method not in PEER_METHODS:
        raise ValueError(
            f"controller.method = {method!r}: a peer is one of {', '.join(PEER_METHODS)}"
        )
    if method == "diffik":
        return AddDiffIkController(
            builder, plant, tool_frame=tool_frame, controller=controller, **kwargs
        )
    if peer is None:
        raise ValueError(
            f"controller.method = {method!r} builds a model of its own: pass "
            "peer=PeerModel(description=..., q_nominal=...)"
        )
    add = AddDiffIkSystemController if method == "diffik_system" else AddPinkController
    return add(builder, plant, tool_frame=tool_frame, peer=peer, controller=controller, **kwargs)
