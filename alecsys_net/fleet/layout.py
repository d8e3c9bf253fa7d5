"""The fixed binary layout of the hot messages: `CycleMsg` down and `UpMsg` up, and the GA's
`NominationsMsg`.

Every cycle sends one CycleMsg and one UpMsg per worker, so their encoding is on the critical
path of every cycle (issue 17); a GA round at 10^6 rules nominates 200,000 parents, whose rules
the codec validated one integer at a time (seconds per round).  Instead of the general codec's
msgpack envelope and per-field validators they travel as a header `struct` followed by packed
little-endian arrays: decoding is a struct unpack, a few `numpy.frombuffer` views and one
``tolist`` per array.  Every other fleet message (gathers, probes, control) keeps the general
codec.

A fixed-layout payload starts with the byte 0xC1, which msgpack never uses, so it cannot be
mistaken for a codec envelope (and a fleet that speaks only the codec refuses it as malformed
msgpack), then the message kind and the layout's version byte.  On receipt everything is
checked before it is used: magic, kind (against the kinds the reader accepts), version,
flags, that the payload holds exactly the bytes the header's counts need, and that bool bytes
are 0 or 1.  A failure is a `DecodeError` with one line naming the message and what is wrong
(``CycleMsg (fixed layout v2): payload has 50 bytes, its header needs 58``), never another
exception.

Values the layout cannot hold (an int beyond 64 bits) make the encoder fall back to the codec
for that one message, so no run depends on the layout's ranges.  Decoded values are the same
Python types the codec yields (ints, floats, bools, tuples, the exchange NamedTuples), and
floats travel as their float64 bits, so a run is the same bit for bit whichever way its
messages went.

    kind 1, CycleMsg:  header  <BBBB qqq III   magic kind version flags(bit 0: credit,
                                              bits 1-2: rule width) seq cycle
                                              credit_cycle, counts of messages, credit
                                              entries, children
                       messages u64[m], credit gid i64[c], delta f64[c], winner u8[c],
                       children CHILD[n] (a numpy record each, without the parents),
                       parent_a uW[n, 5], parent_b uW[n, 5]
    kind 2, UpMsg:     header  <BBBB qqqqqqq II  magic kind version flags(bit 0: weakest)
                                              seq cycle energy_fx active size
                                              compute_ns_max bad_payloads, counts of
                                              candidates and compute_ns_each pairs
                       candidates (f64 i64 f64 i64 u64)[n], compute_ns_each i64[e, 2],
                       with the flag: weakest (f64 i64)
    kind 3, NominationsMsg:  header  <BBBB qII qqdqdq  magic kind version flags(bit 0:
                                              max_variance_rule, bits 1-2: rule width)
                                              seq, counts of parents and
                                              weak rules, variance_sum_fx variance_count
                                              max_variance max_variance_gid
                                              max_variance_strength bad_payloads
                       parent_gid i64[n], parent_key f64[n], parent_strength f64[n],
                       parent_rules uW[n, 5], weak_gid i64[w], weak_strength f64[w],
                       with the flag: max_variance_rule u64[5]

uW: the rule masks in the narrowest of 1, 2, 4 or 8 bytes that holds every mask of the
message (`_RULE_WIDTHS`, by the code in flags bits 1-2).  A rule of k bits has masks below
2^k, so a GA round's 200,000 children of a k = 6 classifier system carry 10 bytes of parents
each instead of 80.

Version 2 added the UpMsg's weakest rule (`CycleUp.weakest`, a covering round without its
round trip) and the NominationsMsg; version 3 the narrow rule masks.
"""

from __future__ import annotations

import os
import struct
from typing import Any

import numpy as np

from alecsys_net.fleet.wire import CycleMsg, NominationsMsg, UpMsg
from alecsys_net.ics.exchange import (
    NO_CHILDREN,
    Candidate,
    Children,
    Credit,
    CycleDown,
    CycleUp,
    Nominations,
    SliceStats,
    Weakest,
)
from alecsys_net.ics.notation import Rule
from alecsys_net.net.codec import DEFAULT_MAX_SIZE, DecodeError, decode, encode

