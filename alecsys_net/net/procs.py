"""Processes: free ports, child process groups that never leak, and how a long-running process ends.

:class:`ProcessGroup` starts ``python -m <module>`` children in their own sessions (so a
whole child process tree can be signalled), drains their output on a thread (so a chatty
child never blocks on a full pipe), waits for readiness lines, and on exit terminates, then
kills, every process group it started, even when the caller raised.

A long-running process (worker, coordinator, environment service, host agent) ends this way:

SIGTERM or SIGINT sets a stop flag, so the process leaves its loop and closes its sessions.
But a close can block inside a library call (seen once under load: a coordinator sleeping in
Zenoh's shutdown after the launcher died and PR_SET_PDEATHSIG sent SIGTERM), and then the
process outlives its run.  So every stop also arms a hard exit that fires if the process is
still alive `SHUTDOWN_GRACE` seconds later.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import os
import queue
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from types import FrameType
from typing import IO

from alecsys_net.net.transport import Closeable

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


SHUTDOWN_GRACE = 5.0
"""Seconds a process may take to close down once told to stop."""


def exit_hard_after(grace: float, code: int) -> None:
    """End the process with ``code`` in ``grace`` seconds unless it has exited by then."""
    timer = threading.Timer(grace, os._exit, (code,))
    timer.daemon = True
    timer.start()


def stop_on_signals(stop: threading.Event, grace: float | None = SHUTDOWN_GRACE) -> None:
    """SIGTERM and SIGINT set ``stop`` and, unless ``grace`` is None, arm the hard exit
    (code 128 + signal number).

    The Python handler only writes the signal's number to a pipe; a relay thread does the
    rest.  Setting an Event inside the handler itself can deadlock: the handler runs in the
    main thread between two bytecodes, possibly while that thread holds the Event's lock
    (in ``stop.wait``, or in a first handler's ``set`` when a second signal arrives; seen
    in CI as a bench robot that never died with its environment service).

    After the first request both signals are ignored: the relay acts on one only, and the
    interpreter's shutdown puts back the default action (death by the signal) for a signal
    that still has a Python handler, so a later signal of a burst would kill the process
    as it exits."""
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        with contextlib.suppress(OSError):  # a full pipe already holds a stop request
            os.write(write_end, bytes([signum]))
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    def relay() -> None:
        signum = os.read(read_end, 1)[0]
        if grace is not None:
            exit_hard_after(grace, 128 + signum)
        stop.set()

    threading.Thread(target=relay, name="stop-signals", daemon=True).start()
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)


def signal_and_reap(procs: Sequence[subprocess.Popen[bytes]], sig: int | None,
                    grace: float) -> None:
    """Signal the process group of each live process (if ``sig``), then wait up to ``grace``
    seconds in all for them to exit (reaping them)."""
    live = [p for p in procs if p.poll() is None]
    if sig is not None:
        for p in live:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, sig)
    deadline = time.monotonic() + grace
    for p in live:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=max(0.0, deadline - time.monotonic()))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago, below the kernel's ephemeral range.

    A port the OS picks for port 0 comes from the ephemeral range, where outgoing connections
    take their source ports: an unrelated connection can take it before the child binds it
    (seen in CI as "Address already in use"). Below that range only other listeners race."""
    low = _ephemeral_low()
    pick = random.SystemRandom()
    for _ in range(100):
        port = pick.randrange(20000, low) if low > 21000 else 0
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            chosen: int = s.getsockname()[1]
            return chosen
    raise OSError("no free TCP port on 127.0.0.1")


def _ephemeral_low() -> int:
    """The lowest port of the kernel's ephemeral range (Linux; 32768 where unknown)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def loopback_endpoint(port: int | None = None) -> str:
    """The Zenoh TCP endpoint on loopback for ``port`` (a free one when None)."""
    return f"tcp/127.0.0.1:{free_port() if port is None else port}"


class _Output:
    """Lines of a child's stdout+stderr: a queue for readiness waits and a tail for reports."""

    def __init__(self, stream: IO[str]) -> None:
        self.lines: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self.tail: collections.deque[str] = collections.deque(maxlen=200)
        self._thread = threading.Thread(target=self._drain, args=(stream,), daemon=True)
        self._thread.start()

    def _drain(self, stream: IO[str]) -> None:
        with contextlib.suppress(ValueError, OSError):
            for line in stream:
                self.tail.append(line.rstrip("\n"))
                self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def join(self, timeout: float) -> None:
        self._thread.join(timeout)


