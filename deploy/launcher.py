"""The fleet launcher: start every process of a fleet file, run its schedule, stop them all.

Per replication (each has its own seeds, so its own processes and key namespace
``<run>-r<i>``): check that the local ports are free, open the launcher's Zenoh peer (it
connects to the environment, to every coordinator and to every host agent), hold the
launcher token, start the environment service, every worker and every coordinator (locally
or through the host agents; a ``coordinator: launcher`` one runs in this process, over its
workers), wait for their liveliness tokens, run the experiment runner's `run_one` over
`RemoteCS` clients (or the held classifier systems) and `WorldClient`s, and stop everything,
whatever happened.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from alecsys_net.deploy.fleet_checkpoint import (
    RESULT_KEYS,
    FleetStore,
    Manifest,
    RunMeta,
    checkpoint_from_file,
)
from alecsys_net.deploy.held_cs import HeldCoordinator, held_cs
from alecsys_net.deploy.remote_cs import RemoteCS
from alecsys_net.deploy.schema import CSDeploy, Fleet
from alecsys_net.deploy.spawner import LocalSpawner, RemoteSpawner, Spawner
from alecsys_net.deploy.startup import (
    LaunchError,
    check_ports,
    explain,
    wait_agents,
    wait_gone,
    wait_ready,
)
from alecsys_net.deploy.supervisor.guarded import GuardedCS, GuardedWorld
from alecsys_net.deploy.supervisor.recover import Supervisor
from alecsys_net.edge.files import check_output
from alecsys_net.experiments.progress import PhaseProgress, chain, format_p
from alecsys_net.experiments.runner import (
    RunResult,
    WorldLike,
    concurrent_groups,
    derive_seed,
    params_of,
    run_one,
)
from alecsys_net.experiments.saved import SaveTo
from alecsys_net.experiments.spec import Experiment, RunConfig
from alecsys_net.fleet.faults import Kill
from alecsys_net.ics.learning import LearningCS
from alecsys_net.ics.params import ICSParams
from alecsys_net.net import codec, keys
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.procs import cpu_seconds
from alecsys_net.net.transport import Transport
from alecsys_net.store import document
from alecsys_net.store.persist import load_checkpoint
from alecsys_net.telemetry.observe import Sink, TelemetryObserver
from alecsys_net.telemetry.sinks import CSFeed, Recorder, TelemetryPublisher
from alecsys_net.telemetry.status import RECORDING, WorkerStatus
from alecsys_net.workers.local import FLEET_RECEIVE, worker_argv
from alecsys_net.world.config import WorldConfig
from alecsys_net.world.sensors import Sensors
from alecsys_net.world.sim import StepOutcome

QUICK_CYCLES = 200
@dataclass
class LaunchTiming:
    ready_seconds: float = 0.0
    """From the start of the launch to every process alive."""
    first_cycle_seconds: float = 0.0
    """From the start of the launch to the end of the first cycle (first world step)."""
    processes: int = 0
    checkpoints: int = 0
    checkpoint_s: float = 0.0
    recoveries: list[dict[str, object]] = field(default_factory=list)
    """Lost processes and how the replication recovered (`supervisor.journal.Recovery`)."""
    resumed: bool = False
    """This replication was resumed from its checkpoint folder (`alecsys resume`)."""
    cycles: int = 0
    """World steps after the first one: the timed window of the figures below."""
    cycles_per_second: float = 0.0
    """``cycles`` over the wall time from the end of the first step to the end of the run."""
    cpu_processes: int = 0
    """Processes whose CPU is counted: the launcher and every process it started on this host
    (those on other hosts are not: their /proc is not here)."""
    cpu_seconds: float = 0.0
    """User + system CPU of those processes over the window (every coordinator, worker and
    the environment, plus the launcher's runner)."""
    cpu_ms_per_cycle: float = 0.0


@dataclass
class Launched:
    experiment: Experiment
    results: list[RunResult]
    timings: list[LaunchTiming] = field(default_factory=list)


def quick(experiment: Experiment) -> Experiment:
    """One replication, every phase cut to at most 200 cycles (a smoke run of the file), its
    settling stretch in proportion."""
    configs = tuple(dataclasses.replace(c, phases=tuple(
        p.with_cycles(min(p.cycles, QUICK_CYCLES)) for p in c.phases))
        for c in experiment.configs)
    return dataclasses.replace(experiment, configs=configs, runs=1)


def check_kills(fleet: Fleet, experiment: Experiment, kills: Sequence[Kill]) -> None:
    """Every --kill names a process of this fleet and a world step its first replication
    reaches: refused before anything starts, not after start-up (or never)."""
    steps = sum(p.cycles for p in experiment.configs[0].phases)
    for kill in kills:
        given = f"--kill {kill.role.replace('.', ':', 1)}@{kill.cycle}"
        cs = fleet.classifier_systems.get(kill.role.removeprefix("coordinator."))
        if kill.role.startswith("coordinator.") and cs is not None and cs.in_launcher:
            raise LaunchError(f"{given}: {fleet.file}: the coordinator of {cs.name!r} runs "
                              f"inside the launcher (coordinator: launcher): kill the "
                              f"launcher or one of its workers")
        if kill.role not in fleet.processes:
            roles = ", ".join(sorted(fleet.processes))
            raise LaunchError(f"{given}: {fleet.file} has no process {kill.role!r} (its "
                              f"processes: {roles})")
        if kill.cycle >= steps:
            raise LaunchError(f"{given}: the first replication has {steps} world steps "
                              f"(0..{steps - 1})")


def launch(fleet: Fleet, quick_run: bool = False, log: Callable[[str], None] | None = None,
           startup_timeout: float = 60.0, out: Path | None = None, telemetry: bool = True,
           sinks: Sequence[Sink] = (), kills: Sequence[Kill] = (),
           resume: bool = False, save: SaveTo | None = None) -> Launched:
    """Every replication of the fleet (one with ``quick_run``); processes' logs go to
    ``out/logs/r<i>/`` (default: the fleet's output folder).  With ``telemetry`` the launcher
    publishes each replication's status (`alecsys_net.telemetry`), records it in
    ``out/telemetry.jsonl`` and hands it to ``sinks`` (the in-process view).  With the fleet's
    ``checkpoint`` section, lost processes are recovered (``kills`` injects faults, in the
    first replication) and ``resume`` continues a launch whose launcher died from the
    checkpoint folder.  ``save`` writes every replication's classifier systems (`saved`)."""
    experiment = quick(fleet.experiment) if quick_run else fleet.experiment
    if save is not None:
        _check_local_coordinators(fleet)
    _check_initial_local(fleet)
    say = log or (lambda text: print(text, file=sys.stderr, flush=True))
    done = Launched(experiment, [])
    folder = out or fleet.output
    if fleet.checkpoint is None and (kills or resume):
        raise LaunchError(f"{fleet.file}: --kill and resume need a checkpoint section "
                          f"(checkpoint: {{every: C}})")
    check_kills(fleet, experiment, kills)
    check_output(folder, "--out", "folder")
    if fleet.checkpoint is not None and not resume:
        write_run_meta(fleet, quick_run, folder, telemetry)
    if telemetry and not resume:
        with contextlib.suppress(FileNotFoundError):
            (folder / RECORDING).unlink()
    for rep in range(experiment.runs):
        store = None
        if fleet.checkpoint is not None:
            store = FleetStore(fleet.checkpoint.dir / f"r{rep}")
            if resume and (store.root / "result.json").exists():
                result, timing = _load_rep(store)
                done.results.append(result)
                done.timings.append(timing)
                continue
        result, timing = launch_run(fleet, experiment.configs[0], rep, experiment.seed,
                                    experiment.curve_bin, say, startup_timeout,
                                    folder, telemetry, sinks, store=store,
                                    kills=list(kills) if rep == 0 else [], resume=resume,
                                    save=save)
        if store is not None:
            _save_rep(store, result, timing)
        done.results.append(result)
        done.timings.append(timing)
        say(f"replication {rep}: P {format_p(result.P)} in {result.seconds:.1f} s "
            f"(first cycle {timing.first_cycle_seconds:.2f} s after launch)")
    return done


def _check_local_coordinators(fleet: Fleet) -> None:
    """Saving reads each coordinator's checkpoint folder from this host's disk."""
    remote = sorted(role for role, p in fleet.processes.items()
                    if role.startswith("coordinator.") and fleet.hosts[p.host].remote)
    if remote:
        raise LaunchError(f"{fleet.file}: --save-populations needs every coordinator on the "
                          f"launcher's host; {', '.join(remote)} run on other hosts")


def write_run_meta(fleet: Fleet, quick_run: bool, out: Path, telemetry: bool) -> None:
    """``<checkpoint dir>/run.json``: what `alecsys resume DIR` needs to finish the launch
    (sealed; its paths relative to DIR); the replications' old folders are removed (a new
    launch starts from scratch)."""
    assert fleet.checkpoint is not None
    root = fleet.checkpoint.dir
    root.mkdir(parents=True, exist_ok=True)
    for old in root.glob("r[0-9]*"):
        shutil.rmtree(old, ignore_errors=True)
    text = Path(fleet.file).read_text()
    document.write_json(root / "run.json", codec.document_to_map(RunMeta(
        _relative(fleet.file, root), text, quick_run, _relative(out, root), telemetry)))


def _relative(path: str | Path, root: Path) -> str:
    return os.path.relpath(Path(path).resolve(), root.resolve())


def read_run_meta(root: Path) -> RunMeta:
    """The launch's run.json (checked) from a checkpoint folder, its paths made absolute
    under ``root`` (where the folder is now, which may be a copy)."""
    path = root / "run.json"
    try:
        meta = codec.document_from_map(document.read_json(path), RunMeta)
    except codec.DecodeError as err:
        raise LaunchError(f"{path}: {err}") from None
    # an older run.json holds absolute paths
    return dataclasses.replace(meta, fleet_file=str((root / meta.fleet_file).resolve()),
                               out=str((root / meta.out).resolve()))


def _save_rep(store: FleetStore, result: RunResult, timing: LaunchTiming) -> None:
    doc = {"result": {**result.as_dict(), "actions": result.actions},
           "timing": dataclasses.asdict(timing)}
    document.write_json(store.root / "result.json", doc)


def _load_rep(store: FleetStore) -> tuple[RunResult, LaunchTiming]:
    path = store.root / "result.json"
    doc = document.read_json(path, RESULT_KEYS)
    try:
        return RunResult(**doc["result"]), LaunchTiming(**doc["timing"])
    except (KeyError, TypeError) as err:
        raise LaunchError(f"{path}: not a replication's result ({err})") from None


class _Window:
    """Cycles per second and CPU per cycle of a replication, summed over the launcher and the
    processes it started here: from the end of the first world step to `close`.  With
    recoveries it is approximate (a replaced process's CPU before its loss is not counted)."""

    def __init__(self, pids: Callable[[], list[int]]) -> None:
        self.pids = pids
        self.steps = 0
        self.start: tuple[float, float] | None = None
        """(wall, CPU) at the end of the first step."""

    def step(self) -> None:
        self.steps += 1
        if self.start is None:
            self.start = (time.perf_counter(), cpu_seconds(self.pids()))

    def first_step_at(self) -> float | None:
        return None if self.start is None else self.start[0]

    def close(self, timing: LaunchTiming) -> None:
        if self.start is None or self.steps < 2:
            return
        pids = self.pids()
        wall, cpu = time.perf_counter() - self.start[0], cpu_seconds(pids) - self.start[1]
        timing.cycles = self.steps - 1
        timing.cycles_per_second = round(timing.cycles / wall, 2)
        timing.cpu_processes = 1 + len(pids)
        timing.cpu_seconds = round(cpu, 3)
        timing.cpu_ms_per_cycle = round(1e3 * cpu / timing.cycles, 4)


class _TimedWorld:
    """A world client whose steps the replication's `_Window` counts (and times)."""

    def __init__(self, inner: WorldLike, window: _Window) -> None:
        self.inner = inner
        self.config = inner.config
        self.window = window

    def reset(self, seed: int) -> Sensors:
        return self.inner.reset(seed)

    def step(self, left: int, right: int) -> StepOutcome:
        outcome = self.inner.step(left, right)
        self.window.step()
        return outcome


class FleetEngine:
    """Builds the architecture's classifier systems as clients of the running coordinators
    (or hands over those whose coordinator runs in this process, `held`); checks that the
    runner asks for exactly what each coordinator was started with."""

    def __init__(self, transport: Transport, run: str,
                 started: dict[str, tuple[ICSParams, int]]) -> None:
        self.transport, self.run, self.started = transport, run, started
        self.held: dict[str, LearningCS] = {}
        """``coordinator: launcher``: the classifier system itself, over its workers."""

    supervisor: Supervisor | None = None
    """With checkpoints: every CS is a `GuardedCS` (journaled, recovered)."""

    def build(self, params: ICSParams, seed: int, name: str = "cs") -> LearningCS:
        if self.started.get(name) != (params, seed):
            raise LaunchError(f"classifier system {name!r}: the runner asks for other "
                              f"parameters or seed than its coordinator was started with")
        if name in self.held:
            return self.held[name]
        if self.supervisor is not None:
            return GuardedCS(self.supervisor, name)
        return RemoteCS(self.transport, self.run, name)

    def load(self, path: str | Path, name: str = "cs") -> LearningCS:
        """``initial: {cs: FILE}``: the coordinator already started from the file
        (`_initial_folders`); this checks it is that file's."""
        saved = load_checkpoint(path)
        saved.close()
        return self.build(saved.params, saved.seed, name)


def cs_seeds(config: RunConfig, rep: int, base_seed: int) -> dict[str, tuple[ICSParams, int]]:
    """Each classifier system's parameters and seed, derived as the experiment runner does."""
    seed = derive_seed(base_seed, rep)
    params = params_of(config)
    names = ("global",) if config.architecture == "monolithic" else ("play", "hide", "switch")
    return {n: (params[n], derive_seed(seed, n)) for n in names}


def _check_initial_local(fleet: Fleet) -> None:
    """``initial:`` folders are written on the launcher's disk: the processes of those
    classifier systems must run there (refused before anything starts)."""
    for name in fleet.config.initial:
        remote = sorted(role for role, p in fleet.processes.items()
                        if role.split(".")[:2] in (["coordinator", name], ["worker", name])
                        and fleet.hosts[p.host].remote)
        if remote:
            raise LaunchError(f"{fleet.file}: initial {name}: its coordinator and workers "
                              f"must run on the launcher's host; {', '.join(remote)} do not")


def _initial_folders(fleet: Fleet, config: RunConfig,
                     started: dict[str, tuple[ICSParams, int]], root: Path) -> dict[str, Path]:
    """Each classifier system of ``initial: {cs: FILE}`` as a checkpoint folder its
    coordinator and workers start from; ``started`` takes the file's parameters and seed.
    The folder is on this host's disk: those processes must run here."""
    out = {}
    for name, path in config.initial.items():
        cs = fleet.classifier_systems[name]
        params, seed = checkpoint_from_file(path, cs.workers, root / name)
        if params.k != started[name][0].k:
            raise LaunchError(f"{fleet.file}: initial {name}: {path} holds rules of "
                              f"k={params.k}, the fleet's {name} needs k={started[name][0].k}")
        started[name] = (params, seed)
        out[name] = root / name
    return out


def _argv(fleet: Fleet, run: str, started: dict[str, tuple[ICSParams, int]],
          slots: int, log_dir: Path) -> dict[str, list[str]]:
    """The `alecsys ...` command line of every process, by role."""
    low = ["--low-latency"] if fleet.low_latency else []
    out = {"environment": ["env-service", "--run", run, "--listen",
                           fleet.endpoint("environment"), "--slots", str(slots), *low]}
    robot = fleet.environment.robot
    if robot is not None:
        out["environment"] += [*robot.argv(), "--frames-log",
                               str(log_dir / "robot-frames.jsonl")]
    for name, cs in fleet.classifier_systems.items():
        params, seed = started[name]
        eps = fleet.worker_endpoints(name)
        if not cs.in_launcher:
            out[f"coordinator.{name}"] = [
                "coordinator", "--run", run, "--cs", name, "--listen",
                fleet.endpoint(f"coordinator.{name}"), "--topology", cs.topology.spec,
                "--seed", str(seed), "--params-json", json.dumps(params.to_mapping()),
                "--workers-at", *eps, *low, "--receive", FLEET_RECEIVE]
            if cs.coordinator_slice:
                out[f"coordinator.{name}"].append("--hold-slice")
        for index, partition in enumerate(cs.partitions):
            out[f"worker.{name}.{partition}"] = worker_argv(
                FleetKeys(run, name), index, cs.topology, params, seed, eps, fleet.low_latency,
                first_partition=cs.partitions.start, receive=FLEET_RECEIVE)
    return out


def _relative_outputs(argv: list[str]) -> list[str]:
    """A remote process's command: its output files named relative (the host agent puts them
    in its own work folder and refuses paths outside it)."""
    return [Path(a).name if i and argv[i - 1] == "--frames-log" else a
            for i, a in enumerate(argv)]


def launch_run(fleet: Fleet, config: RunConfig, rep: int, base_seed: int, curve_bin: int,
               say: Callable[[str], None], startup_timeout: float = 60.0,
               out: Path | None = None, telemetry: bool = False,
               sinks: Sequence[Sink] = (), store: FleetStore | None = None,
               kills: Sequence[Kill] = (), resume: bool = False,
               save: SaveTo | None = None) -> tuple[RunResult, LaunchTiming]:
    from alecsys_net.net.session import SECURITY_ENV, fleet_zenoh_config
    from alecsys_net.net.zenoh import ZenohTransport
    from alecsys_net.world.service import WorldClient

    started_at = time.perf_counter()
    run = f"{fleet.run}-r{rep}"
    manifest: Manifest | None = None
    if resume and store is not None:
        manifest = store.verify()
        wait_gone(manifest.pids)
        run = f"{run}-resumed{time.time_ns() % 1_000_000:06d}"  # never the dead fleet's keys
    check_ports(fleet)
    started = cs_seeds(config, rep, base_seed)
    slots = 2 if fleet.parallel_training and any(len(g) > 1 for g in concurrent_groups(config)) \
        else 1
    if slots > 1 and fleet.environment.robot is not None:
        raise LaunchError(f"{fleet.file}: the schedule trains two classifier systems at once, "
                          f"each in its own world, but a robot-bridge environment is one "
                          f"robot: set parallel_training: false")
    log_dir = (out or fleet.output) / "logs" / f"r{rep}"
    placement = {role: p.host for role, p in fleet.processes.items()
                 if role != "launcher" and fleet.hosts[p.host].remote}
    initial = _initial_folders(fleet, config, started, log_dir / "initial")
    commands = _argv(fleet, run, started, slots, log_dir)
    for name, folder in initial.items():  # start from the saved file, not the seed
        if f"coordinator.{name}" in commands:
            commands[f"coordinator.{name}"] += ["--restore", str(folder)]
        for i in fleet.classifier_systems[name].partitions:
            commands[f"worker.{name}.{i}"] += ["--slice", str(folder / f"slice-{i}.msgpack")]
    for role in placement:  # paths there are the agent's: relative, inside its work folder
        commands[role] = _relative_outputs(commands[role])
    remote_hosts = {n for n, h in fleet.hosts.items() if h.remote}
    held = {n: cs for n, cs in fleet.classifier_systems.items() if cs.in_launcher}
    connect = [fleet.endpoint("environment"),
               *(fleet.endpoint(f"coordinator.{n}") for n in fleet.classifier_systems
                 if n not in held),
               *(ep for n in held for ep in fleet.worker_endpoints(n)),
               *(str(fleet.hosts[n].agent) for n in sorted(remote_hosts))]
    security = fleet.security.zenoh_fields() if fleet.security is not None else {}
    # a coordinator in this process receives its workers' answers as a coordinator does
    zcfg = fleet_zenoh_config((fleet.endpoint("launcher"),), tuple(dict.fromkeys(connect)),
                              fleet.low_latency, security,
                              receive=FLEET_RECEIVE if held else "pump")
    local = LocalSpawner(log_dir)
    if security:
        local.extra_env[SECURITY_ENV] = json.dumps(security)
    timing = LaunchTiming(processes=len(commands), resumed=manifest is not None)
    for role in commands:  # a local coordinator writes its checkpoints into the store
        if store is not None and role.startswith("coordinator.") and role not in placement:
            commands[role] += ["--checkpoint-root", str(store.root.resolve())]
    with contextlib.ExitStack() as stack:
        transport = stack.enter_context(ZenohTransport(zcfg))
        agents = {n: RemoteSpawner(transport, n, run, sorted(security)) for n in remote_hosts}
        spawners: dict[str, Spawner] = dict(agents)
        supervisor: Supervisor | None = None
        if store is not None:  # stopped last, after every process (it starts replacements)
            assert fleet.checkpoint is not None
            supervisor = stack.enter_context(_supervised(Supervisor(
                transport, run, commands, local, store, fleet.checkpoint.every, list(kills),
                say, startup_timeout, manifest, agents, placement,
                {name: _held_starter(transport, run, cs, started[name], startup_timeout,
                                     initial.get(name), store.root.resolve())
                 for name, cs in held.items()})))
        stack.callback(_stop_all, [*spawners.values(), local])
        stack.callback(transport.declare_liveliness(keys.launcher(run)).close)
        if supervisor is not None:
            stack.callback(supervisor.close)  # first of all: a stopped process is no loss
        wait_agents(transport, remote_hosts, fleet, min(startup_timeout, 15.0))
        if manifest is not None and manifest.run:
            for name in sorted(remote_hosts):  # what is left of the dead launch's fleet
                RemoteSpawner(transport, name, manifest.run).stop_all()
        for role, argv in commands.items():
            host = fleet.processes[role].host
            spawners.get(host, local).spawn(
                role, supervisor.restore_argv(role) if supervisor else argv)
        say(f"{run}: started {len(commands)} processes on "
            f"{', '.join(sorted({p.host for p in fleet.processes.values()}))}")
        wait_ready(transport, run, fleet, [local, *spawners.values()], startup_timeout)
        timing.ready_seconds = time.perf_counter() - started_at
        first: list[float] = []
        window = _Window(lambda: [p.pid for p in local.procs.values()])
        if supervisor is not None:
            supervisor.watch()
            supervisor.restore_worlds()

        def world_factory(cfg: WorldConfig, slot: int) -> WorldLike:
            if supervisor is not None:
                return _TimedWorld(GuardedWorld(supervisor, slot, cfg, first), window)
            return _TimedWorld(WorldClient(transport, keys.world_run(run, slot), cfg,
                                           timeout=30.0), window)

        engine = FleetEngine(transport, run, started)
        engine.supervisor = supervisor
        try:  # the coordinators inside the launcher, over their running workers
            if supervisor is not None:
                supervisor.start_held()  # journaled and recovered as coordinator processes
            else:  # driven directly by the runner
                for name, cs in held.items():
                    engine.held[name] = stack.enter_context(contextlib.closing(held_cs(
                        transport, run, cs, *started[name], startup_timeout,
                        initial.get(name))))
        except Exception as err:
            raise LaunchError(explain(err, [local, *spawners.values()])) from err
        first_partition = {name: cs.partitions.start
                           for name, cs in fleet.classifier_systems.items()}
        observer = stack.enter_context(_telemetry(
            transport, run, (out or fleet.output) / RECORDING, sinks, local,
            first_partition)) \
            if telemetry else None
        progress = stack.enter_context(
            contextlib.closing(PhaseProgress(config, f"replication {rep}")))
        try:
            result = run_one(config, rep, base_seed, engine, curve_bin,
                             world_factory=world_factory,
                             parallel_training=fleet.parallel_training,
                             observer=chain(observer, progress), save=save)
        except Exception as err:
            raise LaunchError(explain(err, [local, *spawners.values()])) from err
        window.close(timing)
        # supervised, the first step's end is noted before a checkpoint it may trigger
        first_at = first[0] if first else window.first_step_at()
        timing.first_cycle_seconds = (first_at or time.perf_counter()) - started_at
        if supervisor is not None:
            timing.checkpoints = supervisor.saver.checkpoints
            timing.checkpoint_s = round(supervisor.saver.checkpoint_s, 4)
            timing.recoveries = [r.as_dict() for r in supervisor.recoveries]
    return result, timing


def _held_starter(transport: Transport, run: str, cs: CSDeploy, started: tuple[ICSParams, int],
                  startup_timeout: float, initial: Path | None, checkpoint_root: Path
                  ) -> Callable[[str | None], HeldCoordinator]:
    """How the supervisor builds (and rebuilds) a coordinator inside the launcher: from a
    checkpoint folder, else from the ``initial:`` folder or the seed."""

    def start(folder: str | None) -> HeldCoordinator:
        return HeldCoordinator(transport, run, cs, *started, startup_timeout,
                               initial if folder is None else Path(folder), checkpoint_root)

    return start


@contextlib.contextmanager
def _supervised(supervisor: Supervisor) -> Iterator[Supervisor]:
    """The supervisor, whose thread starting replacements ends on exit."""
    try:
        yield supervisor
    finally:
        supervisor.shutdown()


def _stop_all(spawners: list[Spawner]) -> None:
    """Stop every process the spawners started (here and through host agents)."""
    for spawner in spawners:
        spawner.stop_all()


@contextlib.contextmanager
def _telemetry(transport: Transport, run: str, recording: Path, sinks: Sequence[Sink],
               local: LocalSpawner, first: Mapping[str, int]) -> Iterator[TelemetryObserver]:
    """The replication's observer: its statuses published, recorded in ``recording`` and
    handed to ``sinks``, with the coordinators' CS status merged in; closed on exit."""
    publisher = TelemetryPublisher(transport, run)
    recorder = Recorder(recording)
    feed = CSFeed(transport, run)
    try:
        yield TelemetryObserver(run, [publisher, recorder, *sinks],
                                workers=lambda: _workers(local, first), merge=feed.merge)
    finally:
        feed.close()
        publisher.close()
        recorder.close()


def _workers(local: LocalSpawner, first: Mapping[str, int]) -> list[WorkerStatus]:
    """Every locally started worker, alive unless it exited (remote hosts' workers are not
    polled: that would be a network request per status).  Numbered as their coordinators
    number them, by topology index: ``worker.<cs>.<partition>`` is index partition - the
    CS's first worker partition (``first``: 1 when the coordinator holds partition 0)."""
    out = []
    for role, proc in list(local.procs.items()):
        if role.startswith("worker."):
            _, cs, partition = role.split(".")
            out.append(WorkerStatus(cs, int(partition) - first.get(cs, 0),
                                    proc.poll() is None))
    return out


def write(fleet: Fleet, launched: Launched, seconds: float, out: Path | None = None
          ) -> dict[str, object]:
    """The experiment runner's outputs (results.json, runs.csv, report.md, PNGs); the
    returned object (the runner's --json object) and results.json also get the final
    population_sha256 per classifier system and the launch timings."""
    from alecsys_net.experiments.report import RunInfo, write_outputs

    folder = out or fleet.output
    engine = "launched fleet (zenoh), " + "; ".join(
        f"{cs.name}: {cs.workers} worker(s), {cs.topology.spec}"
        + (" (the coordinator holds partition 0)" if cs.coordinator_slice else "")
        for cs in fleet.classifier_systems.values())
    doc: dict[str, object] = write_outputs(folder, launched.experiment, launched.results,
                                           seconds, RunInfo(engine, launched.experiment.seed))
    doc["population_sha256"] = launched.results[-1].population_sha256 if launched.results \
        else {}
    doc["launch"] = [dataclasses.asdict(t) for t in launched.timings]
    doc["recoveries"] = [{"replication": i, **r} for i, t in enumerate(launched.timings)
                         for r in t.recoveries]
    full = json.loads((folder / "results.json").read_text())
    full.update({"population_sha256": doc["population_sha256"], "launch": doc["launch"],
                 "recoveries": doc["recoveries"]})
    (folder / "results.json").write_text(json.dumps(full, indent=1))
    return doc
