"""Torch-free inference of the trained DQN ventilation policy (docs/dqn.md).

The policy file is an `.npz` written by cosim/rl/train_dqn.py `export_policy`:

| array | shape | meaning |
|---|---|---|
| W1, b1 | (H1, 3), (H1,) | first layer, `nn.Linear` layout (y = x @ W.T + b), then ReLU |
| W2, b2 | (H2, H1), (H2,) | second layer, then ReLU |
| W3, b3 | (A, H2), (A,) | output layer: one Q-value per ventilation level |
| obs_offset, obs_scale | (3,), (3,) | obs = (raw - offset) / scale, raw = (depth, speed, length) |
| levels | (A,) | ventilation mass flow of each action, kg/s, >= 0 |
| decision_interval | () | s between decisions the policy was trained with |
| length_ref | () | cavity length the policy was trained to hold, m |
| metadata | () | JSON text: seed, episodes, rewards, timings (informative only) |

The network only sees (depth, speed, length): it was trained for one reference length. For
another reference the length is rescaled by `length_ref / cavity_length_ref`, so that the
policy acts on the relative error; that is an extrapolation, flagged by `extrapolating`.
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

N_OBS = 3
LAYERS = ("W1", "b1", "W2", "b2", "W3", "b3")
REQUIRED = (*LAYERS, "obs_offset", "obs_scale", "levels", "decision_interval", "length_ref")


def _check_shapes(path: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Raise ModelValidityError unless the arrays chain into an MLP 3-H1-H2-A."""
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
    expected = {"W1": (h1, N_OBS), "b1": (h1,), "W2": (h2, h1), "b2": (h2,),
                "W3": (n_actions, h2), "b3": (n_actions,), "obs_offset": (N_OBS,),
                "obs_scale": (N_OBS,)}
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise ModelValidityError(
                f"DQN policy file {path}: array {name} has shape {arrays[name].shape}, "
                f"expected {shape} (an MLP {N_OBS}-H1-H2-A with A = len(levels))")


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
    _action: int = field(default=-1, init=False, repr=False)
    _since: float = field(default=0.0, init=False, repr=False)
    _q_max: float = field(default=0.0, init=False, repr=False)

    _name = "DqnPolicy"
    _STATE_KEYS = ("action", "since", "q_max")

    @classmethod
    def load(cls, path: str | Path) -> DqnPolicy:
        """Read and check a policy file; ModelInputError if it is missing, ModelValidityError
        if it is unreadable or its arrays are missing, misshapen or not finite."""
        path = Path(path)
        arrays = _read_npz(path)
        _check_shapes(str(path), arrays)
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
                   source=str(path))

    @property
    def n_actions(self) -> int:
        return int(self.levels.shape[0])

    def normalise(self, depth: float, speed: float, length: float) -> np.ndarray:
        """The network's observation for raw (depth m, speed m/s, cavity length m)."""
        raw = np.array([depth, speed, length], dtype=np.float64)
        return (raw - self.obs_offset) / self.obs_scale

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of normalised observations, shape (..., 3) -> (..., A)."""
        w1, b1, w2, b2, w3, b3 = self.layers
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1:] != (N_OBS,):
            raise ModelInputError(f"{self._name}: observation shape {x.shape}, expected "
                                  f"(..., {N_OBS})")
        h = np.maximum(x @ w1.T + b1, 0.0)
        h = np.maximum(h @ w2.T + b2, 0.0)
        return h @ w3.T + b3

    def act(self, depth: float, speed: float, length: float) -> tuple[int, float]:
        """Greedy (level index, mass flow kg/s) for the raw state."""
        values = (depth, speed, length)
        if not all(math.isfinite(v) for v in values):
            raise ModelInputError(f"{self._name}: state (depth, speed, length) = {values!r} "
                                  "is not finite")
        q = self.q_values(self.normalise(depth, speed, length))
        index = int(np.argmax(q))
        return index, float(self.levels[index])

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

    def decide(self, *, depth: float, speed: float, cavity_length: float,
               cavity_length_ref: float | None = None) -> float:
        """Take a decision now and restart the hold; returns the mass flow, kg/s."""
        values = (depth, speed, cavity_length)
        if not all(math.isfinite(v) for v in values):
            raise ModelInputError(f"{self._name}: state (depth, speed, length) = {values!r} "
                                  "is not finite")
        length = self.scaled_length(cavity_length, cavity_length_ref)
        q = self.q_values(self.normalise(depth, speed, length))
        self._action = int(np.argmax(q))
        self._q_max = float(q[self._action])
        self._since = 0.0
        return self.mass_flow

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
        return float(self.levels[self._action]) if self._action >= 0 else 0.0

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
                "q_max": np.array(self._q_max, dtype=np.float64)}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        if set(state) != set(self._STATE_KEYS):
            raise ModelInputError(f"{self._name}: state keys {sorted(state)} are not "
                                  f"{sorted(self._STATE_KEYS)}")
        action = int(np.asarray(state["action"]))
        if not -1 <= action < self.n_actions:
            raise ModelInputError(f"{self._name}: state action = {action} is not in "
                                  f"[-1, {self.n_actions - 1}]")
        self._action = action
        self._since = float(np.asarray(state["since"]))
        self._q_max = float(np.asarray(state["q_max"]))
