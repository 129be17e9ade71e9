"""redres reproduce (experiments/reproduce.py): a small reproduction end to end, every
claim judged by the rule, the conditions study and the report, then the report again
from reproduce.json alone."""

import json

import pytest

from redres.diagrams.config import Config
from redres.experiments.engine import Engine
from redres.experiments.reproduce.claims import VERDICTS
from redres.experiments.reproduce.run import run_reproduce
from redres.experiments.reproduce.settings import STARTS_METHODS, ReproduceSettings

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow


def test_reproduce_writes_the_report_and_the_conditions_study(tmp_path, redres_main):
    """A small reproduction end to end (the default's structure, few short runs): every
    claim judged by the rule, the conditions study, the report and its figures; then the
    report rebuilt from reproduce.json alone. Three starts (claims.MIN_STARTS: every claim
    gets an interval), runs of 1.5 s (the study's own base at 1 s) and climbs of 50
    iterations: what is checked is the structure, which does not depend on the length."""
    config = Config()
    config.simulation.duration = 1.5
    settings = ReproduceSettings(
        starts=3,
        starts_duration=1.5,
        climb_starts=3,
        climb_iterations=50,
        condition_starts=3,
        grid={"controller.w1": [1e3]},
        paper_start=False,
        fig7_grid={"start.tool_offset_mm": [5.0]},  # Fig. 7 where posture could matter
        condition_duration=1.0,  # the study's own base runs, at 1 s
    )
    out = tmp_path / "rep"
    with Engine(workers=2) as engine:
        data = run_reproduce(config, out, engine, settings, record=False)
    assert data["complete"]
    keys = [c["key"] for c in data["claims"]]
    assert len(keys) == 11 and "fig7_tracking_method_2" in keys
    for c in data["claims"]:
        assert c["verdict"] in VERDICTS
        assert {"paper_relative", "margin", "p_adjusted", "formulation"} <= set(c)
        if c["key"] != "fig7_bounds_hold":
            assert set(c["effect"]) >= {"mean", "ci95", "n", "agree", "relative"}
            assert set(c["effect"]["relative"]) == {"mean", "ci95"}
    study = data["conditions"]
    assert study["parameters"]["controller.w1"] == [1e3]
    assert study["parameters"]["controller.measure_point"] == ["l_wrist_roll_link"]
    assert study["parameters"]["controller.solver.check_termination"] == [1]
    # The peers: compare/ only; 4 conditions and the study's base at 1 s, 3 starts x 3.
    assert study["runs"] == len(STARTS_METHODS) * 3 + 5 * 3 * 3
    assert data["settings"]["condition_duration_s"] == 1.0
    assert "derivation" in data["data"]["bounds"]["base"]
    names = {
        "base",
        "w1=1000",
        "measure_point=l_wrist_roll_link",
        "solver=precise",
        "tool_offset_mm=5",
    }
    for key, s in study["claims"].items():
        assert set(s["verdicts"]) <= names, key
        assert 0 <= s["reproduced"] <= s["of"]
    # The wrist centre changes the climbs too: Figs. 2, 4, 5 are judged there.
    wrist = "measure_point=l_wrist_roll_link"
    assert wrist in study["claims"]["fig5_beta_z"]["verdicts"]
    assert {c["measure_point"] for c in data["data"]["climbs"][wrist][0].values()} == {
        "l_wrist_roll_link"
    }
    report = (out / "REPORT.md").read_text()
    assert "## Under which conditions" in report and "**The verdict rule.**" in report
    assert "**Depends on the solver:**" in report and "**Where J is taken (" in report
    assert "## Fig. 4's readings and the local optima" in report
    assert "**What the study supports about Fig. 7's tracking claims.**" in report
    assert "Tolerances (derived in experiments/reproduce/fig7.py" in report
    assert "Estimated before running" in report and "last 1 s (a shorter curve" in report
    assert (out / "climbs" / "fig4_readings.png").is_file()
    # The climbs from the random starts keep optimize.json alone (posture.png listed
    # missing: redres plots draws it); those from the default start, their pictures.
    climb = out / "climbs" / "start_00" / "eta0_analytic"
    assert not (climb / "posture.png").exists()
    assert json.loads((climb / "optimize.json").read_text())["pictures"]["missing"] == [
        "posture.png"
    ]
    assert (out / "optimize_eta0_analytic" / "posture.png").is_file()
    for c in data["claims"]:
        assert c["claim"] in report.replace("\\|", "|")
        assert (out / "conditions" / f"{c['key']}.png").is_file()
    for fig in ("compare/fig6_trajectory.png", "starts/starts.png"):
        assert f"]({fig})" in report and (out / fig).is_file()
    assert "provenance" in data and data["provenance"]["versions"]["drake"].startswith("1.51")
    # The report again from reproduce.json alone (the CLI's main, in this process): the
    # same verdicts.
    (out / "REPORT.md").unlink()
    proc = redres_main("reproduce", "--report-only", "--out", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    again = json.loads((out / "reproduce.json").read_text())
    assert [c["verdict"] for c in again["claims"]] == [c["verdict"] for c in data["claims"]]
    assert (out / "REPORT.md").is_file()
