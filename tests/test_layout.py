"""The hot messages' fixed binary layout (alecsys_net/fleet/layout.py): bit-exact round
trips to the same Python types as the codec, the codec as fallback for values beyond the
layout, and a named one-line DecodeError for every kind of bad payload."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alecsys_net.fleet import layout
from alecsys_net.fleet.layout import LAYOUT_VERSION, decode_fleet, encode_fleet
from alecsys_net.fleet.wire import DOWN_TYPES, UP_TYPES, CycleMsg, NominationsMsg, ProbeMsg, UpMsg
from alecsys_net.ics.exchange import (
    NO_CHILDREN,
    Candidate,
    Children,
    ChildSpec,
    Credit,
    CycleDown,
    CycleUp,
    Nominations,
    SliceStats,
    Weakest,
)
from alecsys_net.ics.notation import Rule
from alecsys_net.net.codec import DecodeError, decode, encode

I64 = st.integers(-(2**63), 2**63 - 1)
U64 = st.integers(0, 2**64 - 1)
F64 = st.floats(allow_nan=False)
RULES = st.builds(Rule, U64, U64, U64, U64, U64)
CHILD_SPECS = st.builds(ChildSpec, I64, I64, RULES, RULES, I64, st.booleans(), st.booleans(),
                        F64, I64, I64)


@st.composite
def credits(draw: st.DrawFn) -> Credit | None:
    if draw(st.booleans()):
        return None
    n = draw(st.integers(0, 6))
    return Credit(draw(I64), draw(st.lists(I64, min_size=n, max_size=n)),
                  draw(st.lists(F64, min_size=n, max_size=n)),
                  draw(st.lists(st.booleans(), min_size=n, max_size=n)))


CHILDREN = st.lists(CHILD_SPECS, max_size=3).map(Children.of)
CYCLES = st.builds(CycleMsg, I64, st.builds(CycleDown, I64, st.lists(U64, max_size=5).map(tuple),
                                            credits(), CHILDREN))
CANDIDATES = st.builds(Candidate, F64, I64, F64, I64, U64)
UPS = st.builds(UpMsg, I64, st.builds(CycleUp, I64, st.lists(CANDIDATES, max_size=4),
                                      st.builds(SliceStats, I64, I64, I64),
                                      st.none() | st.builds(Weakest, F64, I64)),
                I64, st.lists(st.tuples(I64, I64), max_size=4), I64)


@st.composite
def nominations_msgs(draw: st.DrawFn) -> NominationsMsg:
    n, w = draw(st.integers(0, 6)), draw(st.integers(0, 4))

    def array(values: Any, count: int, dtype: Any) -> np.ndarray:
        return np.array(draw(st.lists(values, min_size=count, max_size=count)), dtype=dtype)

    nominations = Nominations(
        array(I64, n, np.int64), array(F64, n, np.float64), array(F64, n, np.float64),
        array(RULES, n, np.uint64).reshape(n, 5), array(I64, w, np.int64),
        array(F64, w, np.float64), draw(I64), draw(I64), draw(F64), draw(I64),
        draw(st.none() | RULES), draw(F64))
    return NominationsMsg(draw(I64), nominations, draw(I64))


def same(a: Any, b: Any) -> None:
    """Equal, of the same types all the way down (floats compared by their bits)."""
    assert type(a) is type(b), (a, b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    elif isinstance(a, float):
        assert struct.pack("<d", a) == struct.pack("<d", b)
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            same(x, y)
    elif hasattr(a, "__dataclass_fields__"):
        for name in a.__dataclass_fields__:
            same(getattr(a, name), getattr(b, name))
    else:
        assert a == b


@settings(max_examples=200, deadline=None)
@given(CYCLES)
def test_cycle_messages_round_trip_to_the_codecs_values(msg: CycleMsg) -> None:
    data = encode_fleet(msg)
    assert data[0] == layout.MAGIC
    got = decode_fleet(data, DOWN_TYPES)
    same(got, msg)
    same(got, decode(encode(msg), CycleMsg))


@settings(max_examples=200, deadline=None)
@given(UPS)
def test_up_messages_round_trip_to_the_codecs_values(msg: UpMsg) -> None:
    data = encode_fleet(msg)
    assert data[0] == layout.MAGIC
    same(decode_fleet(data, UP_TYPES), msg)
    same(decode_fleet(data, UP_TYPES), decode(encode(msg), UpMsg))


@settings(max_examples=200, deadline=None)
@given(nominations_msgs())
def test_nominations_round_trip_to_the_codecs_values(msg: NominationsMsg) -> None:
    data = encode_fleet(msg)
    assert data[0] == layout.MAGIC
    same(decode_fleet(data, UP_TYPES), msg)
    same(decode_fleet(data, UP_TYPES), decode(encode(msg), NominationsMsg))


def _narrowest(top: int) -> int:
    return next(w for w in (1, 2, 4, 8) if top < 1 << (8 * w))


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([1, 6, 8, 9, 16, 17, 32, 33, 64]), st.data())
def test_rule_masks_travel_in_the_narrowest_width(bits: int, data: st.DataObject) -> None:
    """Children's parents and nominated parents' rules take 1, 2, 4 or 8 bytes a mask,
    whichever holds the message's largest, and come back as the same u64 values."""
    masks = st.integers(0, 2**bits - 1)
    rules = st.builds(Rule, masks, masks, masks, masks, masks)
    specs = data.draw(st.lists(st.builds(ChildSpec, I64, I64, rules, rules, I64, st.booleans(),
                                         st.booleans(), F64, I64, I64), min_size=1, max_size=4))
    children = Children.of(specs)
    cycle = CycleMsg(1, CycleDown(2, (3,), None, children))
    wire = encode_fleet(cycle)
    same(decode_fleet(wire, DOWN_TYPES), decode(encode(cycle), CycleMsg))
    width = _narrowest(int(np.concatenate([children.parent_a, children.parent_b]).max()))
    bare = encode_fleet(CycleMsg(1, CycleDown(2, (3,), None, NO_CHILDREN)))
    assert len(wire) == len(bare) + children.size * (layout.CHILD.itemsize + 10 * width)
    parent_rules = np.array([spec.parent_a for spec in specs], np.uint64)
    n = len(specs)
    nominations = NominationsMsg(4, Nominations(
        np.arange(n), np.zeros(n), np.ones(n), parent_rules, np.arange(1), np.zeros(1), 0, 0,
        0.0, 0, None, 0.0), 0)
    wire = encode_fleet(nominations)
    same(decode_fleet(wire, UP_TYPES), decode(encode(nominations), NominationsMsg))
    assert len(wire) == struct.calcsize("<BBBBqIIqqdqdq") + n * (24 + 5 * _narrowest(
        int(parent_rules.max()))) + 16


