"""``redres bench``: how fast, measured against baselines in the same process and run.

Every timing is the per-call time of one benchmark over a batch of the same random PR2
configurations; batches of all benchmarks are interleaved over rounds, so that the
machine's noise hits them alike, and each figure is {median, p10, p90} over the
batches, in microseconds. The ratios (``ratio_tick_vs_diffik``,
``speedup_analytic_vs_autodiff``) are ratios of medians measured in the same run.

Baselines: Drake's own ``DoDifferentialInverseKinematics`` (C++; it builds and solves a
small OSQP problem per call) on the same plant, frame and configurations, and Drake's
``AutoDiffXd`` plant for dJ/dq.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from diagrams.config import Config
from diagrams.outputs import atomic_write_text, write_json

__all__ = ["run_bench"]


def _stats(samples: list[float]) -> dict:
    a = np.asarray(samples, dtype=float)
    return {
        "median": float(np.median(a)),
        "p10": float(np.percentile(a, 10)),
        "p90": float(np.percentile(a, 90)),
        "samples": int(a.size),
    }


def _interleaved(benchmarks: dict[str, Callable[[int], object]], count: int, rounds: int):
    """``{name: stats}``: per-call microseconds over ``count`` configurations, batches of
    all benchmarks interleaved over ``rounds``."""
    for f in benchmarks.values():  # warm up (compilation, caches)
        for i in range(min(count, 5)):
            f(i)
    samples: dict[str, list[float]] = {name: [] for name in benchmarks}
    for _ in range(rounds):
        for name, f in benchmarks.items():
            start = time.perf_counter()
            for i in range(count):
                f(i)
            samples[name].append((time.perf_counter() - start) / count * 1e6)
    return {name: _stats(s) for name, s in samples.items()}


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


def kernel_benchmarks(count: int, rounds: int, seed: int = 0) -> dict:
    """Kinematics, measures, the controller tick and Drake's DiffIK, interleaved."""
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
    from pydrake.math import RigidTransform
    from pydrake.multibody.inverse_kinematics import (
        DifferentialInverseKinematicsParameters,
        DoDifferentialInverseKinematics,
    )
    from pydrake.multibody.tree import JacobianWrtVariable

    from diagrams.tracing import controller_parameters, lissajous_parameters
    from systems import measures as m
    from systems.kinematics import ArmKinematics
    from systems.lissajous_reference import lissajous_point
    from systems.qp_controller import TaskQpSolver

    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    plant = kin.plant
    rng = np.random.default_rng(seed)
    q0 = np.asarray(config.arm.initial_positions)
    # Configurations the controller meets: around the start posture, within the limits.
    qs = np.clip(
        q0 + 0.3 * rng.normal(size=(count, kin.num_joints)),
        np.maximum(kin.position_lower_limits, -np.pi) + 0.05,
        np.minimum(kin.position_upper_limits, np.pi) - 0.05,
    )
    _, v_WC, R_WC = lissajous_point(0.0, lissajous_parameters(config), config.X_WP)
    x_C, z_C = R_WC[:, 0].copy(), R_WC[:, 2].copy()
    results = [kin.evaluate(q) for q in qs]
    p_WCs = [r.p_WT + np.array([1e-3, -5e-4, 2e-4]) for r in results]
    Js = [r.J for r in results]
    Hs = [r.H for r in results]
    z_Ts = [r.R_WT[:, 2].copy() for r in results]
    fixed, axes, precedes = kin.compiled_chain()

    # dJ/dq three ways.
    from systems import _fast_kernels

    def analytic(i):
        X, J = _fast_kernels.forward_kinematics(fixed, axes, qs[i])
        return _fast_kernels.jacobian_derivative(J, precedes)

    ad_plant = plant.ToAutoDiffXd()
    ad_context = ad_plant.CreateDefaultContext()
    ad_frame = ad_plant.GetFrameByName(config.arm.end_effector_frame)
    from pydrake.autodiffutils import AutoDiffXd

    p_ET_ad = np.array([AutoDiffXd(float(x)) for x in config.X_ET.translation()])

    def autodiff(i):
        ad_plant.SetPositions(ad_context, InitializeAutoDiff(qs[i]).reshape(-1))
        W = ad_plant.world_frame()
        Jv = ad_plant.CalcJacobianSpatialVelocity(
            ad_context, JacobianWrtVariable.kV, ad_frame, p_ET_ad, W, W
        )
        return ExtractGradient(Jv.reshape(-1, 1))

    d_context = plant.CreateDefaultContext()
    frame_E = kin.end_effector_frame
    p_ET = config.X_ET.translation()
    h = 1e-6

    def jac(q):
        plant.SetPositions(d_context, q)
        W = plant.world_frame()
        return plant.CalcJacobianSpatialVelocity(
            d_context, JacobianWrtVariable.kV, frame_E, p_ET, W, W
        )

    def central(i):
        q = qs[i]
        H = np.empty((q.size, 6, q.size))
        for k in range(q.size):
            dq = np.zeros(q.size)
            dq[k] = h
            H[k] = (jac(q + dq) - jac(q - dq)) / (2 * h)
        return H

    # The measures of one tick.
    measure_benchmarks = {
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
        "all_of_one_tick_numba": lambda i: m.evaluate_task_measures(
            Js[i], Hs[i], x_C, z_C, z_Ts[i]
        ),
        "all_of_one_tick_numpy_svd": lambda i: m.evaluate_task_measures_svd(
            Js[i], Hs[i], x_C, z_C, z_Ts[i]
        ),
        "kinematics_and_all_measures_one_call": lambda i: _fast_kernels.tick_kernel(
            fixed, axes, precedes, qs[i], R_WC
        ),
    }

    # The controller tick, inputs given, a new q every call (no memo hit).
    params = controller_parameters(config)
    qp = TaskQpSolver(kin, params)

    def tick(i):
        return qp.solve(qs[i], p_WCs[i], v_WC, R_WC)

    # Drake's differential IK on the same plant, frame and configurations: track the
    # same tool-tip displacement (as a pose of E), with the same limits and time step.
    diffik_params = DifferentialInverseKinematicsParameters(
        plant.num_positions(), plant.num_velocities()
    )
    diffik_params.set_time_step(config.control_period)
    diffik_params.set_joint_position_limits((kin.position_lower_limits, kin.position_upper_limits))
    diffik_params.set_joint_velocity_limits((-kin.velocity_limits, kin.velocity_limits))
    diffik_context = plant.CreateDefaultContext()
    X_ET_inv = config.X_ET.inverse()
    targets = [
        RigidTransform(r.X_WT.rotation(), p) @ X_ET_inv for r, p in zip(results, p_WCs, strict=True)
    ]

    def diffik(i):
        plant.SetPositions(diffik_context, qs[i])
        return DoDifferentialInverseKinematics(
            plant, diffik_context, targets[i], frame_E, diffik_params
        )

    benchmarks = {
        "jacobian_derivative/analytic": analytic,
        "jacobian_derivative/analytic_numpy_vectorised": lambda i: _numpy_jacobian_derivative(
            Js[i], precedes
        ),
        "jacobian_derivative/autodiff": autodiff,
        "jacobian_derivative/central_difference": central,
        **{f"measures/{k}": f for k, f in measure_benchmarks.items()},
        "controller_tick": tick,
        "diffik_tick": diffik,
    }
    stats = _interleaved(benchmarks, count, rounds)
    # Correctness of what was timed: the analytic H equals the autodiff one.
    err = max(
        float(
            np.max(
                np.abs(
                    analytic(i)
                    - np.moveaxis(
                        autodiff(i).reshape(6, -1, kin.num_joints)[[3, 4, 5, 0, 1, 2]], -1, 0
                    )
                )
            )
        )
        for i in range(min(count, 5))
    )
    return {
        "stats": stats,
        "analytic_vs_autodiff_max_abs_error": err,
        "diffik_status": str(diffik(0).status),
    }


