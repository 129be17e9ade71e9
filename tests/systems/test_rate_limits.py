"""Joint acceleration and jerk limits: the bounds on the command from the
previous commands, what gives where bounds exclude each other, the QP kept feasible, the
peers, the configuration keys and summary.json's ``command_limits``.

The oracles: the window's intervals written out by hand (``_oracle_window``), the braking
speed's closed form against a tick-by-tick braking, the summary's ratios on commands
written by hand, and Drake's own DoDifferentialInverseKinematics call."""

import copy
import math
from types import SimpleNamespace

import numpy as np
import pytest
from controller_checks import CONFIG, Q0, R_WC, qp_params, task_state
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram

from redres.diagrams.config import ConfigError, dump_config, parse_config
from redres.diagrams.reference import resolve_reference
from redres.diagrams.summary import SummaryAccumulator
from redres.diagrams.tracing import MakeTracingDiagram, resolve_scenario, simulate
from redres.systems import _fast_kernels
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_evaluator import MEASURE_NAMES
from redres.systems.qp_controller import STATUS_NAMES, TaskQp, TaskQpController, status_index
from redres.systems.qp_terms import JointLimitRows

_S = {name: status_index(name) for name in STATUS_NAMES}
H = CONFIG.control_period  # [s] 5 ms
#: What OSQP's tolerance leaves (OsqpSettings' eps_rel, 1e-4): the commands are clamped to
#: the bounds, so the ratios meet 1 to rounding; the suite's bound is 1 + this.
TOLERANCE = CONFIG.controller.solver.eps_rel


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics.from_file(CONFIG.model_path, CONFIG.arm.end_effector_frame, CONFIG.X_ET)


# ------------------------------------------------------------------ the window
def _oracle_window(vmax, a_step, j_step, u1, u2):
    """The rate window of one joint, written from the rules: [-vmax, vmax] and
    [u1 - a h, u1 + a h] intersected (the velocity box's nearest point if they are
    apart); then the jerk window [2 u1 - u2 -+ j h^2] if it meets it, else the point of
    the acceleration window nearest it."""
    lo, hi = max(-vmax, u1 - a_step), min(vmax, u1 + a_step)
    if lo > hi:
        lo = hi = vmax if u1 > vmax else -vmax
    jlo, jhi = 2 * u1 - u2 - j_step, 2 * u1 - u2 + j_step
    if jhi < lo:
        return lo, lo
    if jlo > hi:
        return hi, hi
    return max(lo, jlo), min(hi, jhi)


def _window(vmax, a_step, j_step, u1, u2):
    lb, ub = np.empty(1), np.empty(1)
    _fast_kernels.command_window(
        np.array([vmax]), np.array([a_step]), np.array([j_step]), np.array([u1]),
        np.array([u2]), lb, ub,
    )  # fmt: skip
    return lb[0], ub[0]


def test_the_window_is_the_rules_intervals_on_random_commands():
    rng = np.random.default_rng(33)
    for _ in range(2000):
        vmax = rng.uniform(0.1, 2.0)
        a_step, j_step = rng.uniform(0.001, 0.5, size=2)
        u1, u2 = rng.uniform(-1.5 * vmax, 1.5 * vmax, size=2)
        assert _window(vmax, a_step, j_step, u1, u2) == pytest.approx(
            _oracle_window(vmax, a_step, j_step, u1, u2), abs=1e-15
        )


def test_where_the_jerk_window_excludes_the_acceleration_window_acceleration_wins():
    """The previous step was 1 rad/s in one tick (no limit then): holding the jerk would
    ask for -1 rad/s more; the acceleration window [-a h, a h] about u1 = 0 wins, at its
    point nearest the jerk window (the least jerk it allows)."""
    a_step, j_step = 0.01, 0.001
    assert _window(2.0, a_step, j_step, 0.0, 1.0) == (-a_step, -a_step)
    assert _window(2.0, a_step, j_step, 0.0, -1.0) == (a_step, a_step)


