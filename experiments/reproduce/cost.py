"""What a ``redres reproduce`` plan costs, estimated from its jobs before any runs.

Two estimates, both from the measured inputs in ``costs.json`` beside this module (each
with where it was measured; no figure is written here):

  * :func:`estimate` -- the older one, on ``WORKERS`` cores, from an earlier committed
    ``--full`` run alone (``earlier_full_run``): a tracing run of the paper's methods in
    kinematic mode costs ``KINEMATIC_S_PER_S`` of wall per simulated second (the mean of
    that run's single runs of methods 0, 1, 2), Drake's DiffIK ``DIFFIK_S_PER_S``; the
    peers, feed-forward and dynamic mode ``RATIO`` times the kinematic cost (30 s runs of
    each timed here, ``timed_here``); every job, tracing run or static climb, ``JOB_S``
    more (setting a diagram up, loading the arm, the engine's round trip; a climb's own
    steps): what is left of that run's wall time on its workers once its tracing runs are
    charged as above, over its jobs. So that run's plan costs its wall time by
    construction; what the estimate says of another plan is only as good as these inputs
    (the cores were shared by other sessions).
  * :func:`calibrated_estimate` -- the one ``redres reproduce`` prints before it starts:
    this machine timed now (:func:`calibrate`), times what is relative between job kinds,
    from the committed ``--full`` run (``committed_run``, the figures of
    docs/reproduce/reproduce.json; see the comment above ``TICK_RATIO``).
"""

from __future__ import annotations

import copy
import heapq
import json
import shutil
import statistics
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

from redres.diagrams.arm import arm_kinematics, start_posture
from redres.diagrams.scenario import resolve_scenario
from redres.experiments.compare import method_config
from redres.experiments.engine import ClimbJob, TraceJob
from redres.experiments.optimize import climb, task_directions
from redres.experiments.reproduce.settings import climb_key
from redres.experiments.trace_job import run_trace

__all__ = [
    "Calibration",
    "calibrate",
    "calibrated_estimate",
    "calibrated_text",
    "committed_run_costs",
    "estimate",
    "estimate_text",
]

#: The measured inputs (see the module docstring).
COSTS = json.loads(resources.files(__package__).joinpath("costs.json").read_text())
_EARLIER = COSTS["earlier_full_run"]
_HERE = COSTS["timed_here"]

WORKERS = _EARLIER["workers"]
_CURVE_S = _EARLIER["curve_s"]
KINEMATIC_S_PER_S = sum(_EARLIER["compare_wall_s"][k] for k in "012") / 3 / _CURVE_S
DIFFIK_S_PER_S = _EARLIER["compare_wall_s"]["diffik"] / _CURVE_S
#: Costs relative to a kinematic run of the paper's methods (the 30 s runs timed here;
#: dynamic mode: the largest of the paper's methods, after a first dynamic run's set-up).
RATIO = {
    "diffik_system": _HERE["run_30_s"]["diffik_system"] / _HERE["run_30_s"]["kinematic"],
    "pink": _HERE["run_30_s"]["pink"] / _HERE["run_30_s"]["kinematic"],
    "feedforward": 1.0,
    "dynamic": _HERE["run_30_s"]["dynamic"] / _HERE["run_30_s"]["kinematic"],
}
#: [s] per job: the earlier run's wall time on its workers less its tracing runs' cost.
JOB_S = (
    _EARLIER["workers"] * _EARLIER["wall_s"]
    - (_EARLIER["paper_runs"] * KINEMATIC_S_PER_S + _EARLIER["diffik_runs"] * DIFFIK_S_PER_S)
    * _CURVE_S
) / _EARLIER["jobs"]


def _trace_cost(config) -> tuple[float, str]:
    c = config.controller
    method = c.method
    if method == "diffik":
        per_s, kind = DIFFIK_S_PER_S, "diffik"
    elif method in RATIO:
        per_s, kind = KINEMATIC_S_PER_S * RATIO[method], str(method)
    else:
        per_s, kind = KINEMATIC_S_PER_S, "paper's methods"
    if config.simulation.mode == "dynamic":
        per_s *= RATIO["dynamic"]
        kind += ", dynamic"
    return per_s * config.simulation.duration, kind


