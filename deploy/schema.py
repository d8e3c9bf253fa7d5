"""The fleet file: one YAML document describing a whole deployment, parsed once, validated.

A fleet names its run, its hosts, the Zenoh endpoint of every process (explicitly or from a
base port), the environment service, the architecture with each classifier system's size,
parameters, workers, topology and placement, the shaping schedule, replications, seed and
output folder.  Every error names the file, the line and the key path, and suggests the
nearest valid key for a typo; an impossible topology is an error here, not at launch.

The schedule, policy and parameters become an ordinary `experiments.spec.Experiment` (one
configuration), so the launcher and the in-process runner run literally the same experiment.
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from alecsys_net.edge.files import read_text
from alecsys_net.errors import ConfigError
from alecsys_net.experiments.agents import profile_params
from alecsys_net.experiments.spec import (
    Experiment,
    Phase,
    RunConfig,
    check_paper_params,
    parse_initial,
    parse_phase,
    parse_profile,
)
from alecsys_net.experiments.yaml_where import (
    LinedDict,
    Where,
    check_keys,
    choice,
    integer,
    load_yaml,
    mapping,
    number,
    require,
    string,
)
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.params import ICSParams
from alecsys_net.net.redact import remember
from alecsys_net.robot_bridge.robot_model import LESIONS
from alecsys_net.robot_bridge.trainers import TRAINERS
from alecsys_net.world.config import WorldConfig

FleetArchitecture = Literal["monolithic", "switch"]
CS_OF: dict[str, tuple[str, ...]] = {"monolithic": ("global",), "switch": ("play", "hide",
                                                                           "switch")}
ENV_KINDS = ("world", "robot-bridge")
LOCAL = "local"
RUN_NAME = re.compile(r"[A-Za-z0-9_.\-]+")
"""A run, host or role name: one Zenoh key chunk (also what a host agent accepts)."""
ENDPOINT = re.compile(r"(tcp|udp|tls)/([^:/]+|\[[0-9a-fA-F:]+\]):(\d+)")

_TOP_KEYS = {"run", "output", "replications", "seed", "curve_bin", "hosts", "launcher", "zenoh",
             "environment", "architecture", "policy", "reward", "punishment",
             "classifier_systems", "schedule", "parallel_training", "checkpoint", "profile",
             "initial"}
_HOST_KEYS = {"address", "agent"}
_ZENOH_KEYS = {"base_port", "endpoints", "low_latency", "auth", "tls"}
_AUTH_KEYS = {"user", "password", "dictionary_file"}
_TLS_KEYS = {"root_ca_certificate", "listen_certificate", "listen_private_key"}
_CHECKPOINT_KEYS = {"every", "dir"}
_ENV_KEYS = {"kind", "host", "port", "parameters"}
_CS_KEYS = {"population", "message_list", "workers", "topology", "host", "worker_hosts",
            "params", "coordinator_slice", "coordinator"}
COORDINATOR_PLACES = ("process", "launcher")
"""Where a CS's coordinator runs: its own process, or inside the launcher (`CSDeploy`)."""


@dataclass(frozen=True, slots=True)
class Host:
    """A machine: the address its processes listen on, and (remote hosts) its host agent's
    Zenoh endpoint, which the launcher asks to start that host's share of the processes."""

    name: str
    address: str
    agent: str | None = None

    @property
    def remote(self) -> bool:
        return self.agent is not None


@dataclass(frozen=True, slots=True)
class Process:
    """One OS process of the fleet: its role, where it runs and the endpoint it listens on."""

    role: str
    """launcher, environment, coordinator.<cs> or worker.<cs>.<i>."""
    host: str
    endpoint: str


BENCH = "bench"
"""`port: bench`: the environment service starts a bench robot on a pseudo-terminal itself."""
_ROBOT_KEYS = {"trainer", "lesion"}


@dataclass(frozen=True, slots=True)
class RobotSetup:
    """`kind: robot-bridge`: the serial port and the trainer (docs/robot.md)."""

    port: str
    """A device path, a pyserial URL (socket://host:port), or `bench`."""
    trainer: str = "result"
    """The reinforcement program: reward-the-intention or reward-the-result (section 6.3)."""
    lesion: str = "none"
    """The bench robot's condition (section 6.4); only with `port: bench`."""

    def __post_init__(self) -> None:
        if self.trainer not in TRAINERS:
            raise ValueError(f"trainer must be one of {', '.join(TRAINERS)}, got "
                             f"{self.trainer!r}")
        if self.lesion not in LESIONS:
            raise ValueError(f"lesion must be one of {', '.join(LESIONS)}, got {self.lesion!r}")
        if self.lesion != "none" and self.port != BENCH:
            raise ValueError(f"lesions are the bench robot's: give port {BENCH!r} (a real "
                             f"robot's lesions are made with a screwdriver)")

    def argv(self) -> list[str]:
        """The environment service's options for this robot."""
        return ["--robot-port", self.port, "--trainer", self.trainer, "--lesion", self.lesion]


