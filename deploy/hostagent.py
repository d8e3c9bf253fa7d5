"""`alecsys host`: the agent on each machine of a multi-host fleet, started once.

It listens on a known endpoint; a launcher connects to it and asks it over Zenoh to start the
processes the fleet file places on this host (``alecsys/host/<name>/spawn``), reports which
exited (``.../status``) and stops a run's processes (``.../stop``).  When a launcher's token
vanishes (it was killed) the agent stops that run's processes itself, so no orphans remain.
"""

from __future__ import annotations

import sys
import threading

from alecsys_net.codec import decode, encode
from alecsys_net.transport import Sample
from deploy import keys
from deploy.messages import (
    HostErrorReply,
    SpawnReply,
    SpawnRequest,
    StatusReply,
    StatusRequest,
    StopRunRequest,
)
from deploy.spawner import LocalSpawner
from deploy.watchdog import stop_on_signals

ALLOWED = ("worker", "coordinator", "env-service")
"""Only these sub-commands may be started remotely: the agent is not a remote shell."""


class HostAgent:
    def __init__(self, name: str) -> None:
        self.name = name
        self.runs: dict[str, LocalSpawner] = {}
        self.lock = threading.Lock()

    def spawn(self, s: Sample) -> bytes:
        try:
            req = decode(s.payload, SpawnRequest)
            if not req.argv or req.argv[0] not in ALLOWED:
                raise ValueError(f"may only start {', '.join(ALLOWED)}, not {req.argv[:1]}")
            with self.lock:
                spawner = self.runs.setdefault(req.run, LocalSpawner())
                spawner.spawn(req.role, list(req.argv))
                pid = spawner.procs[req.role].pid
            print(f"host {self.name}: started {req.role} of {req.run} (pid {pid})",
                  file=sys.stderr, flush=True)
            return encode(SpawnReply(pid))
        except Exception as exc:
            return encode(HostErrorReply(f"{type(exc).__name__}: {exc}"))

    def status(self, s: Sample) -> bytes:
        try:
            req = decode(s.payload, StatusRequest)
            with self.lock:
                spawner = self.runs.get(req.run)
            return encode(StatusReply(spawner.exited() if spawner else []))
        except Exception as exc:
            return encode(HostErrorReply(f"{type(exc).__name__}: {exc}"))

    def stop(self, s: Sample) -> bytes:
        try:
            req: StopRunRequest = decode(s.payload, StopRunRequest)
            self.stop_run(req.run)
            return encode(StatusReply([]))
        except Exception as exc:
            return encode(HostErrorReply(f"{type(exc).__name__}: {exc}"))

    def stop_run(self, run: str) -> None:
        with self.lock:
            spawner = self.runs.pop(run, None)
        if spawner is not None:
            spawner.stop_all()
            print(f"host {self.name}: stopped run {run}", file=sys.stderr, flush=True)

    def stop_everything(self) -> None:
        for run in list(self.runs):
            self.stop_run(run)


def run_host_agent(name: str, listen: tuple[str, ...]) -> int:
    from alecsys_net.fleet_session import fleet_zenoh_config
    from alecsys_net.zenoh_transport import ZenohTransport

    stop = threading.Event()
    stop_on_signals(stop)
    agent = HostAgent(name)
    with ZenohTransport(fleet_zenoh_config(listen, (), False)) as transport:
        servers = [transport.serve(keys.host(name, "spawn"), agent.spawn),
                   transport.serve(keys.host(name, "status"), agent.status),
                   transport.serve(keys.host(name, "stop"), agent.stop)]
        token = transport.declare_liveliness(keys.host(name, "alive"))
        launchers = transport.watch_liveliness("alecsys/*/launcher")
        print(f"host agent {name} ready on {', '.join(listen)}", flush=True)
        try:
            while not stop.is_set():
                ev = launchers.recv(timeout=0.2)
                if ev is not None and not ev[1]:
                    agent.stop_run(ev[0].split("/")[1])
        finally:
            agent.stop_everything()
            launchers.close()
            token.close()
            for server in servers:
                server.close()
    return 0
