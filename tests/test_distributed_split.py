"""Issue 17: the coordinator holding a slice, the star topology and fleet CPU accounting.

Exactness: any split of N partitions (coordinator + N-1 workers, or N workers; tree, torus or
star) gives the in-process run with N partitions, bit for bit, on the in-memory transport
(worker threads) and over Zenoh (worker processes).
"""

from __future__ import annotations

import json
import os
import sys

import pytest

from alecsys_net.errors import ConfigError
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.inprocess import in_process_cs
from alecsys_net.ics.multiplexer import MuxTrainer, mux_params, stimulus
from alecsys_net.net.procs import cpu_seconds
from alecsys_net.net.transport import Receive
from alecsys_net.testing import ProcessGroup
from alecsys_net.workers.local import (
    AUTO_TOPOLOGY,
    memory_engine,
    memory_fleet,
    recommended_topology,
    resolve_topology,
    small_fleet,
    zenoh_engine,
    zenoh_fleet,
)

FAST = dict(population=60, steady_window=4, ga_share=0.2, p_mutation=0.05)
TRAINER = MuxTrainer(2, 10.0, 5.0)


def run_actions(cs: ClassifierSystem, seed: int, cycles: int) -> list[int | None]:
    """The trajectory: each cycle's applied action."""
    actions = []
    for i in range(cycles):
        message = stimulus(seed, i, 2)
        decision = cs.decide((message,))
        cs.reinforce(TRAINER.reinforcement(message, decision.action)[0])
        actions.append(decision.action)
    return actions


def check_equal(backend: DistributedBackend, partitions: int, seed: int = 7,
                cycles: int = 400) -> None:
    """The fleet's run equals the in-process run with ``partitions`` partitions."""
    reference = in_process_cs(mux_params(2, **FAST), seed, partitions)
    want = run_actions(reference, seed, cycles)
    cs = ClassifierSystem(mux_params(2, **FAST), seed, backend)
    try:
        assert run_actions(cs, seed, cycles) == want
        assert cs.population().sha256() == reference.population().sha256()
        assert cs.state.ga_rounds == reference.state.ga_rounds > 0
        assert cs.energy == reference.energy
        assert backend.bad_payloads == 0
    finally:
        backend.close()


def test_star_has_every_worker_as_a_root() -> None:
    t = Topology.parse("star", 4)
    assert t.roots() == (0, 1, 2, 3) and t.links() == [] and t.depth() == 0
    assert t.children == ((), (), (), ())
    assert Topology.parse("tree:2", 4).roots() == (0,)
    with pytest.raises(ConfigError, match="tree:F, torus:RxC or star"):
        Topology.parse("ring", 3)


@pytest.mark.parametrize("partitions, topology, own, direct", [
    (2, "tree:2", True, False), (3, "tree:2", True, True), (4, "tree:1", True, False),
    (3, "star", True, True), (4, "star", False, True), (3, "tree:3", False, False),
])
def test_memory_fleet_split_equals_in_process(partitions: int, topology: str, own: bool,
                                              direct: bool) -> None:
    backend = memory_fleet(mux_params(2, **FAST), 7, name="mux", workers=partitions,
                           topology=topology, coordinator_slice=own, direct_step=direct)
    assert backend.topology.workers == partitions - int(own)
    assert (backend.local is not None) == own
    check_equal(backend, partitions)


@pytest.mark.zenoh
@pytest.mark.parametrize("partitions, topology, own, receive", [
    (3, "star", True, "blocking"), (3, "tree:2", True, "callback"), (3, "star", False, "pump"),
    (3, "tree:2", False, "blocking"),
])
def test_zenoh_fleet_split_equals_in_process(partitions: int, topology: str, own: bool,
                                             receive: Receive) -> None:
    backend = zenoh_fleet(mux_params(2, **FAST), 7, name="mux", workers=partitions,
                          topology=topology, coordinator_slice=own, receive=receive)
    procs = backend.workers
    assert procs is not None and len(procs.alive()) == partitions - int(own)
    check_equal(backend, partitions)
    assert not any(procs.alive()), "worker processes left"


def test_bad_splits_are_named() -> None:
    with pytest.raises(ConfigError, match="at least 2 partitions"):
        memory_fleet(mux_params(2, **FAST), 1, workers=1, coordinator_slice=True)
    with pytest.raises(ConfigError, match="cannot recover"):
        memory_fleet(mux_params(2, **FAST), 1, workers=3, coordinator_slice=True,
                     recoverable=True)


def test_small_fleets_default_to_the_coordinator_slice() -> None:
    assert [small_fleet(n, "tree:2") for n in (1, 2, 4, 5)] == [False, True, True, False]
    assert not small_fleet(4, "torus:2x2")
    assert zenoh_engine(3, "star").start is not zenoh_engine(3, "star", False).start


def test_auto_topology_follows_the_documented_rule() -> None:
    """A star while N partitions fit C cores with one to spare, else tree:2; a named
    topology is kept; the engines resolve ``auto`` (and the run is the same either way:
    every topology gives the same population, tested in test_distributed_exact.py)."""
    assert [recommended_topology(n, cores=2) for n in (1, 2, 3, 4, 9)] == \
        ["star", "star", "star", "tree:2", "tree:2"]
    assert recommended_topology(9, cores=8) == "star"
    assert resolve_topology("AUTO ", 3) == recommended_topology(3)
    assert resolve_topology("torus:2x2", 4) == "torus:2x2"
    assert memory_engine(5, "auto").topology == recommended_topology(5)
    assert zenoh_engine(3, "auto").topology == recommended_topology(3)
    from alecsys_net.cli.main import build_parser

    assert build_parser().parse_args(["mux", "--workers", "3"]).topology == AUTO_TOPOLOGY


def test_cpu_seconds_counts_this_process_and_live_children(
        process_group: ProcessGroup) -> None:
    code = ("import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass\n"
            "print('done', flush=True)\ntime.sleep(30)")
    proc = process_group.spawn_cmd([sys.executable, "-c", code])
    process_group.wait_for_line(proc, "done", timeout=30)
    alone = cpu_seconds()
    both = cpu_seconds([proc.pid, 2**22 + 7])  # a pid that does not exist counts 0
    assert both - alone >= 0.25
    assert cpu_seconds([os.getpid()]) >= 2 * alone - 0.05


@pytest.mark.zenoh
def test_mux_json_reports_fleet_cpu(process_group: ProcessGroup) -> None:
    args = ["alecsys_net.cli", "mux", "--cycles", "300", "--population", "60", "--seed", "3",
            "--json"]
    outs = []
    for extra in (["--workers", "3", "--topology", "star"],
                  ["--workers", "3", "--topology", "tree:2", "--coordinator-slice", "off"],
                  ["--partitions", "3"]):
        proc = process_group.spawn(*args, *extra)
        line = process_group.wait_for_line(proc, r"^\{", timeout=60)
        assert proc.wait(timeout=20) == 0
        outs.append(json.loads(line))
    assert len({o["population_sha256"] for o in outs}) == 1
    assert [o["processes"] for o in outs] == [3, 4, 1]
    assert all(o["cpu_seconds"] > 0 and o["cpu_ms_per_cycle"] > 0 for o in outs)