@dataclass(frozen=True, slots=True)
class Environment:
    kind: Literal["world", "robot-bridge"]
    host: str
    world: WorldConfig | None
    """Checked world parameters (kind world); the schedule's predator mode overrides theirs."""
    parameters: dict[str, Any] = field(default_factory=dict)
    """As written (kind world: WorldConfig fields; kind robot-bridge: trainer, lesion)."""
    robot: RobotSetup | None = None
    """Kind robot-bridge: the checked port and parameters."""


@dataclass(frozen=True, slots=True)
class CSDeploy:
    """One classifier system: its parameters, its worker subnet and where it runs."""

    name: str
    params: ICSParams
    workers: int
    """Partitions of the population (the coordinator's own included)."""
    topology: Topology
    """The worker processes' topology."""
    host: str
    """Where its coordinator runs."""
    worker_hosts: tuple[str, ...]
    """One per worker process, in partition order."""
    coordinator_slice: bool = False
    """The coordinator holds partition 0 itself; worker processes hold 1..workers-1."""
    coordinator: str = "process"
    """``process``: the coordinator is its own process (``coordinator.<cs>``, on ``host``);
    ``launcher``: it runs inside the launcher, next to the experiment's loop, so a cycle
    needs no round trip between the two (``host`` is then only the workers' default)."""

    @property
    def in_launcher(self) -> bool:
        return self.coordinator == "launcher"

    @property
    def partitions(self) -> range:
        """The partitions its worker processes hold (each process's role index is its
        partition, so ``worker.<cs>.<i>`` starts from ``slice-<i>`` of a checkpoint)."""
        return range(int(self.coordinator_slice), self.workers)


@dataclass(frozen=True, slots=True)
class Security:
    """Zenoh access control for every session of the fleet (eclipse-zenoh 1.x config):
    user/password authentication (``transport/auth/usrpwd``) and/or TLS links
    (``transport/link/tls``).  Paths are absolute (resolved against the fleet file's folder)."""

    user: str | None = None
    password: str | None = field(default=None, repr=False)
    dictionary_file: str | None = None
    tls_root_ca_certificate: str | None = None
    tls_listen_certificate: str | None = None
    tls_listen_private_key: str | None = None

    def zenoh_fields(self) -> dict[str, str]:
        """The `ZenohConfig` fields this sets (the others stay unset)."""
        out = {"user": self.user, "password": self.password,
               "usrpwd_dictionary_file": self.dictionary_file,
               "tls_root_ca_certificate": self.tls_root_ca_certificate,
               "tls_listen_certificate": self.tls_listen_certificate,
               "tls_listen_private_key": self.tls_listen_private_key}
        return {k: v for k, v in out.items() if v is not None}

    @property
    def tls(self) -> bool:
        return self.tls_root_ca_certificate is not None


@dataclass(frozen=True, slots=True)
class CheckpointSpec:
    """Coordinated checkpoints every ``every`` cycles into ``dir`` (docs/reliability.md)."""

    every: int
    dir: Path


@dataclass(frozen=True, slots=True)
class Fleet:
    file: str
    run: str
    output: Path
    experiment: Experiment
    """The schedule as an experiment of one configuration (named after the run)."""
    hosts: dict[str, Host]
    launcher_host: str
    environment: Environment
    classifier_systems: dict[str, CSDeploy]
    processes: dict[str, Process]
    """Every process by role, with its endpoint."""
    low_latency: bool = False
    parallel_training: bool = True
    """Modular shaping: train CS-play and CS-hide at the same time (two worlds)."""
    security: Security | None = None
    checkpoint: CheckpointSpec | None = None
    """Checkpoints and recovery of lost processes (None: off, a lost process fails the run)."""

    @property
    def config(self) -> RunConfig:
        return self.experiment.configs[0]

    @property
    def architecture(self) -> str:
        return self.config.architecture

    def endpoint(self, role: str) -> str:
        return self.processes[role].endpoint

    def worker_endpoints(self, cs: str) -> list[str]:
        """The worker processes' endpoints, in partition order."""
        return [self.processes[f"worker.{cs}.{i}"].endpoint
                for i in self.classifier_systems[cs].partitions]


