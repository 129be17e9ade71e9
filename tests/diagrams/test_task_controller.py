"""``diagrams.task_controller``: our controller on a user's own MultibodyPlant.

The kinematics come from the user's plant (a published arm loaded beside a table and a
free box, the Panda's fingers left free): p_WT and J against Drake's
``CalcJacobianSpatialVelocity`` on that plant, dJ/dq against Drake's ``AutoDiffXd``
plant; ``AddTaskController`` on that plant gives our ``BuildTracingDiagram``'s commands;
the README's user script (docs/examples/own_plant.py) traces the curve; bad input is a
one-line error."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from helpers import load_example
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.geometry import Box, Convex
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, RevoluteJoint, SpatialInertia
from pydrake.planning import DofMask
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Integrator,
    LogVectorOutput,
    MatrixGain,
)

from redres.diagrams import (
    AddActiveDofScatter,
    AddLissajousReference,
    AddTaskController,
    BuildTracingDiagram,
)
from redres.diagrams.config import Config, load_config, resolve_model_path
from redres.diagrams.scenario import resolve_scenario
from redres.models import model_path
from redres.models.descriptions import add_arm_model
from redres.systems.kinematics import KinematicsError
from redres.systems.measure_evaluator import MeasuresView
from redres.systems.qp_controller import StatusView
from redres.systems.task_state import ContactReference
from redres.systems.tasks import PoseTask

pytest.importorskip("cmeel", reason="the 'robots' extra (example-robot-data)")

#: The arms of the issue, by their shipped configuration; ``lock``: the description's
#: joints off the chain held fixed by our loader (the PR2's torso is a prismatic joint
#: on the chain); otherwise every joint of the description stays free (the Panda's
#: fingers).
ARMS = {"pr2_official": True, "panda": False, "xarm7": False}


@dataclass
class UserPlant:
    builder: DiagramBuilder
    plant: MultibodyPlant
    config: Config


def _user_plant(name: str, time_step: float = 0.0) -> UserPlant:
    """A user's plant: the arm of ``models/<name>.yaml`` loaded by our loader, a table
    welded in the world and a free box (so that the plant has positions off the chain)."""
    config = load_config(model_path(f"{name}.yaml"))
    arm = config.arm
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step)
    # The user's things first: the box's positions come before the arm's.
    things = plant.AddModelInstance("things")
    table = plant.AddRigidBody("table", things, SpatialInertia.SolidBoxWithMass(5, 1, 1, 0.04))
    plant.WeldFrames(plant.world_frame(), table.body_frame(), RigidTransform([1.5, 0, -0.02]))
    plant.RegisterCollisionGeometry(table, RigidTransform(), Box(1, 1, 0.04), "table", _friction())
    plant.AddRigidBody("box", things, SpatialInertia.SolidBoxWithMass(0.5, 0.05, 0.05, 0.05))
    turntable = plant.AddRigidBody("turntable", things, SpatialInertia.SolidCylinderWithMass(
        1.0, 0.2, 0.05, [0, 0, 1]
    ))  # fmt: skip
    plant.AddJoint(RevoluteJoint(
        "turntable", plant.world_frame(), turntable.body_frame(), [0, 0, 1]
    ))  # fmt: skip
    add_arm_model(
        plant, resolve_model_path(arm.model, arm.packages), base_frame=arm.base_frame or None,
        end_effector_frame=arm.end_effector_frame if ARMS[name] else None,
        locked_positions=arm.locked_positions if ARMS[name] else None,
        packages=arm.packages, collision=True,
    )  # fmt: skip
    plant.Finalize()
    return UserPlant(builder, plant, config)


def _friction():
    from pydrake.geometry import ProximityProperties
    from pydrake.multibody.plant import CoulombFriction

    properties = ProximityProperties()
    properties.AddProperty("material", "coulomb_friction", CoulombFriction(0.5, 0.5))
    return properties


def _controller(user: UserPlant, **kwargs):
    config = user.config
    return AddTaskController(
        user.builder, user.plant, tool_frame=config.arm.end_effector_frame, X_FT=config.X_ET,
        controller=config.controller, **kwargs,
    )  # fmt: skip


def _postures(user: UserPlant, controller, count: int, seed: int) -> list[np.ndarray]:
    """Plant positions with the chain uniformly within its limits and the rest (the
    fingers, the free box) random too."""
    rng = np.random.default_rng(seed)
    kin = controller.kinematics
    plant = user.plant
    lower = np.where(np.isfinite(kin.position_lower_limits), kin.position_lower_limits, -np.pi)
    upper = np.where(np.isfinite(kin.position_upper_limits), kin.position_upper_limits, np.pi)
    out = []
    for _ in range(count):
        q = plant.GetDefaultPositions() + rng.uniform(-0.01, 0.01, plant.num_positions())
        q[controller.position_indices] = rng.uniform(lower, upper)
        out.append(q)
    return out


@pytest.mark.parametrize("name", sorted(ARMS))
def test_the_kinematics_are_those_of_the_users_plant(name):
    user = _user_plant(name)
    controller = _controller(user)
    kin, plant = controller.kinematics, user.plant
    assert plant.num_positions() > kin.num_joints  # the box (and fingers) off the chain
    # The chain's positions are not the plant's first (the turntable's is).
    assert controller.position_indices[0] > 0 and controller.velocity_indices[0] > 0
    frame_F = plant.GetFrameByName(user.config.arm.end_effector_frame)
    X_FT = user.config.X_ET
    W = plant.world_frame()
    context = plant.CreateDefaultContext()
    ad_plant = plant.ToAutoDiffXd()
    ad_context = ad_plant.CreateDefaultContext()
    ad_frame = ad_plant.GetFrameByName(frame_F.name())
    qi, vi = controller.position_indices, controller.velocity_indices
    for q in _postures(user, controller, 12, seed=7):
        result = kin.evaluate(q[qi])
        plant.SetPositions(context, q)
        X_WT = plant.CalcRelativeTransform(context, W, frame_F) @ X_FT
        np.testing.assert_allclose(result.p_WT, X_WT.translation(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.R_WT, X_WT.rotation().matrix(), rtol=0, atol=1e-12)
        Jv = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, frame_F, X_FT.translation(), W, W
        )[:, vi]
        np.testing.assert_allclose(result.J, np.vstack((Jv[3:], Jv[:3])), rtol=0, atol=1e-12)
        # dJ/dq_i: Drake's AutoDiffXd plant, derivatives wrt every plant position, the
        # chain's picked out.
        q_ad = InitializeAutoDiff(q).reshape(-1)
        ad_plant.SetPositions(ad_context, q_ad)
        J_ad = ad_plant.CalcJacobianSpatialVelocity(
            ad_context, JacobianWrtVariable.kV, ad_frame, X_FT.translation(),
            ad_plant.world_frame(), ad_plant.world_frame(),
        )[:, vi]  # fmt: skip
        J_ad = np.vstack((J_ad[3:], J_ad[:3]))
        np.testing.assert_allclose(ExtractValue(J_ad), result.J, rtol=0, atol=1e-12)
        H_ad = ExtractGradient(J_ad.reshape(-1, 1)).reshape(6, len(qi), len(q))[:, :, qi]
        np.testing.assert_allclose(result.H, np.moveaxis(H_ad, -1, 0), rtol=0, atol=1e-12)


def _our_commands(config: Config, duration: float) -> np.ndarray:
    built = BuildTracingDiagram(resolve_scenario(config))
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(duration)
    return built.loggers["commanded_velocity"].FindLog(simulator.get_context()).data()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ARMS))
def test_on_the_users_plant_the_commands_are_those_of_our_diagram(name):
    """The same arm, once in our tracing diagram, once in a user's plant (with a table,
    a free box and, for the Panda, its fingers free) under AddTaskController with an
    Integrator as the arm: the same commands, to 1e-9 rad/s."""
    duration = 2.0
    user = _user_plant(name, time_step=0.001)  # discrete: the free box falls cheaply
    scenario = resolve_scenario(user.config)  # the start posture our diagram uses
    config = scenario.config
    config.simulation.duration = duration
    ours = _our_commands(config, duration)

    controller = _controller(user)
    reference = AddLissajousReference(user.builder, config.lissajous, config.X_WP)
    arm = user.builder.AddSystem(Integrator(controller.num_joints))
    arm.set_default_integral_value(scenario.q0)
    b = user.builder
    b.Connect(reference.GetOutputPort("reference"), controller.GetInputPort("reference"))
    # The plant's whole q: the arm's (the integral) where the chain's sit, the rest at
    # the plant's defaults (the free box's quaternion included: no DofMask here).
    plant = user.plant
    S = np.zeros((plant.num_positions(), controller.num_joints))
    S[controller.position_indices, np.arange(controller.num_joints)] = 1.0
    rest = plant.GetDefaultPositions()
    rest[controller.position_indices] = 0.0
    whole = b.AddSystem(Adder(2, plant.num_positions()))
    spread = b.AddSystem(MatrixGain(S))
    b.Connect(arm.get_output_port(), spread.get_input_port())
    b.Connect(spread.get_output_port(), whole.get_input_port(0))
    b.Connect(b.AddSystem(ConstantVectorSource(rest)).get_output_port(), whole.get_input_port(1))
    b.Connect(whole.get_output_port(), controller.GetInputPort("position"))
    b.Connect(controller.GetOutputPort("commanded_velocity"), arm.get_input_port())
    logger = LogVectorOutput(
        controller.GetOutputPort("commanded_velocity"), b, config.control_period
    )
    diagram = b.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    theirs = logger.FindLog(simulator.get_context()).data()
    assert theirs.shape == ours.shape
    assert np.max(np.abs(ours)) > 1e-3  # the arm moved
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-9)


def _example():
    return load_example("own_plant")


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["kinematic", "dynamic"])
def test_the_users_script_traces_the_curve_on_the_panda(arm):
    """The README's user script: a discrete plant with the Panda (fingers included) and
    a table, Drake's IK for the start, our reference and controller; 20 s."""
    result = _example().run(arm, 20.0)
    assert result["fallbacks"] == 0
    assert result["in_plane_rms_m"] < 1e-3  # the bound
    # the tool moved along the curve (0.1 m across), not stood still at its start
    extent = np.ptp(result["tool_path_m"], axis=1)
    assert extent[:2].max() > 0.02


