"""``redres`` end to end: outputs written, configuration round trip, clear errors."""

import json

import numpy as np
import pytest
from helpers import recording_objects
from in_process import redres_in_process_printed

from redres.diagrams.logs import RunLogs

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

REQUIRED_SUMMARY_KEYS = {
    "method": None,
    "duration_s": None,
    "ticks": None,
    "tracking_error_m": {"max", "mean", "rms", "final"},
    "tracking_error_after_settle_m": {"max", "rms"},
    "eta0": {"min", "mean"},
    "eta2": {"min"},
    "alpha_x": {"mean"},
    "beta_z": {"mean"},
    "cos_phi": {"mean"},
    "w_beta_over_w_alpha": {"mean"},
    "solver": {"failures", "fallback_ticks"},
    "wall_time_s": None,
    "real_time_factor": None,
    "config": None,
}


@pytest.fixture(scope="module")
def trace_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("trace") / "run"
    # In this process (main(argv)): the files, the exit status and what it printed are
    # the process's (the console script's own process: test_outputs.py, test_faults.py).
    proc = redres_in_process_printed("trace", "--duration", "2", "--method", "1", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "trace [" in proc.stderr  # the progress bar
    assert "|eta1|" in proc.stdout  # the summary table
    return out


def test_trace_writes_every_output(trace_dir):
    for name in (
        "summary.json",
        "logs.npz",
        "recording.html",
        "tool_path.png",
        "constraints.png",
        "ratios.png",
    ):
        f = trace_dir / name
        assert f.is_file() and f.stat().st_size > 0, name
    for png in trace_dir.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(trace_dir.glob(".*.redres-tmp-*"))  # no temporary file left behind


def test_the_recording_draws_the_reference_blue_and_the_tool_path_red(trace_dir):
    """As the README says: the reference curve in blue, the tool's path in red."""
    objects = recording_objects((trace_dir / "recording.html").read_text())
    r, g, b = objects["/task/reference_curve"]["color"]
    assert b > 200 and r < 60 and g < 100
    r, g, b = objects["/task/tool_path"]["color"]
    assert r > 200 and g < 60 and b < 60


def test_summary_has_the_promised_keys(trace_dir):
    s = json.loads((trace_dir / "summary.json").read_text())
    for key, sub in REQUIRED_SUMMARY_KEYS.items():
        assert key in s, key
        if sub:
            assert sub <= set(s[key]), key
    assert s["method"] == 1 and s["duration_s"] == pytest.approx(2.0)
    assert s["ticks"] == 400 and s["complete"] is True
    assert s["config"]["controller"]["method"] == 1


def test_logs_hold_every_signal_with_names(trace_dir):
    logs = np.load(trace_dir / "logs.npz")
    n = logs["time"].size
    assert n == 401
    for name in (
        "position",
        "commanded_velocity",
        "velocity",
        "reference",
        "measures",
        "status",
    ):
        assert logs[name].shape[0] == n
        assert logs[name].shape[1] == logs[f"{name}_columns"].size
        assert np.all(np.isfinite(logs[name]))
    assert "eta0" in list(logs["measures_columns"])
    assert "p_WT_x" in list(logs["measures_columns"])
    assert "controller:" in str(logs["config_yaml"])
    # The loader gives named access to the same arrays.
    named = RunLogs.load(trace_dir / "logs.npz")
    np.testing.assert_array_equal(named.column("measures", "eta0"), logs["measures"][:, 0])
    assert named.p_WT.shape == (n, 3)


def test_logs_load_a_decimated_copy_of_the_signals_asked_for(trace_dir):
    full = RunLogs.load(trace_dir / "logs.npz")
    # 401 samples, at most 100 kept: every 5th (81 samples), the first included.
    part = RunLogs.load(trace_dir / "logs.npz", ["measures"], max_samples=100)
    assert list(part.signals) == ["measures"]
    assert part.columns["measures"] == full.columns["measures"]
    np.testing.assert_array_equal(part.time, full.time[::5])
    np.testing.assert_array_equal(part["measures"], full["measures"][::5])
    assert part.time.size == 81
    with pytest.raises(KeyError, match="no signal"):
        RunLogs.load(trace_dir / "logs.npz", ["measure"])


def test_config_prints_yaml_that_config_accepts_back(tmp_path, redres_main):
    proc = redres_main("config")
    assert proc.returncode == 0
    f = tmp_path / "full.yaml"
    f.write_text(proc.stdout)
    again = redres_main("config", "--config", f)
    assert again.returncode == 0 and again.stdout == proc.stdout
    # Every key there is, the unset ones (None) too, in their sections.
    assert "\npath: null\n" in proc.stdout
    assert proc.stdout.startswith("arm:\n  start_eta0: null\n")


@pytest.mark.parametrize(
    "args, message",
    [
        (["trace", "--config", "nope.yaml"], "configuration file not found: nope.yaml"),
        (["trace", "--duration", "-1"], "must be a finite number > 0"),
        (["trace", "--method", "7"], "must be one of 0, 1, 2, diffik, diffik_system, pink"),
        (["compare", "--methods", "0,9"], "'9' is not a method"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, tmp_path, redres_main):
    proc = redres_main(*args, "--out", tmp_path / "o")
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bad_config_value_exits_2_naming_the_field(tmp_path, redres_main):
    f = tmp_path / "bad.yaml"
    f.write_text("controller:\n  k1: -3\n")
    proc = redres_main("trace", "--config", f, "--out", tmp_path / "o")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines[-1] == f"redres trace: error: {f}: controller.k1 = -3.0: must be >= 0"
    assert "Traceback" not in proc.stderr


def test_an_existing_output_directory_is_not_overwritten(trace_dir, redres_main):
    before = (trace_dir / "summary.json").read_bytes()
    proc = redres_main("trace", "--duration", "1", "--out", trace_dir, "--no-record")
    assert proc.returncode == 2 and "--force" in proc.stderr
    assert (trace_dir / "summary.json").read_bytes() == before
