"""The ingredients (systems/ingredients.py), each alone, against its formula written out
(the measures from the SVD reference functions of systems/measures.py, not the compiled
kernels the rows use); each one's settings checked with a message naming the field; the
recipe's rules; the paper's recipe is the section's, fused into one compiled call, and
the same QP piece by piece commands the same to the bit; a row and a cost of one's own."""

import re

import numpy as np
import pytest

from redres.diagrams.config import Config
from redres.systems import measures as m
from redres.systems.collision import CollisionRows, CollisionState
from redres.systems.ingredients import (
    CollisionAvoidance,
    IngredientSetup,
    JointLimits,
    JointVelocityRegulariser,
    OrientationCone,
    Recipe,
    SingularRegionBound,
    TaskTracking,
    TransmissionRatios,
    task_recipe,
)
from redres.systems.lissajous_reference import lissajous_point
from redres.systems.qp_controller import ControllerConfig, TaskQp, status_index
from redres.systems.qp_terms import (
    ConstraintRows,
    FusedTaskRows,
    JointLimitRows,
    LinearCost,
    OrientationRow,
    SingularityRow,
    TaskMeasureCost,
    TrackingRows,
)
from redres.systems.task_state import ContactReference, evaluate_task_state
from redres.systems.tasks import PlateTask, PointTask, PoseTask

DT = 0.005  # [s]


@pytest.fixture(scope="module")
def ticks(pr2):
    """(kin, setup, states): states at random configurations near the start, each with
    a reference 2 mm off the tool and a tangent and normal of their own."""
    config, kin, q0 = pr2
    rng = np.random.default_rng(5)
    states = []
    for _ in range(8):
        q = q0 + rng.uniform(-0.3, 0.3, q0.size)
        r = kin.evaluate(q)
        z = r.R_WT[:, 2] + rng.uniform(-0.2, 0.2, 3)
        z /= np.linalg.norm(z)
        x = np.cross(z, rng.normal(size=3))
        x /= np.linalg.norm(x)
        R_WC = np.column_stack((x, np.cross(z, x), z))
        reference = ContactReference(r.p_WT + rng.uniform(-2e-3, 2e-3, 3), [0.0, 0.01, 0.0], R_WC)
        states.append(evaluate_task_state(kin.chain, q, reference))
    setup = IngredientSetup(kin, DT, PlateTask(), ControllerConfig())
    return kin, setup, states


def _one(ingredient, setup):
    (piece,) = ingredient.build(setup)
    return piece


def test_the_singular_region_bound_is_its_formula(ticks):
    kin, setup, states = ticks
    c = SingularRegionBound.Config(gain=2.0, bound=0.05, slack_weight=3e8)
    piece = _one(SingularRegionBound(c), setup)
    assert type(piece) is SingularityRow and piece.slack_weight == 3e8 and not piece.equality
    for state in states:
        J, H = state.kinematics.J, state.kinematics.H
        A, lower, upper = piece.rows(state, DT)
        np.testing.assert_allclose(A[0], m.manipulability_gradient(J, H), rtol=1e-9, atol=1e-13)
        assert lower[0] == pytest.approx(-2.0 * (m.manipulability(J) - 0.05), abs=1e-13)
        assert upper[0] == np.inf


def test_the_orientation_cone_is_its_formula(ticks):
    kin, setup, states = ticks
    c = OrientationCone.Config(gain=3.0, bound=0.9, slack_weight=2e7)
    piece = _one(OrientationCone(c), setup)
    assert type(piece) is OrientationRow and piece.slack_weight == 2e7
    for state in states:
        z_T, z_C = state.kinematics.R_WT[:, 2], state.reference.z_C
        J_w = state.kinematics.J[3:]
        A, lower, upper = piece.rows(state, DT)
        np.testing.assert_allclose(A[0], np.cross(z_T, z_C) @ J_w, rtol=0, atol=1e-14)
        assert lower[0] == pytest.approx(-3.0 * (z_T @ z_C - 0.9), abs=1e-14)
        assert upper[0] == np.inf


