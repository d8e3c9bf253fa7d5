"""Recovery of launched fleets (`alecsys launch` with a checkpoint section): a SIGKILLed
worker, environment service or coordinator is replaced, its unit rolls back to its checkpoint
and replays the launcher's journal, and the run ends with the undisturbed population_sha256
and P; a SIGKILLed launcher is finished by `alecsys resume DIR` with the same result.

The reference is the in-process run of the same configuration, which the launched fleet
equals (tests/test_deploy_launch.py; checked again here for the checkpointed launch in the
slow test).  Real processes, explicit tcp/127.0.0.1 endpoints on free ports, no multicast.
"""

from __future__ import annotations

import json
import os
import secrets
import select
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from alecsys_net.deploy.schema import load_fleet
from alecsys_net.deploy.spawner import leftover_pids
from alecsys_net.experiments.runner import RunResult, run_one
from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.testing import file_tree, flip_byte, free_port

pytestmark = pytest.mark.zenoh


def fleet_yaml(folder: Path, cycles: int = 300, test: int = 100, every: int = 50,
               population: int = 120, extra_zenoh: str = "",
               coordinator_slice: bool = False, coordinator: str = "process"
               ) -> tuple[Path, str]:
    """A 4-worker monolithic fleet on free loopback ports (with ``coordinator_slice`` the
    coordinator holds partition 0 and three worker processes the rest; ``coordinator``:
    its own process or inside the launcher); (file, run name)."""
    run = f"rec{secrets.token_hex(3)}"
    roles = ["launcher", "environment",
             *(["coordinator.global"] if coordinator == "process" else []),
             *(f"worker.global.{i}" for i in range(int(coordinator_slice), 4))]
    eps = "\n".join(f"    {r}: tcp/127.0.0.1:{free_port()}" for r in roles)
    text = f"""run: {run}
output: {folder}/out
seed: 3
zenoh:
{extra_zenoh}  endpoints:
{eps}
environment: {{kind: world}}
architecture: monolithic
classifier_systems:
  global: {{population: {population}, workers: 4, topology: tree:2,
           coordinator_slice: {str(coordinator_slice).lower()}, coordinator: {coordinator}}}
checkpoint: {{every: {every}, dir: {folder}/ckpt}}
schedule:
  - {{name: learn, cycles: {cycles}, learn: [global], rp: global}}
  - {{name: test, cycles: {test}, test: true, rp: global}}
"""
    path = folder / "fleet.yaml"
    path.write_text(text)
    return path, run


def alecsys(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "alecsys_net.cli", *args],
                          capture_output=True, text=True, timeout=timeout,
                          start_new_session=True)


def in_process(path: Path) -> RunResult:
    e = load_fleet(path).experiment
    return run_one(e.configs[0], 0, e.seed, EngineSpec("inprocess", 4), e.curve_bin)


def wait_gone(run: str, timeout: float = 15.0) -> None:
    """No process of the run is left (waits on pidfds, not sleeps)."""
    for pid in leftover_pids(run):
        try:
            fd = os.pidfd_open(pid)
        except OSError:
            continue
        try:
            select.select([fd], [], [], timeout)
        finally:
            os.close(fd)
    left = leftover_pids(run)
    assert left == [], [_describe(p) for p in left]


def _describe(pid: int) -> str:
    """A leftover process: its command and where its threads wait (for the report)."""
    proc = Path(f"/proc/{pid}")
    try:
        argv = proc.joinpath("cmdline").read_bytes().split(b"\0")[3:6]
        threads = sorted({(t / "wchan").read_text() for t in (proc / "task").iterdir()})
        state = next(x for x in proc.joinpath("status").read_text().splitlines()
                     if x.startswith("State"))
    except (OSError, StopIteration):
        return f"{pid}: gone"
    return f"{pid}: {b' '.join(argv).decode(errors='replace')} {state} waits in {threads}"


def same_result(doc: dict[str, Any], ref: RunResult) -> None:
    assert doc["population_sha256"] == ref.population_sha256
    by = {r["behaviour"]: r["mean"] for r in doc["results"]}
    assert by == {k: v for k, v in ref.P.items() if v is not None}  # summary skips empty ones


def test_worker_environment_and_coordinator_killed_in_one_launch(tmp_path: Path) -> None:
    path, run = fleet_yaml(tmp_path)
    done = alecsys("launch", str(path), "--json", "--no-telemetry",
                   "--kill", "worker:global.1@120", "--kill", "environment@220",
                   "--kill", "coordinator:global@320")
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    same_result(doc, in_process(path))
    rec = doc["recoveries"]
    assert [r["process"] for r in rec] == ["worker.global.1", "environment",
                                           "coordinator.global"]
    assert [r["rolled_back_to"] for r in rec] == [100, 200, 300]
    for r in rec:
        assert r["detect_basis"] == "injected SIGKILL"
        assert 0 <= r["detect_s"] < 2.0 and 0 < r["recover_s"] < 30.0
        assert r["replayed"] > 0
    print("recoveries:", json.dumps(rec))
    wait_gone(run)


