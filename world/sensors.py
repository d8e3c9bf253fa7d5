"""What the mouse perceives: two 180-degree eyes overlapping 90 degrees ahead, and its ears.

The eyes split the plane around the mouse into four 90-degree regions (paper 4.3): *ahead*
(|bearing| <= 45 deg, seen by both eyes), *left* (45 < bearing <= 135), *right*
(-135 <= bearing < -45) and *not seen* (behind). The eye fields are closed, so a boundary
bearing belongs to the region of the eye(s) that see it: 45 deg is ahead, 135 deg is left.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

QUARTER = math.pi / 4.0


class Region(IntEnum):
    """Where an object lies relative to the mouse; values are the paper's 2-bit code (4.5)."""

    NOT_SEEN = 0b00
    RIGHT = 0b01
    LEFT = 0b10
    AHEAD = 0b11


class Sensors(NamedTuple):
    """The seven sensor bits of one cycle, in the order of the monolithic message (Fig. 10)."""

    light_pos: Region
    light_far: bool
    lair_pos: Region
    lair_far: bool
    predator: bool

    def bits(self) -> tuple[int, int, int, int, int, int, int]:
        """The seven bits, MSB first: light pos (2), light far, lair pos (2), lair far, predator."""
        lp, ap = int(self.light_pos), int(self.lair_pos)
        return (lp >> 1, lp & 1, int(self.light_far), ap >> 1, ap & 1, int(self.lair_far),
                int(self.predator))

    @classmethod
    def from_bits(cls, bits: tuple[int, ...] | list[int]) -> Sensors:
        """Inverse of `bits` (used by the service client and the Gymnasium observation)."""
        if len(bits) != 7 or any(b not in (0, 1) for b in bits):
            raise ValueError(f"need seven 0/1 sensor bits, got {list(bits)!r}")
        return cls(Region(bits[0] * 2 + bits[1]), bool(bits[2]), Region(bits[3] * 2 + bits[4]),
                   bool(bits[5]), bool(bits[6]))


def wrap_angle(angle: float) -> float:
    """Angle folded into [-pi, pi], so regions can be tested with plain comparisons."""
    return math.remainder(angle, math.tau)


def bearing(dx: float, dy: float, heading: float) -> float:
    """Direction of offset (dx, dy) seen from a mouse facing `heading`; positive is to its left."""
    return wrap_angle(math.atan2(dy, dx) - heading)


def region_of(dx: float, dy: float, heading: float) -> Region:
    """Which eye region an object at offset (dx, dy) falls in; an object on the mouse is ahead."""
    if dx == 0.0 and dy == 0.0:
        return Region.AHEAD
    b = bearing(dx, dy, heading)
    if abs(b) <= QUARTER:
        return Region.AHEAD
    if QUARTER < b <= 3 * QUARTER:
        return Region.LEFT
    if -3 * QUARTER <= b < -QUARTER:
        return Region.RIGHT
    return Region.NOT_SEEN
