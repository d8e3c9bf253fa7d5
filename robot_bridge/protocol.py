"""The host <-> robot serial protocol: framed, versioned, checksummed messages (docs/robot.md).

A frame on the wire is 0x00, the COBS encoding of one packet, 0x00, so a
receiver that lost track (garbage, a truncated frame, a line gone silent) resynchronises at the
next 0x00.  The packet is

    version u8 | type u8 | seq u16 BE | length u8 | payload (length bytes) | CRC-16 u16 BE

with CRC-16/CCITT-FALSE over everything before it.  Every rejection is a `FrameError` whose
`reason` names the problem (one short word, used as the counter key) and whose message says
more.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum

from alecsys_net.errors import AlecsysError

VERSION = 1
DELIMITER = 0x00
HEADER = struct.Struct(">BBHB")
MAX_PAYLOAD = 64
MAX_FRAME = 2 + HEADER.size + MAX_PAYLOAD + 2 + 2
"""Longest encoded frame without its delimiter (COBS adds at most one byte per 254)."""


class MsgType(IntEnum):
    """Message types; host requests < 0x80 <= robot replies."""

    HELLO = 0x01
    RESET = 0x02
    MOTOR = 0x03
    TRUTH = 0x04
    HELLO_REPLY = 0x81
    SENSORS = 0x82
    TRUTH_REPLY = 0x84
    ERROR = 0xFF


class FrameError(AlecsysError, ValueError):
    """A frame was rejected; `reason` is the counter key (crc, cobs, version, ...)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Packet:
    """One decoded message."""

    type: MsgType
    seq: int
    payload: bytes = b""


# --- CRC and COBS --------------------------------------------------------------------------
def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): check value 0x29B1 for b"123456789"."""
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]
    return crc


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result has no 0x00 byte."""
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of `cobs_encode`; raises FrameError('cobs') on a malformed block."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError("cobs", f"zero byte inside a frame at offset {i}")
        end = i + code
        if end > n:
            raise FrameError("cobs", f"block at offset {i} claims {code - 1} bytes, "
                             f"only {n - i - 1} left")
        block = data[i + 1:end]
        if 0 in block:
            raise FrameError("cobs", f"zero byte inside block at offset {i}")
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)


# --- packets -------------------------------------------------------------------------------
def encode_packet(packet: Packet) -> bytes:
    """The frame for `packet`: a leading delimiter (so line noise before it is flushed as a
    separate bad frame instead of spoiling this one), the COBS body, a closing delimiter."""
    if len(packet.payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(packet.payload)} bytes > {MAX_PAYLOAD}")
    if not 0 <= packet.seq <= 0xFFFF:
        raise ValueError(f"seq must be a u16, got {packet.seq}")
    body = HEADER.pack(VERSION, int(packet.type), packet.seq, len(packet.payload))
    body += packet.payload
    body += struct.pack(">H", crc16(body))
    return bytes([DELIMITER]) + cobs_encode(body) + bytes([DELIMITER])


def decode_frame(frame: bytes) -> Packet:
    """Decode one frame's bytes (without the delimiter); every failure names its reason."""
    if not frame:
        raise FrameError("empty", "zero-length frame")
    if len(frame) > MAX_FRAME:
        raise FrameError("oversize", f"{len(frame)} bytes > {MAX_FRAME}")
    body = cobs_decode(frame)
    if len(body) < HEADER.size + 2:
        raise FrameError("short", f"{len(body)} bytes, a packet has at least {HEADER.size + 2}")
    (crc,) = struct.unpack(">H", body[-2:])
    if crc16(body[:-2]) != crc:
        raise FrameError("crc", f"checksum {crc:#06x} != computed {crc16(body[:-2]):#06x}")
    version, kind, seq, length = HEADER.unpack(body[:HEADER.size])
    if version != VERSION:
        raise FrameError("version", f"protocol version {version}, this end speaks {VERSION}")
    payload = body[HEADER.size:-2]
    if length != len(payload):
        raise FrameError("length", f"header says {length} payload bytes, frame has "
                         f"{len(payload)}")
    try:
        msg_type = MsgType(kind)
    except ValueError:
        raise FrameError("type", f"unknown message type {kind:#04x}") from None
    return Packet(msg_type, seq, payload)


