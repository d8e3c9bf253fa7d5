"""Observers that turn a running experiment into `Status` records at a bounded rate and hand
them to sinks, never making the run wait and never changing it.

`TelemetryObserver`: the runner calls it after every cycle (`run_one(..., observer=...)`); the
per-cycle work is a few additions, a `Status` is built at most `rate_hz` times per second, and
the ten strongest rules (a population gather) are refreshed only every `rules_every` seconds.
`CoordinatorTelemetry`: a launched fleet's coordinator's `CSTelemetry`.  `RobotTelemetry`: the
robot experiment's light intensity and reward.  Every classifier system is read through its
typed `stats()` (`alecsys_net.ics.learning.CSStats`).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.learning import BackendLoad, CSStats, LearningCS
from alecsys_net.ics.notation import Rule, rule_to_str
from alecsys_net.ics.population import Population
from alecsys_net.telemetry.status import (
    BIN,
    TRACE,
    ArenaStatus,
    CSStatus,
    CSTelemetry,
    Status,
    WorkerStatus,
)


class SceneLike(Protocol):
    """What a status draws of one instant (world.sim.Scene)."""

    @property
    def mouse(self) -> PoseLike: ...

    @property
    def light(self) -> tuple[float, float]: ...

    @property
    def predator(self) -> bool: ...


class PoseLike(Protocol):
    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...

    @property
    def heading(self) -> float: ...


class OutcomeLike(Protocol):
    """A world step's outcome (world.sim.StepOutcome)."""

    @property
    def scene(self) -> SceneLike: ...


class ArenaConfig(Protocol):
    """The arena's size (world.config.WorldConfig)."""

    @property
    def arena_width(self) -> float: ...

    @property
    def arena_height(self) -> float: ...

    @property
    def lair_size(self) -> float: ...


class WorldLike(Protocol):
    @property
    def config(self) -> ArenaConfig: ...


class AgentLike(Protocol):
    """An experiment agent (experiments.agents.Agent): its classifier systems by name."""

    def classifier_systems(self) -> list[tuple[str, LearningCS]]: ...


class CycleInfo(Protocol):
    """What the runner tells the observer after each cycle (runner.CycleEvent); outcome,
    agent and world may be None (a caller without a world or an agent)."""

    @property
    def run_name(self) -> str: ...

    @property
    def config_name(self) -> str: ...

    @property
    def phase(self) -> str: ...

    @property
    def test(self) -> bool: ...

    @property
    def phase_cycle(self) -> int: ...

    @property
    def action(self) -> int: ...

    @property
    def reward(self) -> float: ...

    @property
    def correct(self) -> bool: ...

    @property
    def outcome(self) -> OutcomeLike | None: ...

    @property
    def agent(self) -> AgentLike | None: ...

    @property
    def world(self) -> WorldLike | None: ...


Sink = Callable[[Status], None]