def osqp_settings(count: int, rounds: int) -> list[dict]:
    """The controller tick under OSQP settings, and how far its command moves from a
    tightly solved QP."""
    from diagrams.tracing import controller_parameters, lissajous_parameters
    from systems.kinematics import ArmKinematics
    from systems.lissajous_reference import lissajous_point
    from systems.qp_controller import TaskQpSolver

    config = Config()
    kin = ArmKinematics.from_file(config.model_path, config.arm.end_effector_frame, config.X_ET)
    rng = np.random.default_rng(1)
    q0 = np.asarray(config.arm.initial_positions)
    qs = q0 + 0.05 * rng.normal(size=(count, kin.num_joints))
    _, v_WC, R_WC = lissajous_point(0.0, lissajous_parameters(config), config.X_WP)
    p = [kin.evaluate(q).p_WT + np.array([1e-3, 0, 0]) for q in qs]
    base = controller_parameters(config)
    import dataclasses

    tight = TaskQpSolver(kin, dataclasses.replace(base, eps_abs=1e-10, eps_rel=1e-10))
    exact = [tight.solve(qs[i], p[i], v_WC, R_WC)[0] for i in range(count)]
    settings = [(eps, polishing) for eps in (1e-4, 1e-6, 1e-8) for polishing in (True, False)]
    solvers = {
        s: TaskQpSolver(kin, dataclasses.replace(base, eps_abs=s[0], eps_rel=s[0], polishing=s[1]))
        for s in settings
    }
    stats = _interleaved(
        {s: (lambda i, qp=qp: qp.solve(qs[i], p[i], v_WC, R_WC)) for s, qp in solvers.items()},
        count,
        rounds,
    )
    out = []
    for (eps, polishing), qp in solvers.items():
        solved = [qp.solve(qs[i], p[i], v_WC, R_WC) for i in range(count)]
        out.append(
            {
                "eps_abs": eps,
                "eps_rel": eps,
                "polishing": polishing,
                "controller_tick_us": stats[(eps, polishing)],
                "max_command_deviation_rad_s": max(
                    float(np.max(np.abs(qd - e))) for (qd, _), e in zip(solved, exact, strict=True)
                ),
                "mean_iterations": float(np.mean([st[9] for _, st in solved])),
            }
        )
    return out


