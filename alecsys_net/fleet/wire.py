"""The wire messages between a coordinator and its CF workers.

The messages carry the exchange NamedTuples themselves (CycleDown, CycleUp, NominateRequest,
Nominations, and the Rule, Candidate, Credit and Children inside them): the codec sends a
NamedTuple as the fixed array of its fields and decodes it back to the same class, so there
are no wire twins and no converters.  Each union of messages is declared once; the tuples that
``decode`` takes are its ``get_args``.

Every message is a versioned codec message (msgpack, validated on receipt).  Floats travel as
msgpack float64 and float arrays as raw little-endian float64 bytes, so they round-trip bit for
bit: the distributed run equals the in-process one (docs/design.md section 3).

Every down message and its answer carry the coordinator's sequence number ``seq``: an answer
with another ``seq`` (a late probe reply, an injected message) is stale and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import numpy as np

from alecsys_net.ics.exchange import (
    Children,
    Credit,
    CycleDown,
    CycleUp,
    NominateRequest,
    Nominations,
)
from alecsys_net.ics.population import Population
from alecsys_net.net.codec import BoolArray, Float64Array, Int64Array, UInt64Array, message

WIRE_VERSION = 5
"""Schema version of every message below; bump it when any of them changes (3: the exchange
NamedTuples travel as fixed arrays inside the messages, no wire twins; 4: CycleUp carries
the weakest rule; 5: children and nominated rules travel as arrays)."""


# --- down: coordinator -> root -> ... -> leaves --------------------------------------------


@message("alecsys.cf.cycle", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class CycleMsg:
    """One cycle's broadcast."""

    seq: int
    down: CycleDown

    def __post_init__(self) -> None:
        _check_credit(self.down.credit)
        _check_children(self.down.children)


