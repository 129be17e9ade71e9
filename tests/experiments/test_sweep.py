"""``redres sweep`` on Dask: a grid end to end, faults (a worker killed, a run that
raises, Ctrl-C), ``--resume``, bad specs, an external scheduler with workers started
here, and nothing listening beyond the loopback interface."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import dask
import pytest
from helpers import REDRES, ROOT, is_loopback, listening_addresses, redres_in_process

from redres.diagrams.config import Config
from redres.experiments.sweep import SweepSpec, apply_overrides, parse_grid, plan

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

FAULTS = Path(__file__).parents[1] / "support" / "dask_faults.py"
SHORT = ("--duration", "2", "--no-record")


def _data(out: Path) -> dict:
    return json.loads((out / "sweep.json").read_text())


#: The 2 x 2 grid of the end-to-end test, which the --resume test starts from.
GRID = ("--grid", "controller.w1=1e3,1e7", "--grid", "controller.method=0,2", "--workers", "2")


@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory) -> tuple[int, Path]:
    """The 2 x 2 grid swept once (in this process: the Dask workers are processes of
    their own anyway), read by the end-to-end test and copied by the --resume test:
    its exit status and its output directory."""
    out = tmp_path_factory.mktemp("grid") / "sw"
    return redres_in_process(None, "sweep", *SHORT, *GRID, "--out", out).returncode, out


def test_a_two_by_two_grid_end_to_end(grid_sweep):
    status, out = grid_sweep
    assert status == 0
    data = _data(out)
    assert data["complete"] is True
    assert data["engine"] == {"scheduler": "local", "workers": 2}
    assert data["parameters"] == {"controller.w1": [1e3, 1e7], "controller.method": [0, 2]}
    assert len(data["runs"]) == 4 and all(r["status"] == "done" for r in data["runs"])
    for r in data["runs"]:
        summary = json.loads((out / "runs" / r["id"] / "summary.json").read_text())
        assert summary == r["summary"]
        assert summary["config"]["controller"]["w1"] == r["params"]["controller.w1"]
        assert summary["method"] == r["params"]["controller.method"]
        assert summary["duration_s"] == pytest.approx(2.0)
    assert len({r["id"] for r in data["runs"]}) == 4
    csv = (out / "sweep.csv").read_text().splitlines()
    assert csv[0].startswith("id,status,controller.w1,controller.method,tracking_error_rms_mm")
    assert len(csv) == 5
    for name in ("tracking_error_rms_mm", "alpha_x_mean", "beta_z_mean", "eta0_min"):
        assert (out / f"sweep_{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert "4 runs (4 done)" in (out / "sweep.md").read_text()
    assert "commit" in data["provenance"]
    # A soft tracking row lets the eta3 term cost tracking: the grid shows it.
    rms = {
        (r["params"]["controller.w1"], r["params"]["controller.method"]): r["summary"][
            "tracking_error_m"
        ]["rms"]
        for r in data["runs"]
    }
    assert rms[(1e3, 2)] > rms[(1e3, 0)]


def _faulty_sweep(redres_main, *args):
    """``redres sweep`` in this process, its local workers loaded with the faults of
    tests/support/dask_faults.py (the nannies take the preload from the client's Dask
    configuration)."""
    with dask.config.set({"distributed.worker.preload": [str(FAULTS)]}):
        return redres_main("sweep", *SHORT, *args)


def test_a_killed_worker_has_its_run_redone_and_the_sweep_completes(
    tmp_path, redres_main, monkeypatch
):
    out = tmp_path / "sw"
    marker = tmp_path / "killed"
    monkeypatch.setenv("REDRES_TEST_KILL_MARKER", str(marker))  # the workers inherit it
    proc = _faulty_sweep(redres_main, "--grid", "controller.k1=4.125,5", "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert marker.is_file()  # a worker did die, in the middle of a run
    data = _data(out)
    assert data["complete"] and [r["status"] for r in data["runs"]] == ["done", "done"]
    assert not list(out.rglob(".*.redres-tmp-*"))  # the killed run's partial folder is gone


def test_a_failing_run_is_reported_and_the_others_go_on(tmp_path, redres_main):
    out = tmp_path / "sw"
    proc = _faulty_sweep(redres_main, "--grid", "controller.k1=3.125,5", "--out", out)
    assert proc.returncode == 1, proc.stderr[-3000:]
    data = _data(out)
    status = {r["params"]["controller.k1"]: r for r in data["runs"]}
    assert status[3.125]["status"] == "failed"
    assert "injected failure" in status[3.125]["error"]
    assert status[5]["status"] == "done"
    assert (out / "runs" / status[5]["id"] / "summary.json").is_file()
    assert not (out / "runs" / status[3.125]["id"]).exists()


def test_resume_runs_only_what_is_missing_and_keeps_finished_files(
    tmp_path, redres_main, grid_sweep
):
    status, finished = grid_sweep
    assert status == 0
    out = tmp_path / "sw"
    shutil.copytree(finished, out)  # a finished sweep of our own (times kept: copy2)
    runs = {tuple(r["params"].values()): r["id"] for r in _data(out)["runs"]}
    kept = [out / "runs" / i / "summary.json" for key, i in runs.items() if key != (1e7, 2)]
    before = [(k.stat().st_mtime_ns, k.read_bytes()) for k in kept]
    (out / "runs" / runs[(1e7, 2)] / "summary.json").unlink()
    proc = redres_main("sweep", *SHORT, *GRID, "--out", out, "--resume")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1/1 runs" in proc.stderr  # only the missing one ran
    assert [(k.stat().st_mtime_ns, k.read_bytes()) for k in kept] == before
    data = _data(out)
    assert data["complete"] and all(r["status"] == "done" for r in data["runs"])
    # Without --resume or --force, a finished sweep's directory is not overwritten.
    again = redres_main("sweep", *SHORT, *GRID, "--out", out)
    assert again.returncode == 2 and "not empty" in again.stderr


def test_sigterm_keeps_every_finished_run_and_resume_runs_only_the_others(tmp_path, redres_main):
    """SIGTERM (what SLURM, Kubernetes and systemd send) to the command, mid-sweep: exit
    143, the cluster stopped, every finished run kept and listed done, nothing
    half-written; ``--resume`` (in this process: no signal needed) then runs only the
    others, never rewriting a finished run's files. One worker: the runs one after the
    other, so that three are still to run when the first has finished.
    (Ctrl-C: test_interrupt_latency.py.)"""
    out = tmp_path / "sw"
    args = [
        "sweep",
        "--duration",
        "5",
        "--no-record",
        "--workers",
        "1",
        "--grid",
        "controller.k1=2,3,4,5",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        [*REDRES, *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    deadline = time.time() + 240
    while time.time() < deadline and not list((out / "runs").glob("*/summary.json")):
        time.sleep(0.05)
    assert list((out / "runs").glob("*/summary.json")), "no run finished"
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr[-3000:]
    data = _data(out)
    assert data["complete"] is False
    done = {r["id"] for r in data["runs"] if r["status"] == "done"}
    assert 1 <= len(done) < 4
    kept = {i: (out / "runs" / i / "summary.json").stat().st_mtime_ns for i in done}
    assert not [p for p in out.rglob(".*") if p.name != ".redres-output"]  # nothing half-written
    assert "Traceback" not in stderr
    proc = redres_main(*args, "--resume")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"{4 - len(done)}/{4 - len(done)} runs" in proc.stderr  # only those missing ran
    assert {i: (out / "runs" / i / "summary.json").stat().st_mtime_ns for i in done} == kept
    assert _data(out)["complete"] and _data(out)["pictures"]["missing"] == []


@pytest.mark.parametrize(
    "args, message",
    [
        (("--grid", "controller.w11=1"), "unknown key 'controller.w11'"),
        (("--grid", "controler.w1=1"), "unknown key 'controler' (allowed here: arm, "),
        (("--grid", "controller.b2=0.5,1.5"), "controller.b2 = 1.5: must be in (0, 1]"),
        (("--grid", "controller.w1="), "the grid of controller.w1 is empty"),
        (("--grid", "controller.w1"), "write KEY=V1,V2"),
        (("--random", "controller.k1=8:2"), "LO must be below HI"),
        ((), "give at least one --grid"),
        (("--grid", "arm.end_effector_frame=nowhere"), "unknown end-effector frame 'nowhere'"),
        (
            ("--grid", "controller.w1=1", "--scheduler", "tcp://127.0.0.1:9"),
            "--scheduler tcp://127.0.0.1:9: cannot connect",
        ),
    ],
)
def test_bad_specs_exit_2_before_any_run(tmp_path, args, message, redres_main):
    out = tmp_path / "sw"
    proc = redres_main("sweep", *SHORT, *args, "--out", out)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("redres sweep: error: "), proc.stderr
    assert message in lines[0]
    assert not out.exists()


def test_the_plan_is_the_product_of_the_grids_with_seeded_draws():
    spec = SweepSpec(
        grid=dict([parse_grid("controller.w1=1e3,1e7"), parse_grid("controller.method=1,2")]),
        random={"controller.k1": (2.0, 8.0)},
        samples=3,
        seed=5,
    )
    points = plan(Config(), spec)
    assert len(points) == 12
    ks = [p.params["controller.k1"] for p in points]
    assert all(2.0 <= k <= 8.0 for k in ks) and len(set(ks)) == 12
    again = plan(Config(), spec)
    assert [p.id for p in again] == [p.id for p in points]  # seeded: the same runs
    c = apply_overrides(Config(), {"controller.w1": 1e3, "plate.xyz": [0.6, 0.3, 0.6]})
    assert c.controller.w1 == 1e3 and c.plate.xyz == [0.6, 0.3, 0.6]


def test_a_sweep_on_a_scheduler_and_workers_started_here(tmp_path, redres_main):
    dask = str(Path(sys.executable).parent / "dask")
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    ]
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not scheduler_file.is_file():
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        "--scheduler-file",
                        str(scheduler_file),
                        "--nthreads",
                        "1",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    env=env,
                )
            )
        out = tmp_path / "sw"
        proc = redres_main(
            "sweep", *SHORT, "--grid", "controller.w1=1e5,1e7", "--scheduler", address, "--out", out
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        data = _data(out)
        assert data["engine"]["scheduler"] == address and data["engine"]["workers"] == 2
        assert data["complete"] and all(r["status"] == "done" for r in data["runs"])
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_a_sweep_and_its_workers_listen_on_loopback_only(tmp_path):
    """Every listening socket of the sweep's process tree (the scheduler in the client,
    the nannies, the workers, their Meshcat servers) is on 127.0.0.1. A recorded run per
    worker: each opens a Meshcat server while it runs."""
    out = tmp_path / "sw"
    proc = subprocess.Popen(
        [
            *REDRES,
            "sweep",
            "--duration",
            "4",
            "--workers",
            "2",
            "--grid",
            "controller.k1=2,3",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    try:
        seen: set = set()
        deadline = time.time() + 120
        # Sample while the workers run (recorded runs: each opens a Meshcat server).
        while time.time() < deadline and proc.poll() is None:
            seen |= listening_addresses(proc.pid)
            if len({a for a, _ in seen}) and len(seen) >= 6:
                time.sleep(0.5)
            time.sleep(0.2)
        proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert seen, "nothing was listening"
    assert all(is_loopback(ip) for ip, _ in seen), seen
