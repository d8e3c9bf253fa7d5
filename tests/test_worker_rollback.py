"""The worker's side of recovery, over the in-memory transport: a checkpoint is kept, a rollback
restores it, and neither a replayed down message nor a repeated rollback can undo or redo work."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from alecsys_net.fleet.layout import decode_fleet
from alecsys_net.fleet.topology import Topology
from alecsys_net.fleet.wire import (
    AckMsg,
    CheckpointMsg,
    CycleMsg,
    GatherMsg,
    PopulationMsg,
    RollbackMsg,
    StopMsg,
    UpMsg,
    population_from_wire,
)
from alecsys_net.ics.exchange import NO_CHILDREN, Credit, CycleDown
from alecsys_net.ics.multiplexer import mux_params
from alecsys_net.ics.population import Population
from alecsys_net.net.codec import decode, encode
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.memory import MemoryHub
from alecsys_net.net.transport import Transport
from alecsys_net.workers.worker import Worker, WorkerConfig

PARAMS = mux_params(2, population=20)
KEYS = FleetKeys("rb", "cs")


class Coordinator:
    """Just enough of a coordinator to drive one worker by hand."""

    def __init__(self, t: Transport) -> None:
        self.t = t
        self.up = t.subscribe(KEYS.up(0))
        self.pop = t.subscribe(KEYS.population_all)
        self.acks = t.subscribe(KEYS.ack_all)
        t.declare_liveliness(KEYS.coordinator)

    def cycle(self, seq: int, delta: float) -> None:
        """A cycle whose credit changes rule 0's strength (so every cycle shows)."""
        down = CycleDown(seq, (0,), Credit(seq, [0], [delta], [False]), NO_CHILDREN)
        self.t.publish(KEYS.down_roots, encode(CycleMsg(seq, down)))
        s = self.up.recv(timeout=5)
        assert s is not None and decode_fleet(s.payload, (UpMsg,)).seq == seq

    def slice(self, seq: int, msg: object | None = None) -> Population:
        self.t.publish(KEYS.down_roots, encode(msg or GatherMsg(seq, 1000)))
        s = self.pop.recv(timeout=5)
        assert s is not None
        m = decode(s.payload, PopulationMsg)
        assert m.seq == seq
        return population_from_wire([m])

    def rollback(self, seq: int, cycle: int) -> AckMsg | None:
        self.t.publish(KEYS.control, encode(RollbackMsg(seq, cycle)))
        s = self.acks.recv(timeout=1.0)
        return None if s is None else decode(s.payload, AckMsg)


@contextmanager
def one_worker() -> Iterator[Coordinator]:
    hub = MemoryHub(block_timeout=5.0)
    with hub.transport() as wt, hub.transport() as ct:
        coord = Coordinator(ct)
        cfg = WorkerConfig("rb", "cs", 0, Topology.parse("tree:2", 1), PARAMS, 1, 5.0)
        stop = threading.Event()
        thread = threading.Thread(target=Worker(cfg, wt, stop).run, daemon=True)
        thread.start()
        try:
            yield coord
        finally:
            ct.publish(KEYS.control, encode(StopMsg("test over")))
            stop.set()
            thread.join(timeout=5)
            assert not thread.is_alive()


def test_rollback_restores_the_checkpoint_and_nothing_replays() -> None:
    with one_worker() as c:
        refused = c.rollback(1, 0)
        assert refused is not None and "no checkpoint to roll back to" in refused.error
        checkpointed = c.slice(2, CheckpointMsg(2, 10, 1000)).sha256()
        c.cycle(3, 1.5)
        assert c.slice(4).sha256() != checkpointed
        ack = c.rollback(5, 10)
        assert ack is not None and ack.error == "" and ack.worker == 0
        assert c.slice(6).sha256() == checkpointed
        # a down message sent before the rollback, arriving late, is stale: dropped
        c.t.publish(KEYS.down_roots, encode(CycleMsg(3, CycleDown(
            3, (0,), Credit(3, [0], [1.5], [False]), NO_CHILDREN))))
        assert c.slice(7).sha256() == checkpointed
        c.cycle(8, 2.5)
        after = c.slice(9).sha256()
        assert c.rollback(5, 10) is None  # a repeat of an old rollback: ignored, not undone
        assert c.slice(10).sha256() == after


def test_rollback_to_another_cycle_is_refused_with_a_reason() -> None:
    with one_worker() as c:
        c.slice(1, CheckpointMsg(1, 10, 1000))
        ack = c.rollback(2, 20)
        assert ack is not None
        assert "checkpoint is of cycle 10, rollback asks for cycle 20" in ack.error
