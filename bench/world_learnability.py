"""Can a reactive policy over the play sensor bits learn RP-play, and does top speed matter?

For the playing task (no predator) at mouse top speed 1, 2 and 4 (light at 2) it prints P_play
of: random moves; the best constant move; the best reactive policy over the 8 play situations
(light region x far/close), found by asking every move's verdict in every visited situation
(`World.try_move`), taking the argmax per situation and repeating on the states that policy
visits (with 25 % random moves), best of the iterations; the scripted controller; and tabular
Q-learning (alpha 0.2, gamma 0.3, epsilon 0.1, +10/-15) after 1000 learning cycles, over the 3
play bits and over all 7 bits (the experiments' `q-learning` peer).  Tuning seeds 1000-1999.

    python bench/world_learnability.py [--world '{"kinematics": "arc", "wheel_base": 2.0}']

``--paper-ics`` asks instead whether the paper profile's ICS (Table 1's R&P ML=1 play-cs as
it was before 2026-12-22: 300 rules, life tax 0.005, the motor-bit reading of the tags) can
learn here (docs/experiments.md, "Why the paper profile stays at its floors"): per far
situation, how many moves beat the +10/-15 break-even under random moves and on the states a
following controller visits; how often a random population holds a matcher with a right move,
and a motor rule with a right move that matches no other far situation; and the test P of the
ICS seeded with all 128 (situation, move) motor rules, GA on and off.  ``--population-sweep``
runs Table 1's rp-ml1 and or-ml1 with that former play-cs (paper profile, tuning seed 1000, 8
runs) at population sizes 300 to 4000.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from alecsys_net.experiments.agents import Effector, TabularQ, play_message
from alecsys_net.experiments.runner import run_one
from alecsys_net.experiments.spec import resolve
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.inprocess import InProcessBackend
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population, random_population
from alecsys_net.world.config import WorldConfig
from alecsys_net.world.controllers import MOVES, scripted
from alecsys_net.world.encoding import decode_motor, encode_motor
from alecsys_net.world.sensors import Sensors
from alecsys_net.world.sim import World

Policy = Callable[[Sensors, np.random.Generator], tuple[int, int]]
SEEDS = (1000, 1001, 1002)
CYCLES = 1000


def play_state(s: Sensors) -> int:
    """The 3 play bits (light region, far) as 0..7."""
    return (int(s.light_pos) << 1) | int(s.light_far)


def all_bits(s: Sensors) -> int:
    """All 7 sensor bits as 0..127."""
    return int("".join(map(str, s.bits())), 2)


def p_play(cfg: WorldConfig, policy: Policy, seeds: Sequence[int]) -> float:
    """Mean P_play of a controller over fresh worlds."""
    ok = 0
    for seed in seeds:
        world, rng = World(cfg), np.random.default_rng(seed)
        sensors = world.reset(seed)
        for _ in range(CYCLES):
            outcome = world.step(*policy(sensors, rng))
            ok += outcome.play_ok
            sensors = outcome.sensors
    return ok / (CYCLES * len(seeds))


def random_moves(sensors: Sensors, rng: np.random.Generator) -> tuple[int, int]:
    return MOVES[int(rng.integers(16))]


def always(move: tuple[int, int]) -> Policy:
    return lambda sensors, rng: move


def table_policy(table: np.ndarray) -> Policy:
    return lambda sensors, rng: MOVES[int(table[play_state(sensors)])]


def move_rates(cfg: WorldConfig, behave: Policy, explore: float = 0.25) -> np.ndarray:
    """Each move's reward rate in each play situation, over the situations `behave` visits."""
    hits, visits = np.zeros((8, 16)), np.zeros(8)
    for seed in SEEDS:
        world, rng = World(cfg), np.random.default_rng(seed + 7)
        sensors = world.reset(seed)
        for _ in range(CYCLES):
            state = play_state(sensors)
            visits[state] += 1
            for action, move in enumerate(MOVES):
                hits[state, action] += world.try_move(*move).play_ok
            move = random_moves(sensors, rng) if rng.random() < explore else behave(sensors, rng)
            sensors = world.step(*move).sensors
    return hits / np.maximum(visits, 1)[:, None]


