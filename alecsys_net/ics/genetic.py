"""The GA and mutespec: selection by keys, pairing, crossover at a COP, mutation (section 3.1,
3.2.1 'The rule discovery system').

Selection is a hierarchical auction: every partition nominates its best keys and its weakest
rules, the merge keeps the global best, so the outcome is the same for any partitioning.
Children are made by `make_child` from their parents' copies, where the child's position lives;
every random draw is keyed by the child's fresh global id.
"""

from __future__ import annotations

import numpy as np

from alecsys_net.ics import rng
from alecsys_net.ics.exchange import Children, ChildSpec, Nominations
from alecsys_net.ics.notation import Rule
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import F64, I64, Population, fixed_point_sum, from_fixed_point

DONT_CARE = 2
"""Symbol code of '#' in a rule's symbol vector (0 and 1 stand for themselves)."""


def rule_symbols(rule: Rule, k: int) -> list[int]:
    """The rule as 3k symbols (cond1, cond2, action), MSB first; '#' is DONT_CARE."""
    out: list[int] = []
    for care, value in ((rule.care1, rule.value1), (rule.care2, rule.value2)):
        for bit in range(k - 1, -1, -1):
            out.append((value >> bit) & 1 if (care >> bit) & 1 else DONT_CARE)
    out.extend((rule.action >> bit) & 1 for bit in range(k - 1, -1, -1))
    return out


def symbols_rule(symbols: list[int], k: int) -> Rule:
    masks: list[int] = []
    for start in (0, k):
        care = value = 0
        for s in symbols[start:start + k]:
            care = (care << 1) | (s != DONT_CARE)
            value = (value << 1) | (s == 1)
        masks.extend((care, value))
    action = 0
    for s in symbols[2 * k:]:
        action = (action << 1) | s
    return Rule(masks[0], masks[1], masks[2], masks[3], action)


def _top_bits(count: int, k: int) -> int:
    """Mask of the first `count` symbols (most significant bits) of a k-bit field."""
    count = max(0, min(count, k))
    return ((1 << count) - 1) << (k - count)


def crossover(a: Rule, b: Rule, point: int, k: int) -> tuple[Rule, Rule]:
    """One-point crossover over the 3k-symbol strings (cond1, cond2, action): symbols before
    `point` come from one parent, the rest from the other.  Done on the bit masks."""
    heads = (_top_bits(point, k), _top_bits(point - k, k), _top_bits(point - 2 * k, k))
    field_heads = (heads[0], heads[0], heads[1], heads[1], heads[2])
    full = (1 << k) - 1
    first = Rule(*((x & h) | (y & (full ^ h)) for x, y, h in zip(a, b, field_heads, strict=True)))
    other = Rule(*((y & h) | (x & (full ^ h)) for x, y, h in zip(a, b, field_heads, strict=True)))
    return first, other


def mutation_draws(seed: int, cycle: int, child_gids: list[int] | I64, k: int) -> np.ndarray:
    """(children, 6k) uniforms: columns 0..3k-1 decide whether a symbol mutates, 3k..6k-1 what
    it becomes.  Row i depends only on child i's gid, so batching changes nothing."""
    key = rng.base_key(seed, rng.Stream.MUTATION, cycle)
    return rng.uniform_grid(key, np.array(child_gids, dtype=np.int64), 6 * k)


def mutate(rule: Rule, p_mutation: float, draws: np.ndarray, k: int) -> Rule:
    """Per-symbol mutation: a condition symbol becomes one of the other two symbols, an action
    bit flips."""
    hits = np.flatnonzero(draws[: 3 * k] <= p_mutation).tolist()
    if not hits:
        return rule
    symbols = rule_symbols(rule, k)
    for i in hits:
        if i < 2 * k:
            others = [s for s in (0, 1, DONT_CARE) if s != symbols[i]]
            symbols[i] = others[int(draws[3 * k + i] <= 0.5)]
        else:
            symbols[i] ^= 1
    return symbols_rule(symbols, k)


def make_child(spec: ChildSpec, params: ICSParams, draws: np.ndarray) -> Rule:
    """The child described by `spec`, given its row of `mutation_draws`; the same spec gives
    the same rule wherever it is made."""
    k = params.k
    if spec.mutespec_position >= 0:
        symbols = rule_symbols(spec.parent_a, k)
        symbols[spec.mutespec_position] = spec.mutespec_value
        return symbols_rule(symbols, k)
    if spec.crossover_point > 0:
        pair = crossover(spec.parent_a, spec.parent_b, spec.crossover_point, k)
        child = pair[1] if spec.second else pair[0]
    else:
        child = spec.parent_b if spec.second else spec.parent_a
    return mutate(child, params.p_mutation, draws, k) if spec.mutate else child


