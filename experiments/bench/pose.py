"""The pose task's tick beside Drake's ``DifferentialInverseKinematicsSystem``'s, on the
same pose trajectory of the same Panda, timed in one run (``redres bench``'s ``pose``).

The Panda of example-robot-data with its fingers (9 positions; the ``robots`` extra), the
hand on a circle of :data:`RADIUS` in the y-z plane, turning about the vertical
(:func:`pose_trajectory`, a ``PiecewisePose``). The positions are consecutive ticks of
our closed loop on it (the pose task's command integrated), the targets the
trajectory's at each tick; on each, every call is timed as its users pay it, batches of
all of them interleaved over rounds (``timing.interleaved``):

  * ``pose_tick``: our tick as ``AddTaskController`` computes it -- the measure
    evaluator's ``task_state`` (the pose task's frame from the ``desired_pose`` and
    ``desired_velocity`` inputs, the chain's kinematics, every measure with its gradient)
    evaluated in a Context whose inputs are set in place, and the QP
    (``TaskQp.solve``: its update, OSQP from the previous solution, the status);
  * ``pose_qp``: the QP alone, on the same task states computed beforehand;
  * ``diffik_system``: Drake's system on the same plant, tool frame and targets, as its
    users call it: the ``position`` and ``desired_cartesian_poses`` inputs set in place
    and ``commanded_velocity`` evaluated (its recipe: a ``LeastSquaresCost`` and a
    ``JointCenteringCost`` weighted as the ``controller.diffik_system`` section weights
    them, a ``JointVelocityLimitConstraint`` with the plant's limits; the arm's 7 joints
    active; the pose error closed in one step, ``K_VX`` = 1). OSQP prints a line on
    stdout per call there: stdout goes to /dev/null for the whole batch.

Figures are {median, p10, p90} in microseconds per call; the ratios, ours / Drake's,
are ratios of medians of this run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsSystem
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.planning import (
    CollisionCheckerParams,
    DofMask,
    RobotDiagramBuilder,
    SceneGraphCollisionChecker,
)
from pydrake.systems.framework import BusValue
from pydrake.trajectories import PiecewisePose

from redres.experiments.bench.peers import stdout_to_devnull
from redres.experiments.bench.size import BenchSize
from redres.experiments.bench.timing import interleaved
from redres.models.descriptions import add_arm_model
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_evaluator import MeasureEvaluator
from redres.systems.peers.diffik_system import active_joint_limits, base_recipe
from redres.systems.peers.parameters import DiffIkSystemParameters
from redres.systems.qp_controller import ControllerConfig, TaskQp
from redres.systems.tasks import PoseTask

__all__ = ["BENCHMARKS", "pose_benchmarks", "pose_section", "pose_table", "pose_trajectory"]

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PACKAGES = {"example-robot-data": "pip:example-robot-data"}
TOOL = "panda_hand_tcp"
#: The Panda's ready posture, the fingers 2 cm open [rad, m].
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
#: [m] the circle's radius; [s] one lap.
RADIUS, PERIOD = 0.1, 10.0
#: The benchmarks' names, ours first (the module docstring).
BENCHMARKS = ("pose_tick", "pose_qp", "diffik_system")

_DiffIk = DifferentialInverseKinematicsSystem


def _panda(plant: MultibodyPlant) -> MultibodyPlant:
    add_arm_model(plant, PANDA, packages=PACKAGES)
    plant.Finalize()
    return plant


def pose_trajectory(X_WT0: RigidTransform) -> PiecewisePose:
    """The hand on a circle of RADIUS in the y-z plane through X_WT0, one lap in
    PERIOD, turning +-30 deg about the vertical as it goes."""
    times = np.linspace(0.0, PERIOD, 41)
    poses = []
    for t in times:
        phase = 2.0 * np.pi * t / PERIOD
        offset = RADIUS * np.array([0.0, np.sin(phase), 1.0 - np.cos(phase)])
        turn = RotationMatrix.MakeZRotation(np.radians(30.0) * np.sin(phase))
        poses.append(RigidTransform(turn @ X_WT0.rotation(), X_WT0.translation() + offset))
    v0 = np.array([0.0, RADIUS * 2.0 * np.pi / PERIOD, 0.0])  # d p / dt at t = 0 [m/s]
    return PiecewisePose.MakeCubicLinearWithEndLinearVelocity(times, poses, v0, v0)


class _Evaluator:
    """The measure evaluator of a pose task in a Context of its own, its inputs fixed
    once and set in place on each call (as a diagram's connected inputs change)."""

    def __init__(self, kin: ArmKinematics, controller: ControllerConfig, task: PoseTask) -> None:
        weights = controller.measure_weights()
        self.system = MeasureEvaluator(
            kin, weights.w_alpha, weights.w_beta, controller.formulation, task=task,
            whole_plant=True,
        )  # fmt: skip
        self.context = self.system.CreateDefaultContext()
        port = self.system.GetInputPort
        self._q = port("position").FixValue(self.context, READY)
        self._X = port("desired_pose").FixValue(self.context, AbstractValue.Make(RigidTransform()))
        self._V = port("desired_velocity").FixValue(
            self.context, AbstractValue.Make(SpatialVelocity.Zero())
        )
        self._state = self.system.GetOutputPort("task_state")

    def __call__(self, q: np.ndarray, X_WTd: RigidTransform, V_WTd: SpatialVelocity):
        """The task state at the plant's q with the target (X_WTd, V_WTd)."""
        self._q.GetMutableData().get_mutable_value().SetFromVector(q)
        self._X.GetMutableData().set_value(X_WTd)
        self._V.GetMutableData().set_value(V_WTd)
        return self._state.Eval(self.context)


def _diffik_system(controller: ControllerConfig, active: np.ndarray):
    """Drake's system for the Panda's tool frame (the module docstring); its goal
    frame's name."""
    builder = RobotDiagramBuilder(time_step=0.0)
    plant = _panda(builder.plant())
    robot = builder.Build()
    checker = SceneGraphCollisionChecker(
        CollisionCheckerParams(
            model=robot,
            robot_model_instances=[plant.GetModelInstanceByName("panda")],
            edge_step_size=0.05,  # [rad] unused: no edge is checked
            env_collision_padding=0.0,
        )
    )
    plant = checker.plant()
    limits = active_joint_limits(plant, active, controller.velocity_limit_scale)
    goal = plant.GetFrameByName(TOOL).scoped_name().to_string()
    recipe = base_recipe(DiffIkSystemParameters(), controller, limits)
    mask = np.zeros(plant.num_velocities(), dtype=bool)
    mask[active] = True
    inf = np.inf
    system = _DiffIk(
        recipe=recipe,
        task_frame=plant.world_frame().scoped_name().to_string(),
        collision_checker=checker,
        active_dof=DofMask(list(mask)),
        time_step=controller.control_period,
        K_VX=1.0,
        Vd_TG_limit=SpatialVelocity([inf, inf, inf], [inf, inf, inf]),
    )
    return system, goal


def pose_benchmarks(count: int) -> tuple[dict[str, Callable[[int], object]], dict]:
    """The benchmarks (the module docstring) on ``count`` consecutive ticks, and what
    they were run on."""
    plant = _panda(MultibodyPlant(0.0))
    kin = ArmKinematics(plant, plant.GetFrameByName(TOOL))
    controller, task = ControllerConfig(), PoseTask()
    h = controller.control_period
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, READY)
    trajectory = pose_trajectory(
        plant.CalcRelativeTransform(context, plant.world_frame(), kin.end_effector_frame)
    )
    # Our closed loop on the trajectory: the positions and targets of each tick.
    evaluate = _Evaluator(kin, controller, task)
    loop = TaskQp(kin, controller, task=task)
    q = READY.copy()
    ticks, states = [], []
    for k in range(count):
        X_WTd = trajectory.GetPose(k * h)
        V = np.asarray(trajectory.GetVelocity(k * h), dtype=float).reshape(-1)
        V_WTd = SpatialVelocity(V[:3], V[3:])
        ticks.append((q.copy(), X_WTd, V_WTd))
        states.append(evaluate(q, X_WTd, V_WTd))
        q[kin.position_indices] += h * loop.solve(states[-1])[0]
    ours, qp = TaskQp(kin, controller, task=task), TaskQp(kin, controller, task=task)
    # Drake's system in a Context of its own, its inputs fixed once and set in place.
    system, goal = _diffik_system(controller, kin.velocity_indices)
    drake_context = system.CreateDefaultContext()
    system.get_input_port_nominal_posture().FixValue(drake_context, READY)
    position = system.get_input_port_position().FixValue(drake_context, READY)
    bus = BusValue()
    bus.Set(goal, Value(RigidTransform()))
    desired = system.get_input_port_desired_cartesian_poses().FixValue(drake_context, bus)
    output = system.get_output_port_commanded_velocity()

    def diffik_system(i):
        q_i, X_WTd, _ = ticks[i]
        position.GetMutableData().get_mutable_value().SetFromVector(q_i)
        desired.GetMutableData().get_mutable_value().Set(goal, Value(X_WTd))
        return output.Eval(drake_context)

    benchmarks = {
        "pose_tick": lambda i: ours.solve(evaluate(*ticks[i])),
        "pose_qp": lambda i: qp.solve(states[i]),
        "diffik_system": diffik_system,
    }
    about = {
        "arm": "the Panda of example-robot-data (9 positions, the 7 arm joints commanded)",
        "trajectory": f"a circle of {RADIUS:g} m in {PERIOD:g} s, turning +-30 deg",
        "states": count,
        "control_period_s": h,
    }
    return benchmarks, about


