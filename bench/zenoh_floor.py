"""The floor under every distributed cycle: one Zenoh publish/subscribe round trip between two
Python processes on localhost, wall time and CPU of each end (issue 17).

A fleet cycle of the star with the coordinator's slice is one down put (Zenoh fans it out to
every remote worker) and one answer per remote worker, so its CPU can be no lower than what
these round trips cost plus the classifier system's own work in-process.  Each row runs a fresh
pair of processes: the ping side (this process, raw zenoh-python, a declared publisher and a
FIFO channel it blocks on) sends a 200-byte payload and waits for it to come back; the pong
side answers either with raw zenoh-python (`raw`) or through this project's transport
(`ZenohTransport`, blocking receive: `transport`), so the difference is the transport's own
cost.  CPU is user + system time of each process over the timed window (/proc/<pid>/stat and
os.times), every thread included.

With ``--pongs N`` the ping side's one put reaches N pong processes (one endpoint each) and
it waits for all N answers, each on its own key and channel: the messages of one cycle of
the star with the coordinator's slice and N remote workers (``--pongs 2`` for 3 partitions).

    python bench/zenoh_floor.py [--round-trips 5000] [--rounds 2] [--pongs 1]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass

import zenoh

from alecsys_net.net.procs import cpu_seconds, free_port
from alecsys_net.net.zenoh import ZenohConfig, ZenohTransport

DOWN, UP = "floor/down", "floor/up"
PAYLOAD = b"x" * 200
QUIT = b"quit"


def session_config(low_latency: bool, *, listen: str = "",
                   connect: tuple[str, ...] = ()) -> ZenohConfig:
    return ZenohConfig(listen=(listen,) if listen else (), connect=connect,
                       low_latency=low_latency, receive="blocking")


def pong_raw(endpoint: str, low_latency: bool, up: str = UP) -> None:
    """Answer every payload on DOWN with the same bytes on ``up`` (raw zenoh-python)."""
    with zenoh.open(session_config(low_latency, listen=endpoint).to_zenoh()) as session:
        pub = session.declare_publisher(up, congestion_control=zenoh.CongestionControl.BLOCK)
        sub = session.declare_subscriber(DOWN, zenoh.handlers.FifoChannel(64))
        while (payload := sub.handler.recv().payload.to_bytes()) != QUIT:
            pub.put(payload)


def pong_transport(endpoint: str, low_latency: bool, up: str = UP) -> None:
    """The same through ZenohTransport with the blocking receive path (as the fleet's)."""
    transport = ZenohTransport(session_config(low_latency, listen=endpoint))
    try:
        sub = transport.subscribe(DOWN)
        while True:
            sample = sub.recv(timeout=1.0)
            if sample is None:
                continue
            if sample.payload == QUIT:
                return
            transport.publish(up, sample.payload)
    finally:
        transport.close()


@dataclass(frozen=True)
class Row:
    pong: str
    low_latency: bool
    wall_us: float
    ping_cpu_us: float
    pong_cpu_us: float


def measure(pong: str, low_latency: bool, round_trips: int, pongs: int = 1) -> Row:
    endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(pongs)]
    ups = [UP if pongs == 1 else f"{UP}/{i}" for i in range(pongs)]
    children = [subprocess.Popen([sys.executable, __file__, "--pong", pong, "--endpoint",
                                  endpoint, "--up", up] + (["--low-latency"] if low_latency
                                                           else []))
                for endpoint, up in zip(endpoints, ups, strict=True)]
    pids = [child.pid for child in children]
    try:
        config = session_config(low_latency, connect=tuple(endpoints)).to_zenoh()
        with zenoh.open(config) as session:
            declared = [session.declare_subscriber(up, zenoh.handlers.FifoChannel(64))
                        for up in ups]  # kept: a dropped subscriber is undeclared
            subs = [sub.handler for sub in declared]
            pub = session.declare_publisher(DOWN,
                                            congestion_control=zenoh.CongestionControl.BLOCK)
            _await_routes(pub, subs, pong)
            for _ in range(100):  # warm up, and drain the probes' answers
                _round_trip(pub, subs)
            for sub in subs:
                while sub.try_recv() is not None:
                    pass
            mine, both = cpu_seconds(), cpu_seconds(pids)
            started = time.perf_counter()
            for _ in range(round_trips):
                _round_trip(pub, subs)
            wall = time.perf_counter() - started
            ping_cpu = cpu_seconds() - mine
            pong_cpu = cpu_seconds(pids) - both - ping_cpu
            pub.put(QUIT)
        for child in children:
            child.wait(timeout=10)
    finally:
        for child in children:
            if child.poll() is None:
                child.kill()
                child.wait()
    scale = 1e6 / round_trips
    return Row(pong, low_latency, wall * scale, ping_cpu * scale, pong_cpu * scale)


