"""Message widths and bit layouts (paper Figs. 7, 10, 11), MSB first, tag in the top two bits."""

from __future__ import annotations

import pytest

from alecsys_net.ics.classifier_system import TAG_CAUSED_ACTION
from alecsys_net.world.encoding import (
    HIDE_WIDTH,
    MONOLITHIC_WIDTH,
    MOTOR_TAG,
    MOTOR_WIDTH,
    PLAY_WIDTH,
    decode_motor,
    encode_hide,
    encode_monolithic,
    encode_motor,
    encode_play,
    to_bitstring,
)
from alecsys_net.world.sensors import Region, Sensors

S = Sensors(light_pos=Region.LEFT, light_far=True, lair_pos=Region.RIGHT, lair_far=False,
            predator=True)


def test_widths_match_the_paper() -> None:
    assert (MONOLITHIC_WIDTH, PLAY_WIDTH, HIDE_WIDTH, MOTOR_WIDTH) == (9, 5, 6, 6)
    # rule lengths of section 4.5 and footnote 7 are three sensor-message widths
    assert (3 * MONOLITHIC_WIDTH, 3 * PLAY_WIDTH, 3 * HIDE_WIDTH) == (27, 15, 18)


def test_monolithic_layout() -> None:
    # tag 00 | light left 10 | far 1 | lair right 01 | close 0 | predator 1
    assert to_bitstring(encode_monolithic(S), MONOLITHIC_WIDTH) == "001010101"


def test_play_and_hide_layouts() -> None:
    assert to_bitstring(encode_play(S), PLAY_WIDTH) == "00101"
    assert to_bitstring(encode_hide(S), HIDE_WIDTH) == "000101"


def test_region_codes() -> None:
    assert [int(r) for r in (Region.NOT_SEEN, Region.RIGHT, Region.LEFT, Region.AHEAD)] == [
        0b00, 0b01, 0b10, 0b11]


def test_tags_go_in_the_top_two_bits() -> None:
    assert to_bitstring(encode_play(S, tag=0b10), PLAY_WIDTH) == "10101"
    with pytest.raises(ValueError):
        encode_play(S, tag=4)


@pytest.mark.parametrize("left", range(4))
@pytest.mark.parametrize("right", range(4))
def test_motor_round_trip(left: int, right: int) -> None:
    bits = encode_motor(left, right)
    assert bits >> 4 == MOTOR_TAG
    assert decode_motor(bits) == (left, right)
    assert decode_motor(bits & 0b001111) == (left, right)  # the tag is ignored


def test_motor_layout_and_range() -> None:
    assert to_bitstring(encode_motor(3, 0, tag=0b01), MOTOR_WIDTH) == "011100"
    with pytest.raises(ValueError, match="left"):
        encode_motor(4, 0)
    with pytest.raises(ValueError):
        decode_motor(64)


def test_encoded_motor_message_is_a_motor_action_to_the_engine() -> None:
    """A rule built with `encode_motor` must move the mouse: the engine reads an action as a
    motor message by its first tag bit (a probe once seeded rules with tag 01 that never
    acted)."""
    assert MOTOR_TAG == TAG_CAUSED_ACTION
    assert (encode_motor(2, 3) >> (MOTOR_WIDTH - 1)) & 1 == 1
