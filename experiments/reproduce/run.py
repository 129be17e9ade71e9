"""``redres reproduce``: the paper's experiments, its numbers beside ours, a verdict per
claim by one rule (``reproduce.claims``), and the conditions under which each claim holds.

Runs, on the Dask engine, into ``--out DIR``:

  * ``compare/`` -- the methods 0, 1, 2, Drake's DiffIK and the peers (``PEERS``, as
    illustration) on the paper's task from the default start, recorded (the pictures
    of Figs. 6-8; over 60 s by default, the whole curve with ``--full``);
  * ``optimize_<measure>_<gradient>/`` -- the static climbs of Figs. 2, 4, 5 from the
    default start (their pictures);
  * ``starts/`` -- the tracing task from K random start postures, the paper's methods
    (and DiffIK with ``--full``): the paired effects the verdicts of Figs. 7-8 rest on;
  * ``climbs/start_SS/`` -- the static climbs from the first random starts: the paired
    effects of Figs. 2, 4, 5;
  * ``conditions/<condition>/`` -- the same (fewer starts) with one parameter the paper
    does not give changed (the tracking slack weight w1, the joint-velocity weight Q,
    w_alpha, the start posture at the paper's eta0 = 0.023, the force formulation, and
    Fig. 7 where posture could matter: ``reproduce.fig7``), over ``condition_duration``
    (with a base of their own when it is shorter than the starts'); with ``--conditions``
    or ``--full`` only;

then writes ``reproduce.json`` and ``REPORT.md`` (every claim with its verdict and
effect, the conditions study, the data to rebuild the report with ``--report-only``,
the provenance, what the run leaves to ``--full``) -- the results, before any figure:
compare/comparison.json, starts/starts.json and reproduce.json list their figures in a
``pictures`` block (``experiments.pictures``), which says which are missing when a stop
signal came while they were drawn (``redres plots DIR`` draws them). Before the jobs
start it prints
its estimated wall time, from a calibration on the engine's workers
(``reproduce.cost``). No parameter is tuned to reach a number of the paper.

The modules: ``settings`` (what runs), ``plan`` (the jobs and their slots), this one
(running them and collecting their results), ``claims`` and ``judge`` (the verdicts),
``fig7`` (Fig. 7's conditions and the bounds' tolerance), ``cost`` (the estimate),
``report`` and ``figures`` (REPORT.md and its pictures).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from redres.diagrams.config import Config
from redres.diagrams.interrupt import StopOnInterrupt, Stopped, received_stop_signal
from redres.experiments.compare import (
    comparison_pictures,
    run_metrics,
    start_configurations,
    starts_data,
    starts_pictures,
    write_comparison,
    write_starts,
)
from redres.experiments.engine import Engine
from redres.experiments.outputs import atomic_write_text, prepare_output_directory, write_json
from redres.experiments.pictures import draw_pictures, with_pictures_missing
from redres.experiments.progress import JobProgress
from redres.experiments.provenance import provenance
from redres.experiments.reproduce.claims import PAPER
from redres.experiments.reproduce.cost import (
    Calibration,
    calibrate,
    calibrate_on,
    calibrated_estimate,
    calibrated_text,
)
from redres.experiments.reproduce.fig7 import bounds_tolerances, condition_config_params
from redres.experiments.reproduce.figures import report_pictures
from redres.experiments.reproduce.judge import judge
from redres.experiments.reproduce.plan import Configs, Plan, plan_jobs, reproduce_configs
from redres.experiments.reproduce.report import report_markdown
from redres.experiments.reproduce.settings import (
    CONDITION_METHODS,
    DEFAULT,
    METHODS,
    ReproduceSettings,
    left_to_full,
)
from redres.experiments.sweep import apply_overrides
from redres.experiments.trace_job import trace_output_bytes

__all__ = ["rebuild_report", "run_reproduce", "write_report"]


@dataclass
class Results:
    """The plan's results, sorted into place (None where a job failed)."""

    compare: dict  # method -> RunSummary
    default_climbs: dict  # climb key -> its record
    runs: dict  # condition -> per start, method -> run_metrics
    climbs: dict  # condition -> per start, climb key -> its record


