"""Ctrl-C (and SIGTERM, SIGHUP) during a simulation: asked for, not raised inside Drake.

While ``StopOnInterrupt`` is active (in the main thread), SIGINT only sets
``requested``; the run loop checks it between chunks and stops cleanly, so that no
``KeyboardInterrupt`` is raised inside Drake's C++ or a system's callback.

SIGTERM is what SLURM, Kubernetes, systemd and Dask's nanny send to stop a job (SIGKILL
follows after a grace period), SIGHUP what a closed terminal sends. A program that wants
them to stop a run as Ctrl-C does -- the ``redres`` command line does -- calls
:func:`stop_signals_as_interrupt`: from then on each of ``STOP_SIGNALS`` raises
:class:`Stopped` (a ``KeyboardInterrupt``) outside a ``StopOnInterrupt`` and is a
request inside one. Without it, SIGTERM and SIGHUP keep their default (the process
ends at once), as Python's.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = [
    "STOP_SIGNALS",
    "StopOnInterrupt",
    "Stopped",
    "received_stop_signal",
    "stop_signals_as_interrupt",
]

#: The signals that stop a run as Ctrl-C does, once :func:`stop_signals_as_interrupt`.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Stopped(KeyboardInterrupt):
    """Raised by a stop signal outside a ``StopOnInterrupt`` (after
    :func:`stop_signals_as_interrupt`); ``signum`` is the signal's number. A
    ``KeyboardInterrupt``, so that what handles Ctrl-C handles it too."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals ``StopOnInterrupt`` turns into requests (SIGINT; all of STOP_SIGNALS
#: inside ``stop_signals_as_interrupt``).
_handled: tuple[int, ...] = (signal.SIGINT,)
#: The stop signals received since ``stop_signals_as_interrupt`` began, in order.
_received: list[int] = []


def received_stop_signal() -> int | None:
    """The first stop signal received (by ``StopOnInterrupt`` or, inside
    ``stop_signals_as_interrupt``, anywhere) since ``stop_signals_as_interrupt`` began;
    None when none was."""
    return _received[0] if _received else None


def _raise_stopped(signum, frame) -> None:
    _received.append(signum)
    raise Stopped(signum)


@contextlib.contextmanager
def stop_signals_as_interrupt(restore: bool = True) -> Iterator[None]:
    """While active (in the main thread), SIGINT, SIGTERM and SIGHUP all raise
    ``Stopped`` (outside a ``StopOnInterrupt``) or ask the run to stop (inside one);
    :func:`received_stop_signal` says which came first. The handlers before it come back
    on exit (unless ``restore`` is False: a process about to end keeps what it set).
    Off the main thread it does nothing.

    SIGINT is taken even when the process started with it ignored (``cmd &`` in a
    script ignores it); SIGTERM and SIGHUP started ignored stay ignored (``nohup cmd``
    ignores SIGHUP, so that closing the terminal does not stop it)."""
    global _handled
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    taken = [s for s in STOP_SIGNALS if s == signal.SIGINT or signal.getsignal(s) != signal.SIG_IGN]
    previous = {s: signal.signal(s, _raise_stopped) for s in taken}
    handled = _handled
    _handled = tuple(taken)
    _received.clear()
    try:
        yield
    finally:
        _handled = handled
        for s, handler in previous.items() if restore else ():
            signal.signal(s, handler)


class StopOnInterrupt:
    """A context manager: while active, Ctrl-C (SIGINT; SIGTERM and SIGHUP too inside
    ``stop_signals_as_interrupt``) sets ``requested`` (and ``signum``, the first signal's
    number) instead of raising. Nested in another, it begins requested when the outer
    one is, and passes its request on to the outer one when it ends. Outside the main
    thread (where signals cannot be handled) it does nothing.
    """

    def __init__(self) -> None:
        self.requested = False
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def _handler(self, signum, frame) -> None:
        if not self.requested:
            self.signum = signum
        self.requested = True
        _received.append(signum)

    def __enter__(self) -> StopOnInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handler) for s in _handled}
            outer = _stop_of(self._previous.get(signal.SIGINT))
            if outer is not None and outer.requested:  # asked for before this began
                self.requested, self.signum = True, outer.signum
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        outer = _stop_of(self._previous.get(signal.SIGINT))
        if self.requested and outer is not None and not outer.requested:
            outer.requested, outer.signum = True, self.signum
        self._previous = {}


def _stop_of(handler) -> StopOnInterrupt | None:
    """The ``StopOnInterrupt`` whose handler ``handler`` is, if it is one."""
    owner = getattr(handler, "__self__", None)
    return owner if isinstance(owner, StopOnInterrupt) else None
