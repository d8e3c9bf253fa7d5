"""Hostile input: every decoder, fed random and mutated input, raises only its documented
error type, with a message that names what was wrong, and never hangs.

Each property runs twice: a few hundred examples in the normal suite, and 10,000 under
``-m slow`` (the counts are asserted, so a silently shrunken run fails).
"""

from __future__ import annotations

import dataclasses
import signal
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import alecsys_net.deploy.messages
import alecsys_net.world.messages  # noqa: F401  (registers the world's messages)
from alecsys_net.deploy.fleet_checkpoint import UnitMark
from alecsys_net.errors import ConfigError, PopulationFileError
from alecsys_net.experiments.spec import parse_experiment
from alecsys_net.fleet import layout, wire
from alecsys_net.fleet.recovery import decode_checkpoint_doc
from alecsys_net.ics.exchange import (
    NO_CHILDREN,
    Candidate,
    Children,
    ChildSpec,
    Credit,
    CycleDown,
    CycleUp,
    NominateRequest,
    Nominations,
    SliceStats,
    Weakest,
)
from alecsys_net.ics.genetic import nominate
from alecsys_net.ics.inprocess import in_process_cs
from alecsys_net.ics.multiplexer import mux_params
from alecsys_net.ics.notation import Rule
from alecsys_net.ics.population import random_population
from alecsys_net.net import codec
from alecsys_net.net.codec import DecodeError, decode, encode
from alecsys_net.store import document
from alecsys_net.store.persist import (
    PopulationBody,
    SavedState,
    load_checkpoint,
    load_population,
    save_checkpoint,
)

FAST = 200
SLOW = 10_000
HANG_S = 5.0
COUNTS: Counter[str] = Counter()

# --- the decoders' inputs ------------------------------------------------------------------
ALL_TYPES = tuple(codec.registered().values())
_PARAMS = mux_params(2, population=20)
_POP = random_population(_PARAMS, 1, np.arange(20, dtype=np.int64))


def _valid_messages() -> list[bytes]:
    """Real encodings of the engine's messages: mutated, they are the nastiest input."""
    rule = Rule(1, 1, 0, 0, 1)
    down = CycleDown(7, (5, 9), Credit(6, [1, 2], [0.5, -1.0], [True, False]),
                     Children.of([ChildSpec(3, 21, rule, rule, 2, False, True, 4.0, 1, 0)]))
    msgs: list[Any] = [wire.CycleMsg(1, down), wire.ProbeMsg(2),
                       wire.GatherMsg(3, 100), wire.CheckpointMsg(4, 7, 100),
                       wire.RollbackMsg(5, 7), wire.AckMsg(5, 1, 7, 20, ""),
                       wire.StopMsg("close"), wire.ErrorMsg(6, 0, "boom"),
                       wire.ProbeReplyMsg(2, 4),
                       wire.UpMsg(1, CycleUp(7, [Candidate(1.0, 2, 0.5, 1, 9)],
                                             SliceStats(10, 3, 20)), 5, [(0, 5)], 0),
                       wire.NominateMsg(8, NominateRequest(7, down.credit, 4, 4)),
                       wire.NominationsMsg(8, nominate(_POP, 1, 7, 4, 4), 0)]
    msgs += wire.population_to_wire(9, 0, _POP, 8)
    return [encode(m) for m in msgs]


VALID = _valid_messages()


def _fixed_layout_messages() -> list[bytes]:
    """The messages of the fixed binary layout (alecsys_net/fleet/layout.py)."""
    rule = Rule(1, 1, 0, 0, 1)
    down = CycleDown(7, (5, 9), Credit(6, [1, 2], [0.5, -1.0], [True, False]),
                     Children.of([ChildSpec(3, 21, rule, rule, 2, False, True, 4.0, 1, 0)]))
    msgs: list[Any] = [wire.CycleMsg(1, down),
                       wire.CycleMsg(2, CycleDown(8, (1,), None, NO_CHILDREN)),
                       wire.UpMsg(1, CycleUp(7, [Candidate(1.0, 2, 0.5, 1, 9)],
                                             SliceStats(10, 3, 20), Weakest(2.5, 4)), 5,
                                  [(0, 5)], 0),
                       wire.NominationsMsg(1, Nominations(
                           np.array([4, 5]), np.array([-0.5, -0.7]), np.array([9.0, 8.0]),
                           np.array([rule, rule], np.uint64), np.array([1]), np.array([0.1]),
                           10, 2, 3.0, 4, rule, 9.0), 0)]
    out = [layout.encode_fleet(m) for m in msgs]
    assert all(b[0] == layout.MAGIC for b in out)
    return out


