"""Results before pictures: every command writes its machine-readable results first,
each file whole (``outputs``), and draws its pictures (the plots, the figures, the
recording's page) after them, so that nothing that happens while they are drawn -- Ctrl-C,
SIGTERM, a full disk, SIGKILL -- costs a result.

The results file of each folder (``summary.json``, ``comparison.json``, ``starts.json``,
``sweep.json``, ``optimize.json``, ``reproduce.json``) has a ``pictures`` block::

    "pictures": {"drawn": [...], "missing": [...], "command": "redres plots DIR"}

(names relative to the file's folder). It is written with the results, every picture
``missing`` (not drawn yet), and written again (atomically) once they are drawn, saying
which are there. A stop signal while they are drawn ends the drawing (the picture being
drawn is given up: it never appears half-written) and a picture that cannot be written
(no space left) ends it too: the block then says which are missing, and ``command``
draws them from the results (``experiments.redraw``); ``recording.html`` only a run
makes.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable
from pathlib import Path

from redres.diagrams.interrupt import StopOnInterrupt
from redres.experiments.errors import OutputError
from redres.experiments.outputs import write_json

__all__ = ["RECORDING", "draw_pictures", "pictures_block", "with_pictures_missing"]

#: The recording's page: a picture only the run can make (Meshcat holds its frames).
RECORDING = "recording.html"


def pictures_block(out: Path, drawn: list[str], missing: list[str]) -> dict:
    """The ``pictures`` block of the results file in ``out``."""
    return {
        "drawn": list(drawn),
        "missing": list(missing),
        "command": f"redres plots {shlex.quote(str(out))}",
    }


def with_pictures_missing(data: dict, out: Path, names: list[str]) -> dict:
    """``data`` with a ``pictures`` block that lists ``names`` as missing (not drawn
    yet): what a results file says before its pictures are drawn."""
    return data | {"pictures": pictures_block(out, [], names)}


def draw_pictures(
    results: Path,
    data: dict,
    pictures: dict[str, Callable[[], object]],
    out: Path,
    drawn_before: tuple[str, ...] = (),
    missing_before: tuple[str, ...] = (),
) -> tuple[dict, bool]:
    """Draws ``pictures`` (name -> what draws it, in order; ``out`` is the folder the
    block's command names), then writes ``results`` again: ``data`` with the pictures
    block saying which were drawn (these, and ``drawn_before``) and which are missing
    (those not drawn, and ``missing_before``). Returns what it wrote, and False when a
    stop signal ended the drawing (the rest are missing), else True.

    A stop signal (``KeyboardInterrupt``: Ctrl-C, or SIGTERM and SIGHUP under
    ``interrupt.stop_signals_as_interrupt``) is taken while a picture is drawn, not after
    all of them, so that the command stops within a second. An ``OutputError`` (the
    picture cannot be written) ends the drawing too and is raised after ``results`` is
    written (when that can be: on a full disk its earlier version stays, which lists
    every picture missing)."""
    drawn = list(drawn_before)
    missing = list(missing_before)
    stopped = False
    error = None
    for name, draw in pictures.items():
        if stopped or error is not None:
            missing.append(name)
            continue
        try:
            draw()
            drawn.append(name)
        except KeyboardInterrupt:
            stopped = True
            missing.append(name)
        except OutputError as e:
            error = e
            missing.append(name)
    written = data | {"pictures": pictures_block(out, drawn, missing)}
    with StopOnInterrupt() as stop:  # the results file is written whole, whatever comes
        try:
            write_json(results, written)
        except OutputError as e:
            error = error or e
    if error is not None:
        raise error
    return written, not (stopped or stop.requested)
