"""What the coordinator and the partitions of one classifier system exchange each cycle.

These are plain value types over small numpy arrays.  The in-process engine passes them by
reference; the distributed engine encodes them (codec) and sends them over the transport.  Every
merge here is associative and commutative (top-k with ties broken by global id, or exact integer
sums), so any reduction tree gives the same result (DESIGN.md section 3).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from alecsys_net.notation import Rule
from alecsys_net.population import F64, I64, U64

NO_POSTER = -1
"""Poster id of a detector message: nobody is paid for it."""


class Candidates(NamedTuple):
    """Triggered rules competing in the auction, best first: effective bid desc, gid asc."""

    gid: I64
    eff_bid: F64
    bid: F64
    action: U64
    match1: U64
    """Bit j set iff condition 1 matched message j of the message list."""
    match2: U64

    @classmethod
    def empty(cls) -> Candidates:
        return cls(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.uint64),
                   np.zeros(0, np.uint64), np.zeros(0, np.uint64))

    def __len__(self) -> int:
        return int(self.gid.shape[0])

    def select(self, order: np.ndarray) -> Candidates:
        return Candidates(*(a[order] for a in self))


def top_candidates(c: Candidates, limit: int) -> Candidates:
    """The best `limit` by effective bid, ties broken by the smaller global id."""
    if len(c) == 0:
        return c
    order = np.lexsort((c.gid, -c.eff_bid))[:limit]
    return c.select(order)


def merge_candidates(parts: list[Candidates], limit: int) -> Candidates:
    parts = [p for p in parts if len(p)]
    if not parts:
        return Candidates.empty()
    if len(parts) == 1:
        return top_candidates(parts[0], limit)
    joined = Candidates(*(np.concatenate(cols) for cols in zip(*parts, strict=True)))
    return top_candidates(joined, limit)


class SliceStats(NamedTuple):
    """Exact partial sums of one partition (or a merged subtree)."""

    energy_fx: int
    """Sum of strengths in fixed point (population.FIXED_POINT_SCALE)."""
    active: int
    size: int


def merge_stats(parts: list[SliceStats]) -> SliceStats:
    return SliceStats(sum(p.energy_fx for p in parts), sum(p.active for p in parts),
                      sum(p.size for p in parts))


class CycleUp(NamedTuple):
    """A partition's (or subtree's) answer to one cycle's broadcast."""

    cycle: int
    candidates: Candidates
    stats: SliceStats
    """Statistics after applying the credit and GA operations carried by the broadcast."""


def merge_ups(parts: list[CycleUp], limit: int) -> CycleUp:
    return CycleUp(parts[0].cycle, merge_candidates([p.candidates for p in parts], limit),
                   merge_stats([p.stats for p in parts]))


class Credit(NamedTuple):
    """Strength changes of one cycle: bucket-brigade payments and reinforcement, by gid.

    Applying a Credit also levies the bid tax on the rules triggered in that cycle and the life
    tax on all rules; `winner` marks the rules whose payoff feeds their variance statistic.
    """

    cycle: int
    gid: I64
    delta: F64
    winner: np.ndarray

    @classmethod
    def none(cls, cycle: int) -> Credit:
        return cls(cycle, np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool))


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


class CycleDown(NamedTuple):
    """One cycle's broadcast: the message list, plus what to apply before matching it."""

    cycle: int
    messages: tuple[int, ...]
    credit: Credit | None
    children: tuple[ChildSpec, ...]


class Nominations(NamedTuple):
    """A partition's (or subtree's) GA nominations, all ordered for exact merging."""

    parent_gid: I64
    parent_key: F64
    """Efraimidis-Spirakis key log(u)/strength: the top keys are a weighted sample."""
    parent_strength: F64
    parent_rules: tuple[Rule, ...]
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
