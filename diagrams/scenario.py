"""A run's configuration resolved once into what the diagram builders need.

``resolve_scenario(config)`` validates the configuration, copies it (so that a caller
who edits its ``Config`` afterwards changes nothing that was resolved or built from it),
resolves the reference once (``reference.resolve_reference``: a path's file read and its
time law computed), parses the arm's description once (``arm.load_arm``: its
kinematics, what it loaded, how many bodies it draws), and solves the start posture once
(``arm.start_posture``). ``load_scenario(path)`` is ``resolve_scenario(load_config(path))``.
Everything below the command line that runs a scenario (``simulate``,
``BuildTracingDiagram``, ``run_trace``) takes a ``Scenario``, never a ``Config``.
The builders then take their sections of it, as Drake's ``MakeHardwareStation`` takes
its scenario: ``AddArm`` the ``arm`` and ``simulation`` sections and the start posture,
``AddPlate`` the ``plate`` section, ``AddLissajousReference`` the ``lissajous`` section,
``AddTaskController`` the arm's plant and the ``controller`` section (and, for the
peers that load the arm themselves, ``Scenario.peer``).

A diagram built from a scenario parses the description once more, into its own plant
(one parse per plant built); the peers ``diffik_system`` and ``pink`` parse it into
their own models, and the application's disk estimate of a ``Config`` before its jobs
resolve their scenarios (``trace_output_bytes``) reads the model once more.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redres.diagrams.arm import (
    LoadedArm,
    arm_description,
    load_arm,
    start_posture,
    with_start_posture,
)
from redres.diagrams.config import (
    Config,
    ConfigError,
    config_source,
    load_config,
    validate_config,
)
from redres.diagrams.obstacles import check_obstacles_clear_of_curve
from redres.diagrams.reference import RunReference, resolve_reference
from redres.models.descriptions import ArmModel
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_point import resolve_measure_point
from redres.systems.peers import PeerModel

__all__ = ["Scenario", "load_scenario", "resolve_scenario"]


@dataclass(frozen=True)
class Scenario:
    """A resolved run.

    Attributes:
      config: a private copy of the configuration, ``arm.initial_positions`` the start
        posture solved (what a run's summary records, so that it reproduces the run).
      arm: the arm parsed once (``LoadedArm``: kinematics, model report, drawn bodies).
      reference: the run's reference resolved once (``RunReference``: the Lissajous
        curve, or the path and its time law).
      q0: the start posture [rad] (a copy on every read).
    """

    config: Config
    arm: LoadedArm
    reference: RunReference
    _q0: np.ndarray

    @property
    def q0(self) -> np.ndarray:
        return self._q0.copy()

    @property
    def kin(self) -> ArmKinematics:
        return self.arm.kin

    @property
    def model(self) -> ArmModel:
        return self.arm.model

    @property
    def peer(self) -> PeerModel:
        """What the peers that load the arm themselves (``diffik_system``, ``pink``)
        take: the arm's description, the start posture as the nominal one, the plate at
        rest's orientation as the task frame, the obstacles."""
        return PeerModel(
            arm_description(self.config),
            self.q0,
            self.config.X_WP.rotation(),
            list(self.config.obstacles),
        )


def resolve_scenario(config: Config, source: str = "configuration") -> Scenario:
    """``config`` validated, copied, its reference resolved, its arm loaded and its
    start posture solved. Raises ConfigError naming the field (``source``: where the
    configuration came from, for the message)."""
    if not isinstance(config, Config):
        raise TypeError(f"resolve_scenario takes a Config, not a {type(config).__name__}")
    validate_config(config, source)
    config = copy.deepcopy(config)
    try:
        reference = resolve_reference(config)
    except ValueError as e:
        raise ConfigError(f"{source}: {e}") from None
    check_obstacles_clear_of_curve(config, reference, source)
    arm = load_arm(config.arm)
    try:  # the frame the measures are taken at, checked against the model
        resolve_measure_point(arm.kin, config.controller.measure_point)
        config.controller.check_joint_count(arm.kin.num_joints)  # the rate limits' lengths
    except ValueError as e:
        raise ConfigError(f"{source}: {e}") from None
    q0 = np.asarray(start_posture(config, arm.kin, reference), dtype=float).copy()
    return Scenario(with_start_posture(config, q0), arm, reference, q0)


def load_scenario(path: str | Path | list | tuple | None = None) -> Scenario:
    """The scenario of the configuration file(s) at ``path`` (``load_config``: merged
    in order over the defaults; None: the defaults), resolved (``resolve_scenario``).
    Raises ConfigError naming the file and the field."""
    return resolve_scenario(load_config(path), config_source(path))
