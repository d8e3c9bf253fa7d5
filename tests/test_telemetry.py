"""Telemetry (issue 9): the typed status message, rate limiting, the dropping publisher, the
recording, and the runner's observer hook."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path
from typing import Any

import pytest

from alecsys_net.experiments.runner import CycleEvent, run_one
from alecsys_net.experiments.spec import resolve
from alecsys_net.net.codec import DecodeError, decode, encode
from alecsys_net.net.memory import MemoryHub
from alecsys_net.telemetry.observe import TelemetryObserver
from alecsys_net.telemetry.sinks import Recorder, TelemetryPublisher, read_recording
from alecsys_net.telemetry.status import (
    ArenaStatus,
    CSStatus,
    Status,
    WorkerStatus,
    from_dict,
    status_key,
    to_json,
)


def small_config(cycles: int = 300) -> Any:
    config = resolve("demo").configs[0]
    return dataclasses.replace(config, phases=tuple(
        dataclasses.replace(p, cycles=cycles) for p in config.phases))


def sample_status(cycle: int = 7) -> Status:
    return Status("r", "rp-ml1", "learn", False, cycle, cycle, 5, 10.0, 0.5, 100,
                  [(20, 0.5, 30.0)], [CSStatus("global", 12.5, 1, 0, 2, False)],
                  [WorkerStatus("global", 0, True, 0.1, 0.2)],
                  ArenaStatus(100, 100, 10, 1.0, 2.0, 0.5, 3.0, 4.0, True),
                  ["global: ###### ###### -> 000001  55.0"], 1.0)


def test_status_round_trips_and_is_versioned() -> None:
    s = sample_status()
    data = encode(s)
    assert len(data) < 600
    assert decode(data, Status) == s
    assert from_dict(__import__("json").loads(to_json(s))) == s
    bad = data.replace(b"telemetry.status", b"telemetry.statuz")
    with pytest.raises(DecodeError):
        decode(bad, Status)
    with pytest.raises(DecodeError):
        from_dict({"run": "r"})


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@dataclasses.dataclass
class Event:
    run_name: str = "r"
    config_name: str = "c"
    phase: str = "learn"
    test: bool = False
    phase_cycle: int = 0
    action: int = 5
    reward: float = 10.0
    correct: bool = True
    outcome: Any = None
    agent: Any = None
    world: Any = None


def test_rate_limit_and_bins() -> None:
    clock = FakeClock()
    got: list[Status] = []
    obs = TelemetryObserver("r", [got.append], rate_hz=10, clock=clock)
    for i in range(1000):
        clock.now = i * 0.001          # 1000 cycles in one second
        obs(Event(phase_cycle=i, correct=i % 2 == 0))
    assert 9 <= len(got) <= 11          # at most 10 Hz
    assert got[-1].bins[-1][1] == 0.5 and got[-1].bins[-1][2] == 200.0
    assert obs.cycle == 1000


def test_publisher_never_blocks_and_drops_old() -> None:
    release = threading.Event()
    published: list[bytes] = []

    class Stuck:
        def publish(self, key: str, payload: bytes) -> None:
            release.wait(5)
            published.append(payload)

    pub = TelemetryPublisher(Stuck(), "r")
    for i in range(200):                # the transport is stuck: the caller is not
        pub(sample_status(i))
    assert pub.dropped >= 198
    release.set()
    pub.close()
    assert decode(published[-1], Status).cycle == 199


def test_run_with_observer_records_and_publishes(tmp_path: Path) -> None:
    config = small_config(150)
    plain = run_one(config, 0, 1)
    hub = MemoryHub()
    with hub.transport() as tx, hub.transport() as rx:
        sub = rx.subscribe(status_key("demo-x"))
        pub = TelemetryPublisher(tx, "demo-x")
        rec = Recorder(tmp_path / "telemetry.jsonl", rate_hz=1000)
        events: list[CycleEvent] = []
        obs = TelemetryObserver("demo-x", [pub, rec], rate_hz=1000, rules_every=0.0)
        def observe(e: CycleEvent) -> None:
            events.append(e)
            obs(e)

        result = run_one(config, 0, 1, observer=observe)
        pub.close()
        rec.close()
        assert result.P == plain.P and result.curve == plain.curve   # unchanged by telemetry
        assert len(events) == 300
        sample = sub.recv(timeout=5)
        assert sample is not None
        status = decode(sample.payload, Status)
        assert status.cs[0].name == "global" and status.arena is not None
    recorded = list(read_recording(tmp_path / "telemetry.jsonl"))
    assert recorded and recorded[-1].cycle <= 300
    assert len(recorded[-1].rules) == 10 and "->" in recorded[-1].rules[0]
    (tmp_path / "telemetry.jsonl").open("a").write("garbage\n{\"run\": 1}\n")
    assert len(list(read_recording(tmp_path / "telemetry.jsonl"))) == len(recorded)


def test_robot_telemetry_reports_intensity_and_average_reward() -> None:
    from alecsys_net.robot_bridge.bridge import LocalRobot
    from alecsys_net.robot_bridge.robot_model import RobotModel
    from alecsys_net.robot_bridge.study.run import condition, run_once
    from alecsys_net.telemetry.observe import RobotTelemetry

    got: list[Status] = []
    clock = FakeClock()
    obs = RobotTelemetry("robot-x", [got.append], clock=clock)

    def observe(cycle: int, intensity: float, reward: float) -> None:
        clock.now = cycle * 0.01               # 100 cycles per simulated second
        obs(cycle, intensity, reward)

    cfg, move = condition("none", 200)
    run_once(LocalRobot(RobotModel(cfg)), "intention", 1, 200, "none", move, observe)
    assert 15 <= len(got) <= 21
    last = decode(encode(got[-1]), Status)
    assert last.intensity is not None and 0 <= last.intensity <= 255
    assert last.avg_reward is not None and last.bins and last.arena is None


# -- a launched fleet's coordinators (CSTelemetry) --------------------------------------------

def cs_message(run: str = "r", energy: float = 99.5, alive: bool = True) -> Any:
    from alecsys_net.telemetry.status import CSTelemetry
    return CSTelemetry(run, 40, CSStatus("global", energy, 3, 1, 2, False),
                       [WorkerStatus("global", i, alive, 0.5, 1.5) for i in range(3)],
                       ["global: ###### ###### -> 000001  55.0"], 2.0)


def launcher_status() -> Status:
    """What the launcher knows alone: no energy, no counters, no rules, process alive flags."""
    return dataclasses.replace(
        sample_status(), cs=[CSStatus("global", None, None, None, None, False)],
        workers=[WorkerStatus("global", i, i != 1) for i in range(3)], rules=[])


def test_cs_telemetry_round_trips_and_is_versioned() -> None:
    from alecsys_net.telemetry.status import CSTelemetry, cs_status_key
    msg = cs_message()
    data = encode(msg)
    assert len(data) < 400 and decode(data, CSTelemetry) == msg
    with pytest.raises(DecodeError):
        decode(data.replace(b"telemetry.cs", b"telemetry.cz"), CSTelemetry)
    with pytest.raises(DecodeError):
        decode(data, Status)
    assert cs_status_key("run-r0", "global") == "alecsys/run-r0/telemetry/cs/global"


def test_merge_fills_cs_rules_and_workers() -> None:
    from alecsys_net.telemetry.status import STALE, CSCache, merge_cs
    status = launcher_status()
    merged = merge_cs(status, [(cs_message(), 10.0)], now=10.5)
    assert merged.cs == [cs_message().cs]
    assert merged.rules == cs_message().rules
    assert [(w.index, w.alive, w.compute_ms, w.comm_ms) for w in merged.workers] == \
        [(0, True, 0.5, 1.5), (1, False, 0.5, 1.5), (2, True, 0.5, 1.5)]   # launcher: 1 exited
    assert merge_cs(merged, [(cs_message(), 10.0)], now=10.5) == merged   # idempotent
    assert merge_cs(status, [(cs_message(run="other"), 10.0)], now=10.5) == status
    # a coordinator that says its worker is gone wins over the launcher's process poll
    dead = merge_cs(status, [(cs_message(alive=False), 10.0)], now=10.5)
    assert not any(w.alive for w in dead.workers)
    # a silent coordinator's alive flags are not trusted alone; its CS values stay
    stale = merge_cs(status, [(cs_message(alive=False), 10.0)], now=10.0 + STALE + 1)
    assert [w.alive for w in stale.workers] == [True, False, True]
    assert stale.cs[0].energy == 99.5
    # a status carrying its own rules keeps them; the cache merges the latest message
    clock = FakeClock()
    cache = CSCache(clock)
    cache.put(cs_message(energy=1.0))
    cache.put(cs_message(energy=2.0))
    assert cache.merge(sample_status()).rules == sample_status().rules
    assert cache.merge(launcher_status()).cs[0].energy == 2.0


def test_coordinator_telemetry_rate_rules_and_exactness() -> None:
    from alecsys_net.ics.inprocess import in_process_cs
    from alecsys_net.ics.learning import BackendLoad, WorkerLoad
    from alecsys_net.ics.params import ICSParams
    from alecsys_net.telemetry.observe import CoordinatorTelemetry
    from alecsys_net.telemetry.status import CSTelemetry

    params = ICSParams(population=64)

    def run(with_telemetry: bool) -> tuple[str, list[CSTelemetry], int]:
        cs = in_process_cs(params, 5, 2)
        gathers = [0]
        inner = cs.backend.population

        def counting() -> Any:
            gathers[0] += 1
            return inner()
        cs.backend.population = counting  # type: ignore[method-assign]
        load = [BackendLoad(0, 0, (WorkerLoad(0, None, 0), WorkerLoad(1, None, 0)))]
        cs.backend.load = lambda: load[0]  # type: ignore[method-assign]
        got: list[CSTelemetry] = []
        clock = FakeClock()
        tel = CoordinatorTelemetry("r", "global", cs, got.append, alive=lambda: {0},
                                   clock=clock)
        for i in range(1000):
            clock.now = i * 0.01                       # 10 simulated seconds
            cs.decide([(i * 37) % 512])
            cs.reinforce(10.0 if i % 3 == 0 else 0.0)
            c, ns, (w0, w1) = load[0]
            load[0] = BackendLoad(c + 1, ns + 5_000_000,
                                  (w0._replace(compute_ns=w0.compute_ns + 2_000_000),
                                   w1._replace(compute_ns=w1.compute_ns + 1_000_000)))
            if with_telemetry:
                tel.after_cycle()
        n = gathers[0]
        return cs.population().sha256(), got, n

    plain, _, _ = run(False)
    sha, got, gathers = run(True)
    assert sha == plain                                 # the gathers change nothing
    assert 38 <= len(got) <= 41                         # at most 4 per second
    assert 5 <= gathers <= 6                            # rules at most every 2 s
    last = decode(encode(got[-1]), CSTelemetry)
    assert last.cycle > 950 and last.cs.energy is not None and last.cs.ga_rounds is not None
    assert len(last.rules) == 10 and "->" in last.rules[0]
    assert [(w.index, w.alive, w.compute_ms, w.comm_ms) for w in last.workers] == \
        [(0, True, 2.0, 3.0), (1, False, 1.0, 4.0)]  # each worker's own load


def test_robot_trace_stays_bounded_and_finish_sends_the_last_cycle() -> None:
    from alecsys_net.telemetry.observe import RobotTelemetry
    from alecsys_net.telemetry.status import TRACE

    got: list[Status] = []
    obs = RobotTelemetry("robot-y", [got.append], clock=lambda: 0.0)   # one status, then held
    for c in range(1, 2001):
        obs(c, float(c % 256), 10.0 if c % 2 else -15.0)
    assert len(got) == 1 and got[0].cycle == 1
    obs.finish()
    obs.finish()                                   # nothing new: nothing sent
    assert len(got) == 2 and got[-1].cycle == 2000
    trace = got[-1].intensity_trace
    assert trace is not None and len(trace) <= TRACE + 1 and trace[-1] == (2000, 2000 % 256)
    assert [c for c, _ in trace] == sorted({c for c, _ in trace})
    assert len(got[-1].bins) == 100 and got[-1].avg_reward == pytest.approx(-2.5)
    assert decode(encode(got[-1]), Status) == got[-1]


def test_observer_reads_stats_and_never_gathers_a_remote_population() -> None:
    """A classifier system in another process (``stats().local`` false) shows its row from
    `stats()` alone: asking for its population would be one more request to its coordinator."""
    from alecsys_net.ics.inprocess import in_process_cs
    from alecsys_net.ics.learning import CSStats
    from alecsys_net.ics.params import ICSParams

    class Remote:
        frozen, discovery = True, True

        def stats(self) -> CSStats:
            return CSStats(None, None, None, None, None, self.frozen, False)

        def population(self) -> Any:
            raise AssertionError("a remote population was asked for")

    local = in_process_cs(ICSParams(population=32), 3, 2)
    local.decide([5])
    local.reinforce(1.0)

    class TwoCS:
        def classifier_systems(self) -> list[tuple[str, Any]]:
            return [("far", Remote()), ("near", local)]

    got: list[Status] = []
    obs = TelemetryObserver("r", [got.append], rules_every=0.0)
    obs(Event(agent=TwoCS()))
    far, near = got[0].cs
    assert far == CSStatus("far", None, None, None, None, True)
    assert near.name == "near" and near.energy == local.energy and not near.frozen
    assert got[0].workers == []                       # in-process partitions: no workers
    assert len(got[0].rules) == 10 and got[0].rules[0].startswith("near: ")
    assert local.stats().cycle == 1 and local.stats().local


def test_launched_worker_rows_are_numbered_as_their_coordinator_numbers_them() -> None:
    """``worker.<cs>.<partition>`` becomes topology index partition - first partition, the
    index a coordinator's `CSTelemetry` uses, so `merge_cs` pairs the right rows (with
    ``coordinator_slice`` the processes hold partitions 1.., their indices are 0..)."""
    from types import SimpleNamespace

    from alecsys_net.deploy.launcher import _workers

    def proc(code: int | None) -> SimpleNamespace:
        return SimpleNamespace(poll=lambda: code)

    local: Any = SimpleNamespace(procs={"environment": proc(None), "worker.global.1": proc(None),
                                        "worker.global.2": proc(-9), "worker.play.0": proc(None)})
    rows = _workers(local, {"global": 1, "play": 0})
    assert [(w.cs, w.index, w.alive) for w in rows] == [("global", 0, True),
                                                        ("global", 1, False), ("play", 0, True)]
