"""The supervisor's records: a unit (the processes restarted together), its journal (every
request and reply since its checkpoint), a loss and its measured recovery, and the reply checks
of journaled calls."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from alecsys_net.deploy.fleet_checkpoint import Entry
from alecsys_net.deploy.messages import ErrorReply
from alecsys_net.errors import AlecsysError
from alecsys_net.net.codec import decode
from alecsys_net.world.messages import WorldErrorReply

FAIL_WAIT = 2.0
"""Seconds a failed request waits for the monitor to report a lost process; if none is
reported, the failure is the request's own and is raised."""
MAX_RECOVERIES = 20


class RecoveryError(AlecsysError):
    """A unit could not be recovered, or its replay did not give the journaled replies."""


@dataclass(slots=True)
class Failure:
    """A unit's first noticed loss: which process, when (monotonic) and how."""

    role: str
    when: float
    how: str


@dataclass
class Journal:
    """One coordinator's or world's requests and replies; ``replay`` answers a resumed run's
    first requests (already on disk), ``pending`` holds those since the last checkpoint."""

    replay: list[Entry] = field(default_factory=list)
    count: int = 0
    pending: list[Entry] = field(default_factory=list)

    def record(self, entry: Entry) -> None:
        self.pending.append(entry)
        self.count += 1


class LocalCoordinator(Protocol):
    """A coordinator inside the launcher (``coordinator: launcher``): it answers the same
    request bytes as a coordinator process, called directly."""

    def call(self, payload: bytes) -> bytes: ...

    def close(self) -> None:
        """Stop its workers and release the session's subscriptions it holds."""


@dataclass
class Unit:
    """The processes restarted together: a coordinator and its workers, or the environment;
    for a coordinator inside the launcher, its workers (and ``local``, rebuilt with them)."""

    name: str
    roles: list[str]
    ready_key: str
    start_local: Callable[[str | None], LocalCoordinator] | None = None
    """A coordinator inside the launcher: builds it from a checkpoint folder (None: from the
    start) once its workers were (re)started."""
    local: LocalCoordinator | None = None
    lock: threading.RLock = field(default_factory=threading.RLock)
    gen: int = 0
    ready: bool = True
    failure: Failure | None = None
    failed: threading.Event = field(default_factory=threading.Event)
    last_ok: float = field(default_factory=time.monotonic)


def _check(kind: type, refusal: type[ErrorReply] | type[WorldErrorReply], who: str
           ) -> Callable[[bytes], None]:
    """A reply check: ``kind`` or a ``refusal``, which becomes an error naming ``who``."""

    def check(data: bytes) -> None:
        reply: Any = decode(data, (kind, refusal))
        if isinstance(reply, refusal):
            raise AlecsysError(f"{who}: {reply.reason}")

    return check


def check_cs(kind: type) -> Callable[[bytes], None]:
    return _check(kind, ErrorReply, "coordinator")


def check_world(kind: type) -> Callable[[bytes], None]:
    return _check(kind, WorldErrorReply, "world")