def test_the_velocity_limit_always_holds():
    """A previous command beyond the velocity limit (by more than a step): the command is
    at the limit, not inside the acceleration window."""
    assert _window(1.0, 0.01, math.inf, 1.5, 1.5) == (1.0, 1.0)
    assert _window(1.0, 0.01, math.inf, -1.5, -1.5) == (-1.0, -1.0)


def test_no_limit_is_the_velocity_box():
    assert _window(1.0, math.inf, math.inf, 0.3, -0.2) == (-1.0, 1.0)


# ------------------------------------------------ the position bound: braking speed
def _bounds(q, u1, u2, lower=-1.0, upper=1.0, vmax=2.0, accel=10.0, jerk=math.inf, dt=H):
    rows = JointLimitRows([lower], [upper], [vmax], 0.0, accel, jerk)
    rows.set_previous_commands(np.array([u1]), np.array([u2]))
    lb, ub = np.empty(1), np.empty(1)
    rows.fill_bounds(SimpleNamespace(q=np.array([q])), dt, lb, ub)
    return lb[0], ub[0]


@pytest.mark.parametrize("distance", [0.0, 1e-6, 1e-3, 0.05, 0.4])
def test_the_braking_speed_stops_before_the_limit_and_is_the_largest_that_does(distance):
    """From the braking speed u, braking at a each tick (u - a h, u - 2 a h, ... > 0) the
    joint covers at most ``distance``; the bound is the root of dt u + u^2 / (2 a) = d
    (a larger u overshoots the continuous stop)."""
    a = 10.0
    speed = _fast_kernels._braking_speed(distance, a, H)
    assert H * speed + speed**2 / (2 * a) == pytest.approx(distance, rel=1e-12, abs=1e-18)
    covered, v = 0.0, speed
    while v > 0:
        covered += H * v
        v -= a * H
    assert covered <= distance * (1 + 1e-12) + 1e-18
    # The joint's upper bound is it (the window about u1 = u2 = speed contains it) ...
    assert _bounds(1.0 - distance, speed, speed, vmax=100.0, accel=a)[1] == pytest.approx(
        speed, rel=1e-9, abs=1e-15
    )  # (1 - (1 - d) is d to rounding)
    # ... and without an acceleration limit, the plain one-tick bound d / dt.
    plain = _bounds(1.0 - distance, distance / H, distance / H, vmax=100.0, accel=math.inf)
    assert plain[1] == pytest.approx(distance / H, rel=1e-9, abs=1e-15)


def test_a_joint_driven_at_its_bound_stops_at_the_limit_within_the_acceleration():
    """The command the largest the bounds allow, tick after tick, integrated exactly: the
    joint speeds up at a, brakes at a, and stops at the limit without passing it (the
    position bound and the acceleration window never exclude each other)."""
    a, q, u1, u2 = 10.0, 0.0, 0.0, 0.0
    upper = 0.3
    for _ in range(400):
        lo, hi = _bounds(q, u1, u2, upper=upper, accel=a)
        assert lo <= hi
        u = hi
        assert abs(u - u1) <= a * H * (1 + 1e-12)
        q, u2, u1 = q + H * u, u1, u
        assert q <= upper + 1e-12
    assert q == pytest.approx(upper, abs=1e-9) and abs(u1) < 1e-9


def test_where_the_position_bound_leaves_the_window_the_position_bound_gives():
    """Moving at 1 rad/s toward the limit 1 mm away (faster than the braking speed): the
    command is the hardest braking the acceleration allows, u1 - a h, not the position
    bound's near-zero speed; the velocity and acceleration limits hold."""
    a = 10.0
    assert _bounds(0.999, 1.0, 1.0, accel=a) == (1.0 - a * H, 1.0 - a * H)
    assert _bounds(-0.999, -1.0, -1.0, accel=a) == (-1.0 + a * H, -1.0 + a * H)


