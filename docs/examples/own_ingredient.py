"""An ingredient of your own: keep the Panda's elbow above a height, computed from your
plant, while it tracks a pose.

A user's script: the Franka Panda of example-robot-data (its fingers included: 9
positions) in a plant of its own; a figure-eight of the hand with a turning orientation,
as Drake's ``PiecewisePose``; our controller with the pose task (``AddTaskController(...,
task=PoseTask())``) and the pose task's recipe (``task_recipe``: the paper's, the
singular-region bound's weight the pose task's own) plus one row of the user's own::

    z_E(q) >= h:   J_z,E qdot + nu >= -k (z_E - h)

the elbow E's height above the world's x-y plane [m], its Jacobian row ``J_z,E`` [m/rad]
read each tick from the user's own plant (at the plant's whole q, the controller's
``position`` input), a velocity damper that lets the elbow approach h no faster than with
the time constant 1/k, slacked with a weight above the tracking rows' (so that the
elbow wins where the two conflict, and the hard rows win over both).

Run it (example-robot-data comes with ``pip install -e '.[robots]'``)::

    .venv/bin/python docs/examples/own_ingredient.py

It prints, without the row and with it, the elbow's height at the start and its lowest
once the row has raised it, the hand's tracking errors, eta0's lowest value, the
fallbacks, and whether every joint stayed within its position limits. The start posture
has the elbow out to the side, below the floor.

Notation: W world, T the hand's tool frame ``panda_hand_tcp``, E the elbow (the origin
of ``panda_link4``). SI units.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Integrator, LogVectorOutput
from pydrake.trajectories import PiecewisePose

from redres.diagrams import AddActiveDofScatter, AddTaskController
from redres.models.descriptions import add_arm_model
from redres.systems.ingredients import task_recipe
from redres.systems.measure_evaluator import MeasuresView
from redres.systems.pose_trajectory import PoseTrajectorySource
from redres.systems.qp_controller import ControllerConfig, StatusView
from redres.systems.qp_terms import ConstraintRows
from redres.systems.tasks import PoseTask

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PACKAGES = {"example-robot-data": "pip:example-robot-data"}
TOOL, ELBOW = "panda_hand_tcp", "panda_link4"
#: [s] the elbow's lowest height is taken from then on (the row's time constant 0.5 s).
SETTLE = 3.0


class ElbowAbove(ConstraintRows):
    """``J_z,E qdot + nu >= -gain (z_E - height)``: one row, slacked (``slack_weight``)."""

    size = 1
    # [s^2/m^2] above the pose task's position rows (3e5), below the singular-region
    # bound's (PoseTask.Config.singular_region_slack_weight): the elbow gives before eta0
    # does.
    slack_weight = 1e7

    def __init__(self, frame: str, height: float, gain: float = 2.0) -> None:
        self.frame_name = frame
        self.height = height  # [m]
        self.gain = gain  # [1/s]

    def bind(self, setup) -> None:
        """Once, when the controller is built: a Context of the user's plant, the frame,
        and where the chain's velocities sit among the plant's."""
        self.plant: MultibodyPlant = setup.plant
        self.context = self.plant.CreateDefaultContext()
        self.frame = self.plant.GetFrameByName(self.frame_name)
        self.columns = setup.kinematics.velocity_indices

    def rows(self, state, dt):
        """Every tick: the row at the plant's whole q (``state.positions``)."""
        plant, W = self.plant, self.plant.world_frame()
        plant.SetPositions(self.context, state.positions)
        z = plant.CalcRelativeTransform(self.context, W, self.frame).translation()[2]
        J = plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kV, self.frame, [0.0, 0.0, 0.0], W, W
        )
        A = J[2:3, self.columns]  # the elbow's vertical velocity per chain joint
        return A, np.array([-self.gain * (z - self.height)]), np.array([np.inf])


def figure_eight(period: float = 10.0, turns: int = 2) -> PiecewisePose:
    """The hand on a figure-eight 0.2 m wide, 0.1 m high, pointing down, turning
    +-30 deg about the vertical and tilting +-10 deg as it goes; ``turns`` periods."""
    times = np.linspace(0.0, turns * period, 40 * turns + 1)
    poses = []
    for t in times:
        phase = 2.0 * np.pi * t / period
        p = [0.45, 0.10 * np.sin(phase), 0.40 + 0.05 * np.sin(2.0 * phase)]
        rpy = RollPitchYaw(
            np.pi + np.radians(10) * np.sin(phase), 0.0, np.radians(30) * np.sin(phase)
        )
        poses.append(RigidTransform(rpy, p))
    v0 = np.array([0.0, 0.10, 0.10]) * 2.0 * np.pi / period  # d p / dt at t = 0
    return PiecewisePose.MakeCubicLinearWithEndLinearVelocity(times, poses, v0, v0)