__all__ = ["LAYOUT_ENV", "LAYOUT_VERSION", "MAGIC", "decode_fleet", "encode_fleet", "use_layout"]

LAYOUT_ENV = "ALECSYS_HOT_LAYOUT"
"""``ALECSYS_HOT_LAYOUT=codec`` in a process's environment makes its `encode_fleet` send the
hot messages by the codec too (both are always accepted on receipt): the benchmark's switch
for measuring the layout against the codec side by side (bench/distributed_speed.py)."""
FIXED = os.environ.get(LAYOUT_ENV, "fixed") != "codec"
"""Whether this process sends CycleMsg and UpMsg in the fixed layout (default: yes)."""

MAGIC = 0xC1
"""First byte of a fixed-layout payload: a byte msgpack never uses."""
LAYOUT_VERSION = 3
"""Version of the layouts below; bump it when either changes."""
_KIND_CYCLE, _KIND_UP, _KIND_NOMINATIONS = 1, 2, 3
_FLAG_CREDIT = 1
_FLAG_MAX_VARIANCE_RULE = 1
_WIDTH_SHIFT, _WIDTH_FLAGS = 1, 0b110
"""Where a CycleMsg's or NominationsMsg's rule width code sits in its flags."""
_RULE_WIDTHS = (8, 1, 2, 4)
"""Bytes per rule mask on the wire, by width code."""
_FLAG_WEAKEST = 1
_WEAKEST = "dq"
"""The UpMsg's weakest rule: strength, gid."""

_HEAD = struct.Struct("<BBBB")
_CYCLE = struct.Struct("<BBBBqqqIII")
_UP = struct.Struct("<BBBBqqqqqqqII")
_NOMINATIONS = struct.Struct("<BBBBqIIqqdqdq")

CHILD = np.dtype([("position_gid", "<i8"), ("child_gid", "<i8"), ("crossover_point", "<i8"),
                  ("second", "u1"), ("mutate", "u1"), ("strength", "<f8"),
                  ("mutespec_position", "<i8"), ("mutespec_value", "<i8")])
"""One child (a row of `Children`) but its parents, which follow all children's records as
two arrays of rule masks (``parent_a``, ``parent_b``: five masks a rule)."""
_CHILD_FIELDS = Children._fields
_PARENTS = ("parent_a", "parent_b")
_CANDIDATE = "dqdqQ"
"""One auction Candidate: eff_bid, gid, bid, action, matched."""
_CANDIDATE_SIZE = struct.calcsize("<" + _CANDIDATE)


def use_layout(name: str) -> None:
    """``"fixed"`` or ``"codec"`` for this process and the processes it starts from now on
    (the benchmarks' switch)."""
    global FIXED
    os.environ[LAYOUT_ENV] = name
    FIXED = name != "codec"


# --- encode ---------------------------------------------------------------------------------


def encode_fleet(msg: Any) -> bytes:
    """The wire bytes of a fleet message: CycleMsg, UpMsg and NominationsMsg in the fixed
    layout (the codec when a value does not fit it), every other message by the codec."""
    encoder = _ENCODERS.get(type(msg)) if FIXED else None
    if encoder is not None:
        try:
            return encoder(msg)
        except (struct.error, OverflowError, ValueError, TypeError):
            pass  # a value beyond the layout's ranges: this message goes by the codec
    return encode(msg)


def _cycle_body(n_msg: int, n_credit: int) -> str:
    return f"<{n_msg}Q{n_credit}q{n_credit}d{n_credit}B"


def _encode_cycle(msg: CycleMsg) -> bytes:
    down = msg.down
    credit = down.credit
    flags, credit_cycle = 0, 0
    values: list[Any] = list(down.messages)
    n_credit = 0
    if credit is not None:
        flags, credit_cycle, n_credit = _FLAG_CREDIT, credit.cycle, len(credit.gid)
        if not n_credit == len(credit.delta) == len(credit.winner):
            raise ValueError("credit lists differ in length")
        values += [*credit.gid, *credit.delta, *map(_bit, credit.winner)]
    code, parents = 0, b""
    if down.children.size:
        code, parents = _narrow(np.concatenate([down.children.parent_a,
                                                down.children.parent_b]))
    body = struct.pack(_cycle_body(len(down.messages), n_credit), *values)
    head = _CYCLE.pack(MAGIC, _KIND_CYCLE, LAYOUT_VERSION, flags | code << _WIDTH_SHIFT,
                       msg.seq, down.cycle, credit_cycle, len(down.messages), n_credit,
                       down.children.size)
    if not down.children.size:
        return head + body
    return b"".join([head, body, _children_bytes(down.children), parents])