def test_where_the_margins_cross_the_joint_stands_between_them_within_the_window():
    """Limits that leave no room (lower above upper): the midpoint's speed, clamped into
    the rate window."""
    lo, hi = _bounds(0.0, 0.0, 0.0, lower=0.01, upper=-0.01, accel=10.0)
    assert lo == hi == 0.0
    lo, hi = _bounds(0.0, 0.5, 0.5, lower=0.01, upper=-0.01, accel=10.0)
    assert lo == hi == 0.5 - 10.0 * H


# ----------------------------------------------------------------- the QP, feasible
def _limits(a=0.5, j=20.0):
    return {"joint_acceleration_limit": a, "joint_jerk_limit": j}


def _check_within(qdot, u1, u2, a, j, vmax):
    assert np.all(np.abs(qdot) <= vmax * (1 + 1e-12))
    assert np.all(np.abs(qdot - u1) <= a * H * (1 + 1e-12))
    assert np.all(np.abs(qdot - 2 * u1 + u2) <= j * H * H * (1 + 1e-12))


@pytest.mark.parametrize("method", [0, 1, 2])
def test_from_rest_far_off_the_curve_the_tracking_slack_gives(kin, method):
    """At rest, the tool 2 cm off the curve (the tracking row asks 0.1 m/s): the QP solves
    (no fallback), the command is within the window, and the tracking slack takes what
    the limits forbid."""
    a, j = 0.5, 20.0
    qp = TaskQp(kin, qp_params(method=method, **_limits(a, j)))
    r = kin.evaluate(Q0)
    state = task_state(kin, Q0, r.p_WT + np.array([0.02, 0.0, 0.0]))
    zero = np.zeros(7)
    qdot, status, _ = qp.step(state, 0.0, qp.initial_guess(), (zero, zero))
    assert status[_S["solver_success"]] == 1 and status[_S["fallback"]] == 0
    _check_within(qdot, zero, zero, a, j, kin.velocity_limits)
    asked = CONFIG.controller.k1 * 0.02
    assert status[_S["nu1_norm"]] > 0.5 * asked  # the slack, not the limits, gives
    assert status[_S["joint_limits_active"]] > 0


def test_from_rest_the_singular_region_slack_gives(kin):
    """b0 above eta0 (the row asks eta0 to rise at k0 (b0 - eta0)) from rest: solved, the
    command within the window, the row's slack nu0 takes the rest."""
    a, j = 0.05, 2.0
    r = kin.evaluate(Q0)
    eta0 = np.sqrt(np.linalg.det(r.J @ r.J.T))
    qp = TaskQp(kin, qp_params(method=0, b0=eta0 + 0.05, k0=5.0, **_limits(a, j)))
    zero = np.zeros(7)
    qdot, status, _ = qp.step(task_state(kin, Q0, r.p_WT), 0.0, qp.initial_guess(), (zero, zero))
    assert status[_S["solver_success"]] == 1 and status[_S["fallback"]] == 0
    _check_within(qdot, zero, zero, a, j, kin.velocity_limits)
    assert status[_S["nu0"]] > 0.1 * 5.0 * 0.05


def test_the_fallback_brakes_within_the_limits(kin):
    """A state that is not usable, the arm moving: the fallback command is the one nearest
    zero the limits allow (u1 - a h toward zero), not a jump to zero."""
    import dataclasses as dc

    a = 0.5
    qp = TaskQp(kin, qp_params(method=2, **_limits(a, None)))
    r = kin.evaluate(Q0)
    bad = dc.replace(task_state(kin, Q0, r.p_WT), valid=False)
    u1 = np.array([0.01, -0.01, 0.001, 0.0, 0.02, -0.02, 0.0])
    qdot, status, _ = qp.step(bad, 0.0, qp.initial_guess(), (u1, u1))
    assert status[_S["fallback"]] == 1
    np.testing.assert_allclose(qdot, np.sign(u1) * np.maximum(np.abs(u1) - a * H, 0.0))
    plain = TaskQp(kin, qp_params(method=2))
    np.testing.assert_array_equal(plain.step(bad, 0.0, plain.initial_guess())[0], np.zeros(7))


