"""Test helpers shared by every test suite: free ports, child processes that never leak.

:class:`ProcessGroup` starts ``python -m <module>`` children in their own sessions (so a
whole child process tree can be signalled), drains their output on a thread (so a chatty
child never blocks on a full pipe), waits for readiness lines, and on exit terminates, then
kills, every process group it started, even when the test body raised.

Run as a module it is a tiny Zenoh echo service used by the transport tests and the latency
benchmark::

    python -m alecsys_net.testing echo-server --listen tcp/127.0.0.1:7447 --prefix t/echo

It republishes ``<prefix>/ping/<x>`` samples on ``<prefix>/pong/<x>``, answers requests on
``<prefix>/echo`` with the payload and on ``<prefix>/fail`` with an error, holds the
liveliness token ``<prefix>/alive/echo``, prints ``READY`` and runs until SIGTERM.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import IO, TYPE_CHECKING

from alecsys_net.transport import Closeable

if TYPE_CHECKING:
    from alecsys_net.transport import Subscription, Transport

__all__ = [
    "ProcessGroup",
    "free_port",
    "loopback_endpoint",
    "wait_for_line",
    "wait_served",
    "wait_subscribed",
]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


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


# --- route readiness ----------------------------------------------------------------------


def wait_subscribed(
    publisher: Transport, sub: Subscription, key: str, timeout: float = 10.0
) -> None:
    """Block until samples ``publisher`` sends on ``key`` reach ``sub``; then drain the probes.

    Zenoh propagates a new subscription to remote sessions asynchronously, so a publish right
    after ``subscribe`` may find no route yet. This probes ``key`` (which ``sub`` must match)
    until one probe arrives, then sends an end marker and consumes everything up to it, so the
    subscription is empty of probes afterwards. Other traffic on ``sub`` meanwhile is dropped.
    """
    from alecsys_net.transport import TransportTimeout

    deadline = time.monotonic() + timeout
    token = os.urandom(8).hex().encode()
    while True:
        publisher.publish(key, b"probe:" + token)
        got = sub.recv(timeout=0.02)
        if got is not None and got.payload == b"probe:" + token:
            break
        if time.monotonic() > deadline:
            raise TransportTimeout(f"no route from publisher to {sub.key_expr!r} via {key!r}")
    marker = b"end:" + token
    publisher.publish(key, marker)
    while True:
        got = sub.recv(timeout=max(0.0, deadline - time.monotonic()))
        if got is None:
            raise TransportTimeout(f"end marker on {key!r} never arrived")
        if got.payload == marker:
            return


def wait_served(
    client: Transport, key: str, payload: bytes = b"", timeout: float = 10.0
) -> bytes:
    """Retry ``request(key, payload)`` until a server answers (a reply, not a timeout)."""
    from alecsys_net.transport import TransportTimeout

    deadline = time.monotonic() + timeout
    while True:
        try:
            return client.request(key, payload, timeout=0.5)
        except TransportTimeout:
            if time.monotonic() > deadline:
                raise


# --- echo service -----------------------------------------------------------------------------


def _echo_server(argv: Sequence[str]) -> int:
    from alecsys_net.transport import Sample
    from alecsys_net.zenoh_transport import ZenohConfig, ZenohTransport

    ap = argparse.ArgumentParser(prog="python -m alecsys_net.testing echo-server")
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--mode", default="peer", choices=["peer", "client", "router"])
    ap.add_argument("--prefix", default="test/echo")
    ap.add_argument("--low-latency", action="store_true")
    ns = ap.parse_args(argv)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    cfg = ZenohConfig(
        mode=ns.mode, listen=tuple(ns.listen), connect=tuple(ns.connect),
        low_latency=ns.low_latency,
    )
    prefix = ns.prefix
    ping = f"{prefix}/ping/"

    def fail(s: Sample) -> bytes:
        raise RuntimeError(f"asked to fail with {s.payload!r}")

    with ZenohTransport(cfg) as t:
        sub = t.subscribe(f"{prefix}/ping/**")
        t.serve(f"{prefix}/echo", lambda s: s.payload)
        t.serve(f"{prefix}/fail", fail)
        t.declare_liveliness(f"{prefix}/alive/echo")
        print("READY", flush=True)
        while not stop.is_set():
            s = sub.recv(timeout=0.2)
            if s is not None:
                t.publish(f"{prefix}/pong/" + s.key[len(ping):], s.payload)
    print("BYE", flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m alecsys_net.testing echo-server ...``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] != "echo-server":
        print("usage: python -m alecsys_net.testing echo-server [options]", file=sys.stderr)
        return 2
    return _echo_server(args[1:])


if __name__ == "__main__":
    sys.exit(main())