_OUTPUTS: dict[int, _Output] = {}


def wait_for_line(proc: subprocess.Popen[str], pattern: str, timeout: float = 15.0) -> str:
    """Wait until the child prints a line matching regex ``pattern``; return that line.

    Raises ``TimeoutError`` (with the child's recent output) on timeout, or ``RuntimeError``
    if the child exits first. Only for children started by :class:`ProcessGroup`.
    """
    out = _OUTPUTS.get(proc.pid)
    if out is None:
        raise ValueError("wait_for_line works on processes started by ProcessGroup.spawn")
    rx = re.compile(pattern)
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(
                f"pid {proc.pid}: no line matching {pattern!r} in {timeout:g} s; output:\n"
                + "\n".join(out.tail)
            )
        try:
            line = out.lines.get(timeout=left)
        except queue.Empty:
            continue
        if line is None:
            out.lines.put(None)
            proc.wait(timeout=5)
            raise RuntimeError(
                f"pid {proc.pid} exited with code {proc.returncode} before printing "
                f"{pattern!r}; output:\n" + "\n".join(out.tail)
            )
        if rx.search(line):
            return line


class ProcessGroup(Closeable):
    """Spawns and tracks child processes; on exit terminates then kills all of them."""

    def __init__(self, grace: float = 3.0) -> None:
        self.grace = grace
        self.procs: list[subprocess.Popen[str]] = []

    def spawn(
        self,
        module: str,
        *args: str,
        env: dict[str, str] | None = None,
        cwd: str | None = None,
    ) -> subprocess.Popen[str]:
        """Start ``python -u -m module *args`` in a new session, output captured."""
        return self.spawn_cmd([sys.executable, "-u", "-m", module, *args], env=env, cwd=cwd)

    def spawn_cmd(
        self,
        cmd: Sequence[str],
        env: dict[str, str] | None = None,
        cwd: str | None = None,
    ) -> subprocess.Popen[str]:
        """Start any command in a new session, stdout and stderr merged and captured."""
        full_env = dict(os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        if env:
            full_env.update(env)
        proc = subprocess.Popen(
            list(cmd),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=full_env,
            cwd=cwd,
            start_new_session=True,
        )
        self.procs.append(proc)
        assert proc.stdout is not None
        _OUTPUTS[proc.pid] = _Output(proc.stdout)
        return proc

    def wait_for_line(
        self, proc: subprocess.Popen[str], pattern: str, timeout: float = 15.0
    ) -> str:
        """See :func:`wait_for_line`."""
        return wait_for_line(proc, pattern, timeout)

    def output(self, proc: subprocess.Popen[str]) -> str:
        """The last lines the child printed."""
        out = _OUTPUTS.get(proc.pid)
        return "" if out is None else "\n".join(out.tail)

    def kill(self, proc: subprocess.Popen[str], sig: int = signal.SIGKILL) -> None:
        """Signal the child's whole process group (default SIGKILL) and reap it."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=self.grace)

    def close(self) -> None:
        """SIGTERM every group, wait up to ``grace`` s, SIGKILL what is left, reap all."""
        live = [p for p in self.procs if p.poll() is None]
        for p in live:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGTERM)
        deadline = time.monotonic() + self.grace
        for p in live:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
        for p in self.procs:
            # The group may outlive its leader: always SIGKILL the group.
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=5)
        for p in self.procs:
            out = _OUTPUTS.pop(p.pid, None)
            if out is not None:
                out.join(timeout=1.0)
            if p.stdout is not None:
                p.stdout.close()
        self.procs.clear()


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def cpu_seconds(pids: Sequence[int] = ()) -> float:
    """CPU seconds (user + system, every thread) used so far by this process and the live
    processes ``pids`` (from /proc/<pid>/stat; a process already gone counts 0): the cost of a
    fleet is the sum over all its processes, not the coordinator's wall time."""
    me = os.times()
    total = me.user + me.system
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat", "rb") as f:
                text = f.read()
        except OSError:
            continue
        fields = text[text.rindex(b")") + 2:].split()  # the name may hold spaces
        total += (int(fields[11]) + int(fields[12])) / _TICK
    return total
