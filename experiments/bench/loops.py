"""The workloads the benchmarks share: the PR2's configurations (consecutive ticks of the
closed loop, or random ones around the start), the controller's tick on them, Drake's
DiffIK on the same, and the closed-loop simulation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DoDifferentialInverseKinematics,
)
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from redres.diagrams.config import Config
from redres.diagrams.tracing import BuildTracingDiagram, resolve_scenario
from redres.systems.kinematics import ArmKinematics
from redres.systems.lissajous_reference import lissajous_point
from redres.systems.qp_controller import TaskQp
from redres.systems.task_state import ContactReference, evaluate_task_state

__all__ = [
    "BenchSetup",
    "ClosedLoop",
    "closed_loop_trajectory",
    "controller_tick",
    "diffik_benchmark",
    "random_setup",
]


@dataclass
class BenchSetup:
    """The PR2 of the default configuration and the configurations the benchmarks use."""

    config: Config
    kin: ArmKinematics
    qs: np.ndarray  # (count, n) [rad]
    references: list[ContactReference]


def closed_loop_trajectory(count: int) -> BenchSetup:
    """Consecutive ticks of the closed loop (the default task from its start, the
    command integrated): the configurations and references the controller meets."""
    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    qp = TaskQp(kin, config.controller)
    q = np.asarray(config.arm.initial_positions, dtype=float)
    qs, references = [], []
    h = config.control_period
    for k in range(count):
        reference = lissajous_point(k * h, config.lissajous, config.X_WP)
        qs.append(q.copy())
        references.append(reference)
        q = q + h * qp.solve(evaluate_task_state(kin.chain, q, reference))[0]
    return BenchSetup(config, kin, np.array(qs), references)


def random_setup(count: int, seed: int = 0) -> BenchSetup:
    """Random configurations around the start posture, each with a reference 1.2 mm
    off the tool tip (no two calls alike: a warm start gains nothing)."""
    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    rng = np.random.default_rng(seed)
    q0 = np.asarray(config.arm.initial_positions)
    # Configurations the controller meets: around the start posture, within the limits.
    qs = np.clip(
        q0 + 0.3 * rng.normal(size=(count, kin.num_joints)),
        np.maximum(kin.position_lower_limits, -np.pi) + 0.05,
        np.minimum(kin.position_upper_limits, np.pi) - 0.05,
    )
    start = lissajous_point(0.0, config.lissajous, config.X_WP)
    references = [
        ContactReference(
            kin.evaluate(q).p_WT + np.array([1e-3, -5e-4, 2e-4]), start.v_WC, start.R_WC
        )
        for q in qs
    ]
    return BenchSetup(config, kin, qs, references)


def diffik_benchmark(s: BenchSetup) -> Callable[[int], object]:
    """Drake's differential IK on the same plant, frame and configurations: track the
    same tool-tip displacement (as a pose of E), with the same limits and time step."""
    plant = s.kin.plant
    params = DifferentialInverseKinematicsParameters(plant.num_positions(), plant.num_velocities())
    params.set_time_step(s.config.control_period)
    params.set_joint_position_limits((s.kin.position_lower_limits, s.kin.position_upper_limits))
    params.set_joint_velocity_limits((-s.kin.velocity_limits, s.kin.velocity_limits))
    context = plant.CreateDefaultContext()
    X_ET_inv = s.config.X_ET.inverse()
    frame_E = s.kin.end_effector_frame
    targets = []
    for q, ref in zip(s.qs, s.references, strict=True):
        X_WT = s.kin.evaluate(q).X_WT
        targets.append(RigidTransform(X_WT.rotation(), ref.p_WC) @ X_ET_inv)

    def diffik(i):
        plant.SetPositions(context, s.qs[i])
        return DoDifferentialInverseKinematics(plant, context, targets[i], frame_E, params)

    return diffik


def controller_tick(s: BenchSetup, qp: TaskQp | None = None) -> Callable[[int], object]:
    """One control tick as the diagram computes it, inputs given, a new q every call:
    the evaluator's task state (kinematics, measures, gradients) and the QP (update,
    OSQP, command)."""
    qp = qp or TaskQp(s.kin, s.config.controller)
    chain = s.kin.chain

    def tick(i):
        return qp.solve(evaluate_task_state(chain, s.qs[i], s.references[i]))

    return tick


class ClosedLoop:
    """The closed-loop kinematic simulation of the default task, without recording,
    advanced by ``ticks`` control periods per call (the benchmark's unit: one tick)."""

    def __init__(self, ticks: int, config: Config | None = None) -> None:
        self._ticks = ticks
        self._scenario = resolve_scenario(Config() if config is None else config)
        self._config = self._scenario.config
        self._restart()

    def _restart(self) -> None:
        built = BuildTracingDiagram(self._scenario)
        self._diagram = built.diagram
        self._simulator = Simulator(self._diagram)
        ApplySimulatorConfig(self._config.simulation.simulator, self._simulator)
        self._simulator.Initialize()
        self._context = self._simulator.get_context()
        self._logs = [logger.FindMutableLog(self._context) for logger in built.loggers.values()]

    def __call__(self, i: int) -> int:
        t = self._context.get_time()
        if t > 0.9 * self._config.simulation.duration:
            self._restart()
            t = 0.0
        self._simulator.AdvanceTo(t + self._ticks * self._config.control_period)
        for log in self._logs:  # as simulate() drains them between chunks
            log.Clear()
        return self._ticks
