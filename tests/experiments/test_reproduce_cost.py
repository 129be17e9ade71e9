"""The calibrated estimate of ``redres reproduce`` (experiments/reproduce/cost.py) on a
fake calibration, every figure derived by hand: the engine's queue, each job's cost scaled
by the calibration, and what the estimate adds."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from helpers import ROOT
from plans import FAKE_CALIBRATION as FAKE

from redres.diagrams.config import Config
from redres.experiments import compare
from redres.experiments.engine import ClimbJob, TraceJob
from redres.experiments.reproduce import cost as reproduce_cost
from redres.experiments.reproduce.cost import calibrated_estimate, makespan


def test_the_committed_run_s_costs_are_its_reproduce_json_s():
    """costs.json's committed_run, the relative costs of the calibrated estimate, is what
    docs/reproduce/reproduce.json says (each method's mean wall per tick, every climb's
    steps), not figures typed in."""
    data = json.loads((ROOT / "docs" / "reproduce" / "reproduce.json").read_text())
    committed = {k: v for k, v in reproduce_cost.COSTS["committed_run"].items() if k != "source"}
    assert committed == reproduce_cost.committed_run_costs(data)
    assert reproduce_cost.TICK_RATIO[1] == pytest.approx(
        committed["tick_us_starts"]["1"] / committed["tick_us_starts"]["0"]
    )


def test_makespan_is_the_engines_queue():
    # Two workers, jobs in their order each to the first one free.
    assert makespan([3.0, 1.0, 1.0, 1.0], 2) == 3.0  # 3 | 1 + 1 + 1
    assert makespan([1.0, 1.0, 3.0], 2) == 4.0  # 1 + 3 | 1
    assert makespan([2.0, 2.0], 1) == 4.0


def test_job_costs_scale_with_the_calibration():
    c = compare.method_config(Config(), 1)
    c.simulation.duration = 10.0  # 2000 ticks
    trace = TraceJob("t", c, Path("x"))
    s, kind = reproduce_cost.job_cost(trace, 0, FAKE)
    assert kind == "paper's methods"
    assert s == pytest.approx(1.0 + 2000 * 1e-4 * 170.68461277375505 / 155.26755588214297)
    slower = dataclasses.replace(FAKE, tick_s=2e-4)
    s2, _ = reproduce_cost.job_cost(trace, 0, slower)
    assert s2 - 1.0 == pytest.approx(2 * (s - 1.0))  # the ticks' part doubles
    # The eta0 analytic climb from start 0 ran 2006 steps in the committed run; capped.
    climb = ClimbJob("c", Config(), Path("y"), "eta0", "analytic", max_iterations=20000)
    s, kind = reproduce_cost.job_cost(climb, 0, FAKE)
    assert kind == "climb (climb)"
    assert s == pytest.approx(reproduce_cost.CLIMB_SETUP_RATIO + 2006 * 1e-3)
    capped = dataclasses.replace(climb, max_iterations=1000)
    assert reproduce_cost.job_cost(capped, 0, FAKE)[0] == pytest.approx(
        reproduce_cost.CLIMB_SETUP_RATIO + 1000 * 1e-3
    )
    # From the default start: its own committed climb (alpha_z: 50000 steps, capped).
    az = ClimbJob("c", Config(), Path("y"), "alpha_z", "analytic", max_iterations=20000)
    ratio = reproduce_cost.STEP_RATIO[("alpha_z", "analytic", "climb")]
    assert reproduce_cost.job_cost(az, None, FAKE)[0] == pytest.approx(
        reproduce_cost.CLIMB_SETUP_RATIO + 20000 * 1e-3 * ratio
    )


def test_the_estimate_adds_what_is_spent_the_cluster_the_jobs_and_the_report():
    c = compare.method_config(Config(), 0)
    c.simulation.duration = 5.0  # 1000 ticks: 1 s + 0.1 s on FAKE
    jobs = [TraceJob(f"t{i}", c, Path(f"x{i}")) for i in range(3)]
    e = calibrated_estimate(jobs, [0, 1, 2], FAKE, workers=2, spent_s=4.0)
    assert e["jobs_wall_s"] == pytest.approx(2 * 1.1)  # 1.1 + 1.1 | 1.1
    fixed = (reproduce_cost.CLUSTER_SETUPS + reproduce_cost.REPORT_SETUPS) * 1.0
    assert e["wall_s"] == pytest.approx(4.0 + fixed + 2.2)
    assert e["cpu_s"] == pytest.approx(3.3) and e["counts"] == {"paper's methods": 3}
    assert "Estimated before running: " in reproduce_cost.calibrated_text(e)
