"""The scripted controller reaches P >= 0.95 under the global RP; the random one does not."""

from __future__ import annotations

import numpy as np
import pytest

from alecsys_net.world.config import PredatorMode, WorldConfig
from alecsys_net.world.controllers import Controller, constant, random_controller, scripted
from alecsys_net.world.demo import (
    LairCounter,
    best_constant_move,
    choose_constant_move,
    run_controller,
    run_policy,
    selection_seeds,
)
from alecsys_net.world.motion import Pose
from alecsys_net.world.reinforcement import RPKind
from alecsys_net.world.sensors import Region, Sensors
from alecsys_net.world.sim import World

SEEDS = (0, 1, 2, 3)
CYCLES = 2000


@pytest.mark.parametrize("seed", SEEDS)
def test_scripted_controller_reaches_095(seed: int) -> None:
    counter, _, _ = run_controller("scripted", CYCLES, seed)
    assert counter.P is not None and counter.P >= 0.95
    assert counter.hide_moves > 0 and counter.play_moves > 0
    assert counter.P_hide is not None and counter.P_hide >= 0.95


def test_random_controller_is_far_below() -> None:
    counter, _, _ = run_controller("random", CYCLES, 0)
    assert counter.P is not None and counter.P < 0.7


def test_scripted_hides_and_stays_in_the_lair() -> None:
    s = Sensors(Region.AHEAD, True, Region.LEFT, False, True)
    assert scripted(s) == (1, 1)
    assert scripted(s._replace(lair_far=True, lair_pos=Region.AHEAD)) == (3, 3)
    assert scripted(s._replace(predator=False)) == (3, 3)


def test_random_controller_covers_all_moves() -> None:
    rng = np.random.default_rng(0)
    s = Sensors(Region.AHEAD, True, Region.AHEAD, True, False)
    seen = {random_controller(s, rng) for _ in range(500)}
    assert len(seen) == 16


def test_scripted_reaches_the_lair_in_nine_appearances_in_ten() -> None:
    """Footnote 5: the mouse hears the predator early enough to always reach the lair."""
    lair = [run_policy(scripted, 6000, seed, WorldConfig(), draw=False).lair for seed in SEEDS]
    appearances = sum(c.appearances for c in lair)
    assert appearances >= 4 * 19
    assert sum(c.reached for c in lair) >= 0.9 * appearances


def test_lair_counter_counts_an_unfinished_appearance_only_once_reached() -> None:
    counter = LairCounter()
    assert counter.fraction is None
    world = World(WorldConfig(predator_mode="always"))
    world.reset(0)
    world.place(mouse=Pose(20.0, 20.0, 0.0))
    counter.record(world.step(1, 1))
    assert (counter.appearances, counter.reached, counter.fraction) == (1, 0, None)
    world.place(mouse=Pose(95.0, 95.0, 0.0))
    counter.record(world.step(1, 1))
    assert (counter.appearances, counter.reached, counter.fraction) == (1, 1, 1.0)


def play_p(controller: Controller, speed: float, seed: int) -> float:
    config = WorldConfig(predator_mode="never", mouse_speed=speed)
    p = run_policy(controller, CYCLES, seed, config, draw=False).counter.P_play
    assert p is not None
    return p


def test_top_speed_1_makes_playing_impossible_and_4_leaves_more_moves_right() -> None:
    """Paper 4.3: at top speed 1 the light (at 2) runs away; random moves do not care."""
    scripted_p = {s: play_p(scripted, s, 0) for s in (1.0, 2.0, 4.0)}
    assert scripted_p[2.0] >= 0.95 and scripted_p[4.0] >= 0.9
    assert scripted_p[1.0] <= scripted_p[2.0] - 0.2
    random_p = [play_p(random_controller, s, 0) for s in (1.0, 2.0, 4.0)]
    assert max(random_p) - min(random_p) < 0.05 and max(random_p) < 0.75


def test_the_best_constant_move_is_a_floor_chosen_on_other_seeds() -> None:
    config = WorldConfig(predator_mode="never")
    move, scores = best_constant_move(config, RPKind.PLAY, selection_seeds(0), cycles=500)
    assert scores[move] == max(scores) and len(scores) == 16
    assert 0 not in selection_seeds(0) and selection_seeds(0) != selection_seeds(1)
    circle = play_p(constant(0b1011), 2.0, 0)  # (10, 11): an arc, a circle when kept up
    best = play_p(constant(move), 2.0, 0)
    assert max(circle, best) < 0.8 and best < play_p(scripted, 2.0, 0) - 0.2


@pytest.mark.parametrize("kind", list(RPKind))
@pytest.mark.parametrize(("mode", "cycles"), [("never", 60), ("periodic", 150), ("always", 30)])
def test_the_pruned_choice_is_the_best_constant_move(kind: RPKind, mode: PredatorMode,
                                                     cycles: int) -> None:
    """`choose_constant_move` (prescreen order, moves dropped once they cannot win) picks the
    move of the full comparison, ties to the lowest index included (short runs tie often)."""
    config = WorldConfig(predator_mode=mode)
    for seed in (0, 7):
        move, scores = best_constant_move(config, kind, selection_seeds(seed), cycles)
        assert choose_constant_move(config, kind, selection_seeds(seed), cycles) == move
        assert scores.index(max(scores)) == move


def test_constant_controller_ignores_the_sensors() -> None:
    s = Sensors(Region.AHEAD, True, Region.AHEAD, True, False)
    steady = constant(6)
    rng = np.random.default_rng(0)
    assert steady(s, rng) == steady(s._replace(predator=True), rng) == (1, 2)
    with pytest.raises(ValueError, match=r"0\.\.15"):
        constant(16)
