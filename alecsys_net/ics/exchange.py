"""What the coordinator and the partitions of one classifier system exchange each cycle.

These are plain value types over small numpy arrays.  The in-process engine passes them by
reference; the distributed engine encodes them (codec) and sends them over the transport.  Every
merge here is associative and commutative (top-k with ties broken by global id, or exact integer
sums), so any reduction tree gives the same result (docs/design.md section 3).
"""

from __future__ import annotations

from typing import NamedTuple

from alecsys_net.ics.notation import Rule
from alecsys_net.ics.population import F64, I64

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
    variance: bool = True
    """Whether the variance statistics (for mutespec) are wanted; covering-only rounds skip
    them.  Computing them anyway changes no result."""
