"""Ctrl-C during a simulation (diagrams/interrupt.py): inside ``StopOnInterrupt`` a SIGINT
is a request, not a ``KeyboardInterrupt``; the handler before it comes back on exit; off
the main thread it changes nothing. Under ``stop_signals_as_interrupt`` SIGTERM and
SIGHUP do the same (unless ignored from the start); nested stops share a request."""

import os
import signal
import threading
import time

import pytest

from redres.diagrams.interrupt import (
    STOP_SIGNALS,
    StopOnInterrupt,
    Stopped,
    received_stop_signal,
    stop_signals_as_interrupt,
)


def _wait_for(flag, timeout=2.0) -> bool:
    deadline = time.monotonic() + timeout
    while not flag() and time.monotonic() < deadline:
        time.sleep(0.001)
    return flag()


def test_a_sigint_inside_is_asked_for_and_the_old_handler_comes_back():
    # Signals are handled in the main thread only: a SIGINT sent from elsewhere would be
    # a KeyboardInterrupt of the test process, not a failing test.
    assert threading.current_thread() is threading.main_thread()
    before = signal.getsignal(signal.SIGINT)
    with StopOnInterrupt() as stop:
        assert not stop.requested
        assert signal.getsignal(signal.SIGINT) != before
        os.kill(os.getpid(), signal.SIGINT)  # raised nothing: the handler only records it
        assert _wait_for(lambda: stop.requested)
    assert signal.getsignal(signal.SIGINT) == before


def test_off_the_main_thread_it_changes_nothing():
    before = signal.getsignal(signal.SIGINT)
    seen = {}

    def run():
        with StopOnInterrupt() as stop:
            seen["handler"] = signal.getsignal(signal.SIGINT)
            seen["requested"] = stop.requested

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    assert seen == {"handler": before, "requested": False}
    assert signal.getsignal(signal.SIGINT) == before


def test_sigterm_and_sighup_stop_as_ctrl_c_under_stop_signals_as_interrupt():
    """Inside: a request, its signal recorded; outside a StopOnInterrupt: Stopped (a
    KeyboardInterrupt) with the signal's number; the handlers before it come back."""
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    with stop_signals_as_interrupt():
        with StopOnInterrupt() as stop:
            os.kill(os.getpid(), signal.SIGTERM)
            assert _wait_for(lambda: stop.requested)
            os.kill(os.getpid(), signal.SIGHUP)  # a second one: the first is kept
            time.sleep(0.01)
        assert stop.signum == signal.SIGTERM
        assert received_stop_signal() == signal.SIGTERM
        with pytest.raises(Stopped) as e:
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(1.0)  # raised before this ends
        assert e.value.signum == signal.SIGHUP and isinstance(e.value, KeyboardInterrupt)
    assert {s: signal.getsignal(s) for s in STOP_SIGNALS} == before


def test_a_signal_ignored_at_the_start_stays_ignored():
    """``nohup`` ignores SIGHUP so that closing the terminal does not stop the command."""
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with stop_signals_as_interrupt(), StopOnInterrupt() as stop:
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)
            assert not stop.requested
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_nested_stops_see_the_outer_request_and_pass_theirs_on():
    with StopOnInterrupt() as outer:
        with StopOnInterrupt() as inner:
            os.kill(os.getpid(), signal.SIGINT)
            assert _wait_for(lambda: inner.requested)
        assert outer.requested and outer.signum == signal.SIGINT
        with StopOnInterrupt() as later:  # begun after the request: requested at once
            assert later.requested