def run_reproduce(
    config: Config,
    out: Path,
    engine: Engine,
    settings: ReproduceSettings = DEFAULT,
    seed: int = 0,
    record: bool = True,
    force: bool = False,
    calibration: Calibration | None = None,
) -> dict:
    """Every experiment, then REPORT.md and reproduce.json in ``out``. Before the jobs
    start, the estimate of the wall time from ``calibration`` (None: ``calibrate`` on
    this machine now) is printed on stderr."""
    started = time.perf_counter()
    configs = reproduce_configs(config, settings)
    in_flight = getattr(engine, "workers", None) or os.cpu_count() or 1
    out = _prepare_output(out, configs, settings, record, force, in_flight)
    starts = start_configurations(configs.runs, settings.starts, seed)
    plan = plan_jobs(configs, settings, starts, out, record)
    if calibration is None:  # on the engine's workers (the cluster starts here)
        if isinstance(engine, Engine):
            calibration = calibrate_on(engine, configs.runs, out / ".calibration", in_flight)
            if received_stop_signal() is not None:  # during the start: nothing ran yet
                raise Stopped(received_stop_signal())
        else:
            calibration = calibrate(configs.runs)
    spent = time.perf_counter() - started
    starts_of = [slot.start for slot in plan.slots]
    estimated = calibrated_estimate(plan.jobs, starts_of, calibration, in_flight, spent)
    print(calibrated_text(estimated), file=sys.stderr, flush=True)
    # Before the runs, not after: the tolerances load Numba's kernels in this process and
    # sample postures, which would delay the outputs of a reproduction stopped by Ctrl-C.
    bounds = {name: bounds_tolerances(c) for name, c in configs.by_condition.items()}
    jobs_started = time.perf_counter()
    # From the jobs' start to the results written, a stop signal is a request: the jobs
    # that finished are collected, the data, the verdicts and REPORT.md written whole,
    # and (after one) no figure is drawn, so that the command returns within a second.
    with StopOnInterrupt() as stop:
        outcomes, complete = engine.run(plan.jobs, None, JobProgress("reproduce"))
        jobs_s = time.perf_counter() - jobs_started
        results = _collect(plan, outcomes, configs.runs_of, settings, len(starts))
        timings = {"before_jobs_s": jobs_started - started, "jobs_s": jobs_s}
        compare = write_comparison(out / "compare", _by_method(results), complete)
        main = _write_starts(
            out / "starts", configs.runs, settings, seed, starts, results, complete
        )
        data = _reproduce_data(configs, settings, seed, estimated, complete, results, main, bounds)
        data["timings_s"] = timings
        data |= judge(data)
        data = with_pictures_missing(data, out, list(report_pictures(out, data)))
        _write_timed_report(out, configs.compare, data, started, jobs_s)
    if not complete or stop.requested:
        return data
    for results, data_of, pictures in (
        (
            out / "compare" / "comparison.json",
            compare,
            comparison_pictures(out / "compare", compare),
        ),
        (out / "starts" / "starts.json", main, starts_pictures(out / "starts", main)),
    ):
        _, finished = draw_pictures(results, data_of, pictures, results.parent)
        if not finished:  # a stop signal: the rest is not drawn either
            return data
    data, finished = draw_pictures(out / "reproduce.json", data, report_pictures(out, data), out)
    if finished:  # the wall time with the figures
        _write_timed_report(out, configs.compare, data, started, jobs_s)
    return data


def _write_timed_report(
    out: Path, config: Config, data: dict, started: float, jobs_s: float
) -> None:
    """reproduce.json and REPORT.md, with the wall time up to now."""
    timings = data["timings_s"]
    timings["total_s"] = time.perf_counter() - started
    timings["after_jobs_s"] = timings["total_s"] - timings["before_jobs_s"] - jobs_s
    write_report(out, config, data)


def _prepare_output(
    out: Path,
    configs: Configs,
    settings: ReproduceSettings,
    record: bool,
    force: bool,
    in_flight: int,
) -> Path:
    """``out`` made ready (``prepare_output_directory``), with room for the runs."""
    n_study = len(CONDITION_METHODS) * settings.condition_starts
    n_study *= len(configs.conditions) - 1 + configs.study_base
    n_runs = len(METHODS) + len(settings.starts_methods) * settings.starts + n_study
    # The starts' and conditions' runs keep only summary.json: their logs live in a job's
    # temporary folder, so at most one per worker at a time needs room.
    needed = trace_output_bytes(configs.compare, record, len(METHODS)) + trace_output_bytes(
        configs.runs, False, min(n_runs - len(METHODS), in_flight)
    )
    return prepare_output_directory(out, force, needed, f"the outputs of {n_runs} runs")


def _write_starts(
    out: Path,
    config: Config,
    settings: ReproduceSettings,
    seed: int,
    starts: list,
    results: Results,
    complete: bool,
) -> dict:
    """starts/: the base's runs from the random starts as ``redres compare --starts``
    writes them (starts.json, starts.md; starts.png is drawn after the results)."""
    methods = settings.starts_methods
    metrics = [[runs.get(str(k)) for k in methods] for runs in results.runs["base"]]
    return write_starts(out, starts_data(config, seed, starts, methods, metrics, complete))