def _children_bytes(children: Children) -> bytes:
    """The CHILD records, filled a column at a time (a GA round at 10^6 rules has 200,000)."""
    out = np.empty(children.size, dtype=CHILD)
    for name, column in zip(_CHILD_FIELDS, children, strict=True):
        if name not in _PARENTS:
            out[name] = column
    return out.tobytes()


def _narrow(rules: np.ndarray) -> tuple[int, bytes]:
    """(width code, bytes) of rule masks in the narrowest width that holds them all
    (ValueError for a mask beyond 64 bits: the codec then carries the message)."""
    masks = _converted(rules, "<u8")
    top = int(masks.max()) if masks.size else 0
    width = next(w for w in sorted(_RULE_WIDTHS) if top >> (8 * w) == 0)
    return _RULE_WIDTHS.index(width), masks.astype(f"<u{width}").tobytes()


def _bit(flag: object) -> int:
    if type(flag) is not bool:
        raise TypeError(f"expected bool, got {type(flag).__name__}")
    return int(flag)


def _encode_up(msg: UpMsg) -> bytes:
    up = msg.up
    n_cand, n_each = len(up.candidates), len(msg.compute_ns_each)
    values = [x for c in up.candidates for x in c] + [x for e in msg.compute_ns_each for x in e]
    flags, trailer = 0, ""
    if up.weakest is not None:
        flags, trailer = _FLAG_WEAKEST, _WEAKEST
        values += [up.weakest.strength, up.weakest.gid]
    return _UP.pack(MAGIC, _KIND_UP, LAYOUT_VERSION, flags, msg.seq, up.cycle,
                    up.stats.energy_fx, up.stats.active, up.stats.size, msg.compute_ns_max,
                    msg.bad_payloads, n_cand, n_each) \
        + struct.pack(f"<{_CANDIDATE * n_cand}{2 * n_each}q{trailer}", *values)


def _encode_nominations(msg: NominationsMsg) -> bytes:
    nom = msg.nominations
    flags, extra = 0, b""
    if nom.max_variance_rule is not None:
        rule = np.array(nom.max_variance_rule, np.uint64)  # OverflowError beyond 64 bits
        flags, extra = _FLAG_MAX_VARIANCE_RULE, _rules_bytes(rule)
    code, parent_rules = _narrow(nom.parent_rules)
    head = _NOMINATIONS.pack(MAGIC, _KIND_NOMINATIONS, LAYOUT_VERSION,
                             flags | code << _WIDTH_SHIFT, msg.seq,
                             len(nom.parent_gid), len(nom.weak_gid), nom.variance_sum_fx,
                             nom.variance_count, nom.max_variance, nom.max_variance_gid,
                             nom.max_variance_strength, msg.bad_payloads)
    arrays = [_exact(nom.parent_gid, "<i8"), _exact(nom.parent_key, "<f8"),
              _exact(nom.parent_strength, "<f8")]
    tail = [_exact(nom.weak_gid, "<i8"), _exact(nom.weak_strength, "<f8")]
    return b"".join([head, *arrays, parent_rules, *tail, extra])


def _exact(values: np.ndarray, dtype: str) -> bytes:
    """The array's bytes in ``dtype``, refusing (ValueError) any value that would change."""
    return _converted(values, dtype).tobytes()


def _converted(values: np.ndarray, dtype: str) -> np.ndarray:
    out = np.asarray(values).astype(dtype)
    if not np.array_equal(out, values, equal_nan=out.dtype.kind == "f"):
        raise ValueError(f"a value does not fit {dtype}")
    return out


def _rules_bytes(rules: np.ndarray) -> bytes:
    """Rule rows as u64 (ValueError for a mask beyond 64 bits: the codec then carries them)."""
    return _exact(rules, "<u8")



