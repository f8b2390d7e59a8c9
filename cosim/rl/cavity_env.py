"""Gymnasium environment of the ventilation-cavity loop (paper Sections 3.2 and 5.4).

The cavity is `fmus.cavity.model.CavityModel`, the same code as the Cavity FMU, flown
through a `cosim.rl.episodes.Scenario` by `episodes.Flight` (ideal depth control, speed and
ambient-pressure disturbances). The observation is computed by the policy's own code
(`fmus.controllers.dqn_policy.raw_features`), so that the FMU sees what training saw. See
docs/dqn.md for the choices.

## Description

Hold the cavity length at `length_ref` (1.8 m) by choosing one of the ventilation actions
every `decision_interval` (0.05 s) while the vehicle changes depth and the speed and the
ambient pressure vary.

## Action Space

`Discrete(9)` (`level_mode` "feedforward", default): the mass flow is `FF_LEVELS[a]` times
the steady-flow feed-forward `steady_ventilation_flow(depth', speed', length_ref)`
(fmus/controllers/ventilation.py, the flow that holds a steady cavity of the reference),
taken `feedforward_lead` (1 s) ahead: depth' = depth + lead d(depth)/dt, speed' likewise,
with the observed rates (`dqn_policy.action_flow`).

| Num | Factor on the feed-forward |
|-----|----------------------------|
| 0   | 0 (no air)                 |
| 1   | 0.25                       |
| 2   | 0.5                        |
| 3   | 0.8                        |
| 4   | 1.0                        |
| 5   | 1.25                       |
| 6   | 2                          |
| 7   | 4                          |
| 8   | 8                          |

`level_mode` "absolute" (the paper's design): `Discrete(6)`, `LEVELS` = 0, 1.0, 4.47, 20.0,
89.4, 400 g/s.

## Observation Space

`Box(6,)` float32 (`features` "state_rates", default), `clip((raw - offset) / scale, -10, 10)`:

| Num | Observation              | Offset     | Scale          |
|-----|--------------------------|------------|----------------|
| 0   | depth (sensed), m        | 12.5       | 12.5           |
| 1   | speed, m/s               | 70         | 15             |
| 2   | cavity length, m         | length_ref | 0.2 length_ref |
| 3   | cavity length rate, m/s  | 0          | 1              |
| 4   | depth rate (sensed), m/s | 0          | 5              |
| 5   | speed rate, m/s2         | 0          | 10             |

The rates are taken between two decisions (0 at the first). `features` "state": the
first three only (the paper's observation). The sensed depth is the hydrostatic depth of
the ambient pressure (Eq. 59's convention).

## Rewards

`r = 20 (1 - 10 |L - L_ref| / L_ref) decision_interval` per step, with L the length at the
end of the step: at most 100 per 5 s episode, zero at 10 % error, negative beyond (the
paper's reward, for every scenario kind).

## Starting State

`scenario` "paper" (default, the paper's test): speed U(55, 85) m/s, depth U(0, 20) m, depth
rate U(-2, 2) m/s, the cavity steady at `length_ref`. "wide" (training): the same envelope,
starts natural, at the reference or at a drawn length, and sinusoidal or step disturbances
of speed and pressure (`episodes.sample_scenario`). `reset(options={"scenario": ...})` runs
a given `Scenario`; `options` may also fix `speed`, `depth`, `depth_rate` of the drawn one.

## Episode End

- Termination: once the cavity has been inside the band `termination_error` (0.2) the
  episode ends when it leaves it (a start outside the band is not penalised by an end);
  at any time when the error exceeds 1 (L > 2 L_ref), the cavity is shorter than the body
  (0.8 m) after having been inside the band, or the cavity model fails (reward as for
  L = 0).
- Truncation: the episode time reaches `episode_time` (5 s).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cosim.rl.episodes import DEPTH_LIMITS, Flight, sample_scenario, step_reward
from fmus.cavity.model import CavityModel, CavityParams
from fmus.common import constants
from fmus.common.errors import ModelInputError, ModelValidityError
from fmus.controllers.dqn_policy import FEATURES, LEVEL_MODES, action_flow, raw_features
from fmus.controllers.dqn_policy import OBS_CLIP as DQN_OBS_CLIP

LEVELS = np.array([0.0, 1e-3, 1e-3 * 400 ** 0.25, 20e-3, 1e-3 * 400 ** 0.75, 0.4])
"""The paper-style absolute ventilation levels, kg/s: 0 and 1..400 g/s log-spaced (ratio
4.47), spanning the 0..361 g/s that 1.8 m needs over the envelope (docs/dqn.md)."""

FF_LEVELS = np.array([0.0, 0.25, 0.5, 0.8, 1.0, 1.25, 2.0, 4.0, 8.0])
"""Factors on the steady-flow feed-forward: fine around 1 to hold, up to 8 to grow a natural
cavity to the reference within a few tenths of a second (docs/dqn.md)."""

OBS_CLIP = DQN_OBS_CLIP


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines the task. Defaults: the paper's test episodes with the
    shipped policy's observation and actions; training uses scenario "wide" (docs/dqn.md)."""

    length_ref: float = constants.CAVITY_LENGTH_REF
    decision_interval: float = 0.05
    episode_time: float = 5.0
    cavity_dt: float = 5e-4
    """Internal step of the cavity model in training; the FMU's is 1e-4 s (docs/dqn.md
    measures the length difference)."""
    input_dt: float = 5e-3
    """s between refreshes of the prescribed speed, depth and pressure (within a decision)."""
    termination_error: float = 0.2
    scenario: str = "paper"
    """"paper" (the paper's episodes, its test) or "wide" (training; cosim.rl.episodes.
    sample_scenario)."""
    features: str = "state_rates"
    level_mode: str = "feedforward"
    feedforward_lead: float = 1.0
    """s: the feed-forward is the steady flow of the state this far ahead along the
    observed rates (the gas-fill time constant of the cavity, docs/dqn.md); 0: none."""
    speed_range: tuple[float, float] = (55.0, 85.0)
    depth_range: tuple[float, float] = (0.0, 20.0)
    depth_rate_range: tuple[float, float] = (-2.0, 2.0)
    depth_limits: tuple[float, float] = DEPTH_LIMITS

    def __post_init__(self) -> None:
        for fast, slow, names in ((self.cavity_dt, self.input_dt, "input_dt / cavity_dt"),
                                  (self.input_dt, self.decision_interval,
                                   "decision_interval / input_dt")):
            ratio = slow / fast
            if not (fast > 0.0 and ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9):
                raise ValueError(f"{names} = {slow!r} / {fast!r} must be a positive integer")
        if not (self.episode_time > 0.0 and self.length_ref > 0.0
                and self.termination_error > 0.0):
            raise ValueError("episode_time, length_ref and termination_error must be > 0")
        if self.scenario not in ("paper", "wide"):
            raise ValueError(f"scenario = {self.scenario!r} must be 'paper' or 'wide'")
        if self.features not in FEATURES:
            raise ValueError(f"features = {self.features!r} must be one of {sorted(FEATURES)}")
        if self.level_mode not in LEVEL_MODES:
            raise ValueError(f"level_mode = {self.level_mode!r} must be one of {LEVEL_MODES}")


