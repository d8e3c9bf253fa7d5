"""The coordinator's side of the distributed engine: the fleet protocol over any Transport.

`DistributedBackend(transport, keys, topology, params)` speaks the protocol only: it publishes
down messages, waits for the answers and watches the workers' liveliness tokens, over whatever
`Transport` the caller opened (Zenoh between processes, a `MemoryHub` in one process).  It
starts no process and opens no session.  The caller composes: open a transport, start the
workers (`alecsys_net.workers.local`: processes over Zenoh, or threads on a MemoryHub), build
the backend on the transport.  Same seed and config give the same run, bit for bit, as the
in-process engine with as many partitions (docs/design.md).

Protocol (docs/distributed.md): one down-up round trip per cycle through the reduction tree;
a GA round adds one nominate round trip; the final gather asks every worker to send its slice
straight to the coordinator.  GA children (`Children`, one column per field) carry copies of
their parents and travel in the next cycle's broadcast, so every worker sees them and the
position holder builds the child; the paper's variant (parent holders send copies to the
offspring holders) is not done.

The coordinator may hold a slice itself (``local``: a `CFSlice` of partition 0 in this
process, the paper's MLprocess sitting on a transputer too): it sends the down message to the
roots first, handles its own slice while the workers compute, then merges its answer with
theirs, so a fleet of N partitions needs only N-1 worker processes.

Failure: a worker whose liveliness token vanishes (or whose process exits, when the caller
handed over its `WorkerHost`) makes the next call raise `WorkerLost` after the fleet was closed;
with ``recoverable=True`` the fleet stays up instead, and alecsys_net/fleet/recovery.py replaces
the lost worker (`replace_worker`, through the host), rolls the others back (`rollback`) and
re-runs from the last checkpoint (`checkpoint`).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from alecsys_net.errors import AlecsysError, ConfigError
from alecsys_net.fleet.layout import decode_fleet, encode_fleet
from alecsys_net.fleet.topology import Topology
from alecsys_net.fleet.wire import (
    UP_TYPES,
    AckMsg,
    CheckpointMsg,
    CycleMsg,
    ErrorMsg,
    GatherMsg,
    NominateMsg,
    NominationsMsg,
    PopulationMsg,
    ProbeMsg,
    ProbeReplyMsg,
    RollbackMsg,
    StopMsg,
    UpAnswer,
    UpMsg,
    population_from_wire,
)
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.exchange import CycleDown, CycleUp, NominateRequest, Nominations, merge_ups
from alecsys_net.ics.genetic import merge_nominations
from alecsys_net.ics.learning import BackendLoad, WorkerLoad
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population
from alecsys_net.net.codec import DecodeError, decode, encode
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.transport import Closeable, Subscription, Transport, TransportError

__all__ = ["DistributedBackend", "FleetError", "FleetTiming", "WorkerHost", "WorkerLost"]

POLL = 0.05
"""Seconds between liveness checks while waiting for an answer (only spent when none came)."""
GATHER_CHUNK_ROWS = 200_000
"""Rows per population chunk: ~21 MB, under the codec's 64 MB payload limit."""

A = TypeVar("A", UpMsg, NominationsMsg, ProbeReplyMsg)
_H = TypeVar("_H", bound=Closeable)


class FleetError(AlecsysError):
    """The worker fleet failed: it did not start, a worker reported an error, or no answer came."""


class WorkerLost(FleetError):
    """A worker process died (liveliness token gone or process exited) during the run."""

    def __init__(self, text: str, worker: int = -1, detected: float = 0.0) -> None:
        super().__init__(text)
        self.worker = worker
        """Index of the lost worker."""
        self.detected = detected
        """time.monotonic() when the coordinator noticed."""


