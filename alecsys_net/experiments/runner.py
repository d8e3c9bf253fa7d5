"""Runs experiments: each (configuration, run) is one independent job, seeded from its index.

A run walks its configuration's phases (learn, freeze, test) in the world, collecting the
learning curve under the phase's trainer and, in test phases, P = rewarded moves / moves
(section 5.1).  Jobs run in parallel in spawned processes (`--jobs`); the results are the same
whatever the number of jobs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any, Protocol

import numpy as np

from alecsys_net.experiments.agents import (
    Agent,
    CSBuilder,
    Effector,
    SingleCS,
    SwitchArchitecture,
    build_agent,
    profile_params,
)
from alecsys_net.experiments.saved import (
    Continuation,
    InitialBuilder,
    SaveTo,
    continuation,
    effector_state,
    restore_effector,
    save_run,
)
from alecsys_net.experiments.spec import Experiment, Phase, RunConfig
from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.ics import rng
from alecsys_net.ics.params import ICSParams
from alecsys_net.world.config import WorldConfig
from alecsys_net.world.demo import choose_constant_move
from alecsys_net.world.reinforcement import PerformanceCounter, Policy, ReinforcementProgram, RPKind
from alecsys_net.world.sensors import Sensors
from alecsys_net.world.sim import StepOutcome, World

__all__ = ["CycleEvent", "RunResult", "derive_seed", "run_experiment", "run_one"]


def derive_seed(seed: int, *words: int | str) -> int:
    """A 31-bit seed from a base seed and a path of words (run index, CS name, phase...)."""
    h = seed
    for word in words:
        w = word if isinstance(word, int) else int.from_bytes(word.encode()[:8], "little")
        h = rng.base_key(h, rng.Stream.TASK, w)
    return h & 0x7FFFFFFF


@dataclass
class RunResult:
    config: str
    run: int
    seed: int
    P: dict[str, float | None]
    curve: list[float]
    """Mean correctness (under the phase's trainer) over bins of `curve_bin` learning cycles."""
    population_sha256: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    actions: list[int] = field(default_factory=list)
    """The applied moves (left*4+right), kept only when asked (exactness tests)."""
    control: dict[str, dict[str, dict[str, int]]] = field(default_factory=dict)
    """phase -> classifier system -> {cycles, fallback, standby}: `ControlCounter`."""
    test_phases: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {"config": self.config, "run": self.run, "seed": self.seed, "P": self.P,
                "curve": self.curve, "population_sha256": self.population_sha256,
                "seconds": self.seconds, "control": self.control}

    def test_fallback_rates(self) -> dict[str, float]:
        """Per classifier system, its fallback moves over the cycles it was in control in the
        test phases."""
        return fallback_rates(self.control, self.test_phases)


def fallback_rates(control: dict[str, dict[str, dict[str, int]]],
                   phases: tuple[str, ...] | None) -> dict[str, float]:
    """Fallback moves / cycles in control, per classifier system, summed over ``phases``
    (None: every phase)."""
    totals: dict[str, list[int]] = {}
    for phase, per_cs in control.items():
        if phases is not None and phase not in phases:
            continue
        for cs, c in per_cs.items():
            t = totals.setdefault(cs, [0, 0])
            t[0] += c["cycles"]
            t[1] += c["fallback"]
    return {cs: f / n for cs, (n, f) in totals.items() if n}


class ControlCounter:
    """Per classifier system: the cycles its decision made (part of) the move, how many of
    them it proposed nothing (a fallback: the effector's random move, or CS-switch's default
    CS-play) and how many an inactive rule stood in (docs/engine.md, dynamic rule set)."""

    def __init__(self) -> None:
        self.counts: dict[str, dict[str, int]] = {}

    def record(self, agent: Agent) -> None:
        for name, decision in agent.in_control():
            c = self.counts.setdefault(name, {"cycles": 0, "fallback": 0, "standby": 0})
            c["cycles"] += 1
            if decision is None or decision.action is None:
                c["fallback"] += 1
            elif decision.standby:
                c["standby"] += 1


class BehaviourCounter:
    """P of each basic behaviour over the moves where it was in control (5.1): for the switch
    architecture, the basic CS that CS-switch chose; for one CS (monolithic, play-cs, peers),
    by the predator's state (hiding while it is heard, else playing).  A move counts as
    rewarded when the test session's trainer rewards it."""

    def __init__(self) -> None:
        self.moves = {"play": 0, "hide": 0}
        self.ok = {"play": 0, "hide": 0}

    def record(self, agent: Agent, outcome: StepOutcome, ok: bool) -> None:
        if isinstance(agent, SwitchArchitecture) and agent.driver == "all":
            behaviour = agent.chosen
        else:
            behaviour = "hide" if outcome.predator else "play"
        self.moves[behaviour] += 1
        self.ok[behaviour] += ok

    def P(self, behaviour: str) -> float | None:
        return self.ok[behaviour] / self.moves[behaviour] if self.moves[behaviour] else None


def params_of(config: RunConfig) -> dict[str, ICSParams]:
    defaults = profile_params(config.profile)
    return {name: config.cs.get(name, default) for name, default in defaults.items()}


IN_PROCESS = EngineSpec()


class WorldLike(Protocol):
    """What a run needs of a world: World itself, or a client of a world service."""

    config: WorldConfig

    def reset(self, seed: int) -> Sensors: ...

    def step(self, left: int, right: int) -> StepOutcome: ...


WorldFactory = Callable[[WorldConfig, int], WorldLike]
"""Makes the world of a phase: (configuration, slot); slot 1 is the second of two phases
trained at the same time (each needs its own world), 0 otherwise."""


@dataclass(slots=True)
class CycleEvent:
    """One cycle, as an observer (telemetry) sees it after the reinforcement."""

    run_name: str
    config_name: str
    phase: str
    test: bool
    phase_cycle: int
    action: int
    reward: float
    correct: bool
    outcome: StepOutcome
    agent: Agent
    world: WorldLike


CycleObserver = Callable[[CycleEvent], None]
"""Called after every cycle; must be cheap (the telemetry observer rate-limits itself)."""


def _local_world(config: WorldConfig, slot: int) -> WorldLike:
    return World(config)


def run_one(config: RunConfig, run: int, base_seed: int, engine: CSBuilder = IN_PROCESS,
            curve_bin: int = 10, keep_actions: bool = False,
            world_factory: WorldFactory | None = None,
            parallel_training: bool = False,
            observer: CycleObserver | None = None,
            save: SaveTo | None = None) -> RunResult:
    """One run of a configuration.  ``world_factory`` makes each phase's world (default: a
    local World); ``parallel_training`` runs consecutive basic-CS training phases of modular
    shaping at the same time, each in its own world, with the same result as one after the
    other (see `concurrent_groups`).  ``observer`` (telemetry) is called after every cycle.
    The configuration's ``initial`` files start their classifier systems (`saved`); ``save``
    writes every classifier system's final state."""
    started = time.perf_counter()
    seed = derive_seed(base_seed, run)
    seeds = {name: derive_seed(seed, name)
             for name in ("global", "play", "hide", "switch", "effector")}
    cs_params = params_of(config)
    if "global" in config.cs and config.architecture == "play-cs":
        cs_params["play-cs"] = config.cs["global"]
    start = continuation(config.initial)
    if config.initial:
        engine = InitialBuilder(engine, config.initial)
    agent = build_agent(config.architecture, cs_params, seeds, engine, config.q_learning,
                        constant_move_for(config, seed))
    effector = getattr(agent, "effector", None)
    if effector is not None:
        restore_effector(effector, start.effector)
    make_world = world_factory or _local_world
    policy = Policy(config.policy)
    curve: list[bool] = []
    counter = PerformanceCounter()
    behaviours = BehaviourCounter()
    control: dict[str, dict[str, dict[str, int]]] = {}
    actions: list[int] = []
    groups = concurrent_groups(config) if parallel_training else \
        [[i] for i in range(len(config.phases))]
    try:
        world: WorldLike | None = None
        sensors: Sensors | None = None
        for group in groups:
            if len(group) == 1:
                world, sensors, bits, acts = _play_phase(
                    config, group[0], seed, agent, world, sensors, make_world, 0, policy,
                    (counter, behaviours), keep_actions, observer, start.phases_done,
                    control)
            else:
                assert isinstance(agent, SwitchArchitecture)
                world, sensors, bits, acts = _play_together(
                    config, group, seed, agent, world, sensors, make_world, policy,
                    keep_actions, observer, start.phases_done, control)
            curve += bits
            actions += acts
        hashes = agent.population_sha256()
        if save is not None:
            save_run(save, config.name, run, seed, agent, Continuation(
                start.phases_done + len(config.phases),
                None if effector is None else effector_state(effector)))
    finally:
        agent.close()
    return RunResult(config.name, run, seed,
                     {"global": counter.P, "play": behaviours.P("play"),
                      "hide": behaviours.P("hide")},
                     _binned(curve, curve_bin), hashes, time.perf_counter() - started, actions,
                     control, tuple(p.name for p in config.phases if p.test))


CONSTANT_SELECTION_WORLDS = 3


def constant_move_for(config: RunConfig, seed: int) -> int | None:
    """The "constant" peer's move: the best of the 16 under the test phase's trainer and
    world, tried 1000 cycles on each of three worlds seeded apart from the run's own."""
    if config.architecture != "constant":
        return None
    index = next(i for i, p in enumerate(config.phases) if p.test)
    seeds = [derive_seed(seed, "constant", i) for i in range(CONSTANT_SELECTION_WORLDS)]
    return choose_constant_move(_world_config(config, index),
                                RPKind(config.phases[index].rp), seeds)


def _world_config(config: RunConfig, index: int) -> WorldConfig:
    return WorldConfig.from_dict({**config.world, "predator_mode": config.phases[index].predator})


def _play_phase(config: RunConfig, index: int, seed: int, agent: Agent, world: WorldLike | None,
                sensors: Sensors | None, make_world: WorldFactory, slot: int, policy: Policy,
                counters: tuple[PerformanceCounter, BehaviourCounter] | None,
                keep_actions: bool, observer: CycleObserver | None = None,
                phases_before: int = 0,
                control: dict[str, dict[str, dict[str, int]]] | None = None
                ) -> tuple[WorldLike, Sensors, list[bool], list[int]]:
    """Phase ``index``: a fresh world when its configuration differs from the last one's.
    Its world seeds count the ``phases_before`` run (in an earlier file) too.  Who was in
    control, and how often without a rule, goes to ``control[phase name]``."""
    phase = config.phases[index]
    trainer = ReinforcementProgram(RPKind(phase.rp), policy, config.reward, config.punishment)
    world_config = _world_config(config, index)
    if world is None or sensors is None or world.config != world_config:
        world = make_world(world_config, slot)
        sensors = world.reset(derive_seed(seed, "world", phases_before + index))
    learning = _learning_names(config, phase.learn)
    curve: list[bool] = []
    actions: list[int] = []
    in_control = ControlCounter()
    for cycle in range(phase.cycles):
        if phase.episode and cycle and cycle % phase.episode == 0:
            sensors = world.reset(derive_seed(seed, "episode", phases_before + index, cycle))
        seen = sensors
        left, right = agent.act(sensors, phase.driver)
        outcome = world.step(left, right)
        ok = _verdict(trainer, phase, agent, seen, outcome)
        in_control.record(agent)
        reward = trainer.reinforcement(ok)
        agent.reinforce(_everyone(reward), learning, cycle < phase.cycles - phase.settle)
        sensors = outcome.sensors
        if keep_actions:
            actions.append(left * 4 + right)
        if phase.test:
            assert counters is not None
            counters[0].record(outcome)
            counters[1].record(agent, outcome, ok)
            if observer is not None:
                observer(CycleEvent(config.name, config.name, phase.name, True, cycle,
                                    left * 4 + right, reward, ok, outcome, agent, world))
        else:
            curve.append(ok)
            if observer is not None:
                observer(CycleEvent(config.name, config.name, phase.name, False, cycle,
                                    left * 4 + right, reward, ok, outcome, agent, world))
    if control is not None:
        control[phase.name] = in_control.counts
    return world, sensors, curve, actions


def signal_verdict(move_ok: bool, goal: bool, claims: bool) -> bool:
    """The verdict in a `signal` phase.  The driving basic CS's bit to CS-switch must say
    whether its behaviour is the goal in the situation it saw (``claims``): when it is, the
    move is judged too; when it is not, the move does not matter, only the bit."""
    return claims and move_ok if goal else not claims


def _verdict(trainer: ReinforcementProgram, phase: Phase, agent: Agent, seen: Sensors,
             outcome: StepOutcome) -> bool:
    ok = trainer.correct(outcome)
    if not phase.signal:
        return ok
    assert isinstance(agent, (SwitchArchitecture, SingleCS)), "signal needs a switch agent"
    goal = seen.predator if phase.driver == "hide" else not seen.predator
    return signal_verdict(ok, goal, agent.signal(phase.driver) == 1)


def concurrent_groups(config: RunConfig) -> list[list[int]]:
    """The phases, grouped: a group of two is CS-play's and CS-hide's training phases of
    modular shaping (consecutive, each driven and learnt by one basic CS alone), which touch
    disjoint classifier systems.  The second must start a fresh world (its world
    configuration differs from the first's), so that neither sees the other's world; then
    running them at once gives the sequential result (the effector's shared random draws are
    kept in order by `_OrderedEffector`)."""
    groups: list[list[int]] = []
    phases = config.phases
    i = 0
    while i < len(phases):
        a = phases[i]
        if (config.architecture == "switch" and i + 1 < len(phases)
                and _solo(a) and _solo(phases[i + 1]) and a.driver != phases[i + 1].driver
                and _world_config(config, i) != _world_config(config, i + 1)):
            groups.append([i, i + 1])
            i += 2
        else:
            groups.append([i])
            i += 1
    return groups


def _solo(phase: Phase) -> bool:
    return not phase.test and phase.driver in ("play", "hide") and phase.learn in (
        (phase.driver,), ())


class _OrderedEffector(Effector):
    """The shared effector for a phase run concurrently with earlier ones: a random move (the
    only use of the effector's generator) waits until the earlier phases are done, so the
    draws come in the sequential order."""

    def __init__(self, shared: Effector, earlier: list[threading.Event]) -> None:
        self.shared = shared
        self.earlier = earlier

    def __call__(self, bits: int | None) -> tuple[int, int]:
        if bits is None:
            for done in self.earlier:
                done.wait()
        return self.shared(bits)


def _play_together(config: RunConfig, group: list[int], seed: int, agent: SwitchArchitecture,
                   world: WorldLike | None, sensors: Sensors | None, make_world: WorldFactory,
                   policy: Policy, keep_actions: bool,
                   observer: CycleObserver | None = None, phases_before: int = 0,
                   control: dict[str, dict[str, dict[str, int]]] | None = None
                   ) -> tuple[WorldLike, Sensors, list[bool], list[int]]:
    done = [threading.Event() for _ in group]
    counts: list[dict[str, dict[str, dict[str, int]]]] = [{} for _ in group]

    def job(k: int) -> tuple[WorldLike, Sensors, list[bool], list[int]]:
        index = group[k]
        solo = agent.solo(config.phases[index].driver, _OrderedEffector(agent.effector,
                                                                        done[:k]))
        try:
            if k == 0:
                return _play_phase(config, index, seed, solo, world, sensors, make_world, 0,
                                   policy, None, keep_actions, observer, phases_before,
                                   counts[k])
            return _play_phase(config, index, seed, solo, None, None, make_world, k, policy,
                               None, keep_actions, observer, phases_before, counts[k])
        finally:
            done[k].set()

    with ThreadPoolExecutor(max_workers=len(group), thread_name_prefix="phase") as pool:
        outs = [f.result() for f in [pool.submit(job, k) for k in range(len(group))]]
    if control is not None:
        for part in counts:
            control.update(part)
    last_world, last_sensors = outs[-1][0], outs[-1][1]
    return (last_world, last_sensors, [b for o in outs for b in o[2]],
            [a for o in outs for a in o[3]])


def _everyone(reward: float) -> dict[str, float]:
    """The trainer's reinforcement for every classifier system of the architecture; the
    schedule's learning flags decide who takes it (holistic: all; modular: one at a time)."""
    return {"global": reward, "play": reward, "hide": reward, "switch": reward}


def _learning_names(config: RunConfig, learn: tuple[str, ...]) -> tuple[str, ...]:
    if config.architecture in ("switch",):
        return learn
    return ("global",) if learn else ()


def _binned(bits: list[bool], width: int) -> list[float]:
    if not bits:
        return []
    x = np.asarray(bits, dtype=float)
    n = len(x) // width * width
    out = x[:n].reshape(-1, width).mean(axis=1).tolist()
    if n < len(x):
        out.append(float(x[n:].mean()))
    return [round(v, 4) for v in out]


def _job(args: tuple[RunConfig, int, int, EngineSpec, int, SaveTo | None]) -> RunResult:
    config, run, seed, engine, curve_bin, save = args
    return run_one(config, run, seed, engine, curve_bin, save=save)


def run_experiment(experiment: Experiment, runs: int | None = None, seed: int | None = None,
                   jobs: int = 1, engine: EngineSpec = IN_PROCESS,
                   on_done: Callable[[RunResult], None] | None = None,
                   save: SaveTo | None = None) -> list[RunResult]:
    """Every (configuration, run) of the experiment, in a stable order; with ``save``, every
    run's final classifier systems are written there (`saved.save_run`)."""
    runs = experiment.runs if runs is None else runs
    seed = experiment.seed if seed is None else seed
    tasks = [(c, r, seed, engine, experiment.curve_bin, save)
             for c in experiment.configs for r in range(runs)]
    results: list[RunResult] = []
    if jobs <= 1:
        for task in tasks:
            results.append(_job(task))
            if on_done:
                on_done(results[-1])
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_job, t) for t in tasks]
            for future in as_completed(futures):
                results.append(future.result())
                if on_done:
                    on_done(results[-1])
    order = {c.name: i for i, c in enumerate(experiment.configs)}
    return sorted(results, key=lambda r: (order[r.config], r.run))
