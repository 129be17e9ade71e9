"""Where a figure comes from: the commit (and whether the tree was dirty), the date, the
machine and the package versions, recorded under ``"provenance"`` in every JSON result
(``bench.json``, ``reproduce.json``, ``comparison.json``, ``sweep.json``).

They are read once, when this module is first imported -- at the start of the command
-- so that a long run records the code it started with, not the tree as it is when it
ends."""

from __future__ import annotations

import copy
import datetime
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["provenance"]

_PACKAGES = ("redres", "drake", "numpy", "numba", "matplotlib", "dask", "distributed")
# the peers (the ``peers`` extra): None when not installed
_PACKAGES += ("pin", "pin-pink", "daqp", "qpsolvers")


def _git(*args: str) -> str | None:
    """``git args`` in the folder of this source file (None outside a checkout)."""
    here = Path(__file__).resolve().parent
    try:
        proc = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.strip() if proc.returncode == 0 else None


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _memory_gb() -> float | None:
    try:
        pages = os.sysconf("SC_PHYS_PAGES")
        size = os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
    return round(pages * size / 1e9, 1)


def _cpu_model() -> str | None:
    """The CPU's model name (Linux: /proc/cpuinfo), e.g. "AMD EPYC": ratios of Python
    code to compiled code differ between CPU models, so a benchmark names it."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def provenance() -> dict:
    """``{"commit", "dirty", "date", "versions", "machine"}`` of this process, as read at
    its start (a copy)."""
    return copy.deepcopy(_AT_START)


def _read() -> dict:
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    versions = {"python": platform.python_version()}
    versions |= {name: _version(name) for name in _PACKAGES}
    return {
        "commit": commit or "unknown (not run from a git checkout)",
        "dirty": bool(status) if status is not None else None,
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "versions": {k: v for k, v in versions.items() if v is not None},
        "machine": {
            "cpu_count": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "cpu_model": _cpu_model(),
            "memory_gb": _memory_gb(),
            "platform": platform.platform(),
        },
    }


_AT_START = _read()
