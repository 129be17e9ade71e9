"""The peers' calls timed as their users pay them, beside our controller tick, in one run.

    python -m redres.experiments.bench.peers [--arm panda.yaml | --arms] [--count 200]
        [--rounds 15] [--out peers_bench.json]

On the same task states -- consecutive ticks of the closed loop of the arm's default task,
the command integrated with our QP (method 2), as ``redres bench``'s "controller_tick" --
each benchmark is timed per call, batches of all of them interleaved over rounds
(``timing.interleaved``); figures are {median, p10, p90} in microseconds and
ratios are ratios of medians of this run. The JSON of one arm::

    {"about": {...}, "<name>": {"tick_us": {"median", "p10", "p90", "samples"}},
     "ratio_tick_vs_<name>": ours / theirs, ...}

and ``redres bench``'s ``peers`` section is the paper's arm's (the PR2's) at the top
level, ``peers.<name>.tick_us.{median, p90}``, the published arms under
``peers.arms.<arm>`` in the same form (:func:`arm_results` reads either).

  * ``ours``: ``TaskQp.solve`` (the QP's update, Drake's OsqpSolver from the previous
    solution, the status) on the tick's TaskState.
  * ``pink``: pink as its users call it: ``configuration.update(q)``,
    ``frame_task.set_target(...)``, ``solve_ik(..., solver="daqp")`` (targets and
    Pinocchio q precomputed); ``pink_tick``: our ``PinkTick.solve`` (the same, plus
    the target from the TaskState and the status).
  * ``diffik_system``: Drake's ``DifferentialInverseKinematicsSystem`` as its users call
    it: the ``position`` and ``desired_cartesian_velocities`` inputs set in place
    (fresh values each call) and ``commanded_velocity`` evaluated (stdout sent to
    /dev/null for the whole batch: OSQP prints a line per call there);
    ``diffik_system_tick``: our ``DiffIkSystemTick.solve`` (the same, plus the desired
    velocity from the TaskState, the per-call stdout redirection and the status).
  * ``diffik``: Drake's ``DoDifferentialInverseKinematics(q, v, V, J, parameters)`` on
    precomputed V and J; ``diffik_tick``: our ``DiffIkTick.solve``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import BusValue

from redres.diagrams.config import Config, load_config
from redres.diagrams.scenario import resolve_scenario
from redres.experiments.bench.size import BenchSize
from redres.experiments.bench.timing import interleaved
from redres.experiments.provenance import provenance
from redres.models import model_path
from redres.systems.lissajous_reference import lissajous_point
from redres.systems.peers.diffik import (
    DiffIkParameters,
    DiffIkTick,
    desired_spatial_velocity,
)
from redres.systems.qp_controller import TaskQp
from redres.systems.task_state import TaskState, evaluate_task_state

__all__ = [
    "BENCHMARKS",
    "PEER_ARMS",
    "arm_results",
    "bench_section",
    "peer_benchmarks",
    "peers_table",
    "run_peers_bench",
    "stdout_to_devnull",
]


def closed_loop_trajectory(config: Config, count: int):
    """The scenario and ``count`` consecutive closed-loop task states (our QP)."""
    scenario = resolve_scenario(config)
    config, kin = scenario.config, scenario.kin
    qp = TaskQp(kin, config.controller)
    q = scenario.q0
    h = config.control_period
    states: list[TaskState] = []
    for k in range(count):
        reference = lissajous_point(k * h, config.lissajous, config.X_WP)
        state = evaluate_task_state(kin.chain, q, reference)
        states.append(state)
        q = q + h * qp.solve(state)[0]
    return scenario, states


@contextlib.contextmanager
def stdout_to_devnull():
    """File descriptor 1 sent to /dev/null inside (C's stdio flushed on the way out):
    OSQP inside Drake's system prints a line per call there."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        import ctypes

        ctypes.CDLL(None).fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def peer_benchmarks(config: Config, count: int) -> tuple[dict[str, Callable[[int], object]], dict]:
    """The benchmarks (see the module docstring) on ``count`` states of ``config``'s
    task, and what they were run on."""
    from redres.diagrams.arm import arm_description

    scenario, states = closed_loop_trajectory(config, count)
    config, kin = scenario.config, scenario.kin
    c = config.controller
    fields = arm_description(config)
    ours = TaskQp(kin, c)
    benchmarks = {
        "ours": lambda i: ours.solve(states[i]),
        **_pink_benchmarks(scenario, states, fields),
        **_system_benchmarks(scenario, states, fields),
        **_diffik_benchmarks(scenario, states),
    }
    about = {
        "arm": config.arm.model,
        "joints": kin.num_joints,
        "states": count,
        "control_period_s": c.control_period,
    }
    return benchmarks, about


def _pink_benchmarks(scenario, states: list[TaskState], fields: dict) -> dict:
    """pink as its users call it, and our ``PinkTick`` around it."""
    # The peers extra (pink, Pinocchio) is imported only when its benchmarks run.
    import pink

    from redres.systems.peers.pink import PinkTick, PinocchioArm

    c = scenario.config.controller
    pink_tick = PinkTick(PinocchioArm(**fields), c.pink, c, scenario.q0)
    q_pins = [pink_tick.arm.to_pinocchio(s.q) for s in states]
    targets = [pink_tick.target(s) for s in states]

    def pink_call(i):
        pink_tick.configuration.update(q_pins[i])
        pink_tick.frame_task.set_target(targets[i])
        return pink.solve_ik(
            pink_tick.configuration,
            pink_tick.tasks,
            c.control_period,
            solver=c.pink.solver,
            damping=c.pink.damping,
            limits=pink_tick.limits,
            safety_break=False,
        )

    return {"pink": pink_call, "pink_tick": lambda i: pink_tick.solve(states[i])}


def _system_benchmarks(scenario, states: list[TaskState], fields: dict) -> dict:
    """Drake's DifferentialInverseKinematicsSystem as its users call it, in a Context of
    its own, its inputs fixed once and set in place; and our ``DiffIkSystemTick``."""
    from redres.systems.peers.diffik_system import DiffIkSystemArm, DiffIkSystemTick

    config, q0 = scenario.config, scenario.q0
    c = config.controller
    system_tick = DiffIkSystemTick(
        DiffIkSystemArm(**fields), c.diffik_system, c, q0, config.X_WP.rotation()
    )
    system = system_tick.system
    context = system.CreateDefaultContext()
    index = system_tick._index

    def full(q) -> np.ndarray:
        q_full = np.zeros(len(index))
        q_full[index] = q
        return q_full

    system.get_input_port_nominal_posture().FixValue(context, full(q0))
    # GetMutableData() on every call: it is what invalidates the caches that depend on it.
    position = system.get_input_port_position().FixValue(context, full(q0))
    goal = system_tick._goal
    bus = BusValue()
    bus.Set(goal, Value(SpatialVelocity(np.zeros(3), np.zeros(3))))
    desired = system.get_input_port_desired_cartesian_velocities().FixValue(context, bus)
    output = system.get_output_port_commanded_velocity()
    velocities = [system_tick.desired_velocity(s) for s in states]
    q_fulls = [full(s.q) for s in states]

    def system_call(i):
        position.GetMutableData().get_mutable_value().SetFromVector(q_fulls[i])
        w, v = velocities[i]
        desired.GetMutableData().get_mutable_value().Set(goal, Value(SpatialVelocity(w, v)))
        return output.Eval(context)

    return {
        "diffik_system": system_call,
        "diffik_system_tick": lambda i: system_tick.solve(states[i]),
    }


def _diffik_benchmarks(scenario, states: list[TaskState]) -> dict:
    """Drake's ``DoDifferentialInverseKinematics`` on precomputed V and J, and our
    ``DiffIkTick``."""
    kin, c = scenario.kin, scenario.config.controller
    diffik = DiffIkTick(kin, DiffIkParameters.from_controller(c))
    zero = np.zeros(kin.num_joints)
    Vs, Js = [], []
    for s in states:
        R_CW = s.reference.R_WC.T
        J = s.kinematics.J
        Js.append(np.vstack((R_CW @ J[3:], R_CW @ J[:3])))
        Vs.append(desired_spatial_velocity(s, c.k1, c.feedforward))

    def diffik_call(i):
        return DoDifferentialInverseKinematics(states[i].q, zero, Vs[i], Js[i], diffik.parameters)

    return {"diffik": diffik_call, "diffik_tick": lambda i: diffik.solve(states[i])}


#: The benchmarks' names, ours first (see the module docstring).
BENCHMARKS = (
    "ours",
    "pink",
    "pink_tick",
    "diffik_system",
    "diffik_system_tick",
    "diffik",
    "diffik_tick",
)


def run_peers_bench(config: Config, count: int = 200, rounds: int = 15) -> dict:
    """``{"about", "<name>": {"tick_us": stats}, "ratio_tick_vs_<name>"}`` (see above)."""
    benchmarks, about = peer_benchmarks(config, count)
    with stdout_to_devnull():
        stats = interleaved(benchmarks, count, rounds)
    ours = stats["ours"]["median"]
    data: dict = {"about": about}
    for name, st in stats.items():
        data[name] = {"tick_us": st}
    for name, st in stats.items():
        if name != "ours":
            data[f"ratio_tick_vs_{name}"] = ours / st["median"]
    return data


#: The arms of ``redres bench``'s peers section: ours and the three published ones.
PEER_ARMS = (None, "pr2_official.yaml", "panda.yaml", "xarm7.yaml")


def _arm_key(name: str | None) -> str:
    return name.removesuffix(".yaml") if name else "pr2"


def bench_section(size: BenchSize) -> dict:
    """``redres bench``'s ``peers``: :func:`run_peers_bench` on the PR2 at the top level
    and, unless ``size.quick``, on each published configuration under ``arms``; or why
    it was skipped (the ``peers`` extra not installed)."""
    try:
        import pink  # noqa: F401
        import pinocchio  # noqa: F401
    except ImportError as e:
        return {"skipped": f"the 'peers' extra is not installed ({e})"}
    count, rounds = size.states, size.rounds
    section = run_peers_bench(Config(), count, rounds)
    if not size.quick:
        section["arms"] = {
            _arm_key(name): run_peers_bench(load_config(model_path(name)), count, rounds)
            for name in PEER_ARMS[1:]
        }
    return section


def arm_results(data: dict, arm: str = "pr2") -> dict[str, dict]:
    """``{arm: one arm's results}`` of a peers bench JSON: one arm's (``arm`` names it)
    or ``redres bench``'s section (the top level the PR2's, then ``arms``)."""
    if "skipped" in data:
        return {}
    top = {k: v for k, v in data.items() if k not in ("arms", "provenance")}
    return {arm: top, **data.get("arms", {})}


def peers_table(section: dict, arm: str = "pr2") -> str:
    """The peers' section of bench.md: per arm, each call's median and p90 [us] and
    ours / theirs (``arm``: the name of the top level's arm)."""
    if "skipped" in section:
        return f"Peers: skipped ({section['skipped']})."
    lines = [
        "| arm | call | median [us] | p90 [us] | ours / this |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name_of_arm, data in arm_results(section, arm).items():
        for name in BENCHMARKS:
            if name not in data:
                continue
            st = data[name]["tick_us"]
            ratio = data.get(f"ratio_tick_vs_{name}")
            r = f"{ratio:.2f}x" if ratio is not None else "-"
            lines.append(f"| {name_of_arm} | {name} | {st['median']:.1f} | {st['p90']:.1f} | {r} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.bench.peers")
    parser.add_argument("--arm", default=None, help="a configuration (e.g. panda.yaml)")
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument(
        "--arms", action="store_true", help="every arm of PEER_ARMS in one run (--arm ignored)"
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.arms:
        results = {}
        for name in PEER_ARMS:
            config = load_config(model_path(name)) if name else Config()
            results[_arm_key(name)] = run_peers_bench(config, args.count, args.rounds)
        data = {**results.pop("pr2"), "arms": results}
    else:
        config = load_config(model_path(args.arm)) if args.arm else Config()
        data = run_peers_bench(config, args.count, args.rounds)
    print(peers_table(data, "pr2" if args.arms else _arm_key(args.arm)))
    if args.out is not None:
        data["about"]["command"] = " ".join(
            ["python -m redres.experiments.bench.peers", *(argv or sys.argv[1:])]
        )
        data["provenance"] = provenance()
        args.out.write_text(json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
