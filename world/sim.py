"""The arena, the moving light, the predator and the mouse: one deterministic cycle at a time.

A cycle: the mouse senses (pose, light, lair, predator) -> the controller picks (left, right)
-> the mouse moves (clamped to the arena) -> the light moves (bouncing off walls) -> the
predator schedule advances. `step` reports what RP-play and RP-hide need to judge the move.
All randomness (start positions, predator jitter) comes from one numpy Generator seeded by
`reset(seed)`, and `state_dict`/`load_state` capture it, so runs replay and resume exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from alecsys_net.world.config import WorldConfig
from alecsys_net.world.motion import STAY, Pose, clamp, move
from alecsys_net.world.sensors import Region, Sensors, region_of

STATE_SCHEMA = 1


@dataclass(frozen=True)
class Scene:
    """Everything a picture of one instant needs (plain floats, cheap to send)."""

    mouse: Pose
    light: tuple[float, float]
    predator: bool
    cycle: int


@dataclass(frozen=True)
class StepOutcome:
    """The result of one move, with the verdicts of the reinforcement programs (paper 4.6).

    `predator`, `play_ok` and `hide_ok` refer to the situation the mouse sensed before moving,
    so a reactive controller is judged on exactly the bits it saw.
    """

    sensors: Sensors
    play_ok: bool
    hide_ok: bool
    predator: bool
    scene: Scene

    @property
    def global_ok(self) -> bool:
        """Correct with respect to the current goal: hide when the predator is heard, else play."""
        return self.hide_ok if self.predator else self.play_ok

    @property
    def cycle(self) -> int:
        """Cycles completed after this move."""
        return self.scene.cycle


_Sensed = tuple[Pose, tuple[float, float], bool, WorldConfig, Sensors]
"""A sensor reading and the (immutable) objects it was computed from."""


class World:
    """The simulated AutoNoMouse world; `reset(seed)` before the first `step`."""

    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config if config is not None else WorldConfig()
        self._rng = np.random.default_rng(0)
        self._pose = Pose(0.0, 0.0, 0.0)
        self._light = (0.0, 0.0)
        self._velocity = (0.0, 0.0)
        self._predator = False
        self._toggle_at = 0
        self._cycle = 0
        self._ready = False
        self._last_sensed: _Sensed | None = None

    # --- public API -------------------------------------------------------------------------
    def reset(self, seed: int) -> Sensors:
        """Start a new run: random light start and direction, the mouse behind the light or
        anywhere (`mouse_start`), predator absent (except in the "always" and "episodic"
        modes).  The random draws are the same for both starts."""
        cfg = self.config
        self._rng = np.random.default_rng(seed)
        self._pose = Pose(self._uniform(cfg.arena_width), self._uniform(cfg.arena_height),
                          float(self._rng.uniform(-math.pi, math.pi)))
        self._light = (self._uniform(cfg.arena_width), self._uniform(cfg.arena_height))
        angle = float(self._rng.uniform(-math.pi, math.pi))
        self._velocity = (cfg.light_speed * math.cos(angle), cfg.light_speed * math.sin(angle))
        if cfg.mouse_start == "light":
            self._pose = self._clamped(Pose(self._light[0] - self._velocity[0],
                                            self._light[1] - self._velocity[1], angle))
        self._predator = cfg.predator_mode == "always"
        self._cycle = 0
        self._toggle_at = self._absence()
        if cfg.predator_mode == "episodic":
            self._predator = bool(self._rng.random() < 0.5)
        self._ready = True
        return self.sensors()

    def step(self, left: int, right: int) -> StepOutcome:
        """Apply one motor command pair (each 0..3) and advance the world one cycle."""
        if not self._ready:
            raise RuntimeError("World.step() before reset(seed)")
        before = self.sensors()
        start = self._pose
        light0 = self._light
        cfg = self.config
        self._pose = self._clamped(move(start, left, right, cfg.step_length * cfg.speed_factor,
                                        cfg.wheel_base * cfg.speed_factor, cfg.kinematics))
        self._advance_light()
        play_ok = self._judge_play(start, light0)
        hide_ok = self._judge_hide(start, before.lair_far, left, right)
        self._cycle += 1
        self._advance_predator()
        return StepOutcome(self.sensors(), play_ok, hide_ok, before.predator, self.scene())

    def try_move(self, left: int, right: int) -> StepOutcome:
        """What `step(left, right)` would give, leaving the world as it was: lets a probe ask
        every move's verdict in one situation (bench/world_learnability.py, the tests)."""
        draws = self.config.predator_mode == "periodic"  # only its schedule draws in a step
        rng_state = self._rng.bit_generator.state if draws else None
        kept = (self._pose, self._light, self._velocity, self._predator, self._toggle_at,
                self._cycle)
        try:
            return self.step(left, right)
        finally:
            (self._pose, self._light, self._velocity, self._predator, self._toggle_at,
             self._cycle) = kept
            if rng_state is not None:
                self._rng.bit_generator.state = rng_state

    def sensors(self) -> Sensors:
        """The seven sensor bits for the current state.  A step senses the state the previous
        step ended in, so the last reading is kept for as long as the very objects it was
        computed from (pose, light, predator flag, config) are the world's: every change of
        state assigns new ones, whichever method makes it."""
        pose, light, predator, cfg = self._pose, self._light, self._predator, self.config
        last = self._last_sensed
        if (last is not None and last[0] is pose and last[1] is light and last[2] is predator
                and last[3] is cfg):
            return last[4]
        x, y, heading = pose
        lx, ly = light
        cx, cy = cfg.lair_centre
        sensed = Sensors(
            light_pos=region_of(lx - x, ly - y, heading),
            light_far=math.hypot(lx - x, ly - y) >= cfg.light_close,
            lair_pos=region_of(cx - x, cy - y, heading),
            lair_far=math.hypot(cx - x, cy - y) >= cfg.lair_close,
            predator=predator,
        )
        self._last_sensed = (pose, light, predator, cfg, sensed)
        return sensed

    def scene(self) -> Scene:
        """Positions for drawing."""
        return Scene(self._pose, self._light, self._predator, self._cycle)

    @property
    def cycle(self) -> int:
        """Cycles completed since reset."""
        return self._cycle

    def place(self, mouse: Pose | None = None, light: tuple[float, float] | None = None,
              velocity: tuple[float, float] | None = None, predator: bool | None = None) -> None:
        """Put objects at chosen places (hand-made test scenes); unspecified parts stay."""
        if mouse is not None:
            self._pose = Pose(float(mouse[0]), float(mouse[1]), float(mouse[2]))
        if light is not None:
            self._light = (float(light[0]), float(light[1]))
        if velocity is not None:
            self._velocity = (float(velocity[0]), float(velocity[1]))
        if predator is not None:
            self._predator = predator
        self._ready = True

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as msgpack-able plain types."""
        rng_state = self._rng.bit_generator.state
        return {
            "schema": STATE_SCHEMA,
            "config": self.config.to_dict(),
            "cycle": self._cycle,
            "mouse": list(self._pose),
            "light": list(self._light),
            "velocity": list(self._velocity),
            "predator": self._predator,
            "toggle_at": self._toggle_at,
            "rng": _stringify_big_ints(rng_state),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore a `state_dict` (the config must match this world's)."""
        if state.get("schema") != STATE_SCHEMA:
            raise ValueError(f"world state schema {state.get('schema')!r} != {STATE_SCHEMA}")
        if WorldConfig.from_dict(dict(state["config"])) != self.config:
            raise ValueError("world state was saved with a different WorldConfig")
        self._cycle = int(state["cycle"])
        mx, my, mh = state["mouse"]
        self._pose = Pose(float(mx), float(my), float(mh))
        self._light = (float(state["light"][0]), float(state["light"][1]))
        self._velocity = (float(state["velocity"][0]), float(state["velocity"][1]))
        self._predator = bool(state["predator"])
        self._toggle_at = int(state["toggle_at"])
        rng = np.random.default_rng()
        rng.bit_generator.state = _restore_big_ints(state["rng"])
        self._rng = rng
        self._ready = True

    # --- internals --------------------------------------------------------------------------
    def _uniform(self, high: float) -> float:
        return float(self._rng.uniform(0.0, high))

    def _clamped(self, pose: Pose) -> Pose:
        cfg = self.config
        return Pose(clamp(pose.x, 0.0, cfg.arena_width), clamp(pose.y, 0.0, cfg.arena_height),
                    pose.heading)

    def _advance_light(self) -> None:
        x, vx = _bounce(self._light[0] + self._velocity[0], self._velocity[0],
                        self.config.arena_width)
        y, vy = _bounce(self._light[1] + self._velocity[1], self._velocity[1],
                        self.config.arena_height)
        self._light, self._velocity = (x, y), (vx, vy)

    def _judge_play(self, start: Pose, light0: tuple[float, float]) -> bool:
        """RP-play: the distance to the light did not increase (see WorldConfig.play_judge)."""
        before = math.dist((start.x, start.y), light0)
        judge = self.config.play_judge
        target = self._light if judge in ("chase", "cycle") else light0
        after = math.dist((self._pose.x, self._pose.y), target)
        if judge == "cycle":
            return after < before + self.config.play_tolerance * self.config.step_length
        if judge == "approach":
            close = self.config.light_close
            return after < close if before < close else after < before
        return after <= before

    def _judge_hide(self, start: Pose, lair_far: bool, left: int, right: int) -> bool:
        """RP-hide: lair far -> the move got nearer its centre; lair close -> the mouse stayed."""
        if not lair_far:
            return left == STAY and right == STAY
        centre = self.config.lair_centre
        return math.dist((self._pose.x, self._pose.y), centre) < math.dist((start.x, start.y),
                                                                           centre)

    def _advance_predator(self) -> None:
        if self.config.predator_mode != "periodic" or self._cycle < self._toggle_at:
            return
        self._predator = not self._predator
        wait = self.config.predator_duration if self._predator else self._absence()
        self._toggle_at = self._cycle + wait

    def _absence(self) -> int:
        cfg = self.config
        gap = cfg.predator_period - cfg.predator_duration
        jitter = int(self._rng.integers(-cfg.predator_jitter, cfg.predator_jitter + 1))
        return gap + jitter


def _bounce(pos: float, vel: float, size: float) -> tuple[float, float]:
    """Reflect a coordinate that left [0, size] back inside, flipping its velocity each time."""
    while pos < 0.0 or pos > size:
        if pos < 0.0:
            pos, vel = -pos, -vel
        else:
            pos, vel = 2.0 * size - pos, -vel
    return pos, vel


def _stringify_big_ints(value: Any) -> Any:
    """msgpack holds at most 64-bit ints; PCG64's 128-bit state travels as decimal strings."""
    if isinstance(value, dict):
        return {k: _stringify_big_ints(v) for k, v in value.items()}
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 2**63:
        return {"bigint": str(value)}
    return value


def _restore_big_ints(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {"bigint"}:
            return int(value["bigint"])
        return {k: _restore_big_ints(v) for k, v in value.items()}
    return value


__all__ = ["Region", "Scene", "Sensors", "StepOutcome", "World"]
