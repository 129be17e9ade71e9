"""``redres bench``: how fast, measured against baselines in the same process and run.

Every per-call timing is the time of one benchmark over a batch of the same random PR2
configurations; batches of all benchmarks are interleaved over rounds, so that the
machine's noise hits them alike, and each figure is {median, p10, p90} over the
batches, in microseconds. Ratios are ratios of medians measured in the same run.

Baselines: Drake's own ``DoDifferentialInverseKinematics`` (C++; it builds and solves a
small OSQP problem per call) on the same plant, frame and configurations, and Drake's
``AutoDiffXd`` plant for dJ/dq. The closed-loop simulation's time per control tick is
measured in the same interleaved rounds as DiffIK.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DoDifferentialInverseKinematics,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from redres.diagrams.config import Config
from redres.diagrams.tracing import BuildTracingDiagram, resolve_scenario
from redres.experiments import bench_precision, bus_bench, peers_bench
from redres.experiments.outputs import atomic_write_text, write_json
from redres.experiments.provenance import provenance
from redres.systems import _fast_kernels
from redres.systems import measures as m
from redres.systems.kinematics import ArmKinematics
from redres.systems.lissajous_reference import lissajous_point, lissajous_vector
from redres.systems.measure_evaluator import measure_vector
from redres.systems.qp_controller import TaskQp, status_index
from redres.systems.task_state import ContactReference, evaluate_task_state

__all__ = [
    "benchmarks_markdown",
    "benchmarks_page",
    "bus_sentence_page",
    "run_bench",
    "run_bus_bench",
]


def sample_stats(samples: list[float]) -> dict:
    a = np.asarray(samples, dtype=float)
    return {
        "median": float(np.median(a)),
        "p10": float(np.percentile(a, 10)),
        "p90": float(np.percentile(a, 90)),
        "samples": int(a.size),
    }


def interleaved(benchmarks: dict[str, Callable[[int], object]], count: int, rounds: int):
    """``{name: stats}``: per-call microseconds over ``count`` configurations, batches of
    all benchmarks interleaved over ``rounds``. A benchmark may return the number of
    calls it stands for (the simulation: its ticks); by default a batch is ``count``."""
    for f in benchmarks.values():  # warm up (compilation, caches)
        for i in range(min(count, 5)):
            f(i)
    samples: dict[str, list[float]] = {name: [] for name in benchmarks}
    for _ in range(rounds):
        for name, f in benchmarks.items():
            calls = 0
            start = time.perf_counter()
            for i in range(count):
                n = f(i)
                calls += n if isinstance(n, int) else 1
            samples[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: sample_stats(s) for name, s in samples.items()}


@dataclass
class BenchSetup:
    """The PR2 of the default configuration and the configurations the benchmarks use."""

    config: Config
    kin: ArmKinematics
    qs: np.ndarray  # (count, n) [rad]
    references: list[ContactReference]


def closed_loop_trajectory(count: int) -> BenchSetup:
    """Consecutive ticks of the closed loop (the default task from its start, the
    command integrated): the configurations and references the controller meets."""
    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    qp = TaskQp(kin, config.controller)
    q = np.asarray(config.arm.initial_positions, dtype=float)
    qs, references = [], []
    h = config.control_period
    for k in range(count):
        reference = lissajous_point(k * h, config.lissajous, config.X_WP)
        qs.append(q.copy())
        references.append(reference)
        q = q + h * qp.solve(evaluate_task_state(kin.chain, q, reference))[0]
    return BenchSetup(config, kin, np.array(qs), references)


def _setup(count: int, seed: int = 0) -> BenchSetup:
    """Random configurations around the start posture, each with a reference 1.2 mm
    off the tool tip (no two calls alike: a warm start gains nothing)."""
    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    rng = np.random.default_rng(seed)
    q0 = np.asarray(config.arm.initial_positions)
    # Configurations the controller meets: around the start posture, within the limits.
    qs = np.clip(
        q0 + 0.3 * rng.normal(size=(count, kin.num_joints)),
        np.maximum(kin.position_lower_limits, -np.pi) + 0.05,
        np.minimum(kin.position_upper_limits, np.pi) - 0.05,
    )
    start = lissajous_point(0.0, config.lissajous, config.X_WP)
    references = [
        ContactReference(
            kin.evaluate(q).p_WT + np.array([1e-3, -5e-4, 2e-4]), start.v_WC, start.R_WC
        )
        for q in qs
    ]
    return BenchSetup(config, kin, qs, references)


def jacobian_derivative_benchmarks(s: BenchSetup) -> dict[str, Callable[[int], object]]:
    """dJ/dq four ways: the compiled closed form (with the forward kinematics), the
    vectorised numpy closed form, Drake's AutoDiffXd plant, central differences."""
    chain = s.kin.chain
    plant = s.kin.plant
    frame = s.config.arm.end_effector_frame
    ad_plant = plant.ToAutoDiffXd()
    ad_context = ad_plant.CreateDefaultContext()
    ad_frame = ad_plant.GetFrameByName(frame)
    p_ET_ad = np.array([AutoDiffXd(float(x)) for x in s.config.X_ET.translation()])
    context = plant.CreateDefaultContext()
    frame_E = s.kin.end_effector_frame
    p_ET = s.config.X_ET.translation()
    W = plant.world_frame()
    h = 1e-6

    def analytic(i):
        return _fast_kernels.kinematics(chain.fixed, chain.axes, chain.precedes, s.qs[i])[2]

    def autodiff(i):
        ad_plant.SetPositions(ad_context, InitializeAutoDiff(s.qs[i]).reshape(-1))
        Jv = ad_plant.CalcJacobianSpatialVelocity(
            ad_context, JacobianWrtVariable.kV, ad_frame, p_ET_ad, ad_plant.world_frame(),
            ad_plant.world_frame(),
        )  # fmt: skip
        return ExtractGradient(Jv.reshape(-1, 1))

    def jac(q):
        plant.SetPositions(context, q)
        return plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, frame_E, p_ET, W, W
        )

    def central(i):
        q = s.qs[i]
        H = np.empty((q.size, 6, q.size))
        for k in range(q.size):
            dq = np.zeros(q.size)
            dq[k] = h
            H[k] = (jac(q + dq) - jac(q - dq)) / (2 * h)
        return H

    Js = [s.kin.evaluate(q).J for q in s.qs]
    return {
        "jacobian_derivative/analytic": analytic,
        "jacobian_derivative/analytic_numpy_vectorised": lambda i: _numpy_jacobian_derivative(
            Js[i], chain.precedes
        ),
        "jacobian_derivative/autodiff": autodiff,
        "jacobian_derivative/central_difference": central,
    }