def load_fleet(path: str | Path) -> Fleet:
    return parse_fleet(read_text(path, "fleet file"), str(path))


def parse_fleet(text: str, file: str = "<yaml>") -> Fleet:
    where = Where(file)
    doc = mapping(load_yaml(text, file), where)
    check_keys(doc, _TOP_KEYS, where)
    require(doc, ("run", "environment", "architecture", "classifier_systems", "schedule"), where)
    run = string(doc["run"], where.child("run", doc))
    if not RUN_NAME.fullmatch(run):
        raise where.child("run", doc).error(f"must match [A-Za-z0-9_.-]+ (one key chunk), "
                                            f"got {run!r}")
    hosts = _hosts(doc.get("hosts"), where.child("hosts", doc))
    arch = choice(doc["architecture"], tuple(CS_OF), where.child("architecture", doc))
    launcher_host = _launcher(doc.get("launcher"), hosts, where.child("launcher", doc))
    env = _environment(doc["environment"], hosts, where.child("environment", doc))
    profile = parse_profile(doc, None, where)
    css = _classifier_systems(doc["classifier_systems"], arch, hosts,
                              where.child("classifier_systems", doc), profile)
    phases = _schedule(doc["schedule"], arch, where.child("schedule", doc), profile)
    policy = choice(doc.get("policy", "rewards-and-punishments"),
                    ("rewards-and-punishments", "only-rewards"), where.child("policy", doc))
    world = dict(env.parameters) if env.kind == "world" else {}
    config = RunConfig(name=run, architecture=arch, phases=phases,  # type: ignore[arg-type]
                       policy=policy,  # type: ignore[arg-type]
                       reward=number(doc.get("reward", 10.0), where.child("reward", doc)),
                       punishment=number(doc.get("punishment", 15.0),
                                         where.child("punishment", doc)),
                       cs={n: c.params for n, c in css.items()}, world=world,
                       initial=parse_initial(doc.get("initial", {}) or {}, arch,
                                             where.child("initial", doc)),
                       profile=profile)  # type: ignore[arg-type]
    experiment = Experiment(
        name=run, configs=(config,),
        runs=integer(doc.get("replications", 1), where.child("replications", doc), 1),
        seed=integer(doc.get("seed", 1), where.child("seed", doc), 0),
        curve_bin=integer(doc.get("curve_bin", 10), where.child("curve_bin", doc), 1))
    zw = where.child("zenoh", doc)
    znode = mapping(doc.get("zenoh", {}) or {}, zw)
    check_keys(znode, _ZENOH_KEYS, zw)
    low_latency = znode.get("low_latency", False)
    if not isinstance(low_latency, bool):
        raise zw.child("low_latency", znode).error(f"must be true or false, got {low_latency!r}")
    security = _security(znode, file, zw)
    processes = _processes(znode, hosts, launcher_host, env, css, zw,
                           "tls" if security is not None and security.tls else "tcp")
    parallel = doc.get("parallel_training", True)
    if not isinstance(parallel, bool):
        raise where.child("parallel_training", doc).error(
            f"must be true or false, got {parallel!r}")
    output = Path(string(doc.get("output", f"out/deploy/{run}"), where.child("output", doc)))
    checkpoint = _checkpoint(doc.get("checkpoint"), output, where.child("checkpoint", doc))
    if checkpoint is not None and env.kind == "robot-bridge":
        raise where.child("checkpoint", doc).error(
            "a robot-bridge environment cannot be checkpointed: recovery rewinds the "
            "environment, and a robot cannot be rewound")
    return Fleet(file=file, run=run, output=output, experiment=experiment, hosts=hosts,
                 launcher_host=launcher_host, environment=env, classifier_systems=css,
                 processes=processes, low_latency=low_latency, parallel_training=parallel,
                 security=security, checkpoint=checkpoint)


# -- sections -----------------------------------------------------------------------------

def _checkpoint(node: Any, output: Path, where: Where) -> CheckpointSpec | None:
    """``checkpoint: {every: C, dir: PATH}`` (dir defaults to <output>/checkpoints)."""
    if node is None:
        return None
    m = mapping(node, where)
    check_keys(m, _CHECKPOINT_KEYS, where)
    require(m, ("every",), where)
    every = integer(m["every"], where.child("every", m), 1)
    folder = Path(string(m["dir"], where.child("dir", m))) if "dir" in m \
        else output / "checkpoints"
    return CheckpointSpec(every, folder)


