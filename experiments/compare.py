"""``redres compare``: the methods on the same task, run on the Dask engine; and, with
``--starts K``, from K random start configurations (Drake IK), with statistics.

Methods: the paper's 0, 1 and 2 (the default) and ``diffik``, Drake's own differential
IK (``systems.peers.diffik``), e.g. ``--methods 0,1,2,diffik``; the peers
``diffik_system`` (Drake's DifferentialInverseKinematicsSystem) and ``pink`` likewise
(``--methods 2,diffik,diffik_system,pink``; ``experiments.peers_table`` turns such
starts.json files into the README's peer table).

Layout of ``--out DIR``::

    DIR/method_K/...             one trace per method (summary.json, logs.npz, plots, ...)
    DIR/comparison.json          {"methods": {"0": <summary>, ...}, "complete", "provenance"}
    DIR/comparison.md            the comparison table
    DIR/fig6_trajectory.png      reference and the tool paths on the plate
    DIR/fig7_constraints.png     |eta1|, eta0, eta2 against time, bounds drawn
    DIR/fig8_ratios.png          alpha_x, beta_z, cos(phi) (methods 1, 2 and diffik)

With ``--starts K`` instead::

    DIR/start_SS/method_K/summary.json   one run per start and method
    DIR/starts.json              per start and method, and mean / std / min / max
    DIR/starts.md, DIR/starts.png

The results (comparison.json and comparison.md, or starts.json and starts.md) are written
before the figures, which their ``pictures`` block lists (``experiments.pictures``).

A stop signal (Ctrl-C, SIGTERM, SIGHUP): the runs that finished are kept (each written as
it finished), the others are cancelled; comparison.json (``"complete": false``, a run
that did not finish null) and comparison.md, or starts.json and starts.md, are written,
and the figures of the interrupted comparison are not drawn, so that the command returns
within a second. One while the figures are drawn ends the drawing: the comparison stays
``"complete": true``, its pictures block says which are missing.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redres.diagrams.arm import arm_kinematics
from redres.diagrams.config import Config, ConfigError
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.logs import RunLogs
from redres.diagrams.reference import resolve_reference
from redres.diagrams.start_configurations import random_start_configurations
from redres.diagrams.summary import RunSummary
from redres.experiments.engine import Engine, TraceJob, report_failure
from redres.experiments.metrics import STARTS_METRICS
from redres.experiments.outputs import (
    atomic_write_text,
    prepare_output_directory,
    write_json,
)
from redres.experiments.pictures import draw_pictures, with_pictures_missing
from redres.experiments.plots import (
    PLOTTED_SIGNALS,
    plot_constraints,
    plot_ratios,
    plot_tool_path,
    save_figure,
)
from redres.experiments.progress import JobProgress
from redres.experiments.provenance import provenance
from redres.experiments.trace_job import PLOT_SAMPLES, logs_config, trace_output_bytes
from redres.systems.peers import METHODS

__all__ = [
    "DEFAULT_METHODS",
    "ComparisonResult",
    "comparison_pictures",
    "comparison_table",
    "parse_methods",
    "run_compare",
    "run_starts",
    "starts_table",
]

#: The paper's methods. Drake's DiffIK is a peer to compare with, not one of the
#: paper's claims: it runs when asked (``--methods 0,1,2,diffik``; reproduce runs it).
DEFAULT_METHODS = (0, 1, 2)


def parse_methods(text: str) -> tuple:
    """``"0,1,2,diffik"`` -> ``(0, 1, 2, "diffik")``; ValueError naming a bad entry."""
    methods = []
    for item in (t.strip() for t in text.split(",")):
        value = int(item) if item.isdigit() else item
        if value not in METHODS:
            raise ValueError(
                f"--methods {text}: {item!r} is not a method ({', '.join(map(str, METHODS))})"
            )
        if value not in methods:
            methods.append(value)
    if not methods:
        raise ValueError(f"--methods {text!r}: name at least one method")
    return tuple(methods)


_PEER_LABELS = {"diffik": "DiffIK", "diffik_system": "Drake DiffIK system", "pink": "pink"}


def label(method) -> str:
    return _PEER_LABELS.get(method, f"method {method}")


def method_config(config: Config, method) -> Config:
    c = copy.deepcopy(config)
    c.controller.method = method
    return c


# ------------------------------------------------------------------- compare
@dataclass
class ComparisonResult:
    out: Path
    summaries: dict  # method -> RunSummary | None
    complete: bool
    errors: dict  # method -> error text


def run_compare(
    config: Config,
    out: Path,
    engine: Engine,
    methods: Sequence = DEFAULT_METHODS,
    record: bool = True,
    force: bool = False,
) -> ComparisonResult:
    """Each method on ``config`` on the engine; writes the comparison outputs."""
    needed = trace_output_bytes(config, record, runs=len(methods))
    out = prepare_output_directory(out, force, needed, f"the outputs of {len(methods)} runs")
    jobs = [
        TraceJob(label(k), method_config(config, k), out / f"method_{k}", record) for k in methods
    ]
    with StopOnInterrupt() as stop:  # what finished is written whole, whatever comes
        outcomes, complete = engine.run(jobs, report_failure, JobProgress("compare"))
        summaries = {k: o.summary for k, o in zip(methods, outcomes, strict=True)}
        errors = {k: o.error for k, o in zip(methods, outcomes, strict=True) if o.error}
        complete = complete and all(s is not None and s.complete for s in summaries.values())
        data = write_comparison(out, summaries, complete, errors)
    if complete and not stop.requested:
        draw_pictures(out / "comparison.json", data, comparison_pictures(out, data), out)
    return ComparisonResult(out, summaries, complete, errors)


def write_comparison(out: Path, summaries: dict, complete: bool = True, errors=()) -> dict:
    """comparison.json and comparison.md, the figures listed missing (not drawn yet:
    :func:`comparison_pictures`); returns what comparison.json holds. ``errors``: the
    methods whose run failed."""
    methods = {str(k): None if s is None else s.to_json() for k, s in summaries.items()}
    data = {"methods": methods, "complete": complete, "provenance": provenance()}
    data = with_pictures_missing(data, out, list(comparison_pictures(out, data)))
    write_json(out / "comparison.json", data)
    atomic_write_text(out / "comparison.md", comparison_table(summaries, errors, complete))
    return data


def comparison_pictures(out: Path, data: dict) -> dict:
    """Figs. 6-8 of the comparison in ``out`` (file name -> what draws it), from the logs
    of its runs that have them (``method_K/logs.npz``, each with the configuration it
    ran); none when no run has its logs."""
    methods = [
        _method(k)
        for k, s in data["methods"].items()
        if s is not None and (out / f"method_{k}" / "logs.npz").is_file()
    ]
    if not methods:
        return {}
    runs = {}

    def loaded() -> dict:
        if not runs:
            for k in methods:
                path = out / f"method_{k}" / "logs.npz"
                # Drawn, as each run's own plots, from a decimated copy of the signals.
                logs = RunLogs.load(path, PLOTTED_SIGNALS, max_samples=PLOT_SAMPLES)
                runs[k] = (label(k), logs, logs_config(path))
        return runs

    pictures = {
        "fig6_trajectory.png": lambda: plot_tool_path(
            list(loaded().values()), out / "fig6_trajectory.png", "Fig. 6: reference and tool paths"
        ),
        "fig7_constraints.png": lambda: plot_constraints(
            list(loaded().values()), out / "fig7_constraints.png", "Fig. 7: the constraints"
        ),
    }
    if any(k != 0 for k in methods):
        pictures["fig8_ratios.png"] = lambda: plot_ratios(
            [r for k, r in loaded().items() if k != 0],
            out / "fig8_ratios.png",
            "Fig. 8: transmission ratios",
        )
    return pictures


def _fmt(x, scale=1.0, digits=4) -> str:
    return "n/a" if x is None else f"{scale * x:.{digits}f}"


def _collision_cell(s) -> str:
    c = s.collision
    if c is None:
        return "n/a"
    return f"{_fmt(c['min_distance_m'], 1e3, 1)} / {c['below_safety_ticks']}"


def comparison_table(summaries: dict, errors=(), complete: bool = True) -> str:
    """A markdown table of the methods' summaries; a method without one "failed" (in
    ``errors``, or any when the comparison is ``complete``) or "interrupted"."""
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
        (
            "wall per tick [us]",
            lambda s: "n/a" if not s.ticks else f"{1e6 * s.wall_time_s / s.ticks:.0f}",
        ),
        ("simulated [s] / wall [s]", lambda s: f"{s.duration_s:.1f} / {s.wall_time_s:.1f}"),
    ]
    if any(s is not None and s.collision is not None for s in summaries.values()):
        rows.insert(-2, ("collision min [mm] / ticks below safety", _collision_cell))
    header = "| | " + " | ".join(label(k) for k in summaries) + " |"
    lines = [header, "|---" * (len(summaries) + 1) + "|"]
    for name, f in rows:
        cells = [
            f(s) if s is not None else "failed" if complete or k in errors else "interrupted"
            for k, s in summaries.items()
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------- starts
def start_configurations(config: Config, count: int, seed: int) -> list[np.ndarray]:
    """``count`` IK solutions with the tool on the curve's start, from random seeds."""
    kin = arm_kinematics(config)
    reference = resolve_reference(config).point(0.0)  # the Lissajous curve's or the path's
    try:
        return random_start_configurations(kin, reference.p_WC, reference.z_C, count, seed)
    except RuntimeError as e:
        raise ConfigError(
            f"plate.xyz = {config.plate.xyz}: no start configuration puts the tool on the "
            f"curve's start p_WC(0) = {np.round(reference.p_WC, 4).tolist()} m with z_T "
            f"within 10 deg of the plate normal ({e})"
        ) from None


