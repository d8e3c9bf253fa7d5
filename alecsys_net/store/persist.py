"""Populations and whole classifier systems on disk: a codec document, plus a readable dump.

A population file (`PopulationFile`) holds a population's arrays and, for a checkpoint, the
parameters, the seed, the coordinator's state and every partition, so that load -> continue
equals an uninterrupted run.  The codec checks the envelope and every field's type; this
module checks what types cannot say (sizes, ranges, finite strengths).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from alecsys_net.errors import PopulationFileError
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.classifier_system import ClassifierSystem, CoordinatorState
from alecsys_net.ics.inprocess import InProcessBackend
from alecsys_net.ics.notation import Rule, rule_to_str
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population
from alecsys_net.net import codec
from alecsys_net.store import document

__all__ = [
    "PopulationBody", "PopulationFile", "SavedState", "load_checkpoint", "load_population",
    "population_text", "save_checkpoint", "save_population", "split_population",
    "write_checkpoint",
]

FORMAT = "alecsys-population"
VERSION = 1
_DTYPES = {"care1": "uint64", "value1": "uint64", "care2": "uint64", "value2": "uint64",
           "action": "uint64", "strength": "float64", "gid": "int64", "active": "bool",
           "wins": "int64", "var_n": "int64", "var_mean": "float64", "var_m2": "float64",
           "birth": "int64"}
MAX_STRENGTH = 1e9
"""Largest |strength| a file may hold: 2^16-scaled, 2^16 such rules still sum in an int64."""


@dataclass(frozen=True, slots=True)
class PopulationBody:
    """A population as files hold it: k, the row count and each array's raw bytes."""

    k: int
    n: int
    arrays: dict[str, bytes]

    @classmethod
    def of(cls, pop: Population) -> PopulationBody:
        return cls(pop.k, len(pop), {name: np.ascontiguousarray(getattr(pop, name)).tobytes()
                                     for name in _DTYPES})

    def to_population(self, where: str) -> Population:
        """The population, its sizes and values checked (what the types cannot say)."""
        k, n, arrays = self.k, self.n, self.arrays
        if not 2 <= k <= 64 or n < 0:
            raise PopulationFileError(f"{where}: bad k={k!r} or n={n!r}")
        if set(arrays) != set(_DTYPES):
            missing = sorted(set(_DTYPES) - set(arrays))
            raise PopulationFileError(f"{where}: arrays missing or unexpected (missing: "
                                      f"{missing})")
        values = {}
        for name, dtype in _DTYPES.items():
            raw = arrays[name]
            size = np.dtype(dtype).itemsize * n
            if len(raw) != size:
                raise PopulationFileError(f"{where}: array {name} should hold {size} bytes, "
                                          f"got {len(raw)}")
            values[name] = np.frombuffer(raw, dtype=dtype).copy()
            if dtype == "float64" and not np.isfinite(values[name]).all():
                raise PopulationFileError(f"{where}: array {name} holds NaN or infinite values")
        if n and float(np.abs(values["strength"]).max()) > MAX_STRENGTH:
            raise PopulationFileError(f"{where}: a strength beyond +-{MAX_STRENGTH:g} (the "
                                      f"energy's fixed-point sums would overflow)")
        return Population(k, **values)


@dataclass(frozen=True, slots=True)
class SavedState:
    """A flushed coordinator state as files hold it (no pending credit or children)."""

    cycle: int
    next_gid: int
    carried: list[tuple[int, int]]
    energy_history: list[int]
    ga_rounds: int
    mutespec_rounds: int
    cover_rounds: int
    last_ga_cycle: int

    @classmethod
    def of(cls, state: CoordinatorState) -> SavedState:
        if state.pending_credit is not None or state.pending_children.size:
            raise ValueError("flush the classifier system before saving its state")
        return cls(state.cycle, state.next_gid, [(int(m), int(g)) for m, g in state.carried],
                   list(state.energy_history), state.ga_rounds, state.mutespec_rounds,
                   state.cover_rounds, state.last_ga_cycle)

    def restore(self) -> CoordinatorState:
        return CoordinatorState(cycle=self.cycle, next_gid=self.next_gid,
                                carried=list(self.carried),
                                energy_history=list(self.energy_history),
                                ga_rounds=self.ga_rounds, mutespec_rounds=self.mutespec_rounds,
                                cover_rounds=self.cover_rounds,
                                last_ga_cycle=self.last_ga_cycle)


@codec.document(FORMAT, version=VERSION, what="population file")
@dataclass(frozen=True, slots=True, kw_only=True)
class PopulationFile:
    """A population file; a checkpoint file is one that also holds the parameters, the seed,
    the coordinator's state and the slices (so that load -> continue is exact)."""

    params: dict[str, Any] | None = None
    seed: int | None = None
    coordinator: SavedState | None = None
    slices: list[PopulationBody] | None = None
    population: PopulationBody


def population_bytes(pop: Population) -> bytes:
    """A population file's bytes (to write here or send to another host)."""
    return document.encode(PopulationFile(population=PopulationBody.of(pop)))


def save_population(path: str | Path, pop: Population) -> None:
    Path(path).write_bytes(population_bytes(pop))


