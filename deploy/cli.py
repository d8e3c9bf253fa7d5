"""`alecsys launch`, `alecsys host`, and the fleet's own processes (`coordinator`,
`env-service`), which the launcher or a host agent starts."""

from __future__ import annotations

import argparse
from typing import Any

from alecsys_net.edge.argtypes import port_or_free, positive_float
from alecsys_net.net.transport import RECEIVES


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("launch", help="launch a fleet described in YAML: environment, "
                              "workers and coordinators as processes, run its schedule")
    p.add_argument("file", help="fleet YAML file (see deploy/examples/)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: one replication, every phase cut to at most 200 cycles")
    p.add_argument("--json", action="store_true", help="print one JSON object (the experiment "
                   "runner's, plus population_sha256 per classifier system)")
    p.add_argument("--out", help="output folder (default: the file's output)")
    p.add_argument("--startup-timeout", type=positive_float, default=60.0)
    p.add_argument("--save-populations", metavar="DIR", help="write every replication's "
                   "classifier systems to DIR/CONFIG/run-R/CS.msgpack with CS.json beside it, "
                   "as `alecsys experiment --save-populations` does (coordinators on this "
                   "host only)")
    p.add_argument("--telemetry", dest="telemetry", action="store_true", default=True,
                   help="publish and record the run's live status (the default)")
    p.add_argument("--no-telemetry", dest="telemetry", action="store_false")
    p.add_argument("--view", action="store_true", help="serve the live view (alecsys view) "
                   "of the fleet during the run and print its URL")
    p.add_argument("--view-port", type=port_or_free, default=0,
                   help="port of --view (default: free)")
    p.add_argument("--kill", action="append", default=[], metavar="ROLE[:NAME]@CYCLE",
                   help="fault injection (needs the file's checkpoint section): SIGKILL "
                   "worker:CS.I, coordinator:CS, environment or the launcher itself just "
                   "before world step CYCLE of the first replication (repeatable)")
    p.set_defaults(handler=run_launch)

    h = subparsers.add_parser("host", help="host agent of a multi-host fleet: start once on "
                              "each machine; launchers ask it to start their processes there")
    h.add_argument("--name", required=True, help="this host's name in the fleet files")
    h.add_argument("--listen", action="append", required=True, metavar="EP",
                   help="Zenoh endpoint, e.g. tcp/0.0.0.0:7600")
    h.add_argument("--stage-dir", metavar="DIR", help="where checkpoint files for "
                   "replacements are staged (default: a temporary folder, removed at exit); "
                   "credentials come from $ALECSYS_ZENOH_SECURITY, never the command line")
    h.add_argument("--insecure", action="store_true", help="allow listening on a non-loopback "
                   "address without credentials (anyone reaching it can start processes here; "
                   "a warning is printed on every start)")
    h.set_defaults(handler=run_host)

    c = subparsers.add_parser("coordinator", help="one classifier system's coordinator over "
                              "launcher-started workers (started by `alecsys launch`)")
    c.add_argument("--run", required=True)
    c.add_argument("--cs", required=True)
    c.add_argument("--listen", required=True, metavar="EP")
    c.add_argument("--topology", required=True)
    c.add_argument("--seed", type=int, required=True)
    c.add_argument("--params-json", required=True)
    c.add_argument("--workers-at", nargs="+", required=True, metavar="EP")
    c.add_argument("--low-latency", action="store_true")
    c.add_argument("--receive", choices=RECEIVES, help="how the session receives "
                   "(default: the fleet's, workers.local.FLEET_RECEIVE; pump: the former path, "
                   "to measure against)")
    c.add_argument("--startup-timeout", type=positive_float, default=60.0)
    c.add_argument("--restore", metavar="FOLDER", help="start from this checkpoint folder "
                   "(its workers start from its slices)")
    c.add_argument("--checkpoint-root", metavar="DIR", help="the replication's checkpoint "
                   "folder: checkpoint requests name folders relative to it")
    c.add_argument("--hold-slice", action="store_true", help="hold partition 0 of the "
                   "population here (the workers hold the others: `alecsys worker "
                   "--first-partition 1`); checkpoints and --restore include it")
    c.set_defaults(handler=run_coordinator)

    e = subparsers.add_parser("env-service", help="the fleet's environment service (worlds "
                              "for the launcher; started by `alecsys launch`)")
    e.add_argument("--run", required=True)
    e.add_argument("--listen", required=True, metavar="EP")
    e.add_argument("--slots", type=int, default=1)
    e.add_argument("--low-latency", action="store_true")
    e.add_argument("--startup-timeout", type=positive_float, default=60.0)
    e.add_argument("--robot-port", metavar="PORT", help="serve the robot on this serial "
                   "device or pyserial URL ('bench': start a bench robot) instead of worlds")
    e.add_argument("--trainer", default="result", choices=("intention", "result"),
                   help="with --robot-port: the reinforcement program (section 6.3)")
    e.add_argument("--lesion", default="none", help="with --robot-port bench: the bench "
                   "robot's condition")
    e.add_argument("--frames-log", metavar="PATH", help="with --robot-port: log every serial "
                   "frame and step here (JSON lines)")
    e.set_defaults(handler=run_env)


