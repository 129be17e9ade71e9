"""The pose task on a Drake user's Panda (example-robot-data, fingers and all: 9
positions) through ``AddTaskController`` with the plant's whole q as ``position``: a
reachable figure-eight with a turning orientation, driven by Drake's ``PiecewisePose``
(docs/examples/own_ingredient.py, its recipe the pose task's alone), tracked to under 1 mm
and 0.5 deg; a pose at rest with ``desired_velocity`` unconnected is reached; the
user's own ingredient raises the elbow and the hard rows still hold."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_example
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, Integrator

from redres.diagrams import AddActiveDofScatter, AddTaskController
from redres.models.descriptions import add_arm_model
from redres.systems.qp_controller import ControllerConfig
from redres.systems.tasks import PoseTask

pytest.importorskip("cmeel", reason="the 'robots' extra (example-robot-data)")
#: Closed-loop runs: out of the fast loop.
pytestmark = pytest.mark.slow


#: [s] one lap of the figure-eight (its period): the whole curve and every turn of the
#: orientation; a second lap repeats the first (the same lowest elbow, eta0 and rms).
LAP = 10.0


def _example():
    return load_example("own_ingredient")


@pytest.fixture(scope="module")
def recipe_alone() -> dict:
    """One lap with the pose task's recipe alone (no elbow row, the paper's b0): what the
    tracking test and the elbow test both read."""
    return _example().run(None, LAP)


def test_the_panda_tracks_a_figure_eight_with_a_turning_orientation(recipe_alone):
    """One lap: position rms < 1 mm, orientation rms < 0.5 deg (the issue's bounds), no
    fallback, the joints within their limits, eta0 above b0."""
    r = recipe_alone
    assert r["position_rms_m"] < 1e-3
    assert r["orientation_rms_deg"] < 0.5
    assert r["fallbacks"] == 0 and r["within_position_limits"]
    assert r["eta0_min"] >= ControllerConfig().b0


def test_a_pose_at_rest_is_reached_with_the_velocity_input_unconnected():
    """desired_velocity unconnected (zero): from the ready posture, a pose 5 cm and 0.3
    rad away is reached within 1 s (the corrections clipped at 0.1 m/s and 0.5 rad/s)."""
    example = _example()
    builder = DiagramBuilder()
    plant = MultibodyPlant(0.0)  # its kinematics only: out of the diagram (the example's)
    add_arm_model(plant, example.PANDA, packages=example.PACKAGES)
    plant.Finalize()
    controller = AddTaskController(builder, plant, tool_frame=example.TOOL, task=PoseTask())
    ready = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, ready)
    frame = plant.GetFrameByName(example.TOOL)
    X_WT0 = plant.CalcRelativeTransform(context, plant.world_frame(), frame)
    turn = RotationMatrix.MakeZRotation(0.3)
    X_WTd = RigidTransform(turn @ X_WT0.rotation(), X_WT0.translation() + [0.0, 0.05, 0.0])
    target = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WTd)))
    builder.Connect(target.get_output_port(), controller.GetInputPort("desired_pose"))
    scatter = AddActiveDofScatter(
        builder, controller.active_dof, controller.GetOutputPort("commanded_velocity")
    )
    arm = builder.AddSystem(Integrator(plant.num_positions()))
    arm.set_default_integral_value(ready)
    builder.Connect(scatter.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), controller.GetInputPort("position"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    q = arm.get_output_port().Eval(arm.GetMyContextFromRoot(simulator.get_context()))
    plant.SetPositions(context, q)
    X_WT = plant.CalcRelativeTransform(context, plant.world_frame(), frame)
    assert np.linalg.norm(X_WT.translation() - X_WTd.translation()) < 1e-4
    angle = X_WTd.rotation().multiply(X_WT.rotation().inverse()).ToAngleAxis().angle()
    assert angle < np.radians(0.05)
    np.testing.assert_array_equal(q[7:], ready[7:])  # the fingers: not commanded


def test_the_users_own_ingredient_raises_the_elbow_and_the_hard_rows_hold(recipe_alone):
    """docs/examples/own_ingredient.py: the elbow row (its floor 5 cm above where the
    elbow starts, 7 cm above where the pose task's recipe takes it) holds the elbow at the
    floor within its slack's give (1 mm) once it has risen, the hand still tracked; a
    floor out of the elbow's reach gives way, and the hard rows win: the joints stay
    within their limits, and with b0 raised to where the bound is active, eta0 stays
    above it within 1e-3."""
    example = _example()
    without = recipe_alone
    with_row = example.run(0.64, LAP)
    assert without["elbow_min_m"] < 0.64 - 0.03  # the pose task's recipe leaves it low
    assert with_row["elbow_start_m"] < 0.64 - 0.03
    assert with_row["elbow_min_m"] >= 0.64 - 1e-3  # raised, and held
    assert with_row["position_rms_m"] < 1e-3 and with_row["fallbacks"] == 0
    assert with_row["within_position_limits"]
    b0 = 0.07  # without the row, eta0's lowest is near it: the bound is active
    bounded = ControllerConfig(b0=b0)
    assert example.run(None, LAP, bounded)["eta0_min"] < b0 + 2e-3
    too_high = example.run(1.0, LAP, bounded)
    assert too_high["elbow_min_m"] < 0.9  # out of the elbow's reach: the row gives
    assert too_high["within_position_limits"] and too_high["fallbacks"] == 0
    assert too_high["eta0_min"] >= b0 - 1e-3
