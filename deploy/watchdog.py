"""Process-lifetime guard shared by the fleet's long-running processes.

Every process of a deployed run exits when the launcher's liveliness token vanishes (the
launcher was killed) or on SIGTERM/SIGINT, so that nothing outlives its run.
"""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType

from alecsys_net.transport import Transport


def stop_on_signals(stop: threading.Event) -> None:
    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)


def wait_while_launcher_lives(transport: Transport, token: str, stop: threading.Event,
                              startup_timeout: float) -> str:
    """Block until ``stop`` is set, the launcher's token vanishes, or it never appears within
    ``startup_timeout``; return why."""
    watch = transport.watch_liveliness(token)
    try:
        deadline = time.monotonic() + startup_timeout
        seen = False
        while not stop.is_set():
            if token in watch.alive():
                seen = True
            elif seen:
                return "launcher gone"
            elif time.monotonic() > deadline:
                return "no launcher"
            watch.recv(timeout=0.1)
        return "stopped"
    finally:
        watch.close()
