"""One fleet across two network namespaces as two hosts (deploy/examples/multi-host/).

Host b is a network namespace joined to this one by a veth pair (10.231.0.1/24 here,
10.231.0.2/24 there); `alecsys host` runs inside it and starts host b's two workers for the
launcher.  Needs root and a kernel that allows `ip netns add`: skipped, with the reason,
otherwise.  The namespace, the link and every process go away in the teardown, pass or fail.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from test_deploy_spread import TABLE, _cli, _numbers

from alecsys_net.deploy.launcher import quick
from alecsys_net.deploy.schema import load_fleet
from alecsys_net.deploy.spawner import leftover_pids
from alecsys_net.experiments.runner import run_one
from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.testing import ProcessGroup, free_port, loopback_endpoint, wait_until

FLEET = Path(__file__).resolve().parents[1] / "deploy" / "examples" / "multi-host" / \
    "two-hosts.yaml"
NS = f"alx-b-{os.getpid()}"
VETH_A, VETH_B = f"vxa{os.getpid() % 100000}", f"vxb{os.getpid() % 100000}"


def _ip(*args: str, ns: str | None = None) -> subprocess.CompletedProcess[str]:
    cmd = ["ip", "netns", "exec", ns, "ip", *args] if ns else ["ip", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=10)


def _why_not() -> str | None:
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    probe = _ip("netns", "add", f"{NS}-probe")
    if probe.returncode != 0:
        return f"`ip netns add` is not allowed here: {probe.stderr.strip()}"
    _ip("netns", "del", f"{NS}-probe")
    if _ip("-o", "addr").stdout.count("10.231.0.") > 0:
        return "10.231.0.0/24 is already configured on this machine (another run?)"
    return None


@pytest.fixture
def two_hosts() -> Iterator[None]:
    why = _why_not()
    if why:
        pytest.skip(why)
    try:
        steps = [
            ("netns", "add", NS),
            ("link", "add", VETH_A, "type", "veth", "peer", "name", VETH_B),
            ("link", "set", VETH_B, "netns", NS),
            ("addr", "add", "10.231.0.1/24", "dev", VETH_A),
            ("link", "set", VETH_A, "up"),
        ]
        for step in steps:
            done = _ip(*step)
            assert done.returncode == 0, (step, done.stderr)
        for step in [("addr", "add", "10.231.0.2/24", "dev", VETH_B),
                     ("link", "set", VETH_B, "up"), ("link", "set", "lo", "up")]:
            done = _ip(*step, ns=NS)
            assert done.returncode == 0, (step, done.stderr)
        yield
    finally:
        _ip("link", "del", VETH_A)
        _ip("netns", "del", NS)


@pytest.mark.usefixtures("two_hosts")
@pytest.mark.parametrize("coordinator", ["process", "launcher"])
def test_fleet_across_two_namespaces(process_group: ProcessGroup, tmp_path: Path,
                                     coordinator: str) -> None:
    """The same run with the coordinator as its own process on host a, or inside the
    launcher (which then connects to host b's workers itself)."""
    path = FLEET
    if coordinator == "launcher":
        path = tmp_path / FLEET.name
        path.write_text(FLEET.read_text().replace("    host: a                  # the "
                                                  "coordinator\n", "    host: a\n"
                                                  "    coordinator: launcher\n"))
    fleet = load_fleet(path)
    assert fleet.classifier_systems["global"].in_launcher == (coordinator == "launcher")
    agent_ep = fleet.hosts["b"].agent
    assert agent_ep is not None
    agent = process_group.spawn_cmd(["ip", "netns", "exec", NS, sys.executable, "-u", "-m",
                                     "alecsys_net.cli", "host", "--name", "b", "--listen",
                                     agent_ep, "--insecure"])  # a private veth link
    process_group.wait_for_line(agent, r"host agent b ready", timeout=30)
    done = subprocess.run([sys.executable, "-m", "alecsys_net.cli", "launch", str(path),
                           "--quick", "--json", "--out", str(tmp_path / "out")],
                          capture_output=True,
                          text=True, timeout=120, start_new_session=True)
    assert done.returncode == 0, done.stderr[-3000:] + process_group.output(agent)
    doc = json.loads(done.stdout)
    out = process_group.output(agent)
    assert "started worker.global.1" in out and "started worker.global.2" in out
    experiment = quick(fleet.experiment)
    local = run_one(experiment.configs[0], 0, experiment.seed, EngineSpec("inprocess", 3),
                    experiment.curve_bin)
    full = json.loads((tmp_path / "out" / "results.json").read_text())
    assert full["runs"][0]["P"] == local.P
    assert doc["population_sha256"] == local.population_sha256
    wait_until(lambda: not leftover_pids(fleet.run), 10, f"processes of {fleet.run} left")
    assert agent.poll() is None, "the host agent outlives its runs"


@pytest.mark.slow
@pytest.mark.usefixtures("two_hosts")
def test_recovery_on_the_remote_namespace(process_group: ProcessGroup, tmp_path: Path) -> None:
    """The coordinator and two workers on host b (the namespace): worker 1, then the
    coordinator, are SIGKILLed there; the launcher on a fetched the coordinator's checkpoints
    over Zenoh and stages them on b for the replacements; same result as in-process."""
    from test_recovery_launch import alecsys, in_process, same_result, wait_gone

    run = f"nsrec{os.getpid()}"
    agent_ep = "tcp/10.231.0.2:17690"
    path = tmp_path / "fleet.yaml"
    path.write_text(f"""run: {run}
output: {tmp_path}/out
seed: 3
hosts:
  a: {{address: 10.231.0.1}}
  b: {{address: 10.231.0.2, agent: {agent_ep}}}
launcher: {{host: a}}
zenoh: {{base_port: 17600}}
environment: {{kind: world, host: a}}
architecture: monolithic
classifier_systems:
  global: {{population: 120, workers: 4, topology: tree:2, host: b,
            worker_hosts: [a, b, b, a]}}
checkpoint: {{every: 50, dir: {tmp_path}/ckpt}}
schedule:
  - {{name: learn, cycles: 300, learn: [global], rp: global}}
  - {{name: test, cycles: 100, test: true, rp: global}}
""")
    agent = process_group.spawn_cmd(["ip", "netns", "exec", NS, sys.executable, "-u", "-m",
                                     "alecsys_net.cli", "host", "--name", "b", "--listen",
                                     agent_ep, "--insecure"])  # a private veth link
    process_group.wait_for_line(agent, r"host agent b ready", timeout=30)
    done = alecsys("launch", str(path), "--json", "--no-telemetry",
                   "--kill", "worker:global.1@120", "--kill", "coordinator:global@320")
    out = process_group.output(agent)
    assert done.returncode == 0, done.stderr[-3000:] + out
    doc = json.loads(done.stdout)
    same_result(doc, in_process(path))
    rec = doc["recoveries"]
    assert [r["process"] for r in rec] == ["worker.global.1", "coordinator.global"]
    assert [r["rolled_back_to"] for r in rec] == [100, 300]
    print("namespace recoveries:", json.dumps(rec))
    assert "killed worker.global.1" in out and "killed coordinator.global" in out
    assert out.count("started worker.global.2") == 3
    wait_gone(run)
    assert agent.poll() is None, "the host agent outlives its runs"


# `alecsys experiment NAME --hosts`: agent a on this host's loopback, agent b in the namespace;
# the runs spread over both give the results.json of a local ``--jobs 2`` run.
@pytest.mark.slow
@pytest.mark.usefixtures("two_hosts")
def test_experiment_runs_spread_over_two_namespaces(
        process_group: ProcessGroup, tmp_path: Path) -> None:
    local_out = tmp_path / "jobs2"
    done = _cli("experiment", *TABLE, "--jobs", "2", "--json", "--out", str(local_out))
    assert done.returncode == 0, done.stderr[-2000:]
    a_ep, b_ep = loopback_endpoint(), f"tcp/10.231.0.2:{free_port()}"
    a = process_group.spawn("alecsys_net.cli", "host", "--name", "a", "--listen", a_ep,
                            "--stage-dir", str(tmp_path / "agent-a"))
    b = process_group.spawn_cmd(["ip", "netns", "exec", NS, sys.executable, "-u", "-m",
                                 "alecsys_net.cli", "host", "--name", "b", "--listen", b_ep,
                                 "--insecure", "--stage-dir", str(tmp_path / "agent-b")])
    for name, proc in (("a", a), ("b", b)):
        process_group.wait_for_line(proc, rf"host agent {name} ready", timeout=30)
    hosts = tmp_path / "netns.yaml"  # the runs on b connect back over the veth link
    hosts.write_text(f"listen: tcp/10.231.0.1:{free_port()}\nhosts:\n"
                     f"  - {{name: a, agent: '{a_ep}'}}\n  - {{name: b, agent: '{b_ep}'}}\n")
    spread_out = tmp_path / "spread"
    done = _cli("experiment", *TABLE, "--hosts", str(hosts), "--json", "--out", str(spread_out))
    assert done.returncode == 0, done.stderr[-3000:] + process_group.output(b)
    spread: Any = _numbers(spread_out)
    assert spread == _numbers(local_out)
    assert "started r" in process_group.output(b), "host b ran none of the runs"