def test_float_bits_survive() -> None:
    odd = [-0.0, 5e-324, float("inf"), np.nextafter(1.0, 2.0).item(), float("nan")]
    msg = CycleMsg(1, CycleDown(2, (1,), Credit(1, [1] * 5, odd, [True] * 5), NO_CHILDREN))
    got = decode_fleet(encode_fleet(msg), DOWN_TYPES)
    assert got.down.credit is not None
    assert struct.pack("<5d", *got.down.credit.delta) == struct.pack("<5d", *odd)


@pytest.mark.parametrize("msg", [
    CycleMsg(1, CycleDown(2, (-1,), None, NO_CHILDREN)),            # a message below 0
    CycleMsg(1, CycleDown(2, (1,), Credit(1, [2**63], [0.5], [True]), NO_CHILDREN)),  # gid > int64
    UpMsg(1, CycleUp(2, [Candidate(1.0, 1, 1.0, 1, -1)], SliceStats(1, 1, 1)), 0, [], 0),
    UpMsg(1, CycleUp(2, [], SliceStats(2**63, 1, 1)), 0, [], 0),
    NominationsMsg(1, Nominations(np.zeros(0, np.int64), np.zeros(0), np.zeros(0),
                                  np.zeros((0, 5), np.uint64),
                                  np.zeros(0, np.int64), np.zeros(0), 2**63, 0, 0.0, -1, None,
                                  0.0), 0),  # a sum beyond int64
])
def test_values_beyond_the_layout_go_by_the_codec(msg: Any) -> None:
    data = encode_fleet(msg)
    assert data[0] != layout.MAGIC
    same(decode_fleet(data, (type(msg),)), msg)


def test_other_messages_and_the_codec_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    assert encode_fleet(ProbeMsg(3)) == encode(ProbeMsg(3))
    assert decode_fleet(encode(ProbeMsg(3)), DOWN_TYPES) == ProbeMsg(3)
    monkeypatch.setattr(layout, "FIXED", False)
    msg = CycleMsg(1, CycleDown(2, (1,), None, NO_CHILDREN))
    assert encode_fleet(msg) == encode(msg)


