"""The verdicts and the report again from the committed --full run's reproduce.json
(docs/reproduce/), running nothing: the new rule's fields, both formulations, the rule
stated once."""

from __future__ import annotations

import json
import shutil

import pytest
from helpers import ROOT, figures_as_pixels

from redres.diagrams.config import Config
from redres.experiments.reproduce.claims import VERDICTS
from redres.experiments.reproduce.run import rebuild_report

COMMITTED = ROOT / "docs" / "reproduce" / "reproduce.json"


@pytest.fixture(autouse=True)
def _figures_unrendered(monkeypatch):
    """The verdicts and the report's text are what these tests read: the figures a
    rebuild draws are saved unrendered (test_reproduce's --report-only draws them)."""
    figures_as_pixels(monkeypatch)


def test_the_committed_run_judged_by_the_new_rule(tmp_path):
    shutil.copy(COMMITTED, tmp_path / "reproduce.json")
    data = rebuild_report(Config(), tmp_path)
    claims = {c["key"]: c for c in data["claims"]}
    assert len(claims) == 11
    for c in claims.values():
        assert c["verdict"] in VERDICTS and c["formulation"] == "velocity"
    # The two verdicts the issue names: Fig. 4's 0.0014 % gap is negligible, not "holds";
    # the tracking intervals within 0.1 % of method 0 are negligible, not "inconclusive".
    assert claims["fig4_analytic_beats_numeric"]["verdict"] == "negligible"
    assert claims["fig7_tracking_method_1"]["verdict"] == "negligible"
    force = data["claims_other_formulation"]
    assert [c["key"] for c in force] == list(claims)
    assert {c["formulation"] for c in force} == {"force"}
    report = (tmp_path / "REPORT.md").read_text()
    assert report.count("**The verdict rule.**") == 1
    assert "verdict, force formulation" in report
    written = json.loads((tmp_path / "reproduce.json").read_text())["claims"]
    assert [c["verdict"] for c in written] == [c["verdict"] for c in data["claims"]]
    assert written[1]["effect"]["relative"]["ci95"] == list(
        claims[written[1]["key"]]["effect"]["relative"]["ci95"]
    )


def test_a_run_judged_again_names_only_the_runs_it_lacks(tmp_path):
    """The committed run has every condition this code runs: its report, judged again at
    another commit, says none is missing; an older run's (no measure point, no precise
    solver, no numeric readings) names the three."""
    data = json.loads(COMMITTED.read_text())
    data["provenance"]["commit"] = "0" * 40  # judged again at another commit
    (tmp_path / "reproduce.json").write_text(json.dumps(data))
    rebuild_report(Config(), tmp_path)
    report = (tmp_path / "REPORT.md").read_text()
    assert "judged again from those runs" in report
    assert "not in these runs" not in report

    old = tmp_path / "old"
    old.mkdir()
    d = data["data"]
    for name in [n for n in d["conditions"] if n.startswith("measure_point=")] + ["solver=precise"]:
        for part in ("conditions", "bounds", "runs", "climbs"):
            d[part].pop(name, None)
    for readings in d["climbs"]["base"]:
        readings.pop("eta0_fixed_step", None)
        readings.pop("eta0_coordinate", None)
    (old / "reproduce.json").write_text(json.dumps(data))
    rebuild_report(Config(), old)
    report = (old / "REPORT.md").read_text()
    sentence = report[report.index("not in these runs") :].split("\n")[0]
    assert "measure_point" in sentence
    assert "solver=precise" in sentence
    assert "numeric climbs" in sentence