def _run_diagram(config, seconds):
    """The tracing diagram simulated ``seconds``; (diagram, simulator, controller)."""
    scenario = resolve_scenario(config)
    diagram = MakeTracingDiagram(scenario)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(seconds)
    return diagram, simulator, _find(diagram, TaskQpController)


def _find(system, kind):
    """The system of type ``kind`` in ``system``'s tree (at any depth)."""
    if isinstance(system, kind):
        return system
    for child in system.GetSystems() if isinstance(system, Diagram) else ():
        found = _find(child, kind)
        if found is not None:
            return found
    return None


@pytest.mark.slow
@pytest.mark.parametrize("method", [0, 2])
def test_a_standstill_in_the_middle_of_the_curve_stays_feasible(method):
    """20 s along the curve, the controller's previous commands set to zero (the arm
    stopped there, the reference moving on): every tick of the next second solves, none
    falls back, each command within the window of the two before it."""
    a, j = 0.05, 2.0
    c = copy.deepcopy(CONFIG)
    c.controller.method = method
    c.controller.joint_acceleration_limit = a
    c.controller.joint_jerk_limit = j
    diagram, simulator, controller = _run_diagram(c, 20.0)
    root = simulator.get_mutable_context()
    context = controller.GetMyMutableContextFromRoot(root)
    command = controller.GetOutputPort("commanded_velocity")
    held = context.get_mutable_discrete_state()
    assert np.max(np.abs(held.get_value(0))) > 1e-4  # moving before the stop
    held.get_mutable_vector(0).SetZero()  # u1
    held.get_mutable_vector(3).SetZero()  # u2 (after command, status, guess)
    u2, u1 = np.zeros(7), np.zeros(7)
    vmax = resolve_scenario(c).kin.velocity_limits
    for k in range(1, 201):
        simulator.AdvanceTo(20.0 + k * H)
        status = controller.GetOutputPort("status").Eval(context)
        assert status[_S["fallback"]] == 0 and status[_S["solver_success"]] == 1
        u = command.Eval(context).copy()
        _check_within(u, u1, u2, a, j, vmax)
        u2, u1 = u1, u
    assert np.max(np.abs(u1)) > 1e-4  # moving again


def test_the_controller_keeps_the_previous_two_commands_in_its_context(kin):
    """Two contexts of one controller: the rate limits start from each context's own
    commands (a context at rest and one whose commands were set)."""
    a = 0.5
    system = TaskQpController(kin, qp_params(method=2, **_limits(a, None)))
    r = kin.evaluate(Q0)
    state = task_state(kin, Q0, r.p_WT + np.array([0.02, 0.0, 0.0]))
    rest, moving = system.CreateDefaultContext(), system.CreateDefaultContext()
    u1 = np.full(7, 0.1)
    moving.get_mutable_discrete_state().get_mutable_vector(0).SetFromVector(u1)
    for context in (rest, moving):
        system.get_input_port(0).FixValue(context, state)
    after_rest = system.EvalUniquePeriodicDiscreteUpdate(rest)
    after_moving = system.EvalUniquePeriodicDiscreteUpdate(moving)
    assert np.max(np.abs(after_rest.get_vector(0).CopyToVector())) <= a * H * (1 + 1e-12)
    moved = after_moving.get_vector(0).CopyToVector()
    assert np.all(np.abs(moved - u1) <= a * H * (1 + 1e-12))
    np.testing.assert_array_equal(after_moving.get_vector(3).CopyToVector(), u1)  # u2 <- u1