def with_start(config: Config, q0) -> Config:
    """``config`` starting at ``q0`` [rad] (``arm.initial_positions``, to 1e-9 rad)."""
    c = copy.deepcopy(config)
    c.arm.initial_positions = [float(x) for x in np.round(q0, 9)]
    return c


def start_job(config: Config, out: Path, i: int, q0, method) -> TraceJob:
    """The run of ``method`` from start ``i`` (``q0``), into ``out/start_SS/method_K``,
    keeping only its summary."""
    return TraceJob(
        f"start {i:02d} {label(method)}",
        with_start(method_config(config, method), q0),
        out / f"start_{i:02d}" / f"method_{method}",
        record=False,
        summary_only=True,
    )


def starts_jobs(config: Config, out: Path, starts: list[np.ndarray], methods) -> list[TraceJob]:
    """Each method from each start, start by start (``start_job``)."""
    return [start_job(config, out, i, q0, k) for i, q0 in enumerate(starts) for k in methods]


def run_metrics(summary: RunSummary | None) -> dict | None:
    """What starts.json keeps of a run (STARTS_METRICS), None for a run that failed."""
    return None if summary is None else {name: f(summary) for name, f in STARTS_METRICS.items()}


def starts_data(config: Config, seed: int, starts, methods, metrics, complete) -> dict:
    """starts.json: per start and method the STARTS_METRICS (``metrics[i][j]`` for start i
    and method j; None: the run failed or did not finish), and their spread per method."""
    per_start = []
    for i, q0 in enumerate(starts):
        entry = {"start": i, "initial_positions": [float(x) for x in q0], "methods": {}}
        for j, k in enumerate(methods):
            entry["methods"][str(k)] = metrics[i][j]
        per_start.append(entry)
    stats = {}
    for k in methods:
        rows = [e["methods"][str(k)] for e in per_start if e["methods"][str(k)] is not None]
        stats[str(k)] = {
            name: _spread([r[name] for r in rows]) for name in STARTS_METRICS if name != "complete"
        } | {"runs": len(rows)}
    return {
        "seed": seed,
        "count": len(starts),
        "methods": [str(k) for k in methods],
        "arm": config.arm.model,
        "duration_s": config.simulation.duration,
        "complete": complete,
        "statistics": stats,
        "starts": per_start,
        "provenance": provenance(),
    }


