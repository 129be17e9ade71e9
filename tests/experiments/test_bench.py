"""``redres bench --quick`` runs and writes a valid bench.json (no timing is asserted)."""

import json

import pytest

from redres.experiments.bench import run as bench_run
from redres.experiments.bench.precision import SCENARIOS
from redres.experiments.bench.size import QUICK, BenchSize

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

#: Every section for a few seconds: what is checked is bench.json's and bench.md's
#: structure, which does not depend on how long each section measures (QUICK: about
#: two minutes here). The precision runs' first second is the paper start's time with
#: the singular-region row at its bound (active rows in every pooled setting).
SMALL = BenchSize(
    quick=True,
    states=6,
    rounds=2,
    warm_start_ticks=20,
    osqp_states=5,
    osqp_rounds=1,
    simulation_s=1.0,
    collision_states=5,
    collision_rounds=1,
    startup_rounds=1,
    bus_s=0.5,
    precision_s=1.0,
    precision_ticks=5,
    precision_passes=1,
)


def test_bench_quick_writes_a_valid_bench_json(tmp_path, redres_main, monkeypatch):
    """``redres bench --quick`` through the CLI's main (in this process: the bench
    starts its own processes for the start-up and the simulation sections), the size
    it asks for recorded and the sections measured at SMALL."""
    asked = []
    measure = bench_run.run_bench

    def at_small_size(out, size):
        asked.append(size)
        return measure(out, SMALL)

    monkeypatch.setattr(bench_run, "run_bench", at_small_size)
    out = tmp_path / "bench"
    proc = redres_main("bench", "--quick", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # --quick is QUICK: 40 states in batches of the per-call, peers' and pose timings.
    assert asked == [QUICK] and QUICK.quick and QUICK.states == 40
    data = json.loads((out / "bench.json").read_text())
    assert data["complete"] and data["quick"]
    for key in ("analytic", "autodiff", "central_difference"):
        stats = data["jacobian_derivative_us"][key]
        assert set(stats) >= {"median", "p10", "p90"}
        assert 0 < stats["p10"] <= stats["median"] <= stats["p90"]
    for key in ("controller_tick_us", "diffik_tick_us", "simulation_tick_us"):
        assert data[key]["median"] > 0
    assert {"eta0_gradient", "alpha_x_gradient", "all_of_one_tick_dispatcher", "task_state"} <= set(
        data["measures_us"]
    )
    assert data["ratio_tick_vs_diffik"] > 0 and data["speedup_analytic_vs_autodiff"] > 0
    assert data["ratio_simulation_tick_vs_diffik"] == (
        data["simulation_tick_us"]["median"] / data["diffik_tick_us"]["median"]
    )
    # Iterations with and without the previous solution, both measured.
    ws = data["warm_start"]
    for scaling in (1, 10):
        for start in ("previous_solution", "zero"):
            assert ws[f"scaling_{scaling}_from_{start}"]["mean_iterations"] > 0
    p = data["provenance"]
    assert {"commit", "dirty", "date", "versions", "machine"} <= set(p)
    assert p["versions"]["drake"].startswith("1.51")
    assert data["analytic_vs_autodiff_max_abs_error"] < 1e-12  # what was timed is right
    assert data["diffik_status"].endswith("kSolutionFound")
    for mode in ("kinematic", "dynamic"):
        assert data["simulation"][f"real_time_factor_{mode}"]["real_time_factor"] > 0
    assert len(data["osqp_settings"]) == 8
    assert "controller tick / DiffIK" in (out / "bench.md").read_text()
    # The peers beside our tick, the PR2 alone with --quick.
    peers = data["peers"]
    assert peers["pink"]["tick_us"]["median"] > 0 and peers["ratio_tick_vs_diffik_system"] > 0
    assert "| pr2 | diffik_system |" in (out / "bench.md").read_text()
    # The pose task's tick beside Drake's DifferentialInverseKinematicsSystem on the same
    # pose trajectory of the Panda (experiments/bench/pose.py).
    pose = data["pose"]
    for name in ("pose_tick", "pose_qp", "diffik_system"):
        stats = pose[name]["tick_us"]
        assert 0 < stats["p10"] <= stats["median"] <= stats["p90"]
    for name in ("pose_tick", "pose_qp"):
        assert pose[f"ratio_{name}_vs_diffik_system"] == (
            pose[name]["tick_us"]["median"] / pose["diffik_system"]["tick_us"]["median"]
        )
    assert pose["about"]["states"] == SMALL.states and "Panda" in pose["about"]["arm"]
    assert "## The pose task beside Drake's" in (out / "bench.md").read_text()
    assert "| pose_tick |" in (out / "bench.md").read_text()
    # The bus: drive against robot-sim, each transport at each rate.
    bus = data["bus"]
    assert [(c["transport"], c["rate_hz"]) for c in bus["cases"]] == [
        (t, r) for t in ("memq", "udpm") for r in (200.0, 1000.0)
    ]
    assert "## The bus" in (out / "bench.md").read_text()
    # The command's precision with and without rows at their bound (experiments/bench/precision.py).
    precision = data["precision"]
    assert set(precision["scenarios"]) == set(SCENARIOS) and "closed_loop" not in precision
    assert precision["pooled"]["polish_active"]["active"]["relative"]["max"] < 1e-9
    assert "## Precision with and without active rows" in (out / "bench.md").read_text()
