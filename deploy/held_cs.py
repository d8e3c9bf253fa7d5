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

from alecsys_net.deploy.coordinator import CoordinatorService, coordinated_cs, workers_up
from alecsys_net.deploy.fleet_checkpoint import CSCheckpoint
from alecsys_net.deploy.schema import CSDeploy
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.params import ICSParams
from alecsys_net.net import keys
from alecsys_net.net.keys import FleetKeys, cs_status_key
from alecsys_net.net.transport import Sample, Transport
from alecsys_net.telemetry.observe import CoordinatorTelemetry
from alecsys_net.telemetry.sinks import TelemetryPublisher


def held_cs(transport: Transport, run: str, cs: CSDeploy, params: ICSParams, seed: int,
            startup_timeout: float, restore: Path | None = None) -> ClassifierSystem:
    """The classifier system ``cs`` of run ``run`` over its running worker processes (waits
    for them as ``alecsys coordinator`` does); ``restore`` is a checkpoint folder its
    workers were started from.  Closing it stops the workers."""
    return _coordinated(transport, run, cs, params, seed, startup_timeout, restore)[0]


def _coordinated(transport: Transport, run: str, cs: CSDeploy, params: ICSParams, seed: int,
                 startup_timeout: float, restore: Path | None
                 ) -> tuple[ClassifierSystem, CSCheckpoint | None]:
    topology = Topology.parse(cs.topology.spec, cs.workers - cs.coordinator_slice)
    return coordinated_cs(transport, FleetKeys(run, cs.name), topology, params, seed,
                          cs.workers, cs.coordinator_slice, restore, startup_timeout)


class HeldCoordinator:
    """`CoordinatorService` over a held classifier system, called directly: the supervisor's
    `LocalCoordinator`.  It publishes the classifier system's telemetry as a coordinator
    process does (the runner's `GuardedCS` knows none of it)."""

    def __init__(self, transport: Transport, run: str, cs: CSDeploy, params: ICSParams,
                 seed: int, startup_timeout: float, restore: Path | None,
                 checkpoint_root: Path) -> None:
        system, restored = _coordinated(transport, run, cs, params, seed, startup_timeout,
                                        restore)
        self._key = keys.cs_call(run, cs.name)
        self._publisher = TelemetryPublisher(transport, run, cs_status_key(run, cs.name))
        telemetry = CoordinatorTelemetry(run, cs.name, system, self._publisher,
                                         alive=lambda: workers_up(system))
        self.service = CoordinatorService(system, threading.Event(), telemetry.after_cycle)
        self.service.checkpoint_root = checkpoint_root
        if restored is not None:
            self.service.resume_at(restored)

    def call(self, payload: bytes) -> bytes:
        return self.service.handle(Sample(self._key, payload))

    def close(self) -> None:
        with contextlib.suppress(Exception):  # its workers may be gone already
            self.service.cs.close()
        self._publisher.close()
