"""Hand-computed cases for each operator of the ICS cycle (docs/design.md section 2)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alecsys_net.ics import rng
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.exchange import Children, ChildSpec, Credit, Nominations
from alecsys_net.ics.genetic import (
    _mutespec,
    _pairs,
    crossover,
    make_child,
    make_children,
    merge_nominations,
    mutation_draws,
    nominate,
    plan_children,
    rule_symbols,
    selection_keys,
    smallest_first,
)
from alecsys_net.ics.inprocess import InProcessBackend, in_process_cs
from alecsys_net.ics.notation import Rule, parse_rule, rule_to_str
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import FIXED_POINT_SCALE, Population
from alecsys_net.ics.steady_state import SteadyStateDetector


def population_of(rules: list[str], k: int, strengths: list[float],
                  gids: list[int] | None = None) -> Population:
    pop = Population.empty(k, len(rules))
    for i, text in enumerate(rules):
        r = parse_rule(text, k)
        pop.care1[i], pop.value1[i], pop.care2[i], pop.value2[i] = r[:4]
        pop.action[i] = r.action
    pop.strength = np.array(strengths, dtype=float)
    pop.gid = np.array(gids if gids is not None else range(len(rules)), dtype=np.int64)
    return pop


QUIET: dict[str, Any] = dict(
    k=4, tag_bits=0, effector_bits=2, bid_noise=0.0, c_bid=0.1, b1=0.5, b2=0.5, bid_tax=0.0,
    life_tax=0.0, ga=False, mutespec=False, active_threshold=-1e9)


def cs_of(rules: list[str], strengths: list[float], partitions: int = 1,
          **params: object) -> ClassifierSystem:
    p = ICSParams(**{**QUIET, "population": len(rules), **params})
    pop = population_of(rules, p.k, strengths)
    parts = np.array_split(np.arange(len(rules)), partitions)
    slices = [CFSlice(p, 0, pop.take(idx)) for idx in parts]
    return ClassifierSystem(p, 0, InProcessBackend(p, 0, slices))


def test_matching_needs_both_conditions() -> None:
    rules = ["01## ##11 -> 0001",   # both match 0111
             "01## 1### -> 0010",   # cond2 fails on 0111
             "#### #### -> 0011",   # matches everything
             "0111 0111 -> 0100"]   # exact match
    sl = CFSlice(ICSParams(**{**QUIET, "population": 4}), 0, population_of(rules, 4, [10] * 4))
    candidates = sl.match((0b0111,), cycle=0)
    assert sorted(int(r) for r in sl.triggered) == [0, 2, 3]
    assert len(candidates) == 1  # L = 1


def test_inactive_rules_do_not_match() -> None:
    p = ICSParams(**{**QUIET, "population": 2, "active_threshold": 1.0})
    sl = CFSlice(p, 0, population_of(["#### #### -> 0001"] * 2, 4, [10.0, 0.5]))
    sl.apply_credit(Credit(0, [1], [-0.1], [False]))  # strength falls below the threshold
    sl.match((0,), 0)
    assert sl.triggered.tolist() == [0]


def test_inactive_rules_stand_in_only_when_no_active_rule_matches() -> None:
    """An inactive rule is out of the auction while an active rule matches; alone it stands
    in (ranked below any active rule), and a stand-in paid above the threshold is active
    again.  The outcome is the same for one partition and two."""
    rules = ["#### #### -> 0001", "0### 0### -> 0010"]
    for partitions in (1, 2):
        cs = cs_of(rules, [10.0, 0.2], partitions, active_threshold=0.5)
        for sl in cs.backend.slices:  # type: ignore[attr-defined]
            sl.pop.active[:] = sl.pop.strength >= 0.5
        assert cs.decide((0b0000,)).action == 0b0001  # the active rule wins
        cs.reinforce(-20.0)  # now both are inactive
        decision = cs.decide((0b0000,))
        assert decision.standby and decision.action == 0b0010  # the higher bid stands in
        cs.reinforce(10.0)
        pop = cs.population()
        assert pop.active.tolist() == [False, True]  # paid back above the threshold
        assert cs.decide((0b1000,)).standby  # only the inactive general rule matches 1000


def test_inactive_rules_are_replaced_first() -> None:
    """The GA's replacement positions are the weakest rules, so inactive ones come first."""
    p = ICSParams(**{**QUIET, "population": 4, "active_threshold": 0.5})
    pop = population_of(["#### #### -> 0001"] * 4, 4, [5.0, 0.3, 0.6, -2.0])
    sl = CFSlice(p, 0, pop)
    sl.apply_credit(Credit(0, [0, 1, 2, 3], [0.0] * 4, [False] * 4))
    assert pop.active.tolist() == [True, False, True, False]
    weak = nominate(pop, 0, 0, 0, 2, variance=False).weak_gid.tolist()
    assert weak == [3, 1]