def run_starts(
    config: Config,
    out: Path,
    engine: Engine,
    count: int,
    seed: int,
    methods: Sequence = DEFAULT_METHODS,
    force: bool = False,
) -> dict:
    """Every method from ``count`` random start configurations; writes the statistics."""
    needed = trace_output_bytes(config, False, runs=count * len(methods))
    out = prepare_output_directory(out, force, needed, f"the outputs of {count} starts")
    starts = start_configurations(config, count, seed)
    jobs = starts_jobs(config, out, starts, methods)
    with StopOnInterrupt() as stop:  # what finished is written whole, whatever comes
        outcomes, complete = engine.run(jobs, report_failure, JobProgress("starts"))
        complete = complete and all(o.summary is not None and o.summary.complete for o in outcomes)
        m = len(methods)
        metrics = [
            [run_metrics(o.summary) for o in outcomes[m * i : m * (i + 1)]] for i in range(count)
        ]
        data = write_starts(out, starts_data(config, seed, starts, methods, metrics, complete))
    if complete and not stop.requested:  # not drawn after a stop signal
        data, _ = draw_pictures(out / "starts.json", data, starts_pictures(out, data), out)
    return data


def write_starts(out: Path, data: dict) -> dict:
    """starts.json (``data``, starts.png listed missing: not drawn yet) and starts.md;
    returns what starts.json holds."""
    data = with_pictures_missing(data, out, list(starts_pictures(out, data)))
    write_json(out / "starts.json", data)
    atomic_write_text(out / "starts.md", starts_table(data))
    return data


