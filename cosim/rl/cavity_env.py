"""Gymnasium environment of the ventilation-cavity loop (paper Sections 3.2 and 5.4).

The cavity is `fmus.cavity.model.CavityModel`, the same code as the Cavity FMU, so that
the policy is trained on the model it later runs against. The vehicle follows a prescribed
trajectory (ideal depth control): constant speed, constant depth rate, attitude along the
flight path, no side force on the cavitator. See docs/dqn.md for the choices.

## Description

Hold the cavity length at `length_ref` (1.8 m) by choosing one of six ventilation mass
flows every `decision_interval` (0.05 s) while the vehicle changes depth.

## Action Space

`Discrete(6)`: the index of the ventilation level, `LEVELS` (kg/s).

| Num | Mass flow (g/s) |
|-----|-----------------|
| 0   | 0               |
| 1   | 1.0             |
| 2   | 4.47            |
| 3   | 20.0            |
| 4   | 89.4            |
| 5   | 400             |

## Observation Space

`Box(3,)`, float32, `(raw - OBS_OFFSET) / OBS_SCALE`:

| Num | Observation   | Raw range        | Offset     | Scale            | Normalised range |
|-----|---------------|------------------|------------|------------------|------------------|
| 0   | depth         | 0 .. 25 m        | 12.5 m     | 12.5 m           | -1 .. 1          |
| 1   | speed         | 55 .. 85 m/s     | 70 m/s     | 15 m/s           | -1 .. 1          |
| 2   | cavity length | 0 .. inf m       | length_ref | 0.2 length_ref   | -5 .. inf        |

The length scale is the termination band, so a live episode sees -1 .. 1 in all three.

## Rewards

`r = 20 (1 - 10 |L - L_ref| / L_ref) decision_interval` per step, with L the length at the
end of the step: at most 100 per 5 s episode, zero at 10 % error, negative beyond.

## Starting State

Speed U(55, 85) m/s, depth U(0, 20) m, depth rate U(-2, 2) m/s (positive down), drawn from
`self.np_random`. The cavity starts steady under the flow that holds `length_ref` at the
initial depth and speed (where the natural cavity is already longer, the natural cavity).

## Episode End

- Termination: `|L - L_ref| / L_ref > termination_error` (0.2), or the cavity is shorter
  than the body (0.8 m), or the cavity model fails (reward as for L = 0).
- Truncation: the episode time reaches `episode_time` (5 s).

The depth is clipped to [0, 25] m: the vehicle levels off at the surface or at 25 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fmus.cavity.model import (
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)
from fmus.common import constants
from fmus.common.errors import ModelValidityError

LEVELS = np.array([0.0, 1e-3, 1e-3 * 400 ** 0.25, 20e-3, 1e-3 * 400 ** 0.75, 0.4])
"""Ventilation levels, kg/s: 0 and 1..400 g/s log-spaced (ratio 4.47). The steady flow that
holds 1.8 m spans 0 (natural cavity long enough, shallow and fast) to 249 g/s (20 m,
55 m/s) over the episode envelope and 361 g/s at the 25 m clip, so every reachable state
lies between two levels (docs/dqn.md)."""

DEPTH_LIMITS = (0.0, 25.0)
"""m: the trajectory is clipped here (20 m + 2 m/s x 5 s would reach 30 m)."""


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines the task; defaults are the paper's and docs/dqn.md's."""

    length_ref: float = constants.CAVITY_LENGTH_REF
    decision_interval: float = 0.05
    episode_time: float = 5.0
    cavity_dt: float = 5e-4
    """Internal step of the cavity model in training; the FMU's is 1e-4 s (docs/dqn.md
    measures the length difference)."""
    termination_error: float = 0.2
    speed_range: tuple[float, float] = (55.0, 85.0)
    depth_range: tuple[float, float] = (0.0, 20.0)
    depth_rate_range: tuple[float, float] = (-2.0, 2.0)
    depth_limits: tuple[float, float] = DEPTH_LIMITS

    def __post_init__(self) -> None:
        ratio = self.decision_interval / self.cavity_dt
        if not (self.cavity_dt > 0.0 and ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"decision_interval = {self.decision_interval!r} s must be a "
                             f"positive integer multiple of cavity_dt = {self.cavity_dt!r} s")
        if not (self.episode_time > 0.0 and self.length_ref > 0.0
                and self.termination_error > 0.0):
            raise ValueError("episode_time, length_ref and termination_error must be > 0")