class WorkerHost(Protocol):
    """The workers' side the backend may look at without knowing what they run in: processes
    (`alecsys_net.workers.local.WorkerProcesses`) or threads (`WorkerThreads`)."""

    def exited(self) -> int | None:
        """Index of a worker that has stopped running, if any."""

    def exit_code(self, i: int, wait: float = 0.0) -> int | None:
        """Worker ``i``'s exit code, waiting up to ``wait`` s for it; None while it runs."""

    def alive(self) -> list[bool]:
        """Per worker index: still running."""

    def kill(self, i: int) -> None:
        """Stop worker ``i`` at once, as a crash would (fault injection, replacement)."""

    def start(self, i: int, slice_path: str | None = None) -> None:
        """(Re)start worker ``i``, from the population file ``slice_path`` if given."""


@dataclass(slots=True)
class FleetTiming:
    """Where the time of the cycles went, as the coordinator sees it."""

    cycles: int = 0
    backend_ns: int = 0
    """Wall time inside DistributedBackend.cycle (publish down ... merged up decoded)."""
    compute_max_ns: int = 0
    """Per cycle, the longest time one worker spent in CFSlice.handle_cycle, summed."""
    compute_sum_ns: int = 0
    """Per cycle, all workers' time in handle_cycle, summed."""
    compute_each_ns: dict[int, int] = field(default_factory=dict)
    """Per worker index, its time in handle_cycle summed over the cycles: its load."""
    nominate_rounds: int = 0
    nominate_ns: int = 0
    """Wall time inside DistributedBackend.nominate (GA, mutespec and covering rounds)."""

    def reset(self) -> None:
        self.cycles = self.backend_ns = self.compute_max_ns = self.compute_sum_ns = 0
        self.compute_each_ns = {}
        self.nominate_rounds = self.nominate_ns = 0