# ------------------------------------------------------------------ DiffIK
def test_diffik_is_drakes_call_with_its_acceleration_limits_and_the_previous_command(kin):
    """DiffIK with an acceleration limit: Drake's parameters carry it, and the command is
    Drake's DoDifferentialInverseKinematics with v_current = the previous command
    (clamped into the window, to rounding)."""
    from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics

    from redres.systems.peers.diffik import (
        DiffIkParameters,
        DiffIkTick,
        desired_spatial_velocity,
    )

    a = 2.0
    controller = qp_params(method="diffik", **_limits(a, None))
    tick = DiffIkTick(kin, DiffIkParameters.from_controller(controller))
    lower, upper = tick.parameters.get_joint_acceleration_limits()
    np.testing.assert_array_equal(upper, np.full(7, a))
    np.testing.assert_array_equal(lower, np.full(7, -a))
    r = kin.evaluate(Q0)
    state = task_state(kin, Q0, r.p_WT + np.array([0.003, -0.002, 0.0]))
    R_CW = R_WC.T
    J_C = np.vstack((R_CW @ r.J[3:], R_CW @ r.J[:3]))
    V_C = desired_spatial_velocity(state, controller.k1, False)
    u1 = np.array([0.004, -0.003, 0.002, 0.0, 0.001, -0.002, 0.003])
    qdot, status, _ = tick.step(state, 0.0, None, (u1, u1))
    expected = DoDifferentialInverseKinematics(Q0, u1, V_C, J_C, tick.parameters)
    assert status[_S["fallback"]] == 0
    np.testing.assert_allclose(qdot, expected.joint_velocities.ravel(), rtol=0, atol=1e-12)
    assert np.all(np.abs(qdot - u1) <= a * H * (1 + 1e-12))


# -------------------------------------------------------------- configuration
def test_the_keys_load_as_one_value_or_one_per_joint_and_dump_back():
    c = parse_config("controller: {joint_acceleration_limit: 15, joint_jerk_limit: [1, 2, 3]}")
    assert c.controller.joint_acceleration_limit == 15.0
    assert c.controller.joint_jerk_limit == [1.0, 2.0, 3.0]
    again = parse_config(dump_config(c))
    assert again.controller.joint_acceleration_limit == 15.0
    assert again.controller.joint_jerk_limit == [1.0, 2.0, 3.0]
    default = parse_config("{}").controller
    assert default.joint_acceleration_limit is None and default.joint_jerk_limit is None
    assert "joint_acceleration_limit: null" in dump_config(parse_config("{}"))
    # written as a user would write them (Drake's YAML tags a union's second choice)
    assert "  joint_acceleration_limit: 15.0\n" in dump_config(c)


@pytest.mark.parametrize(
    "text, message",
    [
        ("joint_acceleration_limit: -1", "controller.joint_acceleration_limit = -1.0: must be > 0"),
        ("joint_acceleration_limit: 0.0", "controller.joint_acceleration_limit = 0.0: must be > 0"),
        ("joint_jerk_limit: [1, .nan]", "controller.joint_jerk_limit[1] = nan: must be > 0"),
        ("joint_jerk_limit: []", "controller.joint_jerk_limit = []: must be null, one value"),
        ("joint_jerk_limit: fast", "controller.joint_jerk_limit = 'fast': must be"),
        (
            "{joint_acceleration_limit: 3.0, method: pink}",
            "controller.joint_acceleration_limit = 3.0: method 'pink' does not take",
        ),
        (
            "{joint_jerk_limit: 3.0, method: diffik_system}",
            "controller.joint_jerk_limit = 3.0: method 'diffik_system' does not take",
        ),
    ],
)
def test_a_bad_value_is_a_config_error_naming_the_field_and_the_range(text, message):
    body = text if text.startswith("{") else "{" + text + "}"
    with pytest.raises(ConfigError, match="configuration: " + _escaped(message)):
        parse_config(f"controller: {body}")


def _escaped(text: str) -> str:
    import re

    return re.escape(text)


