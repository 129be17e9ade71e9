"""The progress display of the long commands: tqdm's bar, with its rate and ETA, on
stderr.

On a terminal tqdm redraws its line in place. On a pipe or in a log the same line is
written as a line of its own, at most every ``interval`` seconds and once at the end,
so that a reader of the log (or a test) sees whole lines. Each display is a context
manager: leaving it ends the bar's line (also after Ctrl-C), so that what the command
prints next starts on a line of its own.

  * :class:`TraceProgress` -- ``redres trace`` (and ``drive``): simulated time against
    the run's duration, ``progress(t, duration)``;
  * :class:`JobProgress` -- the engine's jobs (``compare``, ``sweep``, ``reproduce``),
    ``progress(done, total)``;
  * :class:`ClimbProgress` -- ``redres optimize``'s steps (no total: a climb stops when it
    no longer improves), ``progress(iterations, value)``;
  * :class:`SectionProgress` -- ``redres bench``'s sections, ``progress(name)`` as each
    starts.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["ClimbProgress", "JobProgress", "Progress", "SectionProgress", "TraceProgress", "write"]

#: [s] On a terminal, the bar is redrawn at most this often.
TERMINAL_INTERVAL = 0.1


class _Lines:
    """The file tqdm writes into when the output is not a terminal: tqdm redraws its line
    in place (a carriage return, the line, spaces over what is left of the last one),
    which a log would keep as one growing line; here each drawing is a line of its own."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> None:
        line = text.replace("\r", "").rstrip()
        if line:
            self._stream.write(line + "\n")

    def flush(self) -> None:
        self._stream.flush()


def _is_terminal(stream) -> bool:
    return bool(getattr(stream, "isatty", lambda: False)())


class Progress:
    """A tqdm bar labelled ``label`` and drawn by ``bar_format`` (tqdm's fields: ``n``,
    ``total``, ``elapsed``, ``remaining``, ``rate_fmt``, ``postfix``, ...), made at the
    first :meth:`show` (when the total is known) and ended by :meth:`close` or when it
    reaches its total."""

    def __init__(
        self, label: str, bar_format: str, unit: str, stream=None, interval: float = 2.0
    ) -> None:
        self._label = label
        self._format = bar_format
        self._unit = unit
        self._stream = stream or sys.stderr
        self._interval = interval
        self._bar: tqdm | None = None
        self._closed = False

    def show(self, n: float, total: float | None, postfix: str | None = None) -> None:
        """The bar at ``n`` of ``total`` (None: no total), with ``postfix``."""
        if self._closed or total == 0:
            return
        if self._bar is None:
            terminal = _is_terminal(self._stream)
            self._bar = tqdm(
                total=total,
                initial=n,
                desc=self._label,
                unit=self._unit,
                bar_format=self._format,
                postfix=postfix,
                file=self._stream if terminal else _Lines(self._stream),
                mininterval=TERMINAL_INTERVAL if terminal else self._interval,
                miniters=0,  # every update looks at the clock, whatever its size
                dynamic_ncols=terminal,
                ascii=None if terminal else " #",
                leave=True,
            )
            if total is not None and n >= total:
                self.close()
            return
        if postfix is not None:
            self._bar.set_postfix_str(postfix, refresh=False)
        if total is not None and n >= total:
            self._bar.n = n  # drawn once, by close
            self.close()
        else:
            self._bar.update(n - self._bar.n)

    def close(self) -> None:
        """Ends the bar (its last state drawn, the line ended); later calls draw nothing."""
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# tqdm's monitor thread would only wake bars that have stopped updating: ours are updated
# by the work itself, and a thread of its own would outlive a command stopped by Ctrl-C.
tqdm.monitor_interval = 0


class TraceProgress(Progress):
    """A run's simulated time against its duration [s] (rate: simulated seconds per
    second of wall time)."""

    def __init__(self, label: str = "trace", stream=None, interval: float = 2.0) -> None:
        super().__init__(
            label,
            "{desc} [{bar}] {percentage:5.1f}%  t = {n:7.1f} / {total:.1f} s  "
            "[{elapsed}<{remaining}, {rate_fmt}]",
            "s",
            stream,
            interval,
        )

    def __call__(self, t: float, duration: float) -> None:
        self.show(min(t, duration), duration)


class JobProgress(Progress):
    """The engine's finished jobs against their number."""

    def __init__(self, label: str, stream=None, interval: float = 2.0) -> None:
        super().__init__(
            label,
            "{desc} [{bar}] {n}/{total} runs  [{elapsed}<{remaining}, {rate_fmt}]",
            "run",
            stream,
            interval,
        )

    def __call__(self, done: int, total: int) -> None:
        self.show(done, total)


class ClimbProgress(Progress):
    """A climb's steps and the measure's value (``redres optimize``)."""

    def __init__(self, measure: str, stream=None, interval: float = 2.0) -> None:
        super().__init__(
            f"optimize {measure}",
            "{desc}: {n} steps{postfix}  [{elapsed}, {rate_fmt}]; Ctrl-C stops",
            "step",
            stream,
            interval,
        )
        self._measure = measure

    def __call__(self, iterations: int, value: float) -> None:
        self.show(iterations, None, f"{self._measure} = {value:.6g}")


class SectionProgress(Progress):
    """A command's sections, each named as it starts (``redres bench``)."""

    def __init__(self, label: str, sections: int, stream=None, interval: float = 2.0) -> None:
        super().__init__(
            label,
            "{desc} [{bar}] {n}/{total} sections{postfix}  [{elapsed}<{remaining}]",
            "section",
            stream,
            interval,
        )
        self._sections = sections
        self._done = 0

    def __call__(self, name: str) -> None:
        """Section ``name`` starts (the ones before it are done)."""
        self.show(self._done, self._sections, f"now: {name}")
        self._done += 1

    def done(self) -> None:
        self.show(self._sections, self._sections, "done")


def write(text: str, stream=None) -> None:
    """A line on ``stream`` (stderr) beside the bars drawn: on a terminal they are cleared
    and drawn again under it (``tqdm.write``)."""
    tqdm.write(text, file=stream or sys.stderr)