def test_a_panda_description_with_stl_collision_meshes_gets_convex_hulls():
    """Drake's own parser refuses the Panda's .stl collision meshes; our loader, into the
    user's plant, gives each link a Convex hull instead."""
    from pydrake.multibody.parsing import Parser

    config = load_config(model_path("panda.yaml"))
    path = resolve_model_path(config.arm.model, config.arm.packages)
    raw, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    parser = Parser(raw)
    parser.package_map().Add("example-robot-data", str(path.parents[3]))
    with pytest.raises(Exception, match=r"\.stl"):
        parser.AddModels(str(path))
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    add_arm_model(plant, path, packages=config.arm.packages, collision=True)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    link = plant.GetBodyByName("panda_link3")
    shapes = [inspector.GetShape(g) for g in plant.GetCollisionGeometriesForBody(link)]
    assert shapes and all(isinstance(s, Convex) for s in shapes)


def test_self_collision_rows_on_the_users_plant_see_the_table():
    user = _user_plant("panda")
    user.config.controller.collision.self_collision = True
    controller = _controller(user)
    assert controller.has_collision and controller.HasInputPort("query_object")
    assert "table" in controller.collision_evaluator.labels
    assert controller.HasOutputPort("collision")


def test_bad_input_is_a_one_line_error():
    plant = MultibodyPlant(0.0)
    with pytest.raises(ValueError, match="finalized"):
        AddTaskController(DiagramBuilder(), plant, tool_frame="x")
    user = _user_plant("panda")
    with pytest.raises(ValueError, match="tool_frame 'gripper': the plant has no frame"):
        AddTaskController(user.builder, user.plant, tool_frame="gripper")
    things = user.plant.GetModelInstanceByName("things")
    with pytest.raises(ValueError, match="model instance 'things' has no frame"):
        AddTaskController(
            user.builder, user.plant, model_instance=things, tool_frame="panda_hand_tcp"
        )
    user.config.controller.method = "pink"  # a peer: its own Add... function
    user.config.controller.joint_acceleration_limit = None  # pink takes none
    user.config.controller.joint_jerk_limit = None
    with pytest.raises(ValueError, match="'pink': AddTaskController builds our QP"):
        _controller(user)
    # A chain through the PR2's prismatic torso, left free: our kinematics refuse it.
    pr2 = load_config(model_path("pr2_official.yaml")).arm
    plant = MultibodyPlant(0.0)
    add_arm_model(
        plant, resolve_model_path(pr2.model, pr2.packages), base_frame="base_link",
        packages=pr2.packages,
    )  # fmt: skip
    plant.Finalize()
    with pytest.raises(KinematicsError, match="torso_lift_joint' is of type 'prismatic'"):
        AddTaskController(DiagramBuilder(), plant, tool_frame="l_gripper_tool_frame")
    # Collision rows without a SceneGraph.
    plant = MultibodyPlant(0.0)
    add_arm_model(
        plant, resolve_model_path(pr2.model, pr2.packages), base_frame="base_link",
        end_effector_frame="l_gripper_tool_frame", locked_positions=pr2.locked_positions,
        packages=pr2.packages,
    )  # fmt: skip
    plant.Finalize()
    config = Config()
    config.controller.collision.self_collision = True
    with pytest.raises(ValueError, match="not registered with a SceneGraph"):
        AddTaskController(
            DiagramBuilder(), plant, tool_frame="l_gripper_tool_frame",
            controller=config.controller,
        )  # fmt: skip