def test_a_codec_only_reader_refuses_the_layout_by_name() -> None:
    data = encode_fleet(CycleMsg(1, CycleDown(2, (1,), None, NO_CHILDREN)))
    with pytest.raises(DecodeError, match="malformed msgpack"):
        decode(data, DOWN_TYPES)


def _cycle_bytes() -> bytes:
    rule = Rule(1, 1, 0, 0, 1)
    return encode_fleet(CycleMsg(1, CycleDown(7, (5, 9), Credit(6, [1, 2], [0.5, -1.0],
                                                                [True, False]),
                                              Children.of([ChildSpec(3, 21, rule, rule, 2,
                                                                     False, True, 4.0, 1,
                                                                     0)]))))


def _up_bytes() -> bytes:
    return encode_fleet(UpMsg(1, CycleUp(7, [Candidate(1.0, 2, 0.5, 1, 9)],
                                         SliceStats(10, 3, 20)), 5, [(0, 5)], 0))


def _poke(data: bytes, at: int, value: int) -> bytes:
    return data[:at] + bytes([value]) + data[at + 1:]


def _nominations_bytes() -> bytes:
    rule = Rule(1, 1, 0, 0, 1)
    return encode_fleet(NominationsMsg(1, Nominations(
        np.array([4, 5]), np.array([-0.5, -0.7]), np.array([9.0, 8.0]),
        np.array([rule, rule], np.uint64),
        np.array([1]), np.array([0.1]), 10, 2, 3.0, 4, rule, 9.0), 0))


CYCLE, UP, NOMINATIONS = _cycle_bytes(), _up_bytes(), _nominations_bytes()
HEAD = struct.calcsize("<BBBBqqqIII")
WINNER = HEAD + 8 * 2 + 16 * 2  # the first credit.winner byte
SECOND = len(CYCLE) - 10 - layout.CHILD.itemsize + 3 * 8  # its flag "second" (1-byte masks)


@pytest.mark.parametrize("data, types, message", [
    (CYCLE[:3], DOWN_TYPES, r"fixed layout: payload of 3 bytes is shorter than its 4-byte"),
    (CYCLE[:-1], DOWN_TYPES, r"^CycleMsg \(fixed layout v3\): payload has \d+ bytes, its "
                             r"header needs \d+$"),
    (CYCLE + b"\0", DOWN_TYPES, r"payload has \d+ bytes, its header needs"),
    (CYCLE[:20], DOWN_TYPES, r"payload has 20 bytes, its header needs 40"),
    (UP[:-3], UP_TYPES, r"^UpMsg \(fixed layout v3\): payload has"),
    (_poke(CYCLE, 2, LAYOUT_VERSION + 1), DOWN_TYPES,
     r"layout version mismatch: got 4, expected 3"),
    (_poke(CYCLE, 1, 9), DOWN_TYPES, r"unknown message kind 9"),
    (UP, DOWN_TYPES, r"expected CycleMsg or .*, got UpMsg \(fixed layout\)"),
    (CYCLE, UP_TYPES, r"expected UpMsg or .*, got CycleMsg \(fixed layout\)"),
    (_poke(CYCLE, 3, 0x81), DOWN_TYPES, r"unknown flags 0x81"),
    (_poke(CYCLE, 3, 0), DOWN_TYPES, r"credit fields set without the credit flag"),
    (_poke(UP, 3, 4), UP_TYPES, r"unknown flags 0x04"),
    (_poke(UP, 3, 1), UP_TYPES, r"payload has \d+ bytes, its header needs"),  # no weakest
    (NOMINATIONS[:-8], UP_TYPES, r"^NominationsMsg \(fixed layout v3\): payload has"),
    (_poke(NOMINATIONS, 3, 0), UP_TYPES, r"payload has \d+ bytes, its header needs"),
    (_poke(NOMINATIONS, 3, 8), UP_TYPES, r"unknown flags 0x08"),
    (_poke(NOMINATIONS, 3, 1 | 2 << 1), UP_TYPES, r"payload has \d+ bytes, its header"),
    (NOMINATIONS, DOWN_TYPES, r"got NominationsMsg \(fixed layout\)"),
    (_poke(CYCLE, WINNER, 2), DOWN_TYPES, r"credit.winner holds bytes other than 0 and 1"),
    (_poke(CYCLE, SECOND, 7), DOWN_TYPES,
     r"children.second holds bytes other than 0 and 1"),
])
def test_bad_payloads_are_named_one_line_errors(data: bytes, types: tuple[type, ...],
                                                message: str) -> None:
    with pytest.raises(DecodeError, match=message) as err:
        decode_fleet(data, types)
    assert "\n" not in str(err.value)
