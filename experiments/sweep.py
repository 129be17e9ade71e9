"""``redres sweep``: many runs of the trace job over a grid (and random samples) of any
configuration keys, on the Dask engine (``experiments.engine``).

Layout of ``--out DIR``::

    DIR/runs/<id>/summary.json   each run (with logs.npz, plots and recording.html unless
                                 --no-record), written as soon as the run finishes;
                                 <id> is derived from the run's effective configuration
    DIR/sweep.json               {"complete", "engine", "parameters", "runs": [...], ...}
    DIR/sweep.csv                a row per run: its parameters and the main metrics
    DIR/sweep.md                 the same as a table
    DIR/sweep_<metric>.png       each main metric over each swept parameter

``--resume`` on the same DIR runs only the runs whose summary.json is missing and never
rewrites a finished run's files (what a killed sweep left under temporary names is
removed first); with nothing missing it draws the figures a stopped sweep left undrawn.

sweep.json, sweep.csv and sweep.md are written before the figures (sweep.json's
``pictures`` block lists them, ``experiments.pictures``). A stop signal (Ctrl-C, SIGTERM,
SIGHUP) keeps the finished runs, cancels the others and writes sweep.json
(``"complete": false``), sweep.csv and sweep.md at once; the figures are drawn by the
``--resume`` that completes the sweep (or ``redres plots DIR``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from redres.diagrams.arm import check_arm
from redres.diagrams.config import (
    Config,
    ConfigError,
    ConfigLoader,
    config_fields,
    config_from_data,
    config_to_dict,
    dump_config,
    is_config_schema,
)
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.summary import RunSummary
from redres.experiments.engine import Engine, TraceJob, report_failure
from redres.experiments.metrics import SWEEP_METRICS
from redres.experiments.outputs import (
    atomic_write_text,
    holds_outputs,
    prepare_output_directory,
    write_json,
)
from redres.experiments.pictures import draw_pictures, with_pictures_missing
from redres.experiments.plots import save_figure
from redres.experiments.progress import JobProgress
from redres.experiments.provenance import provenance
from redres.experiments.trace_job import trace_output_bytes
from redres.models.files import remove_temporaries

__all__ = [
    "MAIN_METRICS",
    "SweepPoint",
    "SweepResult",
    "SweepSpec",
    "apply_overrides",
    "sweep_pictures",
    "parse_grid",
    "parse_random",
    "run_sweep",
]


#: The metrics of sweep.csv, sweep.md and the figures (``metrics.SWEEP_METRICS``).
MAIN_METRICS = SWEEP_METRICS


def _value(text: str, what: str):
    """A value as YAML reads it (numbers as YAML 1.2 writes them, true/false, strings)."""
    try:
        value = yaml.load(text, Loader=ConfigLoader)
    except yaml.YAMLError:
        raise ConfigError(f"{what}: cannot read the value {text!r}") from None
    if isinstance(value, dict | list) or value is None:
        raise ConfigError(f"{what}: {text!r} is not a single value")
    return value


def parse_grid(text: str) -> tuple[str, list]:
    """``"controller.w1=1e3,1e4"`` -> ``("controller.w1", [1000.0, 10000.0])``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--grid {text!r}: write KEY=V1,V2,... (e.g. controller.w1=1e3,1e4)")
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not items:
        raise ConfigError(f"--grid {text!r}: the grid of {key} is empty")
    return key, [_value(v, f"--grid {key}") for v in items]


def parse_random(text: str) -> tuple[str, tuple[float, float]]:
    """``"arm.tool.xyz[0]=0:0.1"`` style is not supported; ``"controller.k1=2:8"`` ->
    ``("controller.k1", (2.0, 8.0))``: uniform samples in [LO, HI]."""
    key, sep, bounds = text.partition("=")
    key = key.strip()
    lo_hi = bounds.split(":")
    if not sep or not key or len(lo_hi) != 2:
        raise ConfigError(f"--random {text!r}: write KEY=LO:HI (e.g. controller.k1=2:8)")
    lo, hi = (_value(v.strip(), f"--random {key}") for v in lo_hi)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (lo, hi)):
        raise ConfigError(f"--random {text!r}: LO and HI must be numbers")
    if not lo < hi:
        raise ConfigError(f"--random {text!r}: LO must be below HI")
    return key, (float(lo), float(hi))


