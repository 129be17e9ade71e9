"""The Meshcat server of ``redres trace --live``: bound to the loopback interface unless
the user names another address (then a one-line warning), on Drake's port or a chosen
one, and kept up after the run until Ctrl-C.

Every other command records in a Meshcat bound to the loopback interface too
(``trace_job.run_trace``): nothing listens beyond this machine unless asked.
"""

from __future__ import annotations

import ipaddress
import signal
import sys
import time
from typing import TYPE_CHECKING

from redres.experiments.errors import MeshcatError

if TYPE_CHECKING:
    from pydrake.geometry import Meshcat

__all__ = [
    "DEFAULT_HOST",
    "MeshcatError",
    "start_live_meshcat",
    "exposure_warning",
    "is_loopback_host",
    "wait_until_interrupted",
]

#: Drake resolves it to 127.0.0.1 (Drake's own default, "*", is every interface).
DEFAULT_HOST = "localhost"


def _check_host(host: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    """``localhost`` (None) or an IP address literal. Host names are refused: Drake waits
    forever on one that does not resolve, and an empty host or Drake's "*"
    would mean every interface without saying so."""
    if host == DEFAULT_HOST:
        return None
    try:
        return ipaddress.ip_address(host)
    except ValueError:
        raise MeshcatError(
            f"--host {host!r}: must be an IP address (e.g. 127.0.0.1, ::1, or 0.0.0.0 for "
            f"every IPv4 interface) or {DEFAULT_HOST}"
        ) from None


def is_loopback_host(host: str) -> bool:
    """Whether Meshcat bound to ``host`` is reachable from this machine only."""
    ip = _check_host(host)
    return ip is None or ip.is_loopback


def exposure_warning(host: str, port: int) -> str | None:
    """One line for a --host beyond the loopback interface; None for a loopback one."""
    if is_loopback_host(host):
        return None
    return (
        f"warning: Meshcat listens on {host} port {port}, beyond the loopback interface: "
        "anyone who can reach this machine can connect and watch the scene; "
        f"to watch from another machine, keep the default host and tunnel instead: "
        f"ssh -L {port}:localhost:{port} THIS_MACHINE"
    )


def start_live_meshcat(host: str = DEFAULT_HOST, port: int | None = None) -> Meshcat:
    """A Meshcat server on ``host`` (``localhost`` or an IP address) and ``port`` (None:
    Drake's default, 7000, or the next free one). Raises MeshcatError when the host is
    not an address or the server cannot listen there (port taken, address not on this
    machine)."""
    # Drake's geometry module here, not at the top: the command line reads DEFAULT_HOST
    # for its help, which would otherwise wait for it.
    from pydrake.geometry import Meshcat, MeshcatParams

    ip = _check_host(host)
    params = MeshcatParams(host=host, port=port)
    if ip is not None and ip.version == 6:
        params.web_url_pattern = "http://[{host}]:{port}"
    try:
        return Meshcat(params)
    except RuntimeError as e:
        where = f"{host} port {port}" if port is not None else host
        raise MeshcatError(
            f"--host/--port: Meshcat cannot listen on {where} (is the port taken, or the "
            f"address not one of this machine's?): {e}"
        ) from None


def wait_until_interrupted(message: str | None = None) -> None:
    """Prints ``message`` (to stderr), sleeps until Ctrl-C (SIGINT; SIGTERM and SIGHUP
    too under ``interrupt.stop_signals_as_interrupt``, as the command line runs) and
    returns then, without a traceback; a second signal during the shutdown that follows
    is ignored. The message is printed inside the wait, so that a Ctrl-C the moment it
    appears is the Ctrl-C it asks for."""
    from redres.diagrams.interrupt import STOP_SIGNALS

    try:
        if message is not None:
            print(message, file=sys.stderr, flush=True)
        while True:
            time.sleep(3600.0)
    except KeyboardInterrupt:
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
