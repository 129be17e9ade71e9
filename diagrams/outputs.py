"""Writing a run's outputs: every file is written to a temporary name and renamed into
place, so that an interrupted or failed write never leaves a half-written file.

Files of ``redres trace --out DIR``:
  * ``summary.json`` -- the summary (see ``diagrams.summary``);
  * ``logs.npz`` -- every logged signal over time, with column names and the config;
  * ``recording.html`` -- the Meshcat recording (self-contained, opens in a browser);
  * ``tool_path.png``, ``constraints.png``, ``ratios.png`` -- the plots.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from diagrams.config import dump_config

__all__ = [
    "OutputDirectoryError",
    "atomic_write",
    "prepare_output_directory",
    "write_json",
    "write_logs",
]

#: A marker file: its presence says the directory was written by redres.
MARKER = ".redres-output"


class OutputDirectoryError(ValueError):
    """The output directory exists with other content and ``--force`` was not given."""


def prepare_output_directory(path: str | Path, force: bool) -> Path:
    """Creates ``path``; an existing non-empty directory is an error unless ``force``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputDirectoryError(f"--out {path}: exists and is not a directory")
    if path.is_dir() and any(p.name != MARKER for p in path.iterdir()) and not force:
        raise OutputDirectoryError(
            f"--out {path}: the directory exists and is not empty (from another run?); "
            "choose another directory or pass --force to overwrite its files"
        )
    path.mkdir(parents=True, exist_ok=True)
    (path / MARKER).touch()
    return path


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Calls ``write(tmp)`` on a temporary file beside ``path``, then renames it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def write_json(path: str | Path, data: dict) -> Path:
    """JSON with no NaN (``allow_nan=False`` makes a stray NaN an error, not garbage)."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    return atomic_write_text(path, text)


def write_logs(path: str | Path, run) -> Path:
    """``logs.npz``: ``time`` and each logged signal (N x k) with ``<name>_columns``."""
    arrays = {name: np.asarray(value) for name, value in run.logs.items()}
    for name, columns in run.column_names.items():
        arrays[f"{name}_columns"] = np.asarray(columns)
    arrays["config_yaml"] = np.asarray(dump_config(run.config))

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    return atomic_write(path, write)
