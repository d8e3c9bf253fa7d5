"""Cycles per second and CPU per cycle of the distributed engine over Zenoh on localhost
(issues 5 and 17), every configuration side by side in one run.

Two tasks (`--task`): `mux`, the 6-multiplexer of `alecsys mux` with its own parameters
(k = 6, no tags, life tax 0.005, no covering; the issue's configuration `alecsys mux
--population 300 --workers 3`), and `cover`, the task of bench/engine_speed.py (k = 9, 2 tag
bits, a random 7-bit sensor message each cycle, +10 / -15, covering on: most of its cycles
add a covering round trip, a stress test of the GA path).  On a machine shared with other jobs
absolute figures drift by 2x from minute to minute, so the configurations are measured in
interleaved rounds (every configuration once per round, in a fresh fleet) and the table shows
medians and each configuration's ratio to the first one (today's: tree:3, every partition on a
worker process, a pump thread per subscription).  Receive paths (ZenohConfig.receive): pump
(a thread per subscription), callback (Zenoh's network thread fills the FIFO; leaf workers step
in it), blocking (the reader blocks on Zenoh's channel itself).  Hot layout: how CycleMsg and
UpMsg travel, "fixed" (alecsys_net/fleet/layout.py) or "codec" (msgpack, as before; set for
the coordinator and its workers through ALECSYS_HOT_LAYOUT).  "+lowlatency": Zenoh's
low-latency transport (the CS fleet's default now; every other configuration here runs
without it, as before).

- cycles/s: wall clock of the timed window (after a warm-up).
- CPU ms/cycle: user + system CPU of every process of the fleet (this coordinator and each
  worker, /proc/<pid>/stat) over the window, divided by its cycles: on 2 cores the fleet is
  bound by this, not by hop latency.
- puts/cycle: wire messages per cycle, counted from the topology: per round trip one down
  put to all the roots (`down/roots`), one forward per non-root worker, one up per worker;
  a GA or covering round adds a round trip.

    python bench/distributed_speed.py [--task mux|cover] [--rules 300] [--partitions 3]
        [--rounds 5] [--seconds 2] [--message-list 1] [--only NAME ...]
    python bench/distributed_speed.py --scaling [--task cover|mux] [--rules 1000000]
        [--rounds 3] [--seconds 4 | --cycles WARM TIMED] [--config NAME]

`--scaling` measures instead 1 and 2 workers at L = 1 and L = 4 (today's configuration, or
`--config`; with a coordinator-slice configuration, as `alecsys mux --workers N` defaults to
for 2-4 workers, the 2-partition fleet is the coordinator's slice and one worker process, and
the 1-partition fleet one worker process holding every rule), all four interleaved in each
round, and prints each pair's 2-vs-1 ratio (issue 17:
>= 1.5x at L = 1, >= 1.8x at L = 4).  `--cycles WARM TIMED` times cycles WARM .. WARM + TIMED
instead of `--seconds`: at 10^6 rules a GA round takes seconds, and a time window holds one
or none by chance.  `--task` defaults to `mux` for the configuration table
and to `cover` for `--scaling` (as measured since issue 17 was filed).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.layout import use_layout
from alecsys_net.ics import rng
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.inprocess import in_process_cs
from alecsys_net.ics.multiplexer import MuxTrainer, mux_params, stimulus
from alecsys_net.ics.params import ICSParams
from alecsys_net.net.procs import cpu_seconds
from alecsys_net.net.transport import Receive
from alecsys_net.workers.local import zenoh_fleet


def target(sensor: int) -> int:
    return (sensor ^ (sensor >> 3)) & 0b1111


def cover_step(cs: ClassifierSystem, cycle: int, seed: int) -> None:
    """One cycle of the covering task: a random 7-bit sensor message, +10 / -15."""
    sensor = rng.base_key(seed, rng.Stream.TASK, cycle) & 0x7F
    decision = cs.decide((sensor,))
    cs.reinforce(10.0 if decision.action == target(sensor) else -15.0)


_MUX = MuxTrainer(2)


def mux_step(cs: ClassifierSystem, cycle: int, seed: int) -> None:
    """One cycle of `alecsys mux` (6-multiplexer, +10 / -10)."""
    message = stimulus(seed, cycle, _MUX.address_bits)
    cs.reinforce(_MUX.reinforcement(message, cs.decide((message,)).action)[0])


def cover_params(population: int, message_list: int = 1) -> ICSParams:
    return ICSParams(k=9, tag_bits=2, effector_bits=4, message_list=message_list,
                     population=population, cover=True)


def mux_task_params(population: int, message_list: int = 1) -> ICSParams:
    return mux_params(2, population=population, message_list=message_list)


@dataclass(frozen=True)
class Task:
    name: str
    describe: str
    params: Callable[[int, int], ICSParams]
    step: Callable[[ClassifierSystem, int, int], None]


TASKS = {
    "mux": Task("mux", "the 6-multiplexer of `alecsys mux` (life tax 0.005, no covering)",
                mux_task_params, mux_step),
    "cover": Task("cover", "the covering task (k = 9, +10 / -15, covering on)", cover_params,
                  cover_step),
}


def drive(cs: ClassifierSystem, seconds: float, start: int = 0, seed: int = 1,
          step: Callable[[ClassifierSystem, int, int], None] = cover_step,
          count: int | None = None) -> tuple[int, float]:
    """Run for about ``seconds``, or exactly ``count`` cycles; (cycles, elapsed s)."""
    cycles = 0
    started = time.perf_counter()
    if count is not None:
        for cycle in range(start, start + count):
            step(cs, cycle, seed)
        return count, time.perf_counter() - started
    deadline = started + seconds
    while True:
        for _ in range(20):
            step(cs, start + cycles, seed)
            cycles += 1
        if time.perf_counter() >= deadline:
            return cycles, time.perf_counter() - started


@dataclass(frozen=True)
class Config:
    name: str
    topology: str
    coordinator_slice: bool
    receive: Receive
    inprocess: bool = False
    layout: str = "fixed"
    """How the hot messages travel: "fixed" (fleet.layout) or "codec" (msgpack, as before)."""
    low_latency: bool = False
    """Zenoh's low-latency transport (no fragmentation: only for fleets whose messages all
    stay under 64 KB, such as these 300 rules)."""

    def processes(self, partitions: int) -> int:
        return 1 if self.inprocess else 1 + partitions - int(self.coordinator_slice)


CONFIGS = [
    Config("today", "tree:3", False, "pump", layout="codec"),
    Config("blocking", "tree:3", False, "blocking"),
    Config("slice", "tree:3", True, "pump"),
    Config("star", "star", False, "pump"),
    Config("star+slice", "star", True, "pump"),
    Config("star+slice+callback", "star", True, "callback"),
    Config("star+slice+blocking+codec", "star", True, "blocking", layout="codec"),
    Config("star+slice+blocking", "star", True, "blocking"),
    Config("star+slice+blocking+lowlatency", "star", True, "blocking", low_latency=True),
    Config("star+blocking+lowlatency", "star", False, "blocking", low_latency=True),
    Config("in-process", "-", False, "pump", inprocess=True),
]


@dataclass
class Sample:
    cps: float
    cpu_ms: float
    puts: float
    rounds: int = 0
    """GA and covering rounds in the timed window."""


@dataclass(frozen=True)
class Cycles:
    """A timed window of fixed cycles: cycles ``warm`` .. ``warm + timed`` after cycles
    0 .. ``warm`` untimed.  Every configuration then times the same cycles and so the same GA
    rounds; at 10^6 rules a GA round takes seconds, so the ratio of two time windows
    depends on whether one of them happened to hold a GA round."""

    warm: int
    timed: int


def measure(cfg: Config, task: Task, params: ICSParams, partitions: int, seconds: float,
            warmup: float | None = None, cycles_window: Cycles | None = None) -> Sample:
    """One fresh fleet (or in-process system): warm up, then time a window (``seconds``
    after ``warmup`` seconds, or ``cycles_window``)."""
    warmup = min(1.0, seconds / 3) if warmup is None else warmup
    warm_count, timed_count = ((None, None) if cycles_window is None
                               else (cycles_window.warm, cycles_window.timed))
    if cfg.inprocess:
        cs = in_process_cs(params, 1, partitions)
        warm, _ = drive(cs, warmup, step=task.step, count=warm_count)
        cpu = cpu_seconds()
        cycles, elapsed = drive(cs, seconds, start=warm, step=task.step, count=timed_count)
        return Sample(cycles / elapsed, 1e3 * (cpu_seconds() - cpu) / cycles, 0.0)
    use_layout(cfg.layout)
    backend = zenoh_fleet(params, 1, name="bench", workers=partitions, topology=cfg.topology,
                          coordinator_slice=cfg.coordinator_slice,
                          receive=cfg.receive, low_latency=cfg.low_latency)
    cs = ClassifierSystem(params, 1, backend)
    try:
        # routes, caches, first GA rounds
        warm, _ = drive(cs, warmup, step=task.step, count=warm_count)
        pids = _pids(backend)
        backend.timing.reset()
        cpu = cpu_seconds(pids)
        cycles, elapsed = drive(cs, seconds, start=warm, step=task.step, count=timed_count)
        cpu = cpu_seconds(pids) - cpu
        rounds = backend.timing.nominate_rounds
    finally:
        backend.close()
    remote, roots = backend.topology.workers, len(backend.topology.roots())
    per_round = 1 + (remote - roots) + remote  # one down put to the roots, forwards, ups
    puts = per_round * (cycles + rounds) / cycles
    return Sample(cycles / elapsed, 1e3 * cpu / cycles, puts, rounds)


def _pids(backend: DistributedBackend) -> list[int]:
    return list(getattr(backend.workers, "pids", []))


HEADER = ("| configuration | topology | coordinator slice | receive path | processes | "
          "hot layout | cycles/s | vs today | CPU ms/cycle | vs today | puts/cycle |\n"
          "|---|---|---|---|---:|---|---:|---:|---:|---:|---:|")


def table(results: dict[Config, list[Sample]], partitions: int) -> str:
    med: Callable[[list[float]], float] = statistics.median
    base = results.get(CONFIGS[0])
    rows = [HEADER]
    for cfg, samples in results.items():
        cps, cpu = med([s.cps for s in samples]), med([s.cpu_ms for s in samples])
        vs_cps = f"{cps / med([s.cps for s in base]):.2f}x" if base else "-"
        vs_cpu = f"{cpu / med([s.cpu_ms for s in base]):.2f}x" if base else "-"
        path = "-" if cfg.inprocess else cfg.receive
        own = "-" if cfg.inprocess else ("on" if cfg.coordinator_slice else "off")
        rows.append(f"| {cfg.name} | {cfg.topology} | {own} | {path} | "
                    f"{cfg.processes(partitions)} | {'-' if cfg.inprocess else cfg.layout} | "
                    f"{cps:,.0f} | {vs_cps} | {cpu:.3f} | "
                    f"{vs_cpu} | {med([s.puts for s in samples]):.1f} |")
    return "\n".join(rows)


SCALING_HEADER = ("| L | workers | cycles/s | CPU ms/cycle | 2 workers vs 1 (cycles/s) | "
                  "puts/cycle |\n|---:|---:|---:|---:|---:|---:|")


def scaling(task: Task, rules: int, rounds: int, seconds: float, warmup: float,
            cfg: Config, cycles_window: Cycles | None = None) -> str:
    """1 and 2 workers at L = 1 and 4, interleaved; the table with each L's 2-vs-1 ratio."""
    runs = [(m, w) for m in (1, 4) for w in (1, 2)]
    results: dict[tuple[int, int], list[Sample]] = {run: [] for run in runs}
    for r in range(rounds):
        for m, w in runs:
            # one partition has no second one for the coordinator to hold: one remote worker
            # holds it all, as `alecsys mux --workers 1` does
            fleet = cfg if w > 1 else dataclasses.replace(cfg, coordinator_slice=False)
            s = measure(fleet, task, task.params(rules, m), w, seconds, warmup, cycles_window)
            results[(m, w)].append(s)
            print(f"round {r + 1} L={m} workers={w}: {s.cps:,.1f} cycles/s, "
                  f"{s.cpu_ms:.3f} CPU ms/cycle, {s.rounds} GA or covering rounds", flush=True)
    med: Callable[[list[float]], float] = statistics.median
    rows = [SCALING_HEADER]
    for m, w in runs:
        samples = results[(m, w)]
        cps = med([s.cps for s in samples])
        # the ratio of each round's pair (measured seconds apart), then their median
        pairs = zip(results[(m, 1)], samples, strict=True)
        ratio = "-" if w == 1 else f"{med([b.cps / a.cps for a, b in pairs]):.2f}x"
        rows.append(f"| {m} | {w} | {cps:,.1f} | {med([s.cpu_ms for s in samples]):.2f} | "
                    f"{ratio} | {med([s.puts for s in samples]):.1f} |")
    window = (f"{seconds:g} s after {warmup:g} s of warm-up" if cycles_window is None else
              f"cycles {cycles_window.warm:,}-{cycles_window.warm + cycles_window.timed:,} "
              f"(the same GA rounds in every run)")
    return (f"{rules:,} rules, {cfg.name} configuration ({cfg.topology}, receive {cfg.receive}), "
            f"{task.describe}; medians of {rounds} interleaved rounds of {window}\n\n"
            + "\n".join(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TASKS), default=None,
                        help="mux (default) or cover (default with --scaling)")
    parser.add_argument("--rules", type=int, default=300)
    parser.add_argument("--partitions", type=int, default=3,
                        help="partitions of the population (workers, counting the "
                        "coordinator's slice where it holds one)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved repeats")
    parser.add_argument("--seconds", type=float, default=2.0, help="timed window per run")
    parser.add_argument("--message-list", type=int, default=1, help="L")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help=f"configurations to run, of {[c.name for c in CONFIGS]}")
    parser.add_argument("--scaling", action="store_true",
                        help="1 vs 2 workers at L = 1 and 4 instead (--rules defaults to 10^6)")
    parser.add_argument("--config", default=CONFIGS[0].name,
                        choices=[c.name for c in CONFIGS if not c.inprocess],
                        help="--scaling: the configuration of both fleets (default today's; "
                        "with a coordinator slice, the 1-worker fleet has none)")
    parser.add_argument("--warmup", type=float, default=None,
                        help="warm-up seconds per run (default: min(1, seconds / 3); "
                        "3 with --scaling, so that the match cache fills)")
    parser.add_argument("--cycles", type=int, nargs=2, metavar=("WARM", "TIMED"),
                        help="--scaling: time cycles WARM .. WARM + TIMED instead of a time "
                        "window (the same GA rounds in every run)")
    args = parser.parse_args()
    if args.scaling:
        rules = 10**6 if args.rules == 300 else args.rules
        config = next(c for c in CONFIGS if c.name == args.config)
        print(scaling(TASKS[args.task or "cover"], rules, args.rounds, args.seconds,
                      3.0 if args.warmup is None else args.warmup, config,
                      None if args.cycles is None else Cycles(*args.cycles)))
        return
    configs = [c for c in CONFIGS if args.only is None or c.name in args.only]
    if args.partitions < 2:  # a coordinator slice needs a second partition
        configs = [c for c in configs if not c.coordinator_slice]
    task = TASKS[args.task or "mux"]
    params = task.params(args.rules, args.message_list)
    results: dict[Config, list[Sample]] = {c: [] for c in configs}
    for r in range(args.rounds):
        for cfg in configs:
            s = measure(cfg, task, params, args.partitions, args.seconds)
            results[cfg].append(s)
            print(f"round {r + 1} {cfg.name}: {s.cps:,.0f} cycles/s, {s.cpu_ms:.3f} CPU ms/cycle",
                  flush=True)
    print(f"\n{args.rules:,} rules, {args.partitions} partitions, L = {args.message_list}, "
          f"{task.describe}; medians of {args.rounds} interleaved rounds of "
          f"{args.seconds:g} s\n")
    print(table(results, args.partitions))


if __name__ == "__main__":
    main()
