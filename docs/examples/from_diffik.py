"""From Drake's DiffIK to redres: one Panda, one ``PiecewisePose`` of its hand, driven by
Drake's ``DifferentialInverseKinematicsIntegrator`` and by our controller with a pose
task -- the controller swapped with one call.

A Drake user's script. Both diagrams hold the same plant (the Franka Panda of
example-robot-data, its fingers included: 9 positions), the same trajectory source
(``PoseTrajectorySource``: the trajectory's pose and spatial velocity at the Context's
time) and an ideal arm (the commanded positions are the arm's)::

    Drake's DiffIK:
      source.desired_pose -> diffik.X_AE_desired
      diffik.joint_positions -> the arm's q (9)
    ours:
      source.desired_pose, desired_velocity -> controller.desired_pose, desired_velocity
      controller.commanded_velocity (the 7 arm joints) -> scatter (the plant's 9)
        -> Integrator -> the arm's q (9) -> controller.position

Drake's integrator holds the commanded positions in its own state, Euler-integrating the
velocities of ``DoDifferentialInverseKinematics`` (the pose error closed in one step);
ours commands velocities, and a Drake ``Integrator`` makes them positions.

Two trajectories (``--trajectory``):

  * ``reachable``: a pick-and-place of the hand (to a grasp on the left, down, up, over to
    a place on the right, back), turning about the vertical, 10 s;
  * ``past-reach``: a line of the hand forward at 0.1 m/s for 8 s, which leaves the arm's
    reach on its way, then the target held there, out of reach, 2 s more.

Each run logs the arm's q at every control tick; eta0 = sqrt(det(J J^T)) of the tool
point is evaluated at the logged q of both controllers with one definition (our
kinematics of the user's plant), beside the position and orientation errors. Where the
line leaves the reach is found by Drake's ``InverseKinematics`` along the trajectory.

Run it (example-robot-data comes with ``pip install -e '.[robots]'``)::

    .venv/bin/python docs/examples/from_diffik.py --trajectory both

Notation: W world, T the hand's tool frame ``panda_hand_tcp`` (the tool point), Td its
desired pose. SI units; angles printed in degrees.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator,
    DifferentialInverseKinematicsParameters,
    InverseKinematics,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Integrator, LogVectorOutput
from pydrake.trajectories import PiecewisePose

from redres.diagrams import AddActiveDofScatter, AddTaskController
from redres.models.descriptions import add_arm_model
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_evaluator import MeasuresView
from redres.systems.measures import manipulability
from redres.systems.pose_trajectory import PoseTrajectorySource
from redres.systems.qp_controller import ControllerConfig, StatusView
from redres.systems.tasks import PoseTask

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PACKAGES = {"example-robot-data": "pip:example-robot-data"}
TOOL = "panda_hand_tcp"
#: The Panda's ready posture, the fingers 2 cm open [rad, m] (9 positions).
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
#: [s] both controllers tick at 200 Hz (our controller's default rate).
PERIOD = ControllerConfig().control_period
#: [m/s], [s]: the line past the reach, and how long its end is held.
LINE_SPEED, LINE_DURATION, HOLD = 0.1, 8.0, 2.0


def add_panda() -> MultibodyPlant:
    """The user's plant: the Panda alone, finalized. The controllers read its kinematics
    only (the arm is ideal: its q is what they command), so it stays out of the diagram,
    where the simulator would integrate its free dynamics (the Panda falling under
    gravity, 18 states) at every step for nothing; ``Built`` keeps it alive."""
    plant = MultibodyPlant(0.0)
    add_arm_model(plant, PANDA, packages=PACKAGES)
    plant.Finalize()
    return plant


def ready_pose(plant: MultibodyPlant) -> RigidTransform:
    """X_WT at the ready posture."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, READY)
    return plant.CalcRelativeTransform(context, plant.world_frame(), plant.GetFrameByName(TOOL))


