"""Checkpoints of a launched fleet's units, written by the launcher.

Every C cycles of each CS (every C steps of each world): a coordinator writes its state and
its workers' slices (`CheckpointRequest`, in its request sequence) into the launcher's folder,
or, on another host, holds them (`HoldCheckpointRequest`) and the launcher fetches them in
checked chunks (`fetch_held`) and writes the same folder; a world's state is read with a state
request.  The launcher appends the journal to disk and then replaces the manifest, which
records, per unit, the checkpoint and its journal position: the positions make the units'
checkpoints one consistent cut without stopping the fleet.
"""

from __future__ import annotations

import dataclasses
import hashlib
import shutil
import threading
import time
from typing import TYPE_CHECKING, Any

from alecsys_net.deploy.fleet_checkpoint import (
    FleetStore,
    UnitMark,
    check_file_list,
    write_folder,
)
from alecsys_net.deploy.messages import (
    CheckpointReply,
    CheckpointRequest,
    ChunkReply,
    ChunkRequest,
    ErrorReply,
    HeldCheckpointReply,
    HoldCheckpointRequest,
)
from alecsys_net.deploy.supervisor.journal import (
    FAIL_WAIT,
    MAX_RECOVERIES,
    RecoveryError,
    check_cs,
    check_world,
)
from alecsys_net.errors import AlecsysError
from alecsys_net.net import keys
from alecsys_net.net.codec import decode, encode
from alecsys_net.net.keys import world_key
from alecsys_net.net.transport import Transport
from alecsys_net.world.config import WorldConfig
from alecsys_net.world.messages import StateReply, StateRequest

if TYPE_CHECKING:
    from alecsys_net.deploy.supervisor.recover import Supervisor


