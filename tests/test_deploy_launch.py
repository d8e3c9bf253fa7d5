"""`alecsys launch`: the examples run as separate processes and give the in-process results
(P values and population_sha256 per CS); a failed start and SIGINT leave no process behind."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from alecsys_net.deploy.launcher import LaunchError, launch, quick
from alecsys_net.deploy.schema import load_fleet
from alecsys_net.deploy.spawner import leftover_pids
from alecsys_net.experiments.runner import run_one
from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.testing import ProcessGroup, wait_until

EXAMPLES = Path(__file__).resolve().parents[1] / "deploy" / "examples"


def _launch_cli(path: Path, out: Path, *extra: str, timeout: float = 120.0
                ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "alecsys_net.cli", "launch", str(path),
                           "--out", str(out), *extra], capture_output=True, text=True,
                          timeout=timeout, start_new_session=True)


def _no_orphans(run: str, within: float = 10.0) -> None:
    wait_until(lambda: not leftover_pids(run), within, f"processes of {run} left running")


@pytest.mark.parametrize("name", ["paper-monolithic", "torus-2x2", "tree-7", "switch-modular"])
def test_example_quick_equals_in_process(name: str, tmp_path: Path) -> None:
    path = EXAMPLES / f"{name}.yaml"
    fleet = load_fleet(path)
    done = _launch_cli(path, tmp_path, "--quick", "--json")
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    for file in ("results.json", "runs.csv", "report.md", "curves.csv"):
        assert (tmp_path / file).exists()
    full = json.loads((tmp_path / "results.json").read_text())
    experiment = quick(fleet.experiment)
    partitions = max(c.workers for c in fleet.classifier_systems.values())
    local = run_one(experiment.configs[0], 0, experiment.seed,
                    EngineSpec("inprocess", partitions), experiment.curve_bin)
    assert full["runs"][0]["P"] == local.P
    assert full["runs"][0]["curve"] == local.curve
    assert doc["population_sha256"] == local.population_sha256
    assert set(doc["population_sha256"]) == set(fleet.classifier_systems)
    assert doc["launch"][0]["first_cycle_seconds"] > 0
    timing = doc["launch"][0]  # the cycles' window: every process of the fleet is local here
    assert timing["cycles"] >= sum(p.cycles for p in experiment.configs[0].phases) - 1
    assert timing["cycles_per_second"] > 0 and timing["cpu_ms_per_cycle"] > 0
    assert timing["cpu_processes"] == timing["processes"] + 1
    for phase in experiment.configs[0].phases:  # progress: one line per phase off a terminal
        assert f"replication 0 {phase.name}" in done.stderr
    assert "{'" not in done.stderr
    _no_orphans(fleet.run)


def _placed(name: str, place: str, tmp_path: Path) -> Path:
    """Example ``name`` with every coordinator at ``place`` (process or launcher)."""
    text = re.sub(r"^ +coordinator: *\S+\n", "", (EXAMPLES / f"{name}.yaml").read_text(),
                  flags=re.M)
    text = re.sub(r"^( +)workers: *\d+.*$", rf"\g<0>\n\1coordinator: {place}", text,
                  flags=re.M)  # a block mapping, or a flow one:
    text = re.sub(r"^( +\w+: *\{)(population)", rf"\1coordinator: {place}, \2", text, flags=re.M)
    text = re.sub(r"^output: .*$", f"output: {tmp_path / 'out'}", text, flags=re.M)
    path = tmp_path / f"{name}-{place}.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("name", "place"), [("paper-monolithic", "process"),
                                             ("switch-modular", "launcher")])
def test_where_the_coordinator_runs_does_not_change_the_run(name: str, place: str,
                                                             tmp_path: Path) -> None:
    """The same P, curve and population_sha256 with every coordinator in the launcher or in
    its own process; in the launcher, no coordinator process is started."""
    fleet = load_fleet(_placed(name, place, tmp_path))
    assert all(cs.in_launcher == (place == "launcher")
               for cs in fleet.classifier_systems.values())
    assert any(r.startswith("coordinator.") for r in fleet.processes) == (place == "process")
    done = launch(fleet, quick_run=True, telemetry=False, log=lambda _text: None)
    experiment = quick(fleet.experiment)
    partitions = max(c.workers for c in fleet.classifier_systems.values())
    local = run_one(experiment.configs[0], 0, experiment.seed,
                    EngineSpec("inprocess", partitions), experiment.curve_bin)
    (result,) = done.results
    assert (result.P, result.curve) == (local.P, local.curve)
    assert result.population_sha256 == local.population_sha256
    assert done.timings[0].processes == len(fleet.processes) - 1
    _no_orphans(fleet.run)


def test_port_taken_fails_clearly_without_orphans(tmp_path: Path) -> None:
    path = EXAMPLES / "paper-monolithic.yaml"
    fleet = load_fleet(path)
    port = int(fleet.endpoint("worker.global.1").rsplit(":", 1)[1])
    with socket.socket() as blocker:
        blocker.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        blocker.bind(("127.0.0.1", port))
        blocker.listen()
        done = _launch_cli(path, tmp_path, "--quick")
    assert done.returncode != 0
    assert f"worker.global.1: port {port} on 127.0.0.1 is already in use" in done.stderr
    _no_orphans(fleet.run)


def test_process_dying_at_start_fails_the_launch(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """A port taken after the check (a race): the worker exits, the launch names it."""
    fleet = load_fleet(EXAMPLES / "paper-monolithic.yaml")
    port = int(fleet.endpoint("worker.global.2").rsplit(":", 1)[1])
    monkeypatch.setattr("alecsys_net.deploy.launcher.check_ports", lambda fleet: None)
    with socket.socket() as blocker:
        blocker.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        blocker.bind(("127.0.0.1", port))
        blocker.listen()
        with pytest.raises(LaunchError, match=r"worker\.global\.2 exited with code"):
            launch(fleet, quick_run=True, log=lambda text: None, startup_timeout=30.0,
                   out=tmp_path)
    _no_orphans(fleet.run)


def test_sigint_stops_everything(process_group: ProcessGroup, tmp_path: Path) -> None:
    path = EXAMPLES / "paper-monolithic.yaml"
    fleet = load_fleet(path)
    proc = process_group.spawn("alecsys_net.cli", "launch", str(path), "--out", str(tmp_path))
    process_group.wait_for_line(proc, r"started \d+ processes", timeout=30)
    started = len(fleet.processes) - 1  # all but the launcher
    wait_until(lambda: len(leftover_pids(fleet.run)) == started, 30,
               f"the fleet's {started} processes")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130, process_group.output(proc)
    assert "interrupted" in process_group.output(proc)
    _no_orphans(fleet.run, within=2.0)


def test_killed_launcher_leaves_no_orphans(process_group: ProcessGroup, tmp_path: Path) -> None:
    """SIGKILL gives the launcher no chance to clean up: its liveliness token vanishes, the
    environment and the coordinators exit, and the coordinators' workers with them (with the
    coordinator in the launcher, as here, the coordinator's token vanishes with it)."""
    path = EXAMPLES / "paper-monolithic.yaml"
    fleet = load_fleet(path)
    proc = process_group.spawn("alecsys_net.cli", "launch", str(path), "--out", str(tmp_path))
    process_group.wait_for_line(proc, r"started \d+ processes", timeout=30)
    started = len(fleet.processes) - 1  # all but the launcher
    wait_until(lambda: len(leftover_pids(fleet.run)) == started, 30,
               f"the fleet's {started} processes")
    proc.kill()
    proc.wait(timeout=5)
    _no_orphans(fleet.run, within=15.0)


