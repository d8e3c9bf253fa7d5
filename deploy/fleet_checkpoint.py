"""Files of a launched fleet's checkpoints (docs/reliability.md, "Launched fleets").

- A coordinator's checkpoint folder (`write_cs_checkpoint`, on `CheckpointRequest`):
  ``coordinator.msgpack`` (its flushed state, the request's sequence number, the freeze flag)
  and ``slice-<i>.msgpack`` (worker i's slice, a population file that ``alecsys worker
  --slice`` loads).
- The launcher's per-replication folder (`FleetStore`): ``manifest.msgpack`` (for every unit,
  the position of its checkpoint in its request journal, and the checkpoint itself: a
  coordinator folder or a world state; a coordinator on another host sends its folder's
  files over Zenoh and the launcher writes them here) and ``journal-<unit>.msgpack`` (the
  unit's requests and replies in order, msgpack stream of ``[what, request, reply]``), plus
  ``result.json`` once the replication is done.  ``manifest.msgpack`` is replaced atomically
  after the journals were appended, so it never points past what is on disk.

Every checkpoint file proves itself (docs/reliability.md, "Checkpoint folders"): the manifest
records, per unit, the sha256 of each file of its checkpoint folder and of its journal up to
the checkpoint, and carries a seal over its own content; paths in it are relative to the
replication's folder, so a copied folder resumes like the original.  ``coordinator.msgpack``
(`CSCheckpointDoc`), the manifest (`Manifest`) and ``run.json`` (`RunMeta`) are codec
documents (`alecsys_net.net.codec.document`: the codec checks their envelope, seal and every
field); the folder writer is `alecsys_net.store`'s, shared with the mux's checkpoints.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from alecsys_net.errors import CheckpointError, PopulationFileError
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.ics.classifier_system import ClassifierSystem, CoordinatorState
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population
from alecsys_net.net import codec
from alecsys_net.store import document
from alecsys_net.store import folder as ckfolder
from alecsys_net.store.folder import write_folder
from alecsys_net.store.persist import (
    SavedState,
    load_checkpoint,
    load_population,
    params_from_doc,
    population_bytes,
    split_population,
    write_checkpoint,
)

__all__ = ["CSCheckpoint", "FleetStore", "Manifest", "RunMeta", "UnitMark", "check_file_list",
           "checkpoint_from_file", "cs_checkpoint_files", "file_list", "read_cs_checkpoint",
           "write_cs_checkpoint", "write_folder"]

CS_FORMAT = "alecsys-fleet-cs-checkpoint"
MANIFEST_FORMAT = "alecsys-fleet-manifest"
RUN_FORMAT = "alecsys-fleet-run"
VERSION = 1
RESULT_KEYS = {"result", "timing"}
"""The keys of a finished replication's ``result.json``."""
CHUNK = 1 << 22
"""Bytes per message when a checkpoint file crosses hosts (well under the codec's 64 MB)."""
MAX_FILE = 1 << 32
"""Largest checkpoint file accepted from another host (4 GiB)."""

Entry = tuple[str, bytes, bytes]
"""One journal entry: (what: "call" | "reset" | "step", request bytes, reply bytes)."""


@codec.document(RUN_FORMAT, version=VERSION, what="launched fleet's run.json")
@dataclass(frozen=True, slots=True)
class RunMeta:
    """A checkpointed launch's ``run.json`` (sealed JSON): what `alecsys resume DIR` needs
    to finish it; paths relative to DIR on disk."""

    fleet_file: str
    fleet_text: str
    quick: bool
    out: str
    telemetry: bool


# -- a coordinator's checkpoint ------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class CSCheckpoint:
    seq: int
    state: CoordinatorState
    frozen: bool


@codec.document(CS_FORMAT, version=VERSION, what="coordinator checkpoint")
@dataclass(frozen=True, slots=True)
class CSCheckpointDoc:
    """A coordinator checkpoint folder's ``coordinator.msgpack``."""

    seq: int
    cycle: int
    params: dict[str, Any]
    seed: int
    workers: int
    frozen: bool
    coordinator: SavedState

    def __post_init__(self) -> None:
        document.non_negative(self, "seq", "cycle", "seed", "workers")


