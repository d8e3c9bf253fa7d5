"""Random search of the paper profile's shared ICS parameters on Table 1 (tuning seeds only).

The paper gives none of c_bid, b1/b2, the bid noise, the bid and life taxes, the initial
strength, P(#) or the GA share, and docs/design.md leaves them open.  This draws parameter
sets, measures Table 1's R&P ML=1 with each on a tuning seed, then re-measures the best ones on
other tuning seeds: a real gain survives there, while a lucky draw falls back to the mean.  It
prints both tables (mean test P, and how many runs end below 0.8: the runs are bimodal).
docs/experiments.md keeps the result ("Table 1 under the paper profile: no GA round, three
ways to fail, and a random search").

    python bench/paper_search.py [--draws 120] [--runs 20] [--seed 1000]
                                 [--validate 1001 1002] [--top 8] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import statistics
import time
from pathlib import Path
from typing import Any

import alecsys_net.experiments as experiments_package
from alecsys_net.experiments.runner import params_of, run_experiment
from alecsys_net.experiments.spec import Experiment, RunConfig, load_experiment

BUILTIN = Path(experiments_package.__file__).parent / "builtin"
CONFIG = "rp-ml1"
LOW = 0.8
"""A run below this is in the failing mode of the bimodal runs (docs/experiments.md)."""

Params = dict[str, Any]


def log_uniform(rng: random.Random, low: float, high: float) -> float:
    return float(f"{10 ** rng.uniform(math.log10(low), math.log10(high)):.4g}")


def draw(rng: random.Random) -> Params:
    """One parameter set, over ranges wide around docs/design.md's starting values."""
    b1 = round(rng.uniform(0.1, 0.9), 2)
    return {"c_bid": log_uniform(rng, 0.03, 0.5),
            "bid_tax": rng.choice([0.0, log_uniform(rng, 0.0005, 0.05)]),
            "life_tax": rng.choice([0.0, 0.0005, 0.001, 0.002]),
            "initial_strength": log_uniform(rng, 5, 100),
            "bid_noise": log_uniform(rng, 0.02, 2.0),
            "b1": b1, "b2": round(1 - b1, 2),
            "p_dont_care": round(rng.uniform(0.3, 0.7), 2),
            "ga_share": round(rng.uniform(0.05, 0.3), 2)}


def variant(base: RunConfig, index: int, params: Params) -> RunConfig:
    cs = {name: p.replace(**params) for name, p in params_of(base).items()}
    return dataclasses.replace(base, name=f"draw-{index}", cs=cs)


def measure(base: RunConfig, candidates: list[Params], runs: int, seed: int,
            jobs: int) -> list[list[float]]:
    """Test P of every run of every candidate (one process pool for all of them)."""
    experiment = Experiment(name="paper-search", runs=runs, seed=seed, curve_bin=10,
                            configs=tuple(variant(base, i, p) for i, p in enumerate(candidates)))
    by_name: dict[str, list[float]] = {}
    for r in run_experiment(experiment, jobs=jobs):
        by_name.setdefault(r.config, []).append(float(r.P["global"] or 0.0))
    return [by_name[f"draw-{i}"] for i in range(len(candidates))]


def describe(params: Params) -> str:
    return ", ".join(f"{k} {v}" for k, v in params.items()) or "the paper profile"


def summary(values: list[float]) -> str:
    return f"{statistics.mean(values):.3f} ({sum(v < LOW for v in values)} < {LOW})"


def main(draws: int, runs: int, seed: int, validate: list[int], top: int, jobs: int) -> None:
    started = time.perf_counter()
    base = next(c for c in load_experiment(BUILTIN / "table1.yaml", "paper").configs
                if c.name == CONFIG)
    rng = random.Random(seed)
    candidates: list[Params] = [{}] + [draw(rng) for _ in range(draws)]
    scores = measure(base, candidates, runs, seed, jobs)
    ranked = sorted(range(len(candidates)), key=lambda i: -statistics.mean(scores[i]))
    print(f"\nTable 1 {CONFIG}, paper profile, {runs} runs, tuning seed {seed}: the paper "
          f"profile and the best {top} of {draws} draws (mean test P, runs below {LOW})\n")
    print("| rank | parameters | P |\n|---:|---|---:|")
    print(f"| - | {describe({})} | {summary(scores[0])} |")
    chosen = [i for i in ranked if i][:top]
    for rank, i in enumerate(chosen, 1):
        print(f"| {rank} | {describe(candidates[i])} | {summary(scores[i])} |")
    every = [statistics.mean(s) for s in scores[1:]]
    print(f"\nall {draws} draws: mean {statistics.mean(every):.3f}, "
          f"min {min(every):.3f}, max {max(every):.3f}", flush=True)
    if not validate:
        return
    again = [measure(base, [candidates[i] for i in [0, *chosen]], runs, s, jobs)
             for s in validate]
    heads = " | ".join(f"seed {s}" for s in validate)
    print(f"\nThe same sets on tuning seeds {', '.join(map(str, validate))} ({runs} runs "
          f"each)\n\n| rank | seed {seed} | {heads} | mean of the new seeds |\n|---:|"
          + "---:|" * (len(validate) + 2))
    for row, i in enumerate([0, *chosen]):
        fresh = [statistics.mean(again[v][row]) for v in range(len(validate))]
        cells = " | ".join(summary(again[v][row]) for v in range(len(validate)))
        print(f"| {row or '-'} | {statistics.mean(scores[i]):.3f} | {cells} | "
              f"{statistics.mean(fresh):.3f} |")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=120)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000, help="a tuning seed (1000-1999)")
    parser.add_argument("--validate", type=int, nargs="*", default=[1001, 1002],
                        metavar="SEED", help="tuning seeds to re-measure the best on")
    parser.add_argument("--top", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    for s in [args.seed, *args.validate]:
        if not 1000 <= s <= 1999:
            parser.error(f"seed {s} is not a tuning seed (1000-1999): the published tables "
                         "use the others")
    main(args.draws, args.runs, args.seed, args.validate, args.top, args.jobs)