def test_bid_is_c_times_specificity_term_times_strength() -> None:
    # specificity of "01## ##11" is 4/8 = 0.5 -> bid = 0.1 * (0.5 + 0.5 * 0.5) * 20 = 1.5
    sl = CFSlice(ICSParams(**{**QUIET, "population": 1}), 0,
                 population_of(["01## ##11 -> 0001"], 4, [20.0]))
    (c,) = sl.match((0b0111,), cycle=0)
    assert c.bid == pytest.approx(1.5)
    assert c.eff_bid == c.bid  # no noise


def test_auction_prefers_higher_bid_then_smaller_gid() -> None:
    cs = cs_of(["#### #### -> 0001", "#### #### -> 0010", "#### #### -> 0011"],
               [10.0, 30.0, 30.0], message_list=2)
    d = cs.decide((0b0000,))
    assert [c.gid for c in d.winners] == [1, 2]
    assert d.action == 0b10  # the best bidder's effector bits


def test_payment_reward_and_bucket_brigade() -> None:
    # ML = 2: cycle 0's winner posts its action; cycle 1's winner matched that internal
    # message and pays its bid to the poster.
    rules = ["0000 0000 -> 1111",   # gid 0 fires on the detector message 0000
             "1111 #### -> 0011"]   # gid 1 fires on gid 0's posted message 1111
    cs = cs_of(rules, [10.0, 10.0], message_list=2, effector_bits=4)
    d0 = cs.decide((0b0000,))
    assert [c.gid for c in d0.winners] == [0]
    bid0 = 0.1 * (0.5 + 0.5 * 1.0) * 10.0  # fully specific: 1.0
    cs.reinforce(5.0)                      # gid 0 caused the action: gets 5, pays its bid
    d1 = cs.decide((0b0101,))              # detector 0101 + internal 1111 from gid 0
    assert [c.gid for c in d1.winners] == [1]
    bid1 = 0.1 * (0.5 + 0.5 * 0.5) * 10.0  # specificity 4/8
    cs.reinforce(0.0)
    s = cs.population().strength
    assert s[0] == pytest.approx(10.0 - bid0 + 5.0 + bid1)
    assert s[1] == pytest.approx(10.0 - bid1)


def test_conflicting_motor_messages_are_discarded_and_do_not_pay() -> None:
    rules = ["#### #### -> 0001", "#### #### -> 0010", "#### #### -> 0001"]
    cs = cs_of(rules, [30.0, 20.0, 10.0], message_list=3)
    d = cs.decide((0,))
    assert d.action == 0b01
    assert d.survived == [True, False, True]
    cs.reinforce(6.0)  # shared by the two that caused the action
    s = cs.population().strength
    assert s[1] == 20.0
    assert s[0] == pytest.approx(30.0 - 0.1 * 0.5 * 30.0 + 3.0)
    assert s[2] == pytest.approx(10.0 - 0.1 * 0.5 * 10.0 + 3.0)


@pytest.mark.parametrize(("motor_tag", "applied", "caused"), [
    (True, 0b1101, [False, True]),   # the internal-tagged winner moves nothing
    (False, 0b0110, [True, False]),  # every winner proposes a move: the best bid applies
])
def test_motor_tag_decides_which_winners_propose_a_move(
        motor_tag: bool, applied: int, caused: list[bool]) -> None:
    """With tag_bits = 2, `motor_tag` reads an action's first tag bit as "motor" (True) or
    lets every winner propose a move, the tags only recording what happened (False, 4.5)."""
    rules = ["###### ###### -> 010110", "###### ###### -> 101101"]
    cs = cs_of(rules, [30.0, 10.0], k=6, tag_bits=2, effector_bits=4, message_list=2,
               motor_tag=motor_tag)
    d = cs.decide((0,))
    assert d.action == applied & 0b1111
    assert d.caused == caused