def _round_trip(pub: zenoh.Publisher, subs: list[zenoh.Handler[zenoh.Sample]]) -> None:
    """One put to every pong, then every answer (in the order of the keys, as the
    coordinator takes its roots' answers)."""
    pub.put(PAYLOAD)
    for sub in subs:
        sub.recv()


def _await_routes(pub: zenoh.Publisher, subs: list[zenoh.Handler[zenoh.Sample]],
                  pong: str) -> None:
    """Probe until every pong has answered once (its routes exist then)."""
    answered = [False] * len(subs)
    deadline = time.monotonic() + 30.0
    while not all(answered):
        if time.monotonic() > deadline:
            raise SystemExit(f"zenoh_floor: {answered.count(False)} {pong} pong(s) never "
                             f"answered")
        pub.put(PAYLOAD)
        time.sleep(0.05)
        for i, sub in enumerate(subs):
            while sub.try_recv() is not None:
                answered[i] = True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=2, help="interleaved repeats")
    parser.add_argument("--pongs", type=int, default=1,
                        help="pong processes that each put reaches (2: a cycle of the star "
                             "with the coordinator's slice and 2 remote workers)")
    parser.add_argument("--pong", choices=["raw", "transport"], help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    parser.add_argument("--low-latency", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--up", default=UP, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong:
        (pong_raw if args.pong == "raw" else pong_transport)(args.endpoint, args.low_latency,
                                                             args.up)
        return
    if args.pongs < 1:
        parser.error(f"--pongs must be at least 1, got {args.pongs}")
    kinds = [(pong, ll) for ll in (False, True) for pong in ("raw", "transport")]
    rows: dict[tuple[str, bool], list[Row]] = {kind: [] for kind in kinds}
    for r in range(args.rounds):
        for pong, ll in kinds:
            row = measure(pong, ll, args.round_trips, args.pongs)
            rows[(pong, ll)].append(row)
            print(f"round {r + 1} pong={pong} low latency={'on' if ll else 'off'}: "
                  f"{row.wall_us:.0f} us per round trip", flush=True)
    med = statistics.median
    print(f"\n{args.round_trips:,} round trips of {len(PAYLOAD)} bytes, one ping and "
          f"{args.pongs} pong process(es), localhost; medians of {args.rounds} interleaved "
          f"rounds (pong CPU: all pongs together)\n")
    print("| pong side | low latency | wall µs/round trip | ping CPU µs | pong CPU µs | "
          "both ends CPU µs |\n|---|---|---:|---:|---:|---:|")
    for (pong, ll), samples in rows.items():
        ping, pong_cpu = med([s.ping_cpu_us for s in samples]), med([s.pong_cpu_us
                                                                      for s in samples])
        print(f"| {pong} | {'on' if ll else 'off'} | {med([s.wall_us for s in samples]):.0f} | "
              f"{ping:.0f} | {pong_cpu:.0f} | {ping + pong_cpu:.0f} |")


if __name__ == "__main__":
    main()
