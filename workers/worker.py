"""One CF worker (the paper's CFprocess.i): a thin loop around one CFSlice.

Per down message: receive it from the parent in the reduction tree (the coordinator for the
root), forward the same bytes to the children (no re-encoding), handle it with the slice, wait
for the children's answers, merge them with exchange.merge_ups / genetic.merge_nominations and
send the merged answer up.  The loop does no per-cycle logging and decodes/encodes each message
once.

Robustness: every payload is validated; a bad one is counted, logged to stderr (rate-limited)
and dropped, never fatal.  The worker exits cleanly (sessions closed) on SIGTERM/SIGINT, on a
StopMsg from the coordinator, or when the coordinator's liveliness token vanishes, so that a
dead coordinator leaves no orphans.

Recovery (alecsys_net/fleet/recovery.py): a CheckpointMsg makes the worker keep a copy of its slice
in memory and send it to the coordinator; a RollbackMsg on the control key restores that copy
(abandoning any half-done down message) and raises the floor below which down messages are
stale.  A replacement worker starts from a slice file (``initial_slice``), which is then also
its checkpoint.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from dataclasses import dataclass
from typing import NoReturn, TextIO

from alecsys_net.fleet.layout import decode_fleet, encode_fleet
from alecsys_net.fleet.topology import Topology
from alecsys_net.fleet.wire import (
    CONTROL_TYPES,
    DOWN_TYPES,
    UP_TYPES,
    AckMsg,
    CheckpointMsg,
    ControlMsg,
    CycleMsg,
    DownMsg,
    ErrorMsg,
    GatherMsg,
    NominateMsg,
    NominationsMsg,
    ProbeMsg,
    ProbeReplyMsg,
    RollbackMsg,
    UpAnswer,
    UpMsg,
    population_to_wire,
)
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.exchange import CycleUp, Nominations, merge_ups
from alecsys_net.ics.genetic import merge_nominations
from alecsys_net.ics.inprocess import partition_gids
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population, random_population
from alecsys_net.net.codec import DecodeError, decode, encode
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.transport import Sample, Subscription, Transport, TransportClosed

POLL = 0.1
"""Seconds between checks of the stop flag, the control key and the coordinator's token while
idle; never spent while messages flow."""
PROBE_WAIT = 0.2
"""How long a worker waits for its children's probe replies before giving up on that probe
(the coordinator probes again)."""
_LOG_FIRST = 20
_LOG_EVERY = 1000


class _Stop(Exception):
    """Internal: leave the loop (stop flag, StopMsg or the coordinator is gone)."""


class _Abandon(Exception):
    """Internal: this down message cannot be answered (a child reported an error, or a probe
    timed out); go back to waiting for the next one."""


@dataclass(frozen=True, slots=True)
class WorkerConfig:
    run: str
    cs: str
    index: int
    topology: Topology
    params: ICSParams
    seed: int
    startup_timeout: float = 60.0
    initial_slice: Population | None = None
    """Start from this slice (a replacement after a lost worker) instead of the random one."""
    first_partition: int = 0
    """Partition of worker 0: 1 when the coordinator holds partition 0 itself."""
    direct_step: bool = False
    """A leaf worker handles each down message in the transport's callback (`on_sample`:
    Zenoh's network thread) instead of handing it to its main thread; the main thread only
    runs the idle checks.  One thread switch less per message."""

    @property
    def partition(self) -> int:
        """Which partition of the population this worker holds."""
        return self.first_partition + self.index

    @property
    def partitions(self) -> int:
        """Partitions of the population in all (the workers' and the coordinator's)."""
        return self.first_partition + self.topology.workers


class Worker:
    """The loop of one worker over an open transport (Zenoh in production, memory in tests)."""

    def __init__(self, config: WorkerConfig, transport: Transport,
                 stop: threading.Event | None = None, log: TextIO | None = None) -> None:
        self.cfg = config
        self.t = transport
        self.keys = FleetKeys(config.run, config.cs)
        self.stop = stop or threading.Event()
        self.log = log or sys.stderr
        self.index = config.index
        self.children = config.topology.children[config.index]
        self._down_key = (self.keys.down_roots if config.topology.parent[config.index] < 0
                          else self.keys.down(config.index))
        """Where this worker's down messages arrive: from the coordinator (a root) or from
        its parent."""
        if config.initial_slice is None:
            gids = partition_gids(config.params.population,
                                  config.partitions)[config.partition]
            pop = random_population(config.params, config.seed, gids)
            self._ckpt: tuple[int | None, Population] | None = None
        else:
            pop = config.initial_slice
            self._ckpt = (None, _copy(pop))
        self.slice = CFSlice(config.params, config.seed, pop)
        self._floor = 0
        self._rolled = -1
        """Seq of the last rollback applied."""
        """Down messages with a seq up to this are stale (sent before the last rollback)."""
        self.bad_payloads = 0
        self.stale = 0
        self._seen_coordinator = False

    # -- plumbing --------------------------------------------------------------------------
    def _bad(self, where: str, err: Exception) -> None:
        self.bad_payloads += 1
        n = self.bad_payloads
        if n <= _LOG_FIRST or n % _LOG_EVERY == 0:
            print(f"worker {self.index} of cs {self.cfg.cs!r}: dropped bad payload #{n} on "
                  f"{where}: {err}", file=self.log, flush=True)

    def _say(self, text: str) -> None:
        print(f"worker {self.index} of cs {self.cfg.cs!r}: {text}", file=self.log, flush=True)

    def _idle_checks(self) -> None:
        """Called when nothing arrived for POLL seconds: should we stop?"""
        if self.stop.is_set():
            raise _Stop("signal")
        while (s := self._ctl.try_recv()) is not None:
            try:
                msg: ControlMsg = decode(s.payload, CONTROL_TYPES)
            except DecodeError as err:
                self._bad(s.key, err)
                continue
            if isinstance(msg, RollbackMsg):
                if self._rollback(msg):
                    raise _Abandon(f"rolled back to cycle {msg.cycle}")
                continue
            raise _Stop(f"stop from the coordinator: {msg.reason}")
        while (ev := self._coord.recv(timeout=0)) is not None:
            if ev[1]:
                self._seen_coordinator = True
            elif self._seen_coordinator:
                raise _Stop("the coordinator is gone")
        if self._seen_coordinator and not self._coord.alive():
            raise _Stop("the coordinator is gone")

    def _recv(self, sub: Subscription, deadline: float | None = None) -> bytes:
        """Next payload on ``sub``, running the idle checks while waiting."""
        while True:
            s = sub.recv(timeout=POLL)
            if s is not None:
                return s.payload
            self._idle_checks()
            if deadline is not None and time.monotonic() > deadline:
                raise _Abandon("timed out")

    def _child_answer(self, child: int, sub: Subscription, seq: int, want: type,
                      deadline: float | None = None) -> object:
        """The answer of ``child``'s subtree to down message ``seq``: stale answers are skipped,
        bad payloads counted, a child's error forwarded up."""
        key = self.keys.up(child)
        while True:
            payload = self._recv(sub, deadline)
            try:
                msg: UpAnswer = decode_fleet(payload, UP_TYPES)
            except DecodeError as err:
                self._bad(key, err)
                continue
            if msg.seq != seq:
                self.stale += 1
                continue
            if isinstance(msg, ErrorMsg):
                self.t.publish(self._up_key, payload)
                raise _Abandon(msg.error)
            if not isinstance(msg, want):
                self._bad(key, DecodeError(f"expected {want.__name__} for seq {seq}, got "
                                           f"{type(msg).__name__}"))
                continue
            return msg

    # -- the loop --------------------------------------------------------------------------
    def run(self) -> int:
        """Serve until stopped; returns the process exit code (0: clean stop)."""
        t, keys = self.t, self.keys
        self._up_key = keys.up(self.index)
        down = t.subscribe(self._down_key)
        self._child_subs = [(c, t.subscribe(keys.up(c))) for c in self.children]
        self._ctl = t.subscribe(keys.control)
        self._coord = t.watch_liveliness(keys.coordinator)
        t.declare_liveliness(keys.alive(self.index))
        if not self._wait_coordinator():
            return 3
        if self.cfg.direct_step and not self.children:
            down.close()
            return self._run_direct()
        child_down_keys = [keys.down(c) for c in self.children]
        try:
            while True:
                try:
                    payload = self._recv(down)
                except _Abandon:
                    continue
                for key in child_down_keys:  # forward first: the subtree starts at once
                    t.publish(key, payload)
                try:
                    msg: DownMsg = decode_fleet(payload, DOWN_TYPES)
                except DecodeError as err:  # the children drop it too, and count it
                    self._bad(self._down_key, err)
                    continue
                if msg.seq <= self._floor:
                    self.stale += 1
                    continue
                self._floor = msg.seq  # seqs only grow: a repeat is a duplicate or a replay
                try:
                    self._handle(msg)
                except _Abandon:
                    continue
        except (_Stop, TransportClosed) as why:
            self._stopping(why)
            return 0

    def _run_direct(self) -> int:
        """The leaf loop of ``direct_step``: the callback steps, this thread only watches
        (the lock keeps a rollback and a step apart).  The callback is closed before return,
        so no callback outlives the loop."""
        lock = threading.Lock()
        failed: list[BaseException] = []

        def step(s: Sample) -> None:
            with lock:
                if failed:
                    return
                try:
                    self._step(s.payload)
                except TransportClosed as err:
                    failed.append(_Stop(str(err)))
                except Exception as err:  # a bug: end the worker, which the coordinator sees
                    failed.append(err)

        handle = self.t.on_sample(self._down_key, step)
        try:
            while True:
                self.stop.wait(POLL)
                with lock:
                    if failed:
                        if isinstance(failed[0], _Stop):
                            raise failed[0]
                        self._say(f"failed: {type(failed[0]).__name__}: {failed[0]}")
                        return 1
                    with contextlib.suppress(_Abandon):
                        self._idle_checks()
        except (_Stop, TransportClosed) as why:
            self._stopping(why)
            return 0
        finally:
            handle.close()

    def _step(self, payload: bytes) -> None:
        """One down message of a leaf: decode, drop stale ones, handle."""
        try:
            msg: DownMsg = decode_fleet(payload, DOWN_TYPES)
        except DecodeError as err:
            self._bad(self._down_key, err)
            return
        if msg.seq <= self._floor:
            self.stale += 1
            return
        self._floor = msg.seq
        with contextlib.suppress(_Abandon):
            self._handle(msg)

    def _stopping(self, why: BaseException) -> None:
        quiet = self.stop.is_set() or str(why).startswith("stop from the coordinator")
        if self.bad_payloads or not quiet:
            self._say(f"stopping ({type(why).__name__}: {why}); dropped "
                      f"{self.bad_payloads} bad payloads")

    def _wait_coordinator(self) -> bool:
        deadline = time.monotonic() + self.cfg.startup_timeout
        while not self._coord.alive():
            if self.stop.is_set():
                return False
            if time.monotonic() > deadline:
                self._say(f"no coordinator after {self.cfg.startup_timeout:g} s; exiting")
                return False
            self._coord.recv(timeout=POLL)
        self._seen_coordinator = True
        return True

    def _handle(self, msg: DownMsg) -> None:
        if isinstance(msg, CycleMsg):
            self._cycle(msg)
        elif isinstance(msg, NominateMsg):
            self._nominate(msg)
        elif isinstance(msg, GatherMsg):
            self._gather(msg)
        elif isinstance(msg, CheckpointMsg):
            self._checkpoint(msg)
        else:
            self._probe(msg)

    def _fail(self, seq: int, err: Exception) -> NoReturn:
        text = f"worker {self.index}: {type(err).__name__}: {err}"
        self._say(f"cannot handle seq {seq}: {text}")
        self.t.publish(self._up_key, encode(ErrorMsg(seq, self.index, text)))
        raise _Abandon(text)

    def _cycle(self, msg: CycleMsg) -> None:
        try:
            started = time.perf_counter_ns()
            up = self.slice.handle_cycle(msg.down)
            spent = time.perf_counter_ns() - started
        except Exception as err:
            self._fail(msg.seq, err)
        worst, each, bad = spent, [(self.index, spent)], self.bad_payloads
        if self._child_subs:
            parts: list[CycleUp] = [up]
            for child, sub in self._child_subs:
                answer = self._child_answer(child, sub, msg.seq, UpMsg)
                assert isinstance(answer, UpMsg)
                parts.append(answer.up)
                worst = max(worst, answer.compute_ns_max)
                each += answer.compute_ns_each
                bad += answer.bad_payloads
            up = merge_ups(parts, self.cfg.params.message_list)
        self.t.publish(self._up_key, encode_fleet(UpMsg(msg.seq, up, worst, each, bad)))

    def _nominate(self, msg: NominateMsg) -> None:
        try:
            request = msg.request
            mine = self.slice.handle_nominate(request)
        except Exception as err:
            self._fail(msg.seq, err)
        bad = self.bad_payloads
        if self._child_subs:
            parts: list[Nominations] = [mine]
            for child, sub in self._child_subs:
                answer = self._child_answer(child, sub, msg.seq, NominationsMsg)
                assert isinstance(answer, NominationsMsg)
                parts.append(answer.nominations)
                bad += answer.bad_payloads
            mine = merge_nominations(parts, request.parents, request.weak)
        self.t.publish(self._up_key, encode_fleet(NominationsMsg(msg.seq, mine, bad)))

    def _gather(self, msg: GatherMsg) -> None:
        """Send this slice straight to the coordinator (children do the same on their own)."""
        key = self.keys.population(self.index)
        chunk = max(1, msg.chunk_rows)
        for part in population_to_wire(msg.seq, self.index, self.slice.pop, chunk):
            self.t.publish(key, encode(part))

    def _checkpoint(self, msg: CheckpointMsg) -> None:
        """Keep a copy of the slice (a rollback restores it) and send it to the coordinator,
        which writes it where a replacement on another host can load it."""
        self._ckpt = (msg.cycle, _copy(self.slice.pop))
        self._gather(GatherMsg(msg.seq, msg.chunk_rows))

    def _rollback(self, msg: RollbackMsg) -> bool:
        """Restore the checkpointed slice; acknowledged straight to the coordinator (an
        error names what is missing, and the coordinator gives up the run).  A repeat of
        the rollback already applied is only acknowledged again, and an older one ignored:
        neither may undo the cycles run since.  True when the slice was restored."""
        if msg.seq < self._floor or msg.seq == self._rolled:
            if msg.seq == self._rolled == self._floor:
                self._ack(msg, "")
            return False
        self._floor = self._rolled = msg.seq
        error = ""
        if self._ckpt is None:
            error = f"worker {self.index}: no checkpoint to roll back to"
        elif self._ckpt[0] is not None and self._ckpt[0] != msg.cycle:
            error = (f"worker {self.index}: checkpoint is of cycle {self._ckpt[0]}, "
                     f"rollback asks for cycle {msg.cycle}")
        else:
            self.slice = CFSlice(self.cfg.params, self.cfg.seed, _copy(self._ckpt[1]))
        if error:
            self._say(error)
        self._ack(msg, error)
        return True

    def _ack(self, msg: RollbackMsg, error: str) -> None:
        self.t.publish(self.keys.ack(self.index),
                       encode(AckMsg(msg.seq, self.index, msg.cycle, len(self.slice.pop), error)))

    def _probe(self, msg: ProbeMsg) -> None:
        deadline = time.monotonic() + PROBE_WAIT
        count = 1
        for child, sub in self._child_subs:
            answer = self._child_answer(child, sub, msg.seq, ProbeReplyMsg, deadline)
            assert isinstance(answer, ProbeReplyMsg)
            count += answer.workers
        self.t.publish(self._up_key, encode(ProbeReplyMsg(msg.seq, count)))


def _copy(pop: Population) -> Population:
    """A deep copy: the live slice mutates its arrays in place."""
    return pop.take(slice(None))
