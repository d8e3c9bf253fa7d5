"""Typed messages between the launcher and the fleet's processes (msgpack, versioned).

Coordinator calls (``alecsys/<run>/<cs>/service/call``, request/reply) carry a sequence number;
the coordinator serves them strictly in order, answers a repeated number from its cache (a
retried request is harmless) and refuses a gap.  Host-agent calls
(``alecsys/host/<name>/{spawn,stop}``) start and stop the processes placed on that host.
"""

from __future__ import annotations

from dataclasses import dataclass

from alecsys_net.classifier_system import Decision
from alecsys_net.codec import message
from alecsys_net.exchange import Candidate

DEPLOY_VERSION = 1


@message("alecsys.deploy.decide", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class DecideRequest:
    seq: int
    messages: list[int]


@message("alecsys.deploy.reinforce", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class ReinforceRequest:
    seq: int
    reward: float
    frozen: bool


@message("alecsys.deploy.hash", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class HashRequest:
    seq: int


@message("alecsys.deploy.stop", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class StopRequest:
    seq: int


@message("alecsys.deploy.checkpoint", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class CheckpointRequest:
    """At a cycle boundary: write the coordinator's state and every worker's slice into
    ``folder`` (created; the launcher names it and later deletes it)."""

    seq: int
    folder: str


CoordinatorRequest = DecideRequest | ReinforceRequest | HashRequest | StopRequest | \
    CheckpointRequest
REQUEST_TYPES = (DecideRequest, ReinforceRequest, HashRequest, StopRequest, CheckpointRequest)


@message("alecsys.deploy.decision", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class DecisionReply:
    """A `Decision` on the wire, bit for bit (floats are msgpack float64)."""

    seq: int
    action: int | None
    winners: list[tuple[float, int, float, int, int]]
    motor: list[bool]
    survived: list[bool]
    caused: list[bool]

    @classmethod
    def of(cls, seq: int, d: Decision) -> DecisionReply:
        return cls(seq, d.action, [tuple(w) for w in d.winners],  # type: ignore[misc]
                   list(d.motor), list(d.survived), list(d.caused))

    def to_decision(self) -> Decision:
        return Decision(self.action, [Candidate(*w) for w in self.winners], list(self.motor),
                        list(self.survived), list(self.caused))


@message("alecsys.deploy.ack", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class AckReply:
    seq: int


@message("alecsys.deploy.hash_reply", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class HashReply:
    seq: int
    sha256: str


@message("alecsys.deploy.checkpointed", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class CheckpointReply:
    """The checkpoint of request ``seq`` is complete on disk; the CS is at ``cycle``."""

    seq: int
    cycle: int


@message("alecsys.deploy.error", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class ErrorReply:
    """The request was refused or failed; ``reason`` says why."""

    seq: int
    reason: str


@message("alecsys.deploy.spawn", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class SpawnRequest:
    """Start ``alecsys ARGV...`` on the agent's host for run ``run`` (role names it in logs)."""

    run: str
    role: str
    argv: list[str]


@message("alecsys.deploy.spawned", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class SpawnReply:
    pid: int


@message("alecsys.deploy.status", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class StatusRequest:
    """Which of run ``run``'s processes on this host have exited, with code and output tail."""

    run: str


@message("alecsys.deploy.status_reply", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class StatusReply:
    exited: list[tuple[str, int, str]]
    """(role, exit code, last lines of output) of every process that exited."""


@message("alecsys.deploy.stop_run", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class StopRunRequest:
    """Stop (TERM, then KILL) and reap every process of run ``run`` on this host."""

    run: str


@message("alecsys.deploy.host_error", version=DEPLOY_VERSION)
@dataclass(frozen=True, slots=True)
class HostErrorReply:
    reason: str