def _trace_in_subprocess(args: list[str], out: Path) -> dict:
    """Runs ``redres trace`` in a child process; returns its summary, wall time, peak
    resident memory and the recording's size."""
    start = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run(
        [sys.executable, "-m", "diagrams.cli", "trace", "--out", str(out), "--force", *args],
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"redres trace {' '.join(args)} failed: {proc.stderr[-2000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    summary = json.loads((out / "summary.json").read_text())
    html = out / "recording.html"
    return {
        "summary": summary,
        "wall_time_s": wall,
        # ru_maxrss of children is the largest over all children so far [KiB]
        "peak_rss_mb": max(after, before) / 1024.0,
        "recording_html_mb": html.stat().st_size / 1e6 if html.exists() else None,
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
        out["full_length_run"] = {
            "simulated_s": r["summary"]["duration_s"],
            "wall_s": r["wall_time_s"],
            "peak_rss_mb": r["peak_rss_mb"],
            "recording_html_mb": r["recording_html_mb"],
            "tracking_error_rms_m": r["summary"]["tracking_error_m"]["rms"],
        }
        start = time.perf_counter()
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "diagrams.cli",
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
            "simulated_s_each": 628.3,
            "jobs": jobs,
            "wall_s": time.perf_counter() - start,
        }
    return out


def run_bench(out: Path, quick: bool) -> dict:
    """Runs every benchmark; writes ``bench.json`` and ``bench.md`` into ``out``."""
    count, rounds = (40, 8) if quick else (100, 15)
    started = time.perf_counter()
    kernels = kernel_benchmarks(count, rounds)
    s = kernels["stats"]
    jd = {k.split("/", 1)[1]: v for k, v in s.items() if k.startswith("jacobian_derivative/")}
    data = {
        "machine": {
            "cpu_count": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "drake": _drake_version(),
            "numpy": np.__version__,
            "platform": platform.platform(),
        },
        "quick": quick,
        "configurations": count,
        "rounds": rounds,
        "jacobian_derivative_us": jd,
        "measures_us": {k.split("/", 1)[1]: v for k, v in s.items() if k.startswith("measures/")},
        "controller_tick_us": s["controller_tick"],
        "diffik_tick_us": s["diffik_tick"],
        "ratio_tick_vs_diffik": s["controller_tick"]["median"] / s["diffik_tick"]["median"],
        "speedup_analytic_vs_autodiff": jd["autodiff"]["median"] / jd["analytic"]["median"],
        "speedup_analytic_vs_central_difference": jd["central_difference"]["median"]
        / jd["analytic"]["median"],
        "analytic_vs_autodiff_max_abs_error": kernels["analytic_vs_autodiff_max_abs_error"],
        "diffik_status": kernels["diffik_status"],
    }
    data["osqp_settings"] = osqp_settings(20 if quick else 60, 3 if quick else 6)
    data["simulation"] = simulation_benchmarks(quick, jobs=2)
    data["bench_wall_s"] = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "bench.json", data)
    atomic_write_text(out / "bench.md", bench_table(data))
    return data