FIXED_VALID = _fixed_layout_messages()
_MSGPACK_LEAF = (st.none() | st.booleans() | st.integers(-(2**70), 2**70)
                 | st.floats(allow_nan=True) | st.text(max_size=20) | st.binary(max_size=64))
MSGPACK_VALUE = st.recursive(
    _MSGPACK_LEAF,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner,
                                                                  max_size=5),
    max_leaves=20)


def _packable(v: Any) -> Any:
    """Integers outside msgpack's 64-bit range become floats (so every value packs)."""
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, int) and not -(2**63) <= v < 2**64:
        return float(v)
    if isinstance(v, list):
        return [_packable(x) for x in v]
    if isinstance(v, dict):
        return {k: _packable(x) for k, x in v.items()}
    return v


@st.composite
def envelopes(draw: st.DrawFn) -> bytes:
    """A well-formed envelope for a registered message with the right field names and random
    values (or a random version / extra field now and then)."""
    cls = draw(st.sampled_from(ALL_TYPES))
    names = [f.name for f in dataclasses.fields(cls)]
    body = {n: draw(MSGPACK_VALUE) for n in names if draw(st.integers(0, 9)) > 0}
    if draw(st.booleans()):
        body[draw(st.text(max_size=8))] = draw(MSGPACK_VALUE)
    version = draw(st.sampled_from([1, 1, 1, 0, 2, -1, "1", None]))
    return bytes(msgpack.packb(_packable({"v": version, "t": codec.tag_of(cls), "d": body}),
                               use_bin_type=True))


@st.composite
def mutated(draw: st.DrawFn, valid: list[bytes]) -> bytes:
    """A valid payload with bytes flipped, inserted, deleted or the tail cut."""
    data = bytearray(draw(st.sampled_from(valid)))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.integers(0, 3))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == 0 and data:
            data[pos] = draw(st.integers(0, 255))
        elif op == 1:
            data.insert(pos, draw(st.integers(0, 255)))
        elif op == 2 and data:
            del data[pos]
        else:
            del data[pos:]
    return bytes(data)


# --- the harness ---------------------------------------------------------------------------
class Hang(Exception):
    pass


@contextmanager
def no_hang(seconds: float = HANG_S) -> Iterator[None]:
    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"decoder still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def rejects_cleanly(name: str, errors: tuple[type[Exception], ...],
                    call: Callable[[], object]) -> None:
    """``call`` returns or raises one of ``errors`` with a message that says something."""
    with no_hang():
        try:
            call()
        except errors as err:
            text = str(err)
            assert len(text) >= 8 and not text.isspace(), f"{name}: vague rejection {text!r}"


