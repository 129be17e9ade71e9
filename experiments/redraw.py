"""``redres plots DIR``: the pictures a command did not draw -- stopped by a signal while
it drew them, or a full disk -- drawn from the results it wrote (``experiments.pictures``).

Every results file in DIR and in its folders is looked at: a run's ``summary.json`` with
its ``logs.npz`` (the plots), ``comparison.json`` (Figs. 6-8, from its runs' logs),
``starts.json``, ``sweep.json``, ``optimize.json`` and ``reproduce.json`` (the report's
figures); the pictures missing on disk are drawn (all of them with ``force``) and the
file's ``pictures`` block written again. ``recording.html`` only a run makes: it stays
listed missing.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from redres.experiments.errors import UsageError
from redres.experiments.pictures import RECORDING, draw_pictures

__all__ = ["Redrawn", "draw_missing_pictures"]


def _trace(folder: Path, data: dict) -> dict:
    from redres.experiments.trace_job import logs_pictures

    return logs_pictures(folder) if (folder / "logs.npz").is_file() else {}


def _comparison(folder: Path, data: dict) -> dict:
    from redres.experiments.compare import comparison_pictures

    return comparison_pictures(folder, data)


def _starts(folder: Path, data: dict) -> dict:
    from redres.experiments.compare import starts_pictures

    return starts_pictures(folder, data)


def _sweep(folder: Path, data: dict) -> dict:
    from redres.experiments.sweep import sweep_pictures

    return sweep_pictures(folder, data)


def _optimize(folder: Path, data: dict) -> dict:
    from redres.experiments.optimize import optimize_pictures

    return optimize_pictures(folder, data) if "config" in data else {}


def _reproduce(folder: Path, data: dict) -> dict:
    from redres.experiments.reproduce.figures import report_pictures

    return report_pictures(folder, data)


#: Each results file and the pictures it lists (name -> what draws it), from the file's
#: folder and content.
RESULTS: dict[str, Callable[[Path, dict], dict]] = {
    "summary.json": _trace,
    "comparison.json": _comparison,
    "starts.json": _starts,
    "sweep.json": _sweep,
    "optimize.json": _optimize,
    "reproduce.json": _reproduce,
}


@dataclass
class Redrawn:
    """What ``draw_missing_pictures`` did: the pictures it drew, what it could not do (a
    line each), and whether a stop signal ended it."""

    drawn: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    stopped: bool = False


def _results_files(folder: Path) -> list[Path]:
    """The results files under ``folder``, a folder's before its subfolders', none in a
    hidden folder (a temporary one, a calibration's)."""
    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        found += [Path(root) / name for name in sorted(files) if name in RESULTS]
    return found


def draw_missing_pictures(folder: Path, force: bool = False) -> Redrawn:
    """Draws the pictures missing in ``folder`` and its folders (every one with
    ``force``) from the results there, and writes each results file's ``pictures``
    block again. Raises UsageError when ``folder`` holds no results; an OutputError
    when a picture cannot be written."""
    if not folder.is_dir():
        raise UsageError(f"{folder}: no such directory")
    files = _results_files(folder)
    if not files:
        raise UsageError(f"{folder}: no results of a redres command there ({', '.join(RESULTS)})")
    done = Redrawn()
    for results in files:
        out = results.parent
        try:
            data = json.loads(results.read_text())
        except (OSError, ValueError) as e:
            done.notes.append(f"{results}: cannot read it ({e}); skipped")
            continue
        pictures = RESULTS[results.name](out, data)
        listed = data.get("pictures") or {}
        recording = RECORDING in listed.get("missing", []) and not (out / RECORDING).exists()
        if recording:
            done.notes.append(f"{out / RECORDING}: only a run makes it (run it again)")
        present = tuple(n for n in pictures if (out / n).is_file())
        todo = {n: draw for n, draw in pictures.items() if force or n not in present}
        if not todo:
            continue
        before = tuple(n for n in present if n not in todo)
        written, finished = draw_pictures(
            results, data, todo, out, before, (RECORDING,) if recording else ()
        )
        done.drawn += [out / n for n in written["pictures"]["drawn"] if n not in before]
        if not finished:
            done.stopped = True
            break
    return done
