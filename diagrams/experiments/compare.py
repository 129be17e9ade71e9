"""``redres compare``: methods 0, 1 and 2 on the same task, in parallel processes; and,
with ``--starts K``, from K random start configurations (Drake IK), with statistics.

Layout of ``--out DIR``::

    DIR/method_K/...             one trace per method (summary.json, logs.npz, plots, ...)
    DIR/comparison.json          {"methods": {"0": <summary>, "1": ..., "2": ...}}
    DIR/comparison.md            the comparison table
    DIR/fig6_trajectory.png      reference and the three tool paths on the plate
    DIR/fig7_constraints.png     |eta1|, eta0, eta2 against time, bounds drawn
    DIR/fig8_ratios.png          alpha_x, beta_z, cos(phi) for methods 1 and 2

With ``--starts K`` instead::

    DIR/start_SS/method_K/...    one trace per start and method (no recording)
    DIR/starts.json              per start and method, and mean / std / min / max
    DIR/starts.md, DIR/starts.png
"""

from __future__ import annotations

import copy
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redres.diagrams.arm import arm_kinematics
from redres.diagrams.config import Config, ConfigError
from redres.diagrams.experiments.outputs import (
    atomic_write_text,
    prepare_output_directory,
    write_json,
)
from redres.diagrams.experiments.plots import (
    plot_constraints,
    plot_ratios,
    plot_tool_path,
    save_figure,
)
from redres.diagrams.experiments.trace_job import ProgressBar, run_trace
from redres.diagrams.initial import random_start_configurations
from redres.diagrams.logs import RunLogs
from redres.diagrams.summary import RunSummary
from redres.systems.lissajous_reference import lissajous_point

__all__ = ["ComparisonResult", "run_compare", "run_starts"]

METHODS = (0, 1, 2)


@dataclass
class _Job:
    label: str
    config: Config
    out: Path
    record: bool


def _worker_init() -> None:
    # Workers finish their run and write its partial outputs on Ctrl-C; the parent
    # process decides when to stop.
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _run_job(job: _Job) -> RunSummary:
    """In a worker process: one trace into ``job.out``; returns its summary."""
    job.out.mkdir(parents=True, exist_ok=True)
    # Several processes share the terminal: a line every 10 % per run.
    progress = ProgressBar(job.label, stream=sys.stderr, lines=True)
    run = run_trace(job.config, job.out, record=job.record, progress=progress)
    return run.summary


def _run_parallel(jobs: list[_Job], num_jobs: int) -> tuple[list[RunSummary | None], bool]:
    """Runs the jobs in ``num_jobs`` processes; returns their summaries (None for a job
    that failed) and whether everything completed (False after Ctrl-C)."""
    results: list[RunSummary | None] = [None] * len(jobs)
    complete = True
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=num_jobs, mp_context=context, initializer=_worker_init
    ) as pool:
        futures = {pool.submit(_run_job, job): i for i, job in enumerate(jobs)}
        pending = set(futures)
        while pending:
            try:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
            except KeyboardInterrupt:
                # The workers got the same Ctrl-C: they stop, write what they ran and
                # return. Jobs not started yet are cancelled.
                complete = False
                for f in pending:
                    f.cancel()
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                continue
            for f in done:
                i = futures[f]
                if f.cancelled():
                    continue
                try:
                    results[i] = f.result()
                except Exception as e:  # a failed run is reported, the others go on
                    print(f"{jobs[i].label}: failed: {e}", file=sys.stderr)
                    results[i] = None
                if results[i] is not None and not results[i].complete:
                    complete = False
    signal.signal(signal.SIGINT, signal.default_int_handler)
    return results, complete


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


# ------------------------------------------------------------------- compare
@dataclass
class ComparisonResult:
    out: Path
    summaries: dict[int, RunSummary | None]
    complete: bool


def _method_config(config: Config, method: int) -> Config:
    c = copy.deepcopy(config)
    c.controller.method = method
    return c


def run_compare(
    config: Config, out: Path, num_jobs: int, record: bool = True, force: bool = False
) -> ComparisonResult:
    """Methods 0, 1 and 2 on ``config``, in parallel; writes the comparison outputs."""
    out = prepare_output_directory(out, force)
    jobs = [
        _Job(f"method {k}", _method_config(config, k), out / f"method_{k}", record) for k in METHODS
    ]
    results, complete = _run_parallel(jobs, num_jobs)
    summaries = dict(zip(METHODS, results, strict=True))
    write_comparison(out, config, summaries)
    return ComparisonResult(out, summaries, complete)


