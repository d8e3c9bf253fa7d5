"""What the coordinator and the partitions of one classifier system exchange each cycle.

These are plain value types over small numpy arrays.  The in-process engine passes them by
reference; the distributed engine encodes them (codec) and sends them over the transport.  Every
merge here is associative and commutative (top-k with ties broken by global id, or exact integer
sums), so any reduction tree gives the same result (docs/design.md section 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from alecsys_net.ics.notation import Rule
from alecsys_net.ics.population import BOOL, F64, I64, U64

NO_POSTER = -1
"""Poster id of a detector message: nobody is paid for it."""


class Candidate(NamedTuple):
    """A triggered rule competing in the auction.  Candidates travel as short lists (at most
    L per partition), ordered best first: effective bid desc, then gid asc."""

    eff_bid: float
    gid: int
    bid: float
    action: int
    matched: int
    """Bit j set iff message j of the message list matched condition 1 or condition 2."""

    def order_key(self) -> tuple[float, int]:
        return (-self.eff_bid, self.gid)


Candidates = list[Candidate]

STANDBY_PENALTY = 1e6
"""Subtracted from an inactive (standing-by) rule's effective bid: larger than any spread of
active bids (strengths are refused beyond +-1e9 only in files; in runs they stay far below),
small enough to keep the noise's resolution (float64 ulp at 1e6 is ~1e-10)."""


def is_standby(candidate: Candidate) -> bool:
    """Whether an auction candidate is an inactive rule standing in (see `CFSlice.match`)."""
    return candidate.eff_bid < -STANDBY_PENALTY / 2


def merge_candidates(parts: list[Candidates], limit: int) -> Candidates:
    """The global best `limit` of several ordered lists: a top-k, so any tree gives the same."""
    nonempty = [p for p in parts if p]
    if len(nonempty) <= 1:
        return list(nonempty[0][:limit]) if nonempty else []
    return sorted((c for p in nonempty for c in p), key=Candidate.order_key)[:limit]


class SliceStats(NamedTuple):
    """Exact partial sums of one partition (or a merged subtree)."""

    energy_fx: int
    """Sum of strengths in fixed point (population.FIXED_POINT_SCALE)."""
    active: int
    size: int


def merge_stats(parts: list[SliceStats]) -> SliceStats:
    return SliceStats(sum(p.energy_fx for p in parts), sum(p.active for p in parts),
                      sum(p.size for p in parts))


class Weakest(NamedTuple):
    """A rule's strength and gid: the replacement position a covering round takes (the
    weakest rule, ties to the lowest gid)."""

    strength: float
    gid: int


class CycleUp(NamedTuple):
    """A partition's (or subtree's) answer to one cycle's broadcast."""

    cycle: int
    candidates: Candidates
    stats: SliceStats
    """Statistics after applying the credit and GA operations carried by the broadcast."""
    weakest: Weakest | None = None
    """With covering on, from a partition that matched nothing: its weakest rule as it will
    be once this cycle's credit is applied (no rule wins when nothing matched anywhere, so
    that credit holds only the taxes); None when the partition matched something or cannot
    tell exactly.  When every partition sent one, a covering round needs no round trip."""


def merge_weakest(parts: list[Weakest | None]) -> Weakest | None:
    """The weakest of all, or None if any part has none (an associative, commutative min)."""
    if any(p is None for p in parts):
        return None
    return min((p for p in parts if p is not None), key=lambda w: (w.strength, w.gid))


def merge_ups(parts: list[CycleUp], limit: int) -> CycleUp:
    """Merge subtrees' answers: what an interior worker does before forwarding up."""
    return CycleUp(parts[0].cycle, merge_candidates([p.candidates for p in parts], limit),
                   merge_stats([p.stats for p in parts]),
                   merge_weakest([p.weakest for p in parts]))


class Credit(NamedTuple):
    """Strength changes of one cycle: bucket-brigade payments and reinforcement, by gid.

    Applying a Credit also levies the bid tax on the rules triggered in that cycle and the life
    tax on all rules; `winner` marks the rules whose payoff feeds their variance statistic.
    """

    cycle: int
    gid: list[int]
    delta: list[float]
    winner: list[bool]


