"""Cycles per second and CPU per cycle of a launched fleet (issue 17): the paper's monolithic
fleet (deploy/examples/paper-monolithic.yaml: CS-global of 300 rules in 3 partitions, the
simulated world as a service), launched from this process, every configuration side by
side in interleaved rounds (the machine is shared: absolute figures drift, ratios hold).

Configurations: whether a reinforcement travels with the next decide (one coordinator round
trip per cycle, `deploy.remote_cs.MERGE_REINFORCE`) or on its own (two), how the hot fleet
messages travel (`fleet.layout`: fixed binary layout or the codec; ALECSYS_HOT_LAYOUT in the
spawned processes' environment), how the coordinator and workers receive (a pump thread per
subscription, or blocking on Zenoh's channel: their `--receive`) and the CS's topology (the
file's, tree:2 or star) and whether the coordinator holds a slice (``coordinator_slice``).
"before" is the launched fleet as it was when issue 17 was filed (tree:2 over 3 worker
processes, separate reinforce, codec, pump threads); "file" is the fleet file as it is;
"file-process" the same with every coordinator in its own process (`coordinator: process`).
Every configuration must print the same population_sha256.

- cycles/s and CPU ms/cycle: `launch --json`'s window (LaunchTiming), from the end of the
  first world step to the end of the run, CPU summed over the launcher and every process it
  started (coordinator, workers, environment).

    python bench/launch_speed.py [--file deploy/examples/paper-monolithic.yaml]
        [--cycles 600] [--rounds 3] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
from dataclasses import dataclass
from pathlib import Path

from alecsys_net.deploy import launcher, remote_cs
from alecsys_net.deploy.launcher import LaunchTiming, launch
from alecsys_net.deploy.schema import Fleet, parse_fleet
from alecsys_net.fleet.layout import use_layout
from alecsys_net.net.transport import Receive


@dataclass(frozen=True)
class Config:
    name: str
    merge: bool
    layout: str
    receive: Receive = "blocking"
    topology: str | None = "tree:2"
    """Every CS on this topology (None: the file's)."""
    coordinator_slice: bool | None = False
    """``coordinator_slice`` of every CS of 2 or more workers (None: the file's)."""
    low_latency: bool = False
    """``zenoh: low_latency: true`` instead of the file's setting."""
    in_launcher: bool | None = False
    """``coordinator: launcher`` for every CS (no coordinator process) or ``process``
    (None: the file's)."""

    @property
    def rewrite(self) -> tuple[str | None, bool | None, bool, bool | None]:
        """What of the fleet file this configuration changes (configurations that change
        the same share one parsed fleet)."""
        return self.topology, self.coordinator_slice, self.low_latency, self.in_launcher


# "before" and the issue-17 steps are the paper's fleet as filed: tree:2, 3 worker processes
CONFIGS = [Config("before", False, "codec", "pump"), Config("merged", True, "codec", "pump"),
           Config("fixed", False, "fixed", "pump"), Config("blocking", False, "codec"),
           Config("after", True, "fixed"), Config("after+star", True, "fixed", topology="star"),
           Config("after+lowlatency", True, "fixed", low_latency=True),
           Config("after+slice", True, "fixed", coordinator_slice=True),
           Config("file-process", True, "fixed", topology=None, coordinator_slice=None),
           Config("file", True, "fixed", topology=None, coordinator_slice=None,
                  in_launcher=None)]


def cut(path: str, cycles: int, topology: str | None = None,
        coordinator_slice: bool | None = None, low_latency: bool = False,
        in_launcher: bool | None = False) -> Fleet:
    """The fleet file with every phase cut to ``cycles`` (one replication), its classifier
    systems on ``topology`` and ``coordinator_slice`` (None: the file's), on Zenoh's
    low-latency transport if ``low_latency``, their coordinators in the launcher if
    ``in_launcher``, in their own processes if False (None: where the file says)."""
    text = Path(path).read_text()
    text = re.sub(r"cycles: *\d+", f"cycles: {cycles}", text)
    text = re.sub(r"replications: *\d+", "replications: 1", text)
    if topology is not None:
        text = re.sub(r"topology: *\S+", f"topology: {topology}", text)
    if low_latency:
        text = re.sub(r"^zenoh:\n", "zenoh:\n  low_latency: true\n", text, flags=re.M)
    if coordinator_slice is not None:
        text = re.sub(r"^ +coordinator_slice: *\S+ *(#.*)?\n", "", text, flags=re.M)
        if coordinator_slice:
            text = re.sub(r"^( +)workers: *([2-9]|\d\d+) *(#.*)?$",
                          r"\g<0>\n\1coordinator_slice: true", text, flags=re.M)
    if in_launcher is not None:
        text = re.sub(r"^ +coordinator: *\S+ *(#.*)?\n", "", text, flags=re.M)
    if in_launcher:
        text = re.sub(r"^( +)workers: *\d+ *(#.*)?$", r"\g<0>\n\1coordinator: launcher", text,
                      flags=re.M)
    return parse_fleet(text, path)


def measure(cfg: Config, fleet: Fleet, out: Path) -> tuple[LaunchTiming, str]:
    remote_cs.MERGE_REINFORCE = cfg.merge
    use_layout(cfg.layout)
    launcher.FLEET_RECEIVE = cfg.receive
    launched = launch(fleet, log=lambda _text: None, out=out)
    sha = ",".join(f"{k}:{v[:12]}" for k, v in launched.results[-1].population_sha256.items())
    return launched.timings[0], sha


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--file", default="deploy/examples/paper-monolithic.yaml")
    parser.add_argument("--cycles", type=int, default=600, help="cycles of every phase")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help=f"configurations to run, of {[c.name for c in CONFIGS]}")
    args = parser.parse_args()
    configs = [c for c in CONFIGS if args.only is None or c.name in args.only]
    fleets = {c.rewrite: cut(args.file, args.cycles, *c.rewrite) for c in configs}
    got: dict[Config, list[LaunchTiming]] = {c: [] for c in configs}
    shas: dict[Config, set[str]] = {c: set() for c in configs}
    with tempfile.TemporaryDirectory(prefix="alecsys-launch-bench-") as tmp:
        for r in range(args.rounds):
            for cfg in configs:
                timing, sha = measure(cfg, fleets[cfg.rewrite], Path(tmp) / cfg.name)
                got[cfg].append(timing)
                shas[cfg].add(sha)
                print(f"round {r + 1} {cfg.name}: {timing.cycles_per_second:,.1f} cycles/s, "
                      f"{timing.cpu_ms_per_cycle:.3f} CPU ms/cycle over {timing.cycles} cycles "
                      f"({timing.cpu_processes} processes), {sha}", flush=True)
    med = statistics.median
    base = got[configs[0]]
    print(f"\n{args.file}, every phase {args.cycles} cycles; medians of {args.rounds} "
          f"interleaved rounds\n")
    print("| configuration | reinforce | hot layout | receive | topology | cycles/s | vs first | "
          "CPU ms/cycle | vs first | population_sha256 |\n"
          "|---|---|---|---|---|---:|---:|---:|---:|---|")
    for cfg, timings in got.items():
        cps = med([t.cycles_per_second for t in timings])
        cpu = med([t.cpu_ms_per_cycle for t in timings])
        b_cps = med([t.cycles_per_second for t in base])
        b_cpu = med([t.cpu_ms_per_cycle for t in base])
        topology = ((cfg.topology or "file's")
                    + (", low latency" if cfg.low_latency else "")
                    + {True: ", coordinator slice", False: "", None: ", file's slice"}[
                        cfg.coordinator_slice]
                    + {True: ", coordinator in the launcher", False: "",
                       None: ", file's coordinator"}[cfg.in_launcher])
        print(f"| {cfg.name} | {'with decide' if cfg.merge else 'alone'} | {cfg.layout} | "
              f"{cfg.receive} | {topology} | {cps:,.1f} | {cps / b_cps:.2f}x | {cpu:.3f} | "
              f"{cpu / b_cpu:.2f}x | "
              f"{' '.join(sorted(shas[cfg]))} |")


if __name__ == "__main__":
    main()
