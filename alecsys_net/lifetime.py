"""How a long-running process (worker, coordinator, environment service, host agent) ends.

SIGTERM or SIGINT sets a stop flag, so the process leaves its loop and closes its sessions.
But a close can block inside a library call (seen once under load: a coordinator sleeping in
Zenoh's shutdown after the launcher died and PR_SET_PDEATHSIG sent SIGTERM), and then the
process outlives its run.  So every stop also arms a hard exit that fires if the process is
still alive `SHUTDOWN_GRACE` seconds later.
"""

from __future__ import annotations

import os
import signal
import threading
from types import FrameType

SHUTDOWN_GRACE = 5.0
"""Seconds a process may take to close down once told to stop."""


def exit_hard_after(grace: float, code: int) -> None:
    """End the process with ``code`` in ``grace`` seconds unless it has exited by then."""
    timer = threading.Timer(grace, os._exit, (code,))
    timer.daemon = True
    timer.start()


def stop_on_signals(stop: threading.Event, grace: float = SHUTDOWN_GRACE) -> None:
    """SIGTERM and SIGINT set ``stop`` and arm the hard exit (code 128 + signal number)."""

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if not stop.is_set():
            exit_hard_after(grace, 128 + signum)
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
