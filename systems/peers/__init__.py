"""The peers a user would weigh, as controllers of our diagrams on the same task and
ports: Drake's differential IK (``DoDifferentialInverseKinematics``, ``diffik``), Drake's
``DifferentialInverseKinematicsSystem`` (``diffik_system``), pink on Pinocchio (``pink``,
the ``peers`` extra); their ``Add...`` functions (``systems.peers.controllers``), their
parameter sections and the run's ``controller`` section that names them
(``systems.peers.parameters``), and the obstacles in their own models."""

from redres.systems.peers.controllers import (
    AddDiffIkController,
    AddDiffIkSystemController,
    AddPeerController,
    AddPinkController,
    PeerModel,
)
from redres.systems.peers.parameters import (
    METHODS,
    PEER_METHODS,
    DiffIkSystemParameters,
    PinkParameters,
    RunControllerConfig,
)

__all__ = [
    "METHODS",
    "PEER_METHODS",
    "AddDiffIkController",
    "AddDiffIkSystemController",
    "AddPeerController",
    "AddPinkController",
    "DiffIkSystemParameters",
    "PeerModel",
    "PinkParameters",
    "RunControllerConfig",
]