def properties(name: str, strategy: st.SearchStrategy[Any],
               check: Callable[[Any], None]) -> tuple[Callable[[], None], Callable[[], None]]:
    """The fast test (normal suite) and the 10,000-example one (slow) of one property."""
    common = dict(deadline=None, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

    def counted(x: Any) -> None:
        COUNTS[name] += 1
        check(x)

    @settings(max_examples=FAST, **common)  # type: ignore[arg-type]
    @given(strategy)
    def fast(x: Any) -> None:
        counted(x)

    @settings(max_examples=SLOW, **common)  # type: ignore[arg-type]
    @given(strategy)
    def slow_run(x: Any) -> None:
        counted(x)

    @pytest.mark.slow
    def slow() -> None:
        before = COUNTS[name]
        slow_run()
        ran = COUNTS[name] - before
        print(f"{name}: {ran} inputs")
        assert ran >= SLOW, f"{name}: only {ran} inputs"

    return fast, slow


# --- codec ---------------------------------------------------------------------------------
def _decode(data: bytes) -> None:
    rejects_cleanly("codec", (DecodeError,), lambda: decode(data, ALL_TYPES))
    rejects_cleanly("codec", (DecodeError,), lambda: decode(data, wire.DOWN_TYPES))


test_codec_random_bytes, test_codec_random_bytes_slow = properties(
    "codec", st.binary(max_size=600), _decode)
test_codec_envelopes, test_codec_envelopes_slow = properties("codec", envelopes(), _decode)
test_codec_mutated, test_codec_mutated_slow = properties("codec", mutated(VALID), _decode)


# --- the hot messages' fixed layout --------------------------------------------------------
def _decode_fixed(data: bytes) -> None:
    for types in (wire.DOWN_TYPES, wire.UP_TYPES):
        rejects_cleanly("layout", (DecodeError,),
                        lambda t=types: layout.decode_fleet(data, t))  # type: ignore[misc]


test_layout_random_bytes, test_layout_random_bytes_slow = properties(
    "layout", st.binary(max_size=300).map(lambda b: b"\xc1" + b), _decode_fixed)
test_layout_mutated, test_layout_mutated_slow = properties(
    "layout", mutated(FIXED_VALID), _decode_fixed)


def population_to_dict(pop: Any) -> dict[str, Any]:
    """A population as a file's map holds it."""
    return dataclasses.asdict(PopulationBody.of(pop))


def population_from_dict(doc: Any, where: str) -> Any:
    return document.from_plain(doc, PopulationBody, where).to_population(where)


def state_from_dict(doc: Any, where: str) -> Any:
    return document.from_plain(doc, SavedState, where).restore()


def test_population_with_nan_strength_is_refused() -> None:
    doc = population_to_dict(_POP)
    strength = np.frombuffer(doc["arrays"]["strength"]).copy()
    strength[3] = np.nan
    doc["arrays"]["strength"] = strength.tobytes()
    with pytest.raises(PopulationFileError, match="array strength holds NaN or infinite"):
        population_from_dict(doc, "x")


def test_codec_refuses_oversized_payloads() -> None:
    big = encode(wire.ErrorMsg(1, 0, "x" * 5000))
    with pytest.raises(DecodeError, match=r"payload of \d+ bytes exceeds the limit of 4096"):
        decode(big, wire.ErrorMsg, max_size=4096)
    assert decode(big, wire.ErrorMsg).error == "x" * 5000


def test_codec_schema_version_mismatch_is_named() -> None:
    raw = msgpack.unpackb(encode(wire.RollbackMsg(5, 7)))
    got, expected = wire.WIRE_VERSION + 1, wire.WIRE_VERSION
    raw["v"] = got
    with pytest.raises(DecodeError, match=rf"RollbackMsg .*schema version mismatch: got {got}, "
                                          rf"expected {expected}"):
        decode(msgpack.packb(raw), wire.RollbackMsg)


# --- persist: population files, in-process checkpoints, coordinator state -----------------
@contextmanager
def scratch() -> Iterator[Path]:
    """A temporary folder for one input, removed after it (the suite leaves none)."""
    with tempfile.TemporaryDirectory(prefix="alecsys-fuzz-") as tmp:
        yield Path(tmp)


_POP_FILE = msgpack.packb({"format": "alecsys-population", "version": 1,
                           "population": population_to_dict(_POP)}, use_bin_type=True)


def _checkpoint_bytes() -> bytes:
    cs = in_process_cs(_PARAMS, 1, partitions=2)
    with scratch() as tmp:
        save_checkpoint(tmp / "valid-checkpoint.msgpack", cs)
        return (tmp / "valid-checkpoint.msgpack").read_bytes()


_CKPT_FILE = _checkpoint_bytes()


def _load_files(data: bytes) -> None:
    with scratch() as tmp:
        path = tmp / "fuzzed.msgpack"
        path.write_bytes(data)
        rejects_cleanly("persist", (PopulationFileError,), lambda: load_population(path))
        rejects_cleanly("persist", (PopulationFileError,), lambda: load_checkpoint(path))


@st.composite
def population_docs(draw: st.DrawFn) -> Any:
    """Population maps with the right shape and wrong details."""
    arrays = {name: draw(st.binary(max_size=200)) if draw(st.integers(0, 5)) else
              draw(MSGPACK_VALUE) for name in population_to_dict(_POP)["arrays"]}
    if draw(st.booleans()):
        arrays.pop(draw(st.sampled_from(sorted(arrays))))
    return {"k": draw(st.integers(-3, 70) | MSGPACK_VALUE), "n": draw(st.integers(-2, 30)),
            "arrays": arrays}


def _population_doc(doc: Any) -> None:
    rejects_cleanly("persist", (PopulationFileError,),
                    lambda: population_from_dict(doc, "fuzz"))
    rejects_cleanly("persist", (PopulationFileError,), lambda: state_from_dict(doc, "fuzz"))


test_persist_files, test_persist_files_slow = properties(
    "persist", mutated([_POP_FILE, _CKPT_FILE]) | st.binary(max_size=300), _load_files)
test_persist_docs, test_persist_docs_slow = properties(
    "persist", population_docs() | MSGPACK_VALUE, _population_doc)


# --- recovery checkpoints -----------------------------------------------------------------
_RECOVERY_DOC = msgpack.packb({
    "format": "alecsys-recovery-checkpoint", "version": 1, "cycle": 2, "seed": 1, "workers": 2,
    "params": dataclasses.asdict(_PARAMS), "task": {}, "record": b"\x01\x00",
    "coordinator": {"cycle": 2, "next_gid": 20, "carried": [], "energy_history": [],
                    "ga_rounds": 0, "mutespec_rounds": 0, "cover_rounds": 0,
                    "last_ga_cycle": -1}}, use_bin_type=True)


def test_recovery_document_is_valid() -> None:
    assert decode_checkpoint_doc(_RECOVERY_DOC, "x").cycle == 2


def _recovery(data: bytes) -> None:
    rejects_cleanly("recovery", (PopulationFileError,),
                    lambda: decode_checkpoint_doc(data, "fuzz"))


test_recovery_docs, test_recovery_docs_slow = properties(
    "recovery", mutated([_RECOVERY_DOC]) | st.binary(max_size=300), _recovery)


# --- experiment YAML ----------------------------------------------------------------------
_DEMO = (Path(__file__).parents[1] / "alecsys_net/experiments/builtin/demo.yaml").read_text()
_YAML_CHARS = st.sampled_from([*":-[]{},#&*!|>'\"%@` \n\tabcxyz019.", "name", "configs",
                               "phases", "cycles", "architecture", "play-cs", "true", "~"])


@st.composite
def edited_text(draw: st.DrawFn, base: str, chars: st.SearchStrategy[str]) -> str:
    """``base`` with one to four characters replaced or deleted, or its tail cut."""
    text = list(base)
    for _ in range(draw(st.integers(1, 4))):
        if not text:
            break
        pos = draw(st.integers(0, len(text) - 1))
        op = draw(st.integers(0, 2))
        if op == 0:
            text[pos] = draw(chars)
        elif op == 1:
            del text[pos]
        else:
            del text[pos:]
    return "".join(text)


@st.composite
def yaml_texts(draw: st.DrawFn) -> str:
    if draw(st.booleans()):
        return "".join(draw(st.lists(_YAML_CHARS, max_size=60)))
    return draw(edited_text(_DEMO, _YAML_CHARS))


def _yaml(text: str) -> None:
    rejects_cleanly("yaml", (ConfigError,), lambda: parse_experiment(text, "fuzz.yaml"))


test_yaml, test_yaml_slow = properties("yaml", yaml_texts() | st.text(max_size=200), _yaml)


# --- fleet files: the topology YAML, the launcher's checkpoint folder ---------------------
_EXAMPLES = Path(__file__).parents[1] / "deploy/examples"
_FLEET = (_EXAMPLES / "switch-modular.yaml").read_text()
_ROBOT_FLEET = (_EXAMPLES / "robot-bench.yaml").read_text()
_FLEET_CHARS = st.sampled_from([*":-[]{},#&*!|>'\"%@` \n\tabcxyz019.", "run", "schedule",
                                "classifier_systems", "workers", "topology", "tree:2",
                                "checkpoint", "zenoh", "auth", "tls", "hosts", "~",
                                "robot-bridge", "port", "bench", "trainer", "lesion"])


def _fleet(text: str) -> None:
    from alecsys_net.deploy.schema import parse_fleet

    rejects_cleanly("fleet-yaml", (ConfigError,), lambda: parse_fleet(text, "fuzz.yaml"))


test_fleet_yaml, test_fleet_yaml_slow = properties(
    "fleet-yaml", edited_text(_FLEET, _FLEET_CHARS) | edited_text(_ROBOT_FLEET, _FLEET_CHARS)
    | st.text(max_size=200), _fleet)


def _manifest_bytes() -> bytes:
    from alecsys_net.deploy.fleet_checkpoint import FleetStore, Manifest, UnitMark

    fields: dict[str, Any] = {f: 3 for f in UnitMark.__dataclass_fields__}
    with scratch() as tmp:
        store = FleetStore(tmp / "fleet-valid")
        store.write_manifest(Manifest(pids=[11, 12], run="r",
                                      units={"cs.global": UnitMark(**fields)}))
        return (tmp / "fleet-valid" / "manifest.msgpack").read_bytes()


_MANIFEST = _manifest_bytes()


def _read_manifest(data: bytes) -> None:
    from alecsys_net.deploy.fleet_checkpoint import FleetStore

    with scratch() as tmp:
        store = FleetStore(tmp / "fleet-fuzz")
        (tmp / "fleet-fuzz" / "manifest.msgpack").write_bytes(data)
        store.read_manifest()


def _manifest(data: bytes) -> None:
    rejects_cleanly("manifest", (PopulationFileError,), lambda: _read_manifest(data))


@st.composite
def manifest_docs(draw: st.DrawFn) -> bytes:
    """Manifests of the right format with fields of any type."""
    from alecsys_net.deploy.fleet_checkpoint import MANIFEST_FORMAT, UnitMark

    mark = {f: draw(MSGPACK_VALUE | st.integers(-2, 5)) for f in UnitMark.__dataclass_fields__
            if draw(st.integers(0, 9))}
    doc = {"format": MANIFEST_FORMAT, "version": 1, "run": draw(MSGPACK_VALUE),
           "pids": draw(st.lists(MSGPACK_VALUE | st.integers(), max_size=3) | MSGPACK_VALUE),
           "units": {"cs.global": mark} if draw(st.booleans()) else draw(MSGPACK_VALUE)}
    return bytes(msgpack.packb(_packable(doc), use_bin_type=True))


@pytest.mark.parametrize("change, message", [
    ({"pids": ["x"]}, r"pids\[0\]: expected int, got str"),  # was a ValueError
    ({"units": {"cs.a": {"journal": -1, "cycle": 0, "folder": None, "state": None,
                         "config": None}}}, "journal must be int >= 0, got -1"),
    ({"units": {"cs.a": {"journal": 0, "cycle": 0, "folder": 7, "state": None,
                         "config": None}}}, r"units\['cs.a'\]\.folder: expected str, got int"),
])
def test_bad_manifest_fields_are_named(change: dict[str, Any], message: str) -> None:
    from alecsys_net.deploy.fleet_checkpoint import MANIFEST_FORMAT

    doc = {"format": MANIFEST_FORMAT, "version": 1, "run": "r", "pids": [], "units": {}}
    with pytest.raises(PopulationFileError, match=message):
        _read_manifest(msgpack.packb({**doc, **change}, use_bin_type=True))


@pytest.mark.parametrize("name", sorted(f.name for f in dataclasses.fields(UnitMark)))
def test_manifest_checks_every_unit_field(name: str) -> None:
    """Every field of a unit's mark is typed: a list where it is not allowed is refused,
    naming the field."""
    from alecsys_net.deploy.fleet_checkpoint import MANIFEST_FORMAT

    doc = {"format": MANIFEST_FORMAT, "version": 1, "run": "r", "pids": [],
           "units": {"cs.a": {name: [1]}}}
    with pytest.raises(PopulationFileError, match=rf"units\['cs.a'\]\.{name}: expected"):
        _read_manifest(msgpack.packb(doc, use_bin_type=True))


test_fleet_manifest, test_fleet_manifest_slow = properties(
    "manifest", mutated([_MANIFEST]) | manifest_docs() | st.binary(max_size=300), _manifest)


# --- robot serial frames (robot_bridge/protocol.py, when present) -------------------------
try:
    from alecsys_net.robot_bridge import protocol as robot
except ImportError:  # pragma: no cover - robot_bridge is another engineer's work in progress
    robot = None  # type: ignore[assignment]

if robot is not None:
    _FRAMES = [robot.cobs_encode(robot.encode_packet(robot.Packet(robot.MsgType.MOTOR, 7,
                                                                  bytes([5]))))]

    def _frame(data: bytes) -> None:
        def both() -> None:
            reader = robot.FrameReader()
            reader.feed(data + b"\x00")
            assert all(len(str(e)) > 5 for e in [reader.last_error] if e is not None)
            robot.decode_frame(data)

        rejects_cleanly("robot", (robot.FrameError,), both)

    test_robot_frames, test_robot_frames_slow = properties(
        "robot", mutated(_FRAMES) | st.binary(max_size=120), _frame)


# --- files as bytes: YAML fleet and experiment files read from disk -----------------------
_YAML_FILES = [_DEMO.encode(), _FLEET.encode(), _ROBOT_FLEET.encode()]


def _yaml_file(data: bytes) -> None:
    """Arbitrary bytes (binary, non-UTF-8, flipped bits, cut) as a fleet or experiment file:
    a named ConfigError, never a UnicodeDecodeError."""
    from alecsys_net.deploy.schema import load_fleet
    from alecsys_net.experiments.spec import load_experiment

    with scratch() as tmp:
        path = tmp / "fuzzed.yaml"
        path.write_bytes(data)
        rejects_cleanly("yaml-bytes", (ConfigError,), lambda: load_fleet(path))
        rejects_cleanly("yaml-bytes", (ConfigError,), lambda: load_experiment(path))


test_yaml_bytes, test_yaml_bytes_slow = properties(
    "yaml-bytes", mutated(_YAML_FILES) | st.binary(max_size=300), _yaml_file)


def test_endless_and_huge_yaml_files_fail_fast() -> None:
    """The zero device is refused after 16 MiB + 1 bytes (it was read until the kernel
    killed the process); a file just over the cap too; both by name."""
    from alecsys_net.deploy.schema import load_fleet
    from alecsys_net.edge.files import MAX_TEXT

    with no_hang(), pytest.raises(ConfigError, match=r"/dev/zero: the fleet file is larger"):
        load_fleet("/dev/zero")
    with scratch() as tmp:
        (tmp / "big.yaml").write_bytes(b"#" * (MAX_TEXT + 1))
        with pytest.raises(ConfigError, match=r"big\.yaml: the fleet file is larger than 16 MiB"):
            load_fleet(tmp / "big.yaml")
        (tmp / "latin1.yaml").write_bytes("run: caf\xe9\n".encode("latin-1"))
        with pytest.raises(ConfigError, match=r"latin1\.yaml: the fleet file is not UTF-8"):
            load_fleet(tmp / "latin1.yaml")


# --- the view's websocket and telemetry feed ----------------------------------------------
def _websocket(data: bytes) -> None:
    """A browser's message (any text) and a telemetry sample (any bytes): ignored or taken,
    never an exception in the server."""
    from alecsys_net.telemetry.view.server import Hub, parse_control

    with no_hang():
        ctl = parse_control(data.decode("utf-8", errors="replace"))
        assert ctl is None or ctl["type"] in ("control", "ping")
        hub = Hub()
        hub.put_bytes(data)
        assert hub.received + hub.rejected <= 1


test_websocket, test_websocket_slow = properties(
    "websocket", st.binary(max_size=300) | st.text(max_size=200).map(str.encode)
    | mutated([b'{"type": "control", "speed": 2, "paused": true}']), _websocket)


def _recording(data: bytes) -> None:
    """A telemetry recording (`alecsys view --replay`) of any bytes: damaged lines skipped."""
    from alecsys_net.telemetry.sinks import read_recording

    with scratch() as tmp, no_hang():
        (tmp / "telemetry.jsonl").write_bytes(data)
        assert all(s is not None for s in read_recording(tmp / "telemetry.jsonl"))


test_recording, test_recording_slow = properties(
    "recording", st.binary(max_size=300) | mutated([b'{"run": "r", "cycle": 3}\n\xff\n']),
    _recording)
