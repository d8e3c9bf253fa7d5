"""Ablations of the tuned profile: each of its differences from `paper` switched off alone.

For Table 1 (R&P and only-rewards at ML 1 and 8) and Table 3 (the four architectures) it runs
the tuned profile as published and once per ablated aid, the same runs and seeds, and prints
the mean global P with its standard deviation and the Mann-Whitney p of each variant against
tuned.  Tuning seeds only (base seed 1000 by default): docs/experiments.md keeps the table.

    python bench/tuned_ablations.py [--runs 20] [--seed 1000] [--jobs 2] [--tables 1 3]
                                    [--only WORD ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from scipy import stats

import alecsys_net.experiments as experiments_package
from alecsys_net.experiments.agents import DEFAULT_PARAMS, TUNED_PARAMS
from alecsys_net.experiments.runner import params_of, run_experiment
from alecsys_net.experiments.spec import Experiment, RunConfig, load_experiment

BUILTIN = Path(experiments_package.__file__).parent / "builtin"
TABLE1 = ("rp-ml1", "or-ml1", "rp-ml8", "or-ml8")
TABLE3 = ("monolithic", "holistic-switch", "modular-switch-short", "modular-switch-long")

Ablation = Callable[[RunConfig], RunConfig]


def no_covering(config: RunConfig) -> RunConfig:
    return dataclasses.replace(config, cs={name: p.replace(cover=False)
                                           for name, p in params_of(config).items()})


def cycle_judge(config: RunConfig) -> RunConfig:
    return dataclasses.replace(config, world={**config.world, "play_judge": "cycle"})


def no_settling(config: RunConfig) -> RunConfig:
    return dataclasses.replace(config, phases=tuple(dataclasses.replace(p, settle=0)
                                                    for p in config.phases))


def paper_hide_training(config: RunConfig) -> RunConfig:
    """CS-hide trained under the paper's periodic predator, its bit not judged."""
    phases = tuple(dataclasses.replace(p, predator="periodic", episode=0, signal=False)
                   if p.name == "train-hide" else p for p in config.phases)
    return dataclasses.replace(config, phases=phases)


def shared_switch_params(config: RunConfig) -> RunConfig:
    """CS-switch on the specificity weights every other CS uses."""
    cs = params_of(config)
    if config.architecture == "switch":
        shared = DEFAULT_PARAMS["switch"]
        cs["switch"] = TUNED_PARAMS["switch"].replace(b1=shared.b1, b2=shared.b2)
    return dataclasses.replace(config, cs=cs)


TABLE1_ABLATIONS: dict[str, Ablation] = {
    "without covering": no_covering,
    "RP-play judged over the whole cycle (`play_judge: cycle`)": cycle_judge,
}
TABLE3_ABLATIONS: dict[str, Ablation] = {
    **TABLE1_ABLATIONS,
    "without settling (`settle: 0`)": no_settling,
    "CS-hide trained as in the paper (periodic predator, no `signal`)": paper_hide_training,
    "CS-switch on the shared parameters": shared_switch_params,
}


def tuned(name: str, configs: tuple[str, ...]) -> Experiment:
    experiment = load_experiment(BUILTIN / f"{name}.yaml", "tuned")
    chosen = tuple(c for c in experiment.configs if c.name in configs)
    return dataclasses.replace(experiment, configs=chosen)


def measure(experiment: Experiment, runs: int, seed: int, jobs: int) -> dict[str, list[float]]:
    results = run_experiment(experiment, runs=runs, seed=seed, jobs=jobs)
    out: dict[str, list[float]] = {}
    for r in results:
        out.setdefault(r.config, []).append(float(r.P["global"] or 0.0))
    return out


def cell(values: list[float], base: list[float] | None) -> str:
    text = f"{statistics.mean(values):.3f} ± {statistics.pstdev(values):.3f}"
    if base is not None and values != base:
        p = stats.mannwhitneyu(values, base, alternative="two-sided").pvalue
        text += f" (p {p:.2g})"
    return text


def table(title: str, experiment: Experiment, ablations: dict[str, Ablation], runs: int,
          seed: int, jobs: int, only: list[str]) -> None:
    names = [c.name for c in experiment.configs]
    base = measure(experiment, runs, seed, jobs)
    print(f"\n{title}: global P, {runs} runs, base seed {seed} (p: Mann-Whitney against tuned)\n")
    print("| variant | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    print("| tuned | " + " | ".join(cell(base[n], None) for n in names) + " |", flush=True)
    for label, ablate in ablations.items():
        if only and not any(word in label for word in only):
            continue
        variant = dataclasses.replace(experiment,
                                      configs=tuple(ablate(c) for c in experiment.configs))
        values = measure(variant, runs, seed, jobs)
        print(f"| {label} | " + " | ".join(cell(values[n], base[n]) for n in names) + " |",
              flush=True)


def main(runs: int, seed: int, jobs: int, tables: list[str], only: list[str]) -> None:
    started = time.perf_counter()
    if "1" in tables:
        table("Table 1", tuned("table1", TABLE1), TABLE1_ABLATIONS, runs, seed, jobs, only)
    if "3" in tables:
        table("Table 3", tuned("table3", TABLE3), TABLE3_ABLATIONS, runs, seed, jobs, only)
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tables", nargs="+", choices=("1", "3"), default=["1", "3"])
    parser.add_argument("--only", nargs="+", default=[], metavar="WORD",
                        help="run only the ablations whose label contains one of these words")
    args = parser.parse_args()
    main(args.runs, args.seed, args.jobs, args.tables, args.only)
