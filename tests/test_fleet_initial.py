"""`initial: {cs: FILE}` in a fleet file (issue 18): the launched fleet's classifier system
starts from a saved population and runs exactly as the in-process run started from it."""

from __future__ import annotations

import dataclasses
import re
import socket
from pathlib import Path

import pytest

from alecsys_net.deploy.launcher import LaunchError, launch, quick
from alecsys_net.deploy.schema import load_fleet, parse_fleet
from alecsys_net.errors import ConfigError
from alecsys_net.experiments.runner import run_one
from alecsys_net.experiments.saved import SaveTo
from alecsys_net.fleet.engine_spec import EngineSpec

EXAMPLE = Path(__file__).resolve().parents[1] / "deploy" / "examples" / "paper-monolithic.yaml"
LEARN = "  - {name: learn, cycles: 60, learn: [global], rp: global}\n"
TEST = "  - {name: test, cycles: 40, test: true, rp: global}\n"


def _free_base_port(span: int = 8) -> int:
    """A port with ``span`` free ports from it (the fleet's processes take consecutive ones)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + span < 65535 and all(_free(base + i) for i in range(span)):
            return base
    raise RuntimeError("no free port range")


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _fleet_text(tmp_path: Path, initial: str, schedule: str = LEARN + TEST,
                coordinator_slice: bool = False, coordinator: str = "launcher") -> str:
    text = EXAMPLE.read_text()
    assert "    coordinator_slice: true\n" in text
    assert "    coordinator: launcher\n" in text
    if not coordinator_slice:
        text = text.replace("    coordinator_slice: true\n", "")
    text = text.replace("    coordinator: launcher\n", f"    coordinator: {coordinator}\n")
    text = re.sub(r"base_port: \d+", f"base_port: {_free_base_port()}", text)
    text = re.sub(r"output: .*", f"output: {tmp_path / 'out'}", text)
    return text.split("schedule:")[0] + "schedule:\n" + schedule + initial


def _saved(tmp_path: Path) -> Path:
    """A population trained in-process (the example's quick schedule), saved."""
    experiment = quick(load_fleet(EXAMPLE).experiment)
    config = experiment.configs[0]
    run_one(config, 0, experiment.seed, curve_bin=experiment.curve_bin,
            save=SaveTo(tmp_path / "saved"))
    return tmp_path / "saved" / config.name / "run-0" / "global.msgpack"


@pytest.mark.parametrize(("schedule", "coordinator_slice", "coordinator"),
                         [(LEARN + TEST, True, "launcher"), (TEST, True, "launcher"),
                          (LEARN + TEST, False, "launcher"), (LEARN + TEST, True, "process"),
                          (TEST, False, "process")],
                         ids=["learn-test", "test-only", "learn-test-no-coordinator-slice",
                              "learn-test-coordinator-process",
                              "test-only-no-slice-coordinator-process"])
def test_launched_fleet_continues_a_saved_population(tmp_path: Path, schedule: str,
                                                     coordinator_slice: bool,
                                                     coordinator: str) -> None:
    saved = _saved(tmp_path)
    path = tmp_path / "fleet.yaml"
    path.write_text(_fleet_text(tmp_path, f"initial: {{global: {saved}}}\n", schedule,
                                coordinator_slice, coordinator))
    fleet = load_fleet(path)
    assert fleet.config.initial == {"global": str(saved)}
    done = launch(fleet, out=tmp_path / "out", telemetry=False, log=lambda _: None)
    experiment = fleet.experiment
    local = run_one(fleet.config, 0, experiment.seed, EngineSpec("inprocess", 3),
                    experiment.curve_bin)
    fresh = run_one(dataclasses.replace(fleet.config, initial={}), 0, experiment.seed,
                    EngineSpec("inprocess", 3), experiment.curve_bin)
    (result,) = done.results
    assert result.P == local.P and result.curve == local.curve
    assert result.population_sha256 == local.population_sha256
    assert local.population_sha256 != fresh.population_sha256  # the file was used


def test_initial_names_a_classifier_system_of_the_fleet(tmp_path: Path) -> None:
    saved = tmp_path / "x.msgpack"
    saved.write_bytes(b"")
    with pytest.raises(ConfigError, match=r"initial: 'monolithic' has no classifier system "
                                          r"'play'"):
        parse_fleet(_fleet_text(tmp_path, f"initial: {{play: {saved}}}\n"), str(tmp_path / "f"))
    with pytest.raises(ConfigError, match=r"initial\.global: no such file"):
        parse_fleet(_fleet_text(tmp_path, "initial: {global: missing.msgpack}\n"),
                    str(tmp_path / "f"))


def test_initial_needs_its_processes_on_the_launchers_host(tmp_path: Path) -> None:
    saved = _saved(tmp_path)
    fleet = load_fleet(EXAMPLE.parent / "multi-host" / "two-hosts.yaml")
    config = dataclasses.replace(fleet.config, initial={"global": str(saved)})
    fleet = dataclasses.replace(
        fleet, experiment=dataclasses.replace(fleet.experiment, configs=(config,)),
        processes={**fleet.processes, "coordinator.global": dataclasses.replace(
            fleet.processes["coordinator.global"], host="b")})
    with pytest.raises(LaunchError, match=r"initial global: its coordinator and workers must "
                                          r"run on the launcher's host"):
        launch(fleet, quick_run=True, out=tmp_path / "out", telemetry=False,
               log=lambda _: None)
