"""The peers side by side: ``redres compare --starts`` with the peers keeps
what the peer table reads, and ``experiments.peers_table`` writes that table (and the
README's section) from synthetic starts.json and peers bench JSON files."""

import json
import subprocess
import sys

import pytest
from helpers import ROOT

from redres.experiments.metrics import STARTS_METRICS
from redres.experiments.peers_table import BEGIN, END, peers_rows, replace_section
from redres.experiments.peers_table import main as peers_table_main

#: What the table reads of each run (experiments.metrics).
TABLE_METRICS = (
    "tracking_error_rms_mm",
    "eta0_min",
    "eta0_bound",
    "eta0_time_below_bound_s",
    "eta2_min",
    "eta2_bound",
    "alpha_x_mean",
    "fallback_ticks",
    "unsolved_ticks",
    "wall_time_per_tick_us",
)

PR2 = "pr2_left_arm.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"


def _run(rms, eta0, eta2, fallback=0, unsolved=0, wall=300.0, below=0.0, alpha=0.45):
    return {
        "tracking_error_rms_mm": rms,
        "eta0_min": eta0,
        "eta0_bound": 0.03,
        "eta0_time_below_bound_s": below,
        "eta2_min": eta2,
        "eta2_bound": 0.866,
        "alpha_x_mean": alpha,
        "fallback_ticks": fallback,
        "unsolved_ticks": unsolved,
        "wall_time_per_tick_us": wall,
        "complete": True,
    }


def _starts(arm=PR2) -> dict:
    """Three starts, methods 2 and pink; pink's second and third runs failed (None)."""
    return {
        "seed": 0,
        "count": 3,
        "methods": ["2", "pink"],
        "arm": arm,
        "duration_s": 60.0,
        "complete": False,
        "statistics": {},
        "starts": [
            {
                "start": 0,
                "methods": {
                    "2": _run(0.3, 0.05, 0.97, wall=200.0, below=0.0, alpha=0.4),
                    "pink": _run(0.2, 0.01, 0.99, fallback=3, unsolved=2, wall=500.0, below=1.5),
                },
            },
            {
                "start": 1,
                "methods": {
                    "2": _run(0.5, 0.04, 0.95, fallback=1, wall=400.0, below=0.5, alpha=0.6),
                    "pink": None,
                },
            },
            {"start": 2, "methods": {"2": _run(0.4, 0.06, 0.96, wall=1000.0), "pink": None}},
        ],
        "provenance": {"commit": "abcdef1234567890", "dirty": False, "date": "2026-12-15"},
    }


def _bench_arm(model, ours=50.0, pink=100.0) -> dict:
    def st(m):
        return {"tick_us": {"median": m, "p10": 0.9 * m, "p90": 1.5 * m, "samples": 3}}

    return {
        "about": {"arm": model},
        "ours": st(ours),
        "pink": st(pink),
        "pink_tick": st(1.3 * pink),
        "ratio_tick_vs_pink": ours / pink,
        "ratio_tick_vs_pink_tick": ours / (1.3 * pink),
    }


def _bench() -> dict:
    """A bench section: the PR2 at the top level, the Panda under arms."""
    return {**_bench_arm(PR2), "arms": {"panda": _bench_arm(PANDA, 80.0, 40.0)}}


def test_the_rows_are_the_starts_figures_and_the_bench_figures():
    rows = peers_rows([_starts(), _starts(PANDA)], _bench())
    assert [(r["arm"], r["method"]) for r in rows] == [
        ("PR2 (ours)", "method 2"),
        ("PR2 (ours)", "pink"),
        ("Panda", "method 2"),
        ("Panda", "pink"),
    ]
    ours, pink = rows[0], rows[1]
    assert ours["runs"] == 3 and pink["runs"] == 1
    assert ours["tracking_rms_mean_mm"] == pytest.approx(0.4)
    assert ours["tracking_rms_max_mm"] == 0.5
    assert ours["eta0_min"] == 0.04 and ours["b0"] == 0.03 and ours["b2"] == 0.866
    assert ours["eta0_time_below_mean_s"] == pytest.approx(0.5 / 3)
    assert ours["eta2_min"] == 0.95 and ours["alpha_x_mean"] == pytest.approx(1.45 / 3)
    assert (ours["fallback_ticks"], ours["unsolved_ticks"]) == (1, 0)
    assert ours["wall_per_tick_us"] == 400.0  # median of 200, 400 and 1000
    assert (pink["fallback_ticks"], pink["unsolved_ticks"]) == (3, 2)  # the failed run: none
    # The speed figures of the run's arm: its call, our wrapper, ours / its call.
    assert ours["call_median_us"] == 50.0 and ours["ratio_tick_vs_call"] == 1.0
    assert pink["call_median_us"] == 100.0 and pink["call_p90_us"] == 150.0
    assert pink["wrapper_median_us"] == pytest.approx(130.0)
    assert pink["ratio_tick_vs_call"] == 0.5
    assert rows[3]["ratio_tick_vs_call"] == 2.0  # the Panda's own bench figures
    # No bench for the arm: its speed cells are empty, the rest stays.
    alone = peers_rows([_starts()], _bench_arm(PANDA))
    assert alone[1]["call_median_us"] is None and alone[1]["ratio_tick_vs_call"] is None
    assert alone[1]["tracking_rms_mean_mm"] == 0.2