def test_a_coordinator_holding_a_slice_checkpoints_and_restores_it(tmp_path: Path) -> None:
    """Its checkpoints carry its own partition as slice-0: after its SIGKILL the replacement
    loads it, a replaced worker loads its own partition's slice, and the run is the
    in-process one."""
    path, run = fleet_yaml(tmp_path, cycles=250, coordinator_slice=True)
    done = alecsys("launch", str(path), "--json", "--no-telemetry",
                   "--kill", "worker:global.2@120", "--kill", "coordinator:global@220")
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    same_result(doc, in_process(path))
    assert [r["process"] for r in doc["recoveries"]] == ["worker.global.2",
                                                         "coordinator.global"]
    assert [r["rolled_back_to"] for r in doc["recoveries"]] == [100, 200]
    assert doc["launch"][0]["processes"] == 5  # environment, coordinator, three workers
    wait_gone(run)


@pytest.mark.parametrize("coordinator_slice", [False, True])
def test_a_coordinator_in_the_launcher_recovers_its_lost_workers(
        tmp_path: Path, coordinator_slice: bool) -> None:
    """``coordinator: launcher``: a lost worker stops the coordinator in the launcher; the
    workers restart from the checkpoint, the coordinator is rebuilt from it, the journal is
    replayed, and the run is the in-process one."""
    path, run = fleet_yaml(tmp_path, cycles=250, coordinator_slice=coordinator_slice,
                           coordinator="launcher")
    done = alecsys("launch", str(path), "--json", "--no-telemetry",
                   "--kill", "worker:global.1@120", "--kill", "worker:global.3@220")
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    same_result(doc, in_process(path))
    rec = doc["recoveries"]
    assert [r["process"] for r in rec] == ["worker.global.1", "worker.global.3"]
    assert [r["rolled_back_to"] for r in rec] == [100, 200]
    assert all(r["replayed"] > 0 for r in rec)
    assert doc["launch"][0]["processes"] == 5 - coordinator_slice  # environment + workers
    wait_gone(run)


@pytest.mark.parametrize("coordinator", ["process", "launcher"])
def test_launcher_killed_then_resumed(tmp_path: Path, coordinator: str) -> None:
    path, run = fleet_yaml(tmp_path, coordinator=coordinator)
    killed = alecsys("launch", str(path), "--json", "--no-telemetry", "--kill", "launcher@230")
    assert killed.returncode == -9, killed.stderr[-3000:]
    wait_gone(run)  # PR_SET_PDEATHSIG: the whole fleet died with its launcher
    manifest = tmp_path / "ckpt" / "r0" / "manifest.msgpack"
    assert manifest.exists()
    done = alecsys("resume", str(tmp_path / "ckpt"), "--json")
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    same_result(doc, in_process(path))
    assert doc["launch"][0]["resumed"] is True
    assert (tmp_path / "out" / "results.json").exists()
    wait_gone(run)