def reachable_trajectory(X_WT0: RigidTransform) -> PiecewisePose:
    """A pick-and-place of the hand from X_WT0 and back, 10 s: a grasp 0.15 m forward,
    0.2 m to the left and 0.25 m down, turned 45 deg about the vertical; a place on the
    right, turned the other way."""
    p0, R0 = X_WT0.translation(), X_WT0.rotation()

    def pose(dp, turn_deg):
        R = RotationMatrix.MakeZRotation(np.radians(turn_deg)) @ R0
        return RigidTransform(R, p0 + np.asarray(dp))

    times = [0.0, 2.0, 3.0, 4.0, 7.0, 8.0, 10.0]
    poses = [
        X_WT0,
        pose([0.15, 0.2, -0.15], 45.0),  # above the grasp
        pose([0.15, 0.2, -0.25], 45.0),  # the grasp
        pose([0.15, 0.2, -0.15], 45.0),
        pose([0.15, -0.2, -0.15], -30.0),  # above the place
        pose([0.15, -0.2, -0.25], -30.0),  # the place
        X_WT0,
    ]
    return PiecewisePose.MakeCubicLinearWithEndLinearVelocity(times, poses)


def line_past_reach(X_WT0: RigidTransform, direction=(1.0, 0.0, 0.0), speed=LINE_SPEED,
                    duration=LINE_DURATION) -> PiecewisePose:  # fmt: skip
    """The hand from X_WT0 along ``direction`` (in W) at ``speed`` [m/s] for
    ``duration`` [s], its orientation kept: far enough to leave the reach on the way."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    X_end = RigidTransform(X_WT0.rotation(), X_WT0.translation() + speed * duration * d)
    return PiecewisePose.MakeLinear([0.0, duration], [X_WT0, X_end])


@dataclass
class Built:
    """A diagram, its plant, and what the run reads back."""

    diagram: object
    plant: MultibodyPlant
    q_log: object  # the arm's q, every tick
    measures_log: object | None = None  # ours: the controller's measures
    status_log: object | None = None  # ours: the controller's status
    diffik: object | None = None  # Drake's: the integrator (its state set at the start)


# [drake-diffik]
def drake_diffik_diagram(trajectory, q0: np.ndarray) -> Built:
    """The Drake user's diagram: ``DifferentialInverseKinematicsIntegrator`` tracking the
    trajectory's pose of T, with the plant's joint limits and ``q0`` as its nominal
    posture; its ``joint_positions`` are the arm's q."""
    builder = DiagramBuilder()
    plant = add_panda()
    source = builder.AddSystem(PoseTrajectorySource(trajectory))
    params = DifferentialInverseKinematicsParameters(plant.num_positions(), plant.num_velocities())
    params.set_nominal_joint_position(q0)
    params.set_joint_position_limits(
        (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())
    )
    params.set_joint_velocity_limits(
        (plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits())
    )
    diffik = builder.AddSystem(
        DifferentialInverseKinematicsIntegrator(plant, plant.GetFrameByName(TOOL), PERIOD, params)
    )
    builder.Connect(source.GetOutputPort("desired_pose"), diffik.GetInputPort("X_AE_desired"))
    position = diffik.GetOutputPort("joint_positions")  # the arm's q (9)
    q_log = LogVectorOutput(position, builder, PERIOD)
    return Built(builder.Build(), plant, q_log, diffik=diffik)


# [/drake-diffik]


