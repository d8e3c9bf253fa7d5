"""The engine options shared by the commands that run one classifier system: `--partitions`
(in one process) or `--workers` (over Zenoh) with `--topology`."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from alecsys_net.fleet.engine_spec import EngineSpec


def add_engine_arguments(p: Any) -> None:
    p.add_argument("--partitions", type=int, default=1,
                   help="logical partitions of the population in one process")
    p.add_argument("--workers", type=int, default=None,
                   help="run the distributed engine: this many worker processes over Zenoh")
    p.add_argument("--topology", default="auto",
                   help="worker topology with --workers: tree:F, torus:RxC, star, or auto (the "
                        "default: star while the workers fit this machine's cores with one to "
                        "spare, else tree:2)")
    p.add_argument("--coordinator-slice", choices=["auto", "on", "off"], default="auto",
                   help="with --workers: the coordinator holds one of the N partitions itself "
                        "and N-1 worker processes the rest (auto: on for 2-4 workers, "
                        "not for a torus)")


def coordinator_slice(args: argparse.Namespace) -> bool | None:
    """--coordinator-slice as zenoh_engine takes it (None: the small-fleet rule decides)."""
    return {"auto": None, "on": True, "off": False}[args.coordinator_slice]


def engine_text(engine: EngineSpec) -> str:
    """How the run was made, for a report line (a fleet's topology as its engine resolved
    it)."""
    if engine.kind == "inprocess":
        return f"inprocess, {engine.partitions} partition(s)"
    return f"zenoh, {engine.partitions} worker(s), {engine.topology}"