def observation_scaling(length_ref: float, termination_error: float = 0.2,
                        depth_limits: tuple[float, float] = DEPTH_LIMITS,
                        speed_range: tuple[float, float] = (55.0, 85.0),
                        features: str = "state") -> tuple[np.ndarray, np.ndarray]:
    """(offset, scale) of the raw features; see the module table."""
    offset = [0.5 * sum(depth_limits), 0.5 * sum(speed_range), length_ref]
    scale = [0.5 * (depth_limits[1] - depth_limits[0]),
             0.5 * (speed_range[1] - speed_range[0]), termination_error * length_ref]
    if features == "state_rates":
        offset += [0.0, 0.0, 0.0]
        scale += [1.0, 5.0, 10.0]
    return np.array(offset), np.array(scale)


class CavityLengthEnv(gym.Env):
    """Cavity-length regulation by discrete ventilation actions; see the module docstring."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, levels: np.ndarray | None = None,
                 cavity_params: CavityParams | None = None, **overrides: Any) -> None:
        base = config or EnvConfig()
        self.config = EnvConfig(**{**base.__dict__, **overrides})
        cfg = self.config
        default = FF_LEVELS if cfg.level_mode == "feedforward" else LEVELS
        self.levels = np.asarray(default if levels is None else levels, dtype=np.float64)
        self.cavity_params = cavity_params or CavityParams(dt=cfg.cavity_dt)
        if self.cavity_params.dt != cfg.cavity_dt:
            raise ValueError(f"cavity_params.dt = {self.cavity_params.dt} differs from "
                             f"cavity_dt = {cfg.cavity_dt}")
        self.obs_offset, self.obs_scale = observation_scaling(
            cfg.length_ref, cfg.termination_error, cfg.depth_limits, cfg.speed_range,
            cfg.features)
        self.action_space = spaces.Discrete(len(self.levels))
        n = len(self.obs_offset)
        self.observation_space = spaces.Box(np.full(n, -OBS_CLIP, np.float32),
                                            np.full(n, OBS_CLIP, np.float32), dtype=np.float32)
        self._flight: Flight | None = None
        self._previous: tuple[float, float, float] | None = None
        self._armed = False
        self._flow = 0.0
        self._rates = (0.0, 0.0)

    # ------------------------------------------------------------------ helpers
    def _sensed(self) -> tuple[float, float, float]:
        f = self.flight
        return f.sensed_depth(), f.speed(), f.length

    def _observe(self, length: float | None = None) -> np.ndarray:
        depth, speed, measured = self._sensed()
        length = measured if length is None else length
        raw = raw_features(self.config.features, depth, speed, length, self._previous,
                           self.config.decision_interval)
        self._rates = (float(raw[4]), float(raw[5])) if raw.shape[0] == 6 else (0.0, 0.0)
        obs = np.clip((raw - self.obs_offset) / self.obs_scale, -OBS_CLIP, OBS_CLIP)
        return obs.astype(np.float32)

    def _info(self, length: float | None = None) -> dict[str, Any]:
        f = self.flight
        return {"time": f.time, "depth": f.scenario.depth_at(f.time),
                "sensed_depth": f.sensed_depth(), "speed": f.speed(),
                "depth_rate": f.scenario.depth_rate,
                "length": f.length if length is None else length, "mass_flow": self._flow,
                "scenario": f.scenario}

    def flow_of(self, action: int) -> float:
        """Mass flow, kg/s, of `action` in the current state."""
        depth, speed, _ = self._sensed()
        lead = self.config.feedforward_lead if self.config.features == "state_rates" else 0.0
        return action_flow(self.config.level_mode, float(self.levels[int(action)]), depth,
                           speed, self.config.length_ref, lead, *self._rates)

    # -------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a scenario (or take options["scenario"]; options speed / depth / depth_rate
        override the drawn one's) and build its initial cavity."""
        super().reset(seed=seed)
        cfg = self.config
        options = options or {}
        scenario = options.get("scenario")
        if scenario is None:
            scenario = sample_scenario(self.np_random, cfg.scenario)
            fixed = {k: float(options[k]) for k in ("speed", "depth", "depth_rate")
                     if k in options}
            if fixed:
                scenario = replace(scenario, **fixed)
        self._flight = Flight(scenario, self.cavity_params, length_ref=cfg.length_ref,
                              input_dt=cfg.input_dt)
        self._flight.start()
        self._flow = self._flight.start_flow
        self._previous = None
        error = abs(self._flight.length - cfg.length_ref) / cfg.length_ref
        self._armed = error <= cfg.termination_error
        obs = self._observe()
        self._previous = self._sensed()
        return obs, self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        cfg = self.config
        self._flow = self.flow_of(action)
        try:
            self.flight.advance(cfg.decision_interval, self._flow)
            length = self.flight.length
            failed = False
        except (ModelValidityError, ModelInputError):
            # a blown-up cavity is the worst outcome: score it as no cavity at all
            length, failed = 0.0, True
            self.flight.time += cfg.decision_interval
        error = abs(length - cfg.length_ref) / cfg.length_ref
        reward = step_reward(length, cfg.length_ref, cfg.decision_interval)
        inside = error <= cfg.termination_error
        terminated = bool(failed or error > 1.0
                          or (self._armed and (not inside
                                               or length < self.cavity_params.body_length)))
        self._armed = self._armed or inside
        truncated = bool(not terminated
                         and self.flight.time >= cfg.episode_time - 1e-9 * cfg.episode_time)
        obs = self._observe(length)
        self._previous = (*self._sensed()[:2], length)
        return obs, float(reward), terminated, truncated, self._info(length)

    # ------------------------------------------------------------- access
    @property
    def flight(self) -> Flight:
        if self._flight is None:
            raise RuntimeError("call reset() first")
        return self._flight

    @property
    def model(self) -> CavityModel:
        """The cavity model (read-only use: lengths, pressures for plots and tests)."""
        return self.flight.model
