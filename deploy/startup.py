"""Is the fleet up, and if not, why: free local ports before anything starts, the host agents
and every unit's liveliness token during start-up (a process that exits first fails the
launch at once, with the end of its output), the processes of an interrupted launch gone
before it is resumed, and which processes died when a run failed.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import time

from alecsys_net.deploy.schema import Fleet
from alecsys_net.deploy.spawner import Spawner
from alecsys_net.errors import AlecsysError
from alecsys_net.net import keys
from alecsys_net.net.keys import FleetKeys
from alecsys_net.net.transport import Transport

POLL = 0.1
"""Seconds between process-exit checks while waiting for liveliness events (only spent when
no event came)."""


class LaunchError(AlecsysError):
    """The fleet could not be started or failed while running."""


def wait_gone(pids: list[int], timeout: float = 15.0) -> None:
    """Wait (pidfd events, no polling) until the dead launcher's processes are gone, so
    that their ports are free again."""
    deadline = time.monotonic() + timeout
    for pid in pids:
        try:
            fd = os.pidfd_open(pid)
        except (ProcessLookupError, OSError):
            continue
        try:
            left = max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                raise LaunchError(f"process {pid} of the interrupted launch is still running "
                                  f"after {timeout:g} s; stop it and resume again")
        finally:
            os.close(fd)


def check_ports(fleet: Fleet) -> None:
    """Every local process's port must be free: a clear error before anything starts."""
    for role, proc in fleet.processes.items():
        if fleet.hosts[proc.host].remote:
            continue
        _, hostport = proc.endpoint.split("/", 1)
        address, port = hostport.rsplit(":", 1)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((address.strip("[]"), int(port)))
            except OSError as err:
                why = "is already in use" if err.errno == errno.EADDRINUSE else \
                    f"cannot be bound ({err.strerror})"
                raise LaunchError(f"{role}: port {port} on {address} {why} (fleet file "
                                  f"{fleet.file}; change zenoh.base_port or the endpoint)") \
                    from err


def explain(err: Exception, spawners: list[Spawner]) -> str:
    """The error, plus which processes died and the end of their output."""
    text = f"the run failed: {type(err).__name__}: {err}"
    for spawner in spawners:
        with contextlib.suppress(Exception):
            for role, code, tail in spawner.exited():
                text += f"\n  {role} exited with code {code}" + (
                    "; its last output:\n    " + tail.replace("\n", "\n    ") if tail else "")
    return text


def wait_agents(transport: Transport, hosts: set[str], fleet: Fleet, timeout: float) -> None:
    if not hosts:
        return
    watch = transport.watch_liveliness(keys.hosts_alive())
    try:
        want = {keys.host(h, "alive") for h in hosts}
        deadline = time.monotonic() + timeout
        while not want <= watch.alive():
            if time.monotonic() > deadline:
                missing = sorted(h for h in hosts if keys.host(h, "alive") not in watch.alive())
                raise LaunchError("host agent(s) not reachable after "
                                  f"{timeout:g} s: " + ", ".join(
                                      f"{h} at {fleet.hosts[h].agent}" for h in missing)
                                  + " (start `alecsys host --name NAME --listen ENDPOINT` "
                                  "there" + (", with the fleet's credentials in "
                                             "$ALECSYS_ZENOH_SECURITY: a session without "
                                             "them cannot connect" if fleet.security else "")
                                  + ")")
            watch.recv(timeout=POLL)
    finally:
        watch.close()


def wait_ready(transport: Transport, run: str, fleet: Fleet, spawners: list[Spawner],
                timeout: float) -> None:
    """Liveliness events until the environment and every coordinator (whose subnets answered
    their probe; for a coordinator in the launcher, every worker) hold their tokens; a
    process that exits first fails the launch at once."""
    want = {keys.env_ready(run): "environment"}
    for name, cs in fleet.classifier_systems.items():
        if cs.in_launcher:  # no coordinator process: its workers' own tokens
            fleet_keys = FleetKeys(run, name)
            want.update({fleet_keys.alive(index): f"worker.{name}.{partition}"
                         for index, partition in enumerate(cs.partitions)})
        else:
            want[keys.cs_ready(run, name)] = f"coordinator.{name}"
    watch = transport.watch_liveliness(keys.ready_all(run))
    try:
        deadline = time.monotonic() + timeout
        last_check = 0.0
        while not set(want) <= watch.alive():
            now = time.monotonic()
            if now - last_check >= POLL:
                last_check = now
                for spawner in spawners:
                    dead = spawner.exited()
                    if dead:
                        role, code, tail = dead[0]
                        raise LaunchError(f"{role} exited with code {code} during start-up"
                                          + ("; its last output:\n    "
                                             + tail.replace("\n", "\n    ") if tail else ""))
            if now > deadline:
                missing = sorted(r for k, r in want.items() if k not in watch.alive())
                raise LaunchError(f"not alive after {timeout:g} s: {', '.join(missing)}")
            watch.recv(timeout=POLL)
    finally:
        watch.close()
