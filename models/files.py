"""Temporary names: a file (or folder) being written goes to a temporary name beside its
final one and is renamed into place when whole, as git and SQLite do, so that a file
under its final name is always whole -- whatever stops the writer, SIGKILL too.

A temporary name is ``.NAME.redres-tmp-XXXXXXXX`` (hidden, the final name in it, the
marker ``.redres-tmp-``): what a killed writer leaves is recognisable, by a user and by
:func:`remove_temporaries`, which the next run in that directory calls.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from redres.models.umask import current_umask

__all__ = [
    "TEMPORARY_MARK",
    "is_temporary",
    "remove_temporaries",
    "replace_into_place",
    "temporary_directory",
    "temporary_file",
]

#: In every temporary name, between the final name and the random part.
TEMPORARY_MARK = ".redres-tmp-"


def temporary_file(path: str | Path) -> Path:
    """A new empty file beside ``path`` with a temporary name (OSError when the folder
    cannot be written in)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMPORARY_MARK}", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def temporary_directory(path: str | Path) -> Path:
    """A new empty folder beside ``path`` with a temporary name."""
    path = Path(path)
    return Path(tempfile.mkdtemp(prefix=f".{path.name}{TEMPORARY_MARK}", dir=path.parent))


def replace_into_place(tmp: Path, path: Path) -> None:
    """``tmp`` renamed to ``path`` (atomic on one filesystem), with the permissions of a
    file created under the process's umask (mkstemp makes it 0600)."""
    os.chmod(tmp, 0o666 & ~current_umask())
    os.replace(tmp, path)


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is a temporary name of ours (a writer's leftover once no writer
    runs)."""
    return path.name.startswith(".") and TEMPORARY_MARK in path.name


def remove_temporaries(folder: str | Path, recursive: bool = True) -> list[Path]:
    """Removes the temporary files and folders in ``folder`` (and in its subfolders,
    when ``recursive``), left by a writer that was killed; returns them. What cannot be
    removed stays."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for root, dirs, files in os.walk(folder):
        for name in [*files, *dirs]:
            path = Path(root) / name
            if not is_temporary(path):
                continue
            try:
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
                removed.append(path)
            except OSError:
                continue
        dirs[:] = [d for d in dirs if recursive and not is_temporary(Path(root) / d)]
    return removed