def _cs_folder_files(seq: int, cs: ClassifierSystem, flushed: CoordinatorState,
                     slices: list[Population]) -> dict[str, bytes]:
    """A coordinator checkpoint folder's files: ``cs`` at its ``flushed`` state, ``slices``
    its workers'."""
    state = SavedState.of(flushed)
    files = {ckfolder.slice_name(i): population_bytes(pop) for i, pop in enumerate(slices)}
    files[ckfolder.COORDINATOR] = document.encode(CSCheckpointDoc(
        seq, state.cycle, cs.params.to_mapping(), cs.seed, len(slices),
        bool(cs.frozen), state))
    return files


def cs_checkpoint_files(cs: ClassifierSystem, seq: int) -> tuple[int, dict[str, bytes]]:
    """Flush and checkpoint every worker's slice: the CS's cycle and the folder's files
    (``coordinator.msgpack``, ``slice-<i>.msgpack``) as bytes, to write here or send."""
    backend = cs.backend
    if not isinstance(backend, DistributedBackend):  # the workers keep the slices
        raise TypeError(f"a coordinator checkpoint needs a DistributedBackend, got "
                        f"{type(backend).__name__}")
    state = cs.snapshot()
    return state.cycle, _cs_folder_files(seq, cs, state, backend.checkpoint(state.cycle))


def write_cs_checkpoint(cs: ClassifierSystem, seq: int, folder: str) -> int:
    """Flush, checkpoint every worker's slice, write the folder (via a temporary one);
    the CS's cycle."""
    cycle, files = cs_checkpoint_files(cs, seq)
    write_folder(folder, files)
    return cycle


def file_list(files: dict[str, bytes]) -> list[tuple[str, int, str]]:
    """(name, size, sha256) of each file, sorted: what a fetched copy is checked against."""
    return [(n, len(d), hashlib.sha256(d).hexdigest()) for n, d in sorted(files.items())]


def check_file_list(listing: list[tuple[str, int, str]], workers: int) -> None:
    """A held checkpoint's listing names exactly the folder's files, each of a sane size."""
    want = set(ckfolder.folder_names(workers))
    names = [n for n, _, _ in listing]
    if sorted(names) != sorted(want):
        raise PopulationFileError(f"held checkpoint lists {sorted(names)}, expected "
                                  f"{sorted(want)}")
    for name, size, digest in listing:
        if not 0 < size <= MAX_FILE or len(digest) != 64:
            raise PopulationFileError(f"held checkpoint file {name}: size {size} or sha256 "
                                      f"{digest!r} out of range")


def read_cs_checkpoint(folder: str, params: ICSParams, seed: int, workers: int) -> CSCheckpoint:
    """A coordinator's checkpoint, checked against what the coordinator was started with."""
    path = Path(folder) / ckfolder.COORDINATOR
    doc = document.read(path, CSCheckpointDoc)
    if params_from_doc(doc.params, f"{path}: params") != params \
            or doc.seed != seed or doc.workers != workers:
        raise PopulationFileError(f"{path}: saved for other parameters, seed or worker count")
    if doc.coordinator.cycle != doc.cycle:
        raise PopulationFileError(f"{path}: state at cycle {doc.coordinator.cycle}, file says "
                                  f"{doc.cycle}")
    for i in range(workers):  # fail here, not in a worker, if a slice is unreadable
        load_population(Path(folder) / ckfolder.slice_name(i))
    return CSCheckpoint(doc.seq, doc.coordinator.restore(), doc.frozen)


def save_as_checkpoint(folder: str, path: str | Path) -> None:
    """A coordinator's checkpoint folder as one `store.persist` checkpoint file, which
    `load_checkpoint` (and `mux --load`, `initial:`, `alecsys rules`) reads."""
    doc = document.read(Path(folder) / ckfolder.COORDINATOR, CSCheckpointDoc)
    params = params_from_doc(doc.params, f"{folder}: params")
    read_cs_checkpoint(folder, params, doc.seed, doc.workers)  # validates all of it
    slices = [load_population(Path(folder) / ckfolder.slice_name(i))
              for i in range(doc.workers)]
    write_checkpoint(path, params, doc.seed, doc.coordinator, slices)


# -- the launcher's folder -----------------------------------------------------------------