def test_a_lost_worker_of_a_coordinator_in_the_launcher_fails_the_run(
        process_group: ProcessGroup, tmp_path: Path) -> None:
    """Without a checkpoint section a lost worker ends the run: the launcher (which holds
    the coordinator) names it, exits non-zero and leaves nothing running."""
    import os

    from alecsys_net.deploy.spawner import pids_where

    path = EXAMPLES / "paper-monolithic.yaml"
    fleet = load_fleet(path)
    assert fleet.classifier_systems["global"].in_launcher
    proc = process_group.spawn("alecsys_net.cli", "launch", str(path), "--out", str(tmp_path))
    process_group.wait_for_line(proc, r"started \d+ processes", timeout=30)
    worker = pids_where(lambda argv: b"worker" in argv and any(
        a.startswith(f"{fleet.run}-r".encode()) for a in argv))
    assert len(worker) == 2, worker
    os.kill(worker[0], signal.SIGKILL)
    assert proc.wait(timeout=60) != 0
    out = process_group.output(proc)  # lost while starting or while running
    assert re.search(r"worker\.global\.[12] exited with code -9", out), out[-2000:]
    assert "Traceback" not in out, out[-3000:]
    _no_orphans(fleet.run, within=15.0)


def test_launch_saves_populations_as_the_in_process_run(tmp_path: Path) -> None:
    from alecsys_net.experiments.saved import SaveTo
    from alecsys_net.store.persist import load_checkpoint

    path = EXAMPLES / "paper-monolithic.yaml"
    fleet = load_fleet(path)
    done = _launch_cli(path, tmp_path / "out", "--quick", "--json", "--save-populations",
                       str(tmp_path / "launched"))
    assert done.returncode == 0, done.stderr[-3000:]
    experiment = quick(fleet.experiment)
    config = experiment.configs[0]
    run_one(config, 0, experiment.seed, curve_bin=experiment.curve_bin,
            save=SaveTo(tmp_path / "local"))
    files = [tmp_path / kind / config.name / "run-0" / "global.msgpack"
             for kind in ("launched", "local")]
    launched, local = (load_checkpoint(f) for f in files)
    assert launched.state == local.state
    assert launched.population().sha256() == local.population().sha256() == \
        json.loads(done.stdout)["population_sha256"]["global"]
    metas = [json.loads(f.with_suffix(".json").read_text()) for f in files]
    assert metas[0]["effector"] == metas[1]["effector"]
    assert metas[0]["phases_done"] == metas[1]["phases_done"] == len(config.phases)
    assert "--save-populations" in metas[0]["command"]
    _no_orphans(fleet.run)


def test_launch_refuses_to_save_from_another_host(tmp_path: Path) -> None:
    from alecsys_net.experiments.saved import SaveTo

    fleet = load_fleet(EXAMPLES / "multi-host" / "two-hosts.yaml")
    fleet = dataclasses.replace(fleet, processes={
        **fleet.processes, "coordinator.global": dataclasses.replace(
            fleet.processes["coordinator.global"], host="b")})
    with pytest.raises(LaunchError, match=r"coordinator\.global run on other hosts"):
        launch(fleet, quick_run=True, out=tmp_path, save=SaveTo(tmp_path / "pops"))
    assert not (tmp_path / "pops").exists()
