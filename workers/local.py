"""Starting and reaping the workers of one classifier system on this host.

The one `alecsys worker` command line (`worker_argv`: the coordinator's own workers and the
fleet launcher's both use it), worker processes (`WorkerProcesses`, over Zenoh) and worker
threads (`WorkerThreads`, on a `MemoryHub`: a whole fleet in one process, for tests), both
`fleet.backend.WorkerHost`s, and the composition of a fleet: open the transport, start the
workers, build the `DistributedBackend` on the transport (`zenoh_fleet`, `memory_fleet`).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import NamedTuple, Self, TextIO

from alecsys_net.errors import ConfigError
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.inprocess import partition_gids
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import random_population
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.memory import MemoryHub
from alecsys_net.net.procs import loopback_endpoint, signal_and_reap
from alecsys_net.net.transport import Receive, Transport
from alecsys_net.workers.worker import Worker, WorkerConfig

__all__ = ["AUTO_TOPOLOGY", "WorkerProcesses", "WorkerThreads", "coordinator_partition",
           "memory_engine", "memory_fleet", "memory_fleet_sliced", "recommended_topology",
           "resolve_topology", "run_name", "small_fleet", "worker_argv", "zenoh_engine",
           "zenoh_fleet", "zenoh_fleet_sliced"]


FLEET_RECEIVE: Receive = "blocking"
"""The receive path of a CS fleet's sessions: blocking took 0.59-0.67x today's CPU per cycle,
pump 0.67-0.71x, callback 0.73x, in the same runs of bench/distributed_speed.py (star,
coordinator slice, 300 rules)."""
FLEET_LOW_LATENCY = True
"""A CS fleet's sessions use Zenoh's low-latency transport: 0.84x the CPU per cycle and 1.27x
the cycles/s in the same runs of bench/distributed_speed.py (star, coordinator slice,
blocking, 300 rules).  It does not fragment, so the adapter sends payloads over 32 KB in
parts (net/chunks.py); a fleet of `zenoh_fleet` makes no requests, whose size it limits."""


def run_name() -> str:
    """A run name no other coordinator on this network uses (its first key chunk)."""
    return f"run-{os.getpid()}-{secrets.token_hex(3)}"


def worker_argv(keys: FleetKeys, index: int, topology: Topology, params: ICSParams, seed: int,
                endpoints: Sequence[str], low_latency: bool = False,
                slice_path: str | None = None, first_partition: int = 0,
                receive: Receive = "pump") -> list[str]:
    """The arguments of `alecsys worker` for worker ``index`` (without the interpreter): it
    listens on ``endpoints[index]`` and connects to its topology neighbours of lower index
    (one connection per link)."""
    lower = [endpoints[j] for j in topology.neighbours[index] if j < index]
    argv = ["worker", "--run", keys.run, "--cs", keys.cs, "--index", str(index), "--workers",
            str(topology.workers), "--topology", topology.spec, "--listen", endpoints[index],
            "--seed", str(seed), "--params-json", json.dumps(params.to_mapping())]
    if lower:
        argv += ["--connect", *lower]
    if low_latency:
        argv.append("--low-latency")
    if slice_path is not None:
        argv += ["--slice", slice_path]
    if first_partition:
        argv += ["--first-partition", str(first_partition)]
    if receive != "pump":
        argv += ["--receive", receive]
    return argv


class _Host:
    """Context-manager plumbing shared by both hosts (they start their workers when built)."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _check_slices(slices: Sequence[str] | None, workers: int, name: str) -> None:
    if slices is not None and len(slices) != workers:
        raise ConfigError(f"{name}: {len(slices)} slice files for {workers} workers")