def test_task_tracking_is_the_tasks_rows(ticks):
    kin, setup, states = ticks
    (rows,) = TaskTracking().build(setup)
    assert type(rows) is TrackingRows and rows.gain == setup.controller.k1
    pose = IngredientSetup(kin, DT, PoseTask(), ControllerConfig())
    assert [type(p).__name__ for p in TaskTracking().build(pose)] == [
        "PosePositionRows", "PoseOrientationRows",
    ]  # fmt: skip


def test_the_joint_limits_are_their_formula(ticks):
    kin, setup, states = ticks
    c = JointLimits.Config(position_margin=0.05, velocity_scale=0.5, acceleration_limit=2.0)
    piece = _one(JointLimits(c), setup)
    assert type(piece) is JointLimitRows and piece.slack_weight is None
    vmax = 0.5 * kin.velocity_limits
    low = kin.position_lower_limits + 0.05
    high = kin.position_upper_limits - 0.05
    u1 = np.linspace(-0.01, 0.01, kin.num_joints)
    box = _one(JointLimits(JointLimits.Config(position_margin=0.05, velocity_scale=0.5)), setup)
    for state in states:
        A, lower, upper = box.rows(state, DT)
        np.testing.assert_array_equal(A, np.eye(kin.num_joints))
        q = state.q
        np.testing.assert_allclose(lower, np.clip((low - q) / DT, -vmax, vmax), atol=1e-12)
        np.testing.assert_allclose(upper, np.clip((high - q) / DT, -vmax, vmax), atol=1e-12)
        # the acceleration limit: within a dt of the previous command, inside the box
        piece.set_previous_commands(u1, u1)
        _, lower_a, upper_a = piece.rows(state, DT)
        assert np.all(lower_a >= np.maximum(lower, u1 - 2.0 * DT) - 1e-12)
        assert np.all(upper_a <= np.minimum(upper, u1 + 2.0 * DT) + 1e-12)
        assert np.all(lower_a <= upper_a)


def test_collision_avoidance_is_its_formula(ticks):
    kin, setup, states = ticks
    n = kin.num_joints
    c = CollisionAvoidance.Config(gain=2.0, safety_distance=0.03, slack_weight=5e8, max_rows=3)
    assert CollisionAvoidance(c).build(setup) == []  # no collision evaluator: no rows
    with_pairs = IngredientSetup(kin, DT, PlateTask(), ControllerConfig(), collision=True)
    piece = _one(CollisionAvoidance(c), with_pairs)
    assert type(piece) is CollisionRows and piece.size == 3 and piece.slack_weight == 5e8
    state = states[0]
    gradient = np.arange(2 * n, dtype=float).reshape(2, n)
    state.collision = CollisionState(
        np.array([0.05, 0.08]), gradient, np.array([0.01, -0.02]), [("a", "b")] * 2,
        ["self"] * 2, np.zeros((2, 3)), np.zeros((2, 3)),
    )  # fmt: skip
    try:
        A, lower, upper = piece.rows(state, DT)
    finally:
        state.collision = None
    np.testing.assert_array_equal(A[:2], gradient)
    np.testing.assert_allclose(lower[:2], -2.0 * (np.array([0.05, 0.08]) - 0.03) - [0.01, -0.02])
    np.testing.assert_array_equal(A[2], np.zeros(n))
    assert lower[2] == -np.inf and np.all(upper == np.inf)


