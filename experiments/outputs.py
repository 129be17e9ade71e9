"""Writing outputs safely: output directories checked before anything runs, every file
written to a temporary name and renamed into place (``models.files``:
``.NAME.redres-tmp-XXXXXXXX``), so that an interrupted, failed or killed write never
leaves a half-written file under a final name; what a killed run left under temporary
names is removed by the next run in that directory (:func:`prepare_output_directory`).

An output path that cannot be created or written -- a missing parent that cannot be
created, a file in the way, no permission, a read-only filesystem, a full disk -- is an
``OutputError`` with one line naming the path and the reason (exit status 2).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from redres.experiments.errors import OutputError
from redres.models.files import (
    is_temporary,
    remove_temporaries,
    replace_into_place,
    temporary_file,
)

__all__ = [
    "MARKER",
    "OutputError",
    "atomic_write",
    "atomic_write_text",
    "check_free_space",
    "holds_outputs",
    "output_error",
    "prepare_output_directory",
    "write_json",
]

#: A marker file: its presence says the directory was written by redres.
MARKER = ".redres-output"


def _reason(e: OSError) -> str:
    """The reason of an OSError in words (``ENOSPC`` -> 'no space left on device')."""
    if e.errno is not None:
        return os.strerror(e.errno).lower()
    return str(e)


def output_error(path: str | Path, e: OSError, doing: str = "write") -> OutputError:
    """The one line of a failed write: the file and the reason, e.g.
    ``results/trace/logs.npz: cannot write: no space left on device``."""
    return OutputError(f"{path}: cannot {doing}: {_reason(e)}")


def _error(path: Path, e: OSError) -> OutputError:
    filename = getattr(e, "filename", None)
    # The final name, not the temporary one the OSError may name.
    where = path if not filename or is_temporary(Path(filename)) else Path(filename)
    return output_error(where, e)


def prepare_output_directory(
    path: str | Path, force: bool, needed_bytes: float = 0.0, what: str = "the outputs"
) -> Path:
    """Creates ``path`` (and its parents), checks it can be written in and that
    ``needed_bytes`` fit on its filesystem; removes what a killed run left there under
    temporary names (``models.files.remove_temporaries``), which does not make it
    "not empty".

    Raises OutputError: a file is in the way, the directory cannot be created or
    written in, it exists, is not empty and ``force`` is not given, or the outputs would
    not fit (then the folders this call created are removed again).
    """
    path = Path(path)
    for parent in [path, *path.parents]:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"--out {path}: {parent} exists and is not a directory")
        if parent.exists():
            break
    if not force and holds_outputs(path):
        raise OutputError(
            f"--out {path}: the directory exists and is not empty (from another run?); "
            "choose another directory or pass --force to overwrite its files"
        )
    created = [p for p in [path, *path.parents] if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        # A real write, so that a read-only filesystem or a missing permission shows now.
        (path / MARKER).touch()
    except OSError as e:
        raise OutputError(f"--out {path}: cannot create or write: {_reason(e)}") from None
    remove_temporaries(path)
    try:
        check_free_space(path, needed_bytes, what)
    except OutputError:
        if created:
            (path / MARKER).unlink(missing_ok=True)
            for folder in created:  # deepest first
                folder.rmdir()
        raise
    return path


def _is_output(path: Path) -> bool:
    """Whether ``path`` in an output directory is an output (not the marker, not a
    leftover temporary)."""
    return path.name != MARKER and not is_temporary(path)


def holds_outputs(path: str | Path) -> bool:
    """Whether the directory ``path`` holds outputs (more than the marker and what a
    killed run left under temporary names)."""
    path = Path(path)
    return path.is_dir() and any(_is_output(p) for p in path.iterdir())


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Calls ``write(tmp)`` on a temporary file beside ``path``, then renames it.

    An OSError (no space, no permission, ...) removes the temporary file and becomes an
    OutputError naming the path; the previous file at ``path``, if any, is untouched.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp_path = temporary_file(path)
    except OSError as e:
        raise _error(path, e) from None
    try:
        write(tmp_path)
        replace_into_place(tmp_path, path)
    except OSError as e:
        tmp_path.unlink(missing_ok=True)
        raise _error(path, e) from None
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def write_json(path: str | Path, data: dict) -> Path:
    """JSON with no NaN (``allow_nan=False`` makes a stray NaN an error, not garbage)."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    return atomic_write_text(path, text)


def check_free_space(path: str | Path, needed_bytes: float, what: str) -> None:
    """Raises OutputError when the filesystem of ``path`` has less room than needed."""
    path = Path(path)
    probe = path if path.exists() else next(p for p in path.parents if p.exists())
    free = shutil.disk_usage(probe).free
    if needed_bytes > free:
        raise OutputError(
            f"{path}: {what} would need about {_size(needed_bytes)} but only {_size(free)} "
            "is free there"
        )


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} TB"
