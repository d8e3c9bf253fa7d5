"""Parameters of one classifier system, validated once at the edge (docs/design.md section 2).

Defaults follow docs/design.md (after Goldberg's SCS); every one is settable from config and a bad
value raises ConfigError naming the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from alecsys_net.errors import ConfigError

__all__ = ["ICSParams"]


@dataclass(frozen=True, slots=True)
class ICSParams:
    """One ICS: message format, performance system, credit, GA and ICS extras."""

    k: int = 9
    """Bits per message, condition and action (k <= 64)."""
    tag_bits: int = 2
    """Leading tag bits of every message (0 or 2). With 2: detector messages carry tag 00, a
    posted message that caused the action 10, one that did not 01; an action is a motor
    message iff its first tag bit is 1."""
    effector_bits: int = 4
    """Low bits of an action that the effector reads (the motor command); messages whose
    effector bits differ from the applied one conflict with it."""
    motor_tag: bool = True
    """With tag_bits = 2, which winners propose a move.  True: an action is a motor message
    iff its first tag bit is 1 (half of the random rules are internal-only).  False: every
    winner's action proposes a move and the tags only say, once it is posted, whether it
    caused the action (section 4.5's "a message that caused an action and one which did
    not").  No effect with tag_bits = 0, where every action is a motor proposal."""
    message_list: int = 1
    """L: message-list length and the number of auction winners per cycle."""
    population: int = 300
    initial_strength: float = 10.0
    p_dont_care: float = 0.5
    c_bid: float = 0.1
    b1: float = 0.5
    b2: float = 0.5
    bid_noise: float = 0.075
    bid_tax: float = 0.01
    life_tax: float = 0.0
    active_threshold: float = 0.5
    """Rules whose strength falls below this leave the active set (dynamic rule set)."""
    steady_window: int = 50
    """k of the steady-state detector."""
    ga_share: float = 0.2
    """Fraction of the population replaced by one GA round (2m children)."""
    p_crossover: float = 1.0
    p_mutation: float = 0.02
    mutespec_k: float = 1.25
    mutespec: bool = True
    ga: bool = True
    cover: bool = False
    """When no motor message wins, replace the weakest rule by one that matches the detector
    message (each bit kept with probability 1 - p_dont_care, the rest '#') with a random motor
    action.  Not in the paper (off in its profile); the tuned profile turns it on."""
    min_ga_interval: int = 0
    """Cycles that must pass after a GA round before the detector may trigger again, on top of
    the 2k+1 cycles of history it needs (0: the detector alone decides)."""
    implicit_bucket_brigade: bool = False
    """Each surviving winner pays its bid to all of the previous cycle's surviving winners
    (Wilson's implicit bucket brigade) instead of to the posters of the messages it matched;
    `ClassifierSystem.end_episode()` forgets them, so an episode's end pays nothing forward.
    Not in the paper: it carries credit back over the steps of tasks whose reward comes late
    with L = 1, where no internal message is ever posted."""

    def __post_init__(self) -> None:
        _check_int("k", self.k, 2, 64)
        if self.tag_bits not in (0, 2):
            raise ConfigError(f"tag_bits must be 0 or 2, got {self.tag_bits!r}")
        _check_int("effector_bits", self.effector_bits, 1, self.k - self.tag_bits)
        _check_int("message_list", self.message_list, 1, 64)
        _check_int("population", self.population, 1, 10**8)
        _check_int("steady_window", self.steady_window, 1, 10**6)
        _check_int("min_ga_interval", self.min_ga_interval, 0, 10**9)
        for name in ("p_dont_care", "bid_tax", "life_tax", "ga_share", "p_crossover",
                     "p_mutation"):
            _check_float(name, getattr(self, name), 0.0, 1.0)
        for name in ("c_bid", "b1", "b2", "bid_noise", "mutespec_k", "initial_strength"):
            _check_float(name, getattr(self, name), 0.0, math.inf)
        _check_float("active_threshold", self.active_threshold, -math.inf, math.inf)
        for name in ("ga", "mutespec", "cover", "implicit_bucket_brigade", "motor_tag"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")

    @property
    def children_per_ga(self) -> int:
        """2m: an even number of children, at least 2, at most the population."""
        two_m = 2 * max(1, round(self.ga_share * self.population / 2))
        return min(two_m, self.population - self.population % 2)

    def replace(self, **changes: Any) -> ICSParams:
        return dataclasses.replace(self, **changes)

    def to_mapping(self) -> dict[str, Any]:
        """The fields as a plain mapping, for files and messages (`from_mapping` reads it
        back); a field added after files were first written is left out at its default."""
        out = dataclasses.asdict(self)
        for name in OMITTED_AT_DEFAULT:
            if out[name] == _DEFAULTS[name]:
                del out[name]
        return out

    @classmethod
    def from_mapping(cls, values: dict[str, Any], where: str = "params") -> ICSParams:
        """Build from a plain mapping (parsed YAML/JSON), naming unknown keys."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(str(k) for k in values if k not in known)  # keys from a file may
        # be anything msgpack or YAML allows: name them, never crash on them
        if unknown:
            raise ConfigError(f"{where}: unknown parameter(s) {', '.join(unknown)}; "
                              f"known: {', '.join(sorted(known))}")
        try:
            return cls(**values)
        except TypeError as err:
            raise ConfigError(f"{where}: {err}") from err


OMITTED_AT_DEFAULT = ("motor_tag",)
"""Fields added after checkpoints and saved populations were first written: `to_mapping`
leaves them out while at their default, so such a file keeps its bytes and the code before
the field still reads it."""
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ICSParams)}


def _check_int(name: str, value: object, low: int, high: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"{name} must be in [{low}, {high}], got {value}")


def _check_float(name: str, value: object, low: float, high: float) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    if not (low <= float(value) <= high) or math.isnan(float(value)):
        raise ConfigError(f"{name} must be in [{low}, {high}], got {value}")
