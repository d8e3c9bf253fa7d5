"""`alecsys coordinator`: one classifier system's coordinator as its own process.

It owns a `ClassifierSystem` over a `DistributedBackend` attached to workers that the launcher
started (on any host), and serves the launcher's decide / reinforce / reinforce-and-decide /
hash / stop requests on
``alecsys/<run>/<cs>/service/call``, strictly in sequence order.  It holds a liveliness token
once its subnet answered the probe, and exits (stopping its workers) when the launcher's token
vanishes, on SIGTERM/SIGINT, or on a stop request.

Between cycles (after a reinforce, on the serving thread) it publishes its classifier
system's `CSTelemetry` on ``alecsys/<run>/telemetry/cs/<cs>`` (at most 4 per second, through
a one-slot mailbox that drops rather than waits; the ten strongest rules from a population
gather at most every 2 s), which the launcher merges into the run's status for the live view.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

from alecsys_net.deploy import fleet_checkpoint
from alecsys_net.deploy.messages import (
    REQUEST_TYPES,
    AckReply,
    CheckpointReply,
    CheckpointRequest,
    ChunkReply,
    ChunkRequest,
    CoordinatorRequest,
    DecideRequest,
    DecisionReply,
    ErrorReply,
    HashReply,
    HashRequest,
    HeldCheckpointReply,
    HoldCheckpointRequest,
    ReinforceDecideRequest,
    ReinforceRequest,
    StopRequest,
)
from alecsys_net.deploy.watchdog import wait_while_launcher_lives
from alecsys_net.fleet.backend import DistributedBackend
from alecsys_net.fleet.topology import Topology
from alecsys_net.ics.cfslice import CFSlice
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.params import ICSParams
from alecsys_net.net import keys
from alecsys_net.net.codec import DecodeError, decode, encode
from alecsys_net.net.keys import FleetKeys, cs_status_key
from alecsys_net.net.procs import stop_on_signals
from alecsys_net.net.transport import Receive, Sample, Transport
from alecsys_net.store import folder as ckfolder
from alecsys_net.telemetry.observe import CoordinatorTelemetry
from alecsys_net.telemetry.sinks import TelemetryPublisher
from alecsys_net.workers.local import FLEET_RECEIVE, coordinator_partition


@dataclass(frozen=True, slots=True)
class CoordinatorConfig:
    run: str
    cs: str
    params: ICSParams
    seed: int
    topology: str
    listen: str
    workers_at: tuple[str, ...]
    low_latency: bool = False
    startup_timeout: float = 60.0
    restore: str | None = None
    """A checkpoint folder (`CheckpointRequest`) to start from; its workers were started
    from its slices (``alecsys worker --slice``)."""
    checkpoint_root: str | None = None
    """The replication's checkpoint folder: a `CheckpointRequest`'s relative folder is
    inside it."""
    receive: Receive = FLEET_RECEIVE
    """How the session receives (`ZenohConfig.receive`)."""
    hold_slice: bool = False
    """This process holds partition 0 (from ``restore``'s ``slice-0`` or the seed); the
    workers hold the rest."""

    @property
    def partitions(self) -> int:
        return len(self.workers_at) + self.hold_slice


class CoordinatorService:
    """Serves one ClassifierSystem; requests arrive one at a time (one serving thread)."""

    def __init__(self, cs: ClassifierSystem, stop: threading.Event,
                 after_cycle: Callable[[], None] | None = None) -> None:
        self.cs = cs
        self.stop = stop
        self.after_cycle = after_cycle
        """Called after each new reinforce request, between cycles (telemetry)."""
        self.seq = 0
        self.last_reply = encode(AckReply(0))
        self.bad = 0
        self.checkpoint_root: Path | None = None
        """Where relative `CheckpointRequest` folders are (``--checkpoint-root``)."""
        self.held: tuple[int, dict[str, bytes]] | None = None
        """The last `HoldCheckpointRequest`'s (seq, files), until the next one; replaced
        whole, so the chunk server (another thread) reads a consistent pair."""

    def resume_at(self, checkpoint: fleet_checkpoint.CSCheckpoint) -> None:
        """Continue after the request that wrote ``checkpoint`` (a repeat of it gets that
        request's reply again)."""
        self.seq = checkpoint.seq
        self.last_reply = encode(CheckpointReply(checkpoint.seq, checkpoint.state.cycle))

    def handle(self, sample: Sample) -> bytes:
        try:
            req: CoordinatorRequest = decode(sample.payload, REQUEST_TYPES)
        except DecodeError as err:
            self.bad += 1
            return encode(ErrorReply(-1, f"bad request: {err}"))
        if req.seq == self.seq:
            return self.last_reply
        if req.seq != self.seq + 1:
            return encode(ErrorReply(req.seq, f"out of order: expected seq {self.seq + 1}"))
        try:
            reply = self._work(req)
        except Exception as exc:  # reported to the launcher, which stops the run
            print(f"coordinator: request {req.seq} ({type(req).__name__}) failed: "
                  f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            reply = encode(ErrorReply(req.seq, f"{type(exc).__name__}: {exc}"))
            self.stop.set()
        self.seq, self.last_reply = req.seq, reply
        return reply

    def chunk(self, sample: Sample) -> bytes:
        """A piece of the held checkpoint (any thread: reads one immutable pair)."""
        try:
            req: ChunkRequest = decode(sample.payload, ChunkRequest)
        except DecodeError as err:
            self.bad += 1
            return encode(ErrorReply(-1, f"bad request: {err}"))
        held = self.held
        if held is None or held[0] != req.seq:
            return encode(ErrorReply(req.seq, f"checkpoint {req.seq} is not held (holding "
                                     f"{held[0] if held else 'none'})"))
        data = held[1].get(req.file)
        if data is None or not 0 <= req.offset <= len(data):
            return encode(ErrorReply(req.seq, f"no file {req.file!r} with offset {req.offset} "
                                     f"in checkpoint {req.seq}"))
        return encode(ChunkReply(req.seq, req.file, req.offset, len(data),
                                 data[req.offset:req.offset + fleet_checkpoint.CHUNK]))

    def _work(self, req: CoordinatorRequest) -> bytes:
        if isinstance(req, DecideRequest):
            return encode(DecisionReply.of(req.seq, self.cs.decide(tuple(req.messages))))
        if isinstance(req, ReinforceRequest):
            self._reinforce(req.reward, req.frozen, req.discovery)
            return encode(AckReply(req.seq))
        if isinstance(req, ReinforceDecideRequest):  # as a reinforce, then a decide
            self._reinforce(req.reward, req.frozen, req.discovery)
            return encode(DecisionReply.of(req.seq, self.cs.decide(tuple(req.messages))))
        if isinstance(req, HashRequest):
            return encode(HashReply(req.seq, self.cs.population().sha256()))
        if isinstance(req, CheckpointRequest):
            cycle = fleet_checkpoint.write_cs_checkpoint(self.cs, req.seq,
                                                         self._folder(req.folder))
            return encode(CheckpointReply(req.seq, cycle))
        if isinstance(req, HoldCheckpointRequest):
            self.held = None  # one copy at a time: a big population is held only once
            cycle, files = fleet_checkpoint.cs_checkpoint_files(self.cs, req.seq)
            self.held = (req.seq, files)
            return encode(HeldCheckpointReply(req.seq, cycle, fleet_checkpoint.file_list(files)))
        assert isinstance(req, StopRequest)
        self.stop.set()
        return encode(AckReply(req.seq))

    def _reinforce(self, reward: float, frozen: bool, discovery: bool) -> None:
        """A reinforcement, then what runs between two cycles: telemetry (never fatal)."""
        self.cs.frozen = frozen
        self.cs.discovery = discovery
        self.cs.reinforce(reward)
        if self.after_cycle is not None and not self.stop.is_set():
            with contextlib.suppress(Exception):  # telemetry must never stop a run
                self.after_cycle()

    def _folder(self, folder: str) -> str:
        """A `CheckpointRequest`'s folder: inside the checkpoint root if relative."""
        path = Path(folder)
        if path.is_absolute() or self.checkpoint_root is None:
            return folder
        if ".." in path.parts:
            raise ValueError(f"checkpoint folder {folder!r} leaves the checkpoint root")
        return str(self.checkpoint_root / path)


def _exit_now(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def coordinated_cs(transport: Transport, keys: FleetKeys, topology: Topology, params: ICSParams,
                   seed: int, partitions: int, hold_slice: bool, restore: str | Path | None,
                   startup_timeout: float
                   ) -> tuple[ClassifierSystem, fleet_checkpoint.CSCheckpoint | None]:
    """The classifier system a coordinator serves, over its running workers (waits for
    them), from the seed or from the checkpoint folder ``restore`` (returned too, read and
    checked); with ``hold_slice`` it holds partition 0 itself (the checkpoint's ``slice-0``
    when restoring).  Both ``alecsys coordinator`` and a coordinator inside the launcher
    build it here.  Closing it stops the workers."""
    restored = None if restore is None else \
        fleet_checkpoint.read_cs_checkpoint(str(restore), params, seed, partitions)
    local: CFSlice | None = None
    if hold_slice:
        local = coordinator_partition(params, seed, partitions, None if restore is None
                                      else Path(restore) / ckfolder.slice_name(0))
    backend = DistributedBackend(transport, keys, topology, params,
                                 startup_timeout=startup_timeout, local=local)
    try:
        cs = ClassifierSystem(params, seed, backend, None if restored is None else restored.state)
    except BaseException:
        backend.close()
        raise
    if restored is not None:
        cs.frozen = restored.frozen
    return cs, restored


def workers_up(cs: ClassifierSystem) -> set[int]:
    """The topology indices of the coordinator's workers that run (for its telemetry)."""
    return {w.worker for w in cs.stats().load.workers if w.alive}


def run_coordinator(cfg: CoordinatorConfig) -> int:
    from alecsys_net.net.session import fleet_zenoh_config
    from alecsys_net.net.zenoh import ZenohTransport

    stop = threading.Event()
    signal.signal(signal.SIGTERM, _exit_now)  # during start-up: the with-blocks clean up
    signal.signal(signal.SIGINT, _exit_now)
    why = "?"
    # One session: it listens for the launcher and the environment and connects to the
    # workers (which the launcher started); peers do not relay, so neither side sees the other.
    zcfg = fleet_zenoh_config((cfg.listen,), tuple(cfg.workers_at), cfg.low_latency,
                              receive=cfg.receive)
    with ZenohTransport(zcfg) as transport:
        cs, restored = coordinated_cs(transport, FleetKeys(cfg.run, cfg.cs),
                                      Topology.parse(cfg.topology, len(cfg.workers_at)),
                                      cfg.params, cfg.seed, cfg.partitions, cfg.hold_slice,
                                      cfg.restore, cfg.startup_timeout)
        stop_on_signals(stop)
        try:
            publisher = TelemetryPublisher(transport, cfg.run, cs_status_key(cfg.run, cfg.cs))
            telemetry = CoordinatorTelemetry(cfg.run, cfg.cs, cs, publisher,
                                             alive=lambda: workers_up(cs))
            service = CoordinatorService(cs, stop, telemetry.after_cycle)
            if cfg.checkpoint_root is not None:
                service.checkpoint_root = Path(cfg.checkpoint_root)
            if restored is not None:
                service.resume_at(restored)
            server = transport.serve(keys.cs_call(cfg.run, cfg.cs), service.handle)
            chunks = transport.serve(keys.cs_checkpoint(cfg.run, cfg.cs), service.chunk)
            token = transport.declare_liveliness(keys.cs_ready(cfg.run, cfg.cs))
            try:
                why = wait_while_launcher_lives(transport, keys.launcher(cfg.run), stop,
                                                cfg.startup_timeout)
            finally:
                token.close()
                chunks.close()
                server.close()
                publisher.close()
        finally:
            cs.close()
    print(f"coordinator {cfg.cs}: {why}", file=sys.stderr, flush=True)
    return 0 if why in ("stopped", "launcher gone") else 1

