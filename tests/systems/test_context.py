"""Everything a tick hands to the next lives in the Context, and nothing built reads the
caller's parameter objects again: two contexts of one diagram never meet, and editing a
configuration after building changes nothing built from it."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from redres.diagrams.builders import BuildTracingDiagram
from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.systems.peers import METHODS


def _commands(diagram, context) -> np.ndarray:
    log = diagram.GetSubsystemByName("commanded_velocity_logger").FindLog(context)
    return log.data().T.copy()


def _second_context(diagram, built):
    """A context whose arm starts elsewhere (0.05 rad off on joint 0), so that its QP's
    solutions, and guesses, differ from the first's."""
    context = diagram.CreateDefaultContext()
    if built.scenario.config.simulation.mode == "kinematic":
        arm = diagram.GetSubsystemByName("kinematic_arm")
        q = built.scenario.q0
        q[0] += 0.05
        arm.set_integral_value(arm.GetMyMutableContextFromRoot(context), q)
    return context


@pytest.mark.parametrize("method", [2, "diffik", "diffik_system", "pink"])
def test_two_contexts_advanced_in_alternation_are_each_as_if_alone(method):
    config = Config()
    config.controller.method = method
    built = BuildTracingDiagram(resolve_scenario(config))
    diagram = built.diagram

    period = built.scenario.config.control_period
    # Chunks that end on control ticks, the same chunks alone and in alternation (the
    # integrator's steps, and so the last bits, depend on where a run stops).
    a_stops = [0.5] + [(100 + 10 * k) * period for k in range(1, 11)]
    b_stops = [10 * k * period for k in range(1, 11)]

    def alone(context, stops):
        simulator = Simulator(diagram, context)
        for t in stops:
            simulator.AdvanceTo(t)
        return _commands(diagram, simulator.get_context())

    a_alone = alone(diagram.CreateDefaultContext(), a_stops)
    b_alone = alone(_second_context(diagram, built), b_stops)

    a = Simulator(diagram, diagram.CreateDefaultContext())
    b = Simulator(diagram, _second_context(diagram, built))
    a.AdvanceTo(a_stops[0])  # a's guess is a's by now
    for ta, tb in zip(a_stops[1:], b_stops, strict=True):
        b.AdvanceTo(tb)
        a.AdvanceTo(ta)
    np.testing.assert_array_equal(_commands(diagram, a.get_context()), a_alone)
    np.testing.assert_array_equal(_commands(diagram, b.get_context()), b_alone)
    assert np.max(np.abs(a_alone[-1] - b_alone[-1])) > 1e-3  # two different runs


def test_a_context_reset_starts_afresh():
    """A context set back to the default state, simulated again (by a new Simulator:
    Drake's integrator keeps its own step-size history), gives the first run's commands
    exactly: no solver start is left over from the first run."""
    built = BuildTracingDiagram(resolve_scenario(Config()))
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.3)
    first = _commands(diagram, context)
    context.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())
    diagram.GetSubsystemByName("commanded_velocity_logger").FindMutableLog(context).Clear()
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.3)
    np.testing.assert_array_equal(_commands(diagram, context), first)


def test_editing_the_configuration_after_building_changes_nothing_built():
    config = Config()
    config.simulation.duration = 0.5
    before = BuildTracingDiagram(resolve_scenario(config)).diagram
    simulator = Simulator(before)
    simulator.AdvanceTo(0.5)
    expected = _commands(before, simulator.get_context())

    built = BuildTracingDiagram(resolve_scenario(config)).diagram
    # Every section a system was built from, changed after building.
    config.controller.k1 = 50.0
    config.controller.w_alpha = 2e4
    config.controller.b0 = 0.1
    config.lissajous.a = 0.2
    config.plate.motion.xyz = [0.0, 0.0, 0.1]
    config.plate.motion.omega = 3.0
    config.plate.xyz = [0.5, 0.3, 0.6]
    simulator = Simulator(built)
    simulator.AdvanceTo(0.5)
    np.testing.assert_array_equal(_commands(built, simulator.get_context()), expected)


def test_a_scenario_is_a_copy_of_its_configuration():
    config = Config()
    scenario = resolve_scenario(config)
    config.controller.k1 = 50.0
    config.arm.initial_positions[0] = 0.0
    assert scenario.config.controller.k1 == Config().controller.k1
    assert scenario.q0[0] == Config().arm.initial_positions[0]


