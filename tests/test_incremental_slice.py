"""The per-cycle bookkeeping a CFSlice keeps incrementally (patched match cache, active count,
weak pool, narrow copies of the conditions) gives exactly what recomputing it over every rule
gives, over random schedules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alecsys_net.ics import cfslice, rng
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.exchange import Credit, NominateRequest, Nominations, SliceStats
from alecsys_net.ics.inprocess import InProcessBackend, partition_gids
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import random_population


class EagerSlice(CFSlice):
    """The reference: every quantity recomputed from all the rules, every time."""

    def stats(self) -> SliceStats:
        return SliceStats(self.energy_fx, int(np.count_nonzero(self.pop.active)), len(self.pop))

    def matching_rows(self, messages: tuple[int, ...], ml: list[np.uint64]) -> np.ndarray:
        """From the population's own 64-bit words (the slice matches narrow copies)."""
        pop = self.pop
        hit1 = np.zeros(len(pop), dtype=bool)
        hit2 = np.zeros(len(pop), dtype=bool)
        for m in ml:
            hit1 |= ((m ^ pop.value1) & pop.care1) == 0
            hit2 |= ((m ^ pop.value2) & pop.care2) == 0
        return (hit1 & hit2).nonzero()[0]

    def weak_pool(self, weak: int) -> np.ndarray:
        return np.arange(len(self.pop))


def system(params: ICSParams, seed: int, partitions: int, kind: type[CFSlice]) -> ClassifierSystem:
    slices = [kind(params, seed, random_population(params, seed, gids))
              for gids in partition_gids(params.population, partitions)]
    return ClassifierSystem(params, seed, InProcessBackend(params, seed, slices))


def check_invariants(cs: ClassifierSystem) -> None:
    """The incremental state of each slice equals its recomputation."""
    backend = cs.backend
    assert isinstance(backend, InProcessBackend)
    for s in backend.slices:
        assert s.bookkeeping_mismatches() == []


@settings(max_examples=12, deadline=None,  # the monkeypatched sizes are the same for all
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31), partitions=st.integers(1, 3),
       message_list=st.integers(1, 4), life_tax=st.sampled_from([0.0, 0.004]),
       threshold=st.sampled_from([0.5, 9.0]), cycles=st.integers(50, 400))
def test_incremental_slice_equals_eager(seed: int, partitions: int, message_list: int,
                                        life_tax: float, threshold: float, cycles: int,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cfslice, "_WEAK_POOL_SIZE", 0)  # small pools: many rebuilds
    monkeypatch.setattr(cfslice, "_CHANGE_LOG_SIZE", 3)  # the log forgets: full re-matches
    monkeypatch.setattr(cfslice, "_TAX_CHUNK", 16)  # the life tax's pass in many chunks
    params = ICSParams(k=7, tag_bits=2, effector_bits=3, message_list=message_list,
                       population=180, cover=True, steady_window=4, life_tax=life_tax,
                       active_threshold=threshold)
    lazy, eager = (system(params, seed, partitions, kind) for kind in (CFSlice, EagerSlice))
    for t in range(cycles):
        sensor = rng.base_key(seed, rng.Stream.TASK, t) & 0x1F
        reward = 10.0 if (sensor ^ t) & 1 else -5.0
        a, b = lazy.decide((sensor,)), eager.decide((sensor,))
        assert a == b and lazy.slice_stats == eager.slice_stats
        lazy.reinforce(reward)
        eager.reinforce(reward)
        if t % 37 == 0:
            check_invariants(lazy)
    check_invariants(lazy)
    assert lazy.state.cover_rounds + lazy.state.ga_rounds > 0  # children rewrote rows
    assert lazy.population().sha256() == eager.population().sha256()
    assert lazy.state == eager.state  # after the flush: credit may be pending in one only


