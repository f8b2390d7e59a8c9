"""Torch-free inference of the trained DQN ventilation policy (docs/dqn.md).

The policy file is an `.npz` written by cosim/rl/train_dqn.py `export_policy`:

| array | shape | meaning |
|---|---|---|
| W1, b1 | (H1, N), (H1,) | first layer, `nn.Linear` layout (y = x @ W.T + b), then ReLU |
| W2, b2 | (H2, H1), (H2,) | second layer, then ReLU |
| W3, b3 | (A, H2), (A,) | output layer: one Q-value per action |
| obs_offset, obs_scale | (N,), (N,) | obs = clip((raw - offset) / scale, -10, 10) |
| levels | (A,) | per action, >= 0: a mass flow, kg/s, or a factor (`level_mode`) |
| decision_interval | () | s between decisions the policy was trained with |
| length_ref | () | cavity length the policy was trained to hold, m |
| features | () | optional text, `FEATURES` key (default "state") |
| level_mode | () | optional text, "absolute" (default) or "feedforward" |
| feedforward_lead | () | optional, s (default 0): the feed-forward's look-ahead |
| metadata | () | JSON text: seed, episodes, rewards, timings (informative only) |

Feature sets (`FEATURES`, raw values before the offset and scale):

| set | raw features |
|---|---|
| state | depth m, speed m/s, cavity length m |
| state_rates | state + rates since the last decision (0 at first): length, depth, speed |

`level_mode` "absolute": action a gives `levels[a]` kg/s. "feedforward": it gives
`levels[a] * steady_ventilation_flow(depth, speed, cavity_length_ref)`
(fmus/controllers/ventilation.py, the same feed-forward as the PI rival's): the network
chooses a correction of the steady flow, not the flow itself. With `feedforward_lead` T > 0
the feed-forward is taken at the state T s ahead, `depth + T d(depth)/dt` and `speed + T
d(speed)/dt` with the rates of the observation (a lead that compensates the lag of the
cavity's gas content; docs/dqn.md).

The network was trained for one reference length. For another reference the length is
rescaled by `length_ref / cavity_length_ref`, so that the policy acts on the relative error;
that is an extrapolation, flagged by `extrapolating`.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..common.errors import ModelInputError, ModelValidityError
from .ventilation import steady_ventilation_flow

LAYERS = ("W1", "b1", "W2", "b2", "W3", "b3")
REQUIRED = (*LAYERS, "obs_offset", "obs_scale", "levels", "decision_interval", "length_ref")
FEATURES: dict[str, tuple[str, ...]] = {
    "state": ("depth", "speed", "length"),
    "state_rates": ("depth", "speed", "length", "length_rate", "depth_rate", "speed_rate"),
}
LEVEL_MODES = ("absolute", "feedforward")
OBS_CLIP = 10.0
"""Normalised observations are clipped to +-OBS_CLIP (a speed or pressure step makes a rate
of hundreds of scale units for one decision)."""
N_OBS = len(FEATURES["state"])
"""Observations of the default feature set (files without a `features` entry)."""


def raw_features(features: str, depth: float, speed: float, length: float,
                 previous: tuple[float, float, float] | None = None,
                 elapsed: float = 0.0) -> np.ndarray:
    """The raw feature vector of `features` for the state (depth, speed, length) and the
    state at the previous decision, `elapsed` s earlier (None: no previous decision, rates
    0). The training environment calls this too: one definition of the observation."""
    if features == "state":
        return np.array([depth, speed, length], dtype=np.float64)
    if features != "state_rates":
        raise ModelInputError(f"unknown feature set {features!r}; known: {sorted(FEATURES)}")
    if previous is None or not elapsed > 0.0:
        rates = (0.0, 0.0, 0.0)
    else:
        rates = ((length - previous[2]) / elapsed, (depth - previous[0]) / elapsed,
                 (speed - previous[1]) / elapsed)
    return np.array([depth, speed, length, *rates], dtype=np.float64)


LEAD_DEPTH_LIMITS = (-5.0, 30.0)
"""m: the depth the feed-forward lead predicts is clipped here (a pressure step makes a
rate of tens of m/s for one decision)."""
LEAD_SPEED_LIMITS = (45.0, 95.0)
"""m/s: the same for the predicted speed."""


def action_flow(level_mode: str, level: float, depth: float, speed: float,
                length_ref: float, lead: float = 0.0, depth_rate: float = 0.0,
                speed_rate: float = 0.0) -> float:
    """Mass flow, kg/s, of an action's level (see the module table). With a `lead` (s) the
    feed-forward is the steady flow of the state `lead` s ahead along the current rates,
    clipped to LEAD_DEPTH_LIMITS and LEAD_SPEED_LIMITS."""
    if level_mode == "absolute":
        return float(level)
    if level_mode != "feedforward":
        raise ModelInputError(f"unknown level_mode {level_mode!r}; known: {LEVEL_MODES}")
    if lead > 0.0:
        depth = min(max(depth + lead * depth_rate, LEAD_DEPTH_LIMITS[0]), LEAD_DEPTH_LIMITS[1])
        speed = min(max(speed + lead * speed_rate, LEAD_SPEED_LIMITS[0]), LEAD_SPEED_LIMITS[1])
    return float(level) * steady_ventilation_flow(depth, speed, length_ref)


def _check_shapes(path: str, arrays: Mapping[str, np.ndarray], n_obs: int = N_OBS) -> None:
    """Raise ModelValidityError unless the arrays chain into an MLP N-H1-H2-A."""
    ndims = {"W1": 2, "W2": 2, "W3": 2, "b1": 1, "b2": 1, "b3": 1, "obs_offset": 1,
             "obs_scale": 1, "levels": 1, "decision_interval": 0, "length_ref": 0}
    for name, ndim in ndims.items():
        if arrays[name].ndim != ndim:
            raise ModelValidityError(f"DQN policy file {path}: array {name} has shape "
                                     f"{arrays[name].shape}, expected {ndim} dimension(s)")
    h1, h2 = arrays["W1"].shape[0], arrays["W2"].shape[0]
    n_actions = arrays["levels"].shape[0]
    if n_actions < 1:
        raise ModelValidityError(f"DQN policy file {path}: levels is empty")
    expected = {"W1": (h1, n_obs), "b1": (h1,), "W2": (h2, h1), "b2": (h2,),
                "W3": (n_actions, h2), "b3": (n_actions,), "obs_offset": (n_obs,),
                "obs_scale": (n_obs,)}
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise ModelValidityError(
                f"DQN policy file {path}: array {name} has shape {arrays[name].shape}, "
                f"expected {shape} (an MLP {n_obs}-H1-H2-A with A = len(levels))")


def _check_values(path: str, arrays: Mapping[str, np.ndarray]) -> None:
    for name in REQUIRED:
        if not np.all(np.isfinite(arrays[name])):
            bad = int(np.count_nonzero(~np.isfinite(arrays[name])))
            raise ModelValidityError(
                f"DQN policy file {path}: array {name} has {bad} non-finite value(s)")
    if np.any(arrays["obs_scale"] <= 0.0):
        raise ModelValidityError(f"DQN policy file {path}: obs_scale = "
                                 f"{arrays['obs_scale'].tolist()} must be > 0")
    if np.any(arrays["levels"] < 0.0):
        raise ModelValidityError(f"DQN policy file {path}: levels = "
                                 f"{arrays['levels'].tolist()} kg/s must be >= 0")
    for name in ("decision_interval", "length_ref"):
        if float(arrays[name]) <= 0.0:
            raise ModelValidityError(f"DQN policy file {path}: {name} = "
                                     f"{float(arrays[name])!r} must be > 0")


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise ModelInputError(f"DQN policy file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.asarray(data[name]) for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise ModelValidityError(f"DQN policy file {path} is not a readable .npz "
                                 f"archive: {err}") from err
    missing = [name for name in REQUIRED if name not in arrays]
    if missing:
        raise ModelValidityError(f"DQN policy file {path} lacks the array(s) "
                                 f"{', '.join(missing)}")
    for name in REQUIRED:
        if not np.issubdtype(arrays[name].dtype, np.number):
            raise ModelValidityError(f"DQN policy file {path}: array {name} has dtype "
                                     f"{arrays[name].dtype}, expected a number type")
    return arrays


def _text(path: Path, arrays: Mapping[str, np.ndarray], name: str, default: str,
          known: Any) -> str:
    if name not in arrays:
        return default
    value = str(arrays[name])
    if value not in known:
        raise ModelValidityError(f"DQN policy file {path}: {name} = {value!r} is not one of "
                                 f"{sorted(known)}")
    return value


@dataclass
class DqnPolicy:
    """The MLP and its decision schedule: `act()` is stateless, `step()` holds a decision."""

    layers: tuple[np.ndarray, ...]
    obs_offset: np.ndarray
    obs_scale: np.ndarray
    levels: np.ndarray
    decision_interval: float
    length_ref: float
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"
    features: str = "state"
    level_mode: str = "absolute"
    feedforward_lead: float = 0.0
    _action: int = field(default=-1, init=False, repr=False)
    _since: float = field(default=0.0, init=False, repr=False)
    _q_max: float = field(default=0.0, init=False, repr=False)
    _flow: float = field(default=0.0, init=False, repr=False)
    _previous: np.ndarray = field(default_factory=lambda: np.full(3, np.nan), init=False,
                                  repr=False)

    _name = "DqnPolicy"
    _STATE_KEYS = ("action", "since", "q_max", "flow", "previous")

    @classmethod
    def load(cls, path: str | Path) -> DqnPolicy:
        """Read and check a policy file; ModelInputError if it is missing, ModelValidityError
        if it is unreadable or its arrays are missing, misshapen or not finite."""
        path = Path(path)
        arrays = _read_npz(path)
        features = _text(path, arrays, "features", "state", FEATURES)
        level_mode = _text(path, arrays, "level_mode", "absolute", LEVEL_MODES)
        lead = float(arrays["feedforward_lead"]) if "feedforward_lead" in arrays else 0.0
        if not (math.isfinite(lead) and lead >= 0.0):
            raise ModelValidityError(f"DQN policy file {path}: feedforward_lead = {lead!r} s "
                                     "must be finite and >= 0")
        if lead > 0.0 and features != "state_rates":
            raise ModelValidityError(f"DQN policy file {path}: feedforward_lead needs the "
                                     "state_rates features")
        _check_shapes(str(path), arrays, len(FEATURES[features]))
        as_float = {name: arrays[name].astype(np.float64) for name in REQUIRED}
        _check_values(str(path), as_float)
        metadata: dict[str, Any] = {}
        if "metadata" in arrays:
            try:
                metadata = json.loads(str(arrays["metadata"]))
            except ValueError:
                metadata = {"unparsed": str(arrays["metadata"])}
        return cls(layers=tuple(as_float[name] for name in LAYERS),
                   obs_offset=as_float["obs_offset"], obs_scale=as_float["obs_scale"],
                   levels=as_float["levels"],
                   decision_interval=float(as_float["decision_interval"]),
                   length_ref=float(as_float["length_ref"]), metadata=metadata,
                   source=str(path), features=features, level_mode=level_mode,
                   feedforward_lead=lead)

    @property
    def n_actions(self) -> int:
        return int(self.levels.shape[0])

    @property
    def n_obs(self) -> int:
        return len(FEATURES[self.features])

    def normalise(self, depth: float, speed: float, length: float,
                  previous: tuple[float, float, float] | None = None,
                  elapsed: float = 0.0) -> np.ndarray:
        """The network's observation for raw (depth m, speed m/s, cavity length m) and the
        raw state at the previous decision `elapsed` s ago (rates features only)."""
        raw = raw_features(self.features, depth, speed, length, previous, elapsed)
        return np.clip((raw - self.obs_offset) / self.obs_scale, -OBS_CLIP, OBS_CLIP)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of normalised observations, shape (..., N) -> (..., A)."""
        w1, b1, w2, b2, w3, b3 = self.layers
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1:] != (self.n_obs,):
            raise ModelInputError(f"{self._name}: observation shape {x.shape}, expected "
                                  f"(..., {self.n_obs})")
        h = np.maximum(x @ w1.T + b1, 0.0)
        h = np.maximum(h @ w2.T + b2, 0.0)
        return h @ w3.T + b3

    def flow_of(self, index: int, depth: float, speed: float,
                cavity_length_ref: float | None = None, depth_rate: float = 0.0,
                speed_rate: float = 0.0) -> float:
        """Mass flow, kg/s, of action `index` in the state (depth, speed) with the given
        rates (used by the feed-forward lead only)."""
        ref = cavity_length_ref if cavity_length_ref and cavity_length_ref > 0.0 \
            else self.length_ref
        return action_flow(self.level_mode, float(self.levels[index]), depth, speed, ref,
                           self.feedforward_lead, depth_rate, speed_rate)

    def act(self, depth: float, speed: float, length: float) -> tuple[int, float]:
        """Greedy (action index, mass flow kg/s) for the raw state, without a previous
        decision (rates 0) and for the trained reference length."""
        values = (depth, speed, length)
        if not all(math.isfinite(v) for v in values):
            raise ModelInputError(f"{self._name}: state (depth, speed, length) = {values!r} "
                                  "is not finite")
        q = self.q_values(self.normalise(depth, speed, length))
        index = int(np.argmax(q))
        return index, self.flow_of(index, depth, speed)

    def scaled_length(self, cavity_length: float, cavity_length_ref: float | None) -> float:
        """The length the network sees when holding `cavity_length_ref` (see module doc)."""
        if cavity_length_ref is None or cavity_length_ref <= 0.0:
            return cavity_length
        return cavity_length * self.length_ref / cavity_length_ref

    def extrapolating(self, cavity_length_ref: float) -> bool:
        """Whether the reference is more than 1 % away from the trained one."""
        return abs(cavity_length_ref - self.length_ref) > 0.01 * self.length_ref

    # ------------------------------------------------------ sampled controller (role API)
    def reset(self) -> None:
        self._action = -1
        self._since = 0.0
        self._q_max = 0.0
        self._flow = 0.0
        self._previous = np.full(3, np.nan)

    def decide(self, *, depth: float, speed: float, cavity_length: float,
               cavity_length_ref: float | None = None) -> float:
        """Take a decision now and restart the hold; returns the mass flow, kg/s. The rates
        features are taken against the previous decision's state, `time_since_decision`
        ago (none before the first decision)."""
        values = (depth, speed, cavity_length)
        if not all(math.isfinite(v) for v in values):
            raise ModelInputError(f"{self._name}: state (depth, speed, length) = {values!r} "
                                  "is not finite")
        length = self.scaled_length(cavity_length, cavity_length_ref)
        previous = None if self._action < 0 else tuple(self._previous)
        raw = raw_features(self.features, depth, speed, length, previous, self._since)
        q = self.q_values(np.clip((raw - self.obs_offset) / self.obs_scale, -OBS_CLIP,
                                  OBS_CLIP))
        self._action = int(np.argmax(q))
        self._q_max = float(q[self._action])
        rates = raw[4:6] if raw.shape[0] == 6 else (0.0, 0.0)
        self._flow = self.flow_of(self._action, depth, speed, cavity_length_ref,
                                  float(rates[0]), float(rates[1]))
        self._previous = np.array([depth, speed, length])
        self._since = 0.0
        return self._flow

    def step(self, dt: float, *, depth: float, speed: float, cavity_length: float,
             cavity_length_ref: float | None = None,
             decision_interval: float | None = None) -> float:
        """Ventilation-role step: decide when a decision is due (or none was taken yet) on
        the inputs at the start of the step, then hold it over `dt`; returns kg/s."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ModelInputError(f"{self._name}: step size dt = {dt!r} s must be finite "
                                  "and > 0")
        interval = decision_interval or self.decision_interval
        # a relative tolerance so that summing dt = interval / n n times still triggers
        if self._action < 0 or self._since >= interval * (1.0 - 1e-9):
            self.decide(depth=depth, speed=speed, cavity_length=cavity_length,
                        cavity_length_ref=cavity_length_ref)
        self._since += dt
        return self.mass_flow

    @property
    def action(self) -> int:
        """Index of the level held now (-1 before the first decision)."""
        return self._action

    @property
    def mass_flow(self) -> float:
        """The mass flow held, kg/s (0 before the first decision)."""
        return self._flow if self._action >= 0 else 0.0

    @property
    def time_since_decision(self) -> float:
        return self._since

    @property
    def q_max(self) -> float:
        """Q-value of the level held, at the decision that chose it."""
        return self._q_max

    def get_state(self) -> dict[str, np.ndarray]:
        return {"action": np.array(self._action, dtype=np.int64),
                "since": np.array(self._since, dtype=np.float64),
                "q_max": np.array(self._q_max, dtype=np.float64),
                "flow": np.array(self._flow, dtype=np.float64),
                "previous": np.array(self._previous, dtype=np.float64)}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        if set(state) != set(self._STATE_KEYS):
            raise ModelInputError(f"{self._name}: state keys {sorted(state)} are not "
                                  f"{sorted(self._STATE_KEYS)}")
        action = int(np.asarray(state["action"]))
        if not -1 <= action < self.n_actions:
            raise ModelInputError(f"{self._name}: state action = {action} is not in "
                                  f"[-1, {self.n_actions - 1}]")
        previous = np.asarray(state["previous"], dtype=np.float64)
        if previous.shape != (3,):
            raise ModelInputError(f"{self._name}: state previous has shape {previous.shape}, "
                                  "expected (3,)")
        self._action = action
        self._since = float(np.asarray(state["since"]))
        self._q_max = float(np.asarray(state["q_max"]))
        self._flow = float(np.asarray(state["flow"]))
        self._previous = previous.copy()