def checkpoint_from_file(path: str | Path, workers: int, folder: str | Path
                         ) -> tuple[ICSParams, int]:
    """The inverse of `save_as_checkpoint`: a saved classifier system (`store.persist`, as
    `--save-populations` writes) as a coordinator's checkpoint folder of ``workers`` slices,
    split as `EngineSpec.load` splits it, which the coordinator's ``--restore`` and the
    workers' ``--slice`` start from (`initial:` in a fleet file); its parameters and seed."""
    saved = load_checkpoint(path)
    slices = split_population(saved.population(), workers, str(path))
    write_folder(str(folder), _cs_folder_files(0, saved, saved.state, slices))
    saved.close()
    return saved.params, saved.seed


@dataclass(frozen=True, slots=True)
class UnitMark:
    """Where a unit's last checkpoint is: after ``journal`` entries of its journal."""

    journal: int = 0
    cycle: int = 0
    """The CS's cycle, or the world's step count since the run began."""
    folder: str | None = None
    """A coordinator's checkpoint folder (absolute in memory; relative to the replication's
    folder on disk)."""
    state: bytes | None = None
    """A world's state (msgpack of World.state_dict())."""
    config: dict[str, Any] | None = None
    """The world's configuration (WorldConfig.to_dict()), to reset before loading."""
    files: dict[str, str] | None = None
    """The sha256 of every file of ``folder`` (filled in when the manifest is written)."""
    journal_sha256: str | None = None
    """The sha256 of the journal's first ``journal`` entries (filled in likewise)."""

    def __post_init__(self) -> None:
        document.non_negative(self, "journal", "cycle")


@codec.document(MANIFEST_FORMAT, version=VERSION, what="fleet manifest", sealed=True)
@dataclass(frozen=True, slots=True, kw_only=True)
class Manifest:
    """A replication's ``manifest.msgpack`` (sealed; a manifest without a seal is an older
    launcher's)."""

    pids: list[int] = field(default_factory=list)
    """The fleet's local processes (a resume waits until they are gone)."""
    run: str = ""
    """The fleet's run name (a resume asks the host agents to stop what is left of it)."""
    units: dict[str, UnitMark] = field(default_factory=dict)


