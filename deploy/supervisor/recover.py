"""The supervisor of one launched replication: every call to a unit goes through it, is
journaled, and, when the unit was lost, is sent again after the unit's recovery.

- **Recovery** of a unit (in the thread whose call failed, or the next one to call it): kill
  what is left of it, start it again from its checkpoint (``alecsys coordinator --restore``,
  ``alecsys worker --slice``; for a process on another host, through its agent, after the
  checkpoint folder was staged there; a world is reset to the saved configuration and
  loaded), re-send the journal's requests since the checkpoint and check that every reply is
  the same bytes, then send the call that failed.  The experiment runner never sees the loss.
- **Resume** of a whole replication after the launcher died: every unit starts from its
  checkpoint, the runner runs from the start, and its requests are answered from the journal
  (each checked against the journaled request) until the unit's checkpoint position; the
  rest goes to the restored unit.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from alecsys_net.deploy.fleet_checkpoint import FleetStore, Manifest, UnitMark
from alecsys_net.deploy.spawner import LocalSpawner, RemoteSpawner
from alecsys_net.deploy.supervisor.checkpoints import Checkpointer
from alecsys_net.deploy.supervisor.detect import Monitor
from alecsys_net.deploy.supervisor.journal import (
    FAIL_WAIT,
    MAX_RECOVERIES,
    Journal,
    LocalCoordinator,
    RecoveryError,
    Unit,
)
from alecsys_net.errors import AlecsysError
from alecsys_net.fleet.faults import Kill, Recovery
from alecsys_net.net import keys
from alecsys_net.net.codec import decode, encode
from alecsys_net.net.keys import world_key
from alecsys_net.net.transport import Transport
from alecsys_net.world.config import WorldConfig
from alecsys_net.world.messages import (
    ResetReply,
    ResetRequest,
    StateReply,
    StateRequest,
    WorldErrorReply,
)


class Supervisor:
    """Journals, checkpoints (`saver`) and recovers the units of one running replication;
    `monitor` notices their losses."""

    def __init__(self, transport: Transport, run: str, commands: dict[str, list[str]],
                 local: LocalSpawner, store: FleetStore, every: int, kills: list[Kill],
                 say: Callable[[str], None], startup_timeout: float = 60.0,
                 resumed: Manifest | None = None,
                 remote: Mapping[str, RemoteSpawner] | None = None,
                 placement: Mapping[str, str] | None = None,
                 held: Mapping[str, Callable[[str | None], LocalCoordinator]] | None = None
                 ) -> None:
        self.transport, self.run, self.commands, self.local = transport, run, commands, local
        self.remote = dict(remote or {})
        """Host agents by host name."""
        self.placement = dict(placement or {})
        """Role -> remote host, for every process a host agent runs (the rest is local)."""
        self._staged: dict[tuple[str, str], str] = {}
        """(host, local checkpoint folder) -> its staged copy's path on that host."""
        self.say = say
        self.startup_timeout = startup_timeout
        self.manifest = resumed or Manifest()
        self.units: dict[str, Unit] = {"env": Unit("env", ["environment"], keys.env_ready(run))}
        for role in commands:
            if role.startswith("coordinator."):
                cs = role.split(".", 1)[1]
                self.units[f"cs.{cs}"] = Unit(f"cs.{cs}", _cs_roles(commands, cs),
                                              keys.cs_ready(run, cs))
        for cs, start in (held or {}).items():  # coordinators inside the launcher
            self.units[f"cs.{cs}"] = Unit(f"cs.{cs}", _cs_roles(commands, cs),
                                          keys.cs_ready(run, cs), start_local=start)
        self.journals: dict[str, Journal] = {}
        for name, mark in self.manifest.units.items():
            self.journals[name] = Journal(store.read_journal(name, mark.journal,
                                                             mark.journal_sha256))
        self.steps = 0
        """World steps of this replication (every slot): the cycle of --kill."""
        self.recoveries: list[Recovery] = []
        self._steps_lock = threading.Lock()
        self.monitor = Monitor(transport, run, commands, local, self.units, kills, say,
                               self.remote, self.placement)
        self.saver = Checkpointer(self, store, every)
        self._spawner = ThreadPoolExecutor(max_workers=1, thread_name_prefix="spawn")
        """Starts replacements; shut down only after every process was stopped."""

    def restore_argv(self, role: str) -> list[str]:
        """The command of ``role``, started from its unit's checkpoint (if it has one)."""
        argv = list(self.commands[role])
        parts = role.split(".")
        if parts[0] in ("coordinator", "worker"):
            mark = self.manifest.units.get(f"cs.{parts[1]}")
            if mark is not None and mark.folder is not None:
                folder = mark.folder
                host = self.placement.get(role)
                if host is not None:  # another host: the folder must be copied there first
                    folder = self._stage(host, Path(mark.folder))
                argv += ["--restore", folder] if parts[0] == "coordinator" else \
                    ["--slice", str(Path(folder) / f"slice-{parts[2]}.msgpack")]
        return argv

    def _stage(self, host: str, folder: Path) -> str:
        """The checkpoint folder's copy on ``host`` (copied once per folder and host)."""
        key = (host, str(folder))
        if key not in self._staged:
            t0 = time.perf_counter()
            self._staged[key] = self.remote[host].stage(folder,
                                                        f"{folder.parent.name}/{folder.name}")
            self.say(f"staged {folder.parent.name}/{folder.name} on host {host} in "
                     f"{time.perf_counter() - t0:.2f} s")
        return self._staged[key]

    def watch(self) -> None:
        """Start watching every local process and the units' liveliness tokens."""
        self.monitor.watch()
        self.saver.write_manifest()

    def start_held(self) -> None:
        """Build every coordinator inside the launcher, from its checkpoint when resuming
        (its workers run: they were started with the others)."""
        for unit in self.units.values():
            if unit.start_local is not None:
                unit.local = unit.start_local(self._folder_of(unit))

    def _folder_of(self, unit: Unit) -> str | None:
        mark = self.manifest.units.get(unit.name)
        return None if mark is None else mark.folder

    def close(self) -> None:
        """Stop reporting losses (the fleet is being stopped), then stop the coordinators
        inside the launcher (and so their workers)."""
        self.monitor.close()
        for unit in self.units.values():
            _close_local(unit)

    def _send(self, unit: Unit, key: str, payload: bytes, timeout: float) -> bytes:
        """A request to ``unit``: through the transport, or to its coordinator inside the
        launcher."""
        if unit.start_local is None:
            return self.transport.request(key, payload, timeout)
        if unit.local is None:
            raise AlecsysError(f"{unit.name}: its coordinator is not running")
        return unit.local.call(payload)

    def shutdown(self) -> None:
        """After every process was stopped: end the thread that started replacements."""
        self._spawner.shutdown(wait=False)

    def call(self, unit_name: str, journal: str, key: str, what: str, payload: bytes,
             timeout: float, check: Callable[[bytes], None], record: bool = True
             ) -> tuple[bytes, bool]:
        """Send a request to a unit (recovering it if it is lost); the reply and whether it
        came from a resumed run's journal.  ``check`` raises on a refusal."""
        unit = self.units[unit_name]
        with unit.lock:
            j = self.journals.setdefault(journal, Journal())
            if record and j.count < len(j.replay):
                done, request, reply = j.replay[j.count]
                if (done, request) != (what, payload):
                    raise RecoveryError(f"resume of {journal}: request {j.count} differs from "
                                        f"the journal (the run is not the one checkpointed)")
                j.count += 1
                return reply, True
            for _attempt in range(MAX_RECOVERIES):
                if unit.failure is not None:
                    self.recover(unit)
                try:
                    reply = self._send(unit, key, payload, timeout)
                    check(reply)
                except Exception:
                    if unit.failed.wait(FAIL_WAIT):
                        continue
                    raise
                unit.last_ok = time.monotonic()
                if record:
                    j.record((what, payload, reply))
                return reply, False
        raise RecoveryError(f"{unit_name}: lost {MAX_RECOVERIES} times, giving up")

    def before_step(self) -> None:
        """Fault injection point (just before each world step)."""
        self.monitor.inject(self.steps)

    def count_step(self) -> None:
        """One more world step of this replication (any slot)."""
        with self._steps_lock:
            self.steps += 1

    def recover(self, unit: Unit) -> None:
        """Restart ``unit`` from its checkpoint and replay its journals (lock held)."""
        failure = unit.failure
        assert failure is not None
        killed = self.monitor.killed_at.pop(failure.role, None)
        if killed is not None:
            detect, basis = failure.when - killed, "injected SIGKILL"
        else:
            detect, basis = failure.when - unit.last_ok, "last good reply"
        self.say(f"{failure.role} lost ({failure.how}); restarting {unit.name} from its "
                 f"checkpoint")
        for _attempt in range(3):
            try:
                self._restart(unit)
                replayed = self._restore_and_replay(unit)
                break
            except RecoveryError:
                raise
            except Exception as err:  # the replacement failed too: try again from scratch
                self.say(f"{unit.name}: recovery attempt failed ({err}); again")
        else:
            raise RecoveryError(f"{unit.name}: could not be restarted")
        marks = [self.manifest.units.get(j, UnitMark()).cycle for j in self._journals_of(unit)]
        self.recoveries.append(Recovery(failure.role, self.steps, min(marks, default=0),
                                        round(detect, 4), basis,
                                        round(time.monotonic() - failure.when, 4), replayed))
        self.say(f"{unit.name}: recovered in {self.recoveries[-1].recover_s:.2f} s "
                 f"({replayed} requests replayed)")

    def _journals_of(self, unit: Unit) -> list[str]:
        if unit.name == "env":
            return sorted(j for j in self.journals if j.startswith("world."))
        return [unit.name]

    def _restart(self, unit: Unit) -> None:
        if unit.start_local is not None:
            self._restart_held(unit)
            return
        watch = self.transport.watch_liveliness(unit.ready_key)
        try:
            unit.ready = False
            unit.gen += 1
            self.monitor.kill(unit.roles)
            deadline = time.monotonic() + 5.0
            while unit.ready_key in watch.alive() and time.monotonic() < deadline:
                watch.recv(timeout=0.05)
            unit.failure = None
            unit.failed.clear()
            self._respawn(unit)
            remote = [self.monitor.proc_key(r) for r in unit.roles if r in self.placement]
            seen: set[str] = set()
            deadline = time.monotonic() + self.startup_timeout
            while unit.ready_key not in watch.alive():
                alive = self.monitor.procs.alive() if remote else set()
                gone = [k for k in seen if k not in alive]
                seen.update(k for k in remote if k in alive)
                if gone:
                    raise AlecsysError(f"{gone[0].rsplit('/', 1)[-1]} exited during restart")
                if unit.failure is not None:
                    raise AlecsysError(f"{unit.failure.role} exited during restart "
                                       f"({unit.failure.how})")
                if time.monotonic() > deadline:
                    raise AlecsysError(f"{unit.name} not ready {self.startup_timeout:g} s "
                                       f"after restart")
                watch.recv(timeout=0.1)
            while unit.ready_key not in self.monitor.tokens.alive() or (  # see Monitor
                    remote and not set(remote) <= self.monitor.procs.alive()):
                if time.monotonic() > deadline:
                    raise AlecsysError(f"{unit.name}: the launcher's token watch does not "
                                       f"see the restarted unit")
                watch.recv(timeout=0.05)
            unit.ready = True
            self.saver.write_manifest()
        finally:
            watch.close()

    def _restart_held(self, unit: Unit) -> None:
        """A coordinator inside the launcher and its workers: the coordinator is closed, the
        workers killed and started from the checkpoint, and the coordinator built again
        from it (waiting for the workers' tokens as at start-up)."""
        assert unit.start_local is not None
        unit.ready = False
        unit.gen += 1
        _close_local(unit)
        self.monitor.kill(unit.roles)
        unit.failure = None
        unit.failed.clear()
        self._respawn(unit)
        unit.local = unit.start_local(self._folder_of(unit))
        unit.ready = True
        self.saver.write_manifest()

    def _respawn(self, unit: Unit) -> None:
        """Start the unit's processes from the checkpoint, from one long-lived thread:
        PR_SET_PDEATHSIG fires when the *thread* that started a child ends (a phase thread
        of parallel training does)."""
        for role in unit.roles:
            self._spawner.submit(self.monitor.spawn, role, self.restore_argv(role)).result()
            self.monitor.wait_exit(role)

    def _restore_and_replay(self, unit: Unit) -> int:
        replayed = 0
        for name in self._journals_of(unit):
            j = self.journals[name]
            if unit.name == "env":
                self._restore_world(name)
            for what, request, reply in j.pending:
                key = self._key(name, what)
                again = self._send(unit, key, request, 120.0)
                if again != reply:
                    raise RecoveryError(f"{name}: replayed request {replayed} gave another "
                                        f"reply than before the loss (not exact)")
                replayed += 1
        return replayed

    def _key(self, journal: str, what: str) -> str:
        kind, name = journal.split(".", 1)
        if kind == "cs":
            return keys.cs_call(self.run, name)
        return world_key(keys.world_run(self.run, int(name)), what)

    def _restore_world(self, journal: str) -> None:
        mark = self.manifest.units.get(journal)
        if mark is None or mark.state is None or mark.config is None:
            return  # no checkpoint yet: the fresh service replays from the start
        slot = int(journal.split(".", 1)[1])
        run = keys.world_run(self.run, slot)
        config = WorldConfig.from_dict(dict(mark.config))
        for what, req in (("reset", ResetRequest(0, config)), ("state", StateRequest(mark.state))):
            data = self.transport.request(world_key(run, what), encode(req), 30.0)
            reply: Any = decode(data, (ResetReply, StateReply, WorldErrorReply))
            if isinstance(reply, WorldErrorReply):
                raise RecoveryError(f"{journal}: restoring its checkpoint: {reply.reason}")

    def restore_worlds(self) -> None:
        """A resumed replication: load every world's checkpoint into the fresh service."""
        with self.units["env"].lock:
            for name in sorted(self.manifest.units):
                if name.startswith("world."):
                    self._restore_world(name)


def _cs_roles(commands: Mapping[str, object], cs: str) -> list[str]:
    """The processes of classifier system ``cs``'s unit, in start order: its coordinator
    (none when it runs inside the launcher) and its workers."""
    return [r for r in commands if r == f"coordinator.{cs}" or r.startswith(f"worker.{cs}.")]


def _close_local(unit: Unit) -> None:
    """Stop the unit's coordinator inside the launcher, if it runs one (and so its
    workers)."""
    if unit.local is not None:
        unit.local.close()
        unit.local = None