def estimate(jobs) -> dict:
    """The plan's estimated wall time [s] on ``WORKERS`` cores, and its parts."""
    cost, counts, parts = 0.0, Counter(), Counter()
    for job in jobs:
        if isinstance(job, TraceJob):
            s, kind = _trace_cost(job.config)
            s += JOB_S
        elif isinstance(job, ClimbJob):
            kind = f"climb ({job.numeric_method})"
            s = JOB_S
        else:
            raise TypeError(f"unknown job {job!r}")
        cost += s
        counts[kind] += 1
        parts[kind] += s
    return {
        "wall_s": cost / WORKERS,
        "cpu_s": cost,
        "jobs": len(jobs),
        "counts": dict(counts),
        "cpu_s_by_kind": {k: round(v, 1) for k, v in parts.items()},
        "workers": WORKERS,
    }


def estimate_text(e: dict) -> str:
    """One sentence for the report's settings."""
    kinds = ", ".join(f"{n} {k} ({e['cpu_s_by_kind'][k]:.0f} s)" for k, n in e["counts"].items())
    return (
        f"Estimated before running: {e['wall_s'] / 3600:.2f} h on {e['workers']} cores "
        f"({e['jobs']} jobs: {kinds}; costs per job from the committed --full run and 30 s "
        "runs, experiments/reproduce/cost.py)."
    )


# ------------------------------------------------------------ calibrated on this machine
# The estimate printed before ``redres reproduce`` starts comes from the machine it runs
# on. ``calibrate`` times, here and now, one short tracing job of method 0 (its set-up and
# its ticks apart) and a short climb (its steps); ``calibrated_estimate`` charges every job
# of the plan with these, times what is relative between job kinds, taken from the
# committed --full run (costs.json's ``committed_run``, from docs/reproduce/reproduce.json:
# ``committed_run_costs``):
#
#   * a tick of method k costs TICK_RATIO[k] ticks of method 0: the committed run's mean
#     wall per tick over its whole-curve runs from the random starts (methods 0, 1, 2,
#     DiffIK) and of its single runs (the peers, against method 0's single run); dynamic
#     mode RATIO["dynamic"] as above;
#   * a climb runs as many steps as the committed run's climb of the same kind from the
#     same start (the starts are the same for a seed: the first K of K' > K), capped at
#     the plan's cap; a start it has no climb for: the mean over its starts (capped);
#   * a climb step of each kind costs STEP_RATIO steps of the eta0 analytic climb, and a
#     climb job's set-up (the arm, the posture picture) CLIMB_SETUP_RATIO of a tracing
#     job's (``timed_here``: one after the other in one process on this machine).
#
# The wall time is then the time already spent (the start postures' IK, the calibration),
# the cluster's start (CLUSTER_SETUPS tracing set-ups: the workers' processes and their
# first imports), the plan's jobs list-scheduled in their order on the workers, and the
# report (REPORT_SETUPS set-ups: the figures); these two are fitted on runs here.

#: Ticks per simulated second (the controller's 200 Hz).
TICKS_PER_S = 200.0
_RUN = COSTS["committed_run"]
TICK_RATIO = {
    0: 1.0,
    1: _RUN["tick_us_starts"]["1"] / _RUN["tick_us_starts"]["0"],
    2: _RUN["tick_us_starts"]["2"] / _RUN["tick_us_starts"]["0"],
    "diffik": _RUN["tick_us_starts"]["diffik"] / _RUN["tick_us_starts"]["0"],
    "diffik_system": _RUN["tick_us_compare"]["diffik_system"] / _RUN["tick_us_compare"]["0"],
    "pink": _RUN["tick_us_compare"]["pink"] / _RUN["tick_us_compare"]["0"],
    "feedforward": 1.0,
}


def _climb_kind(name: str) -> tuple[str, str, str]:
    """``"eta0_numeric_fixed_step"`` -> ``("eta0", "numeric", "fixed_step")``."""
    for gradient in ("_analytic_", "_numeric_"):
        if gradient in name:
            measure, method = name.split(gradient)
            return measure, gradient.strip("_"), method
    raise ValueError(f"{name!r}: not MEASURE_GRADIENT_METHOD")


_STEP_MS = {_climb_kind(k): v for k, v in _HERE["step_ms"].items()}
STEP_RATIO = {k: v / _STEP_MS[("eta0", "analytic", "climb")] for k, v in _STEP_MS.items()}
CLIMB_SETUP_RATIO = _HERE["climb_setup_s"] / _HERE["trace_setup_s"]
#: The committed run's climbs from its random starts 0, 1, ...: steps per climb.
COMMITTED_STEPS = {_climb_kind(k): v for k, v in _RUN["climb_steps"].items()}
#: The committed run's climbs from the default start (its optimize_*/).
COMMITTED_DEFAULT_STEPS = {_climb_kind(k): v for k, v in _RUN["default_climb_steps"].items()}
#: The cluster's start when the calibration ran in this process (on the workers it is
#: spent before the estimate), and the report after the jobs, in tracing set-ups.
CLUSTER_SETUPS = COSTS["fitted"]["cluster_setups"]
REPORT_SETUPS = COSTS["fitted"]["report_setups"]


