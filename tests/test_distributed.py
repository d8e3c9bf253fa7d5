"""The distributed engine over real Zenoh on loopback: exact, robust to bad payloads, and clean
when a worker dies.  Every test stops every process it started, pass or fail.  The broad
exactness sweep (any seed, 1-7 workers, tree and torus) runs on the in-memory fleet in
tests/test_fleet_memory.py; here a few real-process cases prove the Zenoh composition."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager

import msgpack
import numpy as np
import pytest

from alecsys_net.fleet.backend import DistributedBackend, WorkerLost
from alecsys_net.fleet.wire import (
    WIRE_VERSION,
    CycleMsg,
    NominationsMsg,
    UpMsg,
    population_from_wire,
    population_to_wire,
)
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.exchange import (
    NO_CHILDREN,
    Candidate,
    Children,
    ChildSpec,
    Credit,
    CycleDown,
    CycleUp,
    SliceStats,
)
from alecsys_net.ics.genetic import nominate
from alecsys_net.ics.inprocess import in_process_cs, partition_gids
from alecsys_net.ics.multiplexer import MuxTrainer, mux_params, stimulus
from alecsys_net.ics.notation import Rule
from alecsys_net.ics.population import random_population
from alecsys_net.net.codec import encode
from alecsys_net.net.transport import Transport
from alecsys_net.testing import ProcessGroup, poll_until
from alecsys_net.workers.local import WorkerProcesses, zenoh_fleet

# A small, busy configuration (tests/test_engine_exactness.py): GA and mutespec fire often.
FAST = dict(population=60, steady_window=4, ga_share=0.2, p_mutation=0.05)
TRAINER = MuxTrainer(2, 10.0, 5.0)


def run_actions(cs: ClassifierSystem, seed: int, cycles: int) -> list[int | None]:
    """run_mux, keeping each cycle's applied action (the trajectory)."""
    actions = []
    start = cs.state.cycle
    for i in range(cycles):
        message = stimulus(seed, start + i, 2)
        decision = cs.decide((message,))
        cs.reinforce(TRAINER.reinforcement(message, decision.action)[0])
        actions.append(decision.action)
    return actions


def processes(backend: DistributedBackend) -> WorkerProcesses:
    host = backend.workers
    assert isinstance(host, WorkerProcesses)
    return host


@contextmanager
def fleet(seed: int, workers: int, topology: str) -> Iterator[ClassifierSystem]:
    """A distributed CS that is closed (and whose processes are checked dead) afterwards."""
    params = mux_params(2, **FAST)
    backend = zenoh_fleet(params, seed, name="mux", workers=workers, topology=topology)
    try:
        yield ClassifierSystem(params, seed, backend)
    finally:
        backend.close()
        assert not any(processes(backend).alive()), "worker processes left"


# -- wire conversions (no network) -----------------------------------------------------------


def test_wire_messages_round_trip_bit_exactly() -> None:
    from alecsys_net.net.codec import decode

    rule = Rule(0b101, 0b001, (1 << 64) - 1, 0, 7)
    down = CycleDown(9, (3, 2**40), Credit(8, [1, 5], [0.1 + 0.2, -1e-300], [True, False]),
                     Children.of([ChildSpec(4, 61, rule, rule, 3, True, False, 1 / 3, -1, 0)]))
    back = decode(encode(CycleMsg(1, down)), CycleMsg).down
    assert back[:3] == down[:3] and back.children.specs() == down.children.specs()
    assert [c.dtype for c in back.children] == [c.dtype for c in down.children]
    up = CycleUp(9, [Candidate(np.nextafter(1.0, 2.0), 3, 0.7, 5, 1)], SliceStats(2**50, 3, 4))
    got = decode(encode(UpMsg(1, up, 5, [(0, 5), (1, 1)], 7)), UpMsg)
    assert got.up == up and type(got.up.candidates[0]) is Candidate
    assert type(got.up.stats) is SliceStats
    params = mux_params(2, **FAST)
    pop = random_population(params, 3, partition_gids(60, 2)[1])
    pop.strength[:] = np.random.default_rng(0).normal(10, 3, len(pop))
    pop.var_n[:3], pop.var_m2[:3] = 3, [1.5, 2.5, 0.25]
    nom = nominate(pop, 3, 11, 6, 8)
    nom_back = decode(encode(NominationsMsg(1, nom, 0)), NominationsMsg).nominations
    for a, b in zip(nom, nom_back, strict=True):
        if isinstance(a, np.ndarray):
            assert isinstance(b, np.ndarray)
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
        else:
            assert a == b
    chunks = population_to_wire(1, 0, pop, chunk_rows=7)
    assert len(chunks) == 5
    again = population_from_wire([decode(encode(c)) for c in reversed(chunks)])
    assert again.sha256() == pop.sha256() and again.var_m2.tobytes() == pop.var_m2.tobytes()


# -- exactness -------------------------------------------------------------------------------