_CONTROLLER_NAMES = {
    0: "task_qp_controller", 1: "task_qp_controller", 2: "task_qp_controller",
    "diffik": "diffik_controller", "diffik_system": "diffik_system_controller",
    "pink": "pink_controller",
}  # fmt: skip


@pytest.mark.parametrize("method", METHODS)
def test_every_method_builds_a_controller_of_its_own_name(method):
    """A run's method picks our QP (0, 1, 2) or a peer's Add... function: each builds
    its own controller system inside the same subsystem, with the same ports."""
    if method == "pink":
        pytest.importorskip("pinocchio", reason="the 'peers' extra")
    assert set(_CONTROLLER_NAMES) == set(METHODS)
    config = Config()
    config.controller.method = method
    built = BuildTracingDiagram(resolve_scenario(config))
    assert built.controller.controller.get_name() == _CONTROLLER_NAMES[method]
    assert built.controller.method == method
    ours = BuildTracingDiagram(resolve_scenario(Config())).controller
    for kind in ("input", "output"):
        count = getattr(ours, f"num_{kind}_ports")()
        names = [getattr(ours, f"get_{kind}_port")(i).get_name() for i in range(count)]
        theirs = built.controller
        count = getattr(theirs, f"num_{kind}_ports")()
        assert names == [getattr(theirs, f"get_{kind}_port")(i).get_name() for i in range(count)]


def test_each_system_copies_its_parameters_at_construction():
    """Built straight from parameter objects (no scenario between), each system gives
    the same outputs after the caller edits those objects."""
    from pydrake.math import RigidTransform

    from redres.diagrams.arm import arm_kinematics
    from redres.systems.lissajous_reference import LissajousParameters, LissajousReference
    from redres.systems.plate_motion import PlateMotion, PlateMotionParameters
    from redres.systems.qp_controller import ControllerConfig, TaskQp
    from redres.systems.task_state import evaluate_task_state

    lissajous = LissajousParameters()
    reference = LissajousReference(lissajous, RigidTransform([0.6, 0.3, 0.6]))
    context = reference.CreateDefaultContext()
    context.SetTime(3.0)
    before = reference.GetOutputPort("reference").Eval(context).copy()
    lissajous.a = 0.3
    context.SetTime(3.0)  # invalidates the output's cache entry
    np.testing.assert_array_equal(reference.GetOutputPort("reference").Eval(context), before)

    motion = PlateMotionParameters(xyz=[0.0, 0.0, 0.1], omega=1.0)
    plate = PlateMotion(RigidTransform(), motion)
    context = plate.CreateDefaultContext()
    context.SetTime(1.0)
    p_before = plate.GetOutputPort("X_WP").Eval(context).translation().copy()
    motion.omega = 2.0
    motion.xyz = [0.0, 0.0, 0.3]
    context.SetTime(1.0)
    np.testing.assert_array_equal(plate.GetOutputPort("X_WP").Eval(context).translation(), p_before)

    config = Config()
    kin = arm_kinematics(config)
    params = ControllerConfig()
    qp = TaskQp(kin, params)
    from redres.systems.lissajous_reference import lissajous_point

    state = evaluate_task_state(
        kin.chain,
        np.asarray(config.arm.initial_positions),
        lissajous_point(1.0, lissajous, config.X_WP),
    )
    expected = qp.step(state, 0.0, qp.initial_guess())[0]
    params.k1, params.w_alpha, params.method = 50.0, 2e4, 1
    np.testing.assert_array_equal(qp.step(state, 0.0, qp.initial_guess())[0], expected)


def test_a_trace_parses_the_description_once_per_plant(tmp_path, monkeypatch):
    """`redres trace` builds two plants -- the scenario's (the start posture solved on it)
    and the diagram's -- and parses the arm's description once for each (four parses
    before the scenario was resolved once)."""
    import redres.models.descriptions as descriptions
    from redres.experiments.cli import main

    parses = []
    parse = descriptions._parse_into

    def counted(*args, **kwargs):
        parses.append(args[1])
        return parse(*args, **kwargs)

    monkeypatch.setattr(descriptions, "_parse_into", counted)
    out = tmp_path / "trace"
    assert main(["trace", "--duration", "0.05", "--no-record", "--out", str(out)]) == 0
    assert len(parses) == 2
