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

from collections import Counter

__all__ = ["estimate", "estimate_text"]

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
        "runs, experiments/reproduce_cost.py)."
    )
