"""`alecsys experiment NAME|FILE.yaml` and `alecsys demo`: run the paper's experiments."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from alecsys_net.edge.argtypes import finite_float
from alecsys_net.errors import CliError


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("experiment", help="run a paper experiment (table1, table3) or a "
                              "YAML experiment file")
    p.add_argument("name", nargs="?", help="built-in experiment (table1, table3, speed, demo, "
                   "robot: see --list), all (table1, table3 and speed into OUT/NAME) or a YAML "
                   "file")
    p.add_argument("--list", action="store_true", help="list the built-in experiments and what "
                   "of the paper each reproduces")
    _common(p)
    p.add_argument("--save-populations", metavar="DIR", help="write every classifier system's "
                   "final state per run to DIR/CONFIG/run-R/CS.msgpack, with CS.json beside it "
                   "(parameters, seeds, profile, command line); `initial:` in an experiment "
                   "file starts from them, `alecsys rules` prints them")
    p.add_argument("--lesion", help="robot only: none, noise, inverted-eyes, blind-eye, "
                   "bad-motors or all (default all)")
    p.add_argument("--trainer", help="robot only: intention, result or both (default both)")
    p.add_argument("--serial", action="store_true", help="robot only: drive a bench-robot "
                   "process through the bridge and a pseudo-terminal instead of in-process")
    p.add_argument("--run", help="robot only: also publish the telemetry live on "
                   "alecsys/RUN/telemetry/status for `alecsys view --run RUN`")
    p.add_argument("--listen", action="append", default=[], metavar="EP", help="robot only, "
                   "with --run: Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:17600")
    p.add_argument("--connect", action="append", default=[], metavar="EP", help="robot only, "
                   "with --run: Zenoh endpoint to connect to")
    p.add_argument("--hosts", metavar="HOSTS.yaml", help="spread the runs over the `alecsys "
                   "host` agents this file lists (built-in experiments, in-process engine; "
                   "docs/deploy.md); the results equal a local --jobs run")
    p.set_defaults(handler=run)
    r = subparsers.add_parser("experiment-run", help="one run of a built-in experiment, "
                              "started by a host agent for `experiment --hosts`; hands its "
                              "result back over Zenoh")
    for flag, kind in (("--run", str), ("--role", str), ("--connect", str),
                       ("--experiment", str), ("--config", str), ("--index", int),
                       ("--seed", int), ("--scale", finite_float)):
        r.add_argument(flag, type=kind, required=True)
    r.add_argument("--profile", choices=("paper", "tuned"))
    r.set_defaults(handler=run_remote)
    d = subparsers.add_parser("demo", help="the main job: a short real experiment (Table 1's "
                              "ML=1 row against the peers) on worker processes over Zenoh")
    _common(d)
    d.set_defaults(handler=run_demo, name="demo", out_default="out/demo")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, help="replications per configuration (default: the "
                   "experiment's)")
    p.add_argument("--seed", type=int, help="base seed (default: the experiment's)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel (processes)")
    p.add_argument("--out", help="output folder (default out/NAME)")
    p.add_argument("--scale", type=finite_float, default=1.0,
                   help="multiply every phase's cycles by this (e.g. 0.2 for a smoke run)")
    p.add_argument("--workers", type=int, default=0,
                   help="run each classifier system on this many worker processes over Zenoh "
                   "(0: in-process)")
    p.add_argument("--topology", default="auto",
                   help="worker topology: tree:F, torus:RxC, star or auto (the default: star "
                        "while the workers fit this machine's cores with one to spare)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--profile", choices=("paper", "tuned"), help="paper: the paper's ICS and "
                   "protocol only; tuned: this project's improvements (default: the "
                   "experiment file's profile, else paper; the robot study: paper follows "
                   "section 6, see docs/robot.md)")


def run_demo(args: argparse.Namespace) -> int:
    if args.workers == 0:
        args.workers = 3
    if args.runs is None:
        args.runs = 3
    return run(args)


ALL = ("table1", "table3", "speed")
"""What `alecsys experiment all` runs, each into its own folder under --out."""


def run_all(args: argparse.Namespace) -> int:
    """Table 1, Table 3 and the speed experiment in turn; one summary line each."""
    base = Path(args.out or "out")
    started = time.perf_counter()
    docs = {}
    for name in ALL:
        one = argparse.Namespace(**{**vars(args), "name": name, "out": str(base / name),
                                    "json": True})
        docs[name] = _run_one(one, quiet=True)
    total = time.perf_counter() - started
    if args.json:
        print(json.dumps({"experiments": docs, "seconds": total}))
    else:
        for name, doc in docs.items():
            print(f"{name}: {doc['seconds']:.0f} s, report {base / name / 'report.md'}")
        print(f"all: {total:.0f} s")
    return 0


def list_experiments() -> int:
    from alecsys_net.experiments.spec import CATALOGUE

    width = max(map(len, CATALOGUE))
    for name, what in CATALOGUE.items():
        print(f"{name:<{width}}  {what}")
    return 0


def run(args: argparse.Namespace) -> int:
    if getattr(args, "list", False):
        return list_experiments()
    if args.name is None:
        raise CliError("name an experiment (built-in or a YAML file); --list shows the "
                       "built-ins")
    if args.name == "all":
        return run_all(args)
    if args.name == "robot":
        if getattr(args, "save_populations", None):
            raise CliError("--save-populations is for the YAML experiments, not robot")
        from alecsys_net.robot_bridge.study.command import run_cli

        return run_cli(args)
    _run_one(args)
    return 0


def _run_one(args: argparse.Namespace, quiet: bool = False) -> dict[str, Any]:
    """One experiment into its output folder; returns the summary object (--json's)."""
    from tqdm import tqdm

    from alecsys_net.edge.files import check_output
    from alecsys_net.experiments.report import RunInfo, engine_words, write_outputs
    from alecsys_net.experiments.runner import run_experiment
    from alecsys_net.experiments.spec import resolve
    from alecsys_net.fleet.engine_spec import EngineSpec
    from alecsys_net.workers.local import zenoh_engine

    experiment = resolve(args.name, args.profile)
    if args.runs is not None and args.runs < 1:
        raise CliError(f"--runs must be at least 1, got {args.runs}")
    if args.jobs < 1:
        raise CliError(f"--jobs must be at least 1, got {args.jobs}")
    if not 0 < args.scale <= 100:
        raise CliError(f"--scale must be in (0, 100], got {args.scale}")
    if args.workers < 0:
        raise CliError(f"--workers must be >= 0, got {args.workers}")
    if args.scale != 1.0:
        experiment = scaled(experiment, args.scale)
    engine = zenoh_engine(args.workers, args.topology) if args.workers else EngineSpec()
    runs = experiment.runs if args.runs is None else args.runs
    out = check_output(args.out or getattr(args, "out_default", None)
                       or f"out/{experiment.name}", "--out", "folder")
    wanted = getattr(args, "save_populations", None)  # `alecsys demo` has no such flag
    pops = check_output(wanted, "--save-populations", "folder") if wanted else None
    hosts = _hosts(args) if getattr(args, "hosts", None) else None
    total = runs * len(experiment.configs)
    bar = tqdm(total=total, unit="run", desc=experiment.name, file=sys.stderr,
               disable=args.json and not sys.stderr.isatty())
    started = time.perf_counter()
    save = None
    if pops:
        from alecsys_net.experiments.saved import SaveTo, provenance

        save = SaveTo(pops, provenance(
            sys.argv[1:], profile=getattr(args, "profile", None), workers=args.workers,
            topology=engine.topology if args.workers else None, scale=args.scale))
    try:
        if hosts is not None:
            results = _spread(args, hosts, experiment, runs, lambda r: bar.update(1))
        else:
            results = run_experiment(experiment, runs=runs, seed=args.seed, jobs=args.jobs,
                                     engine=engine, on_done=lambda r: bar.update(1), save=save)
    finally:
        bar.close()
    words = engine_words(engine.kind, engine.partitions, engine.topology)
    if hosts is not None:
        words += f", spread over hosts {', '.join(h.name for h in hosts.hosts)}"
    jobs = sum(h.slots for h in hosts.hosts) if hosts is not None else args.jobs
    info = RunInfo(words, experiment.seed if args.seed is None else args.seed, jobs,
                   args.scale)
    doc = write_outputs(out, experiment, results, time.perf_counter() - started, info)
    if quiet:
        return doc
    if args.json:
        print(json.dumps(doc))
    else:
        print((out / "report.md").read_text())
        print(f"written to {out}/ (report.md, results.json, runs.csv, curves.csv, *.png)")
    return doc


def scaled(experiment: Any, factor: float) -> Any:
    """The same experiment with every phase's cycles (at least 1), and its settling stretch,
    multiplied by `factor`."""
    configs = tuple(dataclasses.replace(c, phases=tuple(
        p.with_cycles(max(1, round(p.cycles * factor))) for p in c.phases))
        for c in experiment.configs)
    return dataclasses.replace(experiment, configs=configs)


def _hosts(args: argparse.Namespace) -> Any:
    """The checked ``--hosts`` file, before anything runs."""
    from alecsys_net.deploy.spread import load_hosts
    from alecsys_net.experiments.spec import builtin_names

    if args.name not in builtin_names():
        raise CliError(f"--hosts runs the built-in experiments ({', '.join(builtin_names())}),"
                       f" not {args.name!r}: a host has only its own files")
    if args.workers or getattr(args, "save_populations", None):
        raise CliError("--hosts runs each run in-process on its host: no --workers or "
                       "--save-populations")
    if args.jobs != 1:
        raise CliError("--jobs is for runs on this machine; with --hosts give each host "
                       "`slots:` in the hosts file")
    return load_hosts(args.hosts)


def _spread(args: argparse.Namespace, hosts: Any, experiment: Any, runs: int,
            on_done: Any) -> list[Any]:
    """The runs on the host agents of ``--hosts`` (`deploy.spread`)."""
    from alecsys_net.deploy.spread import spread

    seed = experiment.seed if args.seed is None else args.seed
    tasks = [(c.name, i) for c in experiment.configs for i in range(runs)]

    def argv(task: tuple[str, int], run: str, role: str) -> list[str]:
        out = ["experiment-run", "--run", run, "--role", role, "--connect", hosts.listen,
               "--experiment", args.name, "--config", task[0], "--index", str(task[1]),
               "--seed", str(seed), "--scale", repr(float(args.scale))]
        return out + (["--profile", args.profile] if args.profile else [])

    return spread(hosts, tasks, argv, on_done)


def run_remote(args: argparse.Namespace) -> int:
    """`experiment-run`: one (configuration, run) in-process, its result handed in."""
    from alecsys_net.deploy.spread import hand_in, to_message
    from alecsys_net.experiments.runner import run_one
    from alecsys_net.experiments.spec import resolve

    experiment = resolve(args.experiment, args.profile)
    if args.scale != 1.0:
        experiment = scaled(experiment, args.scale)
    config = next((c for c in experiment.configs if c.name == args.config), None)
    if config is None:
        raise CliError(f"{args.experiment} has no configuration {args.config!r}")
    result = run_one(config, args.index, args.seed, curve_bin=experiment.curve_bin)
    hand_in(args.connect, args.run, to_message(args.role, result))
    return 0