@pytest.mark.zenoh
@pytest.mark.parametrize("workers, topology", [(3, "tree:2"), (4, "torus:2x2")])
def test_distributed_equals_in_process(workers: int, topology: str) -> None:
    seed, cycles = 7, 500
    reference = in_process_cs(mux_params(2, **FAST), seed, workers)
    want_actions = run_actions(reference, seed, cycles)
    with fleet(seed, workers, topology) as cs:
        assert run_actions(cs, seed, cycles) == want_actions
        assert cs.population().sha256() == reference.population().sha256()
        assert cs.state.ga_rounds == reference.state.ga_rounds > 0
        assert cs.energy == reference.energy
        backend = cs.backend
        assert isinstance(backend, DistributedBackend)
        assert backend.bad_payloads == 0
        assert backend.timing.cycles >= cycles


@pytest.mark.zenoh
def test_mux_cli_with_workers_prints_the_in_process_sha(process_group: ProcessGroup) -> None:
    args = ["alecsys_net.cli", "mux", "--cycles", "300", "--population", "60", "--seed", "3",
            "--json"]
    outs = []
    for extra in (["--workers", "2", "--topology", "tree:1"], ["--partitions", "2"]):
        proc = process_group.spawn(*args, *extra)
        line = process_group.wait_for_line(proc, r"^\{", timeout=40)
        assert proc.wait(timeout=20) == 0
        outs.append(json.loads(line))
    assert outs[0]["population_sha256"] == outs[1]["population_sha256"]
    assert outs[0]["correct_last_1000"] == outs[1]["correct_last_1000"]
    assert outs[0]["cycles"] == 300


# -- bad payloads ----------------------------------------------------------------------------


def _wrong_version() -> bytes:
    env = msgpack.unpackb(encode(CycleMsg(1, CycleDown(0, (1,), None, NO_CHILDREN))))
    env["v"] = 99
    return bytes(msgpack.packb(env))


def _wrong_types(tag: str) -> bytes:
    return bytes(msgpack.packb({"v": WIRE_VERSION, "t": tag, "d": {"seq": "one", "cycle": [1]}}))


@pytest.mark.zenoh
def test_bad_payloads_are_counted_and_the_run_stays_exact() -> None:
    from alecsys_net.net.session import fleet_zenoh_config
    from alecsys_net.net.zenoh import ZenohTransport

    seed = 5
    reference = in_process_cs(mux_params(2, **FAST), seed, 4)
    want = run_actions(reference, seed, 400)
    with fleet(seed, 4, "tree:2") as cs:  # children: 0 -> 1, 2; 1 -> 3
        backend = cs.backend
        assert isinstance(backend, DistributedBackend)
        got = run_actions(cs, seed, 150)
        keys = backend.keys
        injector: Transport
        endpoints = tuple(processes(backend).endpoints)
        with ZenohTransport(fleet_zenoh_config((), endpoints, False)) as injector:
            # Each worker's token arrives over the same link after its subscriptions: once all
            # are seen, the injector has routes to every worker's keys.
            injector.wait_alive(keys.alive_all, count=4, timeout=10)
            rng = np.random.default_rng(1)
            injector.publish(keys.down(1), rng.bytes(40))    # counted by 1 and 3 (forwarded)
            injector.publish(keys.down(2), _wrong_version())  # counted by 2
            injector.publish(keys.up(1), _wrong_types("alecsys.cf.up"))  # by 0
            injector.publish(keys.up(3), _wrong_types("alecsys.cf.nominations"))  # by 1
            injector.publish(keys.control, rng.bytes(9))      # by all 4, when idle
            expected = 2 + 1 + 1 + 1 + 4
            done = 150

            def counted() -> bool:
                """The workers read the control key when idle (between polls) and report
                their counts only with a cycle's answer: run a few cycles, then look."""
                nonlocal got, done
                got += run_actions(cs, seed, 25)
                done += 25
                return backend.bad_payloads >= expected

            poll_until(counted, 10, interval=0.25)
        got += run_actions(cs, seed, 400 - done)
        assert backend.bad_payloads == expected
        assert got == want
        assert cs.population().sha256() == reference.population().sha256()


# -- a lost worker ---------------------------------------------------------------------------


@pytest.mark.zenoh
def test_killed_worker_raises_a_clear_error_and_leaves_no_orphans() -> None:
    seed = 2
    with fleet(seed, 3, "tree:2") as cs:
        backend = cs.backend
        assert isinstance(backend, DistributedBackend)
        run_actions(cs, seed, 100)
        host = processes(backend)
        os.kill(host.pids[2], signal.SIGKILL)
        started = time.monotonic()
        with pytest.raises(WorkerLost, match="worker 2 of cs 'mux' is gone"):
            run_actions(cs, seed, 10_000)
        assert time.monotonic() - started < 5
        assert not any(host.alive())
        # the first clean stop was a StopMsg, not a kill: the survivors exited with 0
        assert [host.exit_code(i) for i in (0, 1)] == [0, 0]
