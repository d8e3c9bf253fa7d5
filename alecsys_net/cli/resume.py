"""`alecsys mux --checkpoint-every C` and `alecsys resume DIR`: checkpointed, recovering runs.

The mux command writes ``run.json`` (everything needed to rebuild the run) into the checkpoint
folder, so that `alecsys resume DIR` can finish a run whose process died, from the folder
alone, with the same result as an undisturbed run (alecsys_net/fleet/recovery.py).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from typing import Any

from alecsys_net.errors import CliError
from alecsys_net.fleet.faults import MUX_ROLES, Kill, parse_kill

_META_KEYS = {"task", "address_bits", "reward", "punishment", "population", "seed", "cycles",
              "workers", "topology", "every"}


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("resume", help="finish a checkpointed run (alecsys mux "
                                             "--checkpoint-dir DIR, or alecsys launch with a "
                                             "checkpoint section) whose process died")
    p.add_argument("dir", metavar="DIR", help="the run's checkpoint folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=resume)


def run_recovering(args: argparse.Namespace, params: Any) -> int:
    """A new distributed mux run with checkpoints and recovery."""
    from alecsys_net.fleet.recovery import CheckpointStore
    from alecsys_net.workers.local import resolve_topology

    if args.workers is None:
        raise CliError("--checkpoint-every needs --workers (the distributed engine)")
    if args.checkpoint_every < 1:
        raise CliError(f"--checkpoint-every must be at least 1, got {args.checkpoint_every}")
    if args.checkpoint_dir is not None:
        from alecsys_net.edge.files import check_output

        check_output(args.checkpoint_dir, "--checkpoint-dir", "folder")
    kill = None if args.kill is None else parse_kill(args.kill, MUX_ROLES, legacy=True)
    if kill is not None and not 0 <= int(kill.name) < args.workers:
        raise CliError(f"--kill: no worker {kill.name} among {args.workers}")
    if kill is not None and not kill.cycle < args.cycles:
        raise CliError(f"--kill: cycle {kill.cycle} is past the run's last cycle "
                       f"{args.cycles - 1}")
    meta = {"task": "mux", "address_bits": args.address_bits, "reward": args.reward,
            "punishment": args.punishment, "population": params.population, "seed": args.seed,
            "cycles": args.cycles, "workers": args.workers,
            "topology": resolve_topology(args.topology, args.workers),
            "every": args.checkpoint_every}
    with contextlib.ExitStack() as stack:  # a temporary folder only without --checkpoint-dir
        store = CheckpointStore(args.checkpoint_dir or stack.enter_context(
            tempfile.TemporaryDirectory(prefix="alecsys-ckpt-")))
        store.write_meta(meta)
        return _drive(meta, store, None, kill, args.json)


def resume(args: argparse.Namespace) -> int:
    from alecsys_net.fleet.recovery import CheckpointStore

    store = CheckpointStore(args.dir, create=False)
    meta = store.read_meta()
    if meta.get("format") == "alecsys-fleet-run":  # a launched fleet (`alecsys launch`)
        from alecsys_net.deploy.cli import resume_launch

        return resume_launch(args.dir, args.json)
    meta = store.read_meta(_META_KEYS)
    if meta["task"] != "mux":
        raise CliError(f"{args.dir}/run.json: expected a mux run with keys {sorted(_META_KEYS)}")
    return _drive(meta, store, store.latest(), None, args.json)


def _drive(meta: dict[str, Any], store: Any, ck: Any, kill: Kill | None,
           as_json: bool) -> int:
    from alecsys_net.fleet.recovery import MuxTask, run_with_recovery
    from alecsys_net.ics.multiplexer import MuxTrainer, mux_params
    from alecsys_net.workers.local import zenoh_fleet

    params = mux_params(meta["address_bits"], population=meta["population"])
    if ck is not None and ck.params != params:
        raise CliError(f"{store.root}: checkpoint parameters differ from run.json")
    slices = None if ck is None else [store.slice_path(i) for i in range(meta["workers"])]
    backend = zenoh_fleet(params, meta["seed"], name="mux", workers=meta["workers"],
                          topology=meta["topology"], recoverable=True, slices=slices)
    task = MuxTask(MuxTrainer(meta["address_bits"], meta["reward"], meta["punishment"]),
                   meta["seed"])
    try:
        started = time.perf_counter()
        res = run_with_recovery(backend, meta["seed"], task, meta["cycles"], meta["every"],
                                store, ck, kill)
        seconds = time.perf_counter() - started
    finally:
        backend.close()
    first = 0 if ck is None else ck.cycle
    ran = meta["cycles"] - first
    result = {
        "correct_last_1000": float(res.record[-1000:].mean()),
        "cycles": meta["cycles"],
        "resumed_from": None if ck is None else ck.cycle,
        "cycles_per_second": ran / seconds if seconds > 0 else None,
        "seconds": seconds,
        "population_sha256": res.population.sha256(),
        "ga_rounds": res.cs.state.ga_rounds,
        "mutespec_rounds": res.cs.state.mutespec_rounds,
        "checkpoints": res.checkpoints,
        "checkpoint_s": res.checkpoint_s,
        "recoveries": [_mux_recovery(r.as_dict()) for r in res.recoveries],
    }
    if as_json:
        print(json.dumps(result))
    else:
        print(f"{meta['cycles']} cycles, correct over the last 1000: "
              f"{result['correct_last_1000']:.3f}, {len(res.recoveries)} recoveries, "
              f"population sha256 {result['population_sha256'][:16]}...", file=sys.stdout)
    return 0


def _mux_recovery(doc: dict[str, Any]) -> dict[str, Any]:
    """A recovery as JSON, with the keys mux runs printed before the record was shared with
    `alecsys launch` (``worker``: the index, ``rerun_cycles``; deprecated)."""
    return {**doc, "worker": int(doc["process"].split(".")[1]), "rerun_cycles": doc["replayed"]}