class DistributedBackend:
    """The coordinator's side of the fleet; implements classifier_system.Backend.

    ``workers`` is the host of the workers when this process started them (it adds process
    exits to the liveness checks and makes `replace_worker` possible); ``owns`` is closed by
    `close` after the workers were told to stop (the composer hands over its ExitStack of
    transport and workers, so that ``cs.close()`` releases everything)."""

    def __init__(self, transport: Transport, keys: FleetKeys, topology: Topology,
                 params: ICSParams, *, workers: WorkerHost | None = None,
                 owns: contextlib.ExitStack | None = None, recoverable: bool = False,
                 startup_timeout: float = 60.0, reply_timeout: float = 120.0,
                 local: CFSlice | None = None) -> None:
        self._owns = owns
        self._closed = False
        self._handles: list[Closeable] = []
        try:
            if not 1 <= topology.workers <= params.population:
                raise ConfigError(f"{keys.cs}: workers must be in [1, {params.population}], "
                                  f"got {topology.workers}")
            if local is not None and recoverable:
                raise ConfigError(f"{keys.cs}: a coordinator holding a slice cannot recover "
                                  f"lost workers (its checkpoints cover workers only)")
            self.local = local
            """The coordinator's own slice (partition 0), or None: the workers hold all."""
            self.transport = transport
            self.keys = keys
            self.topology = topology
            self.params = params
            self.name = keys.cs
            self.workers = workers
            self.recoverable = recoverable
            """Keep the fleet up when a worker is lost (the caller recovers); else close it."""
            self.reply_timeout = reply_timeout
            self.timing = FleetTiming()
            self.bad_payloads = 0
            """Bad payloads dropped by the workers (as of the last answer) and the coordinator."""
            self._own_bad = 0
            self._seq = 0
            self.roots = topology.roots()
            self._ups = [(r, self._hold(transport.subscribe(keys.up(r)))) for r in self.roots]
            self._pop = self._hold(transport.subscribe(keys.population_all, capacity=1 << 16))
            self._alive = self._hold(transport.watch_liveliness(keys.alive_all))
            self._acks = self._hold(transport.subscribe(keys.ack_all))
            self._hold(transport.declare_liveliness(keys.coordinator))
            self._wait_started(startup_timeout)
        except BaseException:
            self.close()
            raise

    def _hold(self, handle: _H) -> _H:
        """Keep a subscription/token of this backend, to close with it (not the transport)."""
        self._handles.append(handle)
        return handle

    # -- recovery --------------------------------------------------------------------------
    def replace_worker(self, i: int, slice_path: str, timeout: float = 60.0) -> None:
        """Start a replacement for lost worker ``i`` through the host (on the same endpoint:
        its neighbours reconnect), loading its checkpointed slice from ``slice_path``; wait
        for its token."""
        host = self.workers
        if host is None:
            raise FleetError(f"cs {self.name!r}: cannot replace worker {i}: its workers were "
                             f"started elsewhere")
        host.kill(i)
        key = self.keys.alive(i)
        gone = time.monotonic() + 5.0  # the old token's drop must not be taken for a new loss
        while key in self._alive.alive() and time.monotonic() < gone:
            self._alive.recv(timeout=POLL)
        host.start(i, slice_path)
        deadline = time.monotonic() + timeout
        while key not in self._alive.alive():
            if (code := host.exit_code(i)) is not None:
                raise FleetError(f"cs {self.name!r}: replacement worker {i} exited with code "
                                 f"{code}")
            if time.monotonic() > deadline:
                raise FleetError(f"cs {self.name!r}: replacement worker {i} not alive after "
                                 f"{timeout:g} s")
            self._alive.recv(timeout=POLL)

    def rollback(self, cycle: int, timeout: float = 30.0) -> None:
        """Every worker restores its slice of checkpoint ``cycle`` (a control message,
        repeated until all acknowledged: restoring twice is harmless), then a probe proves
        the reduction tree works again."""
        seq = self._next_seq()
        payload = encode(RollbackMsg(seq, cycle))
        want = set(range(self.topology.workers))
        deadline = time.monotonic() + timeout
        resend = 0.0
        while want:
            now = time.monotonic()
            if now > deadline:
                raise FleetError(f"cs {self.name!r}: workers {sorted(want)} did not "
                                 f"acknowledge the rollback in {timeout:g} s")
            if now >= resend:
                self.transport.publish(self.keys.control, payload)
                resend = now + 1.0
            s = self._acks.recv(timeout=POLL)
            if s is None:
                self._check_processes()
                continue
            try:
                ack = decode(s.payload, AckMsg)
            except DecodeError:
                self._own_bad += 1
                continue
            if ack.seq != seq:
                continue
            if ack.error:
                raise FleetError(f"cs {self.name!r}: rollback refused: {ack.error}")
            want.discard(ack.worker)
        self._wait_started(timeout)

    def checkpoint(self, cycle: int) -> list[Population]:
        """Every worker keeps a copy of its slice as checkpoint ``cycle`` and sends it here;
        the slices in partition order (the coordinator's own first, if it holds one).  Call
        at a cycle boundary, after ``cs.snapshot()``."""
        seq = self._next_seq()
        self._publish_down(encode(CheckpointMsg(seq, cycle, GATHER_CHUNK_ROWS)))
        got = self._collect(seq, 60.0)
        if got is None:
            self.close()
            raise FleetError(f"cs {self.name!r}: checkpoint {cycle} incomplete")
        own = [] if self.local is None else [self.local.pop.take(slice(None))]
        return own + [population_from_wire([m for (w, _), m in got.items() if w == i])
                      for i in range(self.topology.workers)]

    def _collect(self, seq: int, timeout: float) -> dict[tuple[int, int], PopulationMsg] | None:
        """Every worker's PopulationMsg chunks for down message ``seq``; None on timeout."""
        workers = self.topology.workers
        got: dict[tuple[int, int], PopulationMsg] = {}
        parts_of: dict[int, int] = {}
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            s = self._pop.recv(timeout=POLL)
            if s is None:
                self._check_processes()
                continue
            try:
                msg = decode(s.payload, PopulationMsg)
            except DecodeError:
                self._own_bad += 1
                continue
            if msg.seq != seq or not 0 <= msg.worker < workers:
                continue
            got[(msg.worker, msg.part)] = msg
            parts_of[msg.worker] = msg.parts
            if len(parts_of) == workers and len(got) == sum(parts_of.values()):
                return got
        return None

    def _wait_started(self, timeout: float) -> None:
        """All tokens alive (liveliness events, no sleeps), then a probe that every worker
        answers through the reduction tree proves the routes of every link."""
        deadline = time.monotonic() + timeout
        want = {self.keys.alive(i) for i in range(self.topology.workers)}
        while not want <= self._alive.alive():
            self._check_processes()
            if time.monotonic() > deadline:
                missing = sorted(want - self._alive.alive())
                raise FleetError(f"cs {self.name!r}: workers not alive after {timeout:g} s: "
                                 f"{missing}")
            self._alive.recv(timeout=POLL)
        wait = 0.3
        while True:
            seq = self._next_seq()
            payload = encode(ProbeMsg(seq))
            self.transport.publish(self.keys.down_roots, payload)
            got = [self._await(ProbeReplyMsg, seq, timeout=wait, any_seq_from=seq - 50, sub=sub)
                   for _, sub in self._ups]
            if all(g is not None for g in got):
                count = sum(g.workers for g in got if g is not None)
                if count != self.topology.workers:
                    raise FleetError(f"cs {self.name!r}: probe answered by {count} of "
                                     f"{self.topology.workers} workers")
                return
            if time.monotonic() > deadline:
                raise FleetError(f"cs {self.name!r}: the reduction tree does not answer after "
                                 f"{timeout:g} s")
            wait = min(2.0, wait * 1.5)

    # -- waiting for answers ---------------------------------------------------------------
    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def _check_processes(self) -> None:
        """Raise WorkerLost if a worker's token vanished or (with a host) it stopped running."""
        lost = None
        while (ev := self._alive.recv(timeout=0)) is not None:
            key, alive = ev
            if not alive and lost is None:
                lost = int(key.rsplit("/", 1)[1])
        host = self.workers
        if lost is None and host is not None:
            lost = host.exited()
        if lost is not None:
            code = None if host is None else host.exit_code(lost, wait=0.2)
            how = "" if code is None else f" (exit code {code})"
            if not self.recoverable:
                self.close()
            raise WorkerLost(f"worker {lost} of cs {self.name!r} is gone{how}", lost,
                             time.monotonic())

    def _await(self, want: type[A], seq: int, timeout: float | None = None,
               any_seq_from: int | None = None, sub: Subscription | None = None) -> A | None:
        """A root's answer to down message ``seq`` (on ``sub``; the first root's by default);
        None only when ``timeout`` is given and passed.  Stale answers are skipped, bad
        payloads counted, errors raised."""
        limit = self.reply_timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        lowest = seq if any_seq_from is None else any_seq_from
        sub = self._ups[0][1] if sub is None else sub
        while True:
            s = sub.recv(timeout=POLL)
            if s is None:
                self._check_processes()
                if time.monotonic() > deadline:
                    if timeout is not None:
                        return None
                    self.close()
                    raise FleetError(f"cs {self.name!r}: no answer from the workers in "
                                     f"{limit:g} s")
                continue
            try:
                msg: UpAnswer = decode_fleet(s.payload, UP_TYPES)
            except DecodeError:
                self._own_bad += 1
                continue
            if not lowest <= msg.seq <= seq:
                continue
            if isinstance(msg, ErrorMsg):
                self.close()
                raise FleetError(f"cs {self.name!r}: {msg.error}")
            if not isinstance(msg, want):
                self._own_bad += 1
                continue
            return msg

    def _answers(self, want: type[A], seq: int) -> list[A]:
        """Every root's answer to down message ``seq``; the workers' bad payload count."""
        got = []
        for _, sub in self._ups:
            msg = self._await(want, seq, sub=sub)
            assert msg is not None
            got.append(msg)
        counts = [getattr(m, "bad_payloads", None) for m in got]
        if None not in counts:  # probe replies carry no count
            self.bad_payloads = sum(c for c in counts if c is not None) + self._own_bad
        return got

    # -- Backend ---------------------------------------------------------------------------
    def cycle(self, down: CycleDown) -> CycleUp:
        """Down to the roots first, then this process's own slice (if any) while the workers
        compute, then every root's answer, merged."""
        started = time.perf_counter_ns()
        seq = self._next_seq()
        self._publish_down(encode_fleet(CycleMsg(seq, down)))
        parts: list[CycleUp] = []
        t = self.timing
        worst = 0
        if self.local is not None:
            parts.append(self.local.handle_cycle(down))
            worst = time.perf_counter_ns() - started
            self._count_compute(-1, worst)
        for msg in self._answers(UpMsg, seq):
            parts.append(msg.up)
            worst = max(worst, msg.compute_ns_max)
            for index, ns in msg.compute_ns_each:
                self._count_compute(index, ns)
        t.cycles += 1
        t.backend_ns += time.perf_counter_ns() - started
        t.compute_max_ns += worst
        return parts[0] if len(parts) == 1 else merge_ups(parts, self.params.message_list)

    def _count_compute(self, index: int, ns: int) -> None:
        """Worker ``index`` (-1: the coordinator's own slice) spent ``ns`` in handle_cycle."""
        t = self.timing
        t.compute_sum_ns += ns
        t.compute_each_ns[index] = t.compute_each_ns.get(index, 0) + ns

    def nominate(self, request: NominateRequest) -> Nominations:
        started = time.perf_counter_ns()
        seq = self._next_seq()
        self._publish_down(encode(NominateMsg(seq, request)))
        parts = [] if self.local is None else [self.local.handle_nominate(request)]
        parts += [m.nominations for m in self._answers(NominationsMsg, seq)]
        self.timing.nominate_rounds += 1
        self.timing.nominate_ns += time.perf_counter_ns() - started
        if len(parts) == 1:
            return parts[0]
        return merge_nominations(parts, request.parents, request.weak)

    def population(self) -> Population:
        """Every worker sends its slice straight here; asked again if a chunk went missing
        (the gather changes nothing, so repeating it is harmless)."""
        for _attempt in range(3):
            seq = self._next_seq()
            self._publish_down(encode(GatherMsg(seq, GATHER_CHUNK_ROWS)))
            got = self._collect(seq, 30.0)
            if got is not None:
                remote = population_from_wire(list(got.values()))
                if self.local is not None:
                    remote = Population.concat([self.local.pop, remote])
                return remote.sorted_by_gid()
        self.close()
        raise FleetError(f"cs {self.name!r}: population gather incomplete")

    def _publish_down(self, payload: bytes) -> None:
        if self._closed:
            raise FleetError(f"cs {self.name!r}: the worker fleet is closed")
        try:
            self.transport.publish(self.keys.down_roots, payload)
        except TransportError as err:
            self.close()
            raise FleetError(f"cs {self.name!r}: cannot reach the workers: {err}") from err

    def close(self) -> None:
        """Tell the workers to stop (a StopMsg), drop this backend's subscriptions and token,
        then close what it was handed (``owns``: reaping the workers, closing the session);
        idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if hasattr(self, "keys"):
                with contextlib.suppress(TransportError):
                    self.transport.publish(self.keys.control, encode(StopMsg("close")))
            for handle in reversed(self._handles):
                with contextlib.suppress(TransportError):
                    handle.close()
        finally:
            if self._owns is not None:
                self._owns.close()

    def workers_alive(self) -> list[bool]:
        """Per worker index, whether it runs (from the host; else from its token)."""
        if self.workers is not None:
            return self.workers.alive()
        tokens = self._alive.alive()
        return [self.keys.alive(i) in tokens for i in range(self.topology.workers)]

    def load(self) -> BackendLoad:
        """Cycle timing and each worker's compute time so far; a worker is alive while it
        runs (`workers_alive`)."""
        t = self.timing
        alive = self.workers_alive()
        return BackendLoad(t.cycles, t.backend_ns, tuple(
            WorkerLoad(i, up, t.compute_each_ns.get(i, 0)) for i, up in enumerate(alive)))
