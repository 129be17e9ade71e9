"""redres compare (experiments/compare.py): every output of a short comparison, its runs
equal to single traces, and seeded random starts drawn again in another process."""

import json

import numpy as np
import pytest
from helpers import assert_same_run, redres, redres_in_process

from redres.diagrams.config import Config
from redres.experiments.compare import start_configurations

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory):
    """``redres compare`` through the CLI's main in this process (its runs on the
    cluster's worker processes): the exit status and the outputs, as a process's."""
    out = tmp_path_factory.mktemp("compare") / "run"
    proc = redres_in_process(None, "compare", "--duration", "3", "--workers", "2", "--out", out)
    assert proc.returncode == 0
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


def test_compare_runs_are_the_single_traces(compare_dir, tmp_path, redres_main):
    """Parallel processes change nothing: method 1 equals a trace of method 1 alone (run
    here, in the test's process)."""
    proc = redres_main(
        "trace", "--duration", "3", "--method", "1", "--no-record", "--out", tmp_path / "t"
    )
    assert proc.returncode == 0
    alone = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert_same_run(alone, json.loads((compare_dir / "method_1" / "summary.json").read_text()))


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
    # Seeds make it repeatable: the starts are the seeded draw's (the one compare makes),
    # drawn again here, in another process with another history.
    again = start_configurations(Config(), 2, 3)
    assert [[float(x) for x in q0] for q0 in again] == q
