"""Measurement imperfections on N real signals: delay, white noise, bias, quantisation.

Channel k of the output at the sampling instant t is

    y_k(t) = Q_k( u_k(t - d_k) + b_k + s_k n_k(t) )

with u_k(t - d_k) the newest sample taken at or before t - d_k (the inputs are held between
samples, so a delay that is not a whole number of sampling periods acts as the next whole
number; before the first sample older than d_k, the first sample), b_k the bias, n_k unit
Gaussian white noise (one independent value per sample and channel), s_k its standard
deviation, and Q_k rounding to the nearest multiple of the quantum q_k (no rounding for q_k
= 0). With every imperfection zero the output is the input unchanged, so a `Sensor` put
between two FMUs changes nothing until it is told to.

The noise is reproducible: sample i of a run draws from numpy's Generator seeded with
SeedSequence([seed, i // BLOCK]), a block of BLOCK x N values at a time, so the noise does
not depend on how the run is split into steps and a restored state needs only the sample
count.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

BLOCK = 1024
"""Samples of noise drawn at once."""


@dataclass
class SensorParams:
    channels: int = 4
    delay: tuple[float, ...] = field(default=(0.0,) * 4)
    """s, per channel"""
    noise_std: tuple[float, ...] = field(default=(0.0,) * 4)
    """standard deviation of the white noise, in the channel's unit"""
    bias: tuple[float, ...] = field(default=(0.0,) * 4)
    quantum: tuple[float, ...] = field(default=(0.0,) * 4)
    """resolution of the output; 0 for none"""
    seed: int = 0

    def check(self) -> None:
        for name in ("delay", "noise_std", "bias", "quantum"):
            values = getattr(self, name)
            if len(values) != self.channels:
                raise ValueError(f"{name}: {len(values)} values for {self.channels} channels")
            if not all(np.isfinite(values)):
                raise ValueError(f"{name} must be finite")
        for name in ("delay", "noise_std", "quantum"):
            if min(getattr(self, name)) < 0:
                raise ValueError(f"{name} must not be negative")
        if self.seed < 0:
            raise ValueError("seed must not be negative")


class Sensor:
    """`sample(t, u)` samples the inputs and returns the measured outputs."""

    def __init__(self, params: SensorParams | None = None) -> None:
        self.params = params or SensorParams()
        self.params.check()
        p = self.params
        self._delay = np.asarray(p.delay, float)
        self._std = np.asarray(p.noise_std, float)
        self._bias = np.asarray(p.bias, float)
        self._quantum = np.asarray(p.quantum, float)
        self._noisy = bool(np.any(self._std > 0))
        self.reset()

    def reset(self, u: np.ndarray | None = None) -> None:
        n = self.params.channels
        self._time = 0.0
        self._samples = 0
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._noise_block = -1
        self._noise = np.zeros((BLOCK, n))
        u0 = np.zeros(n) if u is None else np.asarray(u, float)
        self._history.append((0.0, u0.copy()))
        self._output = self._measure(u0, 0)

    def _noise_of(self, sample: int) -> np.ndarray:
        block = sample // BLOCK
        if block != self._noise_block:
            rng = np.random.default_rng(np.random.SeedSequence([self.params.seed, block]))
            self._noise = rng.standard_normal((BLOCK, self.params.channels))
            self._noise_block = block
        return self._noise[sample % BLOCK]

    def _measure(self, delayed: np.ndarray, sample: int) -> np.ndarray:
        y = delayed + self._bias
        if self._noisy:
            y = y + self._std * self._noise_of(sample)
        q = self._quantum
        return np.where(q > 0, np.round(y / np.where(q > 0, q, 1.0)) * q, y)

    def sample(self, t: float, u: np.ndarray) -> np.ndarray:
        """Sample `u` at time `t` (non-decreasing between calls); the output at `t`.

        The output is held until the next sample (the FMU samples at the start of each
        communication step)."""
        u = np.asarray(u, float)
        if self._samples:
            self._history.append((t, u.copy()))
        else:
            self._history[0] = (t, u.copy())
        # times within this slop of each other count as one instant (round-off of t)
        slop = 1e-9 * max(1.0, abs(t))
        # drop what no channel needs any more: keep the newest sample at or before the
        # earliest instant a channel looks back to
        horizon = t - float(self._delay.max()) + slop
        while len(self._history) > 1 and self._history[1][0] <= horizon:
            self._history.popleft()
        delayed = np.empty_like(u)
        for k, d in enumerate(self._delay):
            target = t - d + slop
            value = self._history[0][1][k]
            for t_s, sample in self._history:
                if t_s > target:
                    break
                value = sample[k]
            delayed[k] = value
        self._output = self._measure(delayed, self._samples)
        self._samples += 1
        self._time = t
        return self._output

    def output(self) -> np.ndarray:
        return self._output

    def get_state(self) -> dict[str, Any]:
        times = np.array([t for t, _ in self._history])
        values = np.array([v for _, v in self._history])
        return {"time": np.array(self._time), "samples": np.array(self._samples),
                "history_t": times, "history_u": values, "output": self._output.copy()}

    def set_state(self, state: dict[str, Any]) -> None:
        self._time = float(state["time"])
        self._samples = int(state["samples"])
        self._history = deque((float(t), np.array(v, float)) for t, v in
                              zip(state["history_t"], state["history_u"], strict=True))
        self._output = np.array(state["output"], float)
        self._noise_block = -1
