"""Entry point of every process a launcher or host agent starts: `alecsys ...` that dies
with its starter.

``python -m deploy.child ARGS...`` asks the kernel for SIGTERM when the starting process dies
(Linux ``PR_SET_PDEATHSIG``), checks that the starter (``ALECSYS_PARENT_PID``) is still its
parent (it may have died before the request), then runs ``alecsys ARGS...``.  So even a
SIGKILLed launcher leaves no orphans, including processes that never saw its liveliness token.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1
PARENT_ENV = "ALECSYS_PARENT_PID"


def die_with_parent() -> bool:
    """True if the parent is still the starter (and the death signal is armed)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the liveliness watch still applies
        pass
    expected = os.environ.get(PARENT_ENV)
    return expected is None or os.getppid() == int(expected)


def main() -> int:
    if not die_with_parent():
        print("the launcher is gone before this process started", file=sys.stderr)
        return 1
    from alecsys_net.cli import main as cli_main

    return cli_main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