class TelemetryObserver:
    """Turns cycles into Statuses at most `rate_hz` per second; thread-safe (modular shaping
    runs two phases at once)."""

    def __init__(self, run: str, sinks: list[Sink], rate_hz: float = 10.0, window: int = 100,
                 rules_every: float = 2.0,
                 workers: Callable[[], list[WorkerStatus]] | None = None,
                 merge: Callable[[Status], Status] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.run, self.sinks, self.window = run, sinks, window
        self.merge = merge
        """Fills in what other processes know (a launched fleet's coordinators, `CSFeed`)."""
        self.interval = 1.0 / rate_hz
        self.rules_every = rules_every
        self.workers = workers
        self.clock = clock
        self.recent: deque[bool] = deque(maxlen=window)
        self.bins: deque[tuple[int, float, float]] = deque(maxlen=30)
        self._bin_ok = 0
        self._bin_reward = 0.0
        self._bin_n = 0
        self.cycle = 0
        self.sent = 0
        self._next = 0.0
        self._rules: list[str] = []
        self._rules_at = -1e9
        self._lock = threading.Lock()

    def __call__(self, event: CycleInfo) -> None:
        with self._lock:
            self.cycle += 1
            self.recent.append(event.correct)
            self._bin_ok += event.correct
            self._bin_reward += event.reward
            self._bin_n += 1
            if self._bin_n == BIN:
                self.bins.append((self.cycle, self._bin_ok / BIN, round(self._bin_reward, 3)))
                self._bin_ok, self._bin_reward, self._bin_n = 0, 0.0, 0
            now = self.clock()
            if now < self._next:
                return
            self._next = now + self.interval
            status = self._status(event, now)
        if self.merge is not None:
            status = self.merge(status)
        for sink in self.sinks:
            sink(status)
        self.sent += 1

    def _status(self, e: CycleInfo, now: float) -> Status:
        members = e.agent.classifier_systems() if e.agent is not None else []
        if now - self._rules_at >= self.rules_every:
            self._rules_at = now
            self._rules = _strongest(members)
        arena = None
        if e.outcome is not None and e.world is not None:
            arena = _arena(e.outcome.scene, e.world.config)
        stats = [(name, cs.stats()) for name, cs in members]
        counted = {name for name, s in stats if s.load.workers}  # rows from their backends
        own = [w for w in self.workers() if w.cs not in counted] if self.workers else []
        return Status(self.run, e.config_name, e.phase, e.test, self.cycle, e.phase_cycle,
                      e.action, float(e.reward), sum(self.recent) / max(1, len(self.recent)),
                      self.window, list(self.bins), [cs_status(n, s) for n, s in stats],
                      own + [w for n, s in stats for w in _backend_workers(n, s.load)],
                      arena, self._rules, time.time())


def _arena(scene: SceneLike, cfg: ArenaConfig) -> ArenaStatus:
    return ArenaStatus(cfg.arena_width, cfg.arena_height, cfg.lair_size, scene.mouse.x,
                       scene.mouse.y, scene.mouse.heading, scene.light[0], scene.light[1],
                       bool(scene.predator))


def cs_status(name: str, stats: CSStats) -> CSStatus:
    return CSStatus(name, stats.energy, stats.ga_rounds, stats.mutespec_rounds,
                    stats.cover_rounds, stats.frozen)


def _split(compute_ns: int, cycles: int, cycle_ms: float) -> tuple[float, float]:
    """(compute ms, communication ms) per cycle of one worker: its own time in handle_cycle,
    and the rest of the coordinator's round trip."""
    compute = compute_ns / cycles / 1e6
    return round(compute, 3), round(max(0.0, cycle_ms - compute), 3)


def _backend_workers(name: str, load: BackendLoad) -> list[WorkerStatus]:
    """Per-worker status of a backend's workers (an in-process fleet, or a coordinator in the
    launcher): alive from the process or its token, compute/communication split over the
    whole run."""
    n = max(1, load.cycles)
    total = load.backend_ns / n / 1e6
    return [WorkerStatus(name, w.worker, w.alive, *_split(w.compute_ns, n, total))
            for w in load.workers if w.alive is not None]


def top_rules(name: str, pop: Population, n: int = 10) -> list[str]:
    """The n strongest rules of a population in the paper's notation, strongest first."""
    order = pop.strength.argsort()[::-1][:n]
    out = []
    for i in order:
        rule = Rule(int(pop.care1[i]), int(pop.value1[i]), int(pop.care2[i]),
                    int(pop.value2[i]), int(pop.action[i]))
        out.append(f"{name}: {rule_to_str(rule, pop.k)}  {float(pop.strength[i]):.1f}")
    return out


def _strongest(members: list[tuple[str, LearningCS]], n: int = 10) -> list[str]:
    """The n strongest rules of the first local classifier system (a population gather)."""
    for name, cs in members:
        if not cs.stats().local:
            continue  # a RemoteCS: the coordinator owns the population
        try:
            pop = cs.population()
            return top_rules(name, pop, n) if isinstance(pop, Population) else []
        except Exception:  # telemetry must never stop a run
            return []
    return []


class CoordinatorTelemetry:
    """A coordinator's `CSTelemetry`, built between cycles (`after_cycle`, on the serving
    thread) at most `rate_hz` times per second and handed to `sink` (a `TelemetryPublisher`:
    never blocks).  Every `rules_every` seconds the ten strongest rules come from one
    population gather (``cs.population(flush=False)``: without the flush the gather changes
    nothing, so the run is exactly the same; the pending credit of the last cycle is not yet
    in the strengths shown)."""

    def __init__(self, run: str, name: str, cs: ClassifierSystem,
                 sink: Callable[[CSTelemetry], None],
                 alive: Callable[[], set[int]] | None = None, rate_hz: float = 4.0,
                 rules_every: float = 2.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.run, self.name, self.cs, self.sink, self.alive = run, name, cs, sink, alive
        self.interval, self.rules_every, self.clock = 1.0 / rate_hz, rules_every, clock
        self._next = 0.0
        self._rules: list[str] = []
        self._rules_at = -1e9
        self._last = BackendLoad()
        self._ms: dict[int, tuple[float, float]] = {}
        self.sent = 0
        self.failed = 0

    def after_cycle(self) -> None:
        now = self.clock()
        if now < self._next:
            return
        self._next = now + self.interval
        try:
            msg = self._build(now)
        except Exception:  # telemetry must never stop a run
            self.failed += 1
            return
        self.sink(msg)
        self.sent += 1

    def _build(self, now: float) -> CSTelemetry:
        if now - self._rules_at >= self.rules_every:
            self._rules_at = now
            self._rules = top_rules(self.name, self.cs.population(flush=False))
        stats = self.cs.stats()
        load = stats.load
        self._timings(load)
        n_workers = len(load.workers)
        alive = self.alive() if self.alive is not None else set(range(n_workers))
        workers = [WorkerStatus(self.name, i, i in alive, *self._ms.get(i, (None, None)))
                   for i in range(n_workers)]
        return CSTelemetry(self.run, int(self.cs.state.cycle), cs_status(self.name, stats),
                           workers, list(self._rules), time.time())

    def _timings(self, load: BackendLoad) -> None:
        """Each worker's compute / communication split over the cycles since the last
        message (kept when no cycle ran since)."""
        cycles = load.cycles - self._last.cycles
        if cycles > 0:
            before = {w.worker: w.compute_ns for w in self._last.workers}
            total = (load.backend_ns - self._last.backend_ns) / cycles / 1e6
            self._ms = {w.worker: _split(w.compute_ns - before.get(w.worker, 0), cycles, total)
                        for w in load.workers}
        self._last = load


class RobotTelemetry:
    """The robot experiment's observer (`robot_bridge.study.run.run_once(observer=...)`):
    light intensity per cycle and the average reward over the last `BIN` cycles (Figs. 17-19).

    Statuses go to the sinks at most `rate_hz` times per second; `finish()` sends the run's
    last one whatever the rate.  Each status carries the run's whole intensity trace (at most
    `TRACE` points) and its reward bins (at most `TRACE` bins), so the viewer can draw the
    figures from any one of them.  Only reads what it is given: the run is unchanged."""

    def __init__(self, run: str, sinks: list[Sink], rate_hz: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.run, self.sinks, self.interval, self.clock = run, sinks, 1.0 / rate_hz, clock
        self.rewards: deque[float] = deque(maxlen=BIN)
        self.recent: deque[bool] = deque(maxlen=100)
        self.bins: deque[tuple[int, float, float]] = deque(maxlen=TRACE)
        self.trace: list[tuple[int, float]] = []
        self._stride = 1
        self._next = 0.0
        self._last: tuple[int, float, float] | None = None
        self._sent_cycle = -1
        self.sent = 0

    def __call__(self, cycle: int, intensity: float, reward: float) -> None:
        self.rewards.append(reward)
        self.recent.append(reward > 0)
        if cycle % BIN == 0:
            ok = sum(r > 0 for r in self.rewards) / len(self.rewards)
            self.bins.append((cycle, ok, round(sum(self.rewards), 3)))
        if cycle % self._stride == 0:
            self.trace.append((cycle, round(intensity, 2)))
            if len(self.trace) > TRACE:
                self._stride *= 2
                self.trace = [p for p in self.trace if p[0] % self._stride == 0]
        self._last = (cycle, intensity, reward)
        now = self.clock()
        if now < self._next:
            return
        self._next = now + self.interval
        self._send()

    def finish(self) -> None:
        """The run's last status (if the rate limit held it back)."""
        if self._last is not None and self._last[0] != self._sent_cycle:
            self._send()

    def _send(self) -> None:
        assert self._last is not None
        cycle, intensity, reward = self._last
        trace = self.trace if self.trace and self.trace[-1][0] == cycle else \
            [*self.trace, (cycle, round(intensity, 2))]
        status = Status(self.run, "robot", "learn", False, cycle, cycle, -1, reward,
                        sum(self.recent) / len(self.recent), len(self.recent),
                        list(self.bins), [], [], None, [], time.time(), intensity,
                        sum(self.rewards) / len(self.rewards), list(trace))
        self._sent_cycle = cycle
        self.sent += 1
        for sink in self.sinks:
            sink(status)
