"""No traceback from any command: bad values fail while parsing, unwritable outputs and bad
--kill fail before the run starts (the run itself is replaced by a tripwire here), each with
one line naming the problem."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import pytest

from alecsys_net.cli.main import main
from alecsys_net.edge.files import check_output
from alecsys_net.errors import OutputPathError

FLEET = Path(__file__).resolve().parents[1] / "deploy" / "examples" / "paper-monolithic.yaml"


def one_line_error(capsys: Any, *needles: str) -> str:
    err: str = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exit_:  # argparse
        return int(exit_.code or 0)


@pytest.fixture
def no_run(monkeypatch: Any) -> None:
    """Any learning cycle or launched process fails the test: the checks must come first."""
    def tripwire(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the run started before its outputs were checked")

    import alecsys_net.deploy.launcher as launcher
    import alecsys_net.experiments.runner as runner
    import alecsys_net.ics.multiplexer as multiplexer
    import alecsys_net.world.demo as demo

    monkeypatch.setattr(multiplexer, "run_mux", tripwire)
    monkeypatch.setattr(runner, "run_experiment", tripwire)
    monkeypatch.setattr(launcher, "launch_run", tripwire)
    monkeypatch.setattr(demo, "run_controller", tripwire)


@pytest.mark.usefixtures("no_run")
@pytest.mark.parametrize(("argv", "needle"), [
    (["mux", "--plot", "{dir}"], "--plot {dir}: is a folder"),
    (["mux", "--save", "{dir}"], "--save {dir}: is a folder"),
    (["mux", "--dump", "{file}/x.txt"], "is a file, not a folder"),
    (["world-demo", "--gif", "{dir}"], "--gif {dir}: is a folder"),
    (["experiment", "demo", "--out", "{file}"], "--out {file}: {file} is a file"),
    (["launch", str(FLEET), "--quick", "--out", "{file}"], "--out {file}: {file} is a file"),
])
def test_unwritable_outputs_fail_before_the_run(tmp_path: Path, capsys: Any, argv: list[str],
                                                needle: str) -> None:
    (tmp_path / "a-file").write_text("x")
    names = {"dir": str(tmp_path), "file": str(tmp_path / "a-file")}
    assert run([a.format(**names) for a in argv]) == 2
    one_line_error(capsys, needle.format(**names))


def test_missing_output_folders_are_created(tmp_path: Path) -> None:
    assert check_output(tmp_path / "a" / "b" / "c.png", "--plot") == tmp_path / "a/b/c.png"
    assert (tmp_path / "a" / "b").is_dir() and not (tmp_path / "a/b/c.png").exists()
    check_output(tmp_path / "out", "--out", "folder")
    assert (tmp_path / "out").is_dir()
    with pytest.raises(OutputPathError, match="cannot create"):
        check_output("/proc/no-such/x.png", "--plot")


@pytest.mark.parametrize(("argv", "needle"), [
    (["mux", "--reward", "nan"], "--reward: must be a finite number, got 'nan'"),
    (["mux", "--punishment", "inf"], "--punishment: must be a finite number, got 'inf'"),
    (["launch", str(FLEET), "--startup-timeout", "-1"], "must be greater than 0, got '-1'"),
    (["view", "--run", "r", "--port", "99999"], "--port: a port is 0..65535, got 99999"),
    (["launch", str(FLEET), "--view", "--view-port", "99999"], "a port is 0..65535"),
    (["experiment", "demo", "--scale", "nan"], "--scale: must be a finite number"),
])
def test_bad_numbers_fail_while_parsing(capsys: Any, argv: list[str], needle: str) -> None:
    assert run(argv) == 2
    one_line_error(capsys, needle)


@pytest.mark.usefixtures("no_run")
def test_view_port_in_use_is_one_line(capsys: Any, tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert run(["launch", str(FLEET), "--quick", "--out", str(tmp_path), "--view",
                    "--view-port", str(port)]) == 2
    one_line_error(capsys, f"127.0.0.1:{port}", "in use")


@pytest.mark.usefixtures("no_run")
@pytest.mark.parametrize(("kill", "needle"), [
    ("worker:nope.0@10", "has no process 'worker.nope.0'"),
    ("coordinator:play@10", "has no process 'coordinator.play'"),
    ("environment@400", "the first replication has 400 world steps (0..399)"),
    ("coordinator:global@10", "the coordinator of 'global' runs inside the launcher"),
])
def test_kill_is_checked_against_the_fleet_before_start(tmp_path: Path, capsys: Any,
                                                        kill: str, needle: str) -> None:
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(FLEET.read_text() + "\ncheckpoint: {every: 50}\n")
    assert run(["launch", str(fleet), "--quick", "--out", str(tmp_path / "o"),
                "--kill", kill]) == 2
    one_line_error(capsys, f"--kill {kill}", needle)
