"""The default ``redres reproduce`` (the README's main command, within 5 minutes on 2
cores): its plan checked without running it (on a fake calibration), and what its report
says it leaves to ``--full``. Its estimate: test_reproduce_cost.py."""

from __future__ import annotations

import dataclasses
from collections import Counter

from plans import FAKE_CALIBRATION as FAKE
from plans import planned_jobs

from redres.diagrams.config import Config
from redres.experiments.engine import ClimbJob, TraceJob
from redres.experiments.reproduce import fig7, report
from redres.experiments.reproduce import settings as reproduce_settings
from redres.experiments.reproduce.settings import CLIMBS, DEFAULT, FULL, METHODS


def _plan(settings, tmp_path, monkeypatch, capsys=None) -> list:
    return planned_jobs(monkeypatch, tmp_path / "rep", settings, workers=2, calibration=FAKE)


def _where(job) -> str:
    return next(p for p in ("compare", "starts", "climbs", "conditions") if p in job.out.parts)


def test_the_default_plan(tmp_path, monkeypatch, capsys):
    jobs = _plan(DEFAULT, tmp_path, monkeypatch)
    traces = [j for j in jobs if isinstance(j, TraceJob)]
    climbs = [j for j in jobs if isinstance(j, ClimbJob)]
    # The methods from the default start, over 60 s (not the whole curve).
    compare = [j for j in traces if _where(j) == "compare"]
    assert [j.config.controller.method for j in compare] == list(METHODS)
    assert {j.config.simulation.duration for j in compare} == {60.0}
    # 12 random starts, the paper's three methods each (no DiffIK), 60 s each.
    starts = [j for j in traces if _where(j) == "starts"]
    assert Counter(j.config.controller.method for j in starts) == {0: 12, 1: 12, 2: 12}
    assert {j.config.simulation.duration for j in starts} == {60.0}
    assert len({tuple(j.config.arm.initial_positions) for j in starts}) == 12
    # Every climb from the default start and from the first 10 starts, capped at 20000.
    assert len(climbs) == len(CLIMBS) * (1 + 10)
    assert sum(1 for j in climbs if "climbs" in j.out.parts) == 10 * len(CLIMBS)
    assert {j.max_iterations for j in climbs} == {20000}
    # Their pictures: the default start's (the report shows them), not the random starts'.
    assert {j.pictures for j in climbs if "climbs" in j.out.parts} == {False}
    assert {j.pictures for j in climbs if "climbs" not in j.out.parts} == {True}
    # No conditions study.
    assert not [j for j in jobs if "conditions" in j.out.parts]
    assert len(jobs) == len(METHODS) + 36 + 77
    # The estimate is printed before the jobs start.
    assert "Estimated before running:" in capsys.readouterr().err


def test_conditions_adds_the_default_grid_only(tmp_path, monkeypatch):
    jobs = _plan(dataclasses.replace(DEFAULT, conditions=True), tmp_path, monkeypatch)
    runs = [j for j in jobs if isinstance(j, TraceJob) and "conditions" in j.out.parts]
    folders = Counter(j.out.parts[j.out.parts.index("conditions") + 1] for j in runs)
    # w1 x2, joint_velocity_weight x2, w_alpha x2, force, the paper's start, the wrist
    # centre, the tool 5 mm off the curve: 10 conditions, 6 starts x methods 0, 1, 2.
    assert len(folders) == 10 and set(folders.values()) == {18}
    climbs = [j for j in jobs if isinstance(j, ClimbJob) and "conditions" in j.out.parts]
    assert len(climbs) == 2 * 6 * len(CLIMBS)  # the start posture and the measure point


def test_what_the_default_leaves_to_full():
    config = Config()
    runs = fig7.with_duration(config, 60.0)
    left = reproduce_settings.left_to_full(DEFAULT, fig7.with_duration(config, 60.0), runs)
    text = "; ".join(left)
    for part in (
        "20 random starts (12 here)",
        "whole curve (60 s here)",
        "climbs from 20 starts (10 here)",
        "cap of 50000 steps (20000 here)",
        "DiffIK from the random starts",
        "the conditions study",
    ):
        assert part in text, part
    assert reproduce_settings.left_to_full(FULL, config, config) == []


def test_the_report_says_why_a_claim_is_undecided():
    claims = [
        {
            "key": "fig8_alpha_x",
            "verdict": "inconclusive",
            "kind": "comparative",
            "p_adjusted": 0.21,
            "effect": {"n": 12, "relative": {"ci95": [-0.01, 0.05]}},
        },
        {
            "key": "fig7_tracking_method_1",
            "verdict": "negligible",
            "kind": "comparative",
            "p_adjusted": 0.9,
            "effect": {"n": 12, "relative": {"ci95": [-0.001, 0.001]}},
        },
    ]
    data = {"settings": {"left_to_full": ["20 random starts (12 here)"]}, "claims": claims}
    text = "\n".join(report._left_to_full_section(data))
    assert "20 random starts (12 here)" in text
    assert "**fig8_alpha_x** — inconclusive: over 12 starts" in text
    assert "p (Holm) is 0.21" in text and "-1 % … +5 %" in text
    assert "fig7_tracking_method_1" not in text  # decided: not listed
    assert report._left_to_full_section({"settings": {}, "claims": claims}) == []