@pytest.mark.parametrize("chunk", [1, 7, 64, 999])
def test_life_tax_pass_in_chunks_equals_one_pass(chunk: int,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole-population pass gives the same strengths, fixed-point energy, active set and
    weak flags however it is chunked (it runs in cache-sized chunks at 10^6 rules)."""
    params = ICSParams(k=7, tag_bits=2, effector_bits=3, population=1000, life_tax=0.003)
    whole, chunked = (CFSlice(params, 5, random_population(params, 5, np.arange(1000)))
                      for _ in range(2))
    for s in (whole, chunked):
        s.pop.strength[:] = np.linspace(-20.0, 40.0, 1000) ** 2 / 30.0 - 3.0
        s._low_bound = 0.25
    whole._all_strengths_changed(0.997)
    monkeypatch.setattr(cfslice, "_TAX_CHUNK", chunk)
    chunked._all_strengths_changed(0.997)
    assert np.array_equal(whole.pop.strength, chunked.pop.strength)
    assert np.array_equal(whole.fixed, chunked.fixed)
    assert np.array_equal(whole.pop.active, chunked.pop.active)
    assert np.array_equal(whole._low, chunked._low)
    assert (whole.energy_fx, whole.n_active) == (chunked.energy_fx, chunked.n_active)
    assert 0 < chunked.n_active < 1000 and chunked.bookkeeping_mismatches() == []


def test_weak_pool_stays_small_when_many_rules_tie() -> None:
    """Rules taxed the same number of times share one strength: the pool goes just below
    such a tie instead of taking every tied row, and still holds the weakest rules."""
    params = ICSParams(k=7, tag_bits=2, effector_bits=3, population=20_000)
    pop = random_population(params, 1, np.arange(20_000))
    strength = pop.strength
    strength[:] = 10.0
    strength[5000:7000] = 9.5  # a big tie where the 1024th weakest lies...
    strength[100:400] = np.linspace(1.0, 9.0, 300)  # ...and 300 rows below it
    s = CFSlice(params, 1, pop)
    pool = s.weak_pool(3)
    assert pool.size == 300 and s.bookkeeping_mismatches() == []
    lowest = np.lexsort((s.pop.gid, strength))[:3]
    assert set(lowest) <= set(pool.tolist())


def test_weak_pool_follows_strength_changes() -> None:
    """Rows that drop under the bound join the pool and rows that rise above it leave,
    without a rebuild."""
    params = ICSParams(k=7, tag_bits=2, effector_bits=3, population=5000, life_tax=0.0,
                       bid_tax=0.0)
    pop = random_population(params, 1, np.arange(5000))
    pop.strength[:] = np.linspace(1.0, 50.0, 5000)
    s = CFSlice(params, 1, pop)
    pool = s.weak_pool(3)
    joining, leaving = [4000, 4001], pool[:10].tolist()
    gids = [int(s.pop.gid[r]) for r in joining + leaving]
    deltas = [0.5 - float(s.pop.strength[r]) for r in joining] + [60.0] * len(leaving)
    s.apply_credit(Credit(0, gids, deltas, [False] * len(gids)))
    again = s.weak_pool(3)
    assert s.bookkeeping_mismatches() == []
    assert sorted(again.tolist()) == sorted(set(pool.tolist()) - set(leaving) | set(joining))


class AlwaysAsk(CFSlice):
    """Covering as before: never sends its weakest rule up, so every covering round asks."""

    def weakest_after_taxes(self) -> None:
        return None


def counting_nominations(cs: ClassifierSystem) -> list[int]:
    """A counter of the nomination round trips `cs` makes from now on."""
    count = [0]
    backend = cs.backend
    nominate = backend.nominate

    def counted(request: NominateRequest) -> Nominations:
        count[0] += 1
        return nominate(request)

    backend.nominate = counted  # type: ignore[method-assign]
    return count


@settings(max_examples=10, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31), partitions=st.integers(1, 3),
       life_tax=st.sampled_from([0.0, 0.004]), bid_tax=st.sampled_from([0.0, 0.01]),
       cycles=st.integers(50, 400))
def test_covering_without_its_round_trip_is_exact(seed: int, partitions: int, life_tax: float,
                                                  bid_tax: float, cycles: int,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Partitions that matched nothing send their weakest rule after the cycle's taxes, and
    the coordinator covers without a nomination round when all did: the same decisions,
    states and population as when every covering round asks (a small weak pool, so the
    pool's bound is often reached by a rounding tie and the partitions must say so)."""
    monkeypatch.setattr(cfslice, "_WEAK_POOL_SIZE", 0)
    fast, asking, _ = covering_pair(seed, partitions, life_tax, bid_tax, cycles)
    assert fast.population().sha256() == asking.population().sha256()
    assert fast.state == asking.state
    check_invariants(fast)


@pytest.mark.parametrize("life_tax", [0.0, 0.004])
def test_covering_rounds_skip_their_round_trip(life_tax: float) -> None:
    fast, _, saved = covering_pair(1, 2, life_tax, 0.01, 300)
    assert fast.state.cover_rounds > 30 and saved > fast.state.cover_rounds // 3


def covering_pair(seed: int, partitions: int, life_tax: float, bid_tax: float,
                  cycles: int) -> tuple[ClassifierSystem, ClassifierSystem, int]:
    """The same run with and without covering's shortcut, checked cycle by cycle, and the
    nomination round trips the shortcut saved."""
    params = ICSParams(k=7, tag_bits=2, effector_bits=3, population=150, cover=True,
                       steady_window=4, life_tax=life_tax, bid_tax=bid_tax)
    fast, asking = (system(params, seed, partitions, kind) for kind in (CFSlice, AlwaysAsk))
    counts = counting_nominations(fast), counting_nominations(asking)
    for t in range(cycles):
        sensor = rng.base_key(seed, rng.Stream.TASK, t) & 0x7F  # many messages nothing matches
        reward = 10.0 if (sensor ^ t) & 1 else -5.0
        assert fast.decide((sensor,)) == asking.decide((sensor,))
        assert fast.slice_stats == asking.slice_stats
        fast.reinforce(reward)
        asking.reinforce(reward)
    return fast, asking, counts[1][0] - counts[0][0]