class FleetStore:
    """One replication's checkpoint folder (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        root.mkdir(parents=True, exist_ok=True)
        self._digests: dict[str, Any] = {}
        """Journal name -> running sha256 of what is on disk (the entries appended so far)."""
        self.absolute = False
        """The manifest read holds absolute folders (an older launcher's): its journal's
        checkpoint requests name absolute folders, and so must the resumed run's."""

    def cs_folder(self, cs: str, seq: int) -> Path:
        return self.root / f"cs-{cs}" / f"ckpt-{seq:09d}"

    def request_folder(self, folder: str) -> str:
        """What a `CheckpointRequest` names: ``folder`` relative to this replication's folder
        (the coordinator is started with ``--checkpoint-root``), so that the journal is the
        same wherever the folder is."""
        return folder if self.absolute else str(self._relative(folder))

    def journal_path(self, unit: str) -> Path:
        return self.root / f"journal-{unit}.msgpack"

    def append(self, unit: str, entries: list[Entry]) -> None:
        if entries:
            digest = self._digests.setdefault(unit, hashlib.sha256())
            with self.journal_path(unit).open("ab") as f:
                for e in entries:
                    data = msgpack.packb(list(e), use_bin_type=True)
                    f.write(data)
                    digest.update(data)
                f.flush()
                os.fsync(f.fileno())

    def read_journal(self, unit: str, count: int, sha256: str | None = None) -> list[Entry]:
        """The first ``count`` entries, checked against ``sha256`` (the manifest's); the file
        is cut after them (anything later was written after the last manifest and is not part
        of the checkpoint)."""
        path = self.journal_path(unit)
        if count == 0:
            path.unlink(missing_ok=True)
            return []
        entries, prefix = self._journal_prefix(unit, count, sha256)
        with path.open("r+b") as f:
            f.truncate(len(prefix))
        self._digests[unit] = hashlib.sha256(prefix)
        return entries

    def _journal_prefix(self, unit: str, count: int, sha256: str | None
                        ) -> tuple[list[Entry], bytes]:
        """The first ``count`` entries and their bytes, checked against ``sha256``."""
        path = self.journal_path(unit)
        raw = document.read_bytes(path, document.MAX_BINARY)
        unpacker = msgpack.Unpacker(io.BytesIO(raw), raw=False)
        out: list[Entry] = []
        try:
            for item in unpacker:
                if not (isinstance(item, list) and len(item) == 3 and isinstance(item[0], str)
                        and isinstance(item[1], bytes) and isinstance(item[2], bytes)):
                    raise PopulationFileError(f"{path}: entry {len(out)} is not [what, "
                                              f"request, reply]")
                out.append((item[0], item[1], item[2]))
                if len(out) == count:
                    break
        except PopulationFileError:
            raise
        except Exception as err:  # msgpack raises several types for corrupt input
            raise PopulationFileError(f"{path}: entry {len(out)} is corrupt "
                                      f"({type(err).__name__})") from None
        if len(out) != count:
            raise PopulationFileError(f"{path}: {len(out)} entries, the manifest says {count}")
        prefix = raw[:unpacker.tell()]
        if sha256 is not None and document.sha256(prefix) != sha256:
            raise CheckpointError(f"{path}: journal does not match its recorded sha256 "
                                  f"(altered or damaged)")
        return out, prefix

    def write_manifest(self, m: Manifest) -> None:
        """Replace ``manifest.msgpack`` by ``m`` (sealed), its marks proved first (their
        files' and journal's sha256 recorded in ``m``) and its folders made relative."""
        for name, mark in m.units.items():
            m.units[name] = self._prove(name, mark)
        on_disk = dataclasses.replace(m, units={
            k: dataclasses.replace(v, folder=self._relative(v.folder))
            for k, v in m.units.items()})
        document.atomic_write(self.root / "manifest.msgpack", document.encode(on_disk))

    def _prove(self, name: str, mark: UnitMark) -> UnitMark:
        """``mark`` with the sha256 of its folder's files and its journal (once per mark)."""
        if mark.journal_sha256 is None and name in self._digests:
            mark = dataclasses.replace(mark, journal_sha256=self._digests[name].hexdigest())
        if mark.files is None and isinstance(mark.folder, str) and Path(mark.folder).is_dir():
            mark = dataclasses.replace(mark, files={
                p.name: document.sha256(p.read_bytes())
                for p in sorted(Path(mark.folder).iterdir()) if p.is_file()})
        return mark

    def _relative(self, folder: Any) -> Any:
        if isinstance(folder, str) and Path(folder).is_absolute():
            with contextlib.suppress(ValueError):
                return str(Path(folder).relative_to(self.root.resolve()))
        return folder

    def read_manifest(self) -> Manifest:
        path = self.root / "manifest.msgpack"
        if not path.exists():
            return Manifest()
        doc = document.read(path, Manifest)
        for name in doc.units:
            if not ckfolder.plain_name(name):  # it names a journal file in this folder
                raise PopulationFileError(f"{path}: unit name {name!r:.60} is not a plain name")
        return dataclasses.replace(doc, units={
            name: self._resolve(mark, f"{path}: unit {name!r}")
            for name, mark in doc.units.items()})

    def _resolve(self, mark: UnitMark, where: str) -> UnitMark:
        """A mark read from disk: its folder made absolute under this replication's folder
        (an absolute one is an older manifest's) and its files checked."""
        folder, files = mark.folder, mark.files
        if folder is not None:
            rel = Path(folder)
            if "\x00" in folder:
                raise CheckpointError(f"{where}: folder holds a NUL byte")
            if not rel.is_absolute() and ".." in rel.parts:
                raise CheckpointError(f"{where}: folder {folder!r:.80} leaves the "
                                      f"checkpoint folder")
            self.absolute = self.absolute or rel.is_absolute()
            folder = folder if rel.is_absolute() else str((self.root / rel).resolve())
        if files is not None:
            files = ckfolder.check_listing(files, f"{where}: files")
        return dataclasses.replace(mark, folder=folder, files=files)

    def verify(self) -> Manifest:
        """Check every file of the replication's checkpoint before anything is loaded: the
        manifest's seal, each checkpoint folder's and journal's sha256, result.json's seal."""
        m = self.read_manifest()
        for name, mark in m.units.items():
            if mark.folder is not None and mark.files is not None:
                ckfolder.verify(mark.folder, mark.files)
            if mark.journal:
                self._journal_prefix(name, mark.journal, mark.journal_sha256)
        if (self.root / "result.json").exists():
            document.read_json(self.root / "result.json", RESULT_KEYS)
        return m
