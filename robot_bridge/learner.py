"""The AutoNoMouse's learner: one monolithic classifier system, 300 rules, ML = 1 (section 6).

Messages (k = 6, rules of 18 bits):
    sensor (Fig. 15):  t t | FL FR | 0 0     tag 00, the two frontal directional eyes, padding
    motor  (Fig. 7):   t t | l l | r r       the 4 low (effector) bits are the two commands
The rear eyes and the microphone are not in the message: the paper's study (6.4) uses only
the two frontal eyes.  When no motor message wins, the robot makes a seeded random move (as
the simulated agents do, alecsys_net/experiments/agents.py).
"""

from __future__ import annotations

import numpy as np

from alecsys_net.fleet.engine_spec import EngineSpec
from alecsys_net.ics.params import ICSParams
from alecsys_net.robot_bridge.protocol import RobotSensors

ROBOT_PARAMS = ICSParams(k=6, tag_bits=2, effector_bits=4, message_list=1, population=300,
                         life_tax=0.005, cover=True)
"""The robot study's ICS. Covering and the life tax of 0.005 stay as the published robot results
were measured (docs/robot.md): the paper profile's ICS (no covering, life tax 0.001,
alecsys_net/experiments/agents.py) is not yet applied to the robot study."""


def sensor_message(sensors: RobotSensors) -> int:
    """The 6-bit detector message: 00 | FL FR | 00."""
    return (int(sensors.front_left) << 3) | (int(sensors.front_right) << 2)


class RobotLearner:
    """Proposes a move for the sensed eyes, then takes the trainer's reinforcement."""

    def __init__(self, seed: int, params: ICSParams = ROBOT_PARAMS,
                 engine: EngineSpec | None = None) -> None:
        self.cs = (engine or EngineSpec()).build(params, seed, "robot")
        self._rng = np.random.default_rng([seed, 0x6F])
        self.fallbacks = 0

    def propose(self, sensors: RobotSensors) -> tuple[int, int]:
        action = self.cs.decide((sensor_message(sensors),)).action
        if action is None:
            self.fallbacks += 1
            left, right = self._rng.integers(0, 4, size=2)
            return int(left), int(right)
        return (action >> 2) & 3, action & 3

    def reinforce(self, reward: float) -> None:
        self.cs.reinforce(reward)

    def close(self) -> None:
        self.cs.close()
