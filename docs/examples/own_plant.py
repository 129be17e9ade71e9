"""Our controller on your own MultibodyPlant: a Panda with its fingers and a table.

A user's script, with Drake's own pieces wherever Drake has them: a discrete
``MultibodyPlant`` (1 ms) holding the Franka Panda of example-robot-data (its fingers
included) and a table welded in the world; Drake's ``InverseKinematics`` for the start
posture; our reference (``AddLissajousReference``) on the table and our controller
(``AddTaskController``) on the plant. Two ways to move the arm:

  * ``--arm kinematic``: a plain ``Integrator`` as the arm, q the integral of the command;
  * ``--arm dynamic``: the plant's own dynamics (gravity, contact) under Drake's
    ``InverseDynamicsController``, tracking the integrated command.

The controller reads the plant's whole q (9 positions: the arm's 7, the fingers' 2) and
commands its active DoFs, the arm's 7 joints; Drake's ``Selector``
(``AddActiveDofScatter``) spreads them onto the plant's 9 velocities, the fingers' zero.
The tool's path is computed from the plant afterwards, and the in-plane tracking error
(the error's component in the table's x-y plane) reported after 2 s.

Run it (example-robot-data comes with ``pip install -e '.[robots]'``)::

    .venv/bin/python docs/examples/own_plant.py --arm dynamic --duration 20

Notation: W world, F the tool frame (``panda_hand_tcp``), T the tool tip (``X_FT``),
P the table's plate frame, C the contact frame. SI units.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.geometry import Box, ProximityProperties
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Integrator, LogVectorOutput, Multiplexer

from redres.diagrams import AddActiveDofScatter, AddLissajousReference, AddTaskController
from redres.models.descriptions import add_arm_model
from redres.systems.lissajous_reference import LissajousParameters
from redres.systems.qp_controller import ControllerConfig, StatusView
from redres.systems.task_state import ContactReference

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PACKAGES = {"example-robot-data": "pip:example-robot-data"}
#: The plate: the table's top, in front of the arm, 0.2 m up [m].
X_WP = RigidTransform([0.5, 0.0, 0.2])
#: A 0.05 m stylus along the hand's approach, z_T pointing back out of the hand.
X_FT = RigidTransform(RollPitchYaw(np.pi, 0.0, 0.0), [0.0, 0.0, 0.05])
#: [m] how far open each finger is held.
FINGER_OPENING = 0.02


def add_table(plant) -> None:
    """A 0.6 x 0.8 x 0.04 m table top, welded with its top face on the plate."""
    instance = plant.AddModelInstance("table")
    inertia = SpatialInertia.SolidBoxWithMass(10.0, 0.6, 0.8, 0.04)
    table = plant.AddRigidBody("table", instance, inertia)
    plant.WeldFrames(plant.world_frame(), table.body_frame(), X_WP @ RigidTransform([0, 0, -0.02]))
    box = Box(0.6, 0.8, 0.04)
    plant.RegisterVisualGeometry(table, RigidTransform(), box, "table", [0.6, 0.45, 0.3, 1.0])
    properties = ProximityProperties()
    properties.AddProperty("material", "coulomb_friction", CoulombFriction(0.5, 0.5))
    plant.RegisterCollisionGeometry(table, RigidTransform(), box, "table", properties)


def start_posture(plant, tool_frame, p_WC: np.ndarray, finger_indices) -> np.ndarray:
    """Drake's InverseKinematics: the tool tip on the curve's start, z_T along the
    table's normal, the fingers at FINGER_OPENING; from the Panda's usual ready pose."""
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(tool_frame, X_FT.translation(), plant.world_frame(), p_WC, p_WC)
    ik.AddAngleBetweenVectorsConstraint(
        tool_frame, X_FT.rotation().col(2), plant.world_frame(), [0, 0, 1], 0.0, 1e-3
    )
    q = ik.q()
    prog = ik.get_mutable_prog()
    for i in finger_indices:
        prog.AddBoundingBoxConstraint(FINGER_OPENING, FINGER_OPENING, q[i])
    ready = np.zeros(plant.num_positions())
    ready[:7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    ready[list(finger_indices)] = FINGER_OPENING
    prog.AddQuadraticErrorCost(np.eye(len(ready)), ready, q)
    result = Solve(prog, ready)
    if not result.is_success():
        raise RuntimeError("no start posture found")
    return result.GetSolution(q)


def build(arm: str):
    """The user's diagram; returns it, its plant, the controller and the loggers."""
    builder = DiagramBuilder()
    # The kinematic arm is the Integrator below and the plant gives only its kinematics:
    # it is built in a builder of its own, out of the diagram, where the simulator would
    # step its dynamics (the arm falling onto the table) every millisecond for nothing.
    plant_builder = builder if arm == "dynamic" else DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(plant_builder, time_step=0.001)
    add_arm_model(plant, PANDA, packages=PACKAGES, collision=True)  # STL hulls made convex
    panda = plant.GetModelInstanceByName("panda")
    for index in plant.GetJointIndices(panda):  # an actuator on each joint, fingers too
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1:
            plant.AddJointActuator(f"{joint.name()}_actuator", joint)
    add_table(plant)
    plant.Finalize()

    lissajous = LissajousParameters()  # the paper's curve: 0.1 m across, 0.01 rad/s
    reference = AddLissajousReference(builder, lissajous, X_WP)
    controller = AddTaskController(
        builder, plant, model_instance=panda, tool_frame="panda_hand_tcp", X_FT=X_FT,
        controller=ControllerConfig(),
    )  # fmt: skip
    builder.Connect(reference.GetOutputPort("reference"), controller.GetInputPort("reference"))

    # The command (the arm's 7 joints) spread onto the plant's 9 velocities, fingers 0.
    command = AddActiveDofScatter(
        builder, controller.active_dof, controller.GetOutputPort("commanded_velocity")
    ).get_output_port()
    nq = plant.num_positions()
    q_desired = builder.AddSystem(Integrator(nq))  # q_d: the integral of the command
    builder.Connect(command, q_desired.get_input_port())
    if arm == "kinematic":  # the arm is the integral
        position = q_desired.get_output_port()
    else:  # the plant's own dynamics, its joints tracking [q_d, qdot_cmd]
        desired = builder.AddSystem(Multiplexer([nq, nq]))
        builder.Connect(q_desired.get_output_port(), desired.get_input_port(0))
        builder.Connect(command, desired.get_input_port(1))
        ones = np.ones(nq)
        joints = builder.AddSystem(
            InverseDynamicsController(plant, 400.0 * ones, 0.0 * ones, 40.0 * ones, False)
        )
        builder.Connect(plant.get_state_output_port(), joints.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), joints.get_input_port_desired_state())
        builder.Connect(
            joints.get_output_port_generalized_force(),
            plant.get_applied_generalized_force_input_port(),
        )
        position = plant.get_state_output_port()  # [q, v]: q picked out just below
        split = builder.AddSystem(Demultiplexer([nq, plant.num_velocities()]))
        builder.Connect(position, split.get_input_port())
        position = split.get_output_port(0)
    builder.Connect(position, controller.GetInputPort("position"))  # the plant's whole q
    period = 1.0 / ControllerConfig().control_rate
    loggers = {
        "position": LogVectorOutput(position, builder, period),
        "reference": LogVectorOutput(reference.GetOutputPort("reference"), builder, period),
        "status": LogVectorOutput(controller.GetOutputPort("status"), builder, period),
    }
    return builder.Build(), plant, controller, q_desired, loggers


