"""``redres trace --live``: the scene moves in Meshcat as the run goes, at the chosen
real-time rate; the page answers while the run goes and after it, until Ctrl-C (exit 0);
Ctrl-C during the run stops it as a batch run stops (exit 130, partial outputs);
``--port`` and ``--host`` choose where it listens, a non-loopback host with a warning."""

import json
import re
import socket
import urllib.request

import pytest
from helpers import RunningRedres, is_loopback, listening_addresses
from pydrake.geometry import Meshcat, MeshcatParams

from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import simulate
from redres.experiments import live

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

URL_LINE = r"^Meshcat: (http://\S+)$"
OVER_LINE = r"the run is over; Meshcat stays up at (http://\S+) until Ctrl-C"
#: A link of the PR2 as MeshcatVisualizer names it.
WRIST = "/drake/visualizer/pr2_left_arm/l_wrist_roll_link"


def http_status(url: str) -> int:
    """The HTTP status of GET ``url`` (no proxy: the server is on this machine)."""
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    with opener.open(url, timeout=10) as response:
        return response.status


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("live", [False, True])
def test_a_live_run_moves_the_scene_and_draws_the_tool_path_as_it_goes(live):
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    config = Config()
    config.simulation.duration = 1.0  # [s]
    seen = []

    def look(t: float, duration: float) -> None:
        seen.append((meshcat._GetPackedTransform(WRIST), meshcat.HasPath("/task/tool_path")))

    run = simulate(resolve_scenario(config), meshcat=meshcat, progress=look, live=live)
    assert run.recording_html is not None and len(seen) >= 3
    transforms = [t for t, _ in seen]
    if live:
        # The wrist's transform is set in the live scene after every chunk, and changes.
        assert all(transforms) and len(set(transforms)) == len(transforms)
        assert all(path for _, path in seen[1:])
    else:
        # A batch run only records: the live scene is left alone until the end.
        assert transforms == [b""] * len(seen)
        assert not any(path for _, path in seen)


def _second_run_started(message=None) -> None:
    raise AssertionError(f"a second live run started on a port already taken: {message}")


def test_live_trace_serves_the_page_during_and_after_the_run_until_ctrl_c(
    tmp_path, redres_main, monkeypatch
):
    out = tmp_path / "live"
    port = free_port()
    duration, rate = 3.0, 1.0  # [s], [1]
    run = RunningRedres(
        "trace",
        "--live",
        "--duration",
        duration,
        "--realtime-rate",
        rate,
        "--port",
        port,
        "--out",
        out,
    )
    try:
        url = run.wait_for(URL_LINE, stream="stdout").group(1)
        assert url == f"http://localhost:{port}"
        run.wait_for(r"trace \[")  # the simulation is under way
        assert http_status(url) == 200
        assert not (out / "summary.json").exists()  # still running
        # A second live run (in this process) cannot have the same port: a one-line
        # error, exit 2. Were it to start, it fails here instead of serving until Ctrl-C.
        monkeypatch.setattr(live, "wait_until_interrupted", _second_run_started)
        taken = redres_main(
            "trace", "--live", "--port", port, "--duration", "1", "--out", tmp_path / "second"
        )
        assert taken.returncode == 2
        assert re.search(rf"^redres trace: error: .*port {port}", taken.stderr, re.M)
        assert not (tmp_path / "second").exists()

        assert run.wait_for(OVER_LINE, timeout=60).group(1) == url
        assert http_status(url) == 200  # still up after the run
        addresses = listening_addresses(run.proc.pid)
    finally:
        run.interrupt()
        status, _, stderr = run.finish()
    assert status == 0, stderr[-2000:]
    assert "Traceback" not in stderr
    assert addresses and all(is_loopback(a) for a, _ in addresses), addresses
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and s["duration_s"] == pytest.approx(duration)
    # Paced by Drake's target real-time rate (unpaced, this run takes far less).
    assert s["wall_time_s"] >= 0.95 * duration / rate
    assert s["real_time_factor"] <= 1.05 * rate
    assert (out / "recording.html").stat().st_size > 100_000


def test_ctrl_c_during_a_live_run_stops_it_and_writes_what_ran(tmp_path):
    out = tmp_path / "live"
    run = RunningRedres("trace", "--live", "--duration", "300", "--out", out)
    try:
        run.wait_for(URL_LINE, stream="stdout")
        run.wait_for(r"trace \[")
    finally:
        run.interrupt()
        status, _, stderr = run.finish()
    assert status == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "stays up" not in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["duration_s"] < 300
    # The logs and the summary; not the recording (Ctrl-C returns at once).
    assert (out / "logs.npz").is_file() and not (out / "recording.html").exists()


def test_a_host_beyond_loopback_is_exposed_with_a_warning(tmp_path):
    run = RunningRedres(
        "trace",
        "--live",
        "--host",
        "0.0.0.0",
        "--duration",
        "0.5",
        "--realtime-rate",
        "10",
        "--out",
        tmp_path / "live",
    )
    try:
        port = int(run.wait_for(URL_LINE, stream="stdout").group(1).rsplit(":", 1)[1])
        run.wait_for(OVER_LINE)
        addresses = listening_addresses(run.proc.pid)
    finally:
        run.interrupt()
        status, _, stderr = run.finish()
    assert status == 0, stderr[-2000:]
    warnings = [line for line in stderr.splitlines() if "warning: Meshcat listens on" in line]
    assert len(warnings) == 1 and "ssh -L" in warnings[0], stderr
    assert ("0.0.0.0", port) in addresses


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--realtime-rate", "2"], "--realtime-rate: only with --live"),
        (["--port", "7000"], "--port: only with --live"),
        (["--host", "127.0.0.1"], "--host: only with --live"),
        (["--live", "--no-record"], "--no-record: not with --live"),
        (["--live", "--host", "example.org"], "--host 'example.org': must be an IP address"),
        (["--live", "--host", ""], "--host '': must be an IP address"),
    ],
)
def test_live_arguments_are_checked_before_anything_runs(tmp_path, args, message, redres_main):
    out = tmp_path / "out"
    proc = redres_main("trace", *args, "--duration", "1", "--out", out)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("INFO:drake")]
    assert lines == [f"redres trace: error: {message}"] or (
        len(lines) == 1 and lines[0].startswith(f"redres trace: error: {message}")
    ), lines
    assert not out.exists()
