"""`alecsys launch --quick --view`: the view's URL is printed, the JSON output is unchanged,
the fleet's telemetry is recorded (arena, the coordinator's CS with its energy and rules,
every worker alive with its timings), and the view's page state shows them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from alecsys_net.deploy.spawner import leftover_pids
from alecsys_net.telemetry.sinks import read_recording
from alecsys_net.telemetry.status import RECORDING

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
    assert isinstance(last.cs[0].energy, float) and last.cs[0].cover_rounds is not None
    assert last.rules and last.rules[0].startswith("global: ")
    # the worker processes: the coordinator holds the third partition (coordinator_slice)
    assert len(last.workers) == 2 and all(w.alive for w in last.workers)
    assert all(w.compute_ms is not None and w.comm_ms is not None for w in last.workers)
    assert leftover_pids("paper-monolithic") == []


def test_launched_fleet_page_state_has_cs_rules_and_workers(tmp_path: Path) -> None:
    """The view server inside the launcher (as `launch --view` wires it): what a browser
    connecting to /ws gets shows the coordinator's energy, rules and alive workers."""
    import asyncio

    import aiohttp

    from alecsys_net.deploy.launcher import launch
    from alecsys_net.deploy.schema import load_fleet
    from alecsys_net.telemetry.view.server import ViewServer

    fleet = load_fleet(EXAMPLES / "paper-monolithic.yaml")
    server = ViewServer(fleet.run).start()
    try:
        launch(fleet, quick_run=True, out=tmp_path, log=lambda _: None,
               sinks=[server.hub.threadsafe()])

        async def page_state() -> dict[str, Any]:
            async with aiohttp.ClientSession() as session, \
                    session.ws_connect(server.url + "ws") as ws:
                while True:
                    msg = json.loads((await ws.receive(timeout=5)).data)
                    if msg["type"] == "status":
                        status: dict[str, Any] = msg["status"]
                        return status
        status = asyncio.run(page_state())
    finally:
        server.close()
    assert status["run"] == "paper-monolithic-r0"
    assert [c["name"] for c in status["cs"]] == ["global"]
    assert isinstance(status["cs"][0]["energy"], float)
    assert isinstance(status["cs"][0]["ga_rounds"], int)
    assert status["rules"] and "->" in status["rules"][0]
    rows = [(w["cs"], w["index"], w["alive"]) for w in status["workers"]]
    assert rows == [("global", i, True) for i in range(2)]  # 2 worker processes
    assert all(isinstance(w["compute_ms"], float) for w in status["workers"])
    assert leftover_pids("paper-monolithic") == []
