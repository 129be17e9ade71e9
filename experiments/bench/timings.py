"""``redres bench``'s timings: how fast, measured against baselines in the same process
and run.

Every per-call timing is the time of one benchmark over a batch of the same random PR2
configurations; batches of all benchmarks are interleaved over rounds (``timing``), so
that the machine's noise hits them alike, and each figure is {median, p10, p90} over the
batches, in microseconds. Ratios are ratios of medians measured in the same run.

Baselines: Drake's own ``DoDifferentialInverseKinematics`` (C++; it builds and solves a
small OSQP problem per call) on the same plant, frame and configurations, and Drake's
``AutoDiffXd`` plant for dJ/dq. The closed-loop simulation's time per control tick is
measured in the same interleaved rounds as DiffIK.
"""

from __future__ import annotations

import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.multibody.tree import JacobianWrtVariable

from redres.diagrams.config import Config
from redres.experiments.bench.loops import (
    BenchSetup,
    ClosedLoop,
    closed_loop_trajectory,
    controller_tick,
    diffik_benchmark,
    random_setup,
)
from redres.experiments.bench.size import BenchSize
from redres.experiments.bench.timing import interleaved
from redres.systems import _fast_kernels
from redres.systems import measures as m
from redres.systems.kinematics import ArmKinematics
from redres.systems.lissajous_reference import lissajous_point, lissajous_vector
from redres.systems.measure_evaluator import measure_vector
from redres.systems.qp_controller import TaskQp, status_index
from redres.systems.task_state import evaluate_task_state

__all__ = [
    "osqp_settings",
    "simulation_benchmarks",
    "startup_benchmarks",
    "timings_section",
    "warm_start_experiment",
]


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
            ad_context,
            JacobianWrtVariable.kV,
            ad_frame,
            p_ET_ad,
            ad_plant.world_frame(),
            ad_plant.world_frame(),
        )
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


def tick_benchmarks(
    trajectory: BenchSetup, random: BenchSetup, simulation_ticks: int
) -> dict[str, Callable[[int], object]]:
    """The controller tick and Drake's DiffIK on the same configurations: consecutive
    ticks of the closed loop (the controller warm-starts OSQP from the previous tick, as
    in a run) and random ones; and the closed-loop simulation per tick."""
    return {
        "controller_tick": controller_tick(trajectory),
        "diffik_tick": diffik_benchmark(trajectory),
        "controller_tick_random": controller_tick(random),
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
            base.solver,
            eps_abs=eps,
            eps_rel=eps,
            polishing=polishing,
            scaling=scaling,
            check_termination=check,
            max_iter=max(base.solver.max_iter, 20000 if check == 1 else 0),
        )
        return TaskQp(s.kin, dataclasses.replace(base, solver=settings))

    tight = solver(1e-10, True, 10)
    exact = [tight.solve(st)[0] for st in states]
    solvers = {st: solver(*st) for st in OSQP_SETTINGS}
    stats = interleaved({st: controller_tick(s, qp) for st, qp in solvers.items()}, count, rounds)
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
from redres.experiments.progress import TraceProgress
first = []
report = TraceProgress.__call__
def timed(self, t, duration):
    if not first:
        first.append(time.perf_counter())
    return report(self, t, duration)
TraceProgress.__call__ = timed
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


def simulation_benchmarks(size: BenchSize, jobs: int) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        duration = f"{size.simulation_s:g}"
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
        if size.quick:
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
                sys.executable,
                "-m",
                "redres.experiments.cli",
                "compare",
                "--jobs",
                str(jobs),
                "--out",
                str(tmp / "compare"),
                "--force",
            ],
            capture_output=True,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        if proc.returncode != 0:
            raise RuntimeError(f"redres compare failed: {proc.stderr[-2000:]}")
        out["full_comparison"] = {
            "methods": 3,
            "simulated_s_each": Config().simulation.duration,
            "jobs": jobs,
            "wall_s": time.perf_counter() - start,
        }
    return out


def timings_section(size: BenchSize) -> dict:
    """bench.json's per-call figures: dJ/dq, the measures, the controller's and the
    simulation's tick against DiffIK's, the tick's pieces, and OSQP's warm start."""
    count, rounds = size.states, size.rounds
    s = random_setup(count)
    benchmarks = {
        **jacobian_derivative_benchmarks(s),
        **measure_benchmarks(s),
        # 20 ticks of simulation per call: a batch is 20 * count ticks.
        **tick_benchmarks(closed_loop_trajectory(count), s, simulation_ticks=20),
    }
    stats = interleaved(benchmarks, count, rounds)

    def group(prefix: str) -> dict:
        return {k.split("/", 1)[1]: v for k, v in stats.items() if k.startswith(prefix)}

    jd = group("jacobian_derivative/")
    diffik = stats["diffik_tick"]["median"]
    return {
        "quick": size.quick,
        "configurations": count,
        "rounds": rounds,
        "jacobian_derivative_us": jd,
        "measures_us": group("measures/"),
        "controller_tick_us": stats["controller_tick"],
        "diffik_tick_us": stats["diffik_tick"],
        "controller_tick_random_us": stats["controller_tick_random"],
        "diffik_tick_random_us": stats["diffik_tick_random"],
        "simulation_tick_us": stats["simulation_tick"],
        "pieces_us": group("piece/"),
        "ratio_tick_vs_diffik": stats["controller_tick"]["median"] / diffik,
        "ratio_tick_vs_diffik_random": stats["controller_tick_random"]["median"]
        / stats["diffik_tick_random"]["median"],
        "ratio_simulation_tick_vs_diffik": stats["simulation_tick"]["median"] / diffik,
        "speedup_analytic_vs_autodiff": jd["autodiff"]["median"] / jd["analytic"]["median"],
        "speedup_analytic_vs_central_difference": jd["central_difference"]["median"]
        / jd["analytic"]["median"],
        "analytic_vs_autodiff_max_abs_error": _analytic_vs_autodiff(s, min(count, 5)),
        "diffik_status": str(diffik_benchmark(s)(0).status),
        "warm_start": warm_start_experiment(size.warm_start_ticks),
    }


def _analytic_vs_autodiff(s: BenchSetup, count: int) -> float:
    """What was timed is right: the largest difference between the analytic dJ/dq and
    the AutoDiffXd one over the first ``count`` configurations."""
    benchmarks = jacobian_derivative_benchmarks(s)
    ad = benchmarks["jacobian_derivative/autodiff"]
    an = benchmarks["jacobian_derivative/analytic"]
    n = s.kin.num_joints
    return max(
        float(
            np.max(np.abs(an(i) - np.moveaxis(ad(i).reshape(6, -1, n)[[3, 4, 5, 0, 1, 2]], -1, 0)))
        )
        for i in range(count)
    )
