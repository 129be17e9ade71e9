"""One ``redres trace`` run written to its output directory (also what each of
``redres compare``'s worker processes does)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from diagrams.config import Config
from diagrams.outputs import atomic_write_text, write_json, write_logs
from diagrams.plots import plot_constraints, plot_ratios, plot_tool_path
from diagrams.tracing import TracingRun, simulate

__all__ = ["ProgressBar", "run_trace", "write_trace_outputs"]


class ProgressBar:
    """A one-line progress bar on stderr (a line every 10% when stderr is not a terminal)."""

    def __init__(
        self, label: str = "trace", stream=None, width: int = 30, lines: bool | None = None
    ) -> None:
        """``lines``: a line every 10 % (True), or one redrawn line (False); by default,
        redrawn when ``stream`` is a terminal."""
        self._label = label
        self._stream = stream or sys.stderr
        self._width = width
        self._start = time.perf_counter()
        tty = getattr(self._stream, "isatty", lambda: False)()
        self._tty = tty if lines is None else not lines
        self._last_decile = -1

    def __call__(self, t: float, duration: float) -> None:
        frac = min(1.0, t / duration) if duration > 0 else 1.0
        elapsed = time.perf_counter() - self._start
        eta = elapsed * (1 - frac) / frac if frac > 0 else 0.0
        filled = int(round(frac * self._width))
        bar = "#" * filled + "-" * (self._width - filled)
        line = (
            f"{self._label} [{bar}] {100 * frac:5.1f}%  t = {t:7.1f} / {duration:.1f} s  "
            f"wall {elapsed:6.1f} s  eta {eta:6.1f} s"
        )
        if self._tty:
            self._stream.write("\r" + line + ("\n" if frac >= 1.0 else ""))
            self._stream.flush()
        else:
            decile = int(frac * 10)
            if decile != self._last_decile:
                self._last_decile = decile
                self._stream.write(line + "\n")
                self._stream.flush()


def write_trace_outputs(run: TracingRun, out: Path) -> list[Path]:
    """summary.json, logs.npz, the three plots and (if recorded) recording.html."""
    runs = [(f"method {run.config.controller.method}", run.logs, run.config)]
    written = [
        write_logs(out / "logs.npz", run),
        plot_tool_path(runs, out / "tool_path.png"),
        plot_constraints(runs, out / "constraints.png"),
        plot_ratios(runs, out / "ratios.png"),
    ]
    if run.recording_html is not None:
        written.append(atomic_write_text(out / "recording.html", run.recording_html))
    # The summary last: its presence says the other files are complete.
    written.append(write_json(out / "summary.json", run.summary))
    return written


def run_trace(
    config: Config,
    out: Path,
    record: bool = True,
    progress: Callable[[float, float], None] | None = None,
) -> TracingRun:
    """Simulates ``config`` (recording it in a headless Meshcat when ``record``) and
    writes every output into ``out`` (which must exist)."""
    meshcat = None
    if record:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    run = simulate(config, meshcat=meshcat, progress=progress)
    write_trace_outputs(run, out)
    return run
