"""The real chain: bridge -> pseudo-terminal -> bench-robot process; and the lesion study."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from alecsys_net.testing import ProcessGroup
from robot_bridge.bridge import RobotBridge
from robot_bridge.experiment import condition, run_local, run_once


def test_learning_run_through_bench_robot_process(process_group: ProcessGroup,
                                                  tmp_path: Path) -> None:
    _, move = condition("bad-motors", 150)
    proc = process_group.spawn("robot_bridge.bench_robot", "--port", "pty", "--lesion",
                               "bad-motors", "--lamp-move", str(move))
    path = process_group.wait_for_line(proc, r"^PORT ").split(maxsplit=1)[1]
    with RobotBridge(path, log=tmp_path / "frames.jsonl") as bridge:  # waits for HELLO
        assert bridge.robot_id.startswith("AutoNoMouse")
        trace = run_once(bridge, "result", 3, 150, "bad-motors", move)
        assert bridge.stats.retransmits == 0
    local = run_local("bad-motors", "result", 3, 150)
    assert trace.intensity == local.intensity and trace.reward == local.reward
    assert trace.distance == pytest.approx(local.distance, abs=1e-3)  # truth travels as f32
    lines = (tmp_path / "frames.jsonl").read_text().splitlines()
    assert sum('"event": "step"' in line for line in lines) == 150


def test_cli_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`alecsys experiment robot ... --json` (the experiment command's own parser, so that
    other commands' state does not matter here)."""
    from alecsys_net.commands import experiment

    parser = argparse.ArgumentParser(prog="alecsys")
    experiment.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["experiment", "robot", "--lesion", "inverted-eyes", "--trainer",
                              "intention", "--runs", "2", "--scale", "0.3", "--out",
                              str(tmp_path), "--json"])
    assert args.handler(args) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert list(doc) == ["lesion", "trainer", "runs", "final_intensity_mean",
                         "final_intensity_std", "reached_fraction"]
    assert doc["lesion"] == "inverted-eyes" and doc["runs"] == 2
    assert (tmp_path / "summary.md").exists()
    assert (tmp_path / "robot-inverted-eyes-intensity.png").exists()


@pytest.mark.slow
def test_lesion_study_reproduces_the_paper() -> None:
    """Section 6.4 over 10 seeds: result approaches under every lesion, intention fails with
    inverted eyes and a blind eye and does worse with bad motors."""
    def stats(lesion: str, trainer: str) -> tuple[float, float]:
        traces = [run_local(lesion, trainer, seed) for seed in range(10)]
        return (sum(t.final_intensity for t in traces) / 10,
                sum(t.reached for t in traces) / 10)

    table = {(lesion, trainer): stats(lesion, trainer)
             for lesion in ("none", "noise", "inverted-eyes", "blind-eye", "bad-motors")
             for trainer in ("intention", "result")}
    for lesion in ("none", "noise", "inverted-eyes", "blind-eye", "bad-motors"):
        intensity, reached = table[(lesion, "result")]
        assert reached >= 0.6 and intensity >= 80, (lesion, table)
    assert table[("inverted-eyes", "intention")][1] <= 0.1
    assert table[("inverted-eyes", "intention")][0] < 0.25 * table[("inverted-eyes", "result")][0]
    assert table[("blind-eye", "intention")][0] < 0.6 * table[("blind-eye", "result")][0]
    assert table[("bad-motors", "intention")][1] < table[("bad-motors", "result")][1]