def test_copied_checkpoint_folder_resumes_there_and_refuses_flipped_bytes(
        tmp_path: Path) -> None:
    """The launcher dies; its checkpoint folder is copied elsewhere.  A flipped byte in any
    kind of file of the copy (run.json, manifest, journals, a coordinator's checkpoint and a
    slice) makes `alecsys resume` fail by name before anything starts; the intact copy resumes
    to the undisturbed result, writing its outputs beside the copy (paths are relative to the
    folder) and leaving the original untouched."""
    (tmp_path / "a").mkdir()
    path, run = fleet_yaml(tmp_path / "a")
    killed = alecsys("launch", str(path), "--json", "--no-telemetry", "--kill", "launcher@230")
    assert killed.returncode == -9, killed.stderr[-3000:]
    wait_gone(run)
    before = file_tree(tmp_path / "a")
    copy = tmp_path / "b" / "ckpt"
    shutil.copytree(tmp_path / "a" / "ckpt", copy)
    ckpt = next((copy / "r0" / "cs-global").iterdir()).relative_to(copy)
    kinds = ["run.json", "r0/manifest.msgpack", "r0/journal-cs.global.msgpack",
             "r0/journal-world.0.msgpack", f"{ckpt}/coordinator.msgpack", f"{ckpt}/slice-2.msgpack"]
    for i, rel in enumerate(kinds):
        bad = tmp_path / f"bad{i}"
        shutil.copytree(copy, bad)
        flip_byte(bad / rel, (bad / rel).stat().st_size // 3, 0x04)
        done = alecsys("resume", str(bad), "--json")
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1, (rel, done.stderr[-2000:])
        assert str(bad / rel) in lines[0] and done.stdout == "", (rel, lines)
        assert not (tmp_path / "out").exists()  # nothing was started or written
    done = alecsys("resume", str(copy), "--json")
    assert done.returncode == 0, done.stderr[-3000:]
    same_result(json.loads(done.stdout), in_process(path))
    assert (tmp_path / "b" / "out" / "results.json").exists()
    assert file_tree(tmp_path / "a") == before
    wait_gone(run)


def test_kill_needs_the_checkpoint_section(tmp_path: Path) -> None:
    path, _ = fleet_yaml(tmp_path)
    path.write_text("\n".join(line for line in path.read_text().splitlines()
                              if not line.startswith("checkpoint:")))
    done = alecsys("launch", str(path), "--kill", "environment@10")
    assert done.returncode == 2
    assert "need a checkpoint section" in done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("kill", ["worker:global.0@1234", "environment@2100",
                                  "coordinator:global@1777", "launcher@1500"])
def test_larger_run_each_kill_equals_undisturbed_launch(kill: str, tmp_path: Path) -> None:
    """2000 + 500 cycles, 400 rules, C = 250: against an undisturbed checkpointed launch."""
    path, run = fleet_yaml(tmp_path, cycles=2000, test=500, every=250, population=400)
    clean = alecsys("launch", str(path), "--json", "--no-telemetry", timeout=600)
    assert clean.returncode == 0, clean.stderr[-3000:]
    ref = json.loads(clean.stdout)
    same_result(ref, in_process(path))
    done = alecsys("launch", str(path), "--json", "--no-telemetry", "--kill", kill, timeout=600)
    if kill.startswith("launcher"):
        assert done.returncode == -9
        wait_gone(run)
        done = alecsys("resume", str(tmp_path / "ckpt"), "--json", timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    assert doc["population_sha256"] == ref["population_sha256"]
    assert doc["results"] == ref["results"]
    print(kill, "recoveries:", json.dumps(doc["recoveries"]))
    wait_gone(run)


@pytest.mark.slow
def test_switch_parallel_training_kills_equal_in_process(tmp_path: Path) -> None:
    """Three coordinators, two worlds trained at once (threads): a replacement started from a
    phase thread must outlive it (PR_SET_PDEATHSIG is per thread)."""
    run = f"recsw{secrets.token_hex(3)}"
    roles = ["launcher", "environment"] + [r for cs, n in (("play", 2), ("hide", 2),
                                                             ("switch", 1))
                                           for r in [f"coordinator.{cs}",
                                                     *(f"worker.{cs}.{i}" for i in range(n))]]
    eps = "\n".join(f"    {r}: tcp/127.0.0.1:{free_port()}" for r in roles)
    path = tmp_path / "switch.yaml"
    path.write_text(f"""run: {run}
output: {tmp_path}/out
seed: 1
zenoh:
  endpoints:
{eps}
environment: {{kind: world}}
architecture: switch
parallel_training: true
classifier_systems:
  play:   {{population: 100, workers: 2}}
  hide:   {{population: 100, workers: 2}}
  switch: {{population: 40, workers: 1}}
checkpoint: {{every: 50, dir: {tmp_path}/ckpt}}
schedule:
  - {{name: train-play, cycles: 200, learn: [play], driver: play, rp: play, predator: never}}
  - {{name: train-hide, cycles: 200, learn: [hide], driver: hide, rp: hide,
     predator: always}}
  - {{name: train-switch, cycles: 200, learn: [switch], rp: global}}
  - {{name: test, cycles: 200, test: true, rp: global}}
""")
    done = alecsys("launch", str(path), "--json", "--no-telemetry",
                   "--kill", "coordinator:hide@150", "--kill", "environment@500",
                   "--kill", "worker:switch.0@700", timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    doc = json.loads(done.stdout)
    e = load_fleet(path).experiment
    ref = run_one(e.configs[0], 0, e.seed, EngineSpec("inprocess", 2), e.curve_bin,
                  parallel_training=True)
    same_result(doc, ref)
    assert [r["process"] for r in doc["recoveries"]] == ["coordinator.hide", "environment",
                                                         "worker.switch.0"]
    print("recoveries:", json.dumps(doc["recoveries"]))
    wait_gone(run)
