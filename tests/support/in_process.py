"""``redres ARGS`` in this process with what it printed kept, where no test's ``capfd``
is at hand (a module's fixture, one run that several tests read)."""

from __future__ import annotations

import contextlib
import io
import subprocess

from helpers import redres_in_process


def redres_in_process_printed(*args: str) -> subprocess.CompletedProcess:
    """:func:`helpers.redres_in_process` with what the command printed through Python's
    ``sys.stdout`` and ``sys.stderr`` (its tables, its progress bar, its messages)
    returned as its stdout and stderr; Drake's own C++ output goes to pytest's capture."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        proc = redres_in_process(None, *args)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out.getvalue(), err.getvalue())