def _drake_version() -> str:
    try:
        from importlib.metadata import version

        return version("drake")
    except Exception:
        return "unknown"


def _row(name: str, st: dict) -> str:
    return f"| {name} | {st['median']:.1f} | {st['p10']:.1f} | {st['p90']:.1f} |"


def bench_table(data: dict) -> str:
    lines = [
        f"Measured {time.strftime('%Y-%m-%d')} on {data['machine']['cpu_count']} cores, "
        f"Python {data['machine']['python']}, Drake {data['machine']['drake']}; "
        f"{data['configurations']} PR2 configurations x {data['rounds']} interleaved rounds"
        + (" (--quick)" if data["quick"] else "")
        + ".",
        "",
        "| per call [us] | median | p10 | p90 |",
        "|---|---|---|---|",
    ]
    for k, v in data["jacobian_derivative_us"].items():
        lines.append(_row(f"dJ/dq: {k}", v))
    for k, v in data["measures_us"].items():
        lines.append(_row(f"measures: {k}", v))
    lines.append(
        _row(
            "controller tick (kinematics, measures, QP update, OSQP, command)",
            data["controller_tick_us"],
        )
    )
    lines.append(_row("Drake DoDifferentialInverseKinematics (baseline)", data["diffik_tick_us"]))
    lines += [
        "",
        f"* controller tick / DiffIK: **{data['ratio_tick_vs_diffik']:.2f}x** (target <= 2x)",
        f"* analytic dJ/dq vs AutoDiffXd: **{data['speedup_analytic_vs_autodiff']:.1f}x** "
        "faster (target >= 8x); vs central differences "
        f"{data['speedup_analytic_vs_central_difference']:.1f}x; max |analytic - autodiff| = "
        f"{data['analytic_vs_autodiff_max_abs_error']:.1e}",
        "",
        "| OSQP eps | polishing | tick median [us] | mean iterations "
        "| max command deviation [rad/s] |",
        "|---|---|---|---|---|",
    ]
    for o in data["osqp_settings"]:
        lines.append(
            f"| {o['eps_abs']:g} | {o['polishing']} | {o['controller_tick_us']['median']:.1f} | "
            f"{o['mean_iterations']:.0f} | {o['max_command_deviation_rad_s']:.1e} |"
        )
    sim = data["simulation"]
    lines += ["", "| simulation | figure |", "|---|---|"]
    for mode in ("kinematic", "dynamic"):
        r = sim[f"real_time_factor_{mode}"]
        lines.append(
            f"| real-time factor, {mode} ({r['simulated_s']:g} s trace) | "
            f"{r['real_time_factor']:.1f}x |"
        )
    if "full_length_run" in sim:
        f = sim["full_length_run"]
        lines += [
            f"| full-length run (628.3 s, recorded): wall [s] | {f['wall_s']:.1f} |",
            f"| full-length run: peak resident memory [MB] | {f['peak_rss_mb']:.0f} |",
            f"| full-length run: recording.html [MB] | {f['recording_html_mb']:.1f} |",
        ]
    if "full_comparison" in sim:
        c = sim["full_comparison"]
        lines.append(
            f"| full comparison, 3 methods x 628.3 s, {c['jobs']} jobs: wall [s] "
            f"| {c['wall_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"