_COLLISION_PORTS = ["query_object", "V_WO", "X_WO", "V_WP"]
_OUTPUTS = ["commanded_velocity", "status", "measures", "task_state", "collision_state",
            "collision"]  # fmt: skip


def _names(system, kind: str) -> list[str]:
    count = getattr(system, f"num_{kind}_ports")()
    return [getattr(system, f"get_{kind}_port")(i).get_name() for i in range(count)]


@pytest.mark.parametrize("task", ["plate", "pose"])
@pytest.mark.parametrize("self_collision", [False, True])
def test_every_port_is_there_whatever_the_configuration(task, self_collision):
    """The same ports with and without collision rows: the plant's whole q in, the task's
    inputs, the collision inputs (unconnected: at rest, no query); the active DoFs'
    velocities out, the status and measures by name."""
    user = _user_plant("panda")
    user.config.controller.collision.self_collision = self_collision
    kwargs = {"task": PoseTask()} if task == "pose" else {}
    controller = _controller(user, **kwargs)
    inputs = ["position", *(["reference"] if task == "plate" else
                            ["desired_pose", "desired_velocity"])]  # fmt: skip
    assert _names(controller, "input") == inputs + _COLLISION_PORTS
    assert _names(controller, "output") == _OUTPUTS
    assert controller.has_collision == self_collision
    plant = user.plant
    assert controller.GetInputPort("position").size() == plant.num_positions()
    assert controller.GetOutputPort("commanded_velocity").size() == controller.num_joints == 7
    if self_collision:
        return  # its query_object is SceneGraph's, connected by AddTaskController
    context = controller.CreateDefaultContext()
    q = plant.GetDefaultPositions()
    q[controller.position_indices] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    controller.GetInputPort("position").FixValue(context, q)
    if task == "plate":
        reference = ContactReference(np.array([0.5, 0.0, 0.4]), np.zeros(3), np.eye(3))
        controller.GetInputPort("reference").FixValue(context, reference.to_vector())
    else:
        controller.GetInputPort("desired_pose").FixValue(context, RigidTransform([0.5, 0, 0.4]))
    collision = controller.GetOutputPort("collision").Eval(context)
    np.testing.assert_array_equal(collision, [np.inf, -1.0, -1.0, 0.0, 0.0])
    assert controller.GetOutputPort("collision_state").Eval(context).num_pairs == 0
    measures = MeasuresView(controller.GetOutputPort("measures").Eval(context))
    assert measures.eta0 > 0.0
    status = StatusView(controller.GetOutputPort("status").Eval(context))
    assert status.fallback_count == 0.0  # before the first tick


