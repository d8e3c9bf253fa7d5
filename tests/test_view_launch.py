"""`alecsys launch --quick --view`: the view's URL is printed, the JSON output is unchanged,
the fleet's telemetry is recorded (arena, the coordinator's CS, every worker alive)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from alecsys_net.telemetry import RECORDING, read_recording
from deploy.spawner import leftover_pids

EXAMPLES = Path(__file__).resolve().parents[1] / "deploy" / "examples"


def test_launch_view_prints_url_and_records(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "alecsys_net.cli", "launch",
                           str(EXAMPLES / "paper-monolithic.yaml"), "--quick", "--view",
                           "--json", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=120, start_new_session=True)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "view: http://127.0.0.1:" in done.stderr
    doc = json.loads(done.stdout)
    assert set(doc) >= {"population_sha256", "launch"}
    statuses = list(read_recording(tmp_path / RECORDING))
    assert statuses, "no telemetry recorded"
    last = statuses[-1]
    assert last.run == "paper-monolithic-r0" and last.arena is not None
    assert [c.name for c in last.cs] == ["global"]
    assert len(last.workers) == 3 and all(w.alive for w in last.workers)
    assert leftover_pids("paper-monolithic") == []