@pytest.mark.slow
def test_the_generator_writes_the_table_and_the_readme_section(tmp_path, capsys):
    """The generator through its main (in this process); its refusal of a README
    without the markers as a process of its own (``python -m``: the exit status)."""
    starts = tmp_path / "starts_pr2.json"
    starts.write_text(json.dumps(_starts()))
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps(_bench()))
    readme = tmp_path / "README.md"
    readme.write_text(f"# Title\n\nbefore\n\n{BEGIN}\nold table\n{END}\n\nafter\n")
    out = tmp_path / "peers.md"
    args = [str(starts), "--bench", str(bench)]
    assert peers_table_main([*args, "--out", str(out), "--readme", str(readme)]) == 0
    table = out.read_text()
    assert "| PR2 (ours) (3 x 60) | method 2 | 0.4000 (0.5000) | 0.0400 (0.030) |" in table
    assert "| PR2 (ours) (1 of 3 x 60) | pink | 0.2000 (0.2000) | 0.0100 (0.030) |" in table
    assert "| 3 / 2 | 500 | 100.0 / 150.0 | 130.0 | 0.50x |" in table
    assert "commit abcdef123456" in table
    text = readme.read_text()
    assert text.startswith("# Title\n\nbefore\n\n" + BEGIN + "\n| arm")
    assert text.endswith(END + "\n\nafter\n") and "old table" not in text
    assert table.rstrip("\n") in text
    # Written again: the same file (the section replaced, not added).
    assert peers_table_main([*args, "--readme", str(readme)]) == 0
    assert readme.read_text() == text
    # A README without the markers: one line, exit 2, nothing written.
    bare = tmp_path / "BARE.md"
    bare.write_text("# no markers\n")
    (tmp_path / "nothing.md").unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "redres.experiments.peers_table", *args]
    bad = subprocess.run(
        [*cmd, "--readme", str(bare), "--out", str(tmp_path / "nothing.md")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and BEGIN in bad.stderr
    assert bare.read_text() == "# no markers\n" and not (tmp_path / "nothing.md").exists()
    # Not a starts.json: named.
    capsys.readouterr()
    assert peers_table_main([str(bench)]) == 2
    err = capsys.readouterr().err
    assert "not a starts.json" in err and err.count("\n") == 1


def test_replace_section_needs_both_markers_in_order():
    with pytest.raises(ValueError, match="peers-table"):
        replace_section(f"{END}\n{BEGIN}\n", "x")
    with pytest.raises(ValueError, match="peers-table"):
        replace_section(f"{BEGIN}\n", "x")
    assert replace_section(f"a\n{BEGIN}\n{END}\nb\n", "T\n") == f"a\n{BEGIN}\nT\n{END}\nb\n"


def test_the_starts_metrics_hold_what_the_table_reads():
    assert set(TABLE_METRICS) <= set(STARTS_METRICS)


@pytest.mark.slow
def test_compare_from_random_starts_with_the_peers(tmp_path, redres_main):
    """``redres compare --methods 2,diffik,diffik_system,pink --starts 2`` (0.5 s runs;
    through the CLI's main, the runs on the cluster's workers): every method's runs
    finish and starts.json holds the table's figures for each."""
    pytest.importorskip("pinocchio", reason="the 'peers' extra")
    out = tmp_path / "starts"
    proc = redres_main(
        "compare",
        "--methods",
        "2,diffik,diffik_system,pink",
        "--starts",
        "2",
        "--duration",
        "0.5",
        "--workers",
        "2",
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads((out / "starts.json").read_text())
    assert data["methods"] == ["2", "diffik", "diffik_system", "pink"]
    assert data["arm"] == PR2 and data["complete"]
    for entry in data["starts"]:
        for k in data["methods"]:
            run = entry["methods"][k]
            assert run is not None and run["complete"], (entry["start"], k)
            assert all(run[name] is not None for name in TABLE_METRICS), (entry["start"], k)
            assert run["eta0_bound"] == 0.03 and run["wall_time_per_tick_us"] > 0
            assert run["tracking_error_rms_mm"] < 1.0
            # The figures are the run's summary's, in the units their names say.
            folder = out / f"start_{entry['start']:02d}" / f"method_{k}"
            summary = json.loads((folder / "summary.json").read_text())
            assert run["wall_time_per_tick_us"] == pytest.approx(
                1e6 * summary["wall_time_s"] / summary["ticks"], rel=1e-12
            )
            assert run["unsolved_ticks"] == summary["solver"]["failures"]
            assert run["eta0_time_below_bound_s"] == summary["eta0"]["time_below_bound_s"]
    # Every method from the same starts.
    q = [e["initial_positions"] for e in data["starts"]]
    assert q[0] != q[1]
    rows = peers_rows([data], None)
    assert [r["method"] for r in rows] == ["method 2", "DiffIK", "Drake DiffIK system", "pink"]
    assert all(r["runs"] == 2 for r in rows)
    assert "wall_time_per_tick_us" in (out / "starts.md").read_text()
