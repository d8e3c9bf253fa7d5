"""One partition of a classifier population: the CFprocess.i of section 3.2.1.

The per-partition functions of a cycle live here, shared by the in-process engine (several
slices in one process) and by the worker processes (one slice each): apply the previous cycle's
credit and GA children, match the message list, bid, and nominate for the GA.  Nothing here
depends on which other rules exist or where they live.
"""

from __future__ import annotations

import numpy as np

from alecsys_net import rng
from alecsys_net.exchange import (
    Candidates,
    ChildSpec,
    Credit,
    CycleDown,
    CycleUp,
    Nominations,
    NominateRequest,
    SliceStats,
    top_candidates,
)
from alecsys_net.genetic import make_child, nominate
from alecsys_net.params import ICSParams
from alecsys_net.population import FIXED_POINT_SCALE, Population


class CFSlice:
    """A slice of CF and the little state a partition keeps between messages."""

    def __init__(self, params: ICSParams, seed: int, population: Population) -> None:
        self.params = params
        self.seed = seed
        self.pop = population
        self.row_of: dict[int, int] = {int(g): i for i, g in enumerate(population.gid)}
        self.bid_scale = params.c_bid * (params.b1 + params.b2 * population.specificity())
        self.triggered = np.zeros(0, dtype=np.intp)
        """Rows triggered by the last match: the bidders that pay the bid tax."""
        self.energy_fx = int(self._fixed(population.strength).sum())

    # -- one cycle -------------------------------------------------------------------------
    def handle_cycle(self, down: CycleDown) -> CycleUp:
        """Apply what the broadcast carries, then match its message list (one round trip)."""
        if down.credit is not None:
            self.apply_credit(down.credit)
        if down.children:
            self.apply_children(down.children, down.cycle)
        stats = self.stats()
        if not down.messages:  # a flush: apply pending credit and children, match nothing
            self.triggered = np.zeros(0, dtype=np.intp)
            return CycleUp(down.cycle, Candidates.empty(), stats)
        return CycleUp(down.cycle, self.match(down.messages, down.cycle), stats)

    def handle_nominate(self, request: NominateRequest) -> Nominations:
        if request.credit is not None:
            self.apply_credit(request.credit)
        return nominate(self.pop, self.seed, request.cycle, request.parents, request.weak)

    def stats(self) -> SliceStats:
        return SliceStats(self.energy_fx, int(np.count_nonzero(self.pop.active)), len(self.pop))

    # -- performance system ----------------------------------------------------------------
    def match(self, messages: tuple[int, ...], cycle: int) -> Candidates:
        """Trigger active rules whose both conditions are matched by some message; bid with
        noise keyed by (cycle, gid); return this slice's top-L candidates."""
        pop = self.pop
        ml = [np.uint64(m) for m in messages]
        hit1 = ((ml[0] ^ pop.value1) & pop.care1) == 0
        hit2 = ((ml[0] ^ pop.value2) & pop.care2) == 0
        for m in ml[1:]:
            hit1 |= ((m ^ pop.value1) & pop.care1) == 0
            hit2 |= ((m ^ pop.value2) & pop.care2) == 0
        rows = np.flatnonzero(hit1 & hit2 & pop.active)
        self.triggered = rows
        if rows.size == 0:
            return Candidates.empty()
        gid = pop.gid[rows]
        bid = self.bid_scale[rows] * pop.strength[rows]
        key = rng.base_key(self.seed, rng.Stream.BID_NOISE, cycle)
        eff = bid + self.params.bid_noise * rng.normal(key, gid)
        limit = self.params.message_list
        if rows.size > limit:
            keep = _top_rows(eff, gid, limit)
            rows, gid, bid, eff = rows[keep], gid[keep], bid[keep], eff[keep]
        return top_candidates(Candidates(gid, eff, bid, pop.action[rows],
                                         *self._match_masks(ml, rows)), limit)

    def _match_masks(self, ml: list[np.uint64], rows: np.ndarray) -> tuple[np.ndarray, ...]:
        pop = self.pop
        m1 = np.zeros(rows.size, np.uint64)
        m2 = np.zeros(rows.size, np.uint64)
        c1, v1, c2, v2 = pop.care1[rows], pop.value1[rows], pop.care2[rows], pop.value2[rows]
        for j, m in enumerate(ml):
            bit = np.uint64(1 << j)
            m1 |= np.where(((m ^ v1) & c1) == 0, bit, np.uint64(0))
            m2 |= np.where(((m ^ v2) & c2) == 0, bit, np.uint64(0))
        return m1, m2

    # -- credit ----------------------------------------------------------------------------
    def apply_credit(self, credit: Credit) -> None:
        """Payments and reinforcement by gid, then the bid tax on last cycle's bidders and the
        life tax on all; keeps energy, variance statistics and the active set up to date."""
        pop, p = self.pop, self.params
        found = [(self.row_of[int(g)], i) for i, g in enumerate(credit.gid)
                 if int(g) in self.row_of]
        if found:
            rows = np.array([r for r, _ in found], dtype=np.intp)
            which = np.array([i for _, i in found], dtype=np.intp)
            delta = credit.delta[which]
            self._change(rows, pop.strength[rows] + delta)
            winners = credit.winner[which]
            if np.any(winners):
                self._welford(rows[winners], delta[winners])
        if p.bid_tax and self.triggered.size:
            rows = self.triggered
            self._change(rows, pop.strength[rows] - p.bid_tax * pop.strength[rows])
        if p.life_tax:
            self._change(np.arange(len(pop)), pop.strength - p.life_tax * pop.strength)

    def _change(self, rows: np.ndarray, new_strength: np.ndarray) -> None:
        pop = self.pop
        before = self._fixed(pop.strength[rows]).sum()
        pop.strength[rows] = new_strength
        self.energy_fx += int(self._fixed(new_strength).sum() - before)
        pop.active[rows] &= new_strength >= self.params.active_threshold

    def _welford(self, rows: np.ndarray, payoff: np.ndarray) -> None:
        pop = self.pop
        pop.wins[rows] += 1
        pop.var_n[rows] += 1
        diff = payoff - pop.var_mean[rows]
        pop.var_mean[rows] += diff / pop.var_n[rows]
        pop.var_m2[rows] += diff * (payoff - pop.var_mean[rows])

    @staticmethod
    def _fixed(values: np.ndarray) -> np.ndarray:
        return np.rint(values * FIXED_POINT_SCALE).astype(np.int64)

    # -- GA --------------------------------------------------------------------------------
    def apply_children(self, children: tuple[ChildSpec, ...], cycle: int) -> None:
        """GA step 5: overwrite the replaced positions this slice holds with new rules."""
        pop = self.pop
        for spec in children:
            row = self.row_of.pop(spec.position_gid, None)
            if row is None:
                continue
            rule = make_child(spec, self.params, self.seed, cycle)
            pop.care1[row], pop.value1[row] = rule.care1, rule.value1
            pop.care2[row], pop.value2[row] = rule.care2, rule.value2
            pop.action[row] = rule.action
            pop.gid[row] = spec.child_gid
            pop.active[row] = True
            pop.wins[row] = pop.var_n[row] = 0
            pop.var_mean[row] = pop.var_m2[row] = 0.0
            pop.birth[row] = cycle
            rows = np.array([row], dtype=np.intp)
            self._change(rows, np.array([spec.strength]))
            pop.active[row] = spec.strength >= self.params.active_threshold
            self.bid_scale[row] = self.params.c_bid * (
                self.params.b1 + self.params.b2 * float(pop.specificity(rows)[0]))
            self.row_of[spec.child_gid] = row
        self.triggered = np.zeros(0, dtype=np.intp)


def _top_rows(eff: np.ndarray, gid: np.ndarray, limit: int) -> np.ndarray:
    """Indices of the `limit` best (eff desc, gid asc) without sorting everything."""
    if eff.size > 4 * limit + 16:
        threshold = np.partition(eff, eff.size - limit)[eff.size - limit]
        pool = np.flatnonzero(eff >= threshold)
    else:
        pool = np.arange(eff.size)
    return pool[np.lexsort((gid[pool], -eff[pool]))[:limit]]