def make_children(children: Children, params: ICSParams,
                  draws: np.ndarray) -> tuple[np.ndarray, ...]:
    """The rules `make_child` makes, for many children at once: (care1, value1, care2, value2,
    action) as uint64 arrays, computed on the bit masks of all children together (a GA round
    at 10^6 rules makes 200,000 children; one by one that took 7 s).  Mutespec children,
    at most two a round, go one by one."""
    k = params.k
    full = np.uint64((1 << k) - 1)
    a, b = children.parent_a, children.parent_b
    point = children.crossover_point
    second = children.second[:, None]
    heads = [_top_bits_array(point - offset, k) for offset in (0, k, 2 * k)]
    field_heads = np.stack([heads[0], heads[0], heads[1], heads[1], heads[2]], axis=1)
    first = (a & field_heads) | (b & (full ^ field_heads))
    other = (b & field_heads) | (a & (full ^ field_heads))
    crossed = (point > 0)[:, None]
    child = np.where(crossed, np.where(second, other, first), np.where(second, b, a))
    mutating = children.mutate
    if mutating.any():
        _mutate_masks(child, mutating, params.p_mutation, draws, k)
    for i in np.flatnonzero(children.mutespec_position >= 0).tolist():
        child[i] = make_child(children.spec(i), params, draws[i])
    return tuple(child[:, j] for j in range(5))


def _top_bits_array(count: np.ndarray, k: int) -> np.ndarray:
    """`_top_bits` for an array of counts."""
    count = np.clip(count, 0, k)
    low = (np.uint64(1) << np.minimum(k - count, 63).astype(np.uint64)) - np.uint64(1)
    low = np.where(count == 0, np.uint64((1 << k) - 1), low)
    return np.uint64((1 << k) - 1) ^ np.where(count == k, np.uint64(0), low)


def _mutate_masks(child: np.ndarray, mutating: np.ndarray, p_mutation: float,
                  draws: np.ndarray, k: int) -> None:
    """`mutate` on the masks, in place: the rows of ``child`` (n x 5) that mutate and draw at
    least one hit become their symbols' rule (in-range masks, values only under cares)."""
    hits = (draws[:, :3 * k] <= p_mutation) & mutating[:, None]
    rows = np.flatnonzero(hits.any(axis=1))
    if not rows.size:
        return
    hits, up = hits[rows], draws[rows, 3 * k:] <= 0.5
    weights = np.uint64(1) << np.arange(k - 1, -1, -1, dtype=np.uint64)

    def mask(bits: np.ndarray) -> np.ndarray:
        return (bits * weights).sum(axis=1, dtype=np.uint64)

    full = np.uint64((1 << k) - 1)
    out = child[rows]
    for field, start in ((0, 0), (2, k)):
        hit, choice = mask(hits[:, start:start + k]), mask(up[:, start:start + k])
        care = out[:, field] & full
        value = out[:, field + 1] & care
        zero, dont_care = care & ~value, full ^ care
        out[:, field] = ((care & ~hit) | (hit & ~(care & choice))) & full
        out[:, field + 1] = ((value & ~hit) | (hit & ((zero & ~choice) | (dont_care & choice)))) \
            & full
    out[:, 4] = (out[:, 4] & full) ^ mask(hits[:, 2 * k:])
    child[rows] = out


def selection_keys(strength: F64, gid: I64, seed: int, cycle: int) -> F64:
    """Efraimidis-Spirakis keys log(u)/w: the largest keys form a strength-weighted sample
    without replacement; rules of strength <= 0 get -inf and are never chosen."""
    key = rng.base_key(seed, rng.Stream.SELECT, cycle)
    u = rng.uniform(key, gid)
    with np.errstate(divide="ignore"):
        keys = np.where(strength > 0, np.log(u) / np.where(strength > 0, strength, 1.0), -np.inf)
    return keys


def rule_at(pop: Population, row: int) -> Rule:
    return Rule(int(pop.care1[row]), int(pop.value1[row]), int(pop.care2[row]),
                int(pop.value2[row]), int(pop.action[row]))


def rule_rows(pop: Population, rows: np.ndarray) -> np.ndarray:
    """The rules at ``rows`` as u64[n, 5] rows (care1, value1, care2, value2, action)."""
    return np.stack([getattr(pop, name)[rows] for name in Rule._fields], axis=1)


