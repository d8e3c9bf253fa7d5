"""What the experiments, the robot learner and telemetry need of a classifier system, wherever
it runs: `LearningCS` (`ClassifierSystem` in this process, a deployed fleet's `RemoteCS` and
its supervised `GuardedCS`), and the typed figures it reports (`CSStats`).

Telemetry reads `stats()` instead of probing attributes, so it never needs to know which engine
or process holds the rules.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple, Protocol, runtime_checkable

if TYPE_CHECKING:
    from concurrent.futures import Future

    from alecsys_net.ics.classifier_system import Decision


class WorkerLoad(NamedTuple):
    """One worker of a distributed backend, as its coordinator counts it."""

    worker: int
    """Its index in the topology."""
    alive: bool | None
    """Whether its process is running (from the process when its coordinator started it,
    else from its liveliness token); None where nobody can tell."""
    compute_ns: int
    """Its time in CFSlice.handle_cycle, summed over the cycles."""


class BackendLoad(NamedTuple):
    """Where a backend's cycle time went, summed since it started (cumulative counters, so a
    reader can take differences between two readings)."""

    cycles: int = 0
    backend_ns: int = 0
    """Wall time of the cycle round trips (publish down ... merged answer decoded)."""
    workers: tuple[WorkerLoad, ...] = ()
    """Empty for a backend without worker processes (in-process partitions)."""


class CSStats(NamedTuple):
    """A classifier system's figures for telemetry; None where this process cannot know them
    (a `RemoteCS`: they live in its coordinator, which publishes its own)."""

    cycle: int | None
    energy: float | None
    ga_rounds: int | None
    mutespec_rounds: int | None
    cover_rounds: int | None
    frozen: bool
    local: bool
    """The population is in this process: `population()` is a gather, not a request (a
    remote population is only its hash, and asking for it would be one more journaled
    request to the coordinator)."""
    load: BackendLoad = BackendLoad()


class Digest(Protocol):
    """What every `population()` gives: its hash (a `Population`, or a remote one's sha256)."""

    def sha256(self) -> str: ...


class LearningCS(Protocol):
    """A classifier system driven cycle by cycle: `decide`, then `reinforce`; ``frozen`` and
    ``discovery`` are read by the next `reinforce`."""

    frozen: bool
    discovery: bool

    def decide(self, detector_messages: Sequence[int], /) -> Decision: ...

    def reinforce(self, reward: float, /) -> None: ...

    def population(self) -> Digest: ...

    def stats(self) -> CSStats: ...

    def close(self) -> None:
        """Release what it holds (worker processes, its coordinator); idempotent."""


@runtime_checkable
class AsyncDecider(Protocol):
    """A `LearningCS` that can start a decision and return at once (a deployed fleet's
    `RemoteCS`): two of them then compute the same cycle at the same time.  Callers check it
    with ``isinstance`` and fall back to `LearningCS.decide`."""

    def decide_async(self, detector_messages: Sequence[int], /) -> Future[Decision]: ...