def run(arm: str = "kinematic", duration: float = 20.0) -> dict:
    """Builds and simulates the user's diagram; returns what it measured."""
    diagram, plant, controller, q_desired, loggers = build(arm)
    context = diagram.CreateDefaultContext()
    fingers = controller.active_dof.Complement().GetSelectedToFullIndex()
    tool_frame = controller.kinematics.end_effector_frame
    # The curve's start, read off the reference at t = 0.
    reference = diagram.GetSubsystemByName("lissajous_reference")
    start = reference.GetOutputPort("reference").Eval(reference.GetMyContextFromRoot(context))
    q0 = start_posture(plant, tool_frame, ContactReference.from_vector(start).p_WC, fingers)
    if arm == "dynamic":  # the plant's own state: the arm starts there
        plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    q_desired.set_integral_value(q_desired.GetMyMutableContextFromRoot(context), q0)

    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)

    # The tool's path from the user's plant, at the logged positions.
    q = loggers["position"].FindLog(context).data()
    times = loggers["position"].FindLog(context).sample_times()
    p_WCs = loggers["reference"].FindLog(context).data()[:3]  # p_WC [m], ReferenceView
    scratch = plant.CreateDefaultContext()
    p_WT = np.empty((3, q.shape[1]))
    for k in range(q.shape[1]):
        plant.SetPositions(scratch, q[:, k])
        X_WF = plant.CalcRelativeTransform(scratch, plant.world_frame(), tool_frame)
        p_WT[:, k] = (X_WF @ X_FT).translation()
    error_P = X_WP.rotation().inverse().matrix() @ (p_WT - p_WCs)
    after = times >= 2.0
    in_plane = np.linalg.norm(error_P[:2, after], axis=0)
    status = StatusView(loggers["status"].FindLog(context).data()[:, -1])
    return {
        "arm": arm,
        "duration_s": duration,
        "in_plane_rms_m": float(np.sqrt(np.mean(in_plane**2))),
        "in_plane_max_m": float(np.max(in_plane)),
        "normal_rms_m": float(np.sqrt(np.mean(error_P[2, after] ** 2))),
        "fallbacks": int(status.fallback_count),
        "tool_path_m": p_WT,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arm", choices=("kinematic", "dynamic"), default="kinematic")
    parser.add_argument("--duration", type=float, default=20.0, help="[s]")
    args = parser.parse_args()
    result = run(args.arm, args.duration)
    print(
        f"{result['arm']} arm, {result['duration_s']:g} s: in-plane rms after 2 s "
        f"{result['in_plane_rms_m'] * 1e3:.4f} mm (max {result['in_plane_max_m'] * 1e3:.4f} mm), "
        f"along the normal {result['normal_rms_m'] * 1e3:.4f} mm, "
        f"{result['fallbacks']} fallbacks"
    )


if __name__ == "__main__":
    main()