def test_bid_tax_on_bidders_and_life_tax_on_all() -> None:
    rules = ["0000 0000 -> 0001", "1111 1111 -> 0010", "#### #### -> 0011"]
    cs = cs_of(rules, [10.0, 10.0, 10.0], bid_tax=0.1, life_tax=0.01, message_list=1)
    cs.decide((0b0000,))  # rules 0 and 2 bid; rule 0 (fully specific) wins
    cs.reinforce(0.0)
    s = cs.population().strength
    bid0 = 0.1 * 1.0 * 10.0
    assert s[0] == pytest.approx((10.0 - bid0) * 0.9 * 0.99)
    assert s[1] == pytest.approx(10.0 * 0.99)        # did not bid: life tax only
    assert s[2] == pytest.approx(10.0 * 0.9 * 0.99)  # bid and lost: bid tax and life tax


def test_energy_is_exact_fixed_point_sum() -> None:
    cs = cs_of(["#### #### -> 0001"] * 3, [1.25, 2.5, 3.0])
    cs.decide((0,))
    assert cs.slice_stats.energy_fx == round(6.75 * FIXED_POINT_SCALE)
    assert cs.energy == 6.75


def test_steady_state_detector_on_synthetic_energy() -> None:
    det = SteadyStateDetector(window=2)  # needs 2k+1 = 5 values
    rising = [det.observe(e) for e in [1, 2, 3, 4, 5, 6]]
    assert rising == [False] * 6  # increasing energy is never steady
    det.restart()
    flat = [det.observe(e) for e in [5, 3, 6, 4, 5]]
    # reference [5, 3, 6] spans [3, 6]; recent [6, 4, 5] lies within it
    assert flat == [False, False, False, False, True]
    det.restart()
    breakout = [det.observe(e) for e in [5, 3, 6, 4, 7]]
    assert breakout[-1] is False  # 7 leaves [3, 6]


def test_crossover_at_given_cop() -> None:
    k = 2
    a = parse_rule("00 00 -> 00", k)
    b = parse_rule("11 11 -> 11", k)
    c0, c1 = crossover(a, b, 3, k)  # symbols 0..2 from one parent, 3..5 from the other
    assert rule_to_str(c0, k) == "00 01 -> 11"
    assert rule_to_str(c1, k) == "11 10 -> 00"
    x = parse_rule("0#1 1#0 -> 101", 3)
    y = parse_rule("#10 0#1 -> 010", 3)
    assert rule_to_str(crossover(x, y, 1, 3)[0], 3) == "010 0#1 -> 010"
    assert rule_to_str(crossover(x, y, 7, 3)[1], 3) == "#10 0#1 -> 001"


def test_mutation_and_children_are_keyed_by_child_gid() -> None:
    p = ICSParams(**{**QUIET, "population": 4, "p_mutation": 0.5})
    a, b = parse_rule("0000 1111 -> 0101", 4), parse_rule("1111 0000 -> 1010", 4)
    spec = ChildSpec(0, 99, a, b, 5, False, True, 10.0, -1, 0)
    draws = mutation_draws(7, 3, [99, 98], 4)
    assert (mutation_draws(7, 3, [99], 4)[0] == draws[0]).all()  # batching changes nothing
    child = make_child(spec, p, draws[0])
    assert child != make_child(spec._replace(child_gid=98), p, draws[1])
    unmutated = make_child(spec._replace(mutate=False), p, draws[0])
    assert unmutated == crossover(a, b, 5, 4)[0]
    # with p_mutation 0.5 about half of the 12 symbols change
    flips = sum(x != y for x, y in zip(rule_symbols(child, 4), rule_symbols(unmutated, 4),
                                       strict=True))
    assert 2 <= flips <= 10


