"""Runs experiments: each (configuration, run) is one independent job, seeded from its index.

A run walks its configuration's phases (learn, freeze, test) in the world, collecting the
learning curve under the phase's trainer and, in test phases, P = rewarded moves / moves
(section 5.1).  Jobs run in parallel in spawned processes (`--jobs`); the results are the same
whatever the number of jobs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from alecsys_net import rng
from alecsys_net.engine_spec import EngineSpec
from alecsys_net.experiments.agents import DEFAULT_PARAMS, build_agent
from alecsys_net.experiments.spec import Experiment, RunConfig
from alecsys_net.params import ICSParams
from world.config import WorldConfig
from world.reinforcement import PerformanceCounter, Policy, ReinforcementProgram, RPKind
from world.sim import World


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

    def as_dict(self) -> dict[str, Any]:
        return {"config": self.config, "run": self.run, "seed": self.seed, "P": self.P,
                "curve": self.curve, "population_sha256": self.population_sha256,
                "seconds": self.seconds}


def params_of(config: RunConfig) -> dict[str, ICSParams]:
    return {name: config.cs.get(name, default) for name, default in DEFAULT_PARAMS.items()}


IN_PROCESS = EngineSpec()


def run_one(config: RunConfig, run: int, base_seed: int, engine: EngineSpec = IN_PROCESS,
            curve_bin: int = 10, keep_actions: bool = False) -> RunResult:
    started = time.perf_counter()
    seed = derive_seed(base_seed, run)
    seeds = {name: derive_seed(seed, name)
             for name in ("global", "play", "hide", "switch", "effector")}
    cs_params = params_of(config)
    if "global" in config.cs and config.architecture == "play-cs":
        cs_params["play-cs"] = config.cs["global"]
    agent = build_agent(config.architecture, cs_params, seeds, engine, config.q_learning)
    policy = Policy(config.policy)
    curve: list[bool] = []
    counter = PerformanceCounter()
    actions: list[int] = []
    try:
        world: World | None = None
        for index, phase in enumerate(config.phases):
            trainer = ReinforcementProgram(RPKind(phase.rp), policy, config.reward,
                                           config.punishment)
            world_config = WorldConfig.from_dict({**config.world,
                                                  "predator_mode": phase.predator})
            if world is None or world.config != world_config:
                world = World(world_config)
                sensors = world.reset(derive_seed(seed, "world", index))
            learning = _learning_names(config, phase.learn)
            for cycle in range(phase.cycles):
                if phase.episode and cycle and cycle % phase.episode == 0:
                    sensors = world.reset(derive_seed(seed, "episode", index, cycle))
                left, right = agent.act(sensors, phase.driver)
                outcome = world.step(left, right)
                reward = trainer(outcome)
                agent.reinforce(_everyone(reward), learning)
                sensors = outcome.sensors
                if keep_actions:
                    actions.append(left * 4 + right)
                if phase.test:
                    counter.record(outcome)
                else:
                    curve.append(trainer.correct(outcome))
        hashes = agent.population_sha256()
    finally:
        agent.close()
    return RunResult(config.name, run, seed,
                     {"global": counter.P, "play": counter.P_play, "hide": counter.P_hide},
                     _binned(curve, curve_bin), hashes, time.perf_counter() - started, actions)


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


def _job(args: tuple[RunConfig, int, int, EngineSpec, int]) -> RunResult:
    config, run, seed, engine, curve_bin = args
    return run_one(config, run, seed, engine, curve_bin)


def run_experiment(experiment: Experiment, runs: int | None = None, seed: int | None = None,
                   jobs: int = 1, engine: EngineSpec = IN_PROCESS,
                   on_done: Callable[[RunResult], None] | None = None) -> list[RunResult]:
    """Every (configuration, run) of the experiment, in a stable order."""
    runs = experiment.runs if runs is None else runs
    seed = experiment.seed if seed is None else seed
    tasks = [(c, r, seed, engine, experiment.curve_bin)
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