# --- decode ---------------------------------------------------------------------------------


def decode_fleet(data: bytes | bytearray | memoryview, expected: tuple[type, ...]) -> Any:
    """A fleet message of one of the ``expected`` classes, in the fixed layout or the codec's;
    anything wrong raises `DecodeError` (one line naming the message and the fault)."""
    if not isinstance(data, bytes | bytearray | memoryview) or data[:1] != b"\xc1":
        return decode(data, expected)
    raw = bytes(data)
    if len(raw) > DEFAULT_MAX_SIZE:
        raise DecodeError(f"payload of {len(raw)} bytes exceeds the limit of "
                          f"{DEFAULT_MAX_SIZE} bytes")
    if len(raw) < _HEAD.size:
        raise DecodeError(f"fixed layout: payload of {len(raw)} bytes is shorter than its "
                          f"{_HEAD.size}-byte header")
    _, kind, version, _ = _HEAD.unpack_from(raw)
    cls = _KINDS.get(kind)
    if cls is None:
        raise DecodeError(f"fixed layout: unknown message kind {kind}")
    name = f"{cls.__qualname__} (fixed layout v{LAYOUT_VERSION})"
    if cls not in expected:
        names = " or ".join(c.__qualname__ for c in expected)
        raise DecodeError(f"expected {names}, got {cls.__qualname__} (fixed layout)")
    if version != LAYOUT_VERSION:
        raise DecodeError(f"{name}: layout version mismatch: got {version}, expected "
                          f"{LAYOUT_VERSION}")
    try:
        return _DECODERS[kind](raw)
    except _Bad as bad:
        raise DecodeError(f"{name}: {bad}") from None


class _Bad(Exception):
    """Internal: what is wrong with a fixed-layout payload."""


def _check_size(raw: bytes, need: int) -> None:
    if len(raw) != need:
        raise _Bad(f"payload has {len(raw)} bytes, its header needs {need}")


def _header(raw: bytes, head: struct.Struct, known_flags: int) -> tuple[Any, ...]:
    """A kind's header fields, refusing a payload shorter than the header and unknown flags
    (field 3)."""
    if len(raw) < head.size:
        _check_size(raw, head.size)
    fields = head.unpack_from(raw)
    if fields[3] & ~known_flags:
        raise _Bad(f"unknown flags 0x{fields[3]:02x}")
    return fields


def _bools(raw: bytes, at: int, count: int, what: str) -> list[bool]:
    bits = raw[at:at + count]
    if bits.translate(None, b"\x00\x01"):
        raise _Bad(f"{what} holds bytes other than 0 and 1")
    return [b == 1 for b in bits]


def _decode_cycle(raw: bytes) -> CycleMsg:
    _, _, _, flags, seq, cycle, credit_cycle, n_msg, n_credit, n_child = _header(
        raw, _CYCLE, _FLAG_CREDIT | _WIDTH_FLAGS)
    if not flags & _FLAG_CREDIT and (credit_cycle or n_credit):
        raise _Bad("credit fields set without the credit flag")
    at = _CYCLE.size
    body = 8 * n_msg + 17 * n_credit
    width = _width(flags)
    _check_size(raw, at + body + (CHILD.itemsize + 10 * width) * n_child)
    values = struct.unpack_from(f"<{n_msg}Q{n_credit}q{n_credit}d", raw, at)
    credit = None
    if flags & _FLAG_CREDIT:
        winner = _bools(raw, at + body - n_credit, n_credit, "credit.winner")
        credit = Credit(credit_cycle, list(values[n_msg:n_msg + n_credit]),
                        list(values[n_msg + n_credit:]), winner)
    children = NO_CHILDREN
    if n_child:
        at += body
        records = np.frombuffer(raw, CHILD, n_child, at)
        parents = _masks(raw, at + CHILD.itemsize * n_child, 2 * n_child, width)
        children = _children(records, parents[:n_child], parents[n_child:])
    return CycleMsg(seq, CycleDown(cycle, values[:n_msg], credit, children))