@st.composite
def child_batches(draw: st.DrawFn) -> tuple[ICSParams, list[ChildSpec], np.ndarray]:
    """Children of every kind for one k: crossover or not, mutating or not, mutespec, and
    parents with bits beyond k or values outside their cares (the layout lets any u64 in)."""
    k = draw(st.integers(2, 64))
    masks = st.integers(0, 2**64 - 1) | st.integers(0, 2**k - 1)
    rules = st.builds(Rule, masks, masks, masks, masks, masks)
    n = draw(st.integers(1, 12))
    specs = []
    for i in range(n):
        mutespec = draw(st.integers(-1, 2 * k - 1)) if draw(st.booleans()) else -1
        specs.append(ChildSpec(i, 100 + i, draw(rules), draw(rules), draw(st.integers(0, 3 * k)),
                               draw(st.booleans()), draw(st.booleans()), 1.0, mutespec,
                               draw(st.integers(0, 1))))
    p_mutation = draw(st.sampled_from([0.0, 0.02, 0.3, 1.0]))
    params = ICSParams(k=k, tag_bits=0, effector_bits=min(k, 4), p_mutation=p_mutation)
    return params, specs, mutation_draws(draw(st.integers(0, 99)), 3, list(range(n)), k)


@settings(max_examples=300, deadline=None)
@given(child_batches())
def test_children_made_together_equal_children_made_one_by_one(
        batch: tuple[ICSParams, list[ChildSpec], np.ndarray]) -> None:
    params, specs, draws = batch
    together = make_children(Children.of(specs), params, draws)
    for i, spec in enumerate(specs):
        assert Rule(*(int(field[i]) for field in together)) == make_child(spec, params, draws[i])


@pytest.mark.parametrize("k, p_crossover", [(2, 0.6), (9, 1.0), (64, 0.3)])
def test_pairs_draw_what_the_scalar_draws_give(k: int, p_crossover: float) -> None:
    """The crossover points and strengths of 300 pairs, drawn at once, are the per-pair draws
    of `rng.scalar_uniform` / `rng.scalar_int` (how children were planned one by one)."""
    n = 600
    strength = np.random.default_rng(k).uniform(0, 30, n)
    nom = Nominations(np.arange(n), np.zeros(n), strength, np.zeros((n, 5), np.uint64),
                      np.arange(n), np.zeros(n), 0, 0, -1.0, -1, None, 0.0)
    params = ICSParams(k=k, tag_bits=0, effector_bits=2, p_crossover=p_crossover)
    points, strengths = _pairs(nom, params, 5, 17)
    for j in range(n // 2):
        cross = rng.scalar_uniform(5, rng.Stream.PAIR, 17, j) <= p_crossover
        point = 1 + rng.scalar_int(5, rng.Stream.CROSSOVER_POINT, 17, j, 3 * k - 1) if cross else 0
        assert points[j] == point
        assert strengths[j] == (float(strength[2 * j]) + float(strength[2 * j + 1])) / 2
    assert 0 < sum(p > 0 for p in points) <= n // 2


@pytest.mark.parametrize("parents, weak", [(600, 602), (600, 300), (7, 9), (0, 3)])
def test_planned_children_are_the_pairs_one_by_one(parents: int, weak: int) -> None:
    """`plan_children`'s columns hold, row by row, the child the pairing defines (parents
    2j and 2j + 1 make children 2j and 2j + 1 at the weakest positions in order, then
    mutespec's two), as the children were planned one by one before they were arrays."""
    gen = np.random.default_rng(parents)
    rules = gen.integers(0, 2**63, (parents, 5), dtype=np.int64).astype(np.uint64)
    nom = Nominations(np.arange(parents), np.zeros(parents), gen.uniform(0, 30, parents),
                      rules, np.arange(1000, 1000 + weak), np.zeros(weak), 100, 4, 9.0, 3,
                      Rule(0b1011, 0b0001, 0b1111, 0, 1), 12.0)
    params = ICSParams(k=4, tag_bits=0, effector_bits=2, mutespec=True, mutespec_k=1.0)
    points, strengths = _pairs(nom, params, 5, 17)
    children = plan_children(nom, params, 5, 17, next_gid=50)
    n = min(2 * len(points), weak)
    expected = [ChildSpec(1000 + i, 50 + i, Rule(*rules[i & ~1].tolist()),
                          Rule(*rules[i | 1].tolist()), int(points[i >> 1]), i % 2 == 1, True,
                          float(strengths[i >> 1]), -1, 0) for i in range(n)]
    assert children.specs()[:n] == expected
    mutespec = children.specs()[n:]
    assert len(mutespec) == (2 if n + 2 <= weak else 0)
    for value, spec in enumerate(mutespec):
        assert (spec.position_gid, spec.child_gid, spec.mutespec_value) == \
            (1000 + n + value, 50 + n + value, value)
        assert spec.mutespec_position >= 0 and not spec.mutate


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, 1.5, -2.0, float("nan"), float("-inf")])
                          | st.floats(-10, 10), st.integers(0, 50)), max_size=40),
       st.integers(1, 45))