def _reproduce_data(
    configs: Configs,
    settings: ReproduceSettings,
    seed: int,
    estimated: dict,
    complete: bool,
    results: Results,
    main: dict,
    bounds: dict,
) -> dict:
    """reproduce.json's content before the timings and the verdicts (``judge`` adds
    them); ``bounds``: each condition's ``bounds_tolerances``."""
    return {
        "provenance": provenance(),
        "complete": complete,
        "settings": {
            "starts": settings.starts,
            "starts_duration_s": configs.runs.simulation.duration,
            "climb_starts": settings.climb_starts,
            "climb_iterations": settings.climb_iterations,
            "condition_starts": settings.condition_starts,
            "condition_duration_s": configs.study.simulation.duration,
            "estimate": calibrated_text(estimated),
            "estimated": estimated,
            "estimated_wall_s": estimated["wall_s"],
            "seed": seed,
            "compare_duration_s": configs.compare.simulation.duration,
            "conditions": settings.conditions,
            "starts_methods": [str(k) for k in settings.starts_methods],
            "left_to_full": left_to_full(settings, configs.compare, configs.runs),
        },
        "paper": PAPER,
        "compare": {
            str(k): None if s is None else s.to_json() for k, s in _by_method(results).items()
        },
        "optimize": results.default_climbs,
        "starts": {k: main[k] for k in ("count", "seed", "methods", "duration_s", "statistics")},
        "data": {
            "conditions": configs.conditions,
            "bounds": bounds,
            "formulations": {
                name: c.controller.formulation for name, c in configs.by_condition.items()
            },
            "runs": results.runs,
            "climbs": results.climbs,
        },
    }


def _by_method(results: Results) -> dict:
    return {k: results.compare.get(str(k)) for k in METHODS}


def _collect(plan: Plan, outcomes, conditions, settings, n_starts) -> Results:
    """The results of the plan's jobs, each into its slot."""
    runs = {name: [{} for _ in range(n_starts)] for name in conditions}
    climbs = {name: [{} for _ in range(n_starts)] for name in conditions}
    compare, default_climbs = {}, {}
    for slot, outcome in zip(plan.slots, outcomes, strict=True):
        result = outcome.summary
        if slot.kind == "compare":
            compare[slot.key] = result
        elif slot.kind == "default_climb":
            default_climbs[slot.key] = None if result is None else _climb_record(result)
        elif slot.kind == "run":
            runs[slot.condition][slot.start][slot.key] = run_metrics(result)
        else:
            record = None if result is None else _climb_record(result)
            climbs[slot.condition][slot.start][slot.key] = record
    # Trim to the starts each condition ran.
    for name in conditions:
        k = settings.starts if name == "base" else settings.condition_starts
        runs[name] = runs[name][:k]
        kc = settings.climb_starts if name == "base" else settings.condition_starts
        climbs[name] = [c for c in climbs[name][:kc] if c]
    return Results(compare, default_climbs, runs, climbs)


#: What reproduce.json keeps of a climb's optimize.json.
_CLIMB_RECORD = (
    "measure",
    "gradient",
    "initial",
    "final",
    "iterations",
    "stopped_because",
    "tool_displacement_m",
    "initial_positions",
    "numeric_method",
    "measure_point",
)


def _climb_record(result: dict) -> dict:
    return {k: result[k] for k in _CLIMB_RECORD if k in result}


def write_report(out: Path, config: Config, data: dict) -> None:
    """reproduce.json and REPORT.md into ``out`` (the report last)."""
    write_json(out / "reproduce.json", data)
    atomic_write_text(out / "REPORT.md", report_markdown(config, data))


def _derive_bounds(config: Config, data: dict) -> None:
    """The bounds' tolerances of a reproduce.json written before they were derived
    (``reproduce.fig7``), from ``config`` with each condition's overrides."""
    d = data["data"]
    for name, params in d["conditions"].items():
        if "derivation" not in d["bounds"].get(name, {}):
            c = apply_overrides(config, condition_config_params(params), f"condition {name}")
            d["bounds"][name] = bounds_tolerances(c)


def rebuild_report(config: Config, out: Path) -> dict:
    """REPORT.md, the verdicts and the figures again from the reproduce.json of an
    earlier run in ``out`` (e.g. after the claims' wording changed), running nothing."""
    out = Path(out)
    data = json.loads((out / "reproduce.json").read_text())
    _derive_bounds(config, data)
    data |= judge(data)
    # The runs keep their provenance; the verdicts say which code judged them.
    data["judged"] = provenance()
    pictures = report_pictures(out, data)
    with StopOnInterrupt():  # the report is written whole, whatever comes
        write_report(out, config, with_pictures_missing(data, out, list(pictures)))
    data, _ = draw_pictures(out / "reproduce.json", data, pictures, out)
    return data
