"""The fleet schema: the examples parse, and malformed files give the intended message with
the file, the line and the key path (deploy/schema.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from alecsys_net.deploy.launcher import quick
from alecsys_net.deploy.schema import RobotSetup, load_fleet, parse_fleet
from alecsys_net.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[1] / "deploy" / "examples"

GOOD = """\
run: t
hosts:
  a: {address: 127.0.0.1}
  b: {address: 10.0.0.2, agent: tcp/10.0.0.2:7600}
zenoh:
  base_port: 18000
environment:
  kind: world
  parameters: {arena_width: 80}
architecture: monolithic
classifier_systems:
  global:
    population: 300
    workers: 3
    topology: tree:2
    worker_hosts: [a, b, b]
    params: {bid_tax: 0.02}
schedule:
  - {name: learn, cycles: 100, learn: [global]}
  - {name: test, cycles: 50, test: true}
"""


def test_good_file_parses_into_the_experiment() -> None:
    f = parse_fleet(GOOD, "good.yaml")
    assert f.run == "t" and f.architecture == "monolithic"
    cs = f.classifier_systems["global"]
    assert cs.workers == 3 and cs.topology.spec == "tree:2"
    assert cs.params.population == 300 and cs.params.bid_tax == 0.02 and cs.params.k == 9
    assert f.config.cs["global"] == cs.params
    assert f.config.world == {"arena_width": 80}
    assert f.endpoint("launcher") == "tcp/127.0.0.1:18000"
    assert f.endpoint("environment") == "tcp/127.0.0.1:18001"
    assert f.endpoint("coordinator.global") == "tcp/127.0.0.1:18002"
    assert f.worker_endpoints("global") == ["tcp/127.0.0.1:18003", "tcp/10.0.0.2:18004",
                                            "tcp/10.0.0.2:18005"]
    assert [p.cycles for p in quick(f.experiment).configs[0].phases] == [100, 50]


@pytest.mark.parametrize("path", sorted(p for p in EXAMPLES.rglob("*.yaml")
                                         if not p.name.endswith("-hosts.yaml")),
                         ids=lambda p: p.stem)  # *-hosts.yaml: `experiment --hosts` files
def test_examples_parse(path: Path) -> None:
    f = load_fleet(path)
    assert f.processes and f.experiment.configs[0].phases


def _bad(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new)


def _slice(value: str, workers: int = 3) -> str:
    return _bad("    workers: 3", f"    workers: {workers}\n    coordinator_slice: {value}")


# (file text, expected fragments of the message): ten (and more) malformed files
MALFORMED = {
    "typo-top-level": (_bad("architecture:", "architecure:"),
                       ["bad.yaml:10: architecure: unknown key", "did you mean 'architecture'"]),
    "typo-cs-key": (_bad("    workers: 3", "    wrokers: 3"),
                    ["bad.yaml:14: classifier_systems.global.wrokers", "did you mean 'workers'"]),
    "typo-ics-param": (_bad("bid_tax: 0.02", "bid_tx: 0.02"),
                       ["classifier_systems.global.params.bid_tx", "did you mean 'bid_tax'"]),
    "typo-world-field": (_bad("arena_width: 80", "arena_widht: 80"),
                         ["environment.parameters.arena_widht", "did you mean 'arena_width'"]),
    "wrong-type": (_bad("population: 300", "population: three hundred"),
                   ["bad.yaml:13: classifier_systems.global.population",
                    "must be an integer, got 'three hundred'"]),
    "missing-section": (GOOD.split("schedule:")[0],
                        ["bad.yaml: <top>: missing required key 'schedule'"]),
    "impossible-torus": (_bad("topology: tree:2", "topology: torus:2x2"),
                         ["bad.yaml:15: classifier_systems.global.topology", "2x2",
                          "3 workers"]),
    "workers-over-population": (_bad("population: 300", "population: 2"),
                                ["classifier_systems.global.workers",
                                 "3 workers for only 2 rules"]),
    "unknown-host": (_bad("worker_hosts: [a, b, b]", "worker_hosts: [a, b, c]"),
                     ["classifier_systems.global.worker_hosts[2]", "unknown host 'c'",
                      "hosts: a, b"]),
    "duplicate-port": (_bad("  base_port: 18000",
                            "  base_port: 18000\n  endpoints: {environment: tcp/127.0.0.1:18000}"),
                       ["zenoh.endpoints.environment", "launcher", "127.0.0.1:18000",
                        "duplicate port"]),
    "wrong-architecture": (_bad("architecture: monolithic", "architecture: swich"),
                           ["architecture", "did you mean 'switch'"]),
    "phase-typo": (_bad("{name: learn, cycles: 100", "{name: learn, cyles: 100"),
                   ["schedule[0].cyles", "did you mean 'cycles'"]),
    "cs-of-other-architecture": (_bad("  global:\n", "  play:\n"),
                                 ["bad.yaml:12: classifier_systems.play",
                                  "architecture 'monolithic' has no classifier system 'play'"]),
    "bad-topology-syntax": (_bad("topology: tree:2", "topology: ring:3"),
                            ["classifier_systems.global.topology"]),
    "no-endpoints": (_bad("  base_port: 18000\n", "  low_latency: false\n"),
                     ["zenoh", "no endpoint for launcher", "base_port"]),
    "bad-address": (_bad("{address: 10.0.0.2,", "{address: ten.0.0.2,"),
                    ["hosts.b.address", "must be an IP address"]),
    "coordinator-slice-not-bool": (_slice("yes please"),
                                   ["classifier_systems.global.coordinator_slice",
                                    "must be true or false"]),
    "coordinator-slice-one-worker": (_slice("true", workers=1),
                                     ["classifier_systems.global.coordinator_slice",
                                      "needs at least 2 workers"]),
    "coordinator-slice-worker-hosts": (_slice("true"),
                                       ["classifier_systems.global.worker_hosts",
                                        "list of 2 host names"]),
    "coordinator-place-unknown": (_bad("    workers: 3", "    workers: 3\n    coordinator: host"),
                                  ["bad.yaml:15: classifier_systems.global.coordinator",
                                   "must be one of process, launcher, got 'host'"]),
}


def test_a_coordinator_in_the_launcher_is_no_process_of_the_fleet() -> None:
    """``coordinator: launcher``: no coordinator role (so no port: the workers take the
    next ones), the same workers and partitions."""
    f = parse_fleet(_bad("    workers: 3", "    workers: 3\n    coordinator: launcher"),
                    "good.yaml")
    cs = f.classifier_systems["global"]
    assert cs.in_launcher and list(cs.partitions) == [0, 1, 2]
    assert sorted(f.processes) == ["environment", "launcher", "worker.global.0",
                                   "worker.global.1", "worker.global.2"]
    assert f.worker_endpoints("global") == ["tcp/127.0.0.1:18002", "tcp/10.0.0.2:18003",
                                            "tcp/10.0.0.2:18004"]
    assert not parse_fleet(GOOD, "good.yaml").classifier_systems["global"].in_launcher


def test_coordinator_slice_leaves_the_worker_processes_the_other_partitions() -> None:
    f = parse_fleet(_slice("true").replace("worker_hosts: [a, b, b]", "worker_hosts: [a, b]"),
                    "good.yaml")
    cs = f.classifier_systems["global"]
    assert cs.workers == 3 and cs.coordinator_slice and list(cs.partitions) == [1, 2]
    assert cs.topology.workers == 2  # the worker processes' topology
    assert [r for r in f.processes if r.startswith("worker.")] == ["worker.global.1",
                                                                   "worker.global.2"]
    assert f.worker_endpoints("global") == ["tcp/127.0.0.1:18003", "tcp/10.0.0.2:18004"]


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_file_gives_the_intended_message(name: str) -> None:
    text, fragments = MALFORMED[name]
    with pytest.raises(ConfigError) as info:
        parse_fleet(text, "bad.yaml")
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_not_yaml_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not valid YAML"):
        parse_fleet("run: [unclosed", "x.yaml")
    with pytest.raises(ConfigError, match="cannot read the fleet file"):
        load_fleet(tmp_path / "nope.yaml")


def _robot_env(body: str) -> str:
    return _bad("  kind: world\n  parameters: {arena_width: 80}", "  kind: robot-bridge\n" + body)


def test_robot_bridge_environment_is_checked() -> None:
    f = parse_fleet(_robot_env("  port: /dev/ttyUSB0"), "rb.yaml")
    assert f.environment.kind == "robot-bridge" and f.environment.world is None
    assert f.environment.robot == RobotSetup("/dev/ttyUSB0", "result", "none")
    f = parse_fleet(_robot_env("  port: bench\n  parameters: {trainer: intention, "
                               "lesion: bad-motors}"), "rb.yaml")
    assert f.environment.robot == RobotSetup("bench", "intention", "bad-motors")
    assert f.environment.robot.argv() == ["--robot-port", "bench", "--trainer", "intention",
                                          "--lesion", "bad-motors"]


@pytest.mark.parametrize(("body", "fragments"), [
    ("  parameters: {trainer: result}", ["rb.yaml:7: environment: missing required key 'port'"]),
    ("  port: 5", ["environment.port: must be a non-empty string, got 5"]),
    ("  port: bench\n  parameters: {trainer: results}",
     ["environment.parameters.trainer", "did you mean 'result'"]),
    ("  port: bench\n  parameters: {baud: 9600}",
     ["environment.parameters.baud: unknown key"]),
    ("  port: /dev/ttyUSB0\n  parameters: {lesion: blind-eye}",
     ["environment.parameters.lesion", "lesions are the bench robot's"]),
    ("  port: bench\ncheckpoint: {every: 100}",
     ["checkpoint", "a robot cannot be rewound"]),
])
def test_robot_bridge_errors_name_the_key(body: str, fragments: list[str]) -> None:
    with pytest.raises(ConfigError) as err:
        parse_fleet(_robot_env(body), "rb.yaml")
    for fragment in fragments:
        assert fragment in str(err.value), str(err.value)


SECURE = """\
run: t
output: out/t
zenoh:
  base_port: 18000
{zenoh}environment: {{kind: world}}
architecture: monolithic
classifier_systems:
  global: {{population: 30, workers: 2}}
{checkpoint}schedule:
  - {{name: learn, cycles: 100, learn: [global]}}
  - {{name: test, cycles: 50, test: true}}