def test_smallest_first_is_the_lexsort_of_value_then_gid(pairs: list[tuple[float, int]],
                                                         count: int) -> None:
    """Ties (some values drawn from five), NaNs and -inf included: the order of
    np.lexsort((gid, value)), cut at ``count``."""
    value = np.array([v for v, _ in pairs], dtype=np.float64)
    gid = np.array([g for _, g in pairs], dtype=np.int64)
    expected = np.lexsort((gid, value))[:count]
    got = smallest_first(value, gid, count)
    assert value[got].tobytes() == value[expected].tobytes()
    assert gid[got].tolist() == gid[expected].tolist()


@pytest.mark.parametrize("count", [1, 5, 500, 1900, 2500])
@pytest.mark.parametrize("distinct", [3, 2000, 10**9])
@pytest.mark.parametrize("nans", [0, 30])
def test_smallest_first_partitions_exactly(count: int, distinct: int, nans: int) -> None:
    """Large arrays take the partition path: many ties at the cut, a few ties (re-sorted run
    by run), none, NaNs and -inf too."""
    gen = np.random.default_rng(count + distinct + nans)
    value = gen.integers(0, distinct, 2000).astype(np.float64) / 7
    value[gen.integers(0, 2000, nans)] = np.nan
    value[gen.integers(0, 2000, 30)] = -np.inf
    gid = gen.permutation(2000).astype(np.int64)
    expected = np.lexsort((gid, value))[:count]
    assert smallest_first(value, gid, count).tolist() == expected.tolist()


def test_selection_keys_weight_by_strength_and_skip_nonpositive() -> None:
    gid = np.arange(4000, dtype=np.int64)
    strength = np.where(gid % 2 == 0, 1.0, 3.0)
    strength[:10] = 0.0
    keys = selection_keys(strength, gid, seed=1, cycle=0)
    assert np.all(np.isneginf(keys[:10]))
    top = np.argsort(-keys)[:400]
    share_strong = np.mean(strength[top] == 3.0)
    assert 0.7 < share_strong < 0.85  # a weighted sample: 3:1 weights give about 0.75


def test_nominations_merge_equals_one_partition() -> None:
    rng = np.random.default_rng(0)
    pop = population_of(["#### #### -> 0001"] * 50, 4, list(rng.uniform(1, 20, 50)))
    whole = nominate(pop, 3, 10, parents=6, weak=8)
    parts = [nominate(pop.take(np.arange(i, 50, 3)), 3, 10, 6, 8) for i in range(3)]
    merged = merge_nominations(parts, 6, 8)
    assert merged.parent_gid.tolist() == whole.parent_gid.tolist()
    assert merged.weak_gid.tolist() == whole.weak_gid.tolist()
    assert merged.weak_gid.tolist() == np.argsort(pop.strength)[:8].tolist()


def _nominations_with_variance(max_var: float, mean_sum: float, count: int,
                               rule: str) -> Nominations:
    r = parse_rule(rule, 4)
    empty_i, empty_f = np.zeros(0, np.int64), np.zeros(0)
    return Nominations(empty_i, empty_f, empty_f, np.zeros((0, 5), np.uint64),
                       np.arange(4, dtype=np.int64), np.zeros(4),
                       round(mean_sum * FIXED_POINT_SCALE), count, max_var, 7, r, 12.0)


