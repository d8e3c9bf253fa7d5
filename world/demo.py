"""Run a hand-written controller in the world and measure P (the engine of `world-demo`), the
share of predator appearances in which the mouse reached the lair, and the best constant move."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from alecsys_net.world.config import WorldConfig
from alecsys_net.world.controllers import CONTROLLERS, MOVES, Controller, constant
from alecsys_net.world.reinforcement import PerformanceCounter, RPKind, is_correct
from alecsys_net.world.sim import StepOutcome, World

TRAIL = 200
SELECTION_CYCLES = 1000
"""Cycles each constant move is tried for on each selection seed."""


@dataclass
class LairCounter:
    """Predator appearances, and those in which the mouse got into the lair while it was
    heard (footnote 5 assumes it always has the time).  An appearance still going on, lair
    not reached, when the run ends is left out: it may yet be reached."""

    appearances: int = 0
    reached: int = 0
    _heard: bool = False
    _inside: bool = False

    def record(self, outcome: StepOutcome) -> None:
        """Count one move (its `predator` is the bit sensed before the move)."""
        if outcome.predator and not self._heard:
            self.appearances += 1
            self._inside = False
        if outcome.predator and not outcome.sensors.lair_far and not self._inside:
            self._inside = True
            self.reached += 1
        self._heard = outcome.predator

    @property
    def fraction(self) -> float | None:
        """Reached / finished-or-reached appearances, None when there was none."""
        pending = int(self._heard and not self._inside)
        counted = self.appearances - pending
        return self.reached / counted if counted else None


@dataclass
class DemoRun:
    """What one controller run measured."""

    counter: PerformanceCounter
    lair: LairCounter
    frames: list[np.ndarray]
    last: np.ndarray | None


def run_policy(controller: Controller, cycles: int, seed: int, config: WorldConfig,
               keep_frames: bool = False, frame_every: int = 1, draw: bool = True,
               on_cycle: Callable[[int], None] | None = None) -> DemoRun:
    """`cycles` moves of `controller` from `reset(seed)`; its random draws come from
    `[seed, 1]`, so a controller's run does not depend on the world's generator.
    ``on_cycle(i)`` is called after each move."""
    from alecsys_net.world.render import draw_frame

    world = World(config)
    rng = np.random.default_rng([seed, 1])
    sensors = world.reset(seed)
    run = DemoRun(PerformanceCounter(), LairCounter(), [], None)
    trail: deque[tuple[float, float]] = deque(maxlen=TRAIL)
    for i in range(cycles):
        outcome = world.step(*controller(sensors, rng))
        run.counter.record(outcome)
        run.lair.record(outcome)
        sensors = outcome.sensors
        trail.append((outcome.scene.mouse.x, outcome.scene.mouse.y))
        if keep_frames and outcome.cycle % frame_every == 0:
            run.frames.append(draw_frame(config, outcome.scene, list(trail)))
        if on_cycle is not None:
            on_cycle(i)
    if draw:
        run.last = draw_frame(config, world.scene(), list(trail))
    return run


def run_controller(policy: str, cycles: int, seed: int, config: WorldConfig | None = None,
                   keep_frames: bool = False, frame_every: int = 1,
                   on_cycle: Callable[[int], None] | None = None,
                   ) -> tuple[PerformanceCounter, list[np.ndarray], np.ndarray]:
    """Counter over `cycles` moves of a named controller, the kept frames, and a picture of
    the final state; ``on_cycle(i)`` after each move (progress: drawing frames is the slow
    part)."""
    cfg = config if config is not None else WorldConfig()
    run = run_policy(CONTROLLERS[policy], cycles, seed, cfg, keep_frames, frame_every,
                     on_cycle=on_cycle)
    assert run.last is not None
    return run.counter, run.frames, run.last


def constant_score(move: int, config: WorldConfig, kind: RPKind, seeds: Sequence[int],
                   cycles: int = SELECTION_CYCLES) -> float:
    """Share of rewarded moves (RP `kind`) of the constant move over the seeds' worlds."""
    ok = _rewarded(move, config, kind, seeds, cycles)
    return ok / (len(seeds) * cycles)


def _rewarded(move: int, config: WorldConfig, kind: RPKind, seeds: Sequence[int],
              cycles: int, give_up_below: int = -1) -> int:
    """Rewarded moves of the constant move over the seeds' worlds, or -1 as soon as even
    rewards for every remaining move would leave it at or below ``give_up_below``."""
    ok, left = 0, len(seeds) * cycles
    step = MOVES[move]
    for seed in seeds:
        world = World(config)
        world.reset(seed)
        for _ in range(cycles):
            ok += is_correct(kind, world.step(*step))
            left -= 1
            if ok + left <= give_up_below:
                return -1
    return ok


def best_constant_move(config: WorldConfig, kind: RPKind, seeds: Sequence[int],
                       cycles: int = SELECTION_CYCLES) -> tuple[int, list[float]]:
    """The constant move with the highest score on the selection `seeds` (the lowest index
    on a tie), and every move's score: a ceiling for learners that settle on one move,
    chosen on seeds that are not the ones it is then measured on."""
    if not seeds:
        raise ValueError("best_constant_move needs at least one selection seed")
    scores = [constant_score(m, config, kind, seeds, cycles) for m in range(len(MOVES))]
    return int(np.argmax(scores)), scores


PRESCREEN_CYCLES = 100
"""Cycles of the first selection seed on which `choose_constant_move` orders the moves."""


def choose_constant_move(config: WorldConfig, kind: RPKind, seeds: Sequence[int],
                         cycles: int = SELECTION_CYCLES) -> int:
    """The move of `best_constant_move`, found with less simulation: the moves are tried in
    the order of a short prescreen, and a move is dropped as soon as it can no longer beat
    the best so far (a later index must beat it strictly, an earlier one may tie), so the
    choice is the same one."""
    if not seeds:
        raise ValueError("choose_constant_move needs at least one selection seed")
    screen = [_rewarded(m, config, kind, seeds[:1], min(cycles, PRESCREEN_CYCLES))
              for m in range(len(MOVES))]
    best, best_ok = -1, -1
    for m in sorted(range(len(MOVES)), key=lambda m: (-screen[m], m)):
        # m < best may tie the best (the lowest index wins a tie); m > best must beat it
        ok = _rewarded(m, config, kind, seeds, cycles, best_ok - 1 if m < best else best_ok)
        if ok > best_ok or (ok == best_ok and m < best):
            best, best_ok = m, ok
    return best


def selection_seeds(seed: int, count: int = 3) -> list[int]:
    """The world seeds the best constant move of `world-demo --seed seed` is chosen on:
    never `seed` itself, and different for every seed."""
    return [(seed + 1) * 1000 + i for i in range(count)]


def constant_controller(config: WorldConfig, seed: int, kind: RPKind = RPKind.GLOBAL
                        ) -> tuple[int, Controller]:
    """The best constant move for `world-demo --seed seed`, chosen on `selection_seeds`."""
    move, _ = best_constant_move(config, kind, selection_seeds(seed))
    return move, constant(move)
