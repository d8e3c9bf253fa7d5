"""One partition of a classifier population: the CFprocess.i of section 3.2.1.

The per-partition functions of a cycle live here, shared by the in-process engine (several
slices in one process) and by the worker processes (one slice each): apply the previous cycle's
credit and GA children, match the message list, bid, and nominate for the GA.  Nothing here
depends on which other rules exist or where they live.
"""

from __future__ import annotations

import numpy as np

from alecsys_net.ics import rng
from alecsys_net.ics.exchange import (
    STANDBY_PENALTY,
    Candidate,
    Candidates,
    Children,
    Credit,
    CycleDown,
    CycleUp,
    NominateRequest,
    Nominations,
    SliceStats,
    Weakest,
)
from alecsys_net.ics.genetic import make_children, mutation_draws, nominate, smallest_first
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import FIXED_POINT_SCALE, Population


class CFSlice:
    """A slice of CF and the little state a partition keeps between messages."""

    def __init__(self, params: ICSParams, seed: int, population: Population) -> None:
        self.params = params
        self.seed = seed
        self.pop = population
        self.row_of: dict[int, int] = {int(g): i for i, g in enumerate(population.gid)}
        self.bid_scale = params.c_bid * (params.b1 + params.b2 * population.specificity())
        self.salt = rng.id_salt(population.gid)
        self.triggered = np.zeros(0, dtype=np.intp)
        """Rows triggered by the last match: the bidders that pay the bid tax."""
        self._match_cache: dict[tuple[int, ...], tuple[int, np.ndarray]] = {}
        """Message list -> (generation it was matched at, matching rows)."""
        self._word = _narrowest_word(params.k)
        self._conditions = tuple(a.astype(self._word) for a in self._population_conditions())
        """care1, value1, care2, value2 in the narrowest unsigned type that holds k bits:
        matching reads a quarter of the memory of the population's 64-bit words (5x faster
        at 10^6 rules and k = 9); kept equal to them by `apply_children`."""
        self._generation = 0
        """Children applied so far: each GA or covering round changes a few rows."""
        self._changed: list[np.ndarray] = []
        """Rows rewritten by generations `_log_base` + 1, ..., `_generation`."""
        self._log_base = 0
        self._changed_memo: tuple[int, int, np.ndarray | None] | None = None
        """The last `_changed_since` answer: (since, at generation, rows)."""
        self._low = np.zeros(len(population), dtype=bool)
        """Rows whose strength is <= `_low_bound` (the weak pool, see `weak_pool`)."""
        self._low_bound = -np.inf
        self._low_count = 0
        self._pool = np.zeros(0, dtype=np.intp)
        """Every row of `_low` (in no order), and rows that left it since the last
        `weak_pool` (filtered out there); rows that joined since are in `_joined`."""
        self._nominations = 0
        """Nominations since the pool was last rebuilt."""
        self._listed = np.zeros(len(population), dtype=bool)
        """Whether a row is in `_pool` or `_joined` (so that none is listed twice)."""
        self._joined: list[np.ndarray] = []
        self._pool_stale = False
        """`_low` was recomputed for every row (the life tax) since `_pool` was listed: the
        pool, its count and `_listed` are listed from `_low` when a nomination needs them, not
        in every taxed cycle (an O(rules) pass that most cycles never use)."""
        self._scratch = np.empty(min(len(population), _TAX_CHUNK))
        """A buffer for one chunk's fixed-point strengths (no allocation per cycle)."""
        self.n_active = int(np.count_nonzero(population.active))
        """The size of the active set, kept up to date (no O(rules) count per cycle)."""
        self.fixed = self._fixed(population.strength)
        """Each rule's strength in fixed point: the energy is their exact sum."""
        self.energy_fx = int(self.fixed.sum())

    # -- one cycle -------------------------------------------------------------------------
    def handle_cycle(self, down: CycleDown) -> CycleUp:
        """Apply what the broadcast carries, then match its message list (one round trip)."""
        if down.credit is not None:
            self.apply_credit(down.credit)
        if down.children.size:
            self.apply_children(down.children, down.cycle)
        stats = self.stats()
        if not down.messages:  # a flush: apply pending credit and children, match nothing
            self.triggered = np.zeros(0, dtype=np.intp)
            return CycleUp(down.cycle, [], stats)
        candidates = self.match(down.messages, down.cycle)
        if candidates or not self.params.cover:
            return CycleUp(down.cycle, candidates, stats)
        return CycleUp(down.cycle, candidates, stats, self.weakest_after_taxes())

    def weakest_after_taxes(self) -> Weakest | None:
        """This slice's weakest rule once the cycle's credit is applied, given that the credit
        holds no payment (nothing matched here, so no rule here bid or pays the bid tax):
        every strength times (1 - life tax), which keeps their order.  None when a rule
        outside the weak pool could tie with it after the rounding of that product (then
        the coordinator asks in a nomination round, as before)."""
        pop = self.pop
        if not len(pop):
            return None
        pool = self.weak_pool(1)
        strength = pop.strength[pool]
        factor = 1.0 - self.params.life_tax
        if self.params.life_tax:
            strength = strength * factor  # the very products `apply_credit` will make
        best = int(smallest_first(strength, pop.gid[pool], 1)[0])
        value = float(strength[best])
        # a row outside the pool is above the bound, so its product is >= the bound's
        if self.params.life_tax and not value < self._low_bound * factor:
            return None
        return Weakest(value, int(pop.gid[pool[best]]))

    def handle_nominate(self, request: NominateRequest) -> Nominations:
        if request.credit is not None:
            self.apply_credit(request.credit)
        return nominate(self.pop, self.seed, request.cycle, request.parents, request.weak,
                        request.variance, self.weak_pool(request.weak))

    def weak_pool(self, weak: int) -> np.ndarray:
        """Every row at or below `_low_bound`, at least `weak` of them, in no order: the
        weakest rules are among them (ties included), so nomination need not look at all the
        strengths.  Kept up to date as strengths change, so a nomination costs O(pool), not
        O(rules) (at 10^6 rules a scan of the mask was most of a covering round).  A pool
        grown past `_WEAK_POOL_GROWTH` times its size is rebuilt too, at most every
        `_WEAK_POOL_GROWTH` nominations (a rebuild is O(rules), and it may not shrink it)."""
        if self._pool_stale:
            self._list_pool()
        self._nominations += 1
        grown = (self._low_count > _WEAK_POOL_GROWTH * _WEAK_POOL_SIZE
                 and self._nominations >= _WEAK_POOL_GROWTH)
        if self._low_count < weak or grown:
            self._rebuild_pool(weak)
            return self._pool
        pool = np.concatenate([self._pool, *self._joined]) if self._joined else self._pool
        self._joined.clear()
        if pool.size != self._low_count:  # some rows left the pool
            low = self._low[pool]
            self._listed[pool[~low]] = False
            pool = pool[low]
        self._pool = pool
        return pool

    def _rebuild_pool(self, weak: int) -> None:
        """A new bound with about `_WEAK_POOL_SIZE` rows at or below it.  When many rules tie
        at the size-th smallest strength (rules taxed the same number of times share one),
        the bound goes just below the tie if an eighth of the size is still under it:
        otherwise the pool would take every tied row (a tenth of 10^6 rules was seen)."""
        strength = self.pop.strength
        size = min(len(strength), max(4 * weak + 64, _WEAK_POOL_SIZE))
        bound = float(np.partition(strength, size - 1)[size - 1])
        below = strength[strength < bound]
        if below.size >= max(weak, size // 8) and below.size * 2 < int(
                np.count_nonzero(strength <= bound)):
            bound = float(below.max())
        self._low_bound = bound
        np.less_equal(strength, bound, out=self._low)
        self._list_pool()
        self._nominations = 0

    def _list_pool(self) -> None:
        """`_pool` from the `_low` mask (O(rules))."""
        self._pool = np.flatnonzero(self._low)
        self._low_count = int(self._pool.size)
        self._listed[:] = self._low
        self._joined.clear()
        self._pool_stale = False

    def stats(self) -> SliceStats:
        return SliceStats(self.energy_fx, self.n_active, len(self.pop))

    def bookkeeping_mismatches(self) -> list[str]:
        """The incrementally kept quantities (active count, weak pool, energy, cached
        matches) that differ from a recomputation over every rule: none, unless a bug."""
        pop, wrong = self.pop, []
        if self._pool_stale:
            self._list_pool()
        if self.n_active != int(np.count_nonzero(pop.active)):
            wrong.append("active count")
        listed = np.concatenate([self._pool, *self._joined])
        pool = np.sort(listed[self._low[listed]])
        if (self._low_count != int(np.count_nonzero(self._low))
                or not np.array_equal(self._low, pop.strength <= self._low_bound)
                or not np.array_equal(pool, np.flatnonzero(self._low))
                or np.unique(listed).size != listed.size
                or not np.array_equal(np.sort(listed), np.flatnonzero(self._listed))):
            wrong.append("weak pool")
        if self.energy_fx != int(self._fixed(pop.strength).sum()):
            wrong.append("energy")
        if not all(np.array_equal(narrow, wide) for narrow, wide in
                   zip(self._conditions, self._population_conditions(), strict=True)):
            wrong.append("narrow conditions")
        for messages in list(self._match_cache)[:8]:
            ml = [np.uint64(m) for m in messages]
            if not np.array_equal(self.matching_rows(messages, ml), self.hits(ml).nonzero()[0]):
                wrong.append(f"matches of {messages}")
        return wrong

    def _population_conditions(self) -> tuple[np.ndarray, ...]:
        pop = self.pop
        return pop.care1, pop.value1, pop.care2, pop.value2

    # -- performance system ----------------------------------------------------------------
    def match(self, messages: tuple[int, ...], cycle: int) -> Candidates:
        """Trigger active rules whose both conditions are matched by some message; bid with
        noise keyed by (cycle, gid); return this slice's top-L candidates, best first.

        Inactive matching rules stand by: they bid only while fewer than L active rules match
        here, and rank below every active rule (their effective bid is lowered by
        STANDBY_PENALTY), so they win only the auction slots no active rule of the whole
        classifier system wants, the same for any partitioning (docs/engine.md)."""
        pop = self.pop
        ml = [np.uint64(m) for m in messages]
        matching = self.matching_rows(messages, ml)
        rows = matching[pop.active[matching]] if matching.size else matching
        self.triggered = rows  # standing-by rules pay no bid tax: whether they bid at all
        # depends on the partitioning; the winners among them pay their bid as any winner
        if rows.size < self.params.message_list and matching.size > rows.size:
            rows = np.concatenate([rows, matching[~pop.active[matching]]])
        if rows.size == 0:
            return []
        key = rng.base_key(self.seed, rng.Stream.BID_NOISE, cycle)
        if rows.size <= _SCALAR_BIDS_UP_TO:
            best = self._bid_scalar(rows, key)
        else:
            best = self._bid_vector(rows, key)
        action = pop.action
        if len(ml) == 1:  # every candidate matched the only message (with both conditions)
            return [Candidate(eff, gid, bid, action.item(row), 1) for eff, gid, bid, row in best]
        return [Candidate(eff, gid, bid, action.item(row), self._matched(ml, row))
                for eff, gid, bid, row in best]

    def _bid_vector(self, rows: np.ndarray, key: int) -> list[tuple[float, int, float, int]]:
        """(eff bid, gid, bid, row) of this slice's top L, vectorised (large trigger sets)."""
        pop = self.pop
        gid = pop.gid[rows]
        bid = self.bid_scale[rows] * pop.strength[rows]
        eff = bid + self.params.bid_noise * rng.normal_salted(key, self.salt[rows])
        eff = np.where(pop.active[rows], eff, eff - STANDBY_PENALTY)
        keep = _top_rows(eff, gid, self.params.message_list)
        return list(zip(eff[keep].tolist(), gid[keep].tolist(), bid[keep].tolist(),
                        rows[keep].tolist(), strict=True))

    def _bid_scalar(self, rows: np.ndarray, key: int) -> list[tuple[float, int, float, int]]:
        """The same numbers as `_bid_vector`, in Python floats: cheaper for a few rules."""
        pop = self.pop
        sigma = self.params.bid_noise
        entries = []
        for r, scale, strength, noise, gid, active in zip(
                rows.tolist(), self.bid_scale[rows].tolist(), pop.strength[rows].tolist(),
                rng.normal_salted_scalars(key, self.salt[rows].tolist()),
                pop.gid[rows].tolist(), pop.active[rows].tolist(), strict=True):
            bid = scale * strength
            eff = bid + sigma * noise
            if not active:
                eff -= STANDBY_PENALTY
            entries.append((eff, gid, bid, r))
        entries.sort(key=_best_first)
        return entries[: self.params.message_list]

    def matching_rows(self, messages: tuple[int, ...], ml: list[np.uint64]) -> np.ndarray:
        """Rows whose both conditions are matched by some message, active or not, ascending.

        Cached per message list: with short messages the same lists recur all the time, and
        the active filter is applied afterwards.  When GA or covering children have rewritten
        rows since an entry was made, only those rows are matched again (a covering round
        changes one row of 10^6: re-matching them all was most of a cycle's work)."""
        cached = self._match_cache.get(messages)
        if cached is not None and cached[0] == self._generation:
            return cached[1]
        changed = None if cached is None else self._changed_since(cached[0])
        if cached is None or changed is None:
            rows = self.hits(ml).nonzero()[0]
        else:
            kept = cached[1][~np.isin(cached[1], changed, assume_unique=True)]
            rows = np.sort(np.concatenate([kept, changed[self.hits(ml, changed)]]))
        if cached is None and len(self._match_cache) >= _MATCH_CACHE_SIZE:
            self._match_cache.clear()
        self._match_cache[messages] = (self._generation, rows)
        return rows

    def hits(self, ml: list[np.uint64], rows: np.ndarray | None = None) -> np.ndarray:
        """Whether both conditions of each rule (of `rows`, or all) match some message."""
        c1, v1, c2, v2 = self._conditions
        if rows is not None:
            c1, v1, c2, v2 = c1[rows], v1[rows], c2[rows], v2[rows]
        word, mask = self._word, (1 << self.params.k) - 1  # no care mask has bits above k
        messages = [word(int(m) & mask) for m in ml]
        hit1 = ((messages[0] ^ v1) & c1) == 0
        hit2 = ((messages[0] ^ v2) & c2) == 0
        for m in messages[1:]:
            hit1 |= ((m ^ v1) & c1) == 0
            hit2 |= ((m ^ v2) & c2) == 0
        return hit1 & hit2

    def _changed_since(self, generation: int) -> np.ndarray | None:
        """Distinct rows rewritten after `generation`, or None when matching all is cheaper
        (or the log no longer reaches back that far)."""
        if generation < self._log_base:
            return None
        memo = self._changed_memo
        if memo is not None and memo[:2] == (generation, self._generation):
            return memo[2]  # the cached lists made at one generation all ask the same
        logs = self._changed[generation - self._log_base:]
        if sum(log.size for log in logs) * 8 > len(self.pop):  # a GA round: no np.unique of
            changed = None  # its 20 % of the rows, when the answer can only be "match all"
        else:
            rows = np.unique(np.concatenate(logs))
            changed = None if rows.size * 8 > len(self.pop) else rows
        self._changed_memo = (generation, self._generation, changed)
        return changed

    def _log_children(self, rows: np.ndarray) -> None:
        """Record the rows a generation of children rewrote; keep the log short."""
        self._generation += 1
        self._changed.append(rows)
        if len(self._changed) > _CHANGE_LOG_SIZE:
            drop = len(self._changed) // 2
            del self._changed[:drop]
            self._log_base += drop

    def _matched(self, ml: list[np.uint64], row: int) -> int:
        """Bit j set iff message j matched one of the rule's conditions (for payments)."""
        pop = self.pop
        c1, v1 = pop.care1.item(row), pop.value1.item(row)
        c2, v2 = pop.care2.item(row), pop.value2.item(row)
        bits = 0
        for j, m in enumerate(int(x) for x in ml):
            if ((m ^ v1) & c1) == 0 or ((m ^ v2) & c2) == 0:
                bits |= 1 << j
        return bits

    # -- credit ----------------------------------------------------------------------------
    def apply_credit(self, credit: Credit) -> None:
        """Payments and reinforcement by gid, then the bid tax on last cycle's bidders and the
        life tax on all; keeps energy, variance statistics and the active set up to date."""
        pop, p = self.pop, self.params
        row_of = self.row_of
        strength = pop.strength
        touched = []
        for gid, delta, winner in zip(credit.gid, credit.delta, credit.winner, strict=True):
            row = row_of.get(gid)
            if row is None:
                continue
            strength[row] += delta
            touched.append(row)
            if winner:
                self._welford(row, delta)
        taxed = self.triggered if p.bid_tax else self.triggered[:0]
        if p.life_tax:
            if taxed.size:
                strength[taxed] *= 1.0 - p.bid_tax
            self._all_strengths_changed(1.0 - p.life_tax)  # O(rules), docs/distributed.md
        elif taxed.size + len(touched) <= _SCALAR_BIDS_UP_TO:
            factor = 1.0 - p.bid_tax
            for row in taxed.tolist():
                strength[row] = strength.item(row) * factor
            self._strength_changed_scalar(touched + taxed.tolist())
        else:  # two passes, each over distinct rows: no np.unique on the hot path
            self._strength_changed(np.array(touched, np.intp))
            if taxed.size:
                strength[taxed] *= 1.0 - p.bid_tax
                self._strength_changed(taxed)

    def _all_strengths_changed(self, factor: float | None = None) -> None:
        """`_strength_changed` for every row, after multiplying every strength by ``factor``
        (the life tax).  One pass of chunks small enough to stay in a core's cache: at 10^6
        rules whole-array passes are memory-bound (docs/distributed.md).  The weak pool is
        listed only when next needed."""
        pop, n = self.pop, len(self.pop)
        if n <= _TAX_CHUNK:
            self.energy_fx, self.n_active = self._rescan_chunk(
                pop.strength, self.fixed, pop.active, self._low, factor)
        else:
            self.energy_fx = self.n_active = 0
            for start in range(0, n, _TAX_CHUNK):
                part = slice(start, start + _TAX_CHUNK)
                energy, active = self._rescan_chunk(pop.strength[part], self.fixed[part],
                                                    pop.active[part], self._low[part], factor)
                self.energy_fx += energy
                self.n_active += active
        self._pool_stale = True

    def _rescan_chunk(self, strength: np.ndarray, fixed: np.ndarray, active: np.ndarray,
                      low: np.ndarray, factor: float | None) -> tuple[int, int]:
        """One chunk of `_all_strengths_changed`: its energy and active count."""
        if factor is not None:
            strength *= factor
        buf = self._scratch[:len(strength)]
        np.multiply(strength, FIXED_POINT_SCALE, out=buf)
        np.rint(buf, out=fixed, casting="unsafe")  # `_fixed`'s integers
        np.greater_equal(strength, self.params.active_threshold, out=active)
        np.less_equal(strength, self._low_bound, out=low)
        return int(fixed.sum()), int(np.count_nonzero(active))

    def _strength_changed(self, rows: np.ndarray) -> None:
        """Update the exact energy and the active set for the (distinct) rows whose strength
        changed."""
        pop = self.pop
        if rows.size == len(pop):
            self._all_strengths_changed()
            return
        if rows.size * 4 > len(pop):
            self.fixed = self._fixed(pop.strength)
            self.energy_fx = int(self.fixed.sum())
        else:
            new = self._fixed(pop.strength[rows])
            self.energy_fx += int((new - self.fixed[rows]).sum())
            self.fixed[rows] = new
        now = pop.strength[rows] >= self.params.active_threshold
        self.n_active += int(np.count_nonzero(now)) - int(np.count_nonzero(pop.active[rows]))
        pop.active[rows] = now
        low = pop.strength[rows] <= self._low_bound
        if not self._pool_stale:  # a stale pool is listed from `_low` alone
            was = self._low[rows]
            self._low_count += int(np.count_nonzero(low)) - int(np.count_nonzero(was))
            joined = rows[low & ~was]
            joined = joined[~self._listed[joined]]
            if joined.size:
                self._joined.append(joined)
                self._listed[joined] = True
        self._low[rows] = low

    def _strength_changed_scalar(self, rows: list[int]) -> None:
        """`_strength_changed` for a few rows, in Python numbers (same results: round() and
        np.rint both round half to even)."""
        strength, fixed, active = self.pop.strength, self.fixed, self.pop.active
        threshold = self.params.active_threshold
        stale = self._pool_stale
        for row in set(rows):
            value = strength.item(row)
            new = round(value * FIXED_POINT_SCALE)
            self.energy_fx += new - fixed.item(row)
            fixed[row] = new
            now = value >= threshold
            self.n_active += int(now) - int(active.item(row))
            active[row] = now
            low = value <= self._low_bound
            if not stale:
                was = self._low.item(row)
                self._low_count += int(low) - int(was)
                if low and not was and not self._listed.item(row):
                    self._joined.append(np.array([row], dtype=np.intp))
                    self._listed[row] = True
            self._low[row] = low

    def _welford(self, row: int, payoff: float) -> None:
        """Running variance of the payoffs a rule receives as a winner (for mutespec)."""
        pop = self.pop
        pop.wins[row] += 1
        n = int(pop.var_n[row]) + 1
        pop.var_n[row] = n
        mean = float(pop.var_mean[row])
        diff = payoff - mean
        mean += diff / n
        pop.var_mean[row] = mean
        pop.var_m2[row] += diff * (payoff - mean)

    @staticmethod
    def _fixed(values: np.ndarray) -> np.ndarray:
        return np.rint(values * FIXED_POINT_SCALE).astype(np.int64)

    # -- GA --------------------------------------------------------------------------------
    def apply_children(self, children: Children, cycle: int) -> None:
        """GA step 5: overwrite the replaced positions this slice holds with new rules."""
        row_of = self.row_of
        # the positions this slice holds (a GA round's broadcast holds every partition's);
        # np.isin passes over every gid of the slice, so a few children ask the dict instead
        here = (np.isin(children.position_gid, self.pop.gid) if children.size > 64 else
                np.array([gid in row_of for gid in children.position_gid.tolist()], dtype=bool))
        if not here.any():
            return
        mine = children if here.all() else children.take(here)
        rows = np.fromiter(map(row_of.pop, mine.position_gid.tolist()), dtype=np.intp,
                           count=mine.size)  # their gids leave row_of now
        pop, p = self.pop, self.params
        if mine.mutate.any():
            draws = mutation_draws(self.seed, cycle, mine.child_gid, p.k)
        else:  # covering or mutespec children only: nothing to draw
            draws = np.zeros((mine.size, 6 * p.k))
        gids = mine.child_gid
        pop.care1[rows], pop.value1[rows], pop.care2[rows], pop.value2[rows], pop.action[rows] = \
            make_children(mine, p, draws)
        pop.gid[rows] = gids
        pop.strength[rows] = mine.strength
        row_of.update(zip(gids.tolist(), rows.tolist(), strict=True))
        for narrow, wide in zip(self._conditions, self._population_conditions(), strict=True):
            narrow[rows] = wide[rows]
        for name in ("wins", "var_n", "var_mean", "var_m2"):
            getattr(pop, name)[rows] = 0
        pop.birth[rows] = cycle
        self.salt[rows] = rng.id_salt(pop.gid[rows])
        self.bid_scale[rows] = p.c_bid * (p.b1 + p.b2 * pop.specificity(rows))
        self._strength_changed(rows)
        self.triggered = np.zeros(0, dtype=np.intp)
        self._log_children(rows)