def test_mutespec_threshold_and_position() -> None:
    p = ICSParams(**{**QUIET, "population": 10, "mutespec": True, "mutespec_k": 1.25})
    # mean variance 2.0: 2.4 < 1.25 * 2.0 -> no mutespec; 2.6 -> mutespec
    assert _mutespec(_nominations_with_variance(2.4, 8.0, 4, "0#00 1111 -> 0000"), p, 1, 0) \
        is None
    spec = _mutespec(_nominations_with_variance(2.6, 8.0, 4, "0#00 1111 -> 0000"), p, 1, 0)
    assert spec is not None and spec[0] == 1  # the only '#'
    assert _mutespec(_nominations_with_variance(9.0, 8.0, 4, "0100 1111 -> 0000"), p, 1, 0) \
        is None  # no '#' to specialise


def test_mutespec_children_fix_the_hash() -> None:
    p = ICSParams(**{**QUIET, "population": 10})
    parent = parse_rule("0#00 1111 -> 0000", 4)
    for value in (0, 1):
        spec = ChildSpec(0, 50, parent, parent, 0, False, False, 12.0, 1, value)
        draws = mutation_draws(1, 0, [50], 4)[0]
        assert rule_to_str(make_child(spec, p, draws), 4) == f"0{value}00 1111 -> 0000"


def test_frozen_system_performs_but_learns_nothing() -> None:
    cs = cs_of(["#### #### -> 0001", "#### #### -> 0010"], [10.0, 5.0], bid_tax=0.1)
    cs.frozen = True
    for _ in range(5):
        assert cs.decide((0,)).action == 0b01
        cs.reinforce(100.0)
    assert cs.population().strength.tolist() == [10.0, 5.0]


def test_without_discovery_credit_goes_on_but_no_ga_or_covering() -> None:
    """The same run as the GA test below, and a message no rule matches: with discovery off
    the strengths still change, but no GA round and no covering round happen."""
    rules = ["0### 0### -> 0001"] * 9 + ["1111 1111 -> 0010"]
    for discovery, rounds in ((True, True), (False, False)):
        cs = cs_of(rules, [float(s) for s in range(1, 11)], ga=True, steady_window=1,
                   ga_share=0.2, cover=True)
        cs.discovery = discovery
        for _ in range(6):
            d = cs.decide((0,))
            cs.reinforce(d.winners[0].bid)
        cs.decide((0b1110,))  # matches nothing -> covering, if discovery is on
        cs.reinforce(0.0)
        assert (cs.state.ga_rounds >= 1 and cs.state.cover_rounds == 1) is rounds
        assert (cs.state.ga_rounds == cs.state.cover_rounds == 0) is not rounds
    energy = cs.population().strength.sum()
    cs.decide((0,))
    cs.reinforce(5.0)  # a reward beyond the bid: credit assignment is still on
    cs.decide((0,))
    assert cs.population().strength.sum() > energy


def test_ga_round_replaces_weakest_with_fresh_ids() -> None:
    rules = ["#### #### -> 0001"] * 10
    cs = cs_of(rules, [float(s) for s in range(1, 11)], ga=True, steady_window=1, ga_share=0.2)
    for _ in range(6):
        d = cs.decide((0,))
        cs.reinforce(d.winners[0].bid)  # the winner is refunded: the energy stays flat
    assert cs.state.ga_rounds >= 1
    pop = cs.population()
    assert pop.gid.max() >= 10  # children took fresh ids from the coordinator
    assert len(pop) == 10 and len(set(pop.gid.tolist())) == 10


def test_an_integer_initial_strength_from_yaml_gives_float_strengths() -> None:
    """`initial_strength: 100` in YAML is an int; taxes multiply strengths in place, so an
    int64 strength array would fail at the first taxed cycle."""
    params = ICSParams(k=4, tag_bits=0, effector_bits=2, population=20, initial_strength=100,
                       bid_tax=0.01, life_tax=0.01)
    cs = in_process_cs(params, 3)
    for message in range(16):
        cs.decide((message,))
        cs.reinforce(-15.0)
    strength = cs.population().strength
    assert strength.dtype == np.float64
    assert strength.max() < 100.0