@dataclass
class SweepSpec:
    """The runs: the product of the grid, each with ``samples`` random draws of the
    random keys (seeded)."""

    grid: dict[str, list] = field(default_factory=dict)
    random: dict[str, tuple[float, float]] = field(default_factory=dict)
    samples: int = 1
    seed: int = 0

    def points(self) -> list[dict]:
        if not self.grid and not self.random:
            raise ConfigError("give at least one --grid KEY=V1,V2,... or --random KEY=LO:HI")
        keys = list(self.grid)
        combos = [
            dict(zip(keys, values, strict=True))
            for values in itertools.product(*self.grid.values())
        ]
        if not self.random:
            return combos
        rng = np.random.default_rng(self.seed)
        points = []
        for combo in combos:
            for _ in range(self.samples):
                draw = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in self.random.items()}
                points.append(combo | draw)
        return points

    def parameters(self, points: Sequence[dict]) -> dict[str, list]:
        """Each swept key and the values it takes, in order of first appearance."""
        out: dict[str, list] = {}
        for p in points:
            for k, v in p.items():
                if v not in out.setdefault(k, []):
                    out[k].append(v)
        return out


def _set(data: dict, key: str, value) -> None:
    """``data[a][b] = value`` for ``key = "a.b"``, the key checked against the
    configuration's schema (nested sections created as needed)."""
    parts = key.split(".")
    schema, node = Config, data
    for i, part in enumerate(parts):
        names = config_fields(schema)
        if part not in names:
            raise ConfigError(
                f"unknown key '{'.'.join(parts[: i + 1])}' (allowed here: {', '.join(names)})"
            )
        if i == len(parts) - 1:
            node[part] = value
            return
        schema = names[part]
        if not is_config_schema(schema):
            raise ConfigError(f"unknown key '{key}': {'.'.join(parts[: i + 1])} has no keys")
        node = node.setdefault(part, {})


def apply_overrides(base: Config, params: dict, source: str = "sweep") -> Config:
    """``base`` with the dotted keys of ``params`` set, validated (ConfigError naming the
    key and value otherwise)."""
    data = yaml.load(dump_config(base), Loader=ConfigLoader)
    for key, value in params.items():
        _set(data, key, value)
    return config_from_data(data, source)


def run_id(config: Config) -> str:
    """12 hex digits of the SHA-256 of the effective configuration's YAML."""
    return hashlib.sha256(dump_config(config).encode()).hexdigest()[:12]


@dataclass
class SweepPoint:
    id: str
    params: dict
    config: Config


def plan(base: Config, spec: SweepSpec) -> list[SweepPoint]:
    """Every run's configuration, checked before any run starts: each value against the
    config's rules, and each distinct arm against its model."""
    points = spec.points()
    planned, seen_arms = [], set()
    for params in points:
        text = ", ".join(f"{k}={v}" for k, v in params.items())
        config = apply_overrides(base, params, f"sweep point {text}")
        arm_key = yaml.safe_dump(config_to_dict(config)["arm"])
        if arm_key not in seen_arms:
            seen_arms.add(arm_key)
            try:
                check_arm(config)
            except ConfigError as e:
                raise ConfigError(f"sweep point {text}: {e}") from None
        planned.append(SweepPoint(run_id(config), params, config))
    ids = [p.id for p in planned]
    if len(set(ids)) != len(ids):
        raise ConfigError("the sweep has the same run twice (repeated values in --grid?)")
    return planned


@dataclass
class SweepResult:
    out: Path
    data: dict
    complete: bool
    failed: int


def run_sweep(
    base: Config,
    spec: SweepSpec,
    out: Path,
    engine: Engine,
    record: bool = False,
    resume: bool = False,
    force: bool = False,
    points: list[SweepPoint] | None = None,
) -> SweepResult:
    """Runs the missing runs of the plan (``points``, by default ``plan(base, spec)``) on
    ``engine`` and writes the sweep's outputs; the finished runs' files are written as
    each finishes."""
    points = plan(base, spec) if points is None else points
    out = Path(out)
    done: dict[str, RunSummary] = {}
    if resume and out.is_dir():
        remove_temporaries(out)  # what a killed sweep left
        for p in points:
            path = out / "runs" / p.id / "summary.json"
            if path.is_file():
                done[p.id] = RunSummary.from_json(json.loads(path.read_text()))
    todo = [p for p in points if p.id not in done]
    needed = sum(trace_output_bytes(p.config, record) for p in todo[:1]) * len(todo)
    if not (resume and holds_outputs(out)):
        out = prepare_output_directory(out, force, needed, f"the outputs of {len(todo)} runs")
    jobs = [
        TraceJob(f"run {p.id}", p.config, out / "runs" / p.id, record, summary_only=not record)
        for p in todo
    ]
    with StopOnInterrupt() as stop:  # what finished is written whole, whatever comes
        data, complete, failed = _run_and_record(base, spec, out, engine, points, todo, jobs, done)
    if complete and not stop.requested:
        data, _ = draw_pictures(out / "sweep.json", data, sweep_pictures(out, data), out)
    return SweepResult(out, data, complete, failed)