_MATCH_CACHE_SIZE = 4096
_CHANGE_LOG_SIZE = 256
"""Generations of children remembered for patching cached matches."""
_WEAK_POOL_SIZE = 1024
"""Rows kept in the weak pool after a rebuild (rebuilt when fewer than asked for remain)."""
_WEAK_POOL_GROWTH = 16
"""A pool this many times `_WEAK_POOL_SIZE` is rebuilt too: rules drift under its bound as
they pay taxes, and a nomination costs O(pool)."""
_TAX_CHUNK = 65536
"""Rows per chunk of the whole-population pass (512 KB of float64: fits a core's L2)."""
_SCALAR_BIDS_UP_TO = 48
"""Trigger sets up to this size are bid in Python floats (numpy's per-call cost dominates)."""


def _narrowest_word(bits: int) -> type[np.unsignedinteger]:
    """The smallest unsigned numpy integer type with at least ``bits`` bits."""
    return next(t for t in (np.uint8, np.uint16, np.uint32, np.uint64)
                if np.iinfo(t).bits >= bits)


def _best_first(entry: tuple[float, int, float, int]) -> tuple[float, int]:
    return (-entry[0], entry[1])


def _top_rows(eff: np.ndarray, gid: np.ndarray, limit: int) -> np.ndarray:
    """Indices of the `limit` best (eff desc, gid asc), best first, without a full sort."""
    if limit == 1:
        if eff.size == 1:
            return np.zeros(1, dtype=np.intp)
        best = int(np.argmax(eff))
        ties = np.flatnonzero(eff == eff[best])
        if ties.size > 1:
            best = int(ties[np.argmin(gid[ties])])
        return np.array([best], dtype=np.intp)
    if eff.size > 4 * limit + 16:
        threshold = np.partition(eff, eff.size - limit)[eff.size - limit]
        pool = np.flatnonzero(eff >= threshold)
    else:
        pool = np.arange(eff.size)
    return pool[np.lexsort((gid[pool], -eff[pool]))[:limit]]