def best_reactive(cfg: WorldConfig, iterations: int = 3) -> float:
    """P_play of the best argmax policy over `iterations` rounds, on seeds apart."""
    behave: Policy = random_moves
    best = 0.0
    for _ in range(iterations):
        behave = table_policy(move_rates(cfg, behave).argmax(axis=1))
        best = max(best, p_play(cfg, behave, [s + 500 for s in SEEDS]))
    return best


def q_learning(cfg: WorldConfig, encode: Callable[[Sensors], int], states: int,
               seeds: Sequence[int]) -> tuple[float, float]:
    """Mean and sd of the test P_play after 1000 learning cycles."""
    scores = []
    for seed in seeds:
        world = World(cfg)
        q = TabularQ(states, 16, np.random.default_rng(seed), 0.2, 0.3, 0.1)
        state = encode(world.reset(seed))
        for _ in range(CYCLES):
            action = q.choose(state, explore=True)
            outcome = world.step(*MOVES[action])
            following = encode(outcome.sensors)
            q.update(state, action, 10.0 if outcome.play_ok else -15.0, following)
            state = following
        ok = 0
        for _ in range(CYCLES):
            outcome = world.step(*MOVES[q.choose(state, explore=False)])
            ok += outcome.play_ok
            state = encode(outcome.sensors)
        scores.append(ok / CYCLES)
    return float(np.mean(scores)), float(np.std(scores))


def row(cfg: WorldConfig) -> list[str]:
    """The probe's figures for one world."""
    constant = max(p_play(cfg, always(m), SEEDS[:2]) for m in MOVES)
    q_seeds = range(1010, 1030)
    q3 = q_learning(cfg, play_state, 8, q_seeds)
    q7 = q_learning(cfg, all_bits, 128, q_seeds)
    figures = [p_play(cfg, random_moves, SEEDS), constant, best_reactive(cfg),
               p_play(cfg, scripted, SEEDS)]
    return ([f"{v:.3f}" for v in figures]
            + [f"{q3[0]:.3f} ± {q3[1]:.3f}", f"{q7[0]:.3f} ± {q7[1]:.3f}"])


FAR = {1: "not seen", 3: "right", 5: "left", 7: "ahead"}
"""The far play situations (play_state) by the light's region."""
BREAK_EVEN = 0.6
"""+10 / -15: a move rewarded more often than this gains strength on average."""
PLAY_CS = ICSParams(k=6, tag_bits=2, effector_bits=4, life_tax=0.005, message_list=1)
"""The former play-cs, which the probes of docs/experiments.md describe (today's: 1000 rules,
life tax 0.001, `motor_tag=False`, experiments.agents.DEFAULT_PARAMS)."""


def right_moves(cfg: WorldConfig) -> dict[int, set[int]]:
    """Per far situation, the moves above the break-even on a following controller's states
    (printing both counts)."""
    under_random, following = move_rates(cfg, random_moves), move_rates(cfg, scripted)
    out = {}
    for state, name in FAR.items():
        out[state] = {m for m in range(16) if following[state, m] > BREAK_EVEN}
        print(f"light {name}, far: moves above {BREAK_EVEN} under random moves "
              f"{int((under_random[state] > BREAK_EVEN).sum())}, following "
              f"{len(out[state])} (best {following[state].max():.2f})")
    return out


def matchers(pop: Population, state: int) -> NDArray[np.bool_]:
    """Rules whose both conditions match the play detector message of ``state``."""
    message = np.uint64(state << 1)
    return (((message ^ pop.value1) & pop.care1) == 0) & (((message ^ pop.value2) & pop.care2)
                                                          == 0)


def coverage(right: dict[int, set[int]], populations: int = 40) -> None:
    """How many random populations hold a motor rule with a right move for each situation,
    and one that, besides, matches no other far situation (a general rule's strength mixes
    the situations it matches, so it cannot hold a move that is right in only one)."""
    held = dict.fromkeys(right, 0)
    specific = dict.fromkeys(right, 0)
    for seed in range(1000, 1000 + populations):
        pop = random_population(PLAY_CS, seed, np.arange(PLAY_CS.population, dtype=np.int64))
        motor = ((pop.action >> np.uint64(PLAY_CS.k - 1)) & np.uint64(1)) == 1
        move = np.array([MOVES.index(decode_motor(int(a) & 15)) for a in pop.action])
        far_matches = {state: matchers(pop, state) for state in FAR}
        for state, moves in right.items():
            good = far_matches[state] & motor & np.isin(move, sorted(moves))
            others = np.any([m for s, m in far_matches.items() if s != state], axis=0)
            held[state] += bool(good.any())
            specific[state] += bool((good & ~others).any())
    for state in right:
        print(f"light {FAR[state]}, far: a right move among the matchers in {held[state]} of "
              f"{populations} random populations, in a rule matching no other far situation "
              f"in {specific[state]}")


