"""The learning architectures of section 4.4 (and two peers) as agents in the world.

Message formats give the paper's rule lengths (k = the longest of sensor and motor messages,
three k-bit parts per rule):
- play-cs (Table 1): sensor message of Fig. 11a padded to k = 6 (tag + light position + light
  distance + 0), motor message of Fig. 7 (tag + 4 motor bits): 18 bits;
- monolithic CS-global: 9-bit sensor messages (Fig. 10), k = 9: 27 bits;
- switch: CS-play k = 5 (Fig. 11a; action = 1 bit for CS-switch + 4 motor bits): 15 bits,
  CS-hide k = 6 (Fig. 11b; action = unused + 1 bit + 4 motor bits): 18 bits, CS-switch k = 2
  (the two basic CSs' bits; action bit 0 picks play (0) or hide (1)): 6 bits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from alecsys_net.ics.classifier_system import Decision
from alecsys_net.ics.learning import AsyncDecider, LearningCS
from alecsys_net.ics.params import ICSParams
from alecsys_net.world.controllers import Controller, constant, scripted
from alecsys_net.world.encoding import (
    PLAY_WIDTH,
    decode_motor,
    encode_hide,
    encode_monolithic,
    encode_play,
)
from alecsys_net.world.sensors import Sensors

LIFE_TAX = 0.001
"""The paper profile's life tax, every classifier system (docs/design.md: "life tax 0 (try small
values)").  Without one, GA children that inherit their parents' strength but can never match
keep that strength for ever, are never the weakest and so are never replaced: the population
silts up.  At 0.001 an idle rule stays above the activity threshold through a 2000-cycle run;
at 0.005 every rule that has not won falls below it by cycle 600 and the active set shrinks to
the rules that won first (Table 1's play-cs; Table 3's CSs: docs/experiments.md, "The paper
profile's populations and life tax")."""

POPULATIONS = {"play-cs": 1000, "global": 1000, "play": 1000, "hide": 1000, "switch": 500}
"""Rules per classifier system, chosen on tuning seeds (docs/experiments.md): the paper gives
no size for its simulations and allots "about 100-500 rules" to each processor, several of
which share one CS under low-level parallelism.  A basic CS of 100 rules or a CS-switch of 40
loses whole situations to the GA (no rule left that matches them) within a learning phase;
CS-switch's 500 is the smallest of 200 / 350 / 500 whose every CS proposed a move in at least
95 % of its test cycles on both tuning seeds (session 14)."""


def _paper_params(name: str, k: int, tag_bits: int, effector_bits: int) -> ICSParams:
    """One parameter set for every classifier system; only the message formats (4.5) and the
    population sizes differ.  The tags are read as section 4.5 defines them (`motor_tag=False`:
    every winner proposes a move, the tags record what happened to it); an untagged CS keeps
    the default, which has no effect there and is left out of its files."""
    reading = {"motor_tag": False} if tag_bits else {}
    return ICSParams(k=k, tag_bits=tag_bits, effector_bits=effector_bits,
                     population=POPULATIONS[name], life_tax=LIFE_TAX, cover=False, **reading)


DEFAULT_PARAMS: dict[str, ICSParams] = {
    "play-cs": _paper_params("play-cs", k=6, tag_bits=2, effector_bits=4),
    "global": _paper_params("global", k=9, tag_bits=2, effector_bits=4),
    "play": _paper_params("play", k=5, tag_bits=0, effector_bits=4),
    "hide": _paper_params("hide", k=6, tag_bits=0, effector_bits=4),
    "switch": _paper_params("switch", k=2, tag_bits=0, effector_bits=1),
}
"""The paper profile: the ICS of section 3.1 and docs/design.md (no covering)."""

TUNED_PARAMS: dict[str, ICSParams] = {
    **{name: p.replace(cover=True) for name, p in DEFAULT_PARAMS.items()},
    "switch": DEFAULT_PARAMS["switch"].replace(cover=True, b1=0.25, b2=0.75),
}
"""The tuned profile: covering everywhere and CS-switch's specificity weight (b1/b2 0.25/0.75:
a fully specific rule bids 4x a general one instead of 2x, so that the exception "predator
heard -> CS-hide" outbids the default; docs/experiments.md)."""


def profile_params(profile: str) -> dict[str, ICSParams]:
    """The default ICS parameters of every classifier system under ``profile``."""
    return TUNED_PARAMS if profile == "tuned" else DEFAULT_PARAMS


class CSBuilder(Protocol):
    """Builds a classifier system by name: an EngineSpec, or a deployed fleet's coordinators."""

    def build(self, params: ICSParams, seed: int, name: str = "cs") -> LearningCS: ...


def rule_length(params: ICSParams) -> int:
    return 3 * params.k


class Agent(Protocol):
    """Acts on the sensors, then takes this cycle's reinforcements (per classifier system)."""

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]: ...

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None: ...

    def population_sha256(self) -> dict[str, str]: ...

    def in_control(self) -> list[tuple[str, Decision | None]]: ...
    def classifier_systems(self) -> list[tuple[str, LearningCS]]:
        """Its classifier systems by name (none for the peers), for telemetry."""

    def close(self) -> None: ...


