"""Ctrl-C during a simulation: asked for, not raised inside Drake.

While ``StopOnInterrupt`` is active (in the main thread), SIGINT only sets
``requested``; the run loop checks it between chunks and stops cleanly, so that no
``KeyboardInterrupt`` is raised inside Drake's C++ or a system's callback.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["StopOnInterrupt"]


class StopOnInterrupt:
    """A context manager: while active, Ctrl-C (SIGINT) sets ``requested`` instead of
    raising. Outside the main thread (where signals cannot be handled) it does nothing.
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def _handler(self, signum, frame) -> None:
        self.requested = True

    def __enter__(self) -> StopOnInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