# [redres]
def redres_diagram(trajectory, q0: np.ndarray, task=None, config=None) -> Built:
    """The same diagram with our controller swapped in: ``AddTaskController`` with a pose
    task (``task``, default ``PoseTask()``; ``config``: the ``controller`` section, a
    ``ControllerConfig``, default the paper's). It commands the 7 arm joints'
    velocities; Drake's ``Selector`` spreads them onto the plant's 9 and an
    ``Integrator`` from ``q0`` makes them the arm's q, which the controller reads back
    whole."""
    builder = DiagramBuilder()
    plant = add_panda()
    source = builder.AddSystem(PoseTrajectorySource(trajectory))
    task = PoseTask() if task is None else task
    controller = AddTaskController(builder, plant, tool_frame=TOOL, task=task, controller=config)
    for name in ("desired_pose", "desired_velocity"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    scatter = AddActiveDofScatter(
        builder, controller.active_dof, controller.GetOutputPort("commanded_velocity")
    )
    arm = builder.AddSystem(Integrator(plant.num_positions()))
    arm.set_default_integral_value(q0)
    builder.Connect(scatter.get_output_port(), arm.get_input_port())
    position = arm.get_output_port()  # the arm's q (9)
    builder.Connect(position, controller.GetInputPort("position"))
    q_log = LogVectorOutput(position, builder, PERIOD)
    measures = LogVectorOutput(controller.GetOutputPort("measures"), builder, PERIOD)
    status = LogVectorOutput(controller.GetOutputPort("status"), builder, PERIOD)
    return Built(builder.Build(), plant, q_log, measures, status)


# [/redres]


@dataclass
class Run:
    """What one run logged, every control tick: the times [s], the arm's q (9, N), and
    ours' measures (``MeasuresView``) and fallbacks."""

    times: np.ndarray
    q: np.ndarray
    measures: MeasuresView | None = None
    fallbacks: int = 0


def simulate(built: Built, q0: np.ndarray, duration: float) -> Run:
    """Runs ``built`` from ``q0`` for ``duration`` [s]."""
    context = built.diagram.CreateDefaultContext()
    if built.diffik is not None:  # Drake's integrator starts where the arm is
        built.diffik.SetPositions(built.diffik.GetMyMutableContextFromRoot(context), q0)
    Simulator(built.diagram, context).AdvanceTo(duration)
    log = built.q_log.FindLog(context)
    if built.measures_log is None:
        return Run(log.sample_times(), log.data())
    measures = MeasuresView(built.measures_log.FindLog(context).data())
    status = StatusView(built.status_log.FindLog(context).data()[:, -1])
    return Run(log.sample_times(), log.data(), measures, int(status.fallback_count))


@dataclass
class Evaluation:
    """Per logged sample: eta0 of the tool point, the position error [m] and the
    orientation error [rad] against the trajectory at the sample's time."""

    times: np.ndarray
    eta0: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray


def evaluate(plant: MultibodyPlant, trajectory, run: Run) -> Evaluation:
    """eta0 = sqrt(det(J J^T)), J the 6 x 7 Jacobian of T, and the errors, at each logged
    q, with our kinematics of the user's plant (the same for both controllers)."""
    kin = ArmKinematics(plant, plant.GetFrameByName(TOOL))
    end = trajectory.end_time()
    eta0, position, orientation = [], [], []
    for t, q in zip(run.times, run.q.T, strict=True):
        result = kin.evaluate(q[kin.position_indices])
        X_WTd = trajectory.GetPose(min(t, end))
        eta0.append(manipulability(result.J))
        position.append(np.linalg.norm(result.p_WT - X_WTd.translation()))
        turn = X_WTd.rotation().multiply(RotationMatrix(result.R_WT).inverse())
        orientation.append(turn.ToAngleAxis().angle())
    return Evaluation(run.times, np.array(eta0), np.array(position), np.array(orientation))


def reachable(plant: MultibodyPlant, X_WT: RigidTransform, seeds) -> bool:
    """Whether Drake's InverseKinematics puts T at X_WT within the joint limits, from
    any of ``seeds`` (9-vectors)."""
    frame, W = plant.GetFrameByName(TOOL), plant.world_frame()
    for seed in seeds:
        ik = InverseKinematics(plant)
        ik.AddPositionConstraint(frame, [0, 0, 0], W, X_WT.translation(), X_WT.translation())
        ik.AddOrientationConstraint(frame, RotationMatrix(), W, X_WT.rotation(), 1e-6)
        if Solve(ik.prog(), seed).is_success():
            return True
    return False


def leaves_reach(plant: MultibodyPlant, trajectory, runs: list[Run], tolerance=1e-3):
    """When the trajectory's target leaves the reach [s]: bisection over time between a
    reachable start and an unreachable end, each time's IK seeded from the runs' q
    logged nearest that time and from the ready posture; None when the end is
    reachable. ``tolerance`` [s]."""

    def at(t: float) -> bool:
        seeds = [run.q[:, min(np.searchsorted(run.times, t), run.q.shape[1] - 1)] for run in runs]
        return reachable(plant, trajectory.GetPose(t), [*seeds, READY])

    low, high = trajectory.start_time(), trajectory.end_time()
    if at(high):
        return None
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if at(middle) else (low, middle)
    return low


def summary(evaluation: Evaluation, until: float | None, b0: float) -> dict:
    """eta0's lowest and its time below b0, the errors up to ``until`` [s] (None: the
    whole run) and at the end."""
    e = evaluation
    window = e.times <= (np.inf if until is None else until)
    orientation = e.orientation_error[window]
    below = np.flatnonzero(e.eta0 < b0)
    return {
        "eta0_min": float(e.eta0.min()),
        "eta0_below_b0_s": float(below.size * PERIOD),
        "first_below_b0_s": float(e.times[below[0]]) if below.size else None,
        "position_rms_mm": float(np.sqrt(np.mean(e.position_error[window] ** 2)) * 1e3),
        "position_max_mm": float(e.position_error[window].max() * 1e3),
        "orientation_rms_deg": float(np.degrees(np.sqrt(np.mean(orientation**2)))),
        "orientation_max_deg": float(np.degrees(orientation.max())),
        "end_position_error_mm": float(e.position_error[-1] * 1e3),
    }


def compare(which: str) -> dict:
    """Both controllers on ``which`` trajectory ("reachable" or "past-reach"): per
    controller, :func:`summary` while the target is reachable; and when it leaves the
    reach (past-reach)."""
    plant = add_panda()
    X_WT0 = ready_pose(plant)
    if which == "reachable":
        trajectory, duration = reachable_trajectory(X_WT0), 10.0
    else:
        trajectory, duration = line_past_reach(X_WT0), LINE_DURATION + HOLD
    b0 = ControllerConfig().b0
    runs = {
        "drake": simulate(drake_diffik_diagram(trajectory, READY), READY, duration),
        "redres": simulate(redres_diagram(trajectory, READY), READY, duration),
    }
    leave = None if which == "reachable" else leaves_reach(plant, trajectory, list(runs.values()))
    out: dict = {"trajectory": which, "duration_s": duration, "b0": b0, "leaves_reach_s": leave}
    for name, run in runs.items():
        out[name] = summary(evaluate(plant, trajectory, run), leave, b0)
        if run.measures is not None:
            out[name]["fallbacks"] = run.fallbacks
            out[name]["eta0_min_of_measures"] = float(np.min(run.measures.eta0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", choices=("reachable", "past-reach", "both"), default="both")
    args = parser.parse_args()
    which = ("reachable", "past-reach") if args.trajectory == "both" else (args.trajectory,)
    for name in which:
        r = compare(name)
        leave = r["leaves_reach_s"]
        where = "" if leave is None else f", the target leaves the reach at {leave:.2f} s"
        print(f"{name} ({r['duration_s']:g} s{where}; b0 = {r['b0']}):")
        for controller in ("drake", "redres"):
            s = r[controller]
            print(
                f"  {controller:6s} eta0 min {s['eta0_min']:.4f} ({s['eta0_below_b0_s']:.2f} s "
                f"below b0); while reachable: position rms {s['position_rms_mm']:.3f} mm, max "
                f"{s['position_max_mm']:.3f} mm, orientation rms {s['orientation_rms_deg']:.3f} "
                f"deg, max {s['orientation_max_deg']:.3f} deg; at the end "
                f"{s['end_position_error_mm']:.1f} mm off"
            )


if __name__ == "__main__":
    main()