@pytest.mark.parametrize("formulation", ["velocity", "force"])
@pytest.mark.parametrize("w_beta", [None, 50.0])
def test_the_transmission_ratios_are_their_formula(ticks, formulation, w_beta):
    """velocity: c = -(w_alpha grad alpha_x + w_beta grad beta_z), maximised; force:
    c = +(w_alpha grad gamma_x + w_beta grad gamma_z), minimised; w_beta fixed, or
    computed (1 - cos(phi)) w_alpha."""
    kin, setup, states = ticks
    c = TransmissionRatios.Config(w_alpha=120.0, w_beta=w_beta, formulation=formulation)
    piece = _one(TransmissionRatios(c), setup)
    assert type(piece) is TaskMeasureCost
    for state in states:
        J, H = state.kinematics.J, state.kinematics.H
        x_C, z_C = state.reference.x_C, state.reference.z_C
        cos_phi = m.principal_angle_cosine(J[:3], J[3:])
        wb = (1.0 - cos_phi) * 120.0 if w_beta is None else w_beta
        if formulation == "velocity":
            a = m.velocity_transmission_ratio_gradient(J[:3], H[:, :3], x_C)
            b = m.velocity_transmission_ratio_gradient(J[3:], H[:, 3:], z_C)
            expected = -(120.0 * a + wb * b)
        else:
            a = m.force_transmission_ratio_gradient(J[:3], H[:, :3], x_C)
            b = m.force_transmission_ratio_gradient(J[3:], H[:, 3:], z_C)
            expected = 120.0 * a + wb * b
        np.testing.assert_allclose(piece.linear_term(state), expected, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("weight", [250.0, [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0]])
def test_the_regulariser_is_the_hessian_on_qdot(pr2, weight):
    """qdot^T Q qdot: the program's Hessian on qdot is diag(2 Q) (Drake's 1/2 x^T H x)."""
    config, kin, q0 = pr2
    recipe = Recipe(
        [i for i in config.controller.recipe().ingredients
         if not isinstance(i, JointVelocityRegulariser)]
    ).add(JointVelocityRegulariser(JointVelocityRegulariser.Config(weight)))  # fmt: skip
    qp = TaskQp(kin, config.controller, recipe=recipe)
    n = kin.num_joints
    H = qp.program._H
    np.testing.assert_array_equal(np.diag(H)[:n], 2.0 * np.broadcast_to(weight, (n,)))


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: SingularRegionBound(SingularRegionBound.Config(gain=-1.0)),
         "SingularRegionBound.Config.gain = -1.0: must be >= 0"),
        (lambda: SingularRegionBound(SingularRegionBound.Config(slack_weight=0.0)),
         "SingularRegionBound.Config.slack_weight = 0.0: must be > 0"),
        (lambda: OrientationCone(OrientationCone.Config(bound=1.5)),
         "OrientationCone.Config.bound = 1.5: must be in (0, 1] (the cosine of the cone)"),
        (lambda: JointLimits(JointLimits.Config(position_margin=-0.1)),
         "JointLimits.Config.position_margin = -0.1: must be >= 0"),
        (lambda: JointLimits(JointLimits.Config(velocity_scale=2.0)),
         "JointLimits.Config.velocity_scale = 2.0: must be in (0, 1]"),
        (lambda: JointLimits(JointLimits.Config(jerk_limit=[1.0, -3.0])),
         "JointLimits.Config.jerk_limit[1] = -3.0: must be > 0 (or .inf: no limit)"),
        (lambda: CollisionAvoidance(CollisionAvoidance.Config(max_rows=0)),
         "CollisionAvoidance.Config.max_rows = 0: must be an integer >= 1"),
        (lambda: TransmissionRatios(TransmissionRatios.Config(formulation="speed")),
         "TransmissionRatios.Config.formulation = 'speed': must be one of 'velocity', 'force'"),
        (lambda: JointVelocityRegulariser(JointVelocityRegulariser.Config(weight=[1.0, 0.0])),
         "JointVelocityRegulariser.Config.weight[1] = 0.0: must be > 0"),
    ],
)  # fmt: skip
def test_a_setting_out_of_range_is_named(make, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        make()


def test_the_recipes_rules(ticks):
    kin, setup, states = ticks
    limits = JointLimits()
    # the task's rows where TaskTracking stands, first without it; collision rows last
    with_pairs = IngredientSetup(kin, DT, PlateTask(), ControllerConfig(), collision=True)
    built = Recipe([CollisionAvoidance(), limits, SingularRegionBound()]).build(with_pairs)
    assert [type(p) for p in built.rows] == [
        TrackingRows, JointLimitRows, SingularityRow, CollisionRows,
    ]  # fmt: skip
    assert built.collision is built.rows[-1] and built.limits is built.rows[1]
    built = Recipe([SingularRegionBound(), limits, TaskTracking()]).build(setup)
    assert [type(p) for p in built.rows] == [SingularityRow, JointLimitRows, TrackingRows]
    assert built.joint_velocity_weight == 0.0 and built.costs == []
    with pytest.raises(ValueError, match="exactly one JointLimits"):
        Recipe([SingularRegionBound()]).build(setup)
    with pytest.raises(ValueError, match="exactly one JointLimits"):
        Recipe([limits, limits]).build(setup)
    with pytest.raises(TypeError, match="is not an ingredient"):
        Recipe([SingularRegionBound.Config()])


@pytest.mark.parametrize("method", [0, 1, 2])
def test_the_papers_recipe_is_the_sections(pr2, method):
    """Each ingredient of ControllerConfig.recipe() carries the section's numbers; the
    built stack is the paper's, in its order, and one compiled block writes it."""
    config, kin, q0 = pr2
    c = ControllerConfig(method=method, k0=2.0, b0=0.04, w0=2e8, k2=3.0, b2=0.8, w2=3e7,
                         position_limit_margin=0.03, velocity_limit_scale=0.9,
                         joint_velocity_weight=500.0, w_alpha=150.0, w_beta=70.0)  # fmt: skip
    recipe = c.recipe()
    kinds = [type(i) for i in recipe.ingredients]
    expected = [SingularRegionBound, TaskTracking, OrientationCone, JointLimits,
                CollisionAvoidance]  # fmt: skip
    expected += [TransmissionRatios] if method else []
    assert kinds == expected + [JointVelocityRegulariser]
    by = {type(i): i.config for i in recipe.ingredients}
    assert (by[SingularRegionBound].gain, by[SingularRegionBound].bound,
            by[SingularRegionBound].slack_weight) == (2.0, 0.04, 2e8)  # fmt: skip
    assert (by[OrientationCone].gain, by[OrientationCone].bound) == (3.0, 0.8)
    assert by[JointLimits].position_margin == 0.03 and by[JointLimits].velocity_scale == 0.9
    assert by[JointVelocityRegulariser].weight == 500.0
    if method:
        assert by[TransmissionRatios].w_beta == (70.0 if method == 1 else None)
    qp = TaskQp(kin, c)
    assert isinstance(qp.program._block, FusedTaskRows)
    assert [type(p) for p in qp.program.pieces] == [
        SingularityRow, TrackingRows, OrientationRow, JointLimitRows,
    ]  # fmt: skip


class _Unfused(SingularityRow):
    """The paper's singular-region row under another type: the stack is not fused."""


def _closed_loop(kin, qp, q0, ticks: int = 60):
    config = Config()
    q, commands = q0.copy(), []
    for k in range(ticks):
        reference = lissajous_point(k * DT, config.lissajous, config.X_WP)
        qdot, _ = qp.solve(evaluate_task_state(kin.chain, q, reference))
        commands.append(qdot)
        q = q + DT * qdot
    return np.array(commands)


def test_piece_by_piece_the_papers_qp_commands_the_same_to_the_bit(pr2):
    """The generic path (each piece's own fill) and the fused one write the same rows:
    the same commands, to the bit, over a closed loop."""
    config, kin, q0 = pr2
    c = config.controller
    fused = TaskQp(kin, c)
    b = c.recipe().ingredients[0].config
    ingredients = list(c.recipe().ingredients)
    ingredients[0] = _Unfused(b.gain, b.bound, b.slack_weight)
    apart = TaskQp(kin, c, recipe=Recipe(ingredients))
    assert apart.program._block is None
    np.testing.assert_array_equal(_closed_loop(kin, apart, q0), _closed_loop(kin, fused, q0))


class _HoldJointZero(ConstraintRows):
    """A hard row of one's own: ``qdot_0 = 0``, through ``rows``."""

    size = 1
    equality = True

    def rows(self, state, dt):
        A = np.zeros((1, state.q.size))
        A[0, 0] = 1.0
        return A, np.zeros(1), np.zeros(1)


class _PushJointOne(LinearCost):
    """A cost of one's own: ``-qdot_1`` (joint 1 pushed positive)."""

    def linear_term(self, state):
        c = np.zeros(state.q.size)
        c[1] = -50.0
        return c


def test_a_row_and_a_cost_of_ones_own(pr2):
    config, kin, q0 = pr2
    c = ControllerConfig(method=0)
    state = evaluate_task_state(kin.chain, q0, lissajous_point(0.0, Config().lissajous,
                                                               Config().X_WP))  # fmt: skip
    plain, _ = TaskQp(kin, c).solve(state)
    held, status = TaskQp(kin, c, recipe=c.recipe().add(_HoldJointZero())).solve(state)
    assert abs(held[0]) < 1e-6 < abs(plain[0])
    assert status[status_index("fallback")] == 0.0
    pushed, _ = TaskQp(kin, c, recipe=c.recipe().add(_PushJointOne())).solve(state)
    assert pushed[1] > plain[1] + 1e-4


def _configs(recipe: Recipe) -> list:
    return [(type(i), i.config) for i in recipe.ingredients]


def test_the_plate_tasks_recipe_is_the_papers():
    """task_recipe on the plate task: the section's recipe as it is (the paper's runs
    give the same commands); every ingredient's settings equal."""
    c = ControllerConfig(w0=3e8)
    assert PlateTask().singular_region_slack_weight is None
    assert _configs(task_recipe(c, PlateTask())) == _configs(c.recipe())


@pytest.mark.parametrize("task", [PoseTask(), PointTask()], ids=["pose", "point"])
def test_the_pose_and_point_tasks_recipes_raise_the_bound_and_keep_the_order(task):
    """The pose and point tasks' recipes: the paper's, the singular-region bound's slack
    weight the task's own (its default far above the section's w0), the collision rows'
    raised by the same factor (they stay above the bound), every other setting the
    section's; with the task's weight None, the section's w0."""
    c = ControllerConfig()
    weight = task.config.singular_region_slack_weight
    assert weight > 10 * c.w0
    paper, ours = _configs(c.recipe()), _configs(task_recipe(c, task))
    assert [kind for kind, _ in ours] == [kind for kind, _ in paper]
    for (kind, mine), (_, theirs) in zip(ours, paper, strict=True):
        if kind is SingularRegionBound:
            assert (mine.gain, mine.bound, mine.slack_weight) == (theirs.gain, theirs.bound, weight)
        elif kind is CollisionAvoidance:
            assert mine.slack_weight == pytest.approx(theirs.slack_weight * weight / c.w0)
            assert mine.slack_weight > weight  # above the bound, as in the paper's
            assert (mine.gain, mine.safety_distance) == (theirs.gain, theirs.safety_distance)
        else:
            assert mine == theirs
    task.config.singular_region_slack_weight = None
    assert _configs(task_recipe(c, task)) == paper


def test_a_controller_on_a_pose_task_given_no_recipe_has_the_pose_tasks_bound(pr2):
    """TaskQp with no recipe builds the task's: the singular-region row's weight is the
    pose task's (the plate task's, the section's w0)."""
    config, kin, q0 = pr2
    c = config.controller
    (row,) = [p for p in TaskQp(kin, c, task=PoseTask()).program.pieces
              if isinstance(p, SingularityRow)]  # fmt: skip
    assert row.slack_weight == PoseTask.Config().singular_region_slack_weight
    assert TaskQp(kin, c).program.pieces[0].slack_weight == c.w0