class WorkerProcesses(_Host):
    """One `alecsys worker` subprocess per worker on this host, each listening on its endpoint.

    Subprocesses (never fork after a session is open), each in its own process session, so
    that a terminal's Ctrl-C reaches only the coordinator, which stops them cleanly; their
    output goes to this process's stderr.  ``close`` reaps them: a grace period for the
    coordinator's StopMsg, then SIGTERM, then SIGKILL."""

    def __init__(self, keys: FleetKeys, topology: Topology, params: ICSParams, seed: int,
                 endpoints: Sequence[str], low_latency: bool = False,
                 slices: Sequence[str] | None = None, first_partition: int = 0,
                 receive: Receive = "pump") -> None:
        if len(endpoints) != topology.workers:
            raise ConfigError(f"{keys.cs}: {len(endpoints)} endpoints for {topology.workers} "
                              f"workers")
        _check_slices(slices, topology.workers, keys.cs)
        self.keys, self.topology, self.params, self.seed = keys, topology, params, seed
        self.endpoints = list(endpoints)
        self.low_latency = low_latency
        self.first_partition = first_partition
        self.receive = receive
        self.procs: list[subprocess.Popen[bytes] | None] = [None] * topology.workers
        try:
            for i in range(topology.workers):
                self.start(i, None if slices is None else slices[i])
        except BaseException:
            self.close()
            raise

    def start(self, i: int, slice_path: str | None = None) -> None:
        argv = worker_argv(self.keys, i, self.topology, self.params, self.seed, self.endpoints,
                           self.low_latency, slice_path, self.first_partition,
                           self.receive)
        self.procs[i] = subprocess.Popen([sys.executable, "-m", "alecsys_net.cli", *argv],
                                         stdin=subprocess.DEVNULL, start_new_session=True)

    def _live(self) -> list[subprocess.Popen[bytes]]:
        return [p for p in self.procs if p is not None]

    def exited(self) -> int | None:
        return next((i for i, p in enumerate(self.procs) if p is not None
                     and p.poll() is not None), None)

    def exit_code(self, i: int, wait: float = 0.0) -> int | None:
        p = self.procs[i]
        if p is None:
            return None
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=wait)
        return p.poll()

    def alive(self) -> list[bool]:
        return [p is not None and p.poll() is None for p in self.procs]

    def kill(self, i: int) -> None:
        p = self.procs[i]
        if p is not None:
            signal_and_reap([p], signal.SIGKILL, 2.0)

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._live()]

    def close(self) -> None:
        """Reap every worker; idempotent."""
        procs = self._live()
        for sig, grace in ((None, 3.0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
            signal_and_reap(procs, sig, grace)


class WorkerThreads(_Host):
    """One `Worker` loop per worker on a thread, each with its own session on ``hub``: the
    same protocol as processes, in one process.  A killed worker's session closes, which drops
    its token as a dying process would."""

    def __init__(self, hub: MemoryHub, keys: FleetKeys, topology: Topology, params: ICSParams,
                 seed: int, slices: Sequence[str] | None = None,
                 log: TextIO | None = None, first_partition: int = 0,
                 direct_step: bool = False) -> None:
        _check_slices(slices, topology.workers, keys.cs)
        self.hub, self.keys, self.topology, self.params, self.seed = (hub, keys, topology,
                                                                     params, seed)
        self.log = log
        self.first_partition = first_partition
        self.direct_step = direct_step
        self.stop = threading.Event()
        n = topology.workers
        self.threads: list[threading.Thread | None] = [None] * n
        self.transports: list[Transport | None] = [None] * n
        self.codes: list[int | None] = [None] * n
        try:
            for i in range(n):
                self.start(i, None if slices is None else slices[i])
        except BaseException:
            self.close()
            raise

    def start(self, i: int, slice_path: str | None = None) -> None:
        initial = None
        if slice_path is not None:
            from alecsys_net.store.persist import load_population

            initial = load_population(slice_path)
        config = WorkerConfig(self.keys.run, self.keys.cs, i, self.topology, self.params,
                              self.seed, initial_slice=initial,
                              first_partition=self.first_partition,
                              direct_step=self.direct_step)
        transport = self.hub.transport()
        worker = Worker(config, transport, self.stop, self.log)
        self.transports[i], self.codes[i] = transport, None
        thread = threading.Thread(target=self._run, args=(i, worker, transport),
                                  name=f"worker-{self.keys.cs}-{i}", daemon=True)
        self.threads[i] = thread
        thread.start()

    def _run(self, i: int, worker: Worker, transport: Transport) -> None:
        try:
            self.codes[i] = worker.run()
        finally:
            transport.close()

    def exited(self) -> int | None:
        return next((i for i, t in enumerate(self.threads) if t is not None
                     and not t.is_alive()), None)

    def exit_code(self, i: int, wait: float = 0.0) -> int | None:
        t = self.threads[i]
        if t is None:
            return None
        t.join(timeout=wait)
        return None if t.is_alive() else self.codes[i]

    def alive(self) -> list[bool]:
        return [t is not None and t.is_alive() for t in self.threads]

    def kill(self, i: int) -> None:
        t, transport = self.threads[i], self.transports[i]
        if t is not None and transport is not None:
            transport.close()  # the loop's next receive raises TransportClosed
            t.join(timeout=5.0)

    def close(self) -> None:
        """Stop every loop at once (closing their sessions wakes them) and join them."""
        self.stop.set()
        for transport in self.transports:
            if transport is not None:
                transport.close()
        for t in self.threads:
            if t is not None:
                t.join(timeout=5.0)


def _keys(name: str, run: str | None) -> FleetKeys:
    return FleetKeys(run or run_name(), name)


AUTO_TOPOLOGY = "auto"
"""The topology option's default: `recommended_topology` picks one for the fleet's size and
this machine's cores."""


def recommended_topology(partitions: int, cores: int | None = None) -> str:
    """The topology docs/distributed.md ("Which topology for N partitions on C cores")
    recommends: a star while N <= C + 1 (on so few cores the fleet is bound by CPU per
    message, and a star sends each message once, one hop each way), else ``tree:2`` (the
    coordinator's fan-out and the depth stay bounded).  ``cores``: this process's CPUs."""
    cores = len(os.sched_getaffinity(0)) if cores is None else cores
    return "star" if partitions <= cores + 1 else "tree:2"


def resolve_topology(topology: str, partitions: int) -> str:
    """``topology`` itself, or the recommended one for ``auto``; the choice never changes a
    run (every topology gives the same population, docs/design.md)."""
    if topology.strip().lower() == AUTO_TOPOLOGY:
        return recommended_topology(partitions)
    return topology


def small_fleet(workers: int, topology: str) -> bool:
    """Whether the coordinator should hold a slice by default: 2 to 4 partitions (on few
    cores a fleet is bound by CPU per message, and the coordinator's own slice saves a process
    and its messages), unless the topology is a torus (its RxC names the worker count)."""
    return 2 <= workers <= 4 and not topology.strip().lower().startswith("torus")


class _Split(NamedTuple):
    topology: Topology
    """The worker processes' (or threads') topology."""
    own: CFSlice | None
    """The coordinator's slice (partition 0), if it holds one."""
    slices: Sequence[str] | None
    """The workers' slice files, if the fleet starts from files."""


def _split(params: ICSParams, seed: int, workers: int, topology: str, coordinator_slice: bool,
           recoverable: bool, slices: Sequence[str] | None) -> _Split:
    """Who holds which of the ``workers`` partitions; checked before any worker starts.  With
    slice files and a coordinator slice, the coordinator loads the first file itself."""
    if not coordinator_slice:
        return _Split(Topology.parse(topology, workers), None, slices)
    if recoverable:
        raise ConfigError("a coordinator holding a slice cannot recover lost workers (its "
                          "checkpoints cover workers only)")
    if workers < 2:
        raise ConfigError(f"a coordinator holding a slice needs at least 2 partitions, got "
                          f"{workers}")
    if workers > params.population:
        raise ConfigError(f"{workers} partitions for only {params.population} rules")
    _check_slices(slices, workers, "fleet")
    own = coordinator_partition(params, seed, workers, None if slices is None else slices[0])
    return _Split(Topology.parse(topology, workers - 1), own,
                  None if slices is None else slices[1:])


def coordinator_partition(params: ICSParams, seed: int, partitions: int,
                          slice_path: str | Path | None = None) -> CFSlice:
    """Partition 0 of ``partitions``, for a coordinator that holds it: loaded from
    ``slice_path`` (a checkpointed or saved slice), else the seed's random rules."""
    if slice_path is not None:
        from alecsys_net.store.persist import load_population

        return CFSlice(params, seed, load_population(slice_path))
    gids = partition_gids(params.population, partitions)[0]
    return CFSlice(params, seed, random_population(params, seed, gids))


def zenoh_fleet(params: ICSParams, seed: int, name: str = "cs", workers: int = 1,
                topology: str = "tree:2", *, run: str | None = None,
                low_latency: bool = FLEET_LOW_LATENCY,
                endpoints: Sequence[str] | None = None,
                slices: Sequence[str] | None = None, recoverable: bool = False,
                startup_timeout: float = 60.0, reply_timeout: float = 120.0,
                coordinator_slice: bool = False, receive: Receive = FLEET_RECEIVE
                ) -> DistributedBackend:
    """Worker processes on loopback (one free ``tcp/127.0.0.1`` endpoint each unless
    ``endpoints``) and one Zenoh session that connects to all of them, under a backend that
    owns both: ``backend.close()`` stops the workers, reaps them and closes the session.
    ``low_latency`` (default `FLEET_LOW_LATENCY`) is Zenoh's low-latency transport for every
    session of the fleet; larger payloads travel in parts (alecsys_net/net/chunks.py).  With
    ``coordinator_slice`` this process holds partition 0 of ``workers`` and ``workers - 1``
    processes hold the rest (``topology`` is theirs).  Every session of the fleet receives on
    ``receive`` (default `FLEET_RECEIVE`; "pump" is the former path, to measure against)."""
    from alecsys_net.net.session import fleet_zenoh_config
    from alecsys_net.net.zenoh import ZenohTransport

    top, own, slices = _split(params, seed, workers, topology, coordinator_slice, recoverable,
                              slices)
    keys = _keys(name, run)
    eps = list(endpoints) if endpoints is not None else \
        [loopback_endpoint() for _ in range(top.workers)]
    with contextlib.ExitStack() as stack:
        zcfg = fleet_zenoh_config((), tuple(eps), low_latency, receive=receive)
        transport = stack.enter_context(ZenohTransport(zcfg))
        host = stack.enter_context(WorkerProcesses(keys, top, params, seed, eps, low_latency,
                                                   slices, int(own is not None), receive))
        owned = stack.pop_all()
    return DistributedBackend(transport, keys, top, params, workers=host, owns=owned,
                              recoverable=recoverable, startup_timeout=startup_timeout,
                              reply_timeout=reply_timeout, local=own)


def memory_fleet(params: ICSParams, seed: int, name: str = "cs", workers: int = 1,
                 topology: str = "tree:2", *, run: str | None = None,
                 hub: MemoryHub | None = None, slices: Sequence[str] | None = None,
                 recoverable: bool = False, startup_timeout: float = 60.0,
                 reply_timeout: float = 120.0, log: TextIO | None = None,
                 coordinator_slice: bool = False, direct_step: bool = False
                 ) -> DistributedBackend:
    """The same fleet as `zenoh_fleet` with worker threads on a `MemoryHub` (a fresh one
    unless ``hub``): the whole distributed engine in this process (``direct_step``: leaves
    step in `Transport.on_sample`, as worker processes over Zenoh do)."""
    hub = hub or MemoryHub()
    top, own, slices = _split(params, seed, workers, topology, coordinator_slice, recoverable,
                              slices)
    keys = _keys(name, run)
    with contextlib.ExitStack() as stack:
        transport = stack.enter_context(hub.transport())
        host = stack.enter_context(WorkerThreads(hub, keys, top, params, seed, slices, log,
                                                 int(own is not None), direct_step))
        owned = stack.pop_all()
    return DistributedBackend(transport, keys, top, params, workers=host, owns=owned,
                              recoverable=recoverable, startup_timeout=startup_timeout,
                              reply_timeout=reply_timeout, local=own)


def zenoh_fleet_sliced(params: ICSParams, seed: int, name: str = "cs", workers: int = 1,
                       topology: str = "tree:2", *,
                       slices: Sequence[str] | None = None) -> DistributedBackend:
    """`zenoh_fleet` with the coordinator holding partition 0 (a module-level function, so
    that an EngineSpec naming it still pickles)."""
    return zenoh_fleet(params, seed, name, workers, topology, slices=slices,
                       coordinator_slice=True)


def memory_fleet_sliced(params: ICSParams, seed: int, name: str = "cs", workers: int = 1,
                        topology: str = "tree:2", *,
                        slices: Sequence[str] | None = None) -> DistributedBackend:
    """`memory_fleet` with the coordinator holding partition 0."""
    return memory_fleet(params, seed, name, workers, topology, slices=slices,
                        coordinator_slice=True)


def zenoh_engine(workers: int, topology: str = "tree:2",
                 coordinator_slice: bool | None = None) -> EngineSpec:
    """The engine of ``workers`` partitions over Zenoh (`EngineSpec.build` starts it): worker
    processes hold them all, or all but the coordinator's own (``coordinator_slice``; None:
    `small_fleet` decides; ``topology`` may be ``auto``: `resolve_topology`)."""
    topology = resolve_topology(topology, workers)
    own = small_fleet(workers, topology) if coordinator_slice is None else coordinator_slice
    return EngineSpec("zenoh", workers, topology, zenoh_fleet_sliced if own else zenoh_fleet)


def memory_engine(workers: int, topology: str = "tree:2",
                  coordinator_slice: bool | None = None) -> EngineSpec:
    """The engine of ``workers`` partitions on a MemoryHub, in this process (worker threads;
    ``coordinator_slice`` and ``topology`` as in `zenoh_engine`)."""
    topology = resolve_topology(topology, workers)
    own = small_fleet(workers, topology) if coordinator_slice is None else coordinator_slice
    return EngineSpec("memory", workers, topology, memory_fleet_sliced if own else memory_fleet)
