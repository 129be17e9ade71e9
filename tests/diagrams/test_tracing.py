"""The whole diagram, closed loop: tracking converges, bounds hold, runs repeat exactly,
both modes, both arms."""

import copy
from pathlib import Path

import numpy as np
import pytest

from redres.diagrams.config import Config, load_config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import LOG_NAMES, BuildTracingDiagram, MakeTracingDiagram, simulate
from redres.models import model_path

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

DURATION = 8.0  # [s] 1600 ticks; settle time 5 s = 25 tracking time constants
DATA = Path(__file__).parents[1] / "data"


def _config(**sections) -> Config:
    c = Config()
    c.simulation.duration = DURATION
    for dotted, value in sections.items():
        section, key = dotted.split("__")
        setattr(getattr(c, section), key, value)
    return c


def _lag_bound(c: Config) -> float:
    """The largest lag of the tracking row without feed-forward, derived: a first-order
    tracker e' = v - k1 (1 - d) e of a reference moving at v lags by |v| / (k1 (1 - d)),
    where d = q / (q + w1 alpha^2) is the share of the demanded velocity the slack leaves
    undone (q = 1000, w1 = 1e7, alpha^2 >= 0.05 m^2/rad^2 along the curve: d <= 2e-3);
    the curve's acceleration adds |a| / k1^2. Measured over the full curve: 0.7221 mm,
    against |v|max / k1 = 0.7211 mm and this bound, 0.7262 mm."""
    li = c.lissajous
    ct = c.controller
    d = ct.joint_velocity_weight / (ct.joint_velocity_weight + ct.w1 * 0.05)
    v = np.hypot(li.a * li.omega_x, li.b * li.omega_y)
    a = np.hypot(li.a * li.omega_x**2, li.b * li.omega_y**2)
    return v / (ct.k1 * (1.0 - d)) + a / ct.k1**2


@pytest.fixture(scope="module")
def runs():
    return {k: simulate(resolve_scenario(_config(controller__method=k))) for k in (0, 1, 2)}


@pytest.mark.parametrize("method", [0, 1, 2])
def test_each_method_tracks_within_the_lag_and_keeps_its_bounds(runs, method):
    run = runs[method]
    s = run.summary
    c = run.config
    assert s.complete and s.ticks == round(DURATION * c.controller.control_rate)
    assert s.solver.failures == 0 and s.solver.fallback_ticks == 0
    assert s.tracking_error_after_settle_m.max <= _lag_bound(c)
    assert s.eta0.min >= c.controller.b0
    assert s.eta2.min >= c.controller.b2
    assert s.warnings == []
    for name, value in run.logs.items():
        assert np.all(np.isfinite(value)), name


def test_methods_1_and_2_end_with_a_larger_alpha_x_than_method_0(runs):
    """Same curve, same time: only the eta3 term differs, and it raises alpha_x."""
    alpha = {k: runs[k].logs["measures"][:, 3] for k in runs}
    assert alpha[0][0] == alpha[1][0] == alpha[2][0]
    assert alpha[1][-1] > alpha[0][-1]
    assert alpha[2][-1] > alpha[0][-1]


def test_tracking_converges_from_an_offset_start():
    c = _config(controller__method=2)
    offset = [0.05, -0.05, 0, 0.05, 0, 0, 0]  # [rad]
    c.arm.initial_positions = list(np.array(c.arm.initial_positions) + offset)
    run = simulate(resolve_scenario(c))
    e = run.logs["measures"][:, 1]
    assert e[0] > 0.02  # [m] starts centimetres off the curve
    assert run.summary.tracking_error_after_settle_m.max <= _lag_bound(c)


@pytest.mark.parametrize(
    "column, key, bound, tolerance",
    [
        # eta0 = 0.109 at the start: the row lifts it to b0. The rows are slack-relaxed
        # first-order barriers: while the curve drags eta0 down, eta0 settles a little
        # below b0; 1 % is the allowance.
        (0, "b0", 0.115, 0.01 * 0.115),
        # eta2 = 0.9962 (5 deg) at the start, b2 = cos(2.6 deg).
        (2, "b2", 0.999, 1e-4),
    ],
)
def test_a_bound_above_the_start_is_restored_and_held(column, key, bound, tolerance):
    c = _config(controller__method=0, **{f"controller__{key}": bound})
    run = simulate(resolve_scenario(c))
    t = run.logs["time"]
    m = run.logs["measures"]
    assert m[0, column] < bound
    late = t >= 5.0  # five time constants 1 / k
    assert np.all(m[late, column] >= bound - tolerance)
    assert run.summary.tracking_error_after_settle_m.max <= _lag_bound(c)


def test_two_identical_runs_give_identical_summaries(runs):
    a = copy.deepcopy(runs[2].summary)  # the module's run of method 2, and one more
    b = simulate(resolve_scenario(_config(controller__method=2))).summary
    for s in (a, b):
        s.wall_time_s = s.real_time_factor = None
    assert a == b