def _numpy_jacobian_derivative(J: np.ndarray, precedes: np.ndarray) -> np.ndarray:
    """The vectorised-numpy version of the closed form (tried, kept only as this
    benchmark's baseline): one batched product of the axes' skew matrices."""
    n = J.shape[1]
    z = J[3:]
    S = np.zeros((n, 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -z[2], z[1]
    S[:, 1, 0], S[:, 1, 2] = z[2], -z[0]
    S[:, 2, 0], S[:, 2, 1] = -z[1], z[0]
    X = S @ np.concatenate((J[:3], J[3:]), axis=1)
    X_zv = X[:, :, :n]
    upper = precedes[:, None, :]
    H = np.empty((n, 6, n))
    H[:, :3, :] = np.where(upper, X_zv, X_zv.transpose(2, 1, 0))
    np.multiply(X[:, :, n:], upper, out=H[:, 3:, :])
    return H


def measure_benchmarks(s: BenchSetup) -> dict[str, Callable[[int], object]]:
    """The single measures (the SVD reference functions) and all of a tick's measures at
    once: the dispatcher (compiled fast path), the SVD path, and the task state
    (kinematics and every measure, what the evaluator computes per tick)."""
    results = [s.kin.evaluate(q) for q in s.qs]
    Js = [r.J for r in results]
    Hs = [r.H for r in results]
    z_Ts = [r.R_WT[:, 2].copy() for r in results]
    x_C, z_C = s.references[0].x_C.copy(), s.references[0].z_C.copy()
    chain = s.kin.chain
    b = {
        "eta0": lambda i: m.manipulability(Js[i]),
        "eta0_gradient": lambda i: m.manipulability_gradient(Js[i], Hs[i]),
        "alpha_x": lambda i: m.velocity_transmission_ratio(Js[i][:3], x_C),
        "alpha_x_gradient": lambda i: m.velocity_transmission_ratio_gradient(
            Js[i][:3], Hs[i][:, :3], x_C
        ),
        "beta_z_gradient": lambda i: m.velocity_transmission_ratio_gradient(
            Js[i][3:], Hs[i][:, 3:], z_C
        ),
        "gamma_x_gradient": lambda i: m.force_transmission_ratio_gradient(
            Js[i][:3], Hs[i][:, :3], x_C
        ),
        "cos_phi": lambda i: m.principal_angle_cosine(Js[i][:3], Js[i][3:]),
        "eta2_gradient": lambda i: m.orientation_measure_gradient(z_Ts[i], z_C, Js[i][3:]),
        "all_of_one_tick_dispatcher": lambda i: m.evaluate_task_measures(
            Js[i], Hs[i], x_C, z_C, z_Ts[i]
        ),
        "all_of_one_tick_svd": lambda i: m.evaluate_task_measures_svd(
            Js[i], Hs[i], x_C, z_C, z_Ts[i]
        ),
        "task_state": lambda i: evaluate_task_state(chain, s.qs[i], s.references[i]),
    }
    return {f"measures/{k}": f for k, f in b.items()}


def diffik_benchmark(s: BenchSetup) -> Callable[[int], object]:
    """Drake's differential IK on the same plant, frame and configurations: track the
    same tool-tip displacement (as a pose of E), with the same limits and time step."""
    plant = s.kin.plant
    params = DifferentialInverseKinematicsParameters(plant.num_positions(), plant.num_velocities())
    params.set_time_step(s.config.control_period)
    params.set_joint_position_limits((s.kin.position_lower_limits, s.kin.position_upper_limits))
    params.set_joint_velocity_limits((-s.kin.velocity_limits, s.kin.velocity_limits))
    context = plant.CreateDefaultContext()
    X_ET_inv = s.config.X_ET.inverse()
    frame_E = s.kin.end_effector_frame
    targets = []
    for q, ref in zip(s.qs, s.references, strict=True):
        X_WT = s.kin.evaluate(q).X_WT
        targets.append(RigidTransform(X_WT.rotation(), ref.p_WC) @ X_ET_inv)

    def diffik(i):
        plant.SetPositions(context, s.qs[i])
        return DoDifferentialInverseKinematics(plant, context, targets[i], frame_E, params)

    return diffik


def _controller_tick(s: BenchSetup, qp: TaskQp | None = None) -> Callable[[int], object]:
    """One control tick as the diagram computes it, inputs given, a new q every call:
    the evaluator's task state (kinematics, measures, gradients) and the QP (update,
    OSQP, command)."""
    qp = qp or TaskQp(s.kin, s.config.controller)
    chain = s.kin.chain

    def tick(i):
        return qp.solve(evaluate_task_state(chain, s.qs[i], s.references[i]))

    return tick


class ClosedLoop:
    """The closed-loop kinematic simulation of the default task, without recording,
    advanced by ``ticks`` control periods per call (the benchmark's unit: one tick)."""

    def __init__(self, ticks: int, config: Config | None = None) -> None:
        self._ticks = ticks
        self._scenario = resolve_scenario(Config() if config is None else config)
        self._config = self._scenario.config
        self._restart()

    def _restart(self) -> None:
        built = BuildTracingDiagram(self._scenario)
        self._diagram = built.diagram
        self._simulator = Simulator(self._diagram)
        ApplySimulatorConfig(self._config.simulation.simulator, self._simulator)
        self._simulator.Initialize()
        self._context = self._simulator.get_context()
        self._logs = [logger.FindMutableLog(self._context) for logger in built.loggers.values()]

    def __call__(self, i: int) -> int:
        t = self._context.get_time()
        if t > 0.9 * self._config.simulation.duration:
            self._restart()
            t = 0.0
        self._simulator.AdvanceTo(t + self._ticks * self._config.control_period)
        for log in self._logs:  # as simulate() drains them between chunks
            log.Clear()
        return self._ticks


def tick_benchmarks(
    trajectory: BenchSetup, random: BenchSetup, simulation_ticks: int
) -> dict[str, Callable[[int], object]]:
    """The controller tick and Drake's DiffIK on the same configurations: consecutive
    ticks of the closed loop (the controller warm-starts OSQP from the previous tick, as
    in a run) and random ones; and the closed-loop simulation per tick."""
    return {
        "controller_tick": _controller_tick(trajectory),
        "diffik_tick": diffik_benchmark(trajectory),
        "controller_tick_random": _controller_tick(random),
        "diffik_tick_random": diffik_benchmark(random),
        "simulation_tick": ClosedLoop(simulation_ticks),
        **_pieces(trajectory),
    }


def _pieces(s: BenchSetup) -> dict[str, Callable[[int], object]]:
    """The pieces of a closed-loop tick, each alone on the same consecutive ticks: the
    evaluator's task state, the measures vector it logs, the QP (update, OSQP, status)
    on a given task state, and the reference."""
    chain = s.kin.chain
    states = [evaluate_task_state(chain, q, r) for q, r in zip(s.qs, s.references, strict=True)]
    qp = TaskQp(s.kin, s.config.controller)
    c = s.config.controller
    out = np.empty(15)
    X_WP = s.config.X_WP
    R_WP, p_WP = X_WP.rotation().matrix(), np.asarray(X_WP.translation())
    zero = np.zeros(3)
    h = s.config.control_period
    return {
        "piece/task_state": lambda i: evaluate_task_state(chain, s.qs[i], s.references[i]),
        "piece/measures_vector": lambda i: measure_vector(
            states[i], c.measure_weights(), c.formulation
        ),
        "piece/qp": lambda i: qp.solve(states[i]),
        "piece/reference": lambda i: lissajous_vector(
            i * h, s.config.lissajous, R_WP, p_WP, zero, zero, out
        ),
    }


#: The OSQP settings compared (eps_abs = eps_rel, polishing, scaling passes[, check the
#: termination every this many iterations: OSQP's 25 when not given]).
OSQP_SETTINGS = (
    (1e-4, False, 1),
    (1e-4, False, 10),
    (1e-4, True, 1),
    (1e-4, True, 10),
    (1e-6, False, 1),
    (1e-6, True, 10),
    (1e-8, False, 1),
    (1e-7, True, 1, 1),  # OsqpSettings.precise(): the conditions study's "solver=precise"
)


def osqp_settings(count: int, rounds: int) -> list[dict]:
    """The controller tick under OSQP settings along consecutive closed-loop ticks (warm
    started, as in a run), and how far its command moves from a tightly solved QP."""
    s = closed_loop_trajectory(count)
    base = s.config.controller
    chain = s.kin.chain
    states = [evaluate_task_state(chain, q, r) for q, r in zip(s.qs, s.references, strict=True)]

    def solver(eps, polishing, scaling, check=25):
        settings = dataclasses.replace(
            base.solver, eps_abs=eps, eps_rel=eps, polishing=polishing, scaling=scaling,
            check_termination=check, max_iter=max(base.solver.max_iter, 20000 if check == 1 else 0),
        )  # fmt: skip
        return TaskQp(s.kin, dataclasses.replace(base, solver=settings))

    tight = solver(1e-10, True, 10)
    exact = [tight.solve(st)[0] for st in states]
    solvers = {st: solver(*st) for st in OSQP_SETTINGS}
    stats = interleaved({st: _controller_tick(s, qp) for st, qp in solvers.items()}, count, rounds)
    out = []
    for key, qp in solvers.items():
        eps, polishing, scaling, *check = key
        solved = [qp.solve(st) for st in states]
        deviation = max(
            float(np.max(np.abs(qd - e))) for (qd, _), e in zip(solved, exact, strict=True)
        )
        out.append(
            {
                "eps_abs": eps,
                "eps_rel": eps,
                "polishing": polishing,
                "scaling": scaling,
                "check_termination": (check or [25])[0],
                "controller_tick_us": stats[key],
                "max_command_deviation_rad_s": deviation,
                "mean_iterations": float(
                    np.mean([st[status_index("solver_iterations")] for _, st in solved])
                ),
            }
        )
    return out


def warm_start_experiment(ticks: int = 400) -> dict:
    """Does Drake's OsqpSolver use the initial guess? OSQP iterations per tick along a
    closed-loop run, the QP solved from the previous tick's solution (the controller's
    way) and from zero, with OSQP checking termination at every iteration (its default
    checks every 25, which rounds the counts up), for both scalings."""
    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    out = {}
    for scaling in (1, 10):
        for warm in (True, False):
            solver = dataclasses.replace(
                config.controller.solver, scaling=scaling, check_termination=1
            )
            qp = TaskQp(kin, dataclasses.replace(config.controller, solver=solver))
            q = np.asarray(config.arm.initial_positions, dtype=float)
            iterations = []
            guess = qp.initial_guess()
            for k in range(ticks):
                ref = lissajous_point(k * config.control_period, config.lissajous, config.X_WP)
                state = evaluate_task_state(kin.chain, q, ref)
                qdot, status, solution = qp.step(state, 0.0, guess)
                if warm:
                    guess = solution
                iterations.append(status[status_index("solver_iterations")])
                q = q + config.control_period * qdot
            key = f"scaling_{scaling}_from_{'previous_solution' if warm else 'zero'}"
            out[key] = {"mean_iterations": float(np.mean(iterations)), "ticks": ticks}
    return out


def _trace_in_subprocess(args: list[str], out: Path) -> dict:
    """Runs ``redres trace`` in a child process; returns its summary, wall time, peak
    resident memory and the recording's size."""
    start = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "redres.experiments.cli",
            "trace",
            "--out",
            str(out),
            "--force",
            *args,
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"redres trace {' '.join(args)} failed: {proc.stderr[-2000:]}")
    # ru_maxrss of the children: the largest over every child so far [KiB]
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    summary = json.loads((out / "summary.json").read_text())
    html = out / "recording.html"
    return {
        "summary": summary,
        "wall_time_s": wall,
        "peak_rss_mb": peak,
        "recording_html_mb": html.stat().st_size / 1e6 if html.exists() else None,
    }


#: A child process that times its own start: importing the command line, and
#: ``redres trace`` from the process's start to the end of its first chunk of ticks
#: (the first progress report, 20 ticks), through the trace command's own code.
_STARTUP = """
import sys, time
started = time.perf_counter()
import redres.experiments.cli as cli
imported = time.perf_counter()
from redres.experiments import trace_job
first = []
report = trace_job.ProgressBar.__call__
def timed(self, t, duration):
    if not first:
        first.append(time.perf_counter())
    return report(self, t, duration)
trace_job.ProgressBar.__call__ = timed
code = cli.main(["trace", "--duration", "0.2", "--no-record", "--out", sys.argv[1], "--force"])
done = time.perf_counter()
print(f"STARTUP {imported - started} {first[0] - started} {done - started} {code}")
"""


def startup_benchmarks(rounds: int) -> dict:
    """``redres trace``'s start-up, in a fresh process each round [s]: importing the
    command line, the command to the end of its first chunk (the description parsed, the
    start posture solved, the diagram built, the first ticks run), and a 0.2 s run's
    whole command (its plots and summary written). Medians over ``rounds``."""
    imports, first, whole = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(rounds):
            proc = subprocess.run(
                [sys.executable, "-c", _STARTUP, str(Path(tmp) / "trace")],
                capture_output=True,
                text=True,
                env={**os.environ, "MPLBACKEND": "Agg"},
            )
            line = [x for x in proc.stdout.splitlines() if x.startswith("STARTUP ")]
            if proc.returncode != 0 or not line:
                raise RuntimeError(f"the start-up benchmark failed: {proc.stderr[-2000:]}")
            a, b, c, code = line[0].split()[1:]
            if int(code) != 0:
                raise RuntimeError(f"redres trace exited {code} in the start-up benchmark")
            imports.append(float(a))
            first.append(float(b))
            whole.append(float(c))
    return {
        "rounds": rounds,
        "cli_import_s": float(np.median(imports)),
        "trace_to_first_chunk_s": float(np.median(first)),
        "trace_0_2_s_command_s": float(np.median(whole)),
    }


def simulation_benchmarks(quick: bool, jobs: int) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        duration = "10" if quick else "60"
        for mode in ("kinematic", "dynamic"):
            r = _trace_in_subprocess(
                ["--duration", duration, "--mode", mode, "--no-record"], tmp / mode
            )
            s = r["summary"]
            out[f"real_time_factor_{mode}"] = {
                "simulated_s": s["duration_s"],
                "wall_s": s["wall_time_s"],
                "real_time_factor": s["real_time_factor"],
            }
        if quick:
            return out
        r = _trace_in_subprocess([], tmp / "full")
        s = r["summary"]
        out["full_length_run"] = {
            "simulated_s": s["duration_s"],
            "wall_s": r["wall_time_s"],
            "simulate_wall_s": s["wall_time_s"],
            "real_time_factor": s["real_time_factor"],
            "peak_rss_mb": r["peak_rss_mb"],
            "recording_html_mb": r["recording_html_mb"],
            "tracking_error_rms_m": s["tracking_error_m"]["rms"],
        }
        start = time.perf_counter()
        proc = subprocess.run(
            [
                sys.executable, "-m", "redres.experiments.cli", "compare", "--jobs", str(jobs),
                "--out", str(tmp / "compare"), "--force",
            ],
            capture_output=True,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )  # fmt: skip
        if proc.returncode != 0:
            raise RuntimeError(f"redres compare failed: {proc.stderr[-2000:]}")
        out["full_comparison"] = {
            "methods": 3,
            "simulated_s_each": Config().simulation.duration,
            "jobs": jobs,
            "wall_s": time.perf_counter() - start,
        }
    return out


def run_bench(out: Path, quick: bool) -> dict:
    """Runs every benchmark; writes ``bench.json`` and ``bench.md`` into ``out``."""
    count, rounds = (40, 8) if quick else (100, 15)
    started = time.perf_counter()
    s = _setup(count)
    benchmarks = {
        **jacobian_derivative_benchmarks(s),
        **measure_benchmarks(s),
        # 20 ticks of simulation per call: a batch is 20 * count ticks (10 s simulated).
        **tick_benchmarks(closed_loop_trajectory(count), s, simulation_ticks=20),
    }
    stats = interleaved(benchmarks, count, rounds)
    jd = {k.split("/", 1)[1]: v for k, v in stats.items() if k.startswith("jacobian_derivative/")}
    analytic = jacobian_derivative_benchmarks(s)
    ad = analytic["jacobian_derivative/autodiff"]
    an = analytic["jacobian_derivative/analytic"]
    n = s.kin.num_joints
    # Correctness of what was timed: the analytic H equals the autodiff one.
    err = max(
        float(
            np.max(np.abs(an(i) - np.moveaxis(ad(i).reshape(6, -1, n)[[3, 4, 5, 0, 1, 2]], -1, 0)))
        )
        for i in range(min(count, 5))
    )
    diffik = stats["diffik_tick"]["median"]
    data = {
        "provenance": provenance(),
        "quick": quick,
        "configurations": count,
        "rounds": rounds,
        "jacobian_derivative_us": jd,
        "measures_us": {
            k.split("/", 1)[1]: v for k, v in stats.items() if k.startswith("measures/")
        },
        "controller_tick_us": stats["controller_tick"],
        "diffik_tick_us": stats["diffik_tick"],
        "controller_tick_random_us": stats["controller_tick_random"],
        "diffik_tick_random_us": stats["diffik_tick_random"],
        "simulation_tick_us": stats["simulation_tick"],
        "pieces_us": {k.split("/", 1)[1]: v for k, v in stats.items() if k.startswith("piece/")},
        "ratio_tick_vs_diffik": stats["controller_tick"]["median"] / diffik,
        "ratio_tick_vs_diffik_random": stats["controller_tick_random"]["median"]
        / stats["diffik_tick_random"]["median"],
        "ratio_simulation_tick_vs_diffik": stats["simulation_tick"]["median"] / diffik,
        "speedup_analytic_vs_autodiff": jd["autodiff"]["median"] / jd["analytic"]["median"],
        "speedup_analytic_vs_central_difference": jd["central_difference"]["median"]
        / jd["analytic"]["median"],
        "analytic_vs_autodiff_max_abs_error": err,
        "diffik_status": str(diffik_benchmark(s)(0).status),
        "warm_start": warm_start_experiment(200 if quick else 400),
    }
    data["osqp_settings"] = osqp_settings(20 if quick else 60, 3 if quick else 6)
    data["simulation"] = simulation_benchmarks(quick, jobs=2)
    from redres.experiments.collision_bench import collision_benchmarks

    data["collision"] = collision_benchmarks(20 if quick else 40, 4 if quick else 8)
    data["startup"] = startup_benchmarks(3 if quick else 5)
    # The peers users would weigh, each beside our TaskQp tick on the same states
    # (experiments.peers_bench; issue 24).
    data["peers"] = peers_bench.bench_section(quick)
    # drive against robot-sim over memq and UDP at 200 Hz and 1 kHz (issue 33 section 5).
    data["bus"] = bus_bench.bus_section(quick)
    data["precision"] = bench_precision.precision_section(quick)
    data["bench_wall_s"] = time.perf_counter() - started
    write_json(out / "bench.json", data)
    atomic_write_text(out / "bench.md", benchmarks_markdown(data))
    return data


def run_bus_bench(out: Path, quick: bool) -> dict:
    """``redres bench --only bus``: the bus section alone (``bus_bench.bus_section``)
    with its own provenance; writes ``bench_bus.json`` and ``bench_bus.md`` into
    ``out``."""
    started = time.perf_counter()
    data = {"provenance": provenance(), "quick": quick, "bus": bus_bench.bus_section(quick)}
    data["bench_wall_s"] = time.perf_counter() - started
    write_json(out / "bench_bus.json", data)
    atomic_write_text(out / "bench_bus.md", bus_markdown(data))
    return data


def bus_markdown(bus: dict) -> str:
    """bench_bus.md: the table of a ``redres bench --only bus`` JSON."""
    return "# The bus\n\n" + bus_bench.bus_table(bus["bus"], bus["provenance"])


def _row(name: str, st: dict) -> str:
    return f"| {name} | {st['median']:.1f} | {st['p10']:.1f} | {st['p90']:.1f} |"


def bench_table(data: dict) -> str:
    """bench.md: every figure of bench.json as tables."""
    lines = _provenance_lines(data)
    lines += _per_call_rows(data)
    lines += _tick_pieces_rows(data)
    lines += _ratio_bullets(data)
    lines += _osqp_rows(data)
    lines += _simulation_rows(data)
    if "collision" in data:
        from redres.experiments.collision_bench import collision_table

        lines += collision_table(data["collision"])
    return "\n".join(lines) + "\n"


def _provenance_lines(data: dict) -> list[str]:
    p = data["provenance"]
    v = p["versions"]
    return [
        f"Measured {p['date']} at commit {p['commit'][:10]}{' (dirty)' if p['dirty'] else ''} "
        f"on {p['machine']['cpu_count']} cores "
        f"({p['machine'].get('cpu_model') or p['machine']['processor']}), Python "
        f"{v['python']}, Drake {v['drake']}, numpy {v['numpy']}, numba {v['numba']}; "
        f"{data['configurations']} PR2 configurations x {data['rounds']} interleaved rounds"
        + (" (--quick)" if data["quick"] else "")
        + ".",
        "",
    ]


def _per_call_rows(data: dict) -> list[str]:
    lines = ["| per call [us] | median | p10 | p90 |", "|---|---|---|---|"]
    for k, val in data["jacobian_derivative_us"].items():
        lines.append(_row(f"dJ/dq: {k}", val))
    for k, val in data["measures_us"].items():
        lines.append(_row(f"measures: {k}", val))
    lines += [
        _row("controller tick, closed-loop configurations", data["controller_tick_us"]),
        _row("Drake DoDifferentialInverseKinematics, same configurations", data["diffik_tick_us"]),
        _row("controller tick, random configurations", data["controller_tick_random_us"]),
        _row("Drake DoDifferentialInverseKinematics, same", data["diffik_tick_random_us"]),
        _row("closed-loop kinematic simulation, per control tick", data["simulation_tick_us"]),
    ]
    return lines


#: The pieces of a closed-loop tick that bench.json times alone.
_PIECES = {
    "the evaluator's task state (kinematics, measures, gradients; compiled)": "task_state",
    "the measures vector it logs": "measures_vector",
    "the QP: pieces' rows, coefficient updates, OSQP through Drake, status": "qp",
    "the Lissajous reference": "reference",
}


def _tick_pieces_rows(data: dict) -> list[str]:
    pieces = data["pieces_us"]
    tick = data["simulation_tick_us"]["median"]
    rest = tick - sum(pieces[k]["median"] for k in _PIECES.values())
    lines = [
        "",
        "Where the time of a closed-loop tick goes (medians of each piece alone, same run;"
        " the rest is the simulation tick minus the pieces: Drake's simulator, the loggers,"
        " the calls between C++ and the Python systems):",
        "",
        "| piece | per tick [us] | share |",
        "|---|---|---|",
    ]
    for what, key in _PIECES.items():
        median = pieces[key]["median"]
        lines.append(f"| {what} | {median:.1f} | {100 * median / tick:.0f} % |")
    lines.append(f"| the rest | {rest:.1f} | {100 * rest / tick:.0f} % |")
    lines.append(f"| **closed-loop simulation tick** | **{tick:.1f}** | 100 % |")
    return lines


def _ratio_bullets(data: dict) -> list[str]:
    ws = data["warm_start"]
    lines = [
        "",
        f"* controller tick / DiffIK: **{data['ratio_tick_vs_diffik']:.2f}x** on consecutive "
        f"ticks of the closed loop, {data['ratio_tick_vs_diffik_random']:.2f}x on random "
        "configurations (a tick: the evaluator's task state -- kinematics, measures, "
        "gradients -- and the QP's update, OSQP and the command)",
        f"* simulation tick / DiffIK: **{data['ratio_simulation_tick_vs_diffik']:.2f}x**",
        f"* analytic dJ/dq vs AutoDiffXd: **{data['speedup_analytic_vs_autodiff']:.1f}x** "
        "faster; vs central differences "
        f"{data['speedup_analytic_vs_central_difference']:.1f}x; max |analytic - autodiff| = "
        f"{data['analytic_vs_autodiff_max_abs_error']:.1e}",
        "* OSQP warm start (closed loop, "
        f"{ws['scaling_1_from_zero']['ticks']} ticks, termination checked every iteration): "
        + "; ".join(
            f"scaling {sc}: {ws[f'scaling_{sc}_from_previous_solution']['mean_iterations']:.1f}"
            f" iterations per tick from the previous solution, "
            f"{ws[f'scaling_{sc}_from_zero']['mean_iterations']:.1f} from zero"
            for sc in (1, 10)
        ),
    ]
    if "startup" in data:
        st = data["startup"]
        lines.append(
            f"* start-up of `redres trace` (fresh processes, median of {st['rounds']}): "
            f"importing the command line {st['cli_import_s']:.2f} s, the command to the end "
            f"of its first chunk of ticks {st['trace_to_first_chunk_s']:.2f} s, a 0.2 s "
            f"run's whole command {st['trace_0_2_s_command_s']:.2f} s"
        )
    return lines


def _osqp_rows(data: dict) -> list[str]:
    lines = [
        "",
        "OSQP settings along consecutive closed-loop ticks (warm-started), the command "
        "against a QP solved to 1e-10:",
        "",
        "| OSQP eps | polishing | scaling | check every | tick median [us] | mean iterations "
        "| max command deviation [rad/s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for o in data["osqp_settings"]:
        lines.append(
            f"| {o['eps_abs']:g} | {o['polishing']} | {o['scaling']} | "
            f"{o.get('check_termination', 25)} | "
            f"{o['controller_tick_us']['median']:.1f} | {o['mean_iterations']:.1f} | "
            f"{o['max_command_deviation_rad_s']:.1e} |"
        )
    return lines


def _simulation_rows(data: dict) -> list[str]:
    sim = data["simulation"]
    lines = ["", "| simulation | figure |", "|---|---|"]
    for mode in ("kinematic", "dynamic"):
        r = sim[f"real_time_factor_{mode}"]
        lines.append(
            f"| real-time factor, {mode} ({r['simulated_s']:g} s trace) | "
            f"{r['real_time_factor']:.1f}x |"
        )
    if "full_length_run" in sim:
        f = sim["full_length_run"]
        lines += [
            f"| full-length run ({f['simulated_s']:g} s, recorded): wall of the command [s] "
            f"| {f['wall_s']:.1f} |",
            f"| full-length run: real-time factor of the simulation "
            f"| {f['real_time_factor']:.1f}x |",
            f"| full-length run: peak resident memory [MB] | {f['peak_rss_mb']:.0f} |",
            f"| full-length run: recording.html [MB] | {f['recording_html_mb']:.1f} |",
        ]
    if "full_comparison" in sim:
        c = sim["full_comparison"]
        lines.append(
            f"| full comparison, 3 methods x {c['simulated_s_each']:g} s, {c['jobs']} jobs: "
            f"wall [s] | {c['wall_s']:.1f} |"
        )
    return lines


def benchmarks_markdown(data: dict, bus: dict | None = None) -> str:
    """docs/benchmarks.md: what is measured and how, the targets against their figures,
    then every table of bench.md -- every number from ``data`` (bench.json); the bus
    section from ``bus`` (a ``redres bench --only bus`` JSON, bench_bus.json) when
    given, else from ``data``'s own when it has one."""
    sim = data["simulation"]
    lines = [
        "# Benchmarks",
        "",
        "How fast redres is, measured by `redres bench` against baselines measured **in the "
        "same process and run**: Drake's own C++ `DoDifferentialInverseKinematics` for the "
        "controller tick and the closed-loop simulation, Drake's `AutoDiffXd` plant (and "
        "central differences) for dJ/dq. The machines here are shared and noisy, so every "
        "timing is the per-call time over a batch of the same PR2 configurations, the "
        "batches of all benchmarks interleaved over rounds, reported as {median, p10, p90}; "
        "the ratios are ratios of medians from one run. This page is generated from "
        "[bench.json](bench.json) (`benchmarks_markdown` in `experiments/bench.py`)"
        + (
            ", the bus section from [bench_bus.json](bench_bus.json), measured on its own"
            if bus is not None
            else ""
        )
        + ".",
        "",
        "Rerun: `.venv/bin/redres bench --out results/bench` (`--quick`: fewer rounds, no "
        "full-length runs)"
        + (
            "; the bus alone: `.venv/bin/redres bench --only bus` (bench_bus.json; the page "
            "again: `python -m redres.experiments.bench --write` with both JSON files in "
            "docs/)"
            if bus is not None
            else ""
        )
        + ".",
        "",
        "## Against the targets",
        "",
        "| target | measured |",
        "| --- | --- |",
        f"| controller tick at most 1.0x Drake's DiffIK (at least 1.1x) | "
        f"{data['ratio_tick_vs_diffik']:.2f}x on consecutive closed-loop ticks "
        f"({data['controller_tick_us']['median']:.1f} us against "
        f"{data['diffik_tick_us']['median']:.1f} us); {data['ratio_tick_vs_diffik_random']:.2f}x "
        f"on random configurations ({data['controller_tick_random_us']['median']:.1f} us against "
        f"{data['diffik_tick_random_us']['median']:.1f} us) |",
        f"| closed-loop simulation tick at most 1.3x DiffIK (at least 1.6x) | "
        f"{data['ratio_simulation_tick_vs_diffik']:.2f}x "
        f"({data['simulation_tick_us']['median']:.1f} us per control tick) |",
        f"| analytic dJ/dq against the AutoDiffXd Jacobian | "
        f"{data['speedup_analytic_vs_autodiff']:.1f}x faster |",
    ]
    if "full_length_run" in sim:
        f = sim["full_length_run"]
        lines.append(
            f"| a full-length kinematic run at least 35x real time | "
            f"{f['real_time_factor']:.1f}x (recorded; the simulation's own wall time "
            f"{f['simulate_wall_s']:.1f} s, the whole command {f['wall_s']:.1f} s) |"
        )
    if "full_comparison" in sim:
        c = sim["full_comparison"]
        lines.append(
            f"| the full 3-method comparison (3 x {c['simulated_s_each']:g} s, 2 workers) in at "
            f"most 40 s | {c['wall_s']:.1f} s (the whole `redres compare` command, Dask cluster "
            "included) |"
        )
    if "startup" in data:
        st = data["startup"]
        lines.append(
            f"| start-up of `redres trace`, measured (fresh processes, median of {st['rounds']}) "
            f"| the command to its first chunk of ticks {st['trace_to_first_chunk_s']:.2f} s, of "
            f"which importing the command line {st['cli_import_s']:.2f} s |"
        )
    if "collision" in data:  # issue 22's target (experiments.collision_bench)
        from redres.experiments.collision_bench import collision_target_rows

        lines += collision_target_rows(data["collision"])
    lines += [
        "",
        'Where the controller tick\'s time goes: the table "where the time goes" below. The '
        "QP piece is pybind calls into Drake (the pieces' rows written into the stacked "
        "constraint, its and the cost's `UpdateCoefficients`, `OsqpSolver.Solve`, reading "
        "the result) and OSQP itself, which Drake's `OsqpSolver` sets up anew on every call "
        "(a new workspace: scaling, factorisation); DiffIK does the same work in C++ without "
        "the Python calls between the pieces.",
        "",
        "What stands between the simulation tick and 1.6x (measured by hand on 2026-12-18 "
        "on an AMD EPYC, Zen 1, 2 cores, the machine otherwise idle; not rerun by this "
        "command). The ratio depends on the CPU: the code of a5435b1, 1.64x to 1.78x DiffIK "
        "on the machine of 2026-12-15, was 2.05x to 2.15x on this one (DiffIK, compiled, "
        "2.3x slower here; our Python pieces 2.9x). At 7e7b5e2 the tick crosses between "
        "C++ and Python less and runs less Python (OSQP's options set on the program once; "
        "the solution's finiteness check, the clamp and the report in one compiled pass; "
        "the task state's kernel writing into arrays made by the caller; the contact frame "
        "in one compiled call; the measures vector in scalar arithmetic), the commands equal "
        "to the bit: old and new code alternated three times in fresh processes, simulation "
        "tick 313.7 / 343.3 / 341.9 us (2.05x / 2.15x / 2.15x) before, 281.3 / 279.7 / "
        "293.3 us (1.80x / 1.75x / 1.83x) after; controller tick 1.13x to 1.16x before, "
        "0.95x after. What is left, measured the same way: (1) the diagram with every "
        "piece's arithmetic replaced by a constant result -- the four Python systems still "
        "called, the six loggers, Drake's simulator -- ticks in 66 us, 0.51x DiffIK (49 us, "
        "0.38x, without the loggers); (2) Drake's path to OSQP alone -- the constraint's and "
        "the cost's `UpdateCoefficients`, `OsqpSolver.Solve`, the result read back -- takes "
        "about 50 us, 0.38x: the two together are 0.88x before any arithmetic of ours; "
        "(3) the pieces alone add 118 us (task state 23, measures vector 6, QP 85, reference "
        "4) and cost about 60 us more in the loop than alone (each call after a solve or a "
        "callback runs colder). 1.6x needs about 40 us less a tick here: that is the "
        "per-tick work of Drake's program parsing and OSQP's setup, which a QP solved "
        "through `MathematicalProgram` pays on every call, and of the Python systems the "
        "guide's diagram keeps apart. Checked again on 2026-12-19 (the same CPU model, a "
        "busier host: DiffIK 168 to 183 us): the two pieces of Python a tick could still "
        "shed inside that diagram -- the measures vector (into compiled code) and OSQP's "
        "iteration count (read through `get_solver_details`, 5.3 us a call) -- replaced "
        "by constants take the simulation tick from 1.92x-1.94x to 1.78x-1.81x DiffIK "
        "(19 to 27 us a tick), not to 1.6x; in a loop of an `Integrator` and two trivial "
        "Python systems (2.6 us a tick without them), a discrete update's callback costs "
        "5 us, its `set_value` 3.3 us, an input's `Eval` that calls a Python output 7 us: "
        "the crossings a tick makes are pydrake's price, paid per call.",
        "",
        "## Results",
        "",
        bench_table(data),
    ]
    if "peers" in data:
        lines += [
            "",
            "## Peers, each call as its users pay it (experiments/peers_bench.py)",
            "",
            peers_bench.peers_table(data["peers"]),
        ]
    if "precision" in data:
        lines += ["", "## Precision with and without active rows (experiments/bench_precision.py)"]
        lines += ["", bench_precision.precision_table(data["precision"])]
    if bus is not None:
        section, measured = bus["bus"], bus["provenance"]
    else:
        section, measured = data.get("bus"), None
    if section is not None:
        lines += [
            "",
            "## The bus",
            "",
            bus_bench.bus_table(section, measured),
        ]
    return "\n".join(lines)


def benchmarks_page(docs: Path) -> str:
    """docs/benchmarks.md from the JSON committed in ``docs``: bench.json, and
    bench_bus.json when it is there."""
    data = json.loads((docs / "bench.json").read_text())
    bus_path = docs / "bench_bus.json"
    bus = json.loads(bus_path.read_text()) if bus_path.is_file() else None
    return benchmarks_markdown(data, bus)


#: The lines of docs/howto/real_arm.md between which the bus's measured sentence sits.
BUS_SENTENCE_MARKERS = ("<!-- bus-latency -->", "<!-- /bus-latency -->")


def bus_sentence_page(docs: Path) -> str:
    """docs/howto/real_arm.md with the sentence of the bus's measured figures
    (``bus_bench.bus_sentence`` of bench_bus.json, or of bench.json's section) between
    ``BUS_SENTENCE_MARKERS`` (ValueError without them, once each)."""
    bus_path = docs / "bench_bus.json"
    data = json.loads((bus_path if bus_path.is_file() else docs / "bench.json").read_text())
    page = docs / "howto" / "real_arm.md"
    text = page.read_text()
    begin, end = BUS_SENTENCE_MARKERS
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i or text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"{page}: needs one line {begin} and, after it, one line {end}")
    sentence = bus_bench.bus_sentence(data, "../benchmarks.md#the-bus")
    return text[: i + len(begin)] + "\n" + sentence + "\n" + text[j:]


def main(argv: list[str] | None = None) -> int:
    """``python -m redres.experiments.bench [--docs DIR] [--write]``: prints (or writes)
    the benchmarks page and real_arm.md's sentence from the JSON in ``--docs``."""
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.bench")
    parser.add_argument("--docs", type=Path, default=Path("docs"), help="the JSON's folder")
    parser.add_argument(
        "--write", action="store_true",
        help="write DOCS/benchmarks.md and the sentence in DOCS/howto/real_arm.md",
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        page = benchmarks_page(args.docs)
        real_arm = bus_sentence_page(args.docs)
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.write:
        atomic_write_text(args.docs / "benchmarks.md", page)
        atomic_write_text(args.docs / "howto" / "real_arm.md", real_arm)
    else:
        print(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
