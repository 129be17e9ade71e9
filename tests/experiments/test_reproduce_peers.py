"""``redres reproduce`` runs the peers beside the paper's methods as
illustration: planned with the compare and random-start runs (not the conditions
study), shown in the report's DiffIK reading, and read by no claim. Nothing is run."""

import copy

import pytest
from claims_data import BOUNDS, _climbs, _run
from plans import FAKE_CALIBRATION, planned_jobs

from redres.experiments.engine import TraceJob
from redres.experiments.reproduce.claims import ConditionData, evaluate_claims
from redres.experiments.reproduce.report import _diffik_reading
from redres.experiments.reproduce.settings import (
    METHODS,
    PEERS,
    STARTS_METHODS,
    ReproduceSettings,
)

pytest.importorskip("pinocchio", reason="the 'peers' extra")


def test_the_peers_are_methods_of_the_reproduction():
    assert METHODS[:4] == (0, 1, 2, "diffik")
    assert PEERS == ("diffik_system", "pink") and set(PEERS) <= set(METHODS)


def test_the_peers_are_planned_in_compare_only(tmp_path, monkeypatch):
    settings = ReproduceSettings(
        starts=2,
        starts_duration=1.0,
        climb_starts=1,
        climb_iterations=10,
        condition_starts=2,
        grid={"controller.w1": [1e3]},
        paper_start=False,
    )
    jobs = planned_jobs(monkeypatch, tmp_path / "rep", settings, calibration=FAKE_CALIBRATION)
    traces = [j for j in jobs if isinstance(j, TraceJob)]

    def methods(part):
        return {j.config.controller.method for j in traces if part in j.out.parts}

    assert methods("compare") == set(METHODS)
    assert methods("starts") == set(STARTS_METHODS) == {0, 1, 2, "diffik"}
    assert methods("conditions") == {0, 1, 2}
    starts = [j for j in traces if "starts" in j.out.parts]
    assert len(starts) == 2 * len(STARTS_METHODS)


def _data(peer_eta0: float) -> dict:
    """reproduce.json's parts that the DiffIK reading reads: 3 starts, every method."""
    methods = ["0", "1", "2", "diffik", *PEERS]
    runs = [
        {k: _run(eta0_min=peer_eta0 if k in PEERS else 0.05, fallback_ticks=i) for k in methods}
        for i in range(3)
    ]
    stats = {
        k: {
            name: {"mean": runs[0][k][name] if name != "fallback_ticks" else 1.0}
            for name in runs[0][k]
        }
        for k in methods
    }
    summary = {"wall_time_s": 3.0, "ticks": 10000}
    return {
        "starts": {"count": 3, "statistics": stats},
        "compare": {k: summary for k in methods},
        "data": {"bounds": {"base": BOUNDS}, "runs": {"base": runs}},
    }


def test_the_report_shows_the_peers_beside_method_2():
    lines = _diffik_reading(_data(peer_eta0=0.01))
    text = "\n".join(lines)
    assert "| | method 2 | DiffIK | Drake DiffIK system | pink |" in text
    assert "| eta0 min (singular region: b0) | 0.05 | 0.05 | 0.01 | 0.01 |" in text
    assert "| wall per tick [us] | 300 | 300 | 300 | 300 |" in text
    assert "DiffIK in 0, Drake DiffIK system in 3, pink in 3 of the 3 starts" in text
    assert "illustration, no verdict" in text
    # Without the peers' runs (e.g. an older reproduce.json): DiffIK alone.
    data = _data(0.01)
    for k in PEERS:
        del data["starts"]["statistics"][k]
    assert "| | method 2 | DiffIK |\n" in "\n".join(_diffik_reading(data)) + "\n"


def test_no_claim_reads_the_peers():
    """The claims on runs with the peers equal those without them, whatever the peers
    did (fell back, below every bound)."""
    base = [
        {k: _run(tracking_error_rms_mm=0.5 + 0.01 * i + 0.02 * j) for j, k in enumerate("012")}
        for i in range(5)
    ]
    climbs = [_climbs(0.02, 0.001, 0.01) for _ in range(5)]
    with_peers = copy.deepcopy(base)
    for start in with_peers:
        for k in ("diffik", *PEERS):
            start[k] = _run(eta0_min=0.0, eta2_min=0.0, fallback_ticks=9, complete=False)
    alone = evaluate_claims(ConditionData(base, climbs, BOUNDS))
    peers = evaluate_claims(ConditionData(with_peers, climbs, BOUNDS))
    assert [c.to_json() for c in peers] == [c.to_json() for c in alone]