def starts_pictures(out: Path, data: dict) -> dict:
    """starts.png of the starts.json ``data`` in ``out``."""
    return {"starts.png": lambda: plot_starts(data, out / "starts.png")}


def _spread(values: list) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {"mean": None, "std": None, "min": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
        "min": float(a.min()),
        "max": float(a.max()),
    }


def starts_table(data: dict) -> str:
    stats = data["statistics"]
    methods = data["methods"]
    lines = [
        f"{data['count']} random starts (seed {data['seed']}), {data['duration_s']:g} s each;"
        " mean ± sample std (min … max) over the starts",
        "",
        "| | " + " | ".join(label(_method(k)) for k in methods) + " |",
        "|---" * (len(methods) + 1) + "|",
    ]
    for name in STARTS_METRICS:
        if name == "complete":
            continue
        cells = []
        for k in methods:
            s = stats[k].get(name)  # absent from a starts.json written before the metric
            cells.append(
                "n/a"
                if s is None or s["mean"] is None
                else f"{s['mean']:.4g} ± {s['std']:.2g} ({s['min']:.4g} … {s['max']:.4g})"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _method(k: str):
    return int(k) if k.isdigit() else k


def plot_starts(data: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt

    methods = data["methods"]
    xs = np.arange(len(methods))
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    panels = [
        ("tracking_error_rms_mm", "tracking error rms [mm]"),
        ("alpha_x_mean", "alpha_x mean [m/rad]"),
        ("beta_z_mean", "beta_z mean [1]"),
    ]
    for ax, (name, ylabel) in zip(axes, panels, strict=True):
        for e in data["starts"]:
            ys = [e["methods"][k][name] if e["methods"][k] else np.nan for k in methods]
            ax.plot(xs, ys, color="0.7", lw=0.8, marker="o", ms=3)
        means = [data["statistics"][k][name]["mean"] for k in methods]
        ax.plot(
            xs,
            [np.nan if m is None else m for m in means],
            color="tab:red",
            lw=2,
            marker="s",
            label="mean over starts",
        )
        ax.set_xticks(xs, [label(_method(k)) for k in methods])
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{data['count']} random starts: each grey line is one start")
    fig.tight_layout()
    return save_figure(fig, path)