def smallest_first(value: np.ndarray, gid: np.ndarray, count: int) -> np.ndarray:
    """Indices of the `count` smallest (value, gid) pairs in that order: a partition, then an
    exact sort of the candidates at or below the count-th value (ties included), so that
    only those are sorted (a GA round at 10^6 rules nominates 200,000 of 500,000)."""
    if count <= 0 or value.size == 0:
        return np.zeros(0, dtype=np.intp)
    threshold = np.partition(value, count - 1)[count - 1] if value.size > count + 64 else None
    if threshold is None or np.isnan(threshold):  # NaNs sort last: then every row is a candidate
        pool = np.arange(value.size)
    else:
        pool = np.flatnonzero(value <= threshold)
    return pool[_by_value_then_gid(value[pool], gid[pool])[:count]]


def _by_value_then_gid(value: np.ndarray, gid: np.ndarray) -> np.ndarray:
    """``np.lexsort((gid, value))``: a sort by the value, then only the runs of equal values
    sorted again by gid (a sort of one key is about twice as fast as lexsort; the weak rules'
    strengths often tie, the selection keys seldom).  Mostly tied values, or NaNs (which
    never compare equal), take the lexsort."""
    order = np.argsort(value)
    ranked = value[order]
    if ranked.size < 2 or np.isnan(ranked[-1]):
        return order if ranked.size < 2 else np.lexsort((gid, value))
    tie = ranked[1:] == ranked[:-1]
    if not tie.any():
        return order
    in_run = np.zeros(ranked.size, dtype=bool)
    in_run[1:] |= tie
    in_run[:-1] |= tie
    runs = np.flatnonzero(in_run)
    if runs.size * 2 > ranked.size:
        return np.lexsort((gid, value))
    tied = order[runs]  # each run keeps its place in the order; within it, gid decides
    order[runs] = tied[np.lexsort((gid[tied], ranked[runs]))]
    return order


def nominate(pop: Population, seed: int, cycle: int, parents: int, weak: int,
             variance: bool = True, weak_pool: np.ndarray | None = None) -> Nominations:
    """A partition's share of GA step 1: its best `parents` keys and its `weak` weakest rules,
    plus its variance statistics for mutespec.  `weak_pool`: rows known to hold the `weak`
    weakest (every row at or below some strength, at least `weak` of them), or None: all."""
    if parents:
        keys = selection_keys(pop.strength, pop.gid, seed, cycle)
        eligible = np.flatnonzero(np.isfinite(keys))
        order = eligible[smallest_first(-keys[eligible], pop.gid[eligible], parents)]
    else:  # covering only: no selection needed
        keys, order = pop.strength, np.zeros(0, dtype=np.intp)
    if weak_pool is None:
        weak_order = smallest_first(pop.strength, pop.gid, weak)
    else:
        weak_order = weak_pool[smallest_first(pop.strength[weak_pool], pop.gid[weak_pool], weak)]
    has = pop.var_n >= 2 if variance else None  # O(rules): only for mutespec
    if has is not None and np.any(has):
        var = pop.variance()
        rows = np.flatnonzero(has)
        best = rows[smallest_first(-var[rows], pop.gid[rows], 1)[0]]
        max_var, max_gid = float(var[best]), int(pop.gid[best])
        max_rule: Rule | None = rule_at(pop, int(best))
        max_strength = float(pop.strength[best])
        var_sum, var_count = fixed_point_sum(var[has]), int(np.count_nonzero(has))
    else:
        max_var, max_gid, max_rule, max_strength = -1.0, -1, None, 0.0
        var_sum = var_count = 0
    return Nominations(
        pop.gid[order].copy(), keys[order].copy(), pop.strength[order].copy(),
        rule_rows(pop, order),
        pop.gid[weak_order].copy(), pop.strength[weak_order].copy(),
        var_sum, var_count, max_var, max_gid, max_rule, max_strength)


def merge_nominations(parts: list[Nominations], parents: int, weak: int) -> Nominations:
    gid = np.concatenate([p.parent_gid for p in parts])
    key = np.concatenate([p.parent_key for p in parts])
    strength = np.concatenate([p.parent_strength for p in parts])
    rules = np.concatenate([p.parent_rules for p in parts])
    order = smallest_first(-key, gid, parents)  # key desc, gid asc
    wgid = np.concatenate([p.weak_gid for p in parts])
    wstr = np.concatenate([p.weak_strength for p in parts])
    worder = smallest_first(wstr, wgid, weak)
    best = max(parts, key=lambda p: (p.max_variance, -p.max_variance_gid))
    return Nominations(
        gid[order], key[order], strength[order], rules[order],
        wgid[worder], wstr[worder], sum(p.variance_sum_fx for p in parts),
        sum(p.variance_count for p in parts), best.max_variance, best.max_variance_gid,
        best.max_variance_rule, best.max_variance_strength)