def committed_run_costs(data: dict) -> dict:
    """costs.json's ``committed_run`` (without its ``source``) from a ``--full`` run's
    reproduce.json ``data``: the mean wall per tick of each method's runs from the random
    starts and of the single runs, and every climb's steps."""
    runs = data["data"]["runs"]["base"]

    def mean_tick(k: str) -> float:
        return statistics.mean(s[k]["wall_time_per_tick_us"] for s in runs if s.get(k))

    compare = {k: s for k, s in data["compare"].items() if s is not None}
    climbs = data["data"]["climbs"]["base"]
    names = {"_".join(kind): climb_key(*kind) for kind in COMMITTED_STEPS}
    return {
        "tick_us_starts": {k: mean_tick(k) for k in ("0", "1", "2", "diffik")},
        "tick_us_compare": {
            k: 1e6 * compare[k]["wall_time_s"] / compare[k]["ticks"]
            for k in ("0", "diffik_system", "pink")
        },
        "climb_steps": {n: [c[key]["iterations"] for c in climbs] for n, key in names.items()},
        "default_climb_steps": {n: data["optimize"][key]["iterations"] for n, key in names.items()},
    }


#: The calibration's tracing job [s simulated] (300 ticks) and climb [steps].
CALIBRATION_DURATION_S = 1.5
CALIBRATION_STEPS = 300


@dataclass
class Calibration:
    """This machine, timed now: a tracing job's set-up [s] (building the diagram, writing
    the outputs), a tick of method 0 [s], a step of the eta0 analytic climb [s]."""

    setup_s: float
    tick_s: float
    step_s: float
    took_s: float = 0.0  # what the calibration itself took [s]
    on_workers: bool = False  # timed on the engine's workers (the cluster started)


def calibrate(config) -> Calibration:
    """Times one tracing job of method 0 over ``CALIBRATION_DURATION_S`` (its ticks
    apart from the rest, from the run's own ``wall_time_s``; after an untimed run of 10
    ticks that pays the process's first imports) and ``CALIBRATION_STEPS`` steps of the
    eta0 analytic climb (after an untimed climb of one step), from ``config``'s start, in
    this process."""
    started = time.perf_counter()
    c = method_config(config, 0)
    c = copy.deepcopy(c)
    c.simulation.duration = CALIBRATION_DURATION_S
    warm = copy.deepcopy(c)
    warm.simulation.duration = 0.05  # the process's first run: its imports, not timed
    with tempfile.TemporaryDirectory(prefix="redres-calibration-") as tmp:
        run_trace(resolve_scenario(warm), Path(tmp), record=False)
        t = time.perf_counter()
        run = run_trace(resolve_scenario(c), Path(tmp), record=False)
        job_s = time.perf_counter() - t
    ticks_s = run.summary.wall_time_s
    tick_s = ticks_s / max(run.summary.ticks, 1)
    kin = arm_kinematics(config)
    q0 = start_posture(config, kin)
    x_C, z_C = task_directions(config)
    # A climb of one step first (the process's first: its imports and caches, not
    # timed), then CALIBRATION_STEPS steps.
    climb(kin, q0, x_C, z_C, "eta0", "analytic", max_iterations=1)
    t = time.perf_counter()
    result = climb(kin, q0, x_C, z_C, "eta0", "analytic", max_iterations=CALIBRATION_STEPS)
    step_s = (time.perf_counter() - t) / max(result.iterations, 1)
    return Calibration(max(job_s - ticks_s, 0.0), tick_s, step_s, time.perf_counter() - started)


@dataclass
class CalibrationJob:
    """``calibrate`` as a job of the engine: run on the workers that will run the plan,
    at the same time on each, so that it sees what they will see (their processes, the
    cores they share with each other and with whatever else runs)."""

    label: str
    config: object
    out: Path

    result_file = "calibration.json"

    def run(self, tmp: Path) -> None:
        cal = calibrate(self.config)
        (tmp / self.result_file).write_text(json.dumps(asdict(cal)))

    def keep(self, name: str) -> bool:
        return True

    @staticmethod
    def result(data: bytes) -> Calibration:
        return Calibration(**json.loads(data))


