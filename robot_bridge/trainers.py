"""The two trainers of section 6.3: reward-the-intention and reward-the-result (+10 / -15).

Both judge the move ALECSYS proposed in the situation it sensed.  When that situation shows no
light (neither frontal eye reports it) both use the same search rule: reward a move that turns,
unless the previous move turned the other way (so sequences of turns in one direction are
rewarded and the robot finds the light again, section 6.4).  Otherwise:

- reward-the-intention knows the input-output mapping it wants to teach and nothing of the real
  robot: it places a lamp where the *reported* eyes say it is (both eyes: dead ahead; left eye
  only: 45 deg left; right eye only: 45 deg right; at 100 cm), moves the robot there with the
  *designed* motor table (00 back, 01 stay, 10 one, 11 two steps forward) and rewards the move
  iff the ideal frontal central eye reading increases.  Turns are judged on the commands.
- reward-the-result looks at the real robot: it rewards iff the frontal central eye reading
  the robot reports increased (or stayed at the sensor's ceiling, 255, where nothing can
  increase).  Turns are judged on the wheels' real travel (odometry).

Neither knows about lesions: inverted eyes make the ideal model place the lamp on the wrong
side, a blind eye makes it misplace the lamp whenever only the blind side sees it, and bad
motors make the designed table wrong; the reward-the-result trainer is affected by none of it.
"""

from __future__ import annotations

import math
from typing import Literal, Protocol

from robot_bridge.protocol import ODOMETRY_SCALE, RobotSensors
from robot_bridge.robot_model import NORMAL_STEPS, RobotConfig, drive, light_intensity, wrap

REWARD = 10.0
PUNISHMENT = -15.0
IDEAL_DISTANCE = 100.0
IDEAL_SIDE_BEARING = math.radians(45)
TURN_DEADBAND = 0.5
"""Real wheel-travel difference (steps) below which a move does not count as a turn."""

LOST_LEVEL = 20
"""Reward-the-result's 'light lost': the frontal central eye (which sees a half-space) reads
less than this, i.e. the lamp is behind the robot or too far."""

TrainerName = Literal["intention", "result"]
TRAINERS: tuple[TrainerName, ...] = ("intention", "result")


class Trainer(Protocol):
    """Judges one move: the sensed situation, the proposed command, what the robot reported."""

    name: str

    def judge(self, before: RobotSensors, command: tuple[int, int],
              after: RobotSensors) -> float: ...


def _sign(value: float, deadband: float = 0.0) -> int:
    return 0 if abs(value) <= deadband else (1 if value > 0 else -1)


class _SearchRule:
    """The light-lost rule: reward a turn unless the previous move turned the other way."""

    def __init__(self) -> None:
        self.previous_turn = 0

    def judge(self, turn: int) -> float:
        ok = turn != 0 and self.previous_turn != -turn
        return REWARD if ok else PUNISHMENT

    def remember(self, turn: int) -> None:
        self.previous_turn = turn


def ideal_lamp_bearing(front_left: bool, front_right: bool) -> float | None:
    """Where the ideal model puts the lamp for the reported eyes (None: not seen)."""
    if front_left and front_right:
        return 0.0
    if front_left:
        return IDEAL_SIDE_BEARING
    if front_right:
        return -IDEAL_SIDE_BEARING
    return None


def ideal_front_intensity(bearing: float, distance: float) -> float:
    return light_intensity(distance) * max(0.0, math.cos(bearing))


class IntentionTrainer:
    """Reward-the-intention: the proposed move judged in the ideal model of sensors and motors."""

    name = "intention"

    def __init__(self, design: RobotConfig | None = None) -> None:
        self.design = design or RobotConfig()
        self._search = _SearchRule()

    def ideal_move_ok(self, front_left: bool, front_right: bool, left: int, right: int) -> bool:
        """Whether (left, right) brings the ideal robot's frontal eye more light."""
        bearing = ideal_lamp_bearing(front_left, front_right)
        if bearing is None:
            raise ValueError("no lamp in the ideal model when no eye sees it")
        lamp = (IDEAL_DISTANCE * math.cos(bearing), IDEAL_DISTANCE * math.sin(bearing))
        step = self.design.step_length
        x, y, h = drive(0.0, 0.0, 0.0, NORMAL_STEPS[left] * step, NORMAL_STEPS[right] * step,
                        self.design.wheel_base)
        d = math.dist((x, y), lamp)
        b = wrap(math.atan2(lamp[1] - y, lamp[0] - x) - h)
        return ideal_front_intensity(b, d) > ideal_front_intensity(bearing, IDEAL_DISTANCE) + 1e-9

    def judge(self, before: RobotSensors, command: tuple[int, int],
              after: RobotSensors) -> float:
        left, right = command
        turn = _sign(NORMAL_STEPS[right] - NORMAL_STEPS[left])
        if not before.sees_light:
            reward = self._search.judge(turn)
        else:
            ok = self.ideal_move_ok(before.front_left, before.front_right, left, right)
            reward = REWARD if ok else PUNISHMENT
        self._search.remember(turn)
        return reward


class ResultTrainer:
    """Reward-the-result: the real change of the frontal central eye's reading."""

    name = "result"

    def __init__(self) -> None:
        self._search = _SearchRule()

    def judge(self, before: RobotSensors, command: tuple[int, int],
              after: RobotSensors) -> float:
        dl, dr = after.odometry
        turn = _sign((dr - dl) / ODOMETRY_SCALE, TURN_DEADBAND)
        if before.front_intensity < LOST_LEVEL:
            reward = self._search.judge(turn)
        else:
            gained = after.front_intensity > before.front_intensity
            ceiling = after.front_intensity == before.front_intensity == 255
            reward = REWARD if gained or ceiling else PUNISHMENT
        self._search.remember(turn)
        return reward


def make_trainer(name: str) -> IntentionTrainer | ResultTrainer:
    if name == "intention":
        return IntentionTrainer()
    if name == "result":
        return ResultTrainer()
    raise ValueError(f"unknown trainer {name!r}; known: {', '.join(TRAINERS)}")