def _existing_file(value: Any, base: Path, where: Where) -> str:
    """A path (relative to the fleet file's folder) that names a readable file."""
    text = string(value, where)
    path = Path(text) if Path(text).is_absolute() else base / text
    if not path.is_file():
        raise where.error(f"file {text!r} does not exist (looked for {path})")
    return str(path.resolve())


def _security(znode: dict[str, Any], file: str, where: Where) -> Security | None:
    """``zenoh.auth`` (user, password, dictionary_file: all three, because every process
    both listens and connects) and ``zenoh.tls`` (root_ca_certificate, listen_certificate,
    listen_private_key: all three, and then every endpoint is ``tls/...``)."""
    base = Path(file).resolve().parent if not file.startswith("<") else Path.cwd()
    fields: dict[str, str] = {}
    if znode.get("auth") is not None:
        aw = where.child("auth", znode)
        a = mapping(znode["auth"], aw)
        check_keys(a, _AUTH_KEYS, aw)
        require(a, tuple(sorted(_AUTH_KEYS)), aw)
        fields["user"] = string(a["user"], aw.child("user", a))
        fields["password"] = string(a["password"], aw.child("password", a))
        remember(fields["password"])
        if not fields["user"] or not fields["password"]:
            raise aw.error("user and password must not be empty")
        fields["dictionary_file"] = _existing_file(a["dictionary_file"], base,
                                                   aw.child("dictionary_file", a))
    if znode.get("tls") is not None:
        tw = where.child("tls", znode)
        t = mapping(znode["tls"], tw)
        check_keys(t, _TLS_KEYS, tw)
        require(t, tuple(sorted(_TLS_KEYS)), tw)
        for key in sorted(_TLS_KEYS):
            fields[f"tls_{key}"] = _existing_file(t[key], base, tw.child(key, t))
    return Security(**fields) if fields else None

def _hosts(node: Any, where: Where) -> dict[str, Host]:
    if node is None:
        return {LOCAL: Host(LOCAL, "127.0.0.1")}
    m = mapping(node, where)
    if not m:
        raise where.error("must name at least one host")
    hosts = {}
    for name, spec in m.items():
        hw = where.child(name, m)
        if not RUN_NAME.fullmatch(name):
            raise hw.error(f"host name must match [A-Za-z0-9_.-]+, got {name!r}")
        h = mapping(spec, hw)
        check_keys(h, _HOST_KEYS, hw)
        require(h, ("address",), hw)
        address = string(h["address"], hw.child("address", h))
        try:
            ipaddress.ip_address(address)
        except ValueError as err:
            raise hw.child("address", h).error(f"must be an IP address, got {address!r}") \
                from err
        agent = h.get("agent")
        if agent is not None:
            agent = _endpoint(agent, hw.child("agent", h))
        hosts[name] = Host(name, address, agent)
    return hosts