class Effector:
    """Turns a motor message into motor commands.  When no classifier posts a motor message
    (a frozen system meeting a situation it has no active rule for) the robot makes a random
    move, seeded, rather than freezing on the spot: standing still would keep the situation,
    and the system, stuck."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, bits: int | None) -> tuple[int, int]:
        if bits is None:
            left, right = self.rng.integers(0, 4, size=2)
            return int(left), int(right)
        return decode_motor(bits & 0b1111)


@dataclass
class _Member:
    """One classifier system of an architecture and what it decided this cycle."""

    cs: LearningCS
    decision: Decision | None = None

    def decide(self, message: int) -> Decision:
        self.decision = self.cs.decide((message,))
        return self.decision

    def reinforce(self, reward: float, learns: bool, discovery: bool) -> None:
        if self.decision is None:
            return
        self.cs.frozen = not learns
        self.cs.discovery = discovery
        self.cs.reinforce(reward)
        self.decision = None


class SingleCS:
    """One classifier system drives the motors: play-cs (Table 1) or monolithic CS-global."""

    def __init__(self, name: str, cs: LearningCS, encode: Callable[[Sensors], int],
                 effector: Effector) -> None:
        self.name = name
        self.member = _Member(cs)
        self.encode = encode
        self.effector = effector

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]:
        return self.effector(self.member.decide(self.encode(sensors)).action)

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None:
        self.member.reinforce(rewards[self.name], self.name in learning, discovery)

    def signal(self, driver: str) -> int:
        """This cycle's 1-bit message to CS-switch (a basic CS driving alone)."""
        return _switch_bit(self.member.decision)

    def in_control(self) -> list[tuple[str, Decision | None]]:
        """The classifier systems whose decision made this cycle's move (before reinforce)."""
        return [(self.name, self.member.decision)]

    def population_sha256(self) -> dict[str, str]:
        return {self.name: self.member.cs.population().sha256()}

    def classifier_systems(self) -> list[tuple[str, LearningCS]]:
        return [(self.name, self.member.cs)]

    def close(self) -> None:
        self.member.cs.close()


