"""experiments/bench/pose.py: the pose task's tick timed beside Drake's
DifferentialInverseKinematicsSystem on the same ticks of the Panda (no timing asserted);
what each call computes is right before it is timed."""

import json

import numpy as np
import pytest
from helpers import ROOT

from redres.experiments.bench.tables import benchmarks_markdown

pytest.importorskip("cmeel", reason="the 'robots' extra (example-robot-data)")


def test_the_calls_timed_command_what_their_controllers_command():
    """On a tick of the closed loop: our tick (the evaluator's task state and the QP)
    commands what the QP alone commands on the state computed beforehand, and Drake's
    system a finite velocity of the 7 arm joints, not zero (it solved)."""
    from redres.experiments.bench.pose import BENCHMARKS, pose_benchmarks

    benchmarks, about = pose_benchmarks(12)
    assert tuple(benchmarks) == BENCHMARKS and about["states"] == 12
    for i in range(12):
        tick, qp = benchmarks["pose_tick"](i), benchmarks["pose_qp"](i)
        np.testing.assert_allclose(tick[0], qp[0], atol=1e-9)
        command = np.asarray(benchmarks["diffik_system"](i))
        assert command.shape == (7,) and np.all(np.isfinite(command))
    assert np.linalg.norm(command) > 0


def test_the_pose_table_is_on_the_page_when_the_section_is(tmp_path):
    """The section as redres bench writes it: its table on the benchmarks page, each
    call's median and ours / Drake's; a skipped section says why; no section, no table."""
    from redres.experiments.bench.pose import pose_table

    bench = json.loads((ROOT / "docs" / "bench.json").read_text())
    bench.pop("pose", None)  # a bench.json of before the section
    assert "## The pose task" not in benchmarks_markdown(bench)
    skipped = {"skipped": "the 'robots' extra is not installed"}
    assert "skipped (the 'robots' extra" in pose_table(skipped)
    stats = {"median": 10.0, "p10": 9.0, "p90": 12.0, "samples": 8}
    section = {
        "about": {},
        "pose_tick": {"tick_us": stats},
        "pose_qp": {"tick_us": {**stats, "median": 5.0}},
        "diffik_system": {"tick_us": {**stats, "median": 4.0}},
        "ratio_pose_tick_vs_diffik_system": 2.5,
        "ratio_pose_qp_vs_diffik_system": 1.25,
    }
    page = benchmarks_markdown({**bench, "pose": section})
    assert "| pose_tick | 10.0 | 12.0 | 2.50x |" in page
    assert "| pose_qp | 5.0 | 12.0 | 1.25x |" in page
    assert "| diffik_system | 4.0 | 12.0 | - |" in page