def calibrate_on(engine, config, folder: Path, workers: int) -> Calibration:
    """One ``CalibrationJob`` per worker of ``engine``, all at once; their mean, with
    ``took_s`` the whole of it (the cluster's start and the workers' first imports among
    it). In this process when no worker returned one."""
    started = time.perf_counter()
    jobs = [
        CalibrationJob(f"calibration {i}", config, folder / f"worker_{i}")
        for i in range(max(workers, 1))
    ]
    try:
        outcomes, _ = engine.run(jobs)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    done = [o.summary for o in outcomes if o.done]
    if not done:
        return calibrate(config)
    n = len(done)
    return Calibration(
        sum(c.setup_s for c in done) / n,
        sum(c.tick_s for c in done) / n,
        sum(c.step_s for c in done) / n,
        time.perf_counter() - started,
        on_workers=True,
    )


def _climb_steps(job, start: int | None) -> float:
    key = (job.measure, job.gradient, job.numeric_method)
    if start is None:
        steps = COMMITTED_DEFAULT_STEPS[key]
        return min(steps, job.max_iterations)
    committed = COMMITTED_STEPS[key]
    if start < len(committed):
        return min(committed[start], job.max_iterations)
    return sum(min(s, job.max_iterations) for s in committed) / len(committed)


def job_cost(job, start: int | None, cal: Calibration) -> tuple[float, str]:
    """One job's cost [s] on one worker under ``cal``, and its kind."""
    if isinstance(job, TraceJob):
        c = job.config
        method = c.controller.method
        ratio = TICK_RATIO.get(method, 1.0)
        kind = "paper's methods" if method in (0, 1, 2) else str(method)
        if c.simulation.mode == "dynamic":
            ratio *= RATIO["dynamic"]
            kind += ", dynamic"
        ticks = c.simulation.duration * TICKS_PER_S
        return cal.setup_s + ticks * cal.tick_s * ratio, kind
    if isinstance(job, ClimbJob):
        key = (job.measure, job.gradient, job.numeric_method)
        steps = _climb_steps(job, start)
        return (
            cal.setup_s * CLIMB_SETUP_RATIO + steps * cal.step_s * STEP_RATIO[key],
            f"climb ({job.numeric_method})",
        )
    raise TypeError(f"unknown job {job!r}")


def makespan(costs, workers: int) -> float:
    """The jobs, in their order, each to the first worker free (as the engine's queue)."""
    free = [0.0] * max(workers, 1)
    for s in costs:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def calibrated_estimate(
    jobs, starts, cal: Calibration, workers: int = WORKERS, spent_s: float = 0.0
) -> dict:
    """The plan's wall time [s] on ``workers`` from this machine's ``cal``: ``spent_s``
    (already spent before the jobs), the cluster's start, the jobs (``starts``: each
    job's random start, None for the default start's), the report."""
    costs, counts, parts = [], Counter(), Counter()
    for job, start in zip(jobs, starts, strict=True):
        s, kind = job_cost(job, start, cal)
        costs.append(s)
        counts[kind] += 1
        parts[kind] += s
    jobs_s = makespan(costs, workers)
    fixed = (REPORT_SETUPS + (0.0 if cal.on_workers else CLUSTER_SETUPS)) * cal.setup_s
    return {
        "wall_s": spent_s + fixed + jobs_s,
        "jobs_wall_s": jobs_s,
        "fixed_s": fixed,
        "spent_s": spent_s,
        "cpu_s": sum(costs),
        "jobs": len(costs),
        "counts": dict(counts),
        "cpu_s_by_kind": {k: round(v, 1) for k, v in parts.items()},
        "workers": workers,
        "calibration": {
            "setup_s": cal.setup_s,
            "tick_us": 1e6 * cal.tick_s,
            "step_ms": 1e3 * cal.step_s,
            "took_s": cal.took_s,
            "on_workers": cal.on_workers,
        },
    }


def calibrated_text(e: dict) -> str:
    """The sentence printed before the run starts (and kept in the report)."""
    c = e["calibration"]
    kinds = ", ".join(f"{n} {k} ({e['cpu_s_by_kind'][k]:.0f} s)" for k, n in e["counts"].items())
    return (
        f"Estimated before running: {e['wall_s']:.0f} s on {e['workers']} workers "
        f"({e['jobs']} jobs: {kinds}), from a calibration "
        f"{'on the workers' if c.get('on_workers') else 'here'} ({c['took_s']:.1f} s: a tracing "
        f"job's set-up {c['setup_s']:.2f} s, {c['tick_us']:.0f} us a tick, "
        f"{c['step_ms']:.2f} ms a climb step) and the committed --full run's relative costs "
        "(experiments/reproduce/cost.py)."
    )