def test_a_per_joint_list_of_the_wrong_length_is_a_config_error_naming_the_arm():
    c = parse_config("controller: {joint_acceleration_limit: [1, 2, 3]}")
    with pytest.raises(ConfigError, match=r"joint_acceleration_limit = \[1.0, 2.0, 3.0\]: must be "
                       r"one value or 7 \(one per joint of the arm\), got 3"):  # fmt: skip
        resolve_scenario(c)


# -------------------------------------------------------------- command_limits
def _summary(commands, a=None, j=None, vmax=None, chunks=1, extra_time=None):
    c = copy.deepcopy(CONFIG)
    c.controller.joint_acceleration_limit = a
    c.controller.joint_jerk_limit = j
    commands = np.asarray(commands, float).reshape(len(commands), -1)
    time = np.arange(commands.shape[0]) * H
    if extra_time is not None:  # a final sample between ticks (the command held)
        time = np.append(time, extra_time)
        commands = np.vstack((commands, commands[-1]))
    measures = np.ones((time.size, len(MEASURE_NAMES)))
    status = np.zeros((time.size, len(STATUS_NAMES)))
    summary = SummaryAccumulator(c, resolve_reference(c), None, vmax)
    for rows in np.array_split(np.arange(time.size), chunks):
        summary.add(time[rows], measures[rows], status[rows], commands[rows])
    return summary.finish(True, 1.0).command_limits


@pytest.mark.parametrize("chunks", [1, 2, 5])
def test_command_limits_are_the_largest_ratios_of_commands_written_by_hand(chunks):
    """Commands 0, 0.01, 0.03, 0.03, 0 rad/s at h = 5 ms: accelerations 0, 2, 4, 0, -6
    rad/s^2 (the largest 6); jerks (from rest) 0, 400, 400, -800, -1200 rad/s^3 (1200)."""
    u = [0.0, 0.01, 0.03, 0.03, 0.0]
    limits = _summary(u, a=12.0, j=2400.0, vmax=np.full(1, 0.3), chunks=chunks)
    assert limits["velocity"]["max_ratio"] == pytest.approx(0.03 / 0.3, rel=1e-12)
    assert limits["acceleration"]["max_ratio"] == pytest.approx(6.0 / 12.0, rel=1e-9)
    assert limits["jerk"]["max_ratio"] == pytest.approx(1200.0 / 2400.0, rel=1e-9)


def test_command_limits_start_from_rest_and_skip_a_sample_between_ticks():
    """A first command of 0.01 rad/s at sample 0 is a step from rest (2 rad/s^2, 400
    rad/s^3). Commands 0, 0.006, 0.016 rad/s: jerks 240 and 160 rad/s^3; a last sample
    off the tick grid repeats the command held and is no new command (counted, it would
    add a jerk of -0.01 / h^2 = -400)."""
    limits = _summary([0.01], a=1.0, j=1.0)
    assert limits["acceleration"]["max_ratio"] == pytest.approx(2.0, rel=1e-9)
    assert limits["jerk"]["max_ratio"] == pytest.approx(400.0, rel=1e-9)
    limits = _summary([0.0, 0.006, 0.016], a=1.0, j=1.0, extra_time=0.012)
    assert limits["acceleration"]["max_ratio"] == pytest.approx(2.0, rel=1e-9)
    assert limits["jerk"]["max_ratio"] == pytest.approx(240.0, rel=1e-9)


def test_command_limits_are_null_without_limits_and_per_joint_limits_weigh_each_joint():
    limits = _summary([0.0, 0.01])
    assert limits == {name: {"max_ratio": None} for name in ("velocity", "acceleration", "jerk")}
    two = _summary([[0.0, 0.0], [0.01, 0.01]], a=[4.0, 1.0], vmax=np.array([1.0, math.inf]))
    assert two["acceleration"]["max_ratio"] == pytest.approx(2.0, rel=1e-9)  # joint 2
    assert two["velocity"]["max_ratio"] == pytest.approx(0.01, rel=1e-12)  # joint 1 only


