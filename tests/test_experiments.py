"""redres compare, optimize and reproduce: valid outputs on short runs, climbs that hold
the tool and improve their measure, and verdicts that fail when a claim fails."""

import json

import numpy as np
import pytest
from helpers import redres

from redres.diagrams.arm import arm_kinematics
from redres.diagrams.config import Config
from redres.diagrams.experiments.claims import FAILS, HOLDS, Results, evaluate_claims
from redres.diagrams.experiments.optimize import MEASURES, climb, task_directions
from redres.diagrams.summary import RunSummary


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "run"
    proc = redres("compare", "--duration", "3", "--jobs", "2", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_compare_writes_every_output(compare_dir):
    data = json.loads((compare_dir / "comparison.json").read_text())
    assert set(data["methods"]) == {"0", "1", "2"}
    for k in ("0", "1", "2"):
        s = data["methods"][k]
        assert s["method"] == int(k) and s["ticks"] == 600 and s["complete"]
        assert (compare_dir / f"method_{k}" / "summary.json").is_file()
        assert (compare_dir / f"method_{k}" / "recording.html").is_file()
    for name in ("fig6_trajectory.png", "fig7_constraints.png", "fig8_ratios.png"):
        assert (compare_dir / name).read_bytes()[:4] == b"\x89PNG"
    table = (compare_dir / "comparison.md").read_text()
    assert "| tracking error rms [mm] |" in table and "method 2" in table


def test_compare_runs_are_the_single_traces(compare_dir, tmp_path):
    """Parallel processes change nothing: method 1 equals a trace of method 1 alone."""
    proc = redres(
        "trace", "--duration", "3", "--method", "1", "--no-record", "--out", tmp_path / "t"
    )
    assert proc.returncode == 0
    alone = json.loads((tmp_path / "t" / "summary.json").read_text())
    parallel = json.loads((compare_dir / "method_1" / "summary.json").read_text())
    for key in ("tracking_error_m", "eta0", "eta2", "alpha_x", "beta_z", "solver"):
        assert alone[key] == parallel[key], key


def test_compare_from_random_starts(tmp_path):
    out = tmp_path / "starts"
    proc = redres("compare", "--duration", "1", "--starts", "2", "--seed", "3", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads((out / "starts.json").read_text())
    assert data["count"] == 2 and len(data["starts"]) == 2
    q = [s["initial_positions"] for s in data["starts"]]
    assert not np.allclose(q[0], q[1])
    for k in ("0", "1", "2"):
        assert data["statistics"][k]["runs"] == 2
    assert (out / "starts.png").is_file() and (out / "starts.md").is_file()
    # Seeds make it repeatable.
    again = tmp_path / "again"
    redres("compare", "--duration", "1", "--starts", "2", "--seed", "3", "--out", again)
    data2 = json.loads((again / "starts.json").read_text())
    assert [s["initial_positions"] for s in data2["starts"]] == q


@pytest.fixture(scope="module")
def climb_setup():
    config = Config()
    kin = arm_kinematics(config)
    x_C, z_C = task_directions(config)
    return kin, np.array(config.arm.initial_positions), x_C, z_C


@pytest.mark.parametrize("measure", MEASURES)
def test_the_climb_holds_the_tool_and_improves_its_measure(climb_setup, measure):
    kin, q0, x_C, z_C = climb_setup
    r = climb(kin, q0, x_C, z_C, measure, "analytic", max_iterations=3000)
    assert r.final[measure] > r.initial[measure]
    assert r.tool_displacement_m < 1e-3  # [m]
    p0 = kin.evaluate(q0).p_WT
    assert np.linalg.norm(kin.evaluate(r.final_positions).p_WT - p0) < 1e-3
    assert kin.within_limits(r.final_positions)


def test_numeric_gradient_climb_and_the_cli(tmp_path):
    out = tmp_path / "opt"
    proc = redres(
        "optimize",
        "--measure",
        "eta0",
        "--gradient",
        "numeric",
        "--step",
        "0.01",
        "--max-iterations",
        "400",
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "optimize.json").read_text())
    for key in (
        "measure",
        "gradient",
        "initial",
        "final",
        "iterations",
        "tool_displacement_m",
        "final_positions",
    ):
        assert key in data
    assert set(data["initial"]) == set(data["final"]) == set(MEASURES)
    assert data["measure"] == "eta0" and data["gradient"] == "numeric"
    assert data["final"]["eta0"] > data["initial"]["eta0"]
    assert data["tool_displacement_m"] < 1e-3 and len(data["final_positions"]) == 7
    assert (out / "posture.png").read_bytes()[:4] == b"\x89PNG"


def _summary(e_rms, alpha, beta, ratio=0.15, eta0_min=0.1, eta2_min=0.95):
    return RunSummary.from_json(
        {
            "tracking_error_m": {"rms": e_rms},
            "eta0": {"min": eta0_min, "bound": 0.03},
            "eta2": {"min": eta2_min, "bound": 0.866},
            "alpha_x": {"mean": alpha},
            "beta_z": {"mean": beta},
            "w_beta_over_w_alpha": {"mean": ratio},
            "cos_phi": {"mean": 1 - ratio},
        }
    )


def _optimize(eta0_a, eta0_n, direct, at_eta0):
    def climb_json(measure, final):
        values = {"eta0": eta0_a, "alpha_x": at_eta0, "alpha_z": at_eta0, "beta_z": at_eta0}
        values[measure] = final
        return {"initial": {"eta0": 0.05}, "final": values}

    out = {"eta0_analytic": climb_json("eta0", eta0_a), "eta0_numeric": climb_json("eta0", eta0_n)}
    for name in ("alpha_x", "alpha_z", "beta_z"):
        out[f"{name}_analytic"] = climb_json(name, direct)
    return out


def test_verdicts_hold_when_the_numbers_say_so():
    results = Results(
        compare={
            "0": _summary(1.0e-3, 0.30, 1.8),
            "1": _summary(0.9e-3, 0.33, 1.8),
            "2": _summary(0.9e-3, 0.35, 1.7),
        },
        optimize=_optimize(0.09, 0.06, 0.33, 0.28),
    )
    verdicts = {c.key: c.verdict for c in evaluate_claims(results)}
    assert set(verdicts.values()) == {HOLDS}, verdicts


def test_a_failing_claim_is_reported_as_failed():
    """Constructed numbers where each claim fails: every verdict says so."""
    results = Results(
        # method 1 tracks worse than method 0; method 2 has the smaller alpha_x and the
        # bigger beta_z; the weight ratio is far from 0.15; method 0 crosses b0.
        compare={
            "0": _summary(1.0e-3, 0.30, 1.8, eta0_min=0.01),
            "1": _summary(1.2e-3, 0.35, 1.7),
            "2": _summary(0.9e-3, 0.33, 1.9, 0.6),
        },
        # the numeric gradient wins; the direct climbs end below the eta0 optimum's values
        optimize=_optimize(0.06, 0.09, 0.25, 0.28),
    )
    claims = {c.key: c for c in evaluate_claims(results)}
    for key in (
        "fig4_analytic_beats_numeric",
        "fig5_alpha_x",
        "fig5_alpha_z",
        "fig5_beta_z",
        "fig7_bounds_hold",
        "fig7_tracking",
        "fig8_weight_ratio",
        "fig8_alpha_x",
        "fig8_beta_z",
    ):
        assert claims[key].verdict == FAILS, key


def test_reproduce_writes_the_report(tmp_path):
    out = tmp_path / "rep"
    proc = redres(
        "reproduce",
        "--duration",
        "2",
        "--starts",
        "2",
        "--starts-duration",
        "1",
        "--no-record",
        "--out",
        out,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = (out / "REPORT.md").read_text()
    data = json.loads((out / "reproduce.json").read_text())
    assert len(data["claims"]) >= 9
    for c in data["claims"]:
        assert c["verdict"] in (HOLDS, FAILS, "not comparable")
        assert c["claim"] in report.replace("\\|", "|")
    for fig in (
        "compare/fig6_trajectory.png",
        "compare/fig7_constraints.png",
        "compare/fig8_ratios.png",
        "starts/starts.png",
        "optimize_eta0_analytic/posture.png",
    ):
        assert f"]({fig})" in report and (out / fig).is_file()
    assert "```yaml" in report and "lissajous:" in report