def start_posture(plant: MultibodyPlant, X_WT: RigidTransform) -> np.ndarray:
    """Drake's InverseKinematics: the hand at X_WT, the upper arm turned 1 rad
    (panda_joint3) -- the elbow out to the side, lower than it can be -- nearest the
    Panda's ready pose otherwise."""
    ik = InverseKinematics(plant)
    frame, W = plant.GetFrameByName(TOOL), plant.world_frame()
    ik.AddPositionConstraint(frame, [0, 0, 0], W, X_WT.translation(), X_WT.translation())
    ik.AddOrientationConstraint(frame, RigidTransform().rotation(), W, X_WT.rotation(), 1e-4)
    ready = np.array([0.0, -0.785, 1.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
    prog = ik.get_mutable_prog()
    prog.AddBoundingBoxConstraint(ready[2], ready[2], ik.q()[2])
    prog.AddQuadraticErrorCost(np.eye(9), ready, ik.q())
    result = Solve(ik.prog(), ready)
    if not result.is_success():
        raise RuntimeError("no start posture found")
    return result.GetSolution(ik.q())


def run(
    height: float | None = None, duration: float = 20.0, controller: ControllerConfig | None = None
) -> dict:
    """The figure-eight for ``duration`` [s], the elbow row on at ``height`` [m] (None:
    the pose task's recipe alone) beside the recipe ``task_recipe`` makes of
    ``controller`` (default: the paper's section); what it measured."""
    controller = ControllerConfig() if controller is None else controller
    builder = DiagramBuilder()
    # The user's plant, for its kinematics only (the arm is the Integrator below): out of
    # the diagram, where the simulator would integrate its free dynamics at every step.
    plant = MultibodyPlant(0.0)
    add_arm_model(plant, PANDA, packages=PACKAGES)
    plant.Finalize()
    trajectory = figure_eight()
    source = builder.AddSystem(PoseTrajectorySource(trajectory))
    task = PoseTask()
    recipe = task_recipe(controller, task)  # what AddTaskController would build alone
    if height is not None:
        recipe.add(ElbowAbove(ELBOW, height))
    controller = AddTaskController(builder, plant, tool_frame=TOOL, task=task, recipe=recipe)
    for name in ("desired_pose", "desired_velocity"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    # The arm: the integral of the command, spread onto the plant's 9 velocities.
    scatter = AddActiveDofScatter(
        builder, controller.active_dof, controller.GetOutputPort("commanded_velocity")
    )
    arm = builder.AddSystem(Integrator(plant.num_positions()))
    builder.Connect(scatter.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), controller.GetInputPort("position"))
    period = 1.0 / ControllerConfig().control_rate
    q_log = LogVectorOutput(arm.get_output_port(), builder, period)
    status_log = LogVectorOutput(controller.GetOutputPort("status"), builder, period)
    measures_log = LogVectorOutput(controller.GetOutputPort("measures"), builder, period)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q0 = start_posture(plant, trajectory.GetPose(0.0))
    arm.set_integral_value(arm.GetMyMutableContextFromRoot(context), q0)
    Simulator(diagram, context).AdvanceTo(duration)

    # The elbow's height and the hand's errors, from the user's plant at the logged q.
    log = q_log.FindLog(context)
    scratch = plant.CreateDefaultContext()
    W, tool, elbow = plant.world_frame(), plant.GetFrameByName(TOOL), plant.GetFrameByName(ELBOW)
    z, position_error, angle_error = [], [], []
    for t, q in zip(log.sample_times(), log.data().T, strict=True):
        plant.SetPositions(scratch, q)
        z.append(plant.CalcRelativeTransform(scratch, W, elbow).translation()[2])
        X_WT = plant.CalcRelativeTransform(scratch, W, tool)
        X_WTd = trajectory.GetPose(t)
        position_error.append(np.linalg.norm(X_WT.translation() - X_WTd.translation()))
        turn = X_WTd.rotation().multiply(X_WT.rotation().inverse())
        angle_error.append(turn.ToAngleAxis().angle())
    q = log.data()
    within = (q >= plant.GetPositionLowerLimits()[:, None] - 1e-9) & (
        q <= plant.GetPositionUpperLimits()[:, None] + 1e-9
    )
    settled = log.sample_times() >= SETTLE
    return {
        "height_m": height,
        "elbow_start_m": float(z[0]),
        "elbow_min_m": float(np.min(np.asarray(z)[settled])),
        "position_rms_m": float(np.sqrt(np.mean(np.square(position_error)))),
        "orientation_rms_deg": float(np.degrees(np.sqrt(np.mean(np.square(angle_error))))),
        "eta0_min": float(np.min(MeasuresView(measures_log.FindLog(context).data()).eta0)),
        "fallbacks": int(StatusView(status_log.FindLog(context).data()[:, -1]).fallback_count),
        "within_position_limits": bool(within.all()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="[s]")
    parser.add_argument("--height", type=float, default=0.64, help="[m] the elbow's floor")
    args = parser.parse_args()
    for height in (None, args.height):
        r = run(height, args.duration)
        label = "pose task's recipe" if height is None else f"with elbow >= {height:.3f} m"
        print(
            f"{label}: elbow at the start {r['elbow_start_m']:.4f} m, lowest after "
            f"{SETTLE:g} s {r['elbow_min_m']:.4f} m; hand rms {r['position_rms_m'] * 1e3:.4f} "
            f"mm and {r['orientation_rms_deg']:.4f} deg; eta0 min {r['eta0_min']:.4f}; "
            f"{r['fallbacks']} fallbacks; within the position limits: "
            f"{r['within_position_limits']}"
        )


if __name__ == "__main__":
    main()