def plan_children(nom: Nominations, params: ICSParams, seed: int, cycle: int,
                  next_gid: int) -> Children:
    """GA steps 2-3 at the coordinator: pair parents in key order, draw COPs, assign fresh ids
    and replacement positions; then mutespec on the rule of highest variance."""
    points, strengths = _pairs(nom, params, seed, cycle)
    n = min(2 * len(points), len(nom.weak_gid))
    i = np.arange(n, dtype=np.int64)
    pair = i >> 1
    children = Children(
        nom.weak_gid[:n].astype(np.int64), next_gid + i, nom.parent_rules[i & ~1],
        nom.parent_rules[i | 1], points[pair], (i & 1) == 1, np.ones(n, dtype=bool),
        strengths[pair], np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64))
    spec = _mutespec(nom, params, seed, cycle)
    if spec is None or n + 2 > len(nom.weak_gid):
        return children
    position, rule, strength = spec
    weak = nom.weak_gid.tolist()
    return Children.concat([children, Children.of([
        ChildSpec(weak[n + value], next_gid + n + value, rule, rule, 0, False, False,
                  strength, position, value) for value in (0, 1)])])


def _pairs(nom: Nominations, params: ICSParams, seed: int,
           cycle: int) -> tuple[np.ndarray, np.ndarray]:
    """Each pair of parents' crossover point (0: none) and its children's strength, the mean
    of the parents'; pair j's draws are keyed by j (`rng.scalar_uniform`'s numbers, drawn for
    every pair at once)."""
    k, pairs = params.k, len(nom.parent_gid) // 2
    j = np.arange(pairs, dtype=np.int64)
    crossing = rng.uniform(rng.base_key(seed, rng.Stream.PAIR, cycle), j) <= params.p_crossover
    u = rng.uniform(rng.base_key(seed, rng.Stream.CROSSOVER_POINT, cycle), j)
    points = np.minimum((u * (3 * k - 1)).astype(np.int64), 3 * k - 2) + 1  # `rng.scalar_int`
    strength = nom.parent_strength[:2 * pairs]
    return np.where(crossing, points, 0), (strength[0::2] + strength[1::2]) / 2


def cover_rule(message: int, params: ICSParams, seed: int, cycle: int, child_gid: int) -> Rule:
    """A rule whose conditions both match `message` (each bit generalised to '#' with
    probability p_dont_care) and whose action is a random motor message."""
    k = params.k
    key = rng.base_key(seed, rng.Stream.COVER, cycle)
    draws = rng.uniform_grid(key, np.array([child_gid], np.int64), 3 * k)[0]
    masks: list[int] = []
    for offset in (0, k):
        care = 0
        for i in range(k):
            care = (care << 1) | int(draws[offset + i] > params.p_dont_care)
        masks.extend((care, message & care))
    action = 0
    for i in range(k):
        action = (action << 1) | int(draws[2 * k + i] <= 0.5)
    if params.tag_bits:
        action |= 1 << (k - 1)  # the motor-message tag bit
    return Rule(masks[0], masks[1], masks[2], masks[3], action)


def _mutespec(nom: Nominations, params: ICSParams, seed: int,
              cycle: int) -> tuple[int, Rule, float] | None:
    """(symbol position, rule, strength) when the highest-variance rule is at least K times the
    mean variance and has a '#' to specialise; else None."""
    if not params.mutespec or nom.max_variance_rule is None or nom.variance_count == 0:
        return None
    mean = from_fixed_point(nom.variance_sum_fx) / nom.variance_count
    if nom.max_variance <= 0 or nom.max_variance < params.mutespec_k * mean:
        return None
    symbols = rule_symbols(nom.max_variance_rule, params.k)
    hashes = [i for i in range(2 * params.k) if symbols[i] == DONT_CARE]
    if not hashes:
        return None
    pick = rng.scalar_int(seed, rng.Stream.MUTESPEC, cycle, nom.max_variance_gid, len(hashes))
    return hashes[pick], nom.max_variance_rule, nom.max_variance_strength