@message("alecsys.cf.nominate", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class NominateMsg:
    """A GA round's nomination request."""

    seq: int
    request: NominateRequest

    def __post_init__(self) -> None:
        _check_credit(self.request.credit)


@message("alecsys.cf.gather", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class GatherMsg:
    """Ask every worker to send its slice straight to the coordinator (PopulationMsg)."""

    seq: int
    chunk_rows: int


@message("alecsys.cf.probe", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class ProbeMsg:
    """Route check at start-up: down the tree, answered up once the whole subtree answered."""

    seq: int


@message("alecsys.cf.checkpoint", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class CheckpointMsg:
    """At a cycle boundary (after a flush): keep a copy of your slice as the checkpoint of
    ``cycle`` and send it straight to the coordinator (PopulationMsg chunks, like a gather)."""

    seq: int
    cycle: int
    chunk_rows: int


DownMsg = CycleMsg | NominateMsg | GatherMsg | ProbeMsg | CheckpointMsg
DOWN_TYPES: tuple[type, ...] = get_args(DownMsg)


# --- up: leaves -> ... -> root -> coordinator ----------------------------------------------


@message("alecsys.cf.up", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class UpMsg:
    """A subtree's merged answer to a CycleMsg plus its counters."""

    seq: int
    up: CycleUp
    compute_ns_max: int
    """Longest time one worker of the subtree spent inside CFSlice.handle_cycle."""
    compute_ns_each: list[tuple[int, int]]
    """(worker index, ns inside handle_cycle) for every worker of the subtree: per-worker load."""
    bad_payloads: int
    """Bad payloads the subtree's workers have dropped so far (cumulative)."""


@message("alecsys.cf.nominations", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class NominationsMsg:
    """A subtree's merged GA nominations plus its bad-payload counter."""

    seq: int
    nominations: Nominations
    bad_payloads: int

    def __post_init__(self) -> None:
        n = self.nominations
        arrays = (n.parent_gid, n.parent_key, n.parent_strength, n.weak_gid, n.weak_strength)
        if any(a.ndim != 1 for a in arrays):
            raise ValueError("nomination arrays must be 1-d")
        if not len(n.parent_gid) == len(n.parent_key) == len(n.parent_strength) \
                == len(n.parent_rules):
            raise ValueError("nomination arrays differ in length")
        if n.parent_rules.shape != (len(n.parent_gid), 5):
            raise ValueError("parent_rules must hold one row of 5 masks per parent")
        if len(n.weak_gid) != len(n.weak_strength):
            raise ValueError("weak-rule arrays differ in length")


@message("alecsys.cf.probe_reply", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class ProbeReplyMsg:
    seq: int
    workers: int
    """Workers in the answering subtree."""


@message("alecsys.cf.error", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class ErrorMsg:
    """A worker could not handle a down message; forwarded up unchanged, fatal to the run."""

    seq: int
    worker: int
    error: str


UpAnswer = UpMsg | NominationsMsg | ProbeReplyMsg | ErrorMsg
UP_TYPES: tuple[type, ...] = get_args(UpAnswer)


# --- direct: worker -> coordinator, coordinator -> every worker ----------------------------


@message("alecsys.cf.population", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class PopulationMsg:
    """One chunk of one worker's slice, for the final gather."""

    seq: int
    worker: int
    part: int
    parts: int
    k: int
    care1: UInt64Array
    value1: UInt64Array
    care2: UInt64Array
    value2: UInt64Array
    action: UInt64Array
    strength: Float64Array
    gid: Int64Array
    active: BoolArray
    wins: Int64Array
    var_n: Int64Array
    var_mean: Float64Array
    var_m2: Float64Array
    birth: Int64Array


@message("alecsys.cf.stop", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class StopMsg:
    """Sent by the coordinator on the control key: every worker closes and exits."""

    reason: str


@message("alecsys.cf.rollback", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class RollbackMsg:
    """Sent on the control key after a lost worker was replaced: abandon whatever down message
    is in progress, restore the slice checkpointed at ``cycle`` and ignore every down message
    with a sequence number up to ``seq`` (stale ones still in flight); answer with an AckMsg."""

    seq: int
    cycle: int


@message("alecsys.cf.ack", version=WIRE_VERSION)
@dataclass(frozen=True, slots=True)
class AckMsg:
    """A worker's answer to a RollbackMsg, straight to the coordinator; ``error`` is empty
    when the slice was restored."""

    seq: int
    worker: int
    cycle: int
    size: int
    error: str


ControlMsg = StopMsg | RollbackMsg
CONTROL_TYPES: tuple[type, ...] = get_args(ControlMsg)


# --- conversions ----------------------------------------------------------------------------


def _check_children(children: Children) -> None:
    """The children's columns are parallel: 1-d, one entry per child, the parents n x 5."""
    n = children.size
    for name, column in zip(Children._fields, children, strict=True):
        shape = (n, 5) if name.startswith("parent_") else (n,)
        if column.shape != shape:
            raise ValueError(f"children.{name} has shape {column.shape}, expected {shape}")


def _check_credit(credit: Credit | None) -> None:
    """A credit's three lists are parallel: one entry per paid rule."""
    if credit is not None and not len(credit.gid) == len(credit.delta) == len(credit.winner):
        raise ValueError("credit gid, delta and winner lists differ in length")


_POP_FIELDS = ("care1", "value1", "care2", "value2", "action", "strength", "gid", "active",
               "wins", "var_n", "var_mean", "var_m2", "birth")


def population_to_wire(seq: int, worker: int, pop: Population,
                       chunk_rows: int) -> list[PopulationMsg]:
    """A slice in chunks of at most ``chunk_rows`` rows (keeps each payload under the codec's
    size limit for million-rule slices); an empty slice still sends one chunk."""
    n = len(pop)
    starts = list(range(0, n, chunk_rows)) or [0]
    out = []
    for part, start in enumerate(starts):
        rows = slice(start, min(n, start + chunk_rows))
        arrays = {name: np.ascontiguousarray(getattr(pop, name)[rows]) for name in _POP_FIELDS}
        out.append(PopulationMsg(seq, worker, part, len(starts), pop.k, **arrays))
    return out


def population_from_wire(parts: list[PopulationMsg]) -> Population:
    """Join one or more workers' chunks (any order) into one population (not sorted)."""
    ordered = sorted(parts, key=lambda m: (m.worker, m.part))
    k = ordered[0].k
    arrays = []
    for name in _POP_FIELDS:
        arrays.append(np.concatenate([getattr(m, name) for m in ordered]))
    lengths = {len(a) for a in arrays}
    if len(lengths) != 1:
        raise ValueError("population chunks hold arrays of different lengths")
    return Population(k, *arrays)