class Checkpointer:
    """Counts each journal's cycles, checkpoints a unit when it is due, and keeps the
    manifest (through its supervisor's calls, so a unit lost meanwhile is recovered)."""

    def __init__(self, sup: Supervisor, store: FleetStore, every: int) -> None:
        self.sup, self.store, self.every = sup, store, every
        self.cycles: dict[str, int] = {}
        """Per coordinator / world journal: its cycles (reinforcements, steps) so far."""
        self.checkpoints = 0
        self.checkpoint_s = 0.0
        self._lock = threading.Lock()

    def tick(self, journal: str) -> bool:
        """One more cycle of ``journal``; True when it is due for a checkpoint."""
        n = self.cycles.get(journal, 0) + 1
        self.cycles[journal] = n
        return n % self.every == 0

    def checkpoint_cs(self, cs: str, seq: int) -> None:
        """CS ``cs`` is at a cycle boundary: checkpoint it (request ``seq``)."""
        name = f"cs.{cs}"
        t0 = time.perf_counter()
        folder = str(self.store.cs_folder(cs, seq).resolve())
        if f"coordinator.{cs}" in self.sup.placement:
            self._checkpoint_remote_cs(cs, seq, folder, t0)
            return
        data, replayed = self.sup.call(name, name, keys.cs_call(self.sup.run, cs), "call",
                                       encode(CheckpointRequest(
                                           seq, self.store.request_folder(folder))), 120.0,
                                       check_cs(CheckpointReply))
        if replayed:
            return
        reply: CheckpointReply = decode(data, CheckpointReply)
        self._mark(name, UnitMark(0, reply.cycle, folder=folder), t0)

    def _checkpoint_remote_cs(self, cs: str, seq: int, folder: str, t0: float) -> None:
        """The coordinator is on another host: it holds the checkpoint, the launcher fetches
        and writes it.  If the unit is lost before the fetch is done, it is recovered (the
        replay repeats the hold request, and its reply, with every file's sha256, must be
        the same) and the fetch starts again."""
        name = f"cs.{cs}"
        unit = self.sup.units[name]
        with unit.lock:
            data, replayed = self.sup.call(name, name, keys.cs_call(self.sup.run, cs),
                                           "call", encode(HoldCheckpointRequest(seq)), 120.0,
                                           check_cs(HeldCheckpointReply))
            if replayed:
                return
            reply: HeldCheckpointReply = decode(data, HeldCheckpointReply)
            # a worker role's index is its partition; a coordinator may hold partition 0
            partitions = 1 + max(int(r.rsplit(".", 1)[1]) for r in self.sup.commands
                                 if r.startswith(f"worker.{cs}."))
            check_file_list(reply.files, partitions)
            for _attempt in range(MAX_RECOVERIES):
                if unit.failure is not None:
                    self.sup.recover(unit)
                try:
                    files = fetch_held(self.sup.transport, self.sup.run, cs, reply)
                    break
                except RecoveryError:
                    raise
                except Exception:
                    if unit.failed.wait(FAIL_WAIT):
                        continue
                    raise
            else:
                raise RecoveryError(f"{name}: lost {MAX_RECOVERIES} times, giving up")
            write_folder(folder, files)
            self._mark(name, UnitMark(0, reply.cycle, folder=folder), t0)

    def checkpoint_world(self, slot: int, config: WorldConfig) -> None:
        """World ``slot`` is due: read its state (not journaled: reading changes nothing)."""
        name = f"world.{slot}"
        j = self.sup.journals.get(name)
        if j is not None and j.count <= len(j.replay):
            return  # still answering from a resumed run's journal: already checkpointed
        t0 = time.perf_counter()
        key = world_key(keys.world_run(self.sup.run, slot), "state")
        data, _ = self.sup.call("env", name, key, "state", encode(StateRequest()), 30.0,
                                check_world(StateReply), record=False)
        state = decode(data, StateReply).state
        self._mark(name, UnitMark(0, self.cycles.get(name, 0), state=state,
                                  config=config.to_dict()), t0)

    def _mark(self, name: str, mark: UnitMark, t0: float) -> None:
        with self._lock:
            j = self.sup.journals[name]
            self.store.append(name, j.pending)
            j.pending = []
            mark = dataclasses.replace(mark, journal=j.count)
            old = self.sup.manifest.units.get(name)
            self.sup.manifest.units[name] = mark
            self.write_manifest()
            if old is not None and old.folder and old.folder != mark.folder:
                shutil.rmtree(old.folder, ignore_errors=True)
            self.checkpoints += 1
            self.checkpoint_s += time.perf_counter() - t0

    def write_manifest(self) -> None:
        """The manifest, with this launch's pids and run name, replaced on disk."""
        self.sup.manifest = dataclasses.replace(self.sup.manifest, pids=self.sup.local.pids,
                                                run=self.sup.run)
        self.store.write_manifest(self.sup.manifest)


def fetch_held(transport: Transport, run: str, cs: str, held: HeldCheckpointReply
               ) -> dict[str, bytes]:
    """Every file of coordinator ``cs``'s held checkpoint, in chunks, each checked against
    the listing."""
    key = keys.cs_checkpoint(run, cs)
    out: dict[str, bytes] = {}
    for file, size, digest in held.files:
        buf = bytearray()
        while len(buf) < size:
            data = transport.request(key, encode(ChunkRequest(held.seq, file, len(buf))), 60.0)
            chunk: Any = decode(data, (ChunkReply, ErrorReply))
            if isinstance(chunk, ErrorReply):
                raise AlecsysError(f"coordinator {cs}: {chunk.reason}")
            if (chunk.seq, chunk.file, chunk.offset, chunk.total) != (
                    held.seq, file, len(buf), size) or not chunk.data:
                raise AlecsysError(f"coordinator {cs}: chunk of {chunk.file!r} at "
                                   f"{chunk.offset} (total {chunk.total}) does not "
                                   f"continue {file!r} at {len(buf)} of {size}")
            buf += chunk.data
        if len(buf) != size or hashlib.sha256(buf).hexdigest() != digest:
            raise AlecsysError(f"coordinator {cs}: checkpoint file {file} does not match "
                               f"its sha256")
        out[file] = bytes(buf)
    return out