class SwitchArchitecture:
    """CS-play and CS-hide propose moves and send one bit each to CS-switch, which picks whose
    proposal reaches the motors (Fig. 9).  With a basic CS as driver (modular shaping's
    training phases) that CS drives alone."""

    def __init__(self, play: LearningCS, hide: LearningCS,
                 switch: LearningCS, effector: Effector) -> None:
        self.members = {"play": _Member(play), "hide": _Member(hide), "switch": _Member(switch)}
        self.remote: tuple[AsyncDecider, AsyncDecider] | None = (
            (play, hide) if isinstance(play, AsyncDecider) and isinstance(hide, AsyncDecider)
            else None)
        """Remote CS-play and CS-hide, which decide a cycle at once (checked here once: a
        runtime protocol check costs tens of microseconds, a tenth of an in-process cycle)."""
        self.chosen = "play"
        self.driver = "all"
        self.effector = effector

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]:
        self.driver = driver
        if driver in ("play", "hide"):
            message = encode_play(sensors) if driver == "play" else encode_hide(sensors)
            return self.effector(self.members[driver].decide(message).action)
        play_m, hide_m = self.members["play"], self.members["hide"]
        if self.remote is not None:
            fp = self.remote[0].decide_async((encode_play(sensors),))
            fh = self.remote[1].decide_async((encode_hide(sensors),))
            play_m.decision, hide_m.decision = fp.result(), fh.result()
            play, hide = play_m.decision, hide_m.decision
        else:
            play = play_m.decide(encode_play(sensors))
            hide = hide_m.decide(encode_hide(sensors))
        bits = (_switch_bit(play) << 1) | _switch_bit(hide)
        pick = self.members["switch"].decide(bits).action
        self.chosen = "hide" if pick == 1 else "play"
        return self.effector((hide if self.chosen == "hide" else play).action)

    def solo(self, driver: str, effector: Effector) -> SingleCS:
        """CS-play or CS-hide driving alone through ``effector`` (a training phase of modular
        shaping run at the same time as the other's), the same as ``act(sensors, driver)``."""
        encode = encode_play if driver == "play" else encode_hide
        return SingleCS(driver, self.members[driver].cs, encode, effector)

    def signal(self, driver: str) -> int:
        """The 1-bit message basic CS ``driver`` sent to CS-switch this cycle."""
        return _switch_bit(self.members[driver].decision)

    def in_control(self) -> list[tuple[str, Decision | None]]:
        """CS-switch and the basic CS it chose (or the driver alone), before reinforce."""
        if self.driver in ("play", "hide"):
            return [(self.driver, self.members[self.driver].decision)]
        return [("switch", self.members["switch"].decision),
                (self.chosen, self.members[self.chosen].decision)]

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None:
        for name, member in self.members.items():
            member.reinforce(rewards[name], name in learning, discovery)

    def population_sha256(self) -> dict[str, str]:
        return {n: m.cs.population().sha256() for n, m in self.members.items()}

    def classifier_systems(self) -> list[tuple[str, LearningCS]]:
        return [(n, m.cs) for n, m in self.members.items()]

    def close(self) -> None:
        for m in self.members.values():
            m.cs.close()


def _switch_bit(decision: Decision | None) -> int:
    """The basic CS's 1-bit message to CS-switch: the bit above the motor bits of its best
    winner's action (0 when nothing won)."""
    return (decision.winners[0].action >> 4) & 1 if decision and decision.winners else 0


class _Peer:
    """What the peers (no classifier system) share: no population, no CS in control."""

    def population_sha256(self) -> dict[str, str]:
        return {}

    def in_control(self) -> list[tuple[str, Decision | None]]:
        return []

    def classifier_systems(self) -> list[tuple[str, LearningCS]]:
        return []

    def close(self) -> None:
        """Nothing to release."""


