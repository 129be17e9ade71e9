"""The generated parts of the docs' pages: where a committed JSON was measured, and a
part of a page written between its two marker lines."""

from __future__ import annotations

from pathlib import Path

__all__ = ["between_markers", "measured_sentence", "wall_time"]


def wall_time(seconds: float) -> str:
    """A measurement's wall time as a page says it: "58 s", "4 minutes"."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} minutes"


def measured_sentence(data: dict) -> str:
    """ "Measured <date> at commit <commit> on <cores> cores (<cpu>), Drake <version>."
    of a JSON result with a ``provenance`` (``experiments.provenance``) and ``quick``."""
    p = data["provenance"]
    m = p["machine"]
    return (
        f"Measured {p['date']} at commit {p['commit'][:10]}{' (dirty)' if p['dirty'] else ''} "
        f"on {m['cpu_count']} cores ({m.get('cpu_model') or m['processor']}), Drake "
        f"{p['versions']['drake']}" + (" (--quick)" if data["quick"] else "") + "."
    )


def between_markers(text: str, page: Path | str, markers: tuple[str, str], part: str) -> str:
    """``text`` (the page ``page``) with ``part`` on the lines between the marker lines
    ``markers`` (begin, end); ValueError naming the page unless each is there once, in
    that order."""
    begin, end = markers
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i or text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"{page}: needs one line {begin} and, after it, one line {end}")
    return text[: i + len(begin)] + "\n" + part + "\n" + text[j:]