def seeded_run(cfg: WorldConfig, params: ICSParams, seed: int) -> float:
    """Test P after 1000 learning cycles, the first 128 rules replaced by every (situation,
    move) motor rule: condition 1 the exact detector message, condition 2 all '#'."""
    pop = random_population(params, seed, np.arange(params.population, dtype=np.int64))
    for row, (state, move) in enumerate((s, m) for s in range(8) for m in MOVES):
        pop.care1[row], pop.value1[row] = np.uint64(2 ** params.k - 1), np.uint64(state << 1)
        pop.care2[row] = pop.value2[row] = np.uint64(0)
        pop.action[row] = np.uint64(encode_motor(*move))  # MOTOR_TAG: a motor rule
    cs = ClassifierSystem(params, seed, InProcessBackend(params, seed, [CFSlice(params, seed,
                                                                                  pop)]))
    world, effector = World(cfg), Effector(seed + 1)
    sensors, ok = world.reset(seed), 0
    for t in range(2 * CYCLES):
        cs.frozen = t >= CYCLES
        outcome = world.step(*effector(cs.decide((play_message(sensors),)).action))
        cs.reinforce(10.0 if outcome.play_ok else -15.0)
        ok += t >= CYCLES and outcome.play_ok
        sensors = outcome.sensors
    return ok / CYCLES


def paper_ics(cfg: WorldConfig, runs: int = 8) -> None:
    coverage(right_moves(cfg))
    for label, params in (("GA on", PLAY_CS), ("GA off", PLAY_CS.replace(ga=False,
                                                                          mutespec=False))):
        scores = [seeded_run(cfg, params, 1000 + r) for r in range(runs)]
        print(f"seeded with every (situation, move) motor rule, {label}: test P "
              f"{np.mean(scores):.3f} ± {np.std(scores):.3f} over {runs} runs")


def population_sweep(sizes: Sequence[int] = (300, 1000, 2000, 4000), runs: int = 8) -> None:
    """Table 1's rp-ml1 and or-ml1 under the paper profile with the former play-cs at other
    population sizes (test P over ``runs`` runs of tuning seed 1000): more random rules, more
    situation-specific ones."""
    experiment = resolve("table1", "paper")
    for name in ("rp-ml1", "or-ml1"):
        config = next(c for c in experiment.configs if c.name == name)
        for size in sizes:
            sized = dataclasses.replace(config, cs={"global": PLAY_CS.replace(population=size)})
            scores = []
            for run in range(runs):
                p = run_one(sized, run, 1000).P["global"]
                assert p is not None  # a configuration with a test phase
                scores.append(p)
            print(f"{name}, {size} rules: test P {np.mean(scores):.3f} ± {np.std(scores):.3f} "
                  f"(runs {' '.join(f'{p:.2f}' for p in scores)})", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="{}", help="WorldConfig overrides as JSON")
    parser.add_argument("--paper-ics", action="store_true",
                        help="the paper profile's ICS in this world (top speed 2)")
    parser.add_argument("--population-sweep", action="store_true",
                        help="Table 1's rp-ml1 and or-ml1 (paper profile) at 300-4000 rules")
    args = parser.parse_args()
    overrides = json.loads(args.world)
    start = time.perf_counter()
    if args.population_sweep:
        population_sweep()
        print(f"{time.perf_counter() - start:.1f} s")
        return
    if args.paper_ics:
        paper_ics(WorldConfig(**{**overrides, "predator_mode": "never"}))
        print(f"{time.perf_counter() - start:.1f} s")
        return
    print(f"world {overrides or 'default'} (playing task, tuning seeds 1000-1029)")
    print("| top speed | random | best constant | best reactive | scripted | Q 3 bits | Q 7 bits |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for speed in (1.0, 2.0, 4.0):
        cfg = WorldConfig(**{**overrides, "predator_mode": "never", "mouse_speed": speed})
        print(f"| {speed:g} | " + " | ".join(row(cfg)) + " |", flush=True)
    print(f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