def run_launch(args: argparse.Namespace) -> int:
    import json
    import signal
    import sys
    import time
    from pathlib import Path
    from types import FrameType

    from alecsys_net.edge.files import check_output

    if args.out:  # before the heavy imports: a typo costs a second, not the run
        check_output(args.out, "--out", "folder")
    if args.save_populations:
        check_output(args.save_populations, "--save-populations", "folder")
    from alecsys_net.deploy.launcher import launch, write
    from alecsys_net.deploy.schema import load_fleet

    def on_term(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    from alecsys_net.fleet.faults import parse_kill

    signal.signal(signal.SIGTERM, on_term)
    fleet = load_fleet(args.file)
    kills = [parse_kill(k) for k in args.kill]
    started = time.perf_counter()
    out = Path(args.out) if args.out else fleet.output
    server = None
    if args.view:
        from alecsys_net.telemetry.view.server import ViewServer

        server = ViewServer(fleet.run, port=args.view_port).start()
        print(f"view: {server.url}", file=sys.stderr, flush=True)
    save = None
    if args.save_populations:
        from alecsys_net.experiments.saved import SaveTo, provenance

        save = SaveTo(Path(args.save_populations),
                      provenance(sys.argv[1:], fleet=str(args.file), quick=args.quick))
    try:
        launched = launch(fleet, quick_run=args.quick, startup_timeout=args.startup_timeout,
                          out=out, telemetry=args.telemetry or args.view,
                          sinks=[server.hub.threadsafe()] if server else [], kills=kills,
                          save=save)
    finally:
        if server is not None:
            server.close()
    doc = write(fleet, launched, time.perf_counter() - started, out)
    if args.json:
        print(json.dumps(doc))
    else:
        print((out / "report.md").read_text())
        print(f"written to {out}/", file=sys.stderr)
    return 0


def resume_launch(folder: str, as_json: bool) -> int:
    """`alecsys resume DIR` of a launched fleet (DIR: the file's checkpoint folder): start
    the fleet again from its checkpoints and finish every replication."""
    import json
    import sys
    import time
    from pathlib import Path

    from alecsys_net.deploy.fleet_checkpoint import FleetStore
    from alecsys_net.deploy.launcher import launch, read_run_meta, write
    from alecsys_net.deploy.schema import parse_fleet

    meta = read_run_meta(Path(folder))
    for rep in sorted(Path(folder).glob("r[0-9]*")):  # every file, before anything starts
        FleetStore(rep).verify()
    fleet = parse_fleet(meta.fleet_text, meta.fleet_file)
    if fleet.checkpoint is None or fleet.checkpoint.dir.resolve() != Path(folder).resolve():
        import dataclasses

        from alecsys_net.deploy.schema import CheckpointSpec

        every = fleet.checkpoint.every if fleet.checkpoint else 1
        fleet = dataclasses.replace(fleet, checkpoint=CheckpointSpec(every, Path(folder)))
    out = Path(meta.out)
    started = time.perf_counter()
    launched = launch(fleet, quick_run=meta.quick, out=out, telemetry=meta.telemetry,
                      resume=True)
    doc = write(fleet, launched, time.perf_counter() - started, out)
    if as_json:
        print(json.dumps(doc))
    else:
        print((out / "report.md").read_text())
        print(f"written to {out}/", file=sys.stderr)
    return 0


def run_host(args: argparse.Namespace) -> int:
    from alecsys_net.deploy.hostagent import run_host_agent

    return run_host_agent(args.name, tuple(args.listen), args.stage_dir, args.insecure)


def run_coordinator(args: argparse.Namespace) -> int:
    import json

    from alecsys_net.deploy.coordinator import CoordinatorConfig
    from alecsys_net.deploy.coordinator import run_coordinator as run
    from alecsys_net.ics.params import ICSParams
    from alecsys_net.workers.local import FLEET_RECEIVE

    params = ICSParams.from_mapping(json.loads(args.params_json), "--params-json")
    return run(CoordinatorConfig(args.run, args.cs, params, args.seed, args.topology,
                                 args.listen, tuple(args.workers_at), args.low_latency,
                                 args.startup_timeout, args.restore, args.checkpoint_root,
                                 args.receive or FLEET_RECEIVE, args.hold_slice))


def run_env(args: argparse.Namespace) -> int:
    from alecsys_net.deploy.envservice import run_env_service
    from alecsys_net.deploy.schema import RobotSetup
    from alecsys_net.errors import CliError

    robot = None
    if args.robot_port is not None:
        try:
            robot = RobotSetup(args.robot_port, args.trainer, args.lesion)
        except ValueError as err:
            raise CliError(str(err)) from None
    elif args.lesion != "none" or args.frames_log is not None:
        raise CliError("--lesion and --frames-log go with --robot-port")
    from alecsys_net.edge.files import check_output

    frames = check_output(args.frames_log, "--frames-log") if args.frames_log else None
    return run_env_service(args.run, args.listen, args.slots, args.low_latency,
                           args.startup_timeout, robot, frames)
