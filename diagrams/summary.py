"""The summary of a run (``summary.json``): tracking error, bounds, ratios, solver.

Log sample k is taken at t_k = k h (h the control period). The measures at t_k are
those of q(t_k) and the reference at t_k; the controller's status at t_k is that of the
tick at t_(k-1) (Drake publishes before the update due at the same time), so sample 0
holds no tick and a run of duration T has T / h ticks.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from systems.measure_evaluator import MEASURE_NAMES
from systems.qp_controller import STATUS_NAMES

__all__ = ["summarize"]

_M = {name: i for i, name in enumerate(MEASURE_NAMES)}
_S = {name: i for i, name in enumerate(STATUS_NAMES)}


def _stats(x: np.ndarray, *names: str) -> dict:
    out = {}
    if x.size == 0:
        return {name: None for name in names}
    for name in names:
        if name == "max":
            out[name] = float(np.max(x))
        elif name == "min":
            out[name] = float(np.min(x))
        elif name == "mean":
            out[name] = float(np.mean(x))
        elif name == "rms":
            out[name] = float(np.sqrt(np.mean(x**2)))
        elif name == "final":
            out[name] = float(x[-1])
        elif name == "initial":
            out[name] = float(x[0])
    return out


def _time_where(t: np.ndarray, mask: np.ndarray) -> float:
    """Simulated time [s] of the samples where ``mask`` holds (each stands for a period)."""
    if t.size < 2:
        return 0.0
    return float(np.count_nonzero(mask) * (t[1] - t[0]))


def summarize(run) -> dict:
    """The summary of a ``TracingRun`` as a JSON-ready dict (no NaN, no inf)."""
    config = run.config
    logs = run.logs
    t = logs["time"]
    m = logs["measures"]
    status = logs["status"][1:]  # sample 0 holds no tick
    ct = config.controller
    settle = config.simulation.settle_time
    e = m[:, _M["eta1_norm"]]
    after = e[t >= settle]
    ticks = int(status.shape[0])
    fallback = status[:, _S["fallback"]] if ticks else np.zeros(0)
    success = status[:, _S["solver_success"]] if ticks else np.zeros(0)
    duration = float(t[-1]) if t.size else 0.0
    wall = float(run.wall_time_s)
    eta0 = m[:, _M["eta0"]]
    eta2 = m[:, _M["eta2"]]
    summary = {
        "method": ct.method,
        "mode": config.simulation.mode,
        "formulation": ct.formulation,
        "feedforward": ct.feedforward,
        "complete": bool(run.complete),
        "duration_s": duration,
        "requested_duration_s": float(config.simulation.duration),
        "ticks": ticks,
        "settle_time_s": float(settle),
        "tracking_error_m": _stats(e, "max", "mean", "rms", "final"),
        "tracking_error_after_settle_m": _stats(after, "max", "rms"),
        "eta0": {
            **_stats(eta0, "min", "mean", "max", "initial"),
            "bound_b0": ct.b0,
            "time_below_bound_s": _time_where(t, eta0 < ct.b0),
        },
        "eta2": {
            **_stats(eta2, "min", "mean", "initial"),
            "bound_b2": ct.b2,
            "time_below_bound_s": _time_where(t, eta2 < ct.b2),
        },
        "alpha_x": _stats(m[:, _M["alpha_x"]], "mean", "min", "max", "final"),
        "beta_z": _stats(m[:, _M["beta_z"]], "mean", "min", "max", "final"),
        "gamma_x": _stats(m[:, _M["gamma_x"]], "mean"),
        "cos_phi": _stats(m[:, _M["cos_phi"]], "mean", "min", "max"),
        "w_beta_over_w_alpha": _stats(m[:, _M["w_beta_over_w_alpha"]], "mean"),
        "eta3": _stats(m[:, _M["eta3"]], "mean"),
        "solver": {
            "failures": int(np.count_nonzero(success == 0)) if ticks else 0,
            "fallback_ticks": int(np.count_nonzero(fallback)) if ticks else 0,
            "mean_iterations": _stats(status[:, _S["solver_iterations"]], "mean")["mean"],
            "max_iterations": _stats(status[:, _S["solver_iterations"]], "max")["max"],
        },
        "slack": {
            "nu0_max": _stats(np.abs(status[:, _S["nu0"]]), "max")["max"],
            "nu1_norm_max": _stats(status[:, _S["nu1_norm"]], "max")["max"],
            "nu2_max": _stats(np.abs(status[:, _S["nu2"]]), "max")["max"],
        },
        "active_fraction": {
            "singularity_row": _stats(status[:, _S["singularity_row_active"]], "mean")["mean"],
            "orientation_row": _stats(status[:, _S["orientation_row_active"]], "mean")["mean"],
            "any_joint_limit": _stats(
                (status[:, _S["joint_limits_active"]] > 0).astype(float), "mean"
            )["mean"],
        },
        "wall_time_s": wall,
        "real_time_factor": duration / wall if wall > 0 else None,
        "warnings": warnings(config, t, m, status),
        "config": dataclasses.asdict(config),
    }
    return _finite_json(summary)


def warnings(config, t: np.ndarray, m: np.ndarray, status: np.ndarray) -> list[str]:
    """What the run violated, in words: time outside each bound, worst values, fallbacks."""
    out = []
    ct = config.controller
    checks = [
        ("eta0", m[:, _M["eta0"]], ct.b0, "the singular-region bound b0"),
        ("eta2", m[:, _M["eta2"]], ct.b2, "the orientation bound b2"),
    ]
    for name, x, bound, what in checks:
        below = _time_where(t, x < bound)
        if below > 0:
            out.append(
                f"{name} was below {what} = {bound:.4g} for {below:.3f} s "
                f"(worst {float(np.min(x)):.4g})"
            )
    li = config.lissajous
    lag = math.hypot(li.a * li.omega_x, li.b * li.omega_y) / ct.k1 if ct.k1 > 0 else math.inf
    threshold = max(2.0 * (0.0 if ct.feedforward else lag), 1e-3)
    after = t >= config.simulation.settle_time
    e = m[:, _M["eta1_norm"]]
    off = _time_where(t, after & (e > threshold))
    if off > 0 and math.isfinite(threshold):
        out.append(
            f"after the settle time the tool was more than {1e3 * threshold:.3g} mm off the "
            f"curve for {off:.3f} s (worst {1e3 * float(np.max(e[after])):.4g} mm)"
        )
    if status.size:
        fallbacks = int(np.count_nonzero(status[:, _S["fallback"]]))
        if fallbacks:
            out.append(
                f"{fallbacks} ticks fell back to zero velocity (solver failure or bad input)"
            )
        limits = float(np.mean(status[:, _S["joint_limits_active"]] > 0))
        if limits > 0:
            out.append(
                f"joint position or velocity limits were active in {100 * limits:.3g} % "
                "of the ticks"
            )
    return out


def _finite_json(obj):
    """Replaces NaN and inf (which JSON cannot hold) by None, recursively."""
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_json(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.floating | np.integer):
        return _finite_json(obj.item())
    return obj
