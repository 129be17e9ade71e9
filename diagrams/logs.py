"""A run's logs: every signal at the control rate, by name, in memory or streamed to disk.

The simulation hands its logs over in chunks (``LogChunk``) as it goes; a sink keeps
them in memory (``MemoryLogSink``, for short runs from Python) or streams them to
``logs.npz`` (``NpzLogWriter``), so that a long run's memory stays flat. ``RunLogs``
reads either back with named access::

    logs = RunLogs.load("results/trace/logs.npz")
    logs.time                      # (N,) [s]
    logs.column("measures", "eta0")
    logs.p_WT                      # (N, 3) [m]

``logs.npz`` holds ``time`` and, for each signal of ``LOG_NAMES``, an (N, k) array with
``<name>_columns`` naming its columns, and ``config_yaml``.
"""

from __future__ import annotations

import contextlib
import shutil
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redres.models.files import replace_into_place, temporary_directory, temporary_file

__all__ = ["LogChunk", "MemoryLogSink", "NpzLogWriter", "RunLogs"]


@dataclass
class LogChunk:
    """Consecutive samples of every logged signal: ``time`` (N,) [s] and
    ``signals[name]`` (N, k)."""

    time: np.ndarray
    signals: dict[str, np.ndarray]


class RunLogs:
    """Named access to a run's logged signals."""

    def __init__(
        self, time: np.ndarray, signals: dict[str, np.ndarray], columns: dict[str, list[str]]
    ) -> None:
        self.time = time
        self.signals = signals
        self.columns = columns

    def __getitem__(self, name: str) -> np.ndarray:
        """``time`` or the (N, k) array of a signal."""
        return self.time if name == "time" else self.signals[name]

    def items(self):
        """``("time", time)`` and then each ``(name, signal)``."""
        yield "time", self.time
        yield from self.signals.items()

    def column(self, signal: str, column: str) -> np.ndarray:
        """One column (N,) of a signal, by its name (e.g. ``("measures", "eta0")``)."""
        return self.signals[signal][:, self.columns[signal].index(column)]

    @property
    def p_WT(self) -> np.ndarray:
        """The tool tip's position in W [m], (N, 3)."""
        m = self.signals["measures"]
        i = self.columns["measures"].index("p_WT_x")
        return m[:, i : i + 3]

    @property
    def p_WC(self) -> np.ndarray:
        """The reference position in W [m], (N, 3)."""
        return self.signals["reference"][:, 0:3]

    @classmethod
    def load(
        cls,
        path: str | Path,
        signals: Sequence[str] | None = None,
        max_samples: int | None = None,
    ) -> RunLogs:
        """Reads a ``logs.npz``: every signal, or only those named in ``signals``; with
        ``max_samples``, every k-th sample only (the smallest k that keeps at most
        ``max_samples``; the first sample is kept)."""
        with np.load(path) as data:
            names = [k[: -len("_columns")] for k in data.files if k.endswith("_columns")]
            if signals is not None:
                unknown = sorted(set(signals) - set(names))
                if unknown:
                    raise KeyError(f"{path}: no signal {unknown}; it has {names}")
                names = [n for n in names if n in signals]
            time = data["time"]
            every = 1 if not max_samples else max(1, -(-time.size // max_samples))
            return cls(
                np.ascontiguousarray(time[::every]),
                {name: np.ascontiguousarray(data[name][::every]) for name in names},
                {name: [str(c) for c in data[f"{name}_columns"]] for name in names},
            )


class MemoryLogSink:
    """Keeps every chunk in memory; ``logs()`` joins them."""

    def __init__(self, columns: dict[str, list[str]]) -> None:
        self._columns = columns
        self._chunks: list[LogChunk] = []

    def add(self, chunk: LogChunk) -> None:
        self._chunks.append(chunk)

    def logs(self) -> RunLogs:
        chunks = self._chunks
        if not chunks:
            empty = {n: np.zeros((0, len(c))) for n, c in self._columns.items()}
            return RunLogs(np.zeros(0), empty, self._columns)
        time = np.concatenate([c.time for c in chunks])
        signals = {
            name: np.concatenate([c.signals[name] for c in chunks]) for name in self._columns
        }
        return RunLogs(time, signals, self._columns)


class NpzLogWriter:
    """Streams the chunks to raw files in a private temporary folder beside ``path``
    (``models.files``: ``.logs.npz.redres-tmp-XXXXXXXX/``) and, at ``close()``, assembles
    ``logs.npz`` from them in constant memory (each array streamed into its zip member),
    written to a temporary name and renamed into place. ``abort()`` removes everything
    it wrote. An ``OSError`` of a write (no space left, the folder gone) is raised as it
    is; ``abort()`` after it raises none (the data it would flush is thrown away)."""

    def __init__(self, path: str | Path, columns: dict[str, list[str]], config_yaml: str) -> None:
        self.path = Path(path)
        self._columns = columns
        self._config_yaml = config_yaml
        self._dir = temporary_directory(self.path)
        self._files = {}
        self._rows = 0
        try:
            for name in ("time", *columns):
                self._files[name] = open(self._dir / f"{name}.raw", "wb")  # noqa: SIM115
        except BaseException:
            self.abort()
            raise

    def add(self, chunk: LogChunk) -> None:
        self._files["time"].write(np.ascontiguousarray(chunk.time, dtype="<f8").tobytes())
        for name in self._columns:
            data = np.ascontiguousarray(chunk.signals[name], dtype="<f8")
            self._files[name].write(data.tobytes())
        self._rows += chunk.time.size

    def close(self, compress: bool = True, stop: Callable[[], bool] | None = None) -> Path:
        """Writes ``logs.npz`` (atomically) and removes the raw files. ``compress``
        False stores the arrays uncompressed (``np.load`` reads them the same): a
        copy, not a deflate -- what an interrupted run does, so that Ctrl-C returns at
        once (a long run's deflate takes seconds). ``stop()``, asked between blocks of
        the deflate, True: the deflate is given up and the arrays stored instead, for the
        same reason."""
        try:
            for f in self._files.values():
                f.close()
            if compress:
                try:
                    return self._assemble(True, stop)
                except _DeflateStoppedError:
                    pass
            return self._assemble(False, None)
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)

    def _assemble(self, compress: bool, stop: Callable[[], bool] | None) -> Path:
        tmp = temporary_file(self.path)
        try:
            # zlib's fastest level: a run's doubles deflate about as well as at the
            # default level 6, in less time.
            method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
            with zipfile.ZipFile(tmp, "w", method, compresslevel=1 if compress else None) as z:
                self._member(z, "time", (self._rows,), self._dir / "time.raw", stop)
                for name, cols in self._columns.items():
                    shape = (self._rows, len(cols))
                    self._member(z, name, shape, self._dir / f"{name}.raw", stop)
                    _write_array(z, f"{name}_columns", np.asarray(cols))
                _write_array(z, "config_yaml", np.asarray(self._config_yaml))
            replace_into_place(tmp, self.path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return self.path

    def abort(self) -> None:
        for f in self._files.values():
            # Closing flushes what is buffered, which fails again on a full disk: it is
            # thrown away with the rest.
            with contextlib.suppress(OSError):
                f.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    @staticmethod
    def _member(
        z: zipfile.ZipFile, name: str, shape: tuple, raw: Path, stop: Callable[[], bool] | None
    ) -> None:
        header = {"descr": "<f8", "fortran_order": False, "shape": shape}
        with z.open(f"{name}.npy", "w", force_zip64=True) as out:
            np.lib.format.write_array_header_1_0(out, header)
            with open(raw, "rb") as src:
                while block := src.read(1 << 20):
                    if stop is not None and stop():
                        raise _DeflateStoppedError
                    out.write(block)


class _DeflateStoppedError(Exception):
    """A deflate given up (``NpzLogWriter.close``'s ``stop``)."""


def _write_array(z: zipfile.ZipFile, name: str, array: np.ndarray) -> None:
    with z.open(f"{name}.npy", "w", force_zip64=True) as out:
        np.lib.format.write_array(out, array, allow_pickle=False)