def pose_section(size: BenchSize) -> dict:
    """``redres bench``'s ``pose``: ``{"about", "<name>": {"tick_us": stats},
    "ratio_<name>_vs_diffik_system"}``; or why it was skipped (the ``robots`` extra
    not installed)."""
    try:
        import cmeel  # noqa: F401  (example-robot-data's packaging)
    except ImportError as e:
        return {"skipped": f"the 'robots' extra is not installed ({e})"}
    count, rounds = size.states, size.rounds
    benchmarks, about = pose_benchmarks(count)
    with stdout_to_devnull():
        stats = interleaved(benchmarks, count, rounds)
    data: dict = {"about": about | {"rounds": rounds}}
    for name, st in stats.items():
        data[name] = {"tick_us": st}
    theirs = stats["diffik_system"]["median"]
    for name in ("pose_tick", "pose_qp"):
        data[f"ratio_{name}_vs_diffik_system"] = stats[name]["median"] / theirs
    return data


def pose_table(section: dict) -> str:
    """The pose section of bench.md: each call's median and p90 [us] and ours / Drake's
    system."""
    if "skipped" in section:
        return f"The pose task: skipped ({section['skipped']})."
    lines = [
        "| call | median [us] | p90 [us] | this / Drake's system |",
        "| --- | --- | --- | --- |",
    ]
    for name in BENCHMARKS:
        st = section[name]["tick_us"]
        ratio = section.get(f"ratio_{name}_vs_diffik_system")
        r = f"{ratio:.2f}x" if ratio is not None else "-"
        lines.append(f"| {name} | {st['median']:.1f} | {st['p90']:.1f} | {r} |")
    return "\n".join(lines)