def _run_and_record(base, spec, out, engine, points, todo, jobs, done) -> tuple[dict, bool, int]:
    """The jobs run, and the sweep's records written (sweep.json, sweep.csv, sweep.md):
    what sweep.json holds, whether the sweep is complete, how many runs failed."""
    outcomes, complete = engine.run(jobs, report_failure, JobProgress("sweep"))
    errors = {p.id: o.error for p, o in zip(todo, outcomes, strict=True) if o.error}
    for p, o in zip(todo, outcomes, strict=True):
        if o.summary is not None:
            done[p.id] = o.summary
    runs = []
    for p in points:
        s = done.get(p.id)
        entry = {
            "id": p.id,
            "params": p.params,
            "status": "done" if s is not None else ("failed" if p.id in errors else "missing"),
            "summary": None if s is None else s.to_json(),
            "error": errors.get(p.id),
        }
        runs.append(entry)
    complete = complete and all(r["status"] == "done" for r in runs if r["status"] != "failed")
    data = {
        "complete": complete,
        "engine": engine.description,
        "parameters": spec.parameters([p.params for p in points]),
        "base_config": config_to_dict(base),
        "runs": runs,
        "provenance": provenance(),
    }
    return write_sweep_outputs(out, data), complete, len(errors)


# ------------------------------------------------------------------ outputs
def metric_rows(data: dict) -> list[dict]:
    """A row per run: id, status, its parameters and the main metrics."""
    keys = list(data["parameters"])
    rows = []
    for r in data["runs"]:
        row = {"id": r["id"], "status": r["status"]} | {k: r["params"].get(k) for k in keys}
        s = None if r["summary"] is None else RunSummary.from_json(r["summary"])
        for name, f in MAIN_METRICS.items():
            row[name] = None if s is None else f(s)
        rows.append(row)
    return rows


#: The metrics of the sweep's figures (``sweep_<metric>.png``).
FIGURE_METRICS = ("tracking_error_rms_mm", "alpha_x_mean", "beta_z_mean", "eta0_min")


def write_sweep_outputs(out: Path, data: dict) -> dict:
    """sweep.json (``data``, the figures listed missing: not drawn yet), sweep.csv and
    sweep.md; returns what sweep.json holds."""
    data = with_pictures_missing(data, out, [f"sweep_{m}.png" for m in FIGURE_METRICS])
    write_json(out / "sweep.json", data)
    rows = metric_rows(data)
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    atomic_write_text(out / "sweep.csv", buffer.getvalue())
    atomic_write_text(out / "sweep.md", sweep_table(data, rows))
    return data


def sweep_pictures(out: Path, data: dict) -> dict:
    """The sweep's figures (file name -> what draws it) from its sweep.json ``data``."""
    rows = metric_rows(data)
    return {
        f"sweep_{m}.png": (lambda m=m: plot_metric(data, rows, m, out / f"sweep_{m}.png"))
        for m in FIGURE_METRICS
    }


def _cell(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def sweep_table(data: dict, rows: list[dict]) -> str:
    done = sum(1 for r in data["runs"] if r["status"] == "done")
    lines = [
        f"{len(data['runs'])} runs ({done} done"
        + ("" if data["complete"] else ", incomplete")
        + f") on {data['engine']['scheduler']} with {data['engine']['workers']} workers.",
        "",
    ]
    if rows:
        header = list(rows[0])
        lines += ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        lines += ["| " + " | ".join(_cell(r[k]) for k in header) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def plot_metric(data: dict, rows: list[dict], metric: str, path: Path) -> Path:
    """``metric`` over each swept parameter: the mean over the runs sharing a value
    (the other parameters varied), each run a dot."""
    import matplotlib.pyplot as plt

    keys = list(data["parameters"])
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(4.2 * max(1, len(keys)), 3.6))
    axes = np.atleast_1d(axes)
    for ax, key in zip(axes, keys, strict=False):
        values = data["parameters"][key]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        pos = {v: (v if numeric else i) for i, v in enumerate(values)}
        means = []
        for v in values:
            ys = [r[metric] for r in rows if r[key] == v and r[metric] is not None]
            ax.plot([pos[v]] * len(ys), ys, "o", color="0.6", ms=3)
            means.append(np.mean(ys) if ys else np.nan)
        order = sorted(values, key=lambda v: pos[v])
        ax.plot(
            [pos[v] for v in order],
            [means[values.index(v)] for v in order],
            "-s",
            color="tab:blue",
            label="mean",
        )
        if numeric and len(values) > 2 and min(values) > 0 and max(values) / min(values) > 50:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel(metric)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{metric} over the swept parameters")
    fig.tight_layout()
    return save_figure(fig, path)