class FrameReader:
    """Incremental receiver: feed bytes, get packets; rejected frames are counted by reason.

    Bytes before the first delimiter seen are kept (a frame may start right away); a frame
    growing past MAX_FRAME without a delimiter is dropped ('oversize') and the reader skips to
    the next delimiter, so no garbage can stall it.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._skipping = False
        self.errors: dict[str, int] = {}
        self.last_error: FrameError | None = None

    def feed(self, data: bytes) -> list[Packet]:
        packets: list[Packet] = []
        for byte in data:
            if byte == DELIMITER:
                if self._skipping:
                    self._skipping = False
                elif self._buf:
                    packet = self._take(bytes(self._buf))
                    if packet is not None:
                        packets.append(packet)
                self._buf.clear()
            elif not self._skipping:
                self._buf.append(byte)
                if len(self._buf) > MAX_FRAME:
                    self._reject(FrameError("oversize", f"no delimiter in {MAX_FRAME} bytes"))
                    self._buf.clear()
                    self._skipping = True
        return packets

    def _take(self, frame: bytes) -> Packet | None:
        try:
            return decode_frame(frame)
        except FrameError as err:
            self._reject(err)
            return None

    def _reject(self, err: FrameError) -> None:
        self.errors[err.reason] = self.errors.get(err.reason, 0) + 1
        self.last_error = err

    @property
    def rejected(self) -> int:
        return sum(self.errors.values())


# --- payloads ------------------------------------------------------------------------------
EYE_FRONT_LEFT, EYE_FRONT_RIGHT, EYE_REAR_LEFT, EYE_REAR_RIGHT = 1, 2, 4, 8
SENSORS = struct.Struct(">BBBBhhI")
TRUTH = struct.Struct(">fffff")
ODOMETRY_SCALE = 16
"""Odometry counts per motor step (the wheel encoders' resolution)."""


@dataclass(frozen=True, slots=True)
class RobotSensors:
    """One reading of the AutoNoMouse's sensors (Figs. 13, 15), as the robot reports them."""

    front_left: bool
    front_right: bool
    rear_left: bool
    rear_right: bool
    front_intensity: int
    """Frontal central eye, 0..255."""
    rear_intensity: int
    microphone: int
    """Microphone level 0..255."""
    odometry: tuple[int, int]
    """Wheel travel during the last move, in 1/ODOMETRY_SCALE steps (left, right)."""
    cycle: int

    @property
    def sees_light(self) -> bool:
        """Whether either frontal directional eye reports the light (section 6.4)."""
        return self.front_left or self.front_right

    def to_payload(self) -> bytes:
        eyes = (EYE_FRONT_LEFT * self.front_left | EYE_FRONT_RIGHT * self.front_right
                | EYE_REAR_LEFT * self.rear_left | EYE_REAR_RIGHT * self.rear_right)
        return SENSORS.pack(eyes, self.front_intensity, self.rear_intensity, self.microphone,
                            self.odometry[0], self.odometry[1], self.cycle)

    @classmethod
    def from_payload(cls, payload: bytes) -> RobotSensors:
        if len(payload) != SENSORS.size:
            raise FrameError("payload", f"sensor payload of {len(payload)} bytes, "
                             f"expected {SENSORS.size}")
        eyes, front, rear, mic, odo_l, odo_r, cycle = SENSORS.unpack(payload)
        if eyes > 0x0F:
            raise FrameError("payload", f"eye bits {eyes:#04x} use undefined bits")
        return cls(bool(eyes & EYE_FRONT_LEFT), bool(eyes & EYE_FRONT_RIGHT),
                   bool(eyes & EYE_REAR_LEFT), bool(eyes & EYE_REAR_RIGHT),
                   front, rear, mic, (odo_l, odo_r), cycle)


@dataclass(frozen=True, slots=True)
class Truth:
    """The bench robot's ground truth (not a sensor: for scoring runs only)."""

    x: float
    y: float
    heading: float
    lamp_x: float
    lamp_y: float

    @property
    def distance(self) -> float:
        return float(((self.x - self.lamp_x) ** 2 + (self.y - self.lamp_y) ** 2) ** 0.5)

    @property
    def bearing(self) -> float:
        """Where the lamp is from the robot's heading, radians in [-pi, pi] (> 0: left)."""
        to_lamp = math.atan2(self.lamp_y - self.y, self.lamp_x - self.x)
        return math.remainder(to_lamp - self.heading, math.tau)

    def to_payload(self) -> bytes:
        return TRUTH.pack(self.x, self.y, self.heading, self.lamp_x, self.lamp_y)

    @classmethod
    def from_payload(cls, payload: bytes) -> Truth:
        if len(payload) != TRUTH.size:
            raise FrameError("payload", f"truth payload of {len(payload)} bytes, "
                             f"expected {TRUTH.size}")
        return cls(*TRUTH.unpack(payload))


def motor_payload(left: int, right: int) -> bytes:
    for name, value in (("left", left), ("right", right)):
        if value not in (0, 1, 2, 3):
            raise ValueError(f"{name} motor command must be 0..3, got {value!r}")
    return bytes([(left << 2) | right])


def parse_motor(payload: bytes) -> tuple[int, int]:
    if len(payload) != 1 or payload[0] > 0x0F:
        raise FrameError("payload", f"motor payload must be one byte 0..15, got {payload!r}")
    return payload[0] >> 2, payload[0] & 3


def reset_payload(seed: int) -> bytes:
    if not 0 <= seed <= 0xFFFFFFFF:
        raise ValueError(f"seed must be a u32, got {seed}")
    return struct.pack(">I", seed)


def parse_reset(payload: bytes) -> int:
    if len(payload) != 4:
        raise FrameError("payload", f"reset payload of {len(payload)} bytes, expected 4")
    (seed,) = struct.unpack(">I", payload)
    return int(seed)