def write_comparison(out: Path, config: Config, summaries: dict[int, RunSummary | None]) -> None:
    methods = {str(k): None if s is None else s.to_json() for k, s in summaries.items()}
    write_json(out / "comparison.json", {"methods": methods})
    atomic_write_text(out / "comparison.md", comparison_table(summaries))
    runs = {}
    for k in METHODS:
        logs_path = out / f"method_{k}" / "logs.npz"
        if summaries.get(k) is not None and logs_path.is_file():
            runs[k] = (f"method {k}", RunLogs.load(logs_path), _method_config(config, k))
    if not runs:
        return
    all_runs = [runs[k] for k in sorted(runs)]
    plot_tool_path(all_runs, out / "fig6_trajectory.png", "Fig. 6: reference and tool paths")
    plot_constraints(all_runs, out / "fig7_constraints.png", "Fig. 7: the constraints")
    ratio_runs = [runs[k] for k in (1, 2) if k in runs]
    if ratio_runs:
        plot_ratios(ratio_runs, out / "fig8_ratios.png", "Fig. 8: transmission ratios")


def _fmt(x, scale=1.0, digits=4) -> str:
    return "n/a" if x is None else f"{scale * x:.{digits}f}"


def comparison_table(summaries: dict[int, RunSummary | None]) -> str:
    """A markdown table of the methods' summaries."""
    rows = [
        ("tracking error max [mm]", lambda s: _fmt(s.tracking_error_m.max, 1e3)),
        ("tracking error rms [mm]", lambda s: _fmt(s.tracking_error_m.rms, 1e3)),
        (
            "tracking error rms after settle [mm]",
            lambda s: _fmt(s.tracking_error_after_settle_m.rms, 1e3),
        ),
        ("eta0 min (bound b0)", lambda s: f"{_fmt(s.eta0.min)} ({s.eta0.bound:g})"),
        ("eta0 mean", lambda s: _fmt(s.eta0.mean)),
        ("eta2 min (bound b2)", lambda s: f"{_fmt(s.eta2.min)} ({s.eta2.bound:.4f})"),
        ("alpha_x mean [m/rad]", lambda s: _fmt(s.alpha_x.mean)),
        ("beta_z mean", lambda s: _fmt(s.beta_z.mean)),
        ("cos(phi) mean", lambda s: _fmt(s.cos_phi.mean)),
        ("w_beta / w_alpha mean (computed)", lambda s: _fmt(s.w_beta_over_w_alpha.mean)),
        (
            "solver failures / fallback ticks",
            lambda s: f"{s.solver.failures} / {s.solver.fallback_ticks}",
        ),
        ("simulated [s] / wall [s]", lambda s: f"{s.duration_s:.1f} / {s.wall_time_s:.1f}"),
    ]
    header = "| | " + " | ".join(f"method {k}" for k in summaries) + " |"
    lines = [header, "|---" * (len(summaries) + 1) + "|"]
    for name, f in rows:
        cells = [("failed" if s is None else f(s)) for s in summaries.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------- starts
def _mm(x: float | None) -> float | None:
    return None if x is None else 1e3 * x


STARTS_METRICS = {
    "tracking_error_rms_mm": lambda s: _mm(s.tracking_error_m.rms),
    "tracking_error_max_mm": lambda s: _mm(s.tracking_error_m.max),
    # None when the run is shorter than the settle time
    "tracking_error_after_settle_rms_mm": lambda s: _mm(s.tracking_error_after_settle_m.rms),
    "eta0_initial": lambda s: s.eta0.initial,
    "eta0_min": lambda s: s.eta0.min,
    "eta2_min": lambda s: s.eta2.min,
    "alpha_x_mean": lambda s: s.alpha_x.mean,
    "beta_z_mean": lambda s: s.beta_z.mean,
    "cos_phi_mean": lambda s: s.cos_phi.mean,
    "fallback_ticks": lambda s: s.solver.fallback_ticks,
}


def start_configurations(config: Config, count: int, seed: int) -> list[np.ndarray]:
    """``count`` IK solutions with the tool on the curve's start, from random seeds."""
    kin = arm_kinematics(config)
    reference = lissajous_point(0.0, config.lissajous, config.X_WP)
    p_WC = reference.p_WC
    try:
        return random_start_configurations(kin, p_WC, reference.z_C, count, seed)
    except RuntimeError as e:
        raise ConfigError(
            f"plate.xyz = {config.plate.xyz}: no start configuration puts the tool on the "
            f"curve's start p_WC(0) = {np.round(p_WC, 4).tolist()} m with z_T within 10 deg "
            f"of the plate normal ({e})"
        ) from None


def run_starts(
    config: Config, out: Path, count: int, seed: int, num_jobs: int, force: bool = False
) -> dict:
    """Every method from ``count`` random start configurations; writes the statistics."""
    out = prepare_output_directory(out, force)
    starts = start_configurations(config, count, seed)
    jobs = []
    for i, q0 in enumerate(starts):
        for k in METHODS:
            c = _method_config(config, k)
            c.arm.initial_positions = [float(x) for x in np.round(q0, 9)]
            jobs.append(
                _Job(f"start {i:02d} method {k}", c, out / f"start_{i:02d}" / f"method_{k}", False)
            )
    results, complete = _run_parallel(jobs, num_jobs)
    per_start = []
    for i, q0 in enumerate(starts):
        entry = {"start": i, "initial_positions": [float(x) for x in q0], "methods": {}}
        for j, k in enumerate(METHODS):
            s = results[3 * i + j]
            entry["methods"][str(k)] = (
                None if s is None else {name: f(s) for name, f in STARTS_METRICS.items()}
            )
        per_start.append(entry)
    stats = {}
    for k in METHODS:
        rows = [e["methods"][str(k)] for e in per_start if e["methods"][str(k)] is not None]
        stats[str(k)] = {name: _spread([r[name] for r in rows]) for name in STARTS_METRICS} | {
            "runs": len(rows)
        }
    paired = _paired_tracking(per_start)
    data = {
        "seed": seed,
        "count": count,
        "duration_s": config.simulation.duration,
        "complete": complete,
        "statistics": stats,
        "paired_tracking_rms": paired,
        "starts": per_start,
    }
    write_json(out / "starts.json", data)
    atomic_write_text(out / "starts.md", starts_table(data))
    plot_starts(data, out / "starts.png")
    return data


def _spread(values: list[float | None]) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {"mean": None, "std": None, "min": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def _paired_tracking(per_start: list[dict]) -> dict:
    """Per start, is method 1 / 2's rms tracking error below method 0's?"""
    out = {}
    for k in (1, 2):
        diffs = []
        for e in per_start:
            a, b = e["methods"]["0"], e["methods"][str(k)]
            if a is not None and b is not None:
                diffs.append(b["tracking_error_rms_mm"] - a["tracking_error_rms_mm"])
        d = np.asarray(diffs, dtype=float)
        out[f"method_{k}_minus_method_0_mm"] = {
            "starts": int(d.size),
            "better_in": int(np.count_nonzero(d < 0)),
            "mean": float(d.mean()) if d.size else None,
            "std": float(d.std()) if d.size else None,
        }
    return out


def starts_table(data: dict) -> str:
    stats = data["statistics"]
    lines = [
        f"{data['count']} random starts (seed {data['seed']}), {data['duration_s']:g} s each;"
        " mean ± std (min … max) over the starts",
        "",
        "| | " + " | ".join(f"method {k}" for k in METHODS) + " |",
        "|---" * 4 + "|",
    ]
    for name in STARTS_METRICS:
        cells = []
        for k in METHODS:
            s = stats[str(k)][name]
            cells.append(
                "n/a"
                if s["mean"] is None
                else f"{s['mean']:.4g} ± {s['std']:.2g} ({s['min']:.4g} … {s['max']:.4g})"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    for key, p in data["paired_tracking_rms"].items():
        if p["starts"]:
            lines.append(
                f"* {key}: lower in {p['better_in']} of {p['starts']} starts; "
                f"mean difference {p['mean']:.4g} ± {p['std']:.2g} mm"
            )
    return "\n".join(lines) + "\n"


def plot_starts(data: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    panels = [
        ("tracking_error_rms_mm", "tracking error rms [mm]"),
        ("alpha_x_mean", "alpha_x mean [m/rad]"),
        ("beta_z_mean", "beta_z mean [1]"),
    ]
    for ax, (name, label) in zip(axes, panels, strict=True):
        for e in data["starts"]:
            ys = [e["methods"][str(k)][name] if e["methods"][str(k)] else np.nan for k in METHODS]
            ax.plot(METHODS, ys, color="0.7", lw=0.8, marker="o", ms=3)
        means = [data["statistics"][str(k)][name]["mean"] for k in METHODS]
        ax.plot(
            METHODS,
            [np.nan if m is None else m for m in means],
            color="tab:red",
            lw=2,
            marker="s",
            label="mean over starts",
        )
        ax.set_xticks(METHODS, [f"method {k}" for k in METHODS])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{data['count']} random starts: each grey line is one start")
    fig.tight_layout()
    return save_figure(fig, path)
