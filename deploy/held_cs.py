"""A classifier system whose coordinator runs inside the launcher (``coordinator: launcher``).

The experiment's loop, the coordinator's auctions and the world client then share one
process: a cycle is the workers' round trip plus the world's, without the two legs between
the launcher and a coordinator process (issue 17).  The classifier system is the same
`ClassifierSystem` over a `DistributedBackend` that ``alecsys coordinator`` serves, built the
same way from the same seed (or from an ``initial:`` folder), so the run is the same.
"""

from __future__ import annotations

from pathlib import Path

from alecsys_net.deploy.fleet_checkpoint import read_cs_checkpoint
from alecsys_net.deploy.schema import CSDeploy
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.params import ICSParams
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.transport import Transport
from alecsys_net.store import folder as ckfolder
from alecsys_net.workers.local import coordinator_partition


def held_cs(transport: Transport, run: str, cs: CSDeploy, params: ICSParams, seed: int,
            startup_timeout: float, restore: Path | None = None) -> ClassifierSystem:
    """The classifier system ``cs`` of run ``run`` over its running worker processes (waits
    for them as ``alecsys coordinator`` does); ``restore`` is a checkpoint folder its
    workers were started from.  Closing it stops the workers."""
    processes = cs.workers - cs.coordinator_slice
    restored = None if restore is None else \
        read_cs_checkpoint(str(restore), params, seed, cs.workers)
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