class RandomAgent(_Peer):
    """Peer: uniform over the 16 composite moves."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]:
        left, right = self.rng.integers(0, 4, size=2)
        return int(left), int(right)

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None:
        """Learns nothing."""



class ControllerAgent(_Peer):
    """Peer: a hand-written world controller (the scripted reference, or one constant move)."""

    def __init__(self, controller: Controller, seed: int) -> None:
        self.controller = controller
        self.rng = np.random.default_rng(seed)

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]:
        return self.controller(sensors, self.rng)

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None:
        """Learns nothing."""


class TabularQ:
    """Epsilon-greedy tabular Q-learning over integer states and actions; greedy ties go to the
    lowest action.  The peer of the world agents and of the Gymnasium agent."""

    def __init__(self, states: int, actions: int, rng: np.random.Generator, alpha: float,
                 gamma: float, epsilon: float) -> None:
        self.q = np.zeros((states, actions))
        self.rng = rng
        self.alpha, self.gamma, self.epsilon = alpha, gamma, epsilon

    def choose(self, state: int, explore: bool) -> int:
        if explore and self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.q.shape[1]))
        row = self.q[state]
        return int(np.flatnonzero(row == row.max())[0])

    def update(self, state: int, action: int, reward: float, next_state: int | None) -> None:
        """One backup; `next_state` None: the episode ended there (nothing to bootstrap)."""
        future = 0.0 if next_state is None else self.gamma * self.q[next_state].max()
        self.q[state, action] += self.alpha * (reward + future - self.q[state, action])


class QLearningAgent(_Peer):
    """Peer: tabular Q-learning over the same sensor bits and the 16 moves (Dorigo and Bersini
    1994 show Q-learning as a simplified classifier system)."""

    def __init__(self, seed: int, play_only: bool, alpha: float = 0.2, gamma: float = 0.3,
                 epsilon: float = 0.1) -> None:
        self.play_only = play_only
        self.table = TabularQ(8 if play_only else 128, 16, np.random.default_rng(seed),
                              alpha, gamma, epsilon)
        self.last: tuple[int, int] | None = None
        self.learning = True

    def state_of(self, s: Sensors) -> int:
        """The table row of a sensor reading: the light bits only, or all seven."""
        bits = encode_play(s) if self.play_only else encode_monolithic(s)
        return bits & (0b111 if self.play_only else 0x7F)

    def act(self, sensors: Sensors, driver: str) -> tuple[int, int]:
        state = self.state_of(sensors)
        if self.last is not None and self.learning and self._pending is not None:
            self.table.update(*self.last, self._pending, state)
        action = self.table.choose(state, explore=self.learning)
        self.last = (state, action)
        self._pending = None
        return action >> 2, action & 3

    _pending: float | None = None

    def reinforce(self, rewards: dict[str, float], learning: tuple[str, ...],
                  discovery: bool = True) -> None:
        self.learning = bool(learning)
        self._pending = rewards["global"] if self.learning else None


def play_message(sensors: Sensors) -> int:
    """Fig. 11a's 5-bit message, padded with a 0 to k = 6 for the play-cs of Table 1."""
    return encode_play(sensors) << 1


def play_encoder(params: ICSParams) -> Callable[[Sensors], int]:
    """The play-cs's detector message: Fig. 11a's 5 bits as they are for k = 5 (CS-play's
    15-bit rules, footnote 7), padded to k = 6 otherwise."""
    return encode_play if params.k == PLAY_WIDTH else play_message


def build_agent(architecture: str, params: dict[str, ICSParams], seeds: dict[str, int],
                engine: CSBuilder, q_options: dict[str, float] | None = None,
                constant_move: int | None = None) -> Agent:
    """The agent of a configuration; every classifier system goes through `engine`.
    ``constant_move`` is the move of the "constant" peer (chosen by the runner)."""
    effector = Effector(seeds["effector"])
    if architecture == "play-cs":
        return SingleCS("global", engine.build(params["play-cs"], seeds["global"], "play-cs"),
                        play_encoder(params["play-cs"]), effector)
    if architecture == "monolithic":
        return SingleCS("global", engine.build(params["global"], seeds["global"], "global"),
                        encode_monolithic, effector)
    if architecture == "switch":
        play, hide, switch = (engine.build(params[n], seeds[n], n)
                              for n in ("play", "hide", "switch"))
        return SwitchArchitecture(play, hide, switch, effector)
    if architecture == "random":
        return RandomAgent(seeds["global"])
    if architecture in ("q-learning", "q-learning-play"):
        return QLearningAgent(seeds["global"], play_only=architecture == "q-learning-play",
                              **(q_options or {}))
    if architecture == "scripted":
        return ControllerAgent(scripted, seeds["global"])
    if architecture == "constant":
        if constant_move is None:
            raise ValueError("the constant architecture needs its move")
        return ControllerAgent(constant(constant_move), seeds["global"])
    raise ValueError(f"unknown architecture {architecture!r}")