def load_population(path: str | Path) -> Population:
    return document.read(path, PopulationFile).population.to_population(f"{path}: population")


def save_checkpoint(path: str | Path, cs: ClassifierSystem) -> None:
    """A classifier system, complete: parameters, seed, coordinator, slices.  An in-process
    system keeps its partitions; a distributed one is gathered into one slice (runs do not
    depend on the partitioning, so loading it into any engine continues the run exactly)."""
    state = cs.snapshot()
    slices = [s.pop for s in cs.backend.slices] if isinstance(cs.backend, InProcessBackend) \
        else [cs.backend.population()]
    write_checkpoint(path, cs.params, cs.seed, SavedState.of(state), slices)


def write_checkpoint(path: str | Path, params: ICSParams, seed: int,
                     coordinator: SavedState, slices: list[Population]) -> None:
    """A checkpoint from its parts, e.g. a deployed coordinator's checkpoint folder
    converted."""
    Path(path).write_bytes(document.encode(PopulationFile(
        params=params.to_mapping(), seed=seed, coordinator=coordinator,
        slices=[PopulationBody.of(pop) for pop in slices],
        population=PopulationBody.of(Population.concat(slices).sorted_by_gid()))))


def load_checkpoint(path: str | Path, partitions: int | None = None) -> ClassifierSystem:
    """An in-process classifier system from a checkpoint, with its saved partitions or
    re-split into ``partitions`` (the run continues identically either way)."""
    cs = _load_checkpoint(path)
    if partitions is None:
        return cs
    assert isinstance(cs.backend, InProcessBackend)
    pops = split_population(cs.backend.population(), partitions, f"{path}")
    slices = [CFSlice(cs.params, cs.seed, pop) for pop in pops]
    return ClassifierSystem(cs.params, cs.seed, InProcessBackend(cs.params, cs.seed, slices),
                            cs.state)


def split_population(pop: Population, parts: int, where: str) -> list[Population]:
    """A population cut into ``parts`` contiguous blocks of global ids, as even as possible."""
    if not 1 <= parts <= len(pop):
        raise PopulationFileError(f"{where}: cannot split {len(pop)} rules into {parts} parts")
    ordered = pop.sorted_by_gid()
    return [ordered.take(rows) for rows in np.array_split(np.arange(len(pop)), parts)]


def _load_checkpoint(path: str | Path) -> ClassifierSystem:
    doc = document.read(path, PopulationFile)
    for key in ("params", "seed", "coordinator", "slices"):
        if getattr(doc, key) is None:
            raise PopulationFileError(f"{path}: not a checkpoint (no {key!r})")
    assert doc.params is not None and doc.seed is not None and doc.slices is not None \
        and doc.coordinator is not None
    params = params_from_doc(doc.params, f"{path}: params")
    seed = doc.seed
    if not 0 <= seed < 2**64:
        raise PopulationFileError(f"{path}: seed must be an integer in [0, 2^64)")
    if not doc.slices:
        raise PopulationFileError(f"{path}: slices must be a non-empty list")
    pops = [d.to_population(f"{path}: slice {i}") for i, d in enumerate(doc.slices)]
    gids = np.concatenate([p.gid for p in pops])
    for i, pop in enumerate(pops):
        if pop.k != params.k:
            raise PopulationFileError(f"{path}: slice {i} holds rules of k={pop.k}, params "
                                      f"say k={params.k}")
    if len(np.unique(gids)) != len(gids):
        raise PopulationFileError(f"{path}: slices repeat rule ids")
    slices = [CFSlice(params, seed, pop) for pop in pops]
    return ClassifierSystem(params, seed, InProcessBackend(params, seed, slices),
                            doc.coordinator.restore())


def params_from_doc(d: dict[str, Any], where: str) -> ICSParams:
    """Parameters from a file: whatever is wrong with them is a bad file."""
    try:
        return ICSParams.from_mapping(d, where=where)
    except PopulationFileError:
        raise
    except Exception as err:  # ConfigError and friends: a hostile file is a bad file
        text = str(err)
        raise PopulationFileError(text if text.startswith(where) else f"{where}: {text}") \
            from None


def population_text(pop: Population, top: int | None = None, active_only: bool = False) -> str:
    """The rules sorted by strength (strongest first), one per line, in the paper's notation:
    the ``top`` strongest (all if None), only the active ones if ``active_only``."""
    variance = pop.variance()
    order = [int(i) for i in np.lexsort((pop.gid, -pop.strength))
             if pop.active[i] or not active_only]
    shown = order if top is None else order[:top]
    lines = [f"# {len(pop)} rules, k={pop.k}, {int(pop.active.sum())} active, showing "
             f"{len(shown)}; strength gid active wins variance  rule"]
    for i in shown:
        rule = Rule(int(pop.care1[i]), int(pop.value1[i]), int(pop.care2[i]),
                    int(pop.value2[i]), int(pop.action[i]))
        lines.append(f"{pop.strength[i]:10.4f} {pop.gid[i]:8d} {'A' if pop.active[i] else '-'} "
                     f"{pop.wins[i]:6d} {variance[i]:9.3f}  {rule_to_str(rule, pop.k)}")
    return "\n".join(lines) + "\n"