def test_the_active_dofs_are_the_chains_and_another_mask_is_named():
    user = _user_plant("panda")
    controller = _controller(user)
    mask = controller.active_dof
    assert list(mask.GetSelectedToFullIndex()) == list(controller.velocity_indices)
    assert mask.size() == user.plant.num_velocities()
    user = _user_plant("panda")
    panda = user.plant.GetModelInstanceByName("panda")
    selected = np.zeros(user.plant.num_velocities(), dtype=bool)
    for i in user.plant.GetJointIndices(panda):
        joint = user.plant.get_joint(i)
        selected[joint.velocity_start() : joint.velocity_start() + joint.num_velocities()] = True
    with pytest.raises(ValueError, match=r"active_dof selects the velocities .*: the controller "
                       r"commands exactly the joints on the chain"):  # fmt: skip
        _controller(user, active_dof=DofMask(selected.tolist()))  # the fingers too
    with pytest.raises(ValueError, match="active_dof has size 3: it must cover the plant's"):
        _controller(_user_plant("panda"), active_dof=DofMask(3, True))


@pytest.mark.parametrize("others", [False, True])
def test_the_scatter_puts_each_active_value_at_its_dof(others):
    """AddActiveDofScatter: entry GetSelectedToFullIndex()[k] is the k-th active value,
    every other entry the others' (or zero)."""
    mask = DofMask([False, True, True, False, True])
    builder = DiagramBuilder()
    active = builder.AddSystem(ConstantVectorSource([10.0, 20.0, 30.0]))
    rest = builder.AddSystem(ConstantVectorSource([-1.0, -2.0, -3.0, -4.0, -5.0]))
    scatter = AddActiveDofScatter(
        builder, mask, active.get_output_port(), rest.get_output_port() if others else None
    )
    builder.ExportOutput(scatter.get_output_port(), "full")
    diagram = builder.Build()
    full = diagram.GetOutputPort("full").Eval(diagram.CreateDefaultContext())
    off = (-1.0, -4.0) if others else (0.0, 0.0)
    np.testing.assert_array_equal(full, [off[0], 10.0, 20.0, off[1], 30.0])