# ------------------------------------------------------------ closed-loop runs
@pytest.mark.slow
@pytest.mark.parametrize("method", [0, 1, 2, "diffik"])
def test_runs_with_limits_that_bind_keep_every_command_within_them(method):
    """2 s from rest with limits that bind (a h = 0.25 mm/s a tick, j h^2 = 0.05 mm/s): the
    summary's ratios within 1 + the solver's tolerance; the QP methods never fall back
    and reach the jerk limit (so the bound is tested where it is tight)."""
    c = copy.deepcopy(CONFIG)
    c.simulation.duration = 2.0
    c.controller.method = method
    c.controller.joint_acceleration_limit = 0.05
    c.controller.joint_jerk_limit = 2.0
    s = simulate(resolve_scenario(c)).summary
    for name in ("velocity", "acceleration", "jerk"):
        assert s.command_limits[name]["max_ratio"] <= 1.0 + TOLERANCE, name
    if method != "diffik":
        assert s.solver.fallback_ticks == 0 and s.solver.failures == 0
        assert s.command_limits["jerk"]["max_ratio"] >= 1.0 - 1e-9


@pytest.mark.slow
def test_the_commands_with_infinite_limits_are_those_without_limits():
    """.inf everywhere: the tightened bounds are the plain ones, and the same commands
    to OSQP's tolerance (a guard that the rate path is the plain path when nothing binds;
    the null default takes the plain path itself, checked to the bit by test_tracing)."""
    c = copy.deepcopy(CONFIG)
    c.simulation.duration = 2.0
    plain = simulate(resolve_scenario(c)).logs["commanded_velocity"]
    c.controller.joint_acceleration_limit = math.inf
    c.controller.joint_jerk_limit = math.inf
    limited = simulate(resolve_scenario(c)).logs["commanded_velocity"]
    assert np.max(np.abs(limited - plain)) <= TOLERANCE * np.max(np.abs(plain))


def test_diffik_with_a_jerk_limit_gets_it_as_this_ticks_acceleration_limits(kin):
    """Drake's DiffIK has no jerk limit: each tick its acceleration limits are narrowed to
    the jerk window after the previous two commands, and Drake's own answer (unclamped)
    is the command, within the window."""
    from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics

    from redres.systems.peers.diffik import (
        DiffIkParameters,
        DiffIkTick,
        desired_spatial_velocity,
    )

    a, j = 2.0, 20.0
    controller = qp_params(method="diffik", **_limits(a, j))
    tick = DiffIkTick(kin, DiffIkParameters.from_controller(controller))
    r = kin.evaluate(Q0)
    state = task_state(kin, Q0, r.p_WT + np.array([0.003, -0.002, 0.0]))
    R_CW = R_WC.T
    J_C = np.vstack((R_CW @ r.J[3:], R_CW @ r.J[:3]))
    V_C = desired_spatial_velocity(state, controller.k1, False)
    # From rest (DiffIK keeps J v along V: away from rest, a window this narrow about
    # u1 often holds no such v, and Drake finds no solution; the tick then falls back).
    u1, u2 = np.zeros(7), np.zeros(7)
    qdot, status, _ = tick.step(state, 0.0, None, (u1, u2))
    assert status[_S["fallback"]] == 0
    lower, upper = tick.parameters.get_joint_acceleration_limits()
    centre = (u1 - u2) / H  # the previous acceleration
    np.testing.assert_allclose(lower, np.maximum(-a, centre - j * H), rtol=0, atol=1e-9)
    np.testing.assert_allclose(upper, np.minimum(a, centre + j * H), rtol=0, atol=1e-9)
    raw = DoDifferentialInverseKinematics(Q0, u1, V_C, J_C, tick.parameters).joint_velocities
    np.testing.assert_allclose(qdot, raw.ravel(), rtol=0, atol=1e-12)
    _check_within(qdot, u1, u2, a, j, kin.velocity_limits)
    assert np.max(np.abs(qdot)) == pytest.approx(j * H * H, rel=1e-6)  # the jerk binds