def observation_scaling(length_ref: float, termination_error: float = 0.2,
                        depth_limits: tuple[float, float] = DEPTH_LIMITS,
                        speed_range: tuple[float, float] = (55.0, 85.0),
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(offset, scale) of the raw state (depth, speed, length); see the module table."""
    offset = np.array([0.5 * sum(depth_limits), 0.5 * sum(speed_range), length_ref])
    scale = np.array([0.5 * (depth_limits[1] - depth_limits[0]),
                      0.5 * (speed_range[1] - speed_range[0]), termination_error * length_ref])
    return offset, scale


def step_reward(length: float, length_ref: float, dt: float) -> float:
    """The paper's per-step reward, r = 20 (1 - 10 |L - L_ref| / L_ref) dt."""
    return 20.0 * (1.0 - 10.0 * abs(length - length_ref) / length_ref) * dt


class CavityLengthEnv(gym.Env):
    """Cavity-length regulation by discrete ventilation levels; see the module docstring."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, levels: np.ndarray | None = None,
                 cavity_params: CavityParams | None = None, **overrides: Any) -> None:
        base = config or EnvConfig()
        self.config = EnvConfig(**{**base.__dict__, **overrides})
        cfg = self.config
        self.levels = np.asarray(LEVELS if levels is None else levels, dtype=np.float64)
        self.cavity_params = cavity_params or CavityParams(dt=cfg.cavity_dt)
        if self.cavity_params.dt != cfg.cavity_dt:
            raise ValueError(f"cavity_params.dt = {self.cavity_params.dt} differs from "
                             f"cavity_dt = {cfg.cavity_dt}")
        self.obs_offset, self.obs_scale = observation_scaling(
            cfg.length_ref, cfg.termination_error, cfg.depth_limits, cfg.speed_range)
        self.action_space = spaces.Discrete(len(self.levels))
        low = ((np.array([cfg.depth_limits[0], cfg.speed_range[0], 0.0]) - self.obs_offset)
               / self.obs_scale)
        high = np.array([1.0, 1.0, np.inf])
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                            dtype=np.float32)
        self._steps_per_decision = round(cfg.decision_interval / cfg.cavity_dt)
        self._model = CavityModel(self.cavity_params)
        self._inputs = CavityInputs()
        self._time = 0.0
        self._x = 0.0
        self._depth = 0.0
        self._speed = 70.0
        self._rate = 0.0
        self._flow = 0.0

    # ------------------------------------------------------------------ helpers
    def _observe(self) -> np.ndarray:
        raw = np.array([self._depth, self._speed, self._model.length])
        return ((raw - self.obs_offset) / self.obs_scale).astype(np.float32)

    def _info(self) -> dict[str, float]:
        return {"time": self._time, "depth": self._depth, "speed": self._speed,
                "depth_rate": self._rate, "length": self._model.length,
                "mass_flow": self._flow}

    def _set_inputs(self, rate: float) -> None:
        """Inputs for flight at `rate` (m/s, positive down) from the current point."""
        vx = math.sqrt(self._speed ** 2 - rate ** 2)
        vy = -rate
        inp = self._inputs
        inp.cavitator_position = np.array([self._x, -self._depth, 0.0])
        inp.cavitator_velocity = np.array([vx, vy, 0.0])
        inp.attitude = np.array([0.0, math.atan2(vy, vx), 0.0])
        inp.ventilation_mass_flow = self._flow

    def _fly(self, n: int) -> None:
        """n cavity steps along the clipped depth trajectory, splitting at a level-off."""
        dt = self.cavity_params.dt
        lo, hi = self.config.depth_limits
        while n > 0:
            rate = self._rate
            if (rate > 0.0 and self._depth >= hi) or (rate < 0.0 and self._depth <= lo):
                rate = 0.0
            if rate != 0.0:
                to_limit = ((hi - self._depth) if rate > 0.0 else (self._depth - lo)) / abs(rate)
                chunk = min(n, max(1, math.ceil(to_limit / dt - 1e-9)))
            else:
                chunk = n
            self._set_inputs(rate)
            self._model.advance(chunk * dt, self._inputs)
            vx = self._inputs.cavitator_velocity[0]
            self._x += vx * chunk * dt
            self._depth = min(max(self._depth + rate * chunk * dt, lo), hi)
            n -= chunk

    # -------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, float]]:
        """Draw a scenario (or take `options` speed / depth / depth_rate) and start the
        cavity steady at the reference length."""
        super().reset(seed=seed)
        cfg = self.config
        rng = self.np_random
        speed = float(rng.uniform(*cfg.speed_range))
        depth = float(rng.uniform(*cfg.depth_range))
        rate = float(rng.uniform(*cfg.depth_rate_range))
        options = options or {}
        self._speed = float(options.get("speed", speed))
        self._depth = float(options.get("depth", depth))
        self._rate = float(options.get("depth_rate", rate))
        self._time, self._x = 0.0, 0.0
        self._flow = steady_ventilation_for_length(cfg.length_ref, self._depth, self._speed,
                                                   self.cavity_params)
        self._set_inputs(self._rate)
        self._model.initialize(self._inputs)
        return self._observe(), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, float]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        cfg = self.config
        self._flow = float(self.levels[int(action)])
        try:
            self._fly(self._steps_per_decision)
            length = self._model.length
            failed = False
        except ModelValidityError:
            # a blown-up cavity is the worst outcome: score it as no cavity at all
            length, failed = 0.0, True
        self._time += cfg.decision_interval
        error = abs(length - cfg.length_ref) / cfg.length_ref
        reward = step_reward(length, cfg.length_ref, cfg.decision_interval)
        terminated = bool(failed or error > cfg.termination_error
                          or length < self.cavity_params.body_length)
        truncated = bool(not terminated
                         and self._time >= cfg.episode_time - 1e-9 * cfg.episode_time)
        obs = self._observe() if not failed else self._failed_observation()
        return obs, float(reward), terminated, truncated, self._info()

    def _failed_observation(self) -> np.ndarray:
        raw = np.array([self._depth, self._speed, 0.0])
        return ((raw - self.obs_offset) / self.obs_scale).astype(np.float32)

    # ------------------------------------------------------------- access
    @property
    def model(self) -> CavityModel:
        """The cavity model (read-only use: lengths, pressures for plots and tests)."""
        return self._model