def _width(flags: int) -> int:
    return _RULE_WIDTHS[(flags & _WIDTH_FLAGS) >> _WIDTH_SHIFT]


def _masks(raw: bytes, at: int, rules: int, width: int) -> np.ndarray:
    """``rules`` rules of five masks of ``width`` bytes at ``at``, as u64[rules, 5]."""
    return np.frombuffer(raw, f"<u{width}", 5 * rules, at).astype(np.uint64).reshape(rules, 5)


def _children(a: np.ndarray, parent_a: np.ndarray, parent_b: np.ndarray) -> Children:
    for flag in ("second", "mutate"):
        if a[flag].max() > 1:
            raise _Bad(f"children.{flag} holds bytes other than 0 and 1")
    columns = {"parent_a": parent_a, "parent_b": parent_b,
               "second": a["second"] == 1, "mutate": a["mutate"] == 1}
    for name in _CHILD_FIELDS:
        if name not in columns:
            columns[name] = a[name].astype(a.dtype[name].newbyteorder("="))
    return Children(*(columns[name] for name in _CHILD_FIELDS))


def _decode_up(raw: bytes) -> UpMsg:
    (_, _, _, flags, seq, cycle, energy_fx, active, size, worst, bad, n_cand,
     n_each) = _header(raw, _UP, _FLAG_WEAKEST)
    trailer = _WEAKEST if flags & _FLAG_WEAKEST else ""
    at = _UP.size
    _check_size(raw, at + _CANDIDATE_SIZE * n_cand + 16 * n_each + 8 * len(trailer))
    values = struct.unpack_from(f"<{_CANDIDATE * n_cand}{2 * n_each}q{trailer}", raw, at)
    weakest = Weakest(*values[-2:]) if trailer else None
    split, end = 5 * n_cand, len(values) - len(trailer)
    candidates = [Candidate(*values[i:i + 5]) for i in range(0, split, 5)]
    each = [(values[i], values[i + 1]) for i in range(split, end, 2)]
    return UpMsg(seq, CycleUp(cycle, candidates, SliceStats(energy_fx, active, size), weakest),
                 worst, each, bad)


def _decode_nominations(raw: bytes) -> NominationsMsg:
    (_, _, _, flags, seq, n, w, var_sum, var_count, max_var, max_gid, max_strength,
     bad) = _header(raw, _NOMINATIONS, _FLAG_MAX_VARIANCE_RULE | _WIDTH_FLAGS)
    has_rule = bool(flags & _FLAG_MAX_VARIANCE_RULE)
    width = _width(flags)
    _check_size(raw, _NOMINATIONS.size + (24 + 5 * width) * n + 16 * w + 40 * has_rule)
    at = _NOMINATIONS.size

    def take(dtype: str, count: int) -> np.ndarray:
        nonlocal at
        out = np.frombuffer(raw, dtype, count, at).astype(dtype[1:])
        at += out.itemsize * count
        return out

    parent_gid, parent_key, parent_strength = take("<i8", n), take("<f8", n), take("<f8", n)
    parent_rules = _masks(raw, at, n, width)
    at += 5 * width * n
    weak_gid, weak_strength = take("<i8", w), take("<f8", w)
    max_rule = Rule(*take("<u8", 5).tolist()) if has_rule else None
    nominations = Nominations(parent_gid, parent_key, parent_strength, parent_rules, weak_gid,
                              weak_strength, var_sum, var_count, max_var, max_gid, max_rule,
                              max_strength)
    return NominationsMsg(seq, nominations, bad)


_LAYOUTS: list[tuple[int, type, Any, Any]] = [
    (_KIND_CYCLE, CycleMsg, _encode_cycle, _decode_cycle),
    (_KIND_UP, UpMsg, _encode_up, _decode_up),
    (_KIND_NOMINATIONS, NominationsMsg, _encode_nominations, _decode_nominations),
]
"""Each kind of the layout: its number, message class, encoder and decoder."""
_KINDS = {kind: cls for kind, cls, _, _ in _LAYOUTS}
_ENCODERS = {cls: encode for _, cls, encode, _ in _LAYOUTS}
_DECODERS = {kind: decode for kind, _, _, decode in _LAYOUTS}