def test_dynamic_mode_tracks_like_the_kinematic_mode(runs):
    c = _config(controller__method=2, simulation__mode="dynamic")
    dyn = simulate(resolve_scenario(c))
    s = dyn.summary
    assert s.mode == "dynamic" and s.solver.fallback_ticks == 0
    assert s.tracking_error_after_settle_m.max <= _lag_bound(c)
    # The joint controller follows the command closely: same task, nearly the same path.
    kin_path = runs[2].logs.p_WT
    assert np.max(np.linalg.norm(dyn.logs.p_WT - kin_path, axis=1)) < 2e-4  # [m]
    assert np.all(np.isfinite(dyn.logs["velocity"]))


def test_the_iiwa_runs_by_configuration_alone():
    c = load_config(model_path("iiwa14_like.yaml"))
    c.simulation.duration = DURATION
    run = simulate(resolve_scenario(c))
    s = run.summary
    assert s.solver.fallback_ticks == 0
    assert s.tracking_error_after_settle_m.max <= _lag_bound(c)
    assert s.eta0.min >= c.controller.b0 and s.eta2.min >= c.controller.b2


def test_diagram_names_its_systems_and_exports_its_ports():
    built = BuildTracingDiagram(resolve_scenario(_config()))
    diagram = built.diagram
    for name in ("lissajous_reference", "task_controller", "kinematic_arm", "plate_motion"):
        assert diagram.GetSubsystemByName(name).get_name() == name
    assert built.reference is diagram.GetSubsystemByName("lissajous_reference")
    assert built.controller is diagram.GetSubsystemByName("task_controller")
    for name in ("task_qp_controller", "measure_evaluator"):
        assert built.controller.GetSubsystemByName(name).get_name() == name
    assert built.controller.controller.get_name() == "task_qp_controller"
    assert built.controller.measure_evaluator.get_name() == "measure_evaluator"
    assert built.loggers["status"] is diagram.GetSubsystemByName("status_logger")
    outputs = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert outputs == {*LOG_NAMES, "X_WP", "V_WP"}
    # The exported ports carry what the systems inside compute.
    context = diagram.CreateDefaultContext()
    np.testing.assert_array_equal(
        diagram.GetOutputPort("position").Eval(context), built.scenario.q0
    )
    assert diagram.GetOutputPort("X_WP").Eval(context).IsExactlyEqualTo(built.scenario.config.X_WP)
    dyn = MakeTracingDiagram(resolve_scenario(_config(simulation__mode="dynamic")))
    for name in ("plant", "joint_controller", "desired_position", "status_logger"):
        assert dyn.GetSubsystemByName(name).get_name() == name


def test_config_is_not_mutated_by_a_run():
    c = _config(simulation__duration=1.0)
    before = copy.deepcopy(c)
    simulate(resolve_scenario(c))
    assert c == before


@pytest.mark.parametrize("method", [0, 1, 2])
def test_commands_are_those_of_the_controller_before_the_stacked_qp(method):
    """The stacked QP (one constraint, one cost, warm-started, no polishing) commands what
    the earlier one (five bindings, polished) did. ``tests/data/commands_before_stacking
    .npz`` was recorded with the code of commit 74a968e (``simulate`` of the default
    config, 10 s, each method). Bound: OSQP's
    relative tolerance (1e-4) times the largest command (about 0.04 rad/s)."""
    before = np.load(DATA / "commands_before_stacking.npz")
    c = _config(controller__method=method)
    c.simulation.duration = 10.0
    run = simulate(resolve_scenario(c))
    old = before[f"method_{method}"]
    np.testing.assert_array_equal(run.logs.time, before["time"])
    bound = c.controller.solver.eps_rel * np.max(np.abs(old))
    assert np.max(np.abs(run.logs["commanded_velocity"] - old)) <= bound


#: The runs of ``tests/data/commands_before_context_step.npz``, recorded with the code
#: of commit b7abcd1 (before the library/application split, the scenario, the guess in
#: the Context): 60 s of method 2, and 10 s each of DiffIK, a moving plate with
#: feed-forward, and dynamic mode.
_RECORDED = {
    "m2": ({}, 60.0),
    "diffik": ({"controller__method": "diffik"}, 10.0),
    "moving_ff": ({"controller__feedforward": True}, 10.0),
    "dynamic": ({"simulation__mode": "dynamic"}, 10.0),
}


@pytest.mark.parametrize("name", sorted(_RECORDED))
def test_commands_are_those_of_the_code_before_the_context_step(name):
    """The same commands to the bit (1e-12 allowed): the state moved into the Context,
    the parameters copied, the plate's pose from a PlateMotion always, the QP's linear
    term a cost of its own -- none of it changes an operation's order."""
    before = np.load(DATA / "commands_before_context_step.npz")[name]
    changes, duration = _RECORDED[name]
    c = _config(**changes)
    c.simulation.duration = duration
    if name == "moving_ff":
        c.plate.motion.xyz = [0.02, 0.0, 0.01]
        c.plate.motion.rpy = [0.0, 0.05, 0.0]
        c.plate.motion.omega = 0.5
    commands = simulate(resolve_scenario(c)).logs["commanded_velocity"]
    assert commands.shape == before.shape
    assert np.max(np.abs(commands - before)) <= 1e-12
