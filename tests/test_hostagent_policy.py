"""The host agent is closed by default: what it refuses to start, and that nothing it is asked
for lands outside its work folder (path traversal, symlinks, absolute paths)."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import pytest

from alecsys_net.deploy.hostagent import HostAgent, check_exposure
from alecsys_net.deploy.messages import HostErrorReply, SpawnReply, SpawnRequest
from alecsys_net.deploy.spawn_policy import SpawnRefused, check_spawn
from alecsys_net.errors import ConfigError
from alecsys_net.net.codec import decode, encode
from alecsys_net.net.transport import Sample
from alecsys_net.testing import loopback_endpoint

RUN = "r-r0"


def ask(agent: HostAgent, run: str, role: str, argv: list[str]) -> Any:
    return decode(agent.spawn(Sample("k", encode(SpawnRequest(run, role, argv, [])))),
                  (HostErrorReply, SpawnReply))


def env_argv(*extra: str) -> list[str]:
    return ["env-service", "--run", RUN, "--listen", loopback_endpoint(), *extra]


def all_files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


HOSTILE: list[tuple[str, str, list[str]]] = [
    (RUN, "../../escaped", env_argv()),
    (RUN, "/tmp/escaped", env_argv()),
    (RUN, "..", env_argv()),
    ("../run", "environment", ["env-service", "--run", "../run", "--listen", "tcp/1.2.3.4:1"]),
    (RUN, "environment", env_argv("--robot-port", "bench", "--frames-log", "../../x.jsonl")),
    (RUN, "environment", env_argv("--robot-port", "bench", "--frames-log", "OUTSIDE/x.jsonl")),
    (RUN, "environment", env_argv("--robot-port", "bench", "--frames-log", "link/x.jsonl")),
    (RUN, "environment", env_argv("--robot-port", "bench", "--frames-log=OUTSIDE/x.jsonl")),
    (RUN, "environment", env_argv("--robot-port", "bench", "--frames", "OUTSIDE/x.jsonl")),
    (RUN, "environment", env_argv("--robot-port", "/etc/passwd")),
    (RUN, "environment", env_argv("--robot-port", "/dev/shm/x")),
    (RUN, "worker.g.0", ["worker", "--run", RUN, "--slice", "/etc/passwd"]),
    (RUN, "worker.g.0", ["worker", "--run", RUN, "--slice", "link/slice-0.msgpack"]),
    (RUN, "coordinator.g", ["coordinator", "--run", RUN, "--restore", "/"]),
    (RUN, "worker.g.0", ["worker", "--run", RUN, "--params-json", "--slice", "/etc/passwd"]),
    (RUN, "worker.g.0", ["worker", "--run", "other", "--index", "0"]),
    (RUN, "worker.g.0", ["worker", "--run", RUN, "--receive", "--slice"]),
    (RUN, "x", ["launch", "fleet.yaml"]),
    (RUN, "x", ["mux", "--save", "OUTSIDE/pop.msgpack"]),
    (RUN, "x", []),
]


@pytest.mark.parametrize(("run", "role", "argv"), HOSTILE)
def test_hostile_spawn_requests_are_refused_and_logged(tmp_path: Path, run: str, role: str,
                                                       argv: list[str], capfd: Any) -> None:
    work, outside = tmp_path / "work", tmp_path / "outside"
    work.mkdir()
    outside.mkdir()
    (work / RUN / "logs").mkdir(parents=True)
    (work / RUN / "logs" / "link").symlink_to(outside)  # a symlink out of the work folder
    argv = [a.replace("OUTSIDE", str(outside)) for a in argv]
    before = all_files(tmp_path)
    agent = HostAgent("b", None, None, work)
    reply = ask(agent, run, role, argv)
    assert isinstance(reply, HostErrorReply), reply
    assert agent.runs == {}
    assert all_files(tmp_path) == before, "a refused request created a file"
    assert not any(outside.iterdir())
    assert "refused a spawn request" in capfd.readouterr().err


def test_accepted_spawn_keeps_everything_in_the_work_folder(tmp_path: Path) -> None:
    """A valid request runs; its log (mode 0600) and its relative output stay inside."""
    work = tmp_path / "work"
    agent = HostAgent("b", None, None, work)
    try:
        reply = ask(agent, RUN, "environment", env_argv("--frames-log", "frames.jsonl"))
        assert isinstance(reply, SpawnReply)
        proc = agent.runs[RUN].spawner.procs["environment"]
        argv = list(proc.args)  # type: ignore[arg-type]
        assert str((work / RUN / "logs" / "frames.jsonl").resolve()) in argv
        log = agent.runs[RUN].spawner.logs["environment"]
        assert log.is_relative_to(work)
        assert stat.S_IMODE(log.stat().st_mode) == 0o600
        proc.wait(timeout=60)  # --frames-log without --robot-port: a one-line error
        assert proc.returncode == 2
        assert "Traceback" not in log.read_text()
    finally:
        agent.stop_everything()
    assert {p for p in tmp_path.rglob("*")} <= {work} | set(work.rglob("*"))


def test_policy_makes_relative_paths_absolute_inside_the_work_folder(tmp_path: Path) -> None:
    argv = check_spawn(["worker", "--run", RUN, "--slice", str(tmp_path / RUN / "a.msgpack"),
                        "--connect", "tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447",
                        "--low-latency"], RUN, tmp_path)
    assert argv[4] == str((tmp_path / RUN / "a.msgpack").resolve())
    assert argv[-1] == "--low-latency" and argv[6:8] == ["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"]
    with pytest.raises(SpawnRefused, match="outside"):
        check_spawn(["worker", "--slice", "/etc/passwd"], RUN, tmp_path)


def test_agent_listening_on_the_network_needs_credentials(capsys: Any) -> None:
    check_exposure(("tcp/127.0.0.1:7500", "tcp/[::1]:7501", "tcp/localhost:7502"), {}, False)
    check_exposure(("tcp/0.0.0.0:7500",), {"user": "u", "password": "p"}, False)
    with pytest.raises(ConfigError, match=r"without credentials.*--insecure"):
        check_exposure(("tcp/127.0.0.1:7500", "tcp/0.0.0.0:7500"), {}, False)
    assert capsys.readouterr().err == ""
    check_exposure(("tcp/0.0.0.0:7500",), {}, True)
    assert "WARNING: --insecure" in capsys.readouterr().err


def test_alecsys_host_refuses_an_open_agent_in_one_line(capsys: Any,
                                                        monkeypatch: Any) -> None:
    from alecsys_net.cli.main import main

    monkeypatch.delenv("ALECSYS_ZENOH_SECURITY", raising=False)
    assert main(["host", "--name", "b", "--listen", "tcp/0.0.0.0:7500"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--insecure" in err and "Traceback" not in err
    assert os.environ.get("ALECSYS_ZENOH_SECURITY") is None


def test_the_commands_of_a_fleet_whose_coordinator_holds_a_slice_pass(tmp_path: Path) -> None:
    """A remote host may be asked for a coordinator with --hold-slice and workers with
    --first-partition (what `alecsys launch` builds for ``coordinator_slice: true``)."""
    from alecsys_net.deploy.launcher import _argv
    from alecsys_net.deploy.schema import parse_fleet

    example = Path(__file__).resolve().parents[1] / "deploy" / "examples" / \
        "paper-monolithic.yaml"
    text = example.read_text().replace("    coordinator: launcher\n", "")  # its own process
    fleet = parse_fleet(text, str(example))
    cs = fleet.classifier_systems["global"]
    assert cs.coordinator_slice
    commands = _argv(fleet, RUN, {"global": (cs.params, 1)}, 1, tmp_path)
    assert "--hold-slice" in commands["coordinator.global"]
    assert sorted(r for r in commands if r.startswith("worker.")) == ["worker.global.1",
                                                                      "worker.global.2"]
    for role, argv in commands.items():
        assert check_spawn(argv, RUN, tmp_path)[0] == argv[0], role
    assert commands["worker.global.2"][commands["worker.global.2"].index("--index") + 1] == "1"
