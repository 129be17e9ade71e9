"""Every command that writes: an output path that cannot be created or written is
refused before anything runs (exit 2, one line naming the path and the reason), and a
write that fails midway (no space, no permission, read-only) leaves nothing
half-written."""

import errno
import os

import numpy as np
import pytest
from helpers import redres

from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.experiments import outputs
from redres.experiments.outputs import OutputError, atomic_write_text
from redres.experiments.trace_job import run_trace

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

#: Each command with the arguments of a short run.
COMMANDS = {
    "trace": ("trace", "--duration", "0.5", "--no-record"),
    "compare": ("compare", "--duration", "0.5", "--no-record"),
    "optimize": ("optimize", "--measure", "eta0", "--max-iterations", "5"),
    "reproduce": ("reproduce", "--duration", "0.5", "--starts", "3", "--no-record"),
    "bench": ("bench", "--quick"),
    "sweep": ("sweep", "--duration", "0.5", "--grid", "controller.w1=1e5", "--no-record"),
}


def _bad_paths(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("in the way")
    return {
        # /proc accepts no new folder: the creation fails (no such file or directory)
        "uncreatable": ("/proc/redres-test/out", "cannot create or write"),
        "a file in the way": (a_file / "sub", "exists and is not a directory"),
        "the out path is a file": (a_file, "exists and is not a directory"),
    }


def assert_refused(proc, command: str, path, reason: str, tmp_path) -> None:
    """Exit status 2, one line naming the path and the reason, nothing written."""
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"redres {command}: error: ") and str(path) in lines[0]
    assert reason in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # nothing written


@pytest.mark.parametrize("case", ["uncreatable", "a file in the way", "the out path is a file"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unusable_output_path_exits_2_with_one_line(tmp_path, redres_main, command, case):
    """In this process (``main(argv)``): the check comes before any run or cluster, and
    what it prints and returns is what the process would (the subprocess test below)."""
    path, reason = _bad_paths(tmp_path)[case]
    proc = redres_main(*COMMANDS[command], "--out", path)
    assert_refused(proc, command, path, reason, tmp_path)


def test_the_console_script_refuses_an_unusable_output_path_with_one_line(tmp_path):
    """The same in a process of its own, as a user runs it (an engine's command: Dask
    imported): its exit status, and no other line on stderr (a warning at import, a
    message at exit) beside the error."""
    command = "compare"
    path, reason = _bad_paths(tmp_path)["a file in the way"]
    proc = redres(*COMMANDS[command], "--out", path, timeout=300)
    assert_refused(proc, command, path, reason, tmp_path)


@pytest.mark.parametrize(
    "code, words",
    [
        (errno.ENOSPC, "no space left on device"),
        (errno.EACCES, "permission denied"),
        (errno.EROFS, "read-only file system"),
    ],
)
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, code, words):
    target = tmp_path / "summary.json"
    target.write_text("old")

    def failing_replace(src, dst):
        raise OSError(code, os.strerror(code), str(dst))

    monkeypatch.setattr(outputs.os, "replace", failing_replace)
    with pytest.raises(OutputError, match=words) as e:
        atomic_write_text(target, "new")
    assert str(target) in str(e.value)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_a_disk_full_while_the_logs_are_written_is_an_error_with_nothing_left(
    tmp_path, monkeypatch
):
    """The logs stream to disk as the run goes: a full disk then is one OutputError
    naming logs.npz, and neither logs.npz nor the raw parts remain."""
    import redres.diagrams.logs as logs_module

    original = logs_module.NpzLogWriter.add

    def add(self, chunk):
        # At the second chunk, raw parts on disk already: the chunks are sized by wall
        # time, so a row count (it was 400) may never be passed before the last chunk
        # (a first chunk slowed by compilation shrinks the next ones; seen in CI).
        if self._rows > 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        original(self, chunk)

    monkeypatch.setattr(logs_module.NpzLogWriter, "add", add)
    c = Config()
    c.simulation.duration = 5.0
    with pytest.raises(OutputError, match="logs.npz: cannot write: no space left on device"):
        run_trace(resolve_scenario(c), tmp_path, record=False)
    assert list(tmp_path.iterdir()) == []


def test_outputs_that_would_not_fit_are_refused_up_front(tmp_path, redres_main):
    proc = redres_main("trace", "--duration", "100000000", "--out", tmp_path / "huge")
    assert proc.returncode == 2
    assert "would need about" in proc.stderr and "TB" in proc.stderr
    assert not (tmp_path / "huge").exists()
    assert np.isfinite(1.0)


def test_a_run_into_an_earlier_runs_folder_leaves_none_of_its_files(tmp_path):
    """``--force``: the earlier run's recording does not stay beside a run without one;
    a file of the user's stays."""
    c = Config()
    c.simulation.duration = 0.2
    run_trace(resolve_scenario(c), tmp_path, record=True)
    assert (tmp_path / "recording.html").is_file()
    (tmp_path / "notes.txt").write_text("mine")
    run_trace(resolve_scenario(c), tmp_path, record=False)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [
        "constraints.png",
        "logs.npz",
        "notes.txt",
        "ratios.png",
        "summary.json",
        "tool_path.png",
    ]
