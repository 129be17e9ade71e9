"""What a ``redres reproduce`` plan costs on 2 cores, estimated from its jobs before any
runs (issue 21: ``--full`` within about 2 hours).

The costs per job, and where they come from:

  * a tracing run of the paper's methods in kinematic mode: ``KINEMATIC_S_PER_S`` =
    0.02924 s of wall per simulated second, the mean of the committed ``--full`` run's
    single runs of methods 0, 1, 2 (docs/reproduce/reproduce.json, ``compare``: 19.68,
    20.03, 15.40 s for 628.3 s, 125660 ticks each, two at a time on 2 cores);
  * Drake's DiffIK: 61.67 s for the same 628.3 s there (``DIFFIK_S_PER_S``);
  * the peers, feed-forward and dynamic mode: ``RATIO`` x the kinematic cost, from 30 s runs
    of each, one after the other in one process on this machine (shared, noisy):
    kinematic methods 0 / 2 0.86 s each, feed-forward 0.77 s, DifferentialInverse-
    KinematicsSystem 0.99 s, pink 1.62 s, dynamic mode (1 ms plant step, Drake's
    InverseDynamicsController) 3.35 s (method 0), 3.03 s (method 2), 3.32 s (method 1),
    after a first dynamic run (8.37 s: set-up) -- the largest of them is taken;
  * every job, tracing run or static climb: ``JOB_S`` = 1.336 s (setting a diagram up,
    loading the arm, the engine's round trip; a climb's own steps), what is left of the
    committed ``--full`` run's 5523 s once its tracing runs are charged as above: on 2
    workers, 483 runs of the paper's methods and 21 of DiffIK of 628.3 s are 10166 s of
    the 11047 s of CPU; the other 880 s over its 659 jobs (155 of them climbs). A short
    run here (137 jobs of 3-4 s, the machine shared) took 215 s of wall, about 2.4 s of
    CPU per job: under load the overhead is larger than this.

The estimate is the jobs' summed cost over ``WORKERS`` = 2, so the committed ``--full``
plan costs its 5523 s by construction; what it says of a new plan is only as good as
these inputs (the two cores are shared by other sessions here).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = [
    "Calibration",
    "calibrate",
    "calibrated_estimate",
    "calibrated_text",
    "estimate",
    "estimate_text",
]

WORKERS = 2
KINEMATIC_S_PER_S = (19.678951991998474 + 20.026408969999466 + 15.39673787600077) / 3 / 628.3
DIFFIK_S_PER_S = 61.669933420000234 / 628.3
#: Costs relative to a kinematic run of the paper's methods (30 s runs, see above).
RATIO = {
    "diffik_system": 0.99 / 0.86,
    "pink": 1.62 / 0.86,
    "feedforward": 1.0,
    "dynamic": 3.35 / 0.86,
}
#: [s] per job, the committed --full run's residual (see above).
JOB_S = (2 * 5523.311974445 - (483 * 3 * KINEMATIC_S_PER_S * 628.3 / 3
                                + 21 * DIFFIK_S_PER_S * 628.3)) / 659  # fmt: skip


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
    from redres.experiments.engine import ClimbJob, TraceJob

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
# Issue 34: the estimate printed before ``redres reproduce`` starts comes from the machine
# it runs on. ``calibrate`` times, here and now, one short tracing job of method 0 (its
# set-up and its ticks apart) and a short climb (its steps); ``calibrated_estimate``
# charges every job of the plan with these, times what is relative between job kinds,
# taken from the committed --full run (docs/reproduce/reproduce.json):
#
#   * a tick of method k costs TICK_RATIO[k] ticks of method 0: the committed run's mean
#     wall per tick over its 20 whole-curve runs from the random starts (0: 155.3, 1: 170.7,
#     2: 171.9, DiffIK 257.5 us) and of its single runs (diffik_system 217.2, pink 341.4
#     against method 0's 149.2 us); dynamic mode RATIO["dynamic"] as above;
#   * a climb runs as many steps as the committed run's climb of the same kind from the
#     same start (the starts are the same for a seed: the first K of K' > K), capped at
#     the plan's cap; a start it has no climb for: the mean over its 20 starts (capped);
#   * a climb step of each kind costs STEP_RATIO steps of the eta0 analytic climb, and a
#     climb job's set-up (the arm, the posture picture) CLIMB_SETUP_RATIO of a tracing
#     job's (timed one after the other in one process on this machine, 300 steps each,
#     shared and noisy: analytic eta0 0.76, alpha_x 0.68, alpha_z 0.66, beta_z 1.12 ms,
#     forward differences 1.15 ms, one coordinate-search step 4.4 ms; set-up 0.9 s
#     against a tracing job's 2.1 s).
#
# The wall time is then the time already spent (the start postures' IK, the calibration),
# the cluster's start (CLUSTER_SETUPS tracing set-ups: the workers' processes and their
# first imports), the plan's jobs list-scheduled in their order on the workers, and the
# report (REPORT_SETUPS set-ups: the figures). CLUSTER_SETUPS and REPORT_SETUPS are the
# two figures fitted on runs here (the note of issue 34 gives them).

#: Ticks per simulated second (the controller's 200 Hz, 125660 ticks for 628.3 s).
TICKS_PER_S = 200.0
TICK_RATIO = {
    0: 1.0,
    1: 170.68461277375505 / 155.26755588214297,
    2: 171.86674660910845 / 155.26755588214297,
    "diffik": 257.5192904786729 / 155.26755588214297,
    "diffik_system": 217.15451704599647 / 149.2351361769721,
    "pink": 341.4321789193176 / 149.2351361769721,
    "feedforward": 1.0,
}
STEP_RATIO = {
    ("eta0", "analytic", "climb"): 1.0,
    ("alpha_x", "analytic", "climb"): 0.675 / 0.759,
    ("alpha_z", "analytic", "climb"): 0.655 / 0.759,
    ("beta_z", "analytic", "climb"): 1.118 / 0.759,
    ("eta0", "numeric", "climb"): 1.154 / 0.759,
    ("eta0", "numeric", "fixed_step"): 1.154 / 0.759,
    ("eta0", "numeric", "coordinate"): 4.404 / 0.759,
}
CLIMB_SETUP_RATIO = 0.9 / 2.1
#: The committed --full run's climbs from its random starts 0..19: steps per climb.
COMMITTED_STEPS = {
    ("eta0", "analytic", "climb"): [2006, 1209, 2013, 2622, 1694, 1200, 1554, 1216, 1655,
                                    1303, 6620, 7758, 1393, 1330, 1975, 1268, 1071, 8459,
                                    1376, 6881],
    ("eta0", "numeric", "climb"): [1187, 652, 2495, 3119, 2160, 383, 946, 648, 833, 914,
                                   11386, 12515, 494, 1819, 1582, 1787, 1560, 3991, 995,
                                   2349],
    ("alpha_x", "analytic", "climb"): [8514, 2688, 8223, 6672, 8229, 7309, 10318, 2667, 9468,
                                       7941, 7021, 8012, 6874, 11534, 7442, 12398, 8265,
                                       6933, 7656, 6956],
    ("alpha_z", "analytic", "climb"): [50000, 34470, 8841, 28191, 5552, 45269, 31377, 34283,
                                       31611, 33183, 4715, 4548, 26754, 34948, 39953, 27136,
                                       39577, 50000, 31995, 50000],
    ("beta_z", "analytic", "climb"): [12924, 4428, 5330, 753, 4363, 3175, 3376, 4376, 15100,
                                      3177, 11900, 5525, 4353, 10465, 13556, 16130, 2044,
                                      6010, 12610, 11124],
    ("eta0", "numeric", "fixed_step"): [8, 139, 321, 60, 282, 36, 229, 138, 167, 247, 158,
                                        241, 41, 252, 355, 104, 68, 215, 261, 83],
    ("eta0", "numeric", "coordinate"): [169, 172, 315, 293, 176, 64, 135, 18, 137, 181, 149,
                                        185, 45, 123, 299, 138, 53, 102, 280, 91],
}  # fmt: skip
#: The committed run's climbs from the default start (its optimize_*/).
COMMITTED_DEFAULT_STEPS = {
    ("eta0", "analytic", "climb"): 7662,
    ("eta0", "numeric", "climb"): 3126,
    ("alpha_x", "analytic", "climb"): 7074,
    ("alpha_z", "analytic", "climb"): 50000,
    ("beta_z", "analytic", "climb"): 9911,
    ("eta0", "numeric", "fixed_step"): 99,
    ("eta0", "numeric", "coordinate"): 85,
}
#: The cluster's start when the calibration ran in this process (on the workers it is
#: spent before the estimate), and the report after the jobs, in tracing set-ups: fitted
#: on a small run here (43 jobs at load 10: the cluster 10 s, the report 5.2 s against a
#: set-up of 2.1 s).
CLUSTER_SETUPS = 5.0
REPORT_SETUPS = 2.5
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
    import copy
    import tempfile
    import time
    from pathlib import Path

    from redres.diagrams.arm import arm_kinematics, start_posture
    from redres.diagrams.scenario import resolve_scenario
    from redres.experiments.compare import method_config
    from redres.experiments.optimize import climb, task_directions
    from redres.experiments.trace_job import run_trace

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
    import shutil
    import time

    started = time.perf_counter()
    jobs = [CalibrationJob(f"calibration {i}", config, folder / f"worker_{i}") for i in
            range(max(workers, 1))]  # fmt: skip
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
    from redres.experiments.engine import ClimbJob, TraceJob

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
    import heapq

    free = [0.0] * max(workers, 1)
    for s in costs:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def calibrated_estimate(jobs, starts, cal: Calibration, workers: int = WORKERS,
                        spent_s: float = 0.0) -> dict:  # fmt: skip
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