def _host_ref(value: Any, hosts: dict[str, Host], where: Where) -> str:
    """A host name that the hosts section defines (nearest name suggested)."""
    if value is None:
        return next(iter(hosts))
    if not isinstance(value, str) or value not in hosts:
        import difflib

        close = difflib.get_close_matches(str(value), list(hosts), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise where.error(f"unknown host {value!r} (hosts: {', '.join(hosts)}){hint}")
    return value


def _launcher(node: Any, hosts: dict[str, Host], where: Where) -> str:
    if node is None:
        local = [n for n, h in hosts.items() if not h.remote]
        if not local:
            raise where.error("every host has an agent: say which one the launcher runs on "
                              "(launcher: {host: NAME})")
        return local[0]
    m = mapping(node, where)
    check_keys(m, {"host"}, where)
    name = _host_ref(m.get("host"), hosts, where.child("host", m))
    if hosts[name].remote:
        raise where.child("host", m).error(f"the launcher runs where `alecsys launch` runs; "
                                           f"host {name!r} has an agent (remote)")
    return name


def _environment(node: Any, hosts: dict[str, Host], where: Where) -> Environment:
    m = mapping(node, where)
    check_keys(m, _ENV_KEYS, where)
    require(m, ("kind",), where)
    kind = choice(m["kind"], ENV_KINDS, where.child("kind", m))
    host = _host_ref(m.get("host"), hosts, where.child("host", m))
    pw = where.child("parameters", m)
    params = dict(mapping(m.get("parameters", {}) or {}, pw))
    if kind == "robot-bridge":
        require(m, ("port",), where)
        port = string(m["port"], where.child("port", m))
        check_keys(params, _ROBOT_KEYS, pw)
        trainer = choice(params.get("trainer", "result"), TRAINERS,
                         pw.child("trainer", params))
        lesion = choice(params.get("lesion", "none"), LESIONS, pw.child("lesion", params))
        try:
            robot = RobotSetup(port, trainer, lesion)
        except ValueError as err:
            raise pw.child("lesion", params).error(str(err)) from err
        return Environment("robot-bridge", host, None, params, robot)
    if "port" in m:
        raise where.child("port", m).error("only a robot-bridge environment takes a port")
    world_fields = set(WorldConfig.__dataclass_fields__) - {"predator_mode"}
    check_keys(params, world_fields, pw)
    try:
        world = WorldConfig.from_dict(params)
    except (ConfigError, TypeError) as err:
        raise pw.error(str(err)) from err
    return Environment("world", host, world, params)


def _classifier_systems(node: Any, arch: str, hosts: dict[str, Host],
                        where: Where, profile: str = "paper") -> dict[str, CSDeploy]:
    m = mapping(node, where)
    wanted = CS_OF[arch]
    for name in m:
        if name not in wanted and any(name in names for names in CS_OF.values()):
            raise where.child(name, m).error(f"architecture {arch!r} has no classifier system "
                                             f"{name!r} (it has: {', '.join(wanted)})")
    check_keys(m, set(wanted), where)
    for name in wanted:
        if name not in m:
            raise where.error(f"architecture {arch!r} needs classifier system {name!r} "
                              f"(it has: {', '.join(wanted)})")
    out = {}
    for name in wanted:
        cw = where.child(name, m)
        c = mapping(m[name] if m[name] is not None else LinedDict({}, {}), cw)
        check_keys(c, _CS_KEYS, cw)
        base = profile_params(profile)[name]
        pw = cw.child("params", c)
        extra = dict(mapping(c.get("params", {}) or {}, pw))
        check_keys(extra, set(ICSParams.__dataclass_fields__) - {"population", "message_list"},
                   pw)
        population = integer(c.get("population", base.population), cw.child("population", c), 1)
        ml = integer(c.get("message_list", base.message_list), cw.child("message_list", c), 1)
        try:
            params = base.replace(**extra, population=population, message_list=ml)
        except ConfigError as err:
            raise pw.error(str(err)) from err
        check_paper_params(params, profile, pw)
        workers = integer(c.get("workers", 1), cw.child("workers", c), 1)
        if workers > population:
            raise cw.child("workers", c).error(f"{workers} workers for only {population} rules "
                                               f"(each worker needs at least one)")
        own = _coordinator_slice(c, workers, cw)
        place = _coordinator_place(c, cw)
        processes = workers - own
        tw = cw.child("topology", c)
        spec = string(c.get("topology", "tree:2"), tw)
        try:
            topology = Topology.parse(spec, processes)
        except ConfigError as err:
            hint = "" if "workers" in str(err) else f" (this CS has {processes} worker " \
                                                    f"process(es))"
            raise tw.error(f"{err}{hint}") from err
        host = _host_ref(c.get("host"), hosts, cw.child("host", c))
        hw = cw.child("worker_hosts", c)
        placed = c.get("worker_hosts")
        if placed is None:
            worker_hosts = (host,) * processes
        else:
            if isinstance(placed, str):
                placed = [placed] * processes
            if not isinstance(placed, list) or len(placed) != processes:
                raise hw.error(f"must be a host name or a list of {processes} host names (one "
                               f"per worker process), got {placed!r}")
            worker_hosts = tuple(_host_ref(h, hosts, hw.child(i)) for i, h in enumerate(placed))
        out[name] = CSDeploy(name, params, workers, topology, host, worker_hosts, own, place)
    return out


def _coordinator_place(c: dict[str, Any], cw: Where) -> str:
    """``coordinator: process | launcher`` (default process)."""
    place = c.get("coordinator", "process")
    if place not in COORDINATOR_PLACES:
        raise cw.child("coordinator", c).error(
            f"must be one of {', '.join(COORDINATOR_PLACES)}, got {place!r}")
    return str(place)


def _coordinator_slice(c: dict[str, Any], workers: int, cw: Where) -> bool:
    """``coordinator_slice: true``: the coordinator holds partition 0 (one process and its
    messages fewer per cycle); it needs a second partition for a worker process."""
    if "coordinator_slice" not in c:
        return False
    sw = cw.child("coordinator_slice", c)
    own = c["coordinator_slice"]
    if not isinstance(own, bool):
        raise sw.error(f"must be true or false, got {own!r}")
    if own and workers < 2:
        raise sw.error(f"needs at least 2 workers (partitions), got {workers}")
    return own


def _schedule(node: Any, arch: str, where: Where, profile: str = "paper") -> tuple[Phase, ...]:
    if not isinstance(node, list) or not node:
        raise where.error("must be a non-empty list of phases")
    phases = tuple(parse_phase(p, where.child(i), profile) for i, p in enumerate(node))
    if not any(p.test for p in phases):
        raise where.error("needs a test phase (test: true) where P is measured")
    names = set(CS_OF[arch])
    for i, phase in enumerate(phases):
        for cs in phase.learn:
            if cs not in names:
                raise where.child(i).child("learn").error(
                    f"architecture {arch!r} has no classifier system {cs!r} "
                    f"(it has: {', '.join(sorted(names))})")
        if arch == "monolithic" and phase.driver != "all":
            raise where.child(i).child("driver").error("a monolithic architecture has one "
                                                       "driver: leave driver out (all)")
    return phases


def _endpoint(value: Any, where: Where) -> str:
    if not isinstance(value, str) or not ENDPOINT.fullmatch(value):
        raise where.error(f"must be a Zenoh endpoint like tcp/10.0.0.2:7447, got {value!r}")
    port = int(ENDPOINT.fullmatch(value).group(3))  # type: ignore[union-attr]
    if not 1 <= port <= 65535:
        raise where.error(f"port must be in 1..65535, got {port}")
    return value


def roles(env: Environment, css: dict[str, CSDeploy]) -> list[tuple[str, str]]:
    """Every process role in launch order, with its host (the launcher first)."""
    out = [("environment", env.host)]
    for name, c in css.items():
        if not c.in_launcher:
            out.append((f"coordinator.{name}", c.host))
        out += [(f"worker.{name}.{i}", h) for i, h in zip(c.partitions, c.worker_hosts,
                                                           strict=True)]
    return out


def _processes(znode: dict[str, Any], hosts: dict[str, Host], launcher_host: str,
               env: Environment, css: dict[str, CSDeploy], where: Where,
               protocol: str = "tcp") -> dict[str, Process]:
    """Endpoints: ``base_port`` gives role i the port base+i on its host's address;
    ``endpoints`` names any of them explicitly (explicit ones win).  With TLS every endpoint
    must be ``tls/...`` (a plain one would be a way in without the certificate)."""
    all_roles = [("launcher", launcher_host), *roles(env, css)]
    explicit_node = znode.get("endpoints", {}) or {}
    ew = where.child("endpoints", znode)
    explicit = mapping(explicit_node, ew)
    check_keys(explicit, {r for r, _ in all_roles}, ew)
    base = znode.get("base_port")
    if base is not None:
        base = integer(base, where.child("base_port", znode), 1024)
        if base + len(all_roles) - 1 > 65535:
            raise where.child("base_port", znode).error(
                f"{len(all_roles)} processes need ports {base}..{base + len(all_roles) - 1}, "
                f"beyond 65535")
    out: dict[str, Process] = {}
    used: dict[tuple[str, int], str] = {}
    for i, (role, host) in enumerate(all_roles):
        if role in explicit:
            ep = _endpoint(explicit[role], ew.child(role, explicit))
            rw = ew.child(role, explicit)
        elif base is not None:
            ep = f"{protocol}/{hosts[host].address}:{base + i}"
            rw = where.child("base_port", znode)
        else:
            raise where.error(f"no endpoint for {role}: give zenoh.base_port or "
                              f"zenoh.endpoints.{role}")
        match = ENDPOINT.fullmatch(ep)
        assert match is not None
        if (match.group(1) == "tls") != (protocol == "tls"):
            raise rw.error(f"{role}: endpoint {ep} is {match.group(1)}, but " + (
                "zenoh.tls is set: every endpoint must be tls/HOST:PORT" if protocol == "tls"
                else "tls endpoints need the zenoh.tls section (certificates)"))
        key = (match.group(2), int(match.group(3)))
        if key in used:
            raise rw.error(f"{role} and {used[key]} both use {key[0]}:{key[1]} "
                           f"(duplicate port)")
        used[key] = role
        out[role] = Process(role, host, ep)
    return out
