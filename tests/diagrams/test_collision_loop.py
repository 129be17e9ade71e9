"""Collision avoidance in the closed loop, beyond tests/systems/test_collision.py: the arm's own
links kept apart while a moving plate folds the elbow, the obstacles far away costing
nothing, and Drake's CollisionConstraint for ``controller.method: diffik_system``."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from redres.diagrams.config import Config
from redres.diagrams.run import simulate
from redres.diagrams.scenario import resolve_scenario

UPPER_ARM, FOREARM = "l_upper_arm_roll_link", "l_forearm_roll_link"


def _folding_config(enabled: bool) -> Config:
    """The default task with the plate moving 0.35 m towards the shoulder (x_W) at 0.5
    rad/s: in 3.2 s the elbow folds from -0.87 to -1.46 rad (rows off) and the upper arm
    and forearm close in from 30 mm to 6 mm. Self-collision with ``adjacent_links: 1``
    (so that the upper arm and forearm, two joints apart, are checked); the forearm's
    pairs with the wrist and the palm, 8 to 12 mm apart whatever the elbow does, are
    excluded, so that the pair the fold drives is the closest."""
    config = Config()
    config.plate.motion.xyz = [-0.35, 0.0, 0.0]
    config.plate.motion.omega = 0.5
    config.controller.feedforward = True
    c = config.controller.collision
    c.enabled = enabled
    c.self_collision = True
    c.adjacent_links = 1
    c.excluded_pairs = [[FOREARM, "l_wrist_roll_link"], [FOREARM, "l_gripper_palm_link"]]
    c.influence_distance = 0.05
    c.safety_distance = 0.015
    c.gain = 2.0
    config.simulation.duration = 3.2
    config.simulation.settle_time = 1.0
    return config


@pytest.mark.slow
def test_closed_loop_the_self_rows_keep_the_folding_forearm_off_the_upper_arm():
    """Rows off, the fold brings the forearm within 10 mm of the upper arm (below the
    15 mm safety distance); rows on, the pair stays above the safety distance (to 1 mm)
    while the tool traces the curve on the moving plate (rms below 0.1 mm), eta0 and the
    cone kept, no fallback."""
    runs = {
        enabled: simulate(resolve_scenario(_folding_config(enabled))).summary
        for enabled in (False, True)
    }
    off, on = runs[False].collision, runs[True].collision
    safety = _folding_config(True).controller.collision.safety_distance
    assert off["min_pair"] == [UPPER_ARM, FOREARM]
    assert off["min_distance_m"] < safety - 0.005
    assert off["below_safety_ticks"] > 100
    assert on["min_pair"] == [UPPER_ARM, FOREARM]
    assert on["min_distance_m"] > safety - 1e-3
    assert on["below_safety_ticks"] < 10 and on["active_rows_max"] >= 1
    s = runs[True]
    assert s.tracking_error_after_settle_m.rms < 1e-4
    assert s.solver.fallback_ticks == 0
    config = _folding_config(True)
    assert s.eta0.min > config.controller.b0 and s.eta2.min > config.controller.b2


def _commands(config: Config):
    run = simulate(resolve_scenario(config))
    return run.logs.signals["commanded_velocity"], run


@pytest.mark.slow
def test_obstacles_never_near_command_what_no_obstacle_commands_bit_for_bit():
    """With no pair within the influence distance the QP is solved without its collision
    block (TaskQp's clear program, from the head of the one guess): a ball at rest 3 m
    away and one moving far away (the evaluator never near: outputs computed once) and
    one within the arm's reach but never within the influence distance (SceneGraph
    asked every tick) command exactly what the run without obstacles commands; the evaluator
    reports no pair."""
    from redres.diagrams.builders import BuildTracingDiagram
    from redres.systems.obstacles import ObstacleParameters
    from redres.systems.plate_motion import PlateMotionParameters

    base = Config()
    base.controller.feedforward = True
    base.simulation.duration = 1.0
    reference, _ = _commands(base)
    moving = PlateMotionParameters([0.0, 0.3, 0.0], [0.0, 0.0, 0.0], 2.0)
    cases = {
        "at rest far": ObstacleParameters("far", "sphere", [0.05], [3.0, 3.0, 3.0]),
        "moving far": ObstacleParameters("far", "sphere", [0.05], [3.0, 3.0, 3.0], motion=moving),
        "within reach": ObstacleParameters("behind", "box", [0.1, 0.1, 0.1], [-0.4, 0.0, 1.2]),
    }
    for what, obstacle in cases.items():
        config = copy.deepcopy(base)
        config.obstacles = [obstacle]
        evaluator = BuildTracingDiagram(resolve_scenario(config)).collision_evaluator
        assert evaluator.never_near == (what != "within reach"), what
        p_WA, reach = evaluator.pairs.reach
        assert (np.linalg.norm(obstacle.xyz - p_WA) < reach) == (what == "within reach")
        commands, run = _commands(config)
        np.testing.assert_array_equal(commands, reference, err_msg=what)
        assert run.summary.collision["min_distance_m"] is None, what
    # A ball within the influence distance changes the commands (the rows are there).
    config = copy.deepcopy(base)
    config.obstacles = _near_ball(base)
    commands, run = _commands(config)
    assert run.summary.collision["active_rows_max"] >= 1
    assert not np.array_equal(commands, reference)


def _near_ball(config: Config):
    from redres.experiments.bench.collision import _near_balls

    return _near_balls(config, 1)


@pytest.mark.slow
def test_diffik_system_with_drakes_collision_constraint_keeps_the_demo_ball_away():
    """``controller.method: diffik_system`` on the demo (3 s): the rows on give Drake's
    system a CollisionConstraint on the same shapes (the ball on joints of its own in
    the peer's plant, posed each tick); off, the ball overlaps the elbow. Drake's
    constraint has no term for the obstacle's own motion: the distance dips below the
    safety distance by what the ball moves in a tick (under 2 mm). Its tracking is a
    cost weighted ``cartesian_qp_weight`` against the posture's: with Drake's advised 100
    the tool leaves the curve while the elbow dodges; at 1e4 it stays within 1 mm."""
    from redres.diagrams.config import load_config
    from redres.models import model_path

    def demo(enabled: bool, weight: float = 100.0):
        config = load_config(model_path("obstacle_demo.yaml"))
        config.simulation.duration = 3.0
        config.controller.method = "diffik_system"
        config.controller.collision.enabled = enabled
        config.controller.diffik_system.cartesian_qp_weight = weight
        return config, simulate(resolve_scenario(config)).summary

    _, off = demo(False)
    config, on = demo(True)
    safety = config.controller.collision.safety_distance
    assert off.collision["min_distance_m"] < -0.02
    assert on.collision["min_distance_m"] > safety - 2e-3
    assert on.collision["min_pair"] == ["l_elbow_flex_link", "ball"]
    assert on.solver.fallback_ticks == 0 and off.solver.fallback_ticks == 0
    assert on.tracking_error_after_settle_m.max > 0.01  # the tool gives way (weight 100)
    _, heavy = demo(True, 1e4)
    assert heavy.collision["min_distance_m"] > safety - 2e-3
    assert heavy.tracking_error_after_settle_m.max < 1e-3
    assert heavy.eta0.min > config.controller.b0 and heavy.eta2.min > config.controller.b2


@pytest.mark.slow
def test_pink_with_its_self_collision_barrier_keeps_the_demo_ball_away():
    """``controller.method: pink`` on the demo (3 s): the rows on give pink a
    SelfCollisionBarrier on the arm-ball pairs (Pinocchio's collision model of the same
    description, the ball on the universe, posed each tick). At our gains (1/dt, no safe
    displacement cost) it keeps the ball at the safety distance (to 2 mm) with the tool on
    the curve (within 0.1 mm); at pink's defaults (gain 1, safe displacement gain 1) the
    ball runs into the elbow; off, the ball overlaps it."""
    from redres.diagrams.config import load_config
    from redres.models import model_path

    def demo(enabled: bool, gain: float | None = None, safe: float | None = None):
        config = load_config(model_path("obstacle_demo.yaml"))
        config.simulation.duration = 3.0
        config.controller.method = "pink"
        config.controller.collision.enabled = enabled
        if gain is not None:
            config.controller.pink.barrier_gain = gain
            config.controller.pink.barrier_safe_displacement_gain = safe
        return config, simulate(resolve_scenario(config)).summary

    _, off = demo(False)
    config, on = demo(True)
    _, defaults = demo(True, 1.0, 1.0)
    safety = config.controller.collision.safety_distance
    assert off.collision["min_distance_m"] < -0.02
    assert on.collision["min_distance_m"] > safety - 2e-3
    assert on.collision["min_pair"] == ["l_elbow_flex_link", "ball"]
    assert on.solver.fallback_ticks == 0
    assert on.tracking_error_after_settle_m.max < 1e-4
    assert on.eta0.min > config.controller.b0 and on.eta2.min > config.controller.b2
    assert defaults.collision["min_distance_m"] < 0.0


def test_the_peers_see_the_obstacles_where_the_diagram_does():
    """The obstacles in the peers' own models: in diffik_system's plant a moving box on
    its six joints is at the pose written (random poses, 1e-12), and Drake's checker's
    robot clearance, pink's collision distances and the diagram's evaluator agree on the
    closest arm-ball distance at random postures near the start (to 1e-6 m: the same
    shapes in three libraries' hands)."""
    from pydrake.math import RigidTransform, RollPitchYaw

    from redres.diagrams.builders import BuildTracingDiagram
    from redres.diagrams.config import load_config
    from redres.models import model_path
    from redres.systems.obstacles import ObstacleParameters
    from redres.systems.plate_motion import PlateMotionParameters

    rng = np.random.default_rng(11)
    config = load_config(model_path("obstacle_demo.yaml"))
    box = ObstacleParameters(
        "box",
        "box",
        [0.1, 0.05, 0.02],
        [1.5, 0.0, 0.5],
        motion=PlateMotionParameters([0.1, 0.0, 0.0], [0.3, 0.2, 0.1], 1.0),
    )
    config.obstacles = [*config.obstacles, box]
    for method in ("diffik_system", "pink"):
        config.controller.method = method
        built = BuildTracingDiagram(resolve_scenario(config))
        diagram = built.diagram
        tick = built.controller.controller.tick
        evaluator = built.collision_evaluator
        context = diagram.CreateDefaultContext()
        arm = diagram.GetSubsystemByName("kinematic_arm")
        X_WO = [o.X_WO0 for o in config.obstacles]
        if method == "diffik_system":
            plant = tick.system.plant()
            plant_context = plant.CreateDefaultContext()
            body = plant.GetBodyByName("obstacle_box")
            for _ in range(5):
                X = RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
                tick.set_obstacle_poses([X_WO[0], X])
                plant.SetPositions(plant_context, tick._q_full)
                np.testing.assert_allclose(
                    plant.EvalBodyPoseInWorld(plant_context, body).GetAsMatrix4(),
                    X.GetAsMatrix4(),
                    atol=1e-12,
                )
            tick.set_obstacle_poses(X_WO)
        checked = 0
        for _ in range(4):
            q = built.scenario.q0 + rng.uniform(-0.15, 0.15, 7)
            arm.set_integral_value(arm.GetMyMutableContextFromRoot(context), q)
            state = evaluator.GetOutputPort("collision_state").Eval(
                evaluator.GetMyContextFromRoot(context)
            )
            ball = [d for d, g in zip(state.distance, state.groups, strict=True) if g == "ball"]
            if not ball:
                continue
            if method == "diffik_system":
                q_full = tick._q_full.copy()
                q_full[tick._index] = q
                clearance = tick.system.collision_checker().CalcRobotClearance(q_full, 0.1)
                theirs = float(np.min(clearance.distances()))
            else:
                tick.configuration.update(tick.arm.to_pinocchio(q))
                results = tick.configuration.collision_data.distanceResults
                theirs = min(r.min_distance for r in results)
            assert theirs == pytest.approx(min(ball), abs=1e-6), method
            checked += 1
        assert checked >= 3, method