"""


def _secure(tmp_path: Path, zenoh: str = "", checkpoint: str = "") -> Path:
    path = tmp_path / "fleet.yaml"
    path.write_text(SECURE.format(zenoh=zenoh, checkpoint=checkpoint))
    return path


def test_checkpoint_and_access_control_keys_parse(tmp_path: Path) -> None:
    for name in ("users.txt", "ca.pem", "cert.pem", "key.pem"):
        (tmp_path / name).write_text("x\n")
    f = load_fleet(_secure(
        tmp_path,
        "  auth: {user: fleet, password: pw, dictionary_file: users.txt}\n"
        "  tls: {root_ca_certificate: ca.pem, listen_certificate: cert.pem, "
        "listen_private_key: key.pem}\n",
        "checkpoint: {every: 25, dir: ckpt}\n"))
    assert f.checkpoint is not None and f.checkpoint.every == 25
    assert f.checkpoint.dir == Path("ckpt")
    assert f.security is not None and f.security.user == "fleet"
    assert f.security.zenoh_fields()["usrpwd_dictionary_file"] == str(tmp_path / "users.txt")
    assert f.security.zenoh_fields()["tls_root_ca_certificate"] == str(tmp_path / "ca.pem")
    assert f.endpoint("launcher") == "tls/127.0.0.1:18000"  # TLS: every endpoint is tls/
    plain = load_fleet(_secure(tmp_path, checkpoint="checkpoint: {every: 5}\n"))
    assert plain.security is None and plain.checkpoint is not None
    assert plain.checkpoint.dir == Path("out/t/checkpoints")


@pytest.mark.parametrize(("zenoh", "checkpoint", "message"), [
    ("  auth: {user: fleet, password: pw, dictionary_file: missing.txt}\n", "",
     "fleet.yaml:5: zenoh.auth.dictionary_file: file 'missing.txt' does not exist"),
    ("  auth: {user: fleet, dictionary_file: users.txt}\n", "",
     "fleet.yaml:5: zenoh.auth: missing required key 'password'"),
    ("  auth: {user: fleet, pasword: pw, dictionary_file: users.txt}\n", "",
     "did you mean 'password'?"),
    ("  tls: {root_ca_certificate: users.txt, listen_certificate: nope.pem, "
     "listen_private_key: users.txt}\n", "",
     "fleet.yaml:5: zenoh.tls.listen_certificate: file 'nope.pem' does not exist"),
    ("  endpoints: {launcher: tls/127.0.0.1:19000}\n", "",
     "zenoh.endpoints.launcher: launcher: endpoint tls/127.0.0.1:19000 is tls, but tls "
     "endpoints need the zenoh.tls section"),
    ("", "checkpoint: {every: 0}\n", "fleet.yaml:9: checkpoint.every: must be >= 1, got 0"),
    ("", "checkpoint: {dir: x}\n", "checkpoint: missing required key 'every'"),
    ("", "checkpoint: {every: 5, evry: 3}\n", "did you mean 'every'?"),
])
def test_bad_checkpoint_and_access_control_keys(tmp_path: Path, zenoh: str, checkpoint: str,
                                                message: str) -> None:
    (tmp_path / "users.txt").write_text("fleet:pw\n")
    with pytest.raises(ConfigError) as err:
        load_fleet(_secure(tmp_path, zenoh, checkpoint))
    assert message in str(err.value)
    assert str(err.value).startswith(str(tmp_path / "fleet.yaml"))