class ChildSpec(NamedTuple):
    """One GA (or mutespec) child: where it goes and how to make it from its parents."""

    position_gid: int
    """The rule it overwrites."""
    child_gid: int
    parent_a: Rule
    parent_b: Rule
    crossover_point: int
    """0: no crossover (the child copies parent_a, before mutation)."""
    second: bool
    """False: the head of parent_a with the tail of parent_b; True: the other child."""
    mutate: bool
    strength: float
    mutespec_position: int
    """-1, or the symbol index (0..2k-1) that mutespec fixes to `mutespec_value`."""
    mutespec_value: int


class Children(NamedTuple):
    """A round's GA, mutespec and covering children as columns: `ChildSpec`'s fields, one
    row per child, the parents as u64[n, 5] rule rows (care1, value1, care2, value2,
    action).  A GA round at 10^6 rules makes 200,000 children; as Python objects they took
    seconds to build, send and read at every process, as arrays milliseconds."""

    position_gid: I64
    child_gid: I64
    parent_a: U64
    parent_b: U64
    crossover_point: I64
    second: BOOL
    mutate: BOOL
    strength: F64
    mutespec_position: I64
    mutespec_value: I64

    @property
    def size(self) -> int:
        """How many children (``len`` is the tuple's: its ten columns)."""
        return len(self.position_gid)

    @classmethod
    def of(cls, specs: Sequence[ChildSpec]) -> Children:
        """The columns of a few specs (a covering child, mutespec's pair, tests)."""
        if not specs:
            return NO_CHILDREN
        return cls(*(np.array(column, dtype=dtype) for column, dtype
                     in zip(zip(*specs, strict=True), _CHILD_DTYPES, strict=True)))

    def spec(self, i: int) -> ChildSpec:
        """Row ``i`` as a ChildSpec (one by one: mutespec children, tests)."""
        return ChildSpec(int(self.position_gid[i]), int(self.child_gid[i]),
                         Rule(*self.parent_a[i].tolist()), Rule(*self.parent_b[i].tolist()),
                         int(self.crossover_point[i]), bool(self.second[i]),
                         bool(self.mutate[i]), float(self.strength[i]),
                         int(self.mutespec_position[i]), int(self.mutespec_value[i]))

    def specs(self) -> list[ChildSpec]:
        return [self.spec(i) for i in range(self.size)]

    def take(self, index: np.ndarray) -> Children:
        return Children._make(column[index] for column in self)

    @staticmethod
    def concat(parts: Sequence[Children]) -> Children:
        return Children._make(np.concatenate(columns) for columns in zip(*parts, strict=True))


_CHILD_DTYPES = (np.int64, np.int64, np.uint64, np.uint64, np.int64, np.bool_, np.bool_,
                 np.float64, np.int64, np.int64)
NO_CHILDREN = Children._make(np.zeros((0, 5) if d is np.uint64 else 0, dtype=d)
                             for d in _CHILD_DTYPES)
"""A broadcast without children."""
for _column in NO_CHILDREN:
    _column.setflags(write=False)


class CycleDown(NamedTuple):
    """One cycle's broadcast: the message list, plus what to apply before matching it."""

    cycle: int
    messages: tuple[int, ...]
    credit: Credit | None
    children: Children


class Nominations(NamedTuple):
    """A partition's (or subtree's) GA nominations, all ordered for exact merging."""

    parent_gid: I64
    parent_key: F64
    """Efraimidis-Spirakis key log(u)/strength: the top keys are a weighted sample."""
    parent_strength: F64
    parent_rules: U64
    """u64[n, 5]: the parents' rules as rows (care1, value1, care2, value2, action)."""
    weak_gid: I64
    """Replacement positions: weakest first (strength asc, gid asc)."""
    weak_strength: F64
    variance_sum_fx: int
    variance_count: int
    max_variance: float
    max_variance_gid: int
    max_variance_rule: Rule | None
    max_variance_strength: float


class NominateRequest(NamedTuple):
    cycle: int
    credit: Credit | None
    parents: int
    weak: int
    variance: bool = True
    """Whether the variance statistics (for mutespec) are wanted; covering-only rounds skip
    them.  Computing them anyway changes no result."""
