"""Sensor and motor messages as integers (paper 4.5, Figs. 7, 10, 11).

A message of width w is the int whose binary form, written MSB first in w digits, is the
paper's bit string: bit 1 of a figure is the most significant bit. The first two bits are the
tag; detector messages carry tag 00.

    monolithic (9):  t t | Lp Lp | Lf | Hp Hp | Hf | P       (Fig. 10)
    CS-play    (5):  t t | Lp Lp | Lf                        (Fig. 11a)
    CS-hide    (6):  t t | Hp Hp | Hf | P                    (Fig. 11b)
    motor      (6):  t t | left left | right right           (Fig. 7)

Lp/Hp: light/lair region (00 not seen, 01 right, 10 left, 11 ahead), Lf/Hf: 1 = far,
0 = close, P: 1 = predator heard.
"""

from __future__ import annotations

from alecsys_net.world.sensors import Sensors

TAG_BITS = 2
DETECTOR_TAG = 0b00
MOTOR_TAG = 0b10
"""Default tag written on motor messages: the ICS's "caused an action" tag, whose first bit
makes a rule's action a motor message (docs/engine.md); 0b01 would be an internal message
that moves nothing.  `decode_motor` ignores the tag."""

MONOLITHIC_WIDTH = 9
PLAY_WIDTH = 5
HIDE_WIDTH = 6
MOTOR_WIDTH = 6


def _tagged(tag: int, payload: int, payload_bits: int) -> int:
    if not 0 <= tag < 1 << TAG_BITS:
        raise ValueError(f"tag must be 0..3, got {tag!r}")
    return (tag << payload_bits) | payload


def encode_monolithic(s: Sensors, tag: int = DETECTOR_TAG) -> int:
    """The 9-bit detector message of the monolithic architecture."""
    payload = ((int(s.light_pos) << 5) | (int(s.light_far) << 4) | (int(s.lair_pos) << 2)
               | (int(s.lair_far) << 1) | int(s.predator))
    return _tagged(tag, payload, MONOLITHIC_WIDTH - TAG_BITS)


def encode_play(s: Sensors, tag: int = DETECTOR_TAG) -> int:
    """The 5-bit detector message going to CS-play."""
    return _tagged(tag, (int(s.light_pos) << 1) | int(s.light_far), PLAY_WIDTH - TAG_BITS)


def encode_hide(s: Sensors, tag: int = DETECTOR_TAG) -> int:
    """The 6-bit detector message going to CS-hide."""
    payload = (int(s.lair_pos) << 2) | (int(s.lair_far) << 1) | int(s.predator)
    return _tagged(tag, payload, HIDE_WIDTH - TAG_BITS)


def encode_motor(left: int, right: int, tag: int = MOTOR_TAG) -> int:
    """The 6-bit motor message for motor commands (left, right), each 0..3."""
    for name, value in (("left", left), ("right", right)):
        if value not in (0, 1, 2, 3):
            raise ValueError(f"{name} motor command must be 0..3, got {value!r}")
    return _tagged(tag, (left << 2) | right, MOTOR_WIDTH - TAG_BITS)


def decode_motor(bits: int) -> tuple[int, int]:
    """(left, right) motor commands from a 6-bit motor message (the tag is not checked)."""
    if not 0 <= bits < 1 << MOTOR_WIDTH:
        raise ValueError(f"motor message must fit in {MOTOR_WIDTH} bits, got {bits!r}")
    return (bits >> 2) & 0b11, bits & 0b11


def to_bitstring(value: int, width: int) -> str:
    """The message as the paper writes it, MSB first (for logs and rule notation)."""
    if not 0 <= value < 1 << width:
        raise ValueError(f"{value!r} does not fit in {width} bits")
    return format(value, f"0{width}b")
