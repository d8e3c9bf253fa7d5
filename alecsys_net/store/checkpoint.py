"""A checkpointed mux run's folder (`alecsys mux --checkpoint-dir`, `alecsys resume`).

Layout (docs/reliability.md, "Checkpoint folders"): ``run.json`` (sealed JSON: what the
command needs to rebuild the run), ``ckpt-<cycle>/`` (the one checkpoint-folder format of
`alecsys_net.store.folder`: ``coordinator.msgpack`` and ``slice-<i>.msgpack``) and ``LATEST``
(sealed JSON: the newest complete checkpoint's folder name, cycle and every file's sha256,
replaced atomically after the folder was written).  Every path is relative to the run's
folder, so a copied folder resumes like the original.
"""

from __future__ import annotations

import dataclasses
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from alecsys_net.errors import CheckpointError, PopulationFileError
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population
from alecsys_net.net import codec
from alecsys_net.store import document, folder
from alecsys_net.store.persist import (
    SavedState,
    load_population,
    params_from_doc,
    population_bytes,
)

FORMAT = "alecsys-recovery-checkpoint"
VERSION = 1
_CKPT = "ckpt-"


@codec.document(FORMAT, version=VERSION, what="checkpoint")
@dataclass(frozen=True, slots=True)
class CheckpointDoc:
    """A mux checkpoint folder's ``coordinator.msgpack``."""

    cycle: int
    params: dict[str, Any]
    seed: int
    coordinator: SavedState
    task: dict[str, Any]
    record: bytes
    workers: int

    def __post_init__(self) -> None:
        document.non_negative(self, "cycle", "seed", "workers")


@dataclass(frozen=True, slots=True)
class Latest:
    """``LATEST`` (sealed JSON): the newest complete checkpoint's folder, its cycle and the
    sha256 of each of its files."""

    checkpoint: str
    cycle: int
    files: dict[str, str]


@dataclass(slots=True)
class Checkpoint:
    """Everything needed to continue a run exactly from the boundary before ``cycle``."""

    cycle: int
    params: ICSParams
    seed: int
    coordinator: SavedState
    """The flushed coordinator state."""
    slices: list[Population]
    task: dict[str, Any]
    record: bytes
    """Outcomes (int8) of cycles 0 .. cycle-1."""


class CheckpointStore:
    """A run's checkpoint folder (see the module docstring for the layout)."""

    def __init__(self, root: str | Path, create: bool = True) -> None:
        self.root = Path(root)
        if create:
            self.root.mkdir(parents=True, exist_ok=True)

    def write_meta(self, meta: dict[str, Any]) -> None:
        document.write_json(self.root / "run.json", meta)

    def read_meta(self, keys: set[str] | None = None) -> dict[str, Any]:
        """run.json (its seal checked); with ``keys``, exactly those keys (a damaged seal's
        key name is an unknown key, so it is refused too)."""
        return document.read_json(self.root / "run.json", keys)

    def write(self, ck: Checkpoint) -> Path:
        """Write the folder of ``ck``, then point LATEST at it, then drop the older one."""
        name = f"{_CKPT}{ck.cycle:010d}"
        files = {folder.slice_name(i): population_bytes(pop) for i, pop in enumerate(ck.slices)}
        files[folder.COORDINATOR] = document.encode(CheckpointDoc(
            ck.cycle, ck.params.to_mapping(), ck.seed, ck.coordinator, ck.task,
            ck.record, len(ck.slices)))
        previous = self._pointer()[0] if (self.root / "LATEST").exists() else None
        listing = folder.write_folder(self.root / name, files)
        document.write_json(self.root / "LATEST",
                            dataclasses.asdict(Latest(name, ck.cycle, listing)))
        if previous and previous != name:
            shutil.rmtree(self.root / previous, ignore_errors=True)
        return self.root / name

    def _pointer(self) -> tuple[str, folder.Listing | None]:
        """LATEST: the folder name and its files' sha256 (None: an older, unsealed LATEST
        holding only the name)."""
        path = self.root / "LATEST"
        if not path.exists():
            raise PopulationFileError(f"{self.root}: no checkpoint (LATEST missing)")
        raw = document.read_bytes(path, document.MAX_JSON)
        name: object
        if raw.startswith(_CKPT.encode()):  # written before checkpoints were sealed
            name = raw.decode("ascii", errors="replace").strip()
            listing = None
        else:
            latest = document.from_plain(document.read_json(path, require_seal=True), Latest,
                                         str(path))
            name = latest.checkpoint
            listing = folder.check_listing(latest.files, str(path))
        if not isinstance(name, str) or not name.startswith(_CKPT) or "/" in name \
                or not name[len(_CKPT):].isdigit():
            raise CheckpointError(f"{path}: {name!r:.60} is not a checkpoint folder name")
        return name, listing

    def latest_folder(self) -> Path:
        return self.root / self._pointer()[0]

    def slice_path(self, worker: int) -> str:
        return str(self.latest_folder() / folder.slice_name(worker))

    def latest(self) -> Checkpoint:
        """The newest checkpoint, every file checked against LATEST before it is loaded."""
        name, listing = self._pointer()
        if listing is not None:
            folder.verify(self.root / name, listing)
        ck = load_checkpoint_folder(self.root / name)
        if listing is not None and sorted(listing) != sorted(folder.folder_names(
                len(ck.slices))):
            raise CheckpointError(f"{self.root / 'LATEST'}: lists {sorted(listing)}, the "
                                  f"checkpoint has {len(ck.slices)} slices")
        return ck


def load_checkpoint_folder(path: str | Path) -> Checkpoint:
    """Read and validate one checkpoint folder; PopulationFileError names what is wrong."""
    root = Path(path)
    where = str(root / folder.COORDINATOR)
    doc = decode_checkpoint_doc(document.read_bytes(root / folder.COORDINATOR,
                                                    document.MAX_BINARY), where)
    slices = [load_population(root / folder.slice_name(i)) for i in range(doc.workers)]
    return Checkpoint(doc.cycle, params_from_doc(doc.params, f"{where}: params"), doc.seed,
                      doc.coordinator, slices, doc.task, doc.record)


def decode_checkpoint_doc(raw: bytes, where: str) -> CheckpointDoc:
    """The validated coordinator document of a checkpoint (params and state checked)."""
    doc = document.decode(raw, CheckpointDoc, where)
    if doc.workers < 1 or len(doc.record) != doc.cycle:
        raise PopulationFileError(f"{where}: cycle {doc.cycle}, workers {doc.workers} "
                                  f"and {len(doc.record)} recorded outcomes do not fit")
    params_from_doc(doc.params, f"{where}: params")
    if doc.coordinator.cycle != doc.cycle:
        raise PopulationFileError(f"{where}: coordinator is at cycle {doc.coordinator.cycle}, "
                                  f"checkpoint says {doc.cycle}")
    return doc
