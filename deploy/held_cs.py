"""A classifier system whose coordinator runs inside the launcher (``coordinator: launcher``).

The experiment's loop, the coordinator's auctions and the world client then share one
process: a cycle is the workers' round trip plus the world's, without the two legs between
the launcher and a coordinator process (issue 17).  The classifier system is the same
`ClassifierSystem` over a `DistributedBackend` that ``alecsys coordinator`` serves, built the
same way from the same seed (or from an ``initial:`` or checkpoint folder), so the run is the
same.  Unsupervised, the runner drives it directly (`held_cs`); with checkpoints, the
supervisor calls a `HeldCoordinator`, the coordinator process's request handling in this
process, so that journal, checkpoints and recovery work as they do for a coordinator process.
"""

from __future__ import annotations

import contextlib
import threading
from pathlib import Path

from alecsys_net.deploy.coordinator import CoordinatorService
from alecsys_net.deploy.fleet_checkpoint import CSCheckpoint, read_cs_checkpoint
from alecsys_net.deploy.messages import CheckpointReply
from alecsys_net.deploy.schema import CSDeploy
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.params import ICSParams
from alecsys_net.net import keys
from alecsys_net.net.codec import encode
from alecsys_net.net.keys import FleetKeys, cs_status_key
from alecsys_net.net.transport import Sample, Transport
from alecsys_net.store import folder as ckfolder
from alecsys_net.telemetry.observe import CoordinatorTelemetry
from alecsys_net.telemetry.sinks import TelemetryPublisher
from alecsys_net.workers.local import coordinator_partition


def held_cs(transport: Transport, run: str, cs: CSDeploy, params: ICSParams, seed: int,
            startup_timeout: float, restore: Path | None = None) -> ClassifierSystem:
    """The classifier system ``cs`` of run ``run`` over its running worker processes (waits
    for them as ``alecsys coordinator`` does); ``restore`` is a checkpoint folder its
    workers were started from.  Closing it stops the workers."""
    restored = None if restore is None else \
        read_cs_checkpoint(str(restore), params, seed, cs.workers)
    return _build(transport, run, cs, params, seed, startup_timeout, restore, restored)


def _build(transport: Transport, run: str, cs: CSDeploy, params: ICSParams, seed: int,
           startup_timeout: float, restore: Path | None, restored: CSCheckpoint | None
           ) -> ClassifierSystem:
    processes = cs.workers - cs.coordinator_slice
    local = None
    if cs.coordinator_slice:
        local = coordinator_partition(params, seed, cs.workers, None if restore is None
                                      else restore / ckfolder.slice_name(0))
    backend = DistributedBackend(transport, FleetKeys(run, cs.name),
                                 Topology.parse(cs.topology.spec, processes), params,
                                 startup_timeout=startup_timeout, local=local)
    try:
        system = ClassifierSystem(params, seed, backend,
                                  None if restored is None else restored.state)
    except BaseException:
        backend.close()
        raise
    if restored is not None:
        system.frozen = restored.frozen
    return system


class HeldCoordinator:
    """`CoordinatorService` over a held classifier system, called directly: the supervisor's
    `LocalCoordinator`.  It publishes the classifier system's telemetry as a coordinator
    process does (the runner's `GuardedCS` knows none of it)."""

    def __init__(self, transport: Transport, run: str, cs: CSDeploy, params: ICSParams,
                 seed: int, startup_timeout: float, restore: Path | None,
                 checkpoint_root: Path) -> None:
        restored = None if restore is None else \
            read_cs_checkpoint(str(restore), params, seed, cs.workers)
        system = _build(transport, run, cs, params, seed, startup_timeout, restore, restored)
        self._key = keys.cs_call(run, cs.name)
        self._publisher = TelemetryPublisher(transport, run, cs_status_key(run, cs.name))
        telemetry = CoordinatorTelemetry(run, cs.name, system, self._publisher, alive=lambda: {
            w.worker for w in system.stats().load.workers if w.alive})
        self.service = CoordinatorService(system, threading.Event(), telemetry.after_cycle)
        self.service.checkpoint_root = checkpoint_root
        if restored is not None:
            self.service.resume_at(restored.seq, encode(CheckpointReply(
                restored.seq, restored.state.cycle)))

    def call(self, payload: bytes) -> bytes:
        return self.service.handle(Sample(self._key, payload))

    def close(self) -> None:
        with contextlib.suppress(Exception):  # its workers may be gone already
            self.service.cs.close()
        self._publisher.close()
