"""Second-order linear tracking differentiator (paper Eq. 29) and shared input checks.

Continuous form, with r the command and a the fast factor:

    v1' = v2
    v2' = -a^2 (v1 - r) - 2 a v2

It is a critically damped second-order filter (double pole at -a): v1 follows r without
overshoot and v2 is the derivative of v1. It is discretised exactly under a zero-order hold
of r over each step, so it is stable and overshoot-free at any step size.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..common.errors import ModelInputError

_CACHE_SIZE = 16
"""Discrete matrices kept per controller; a master rarely uses more than a few step sizes,
and the bound keeps an adaptive master from growing the cache without limit."""


def check_step(owner: str, dt: float) -> float:
    """Return dt as float, or raise ModelInputError unless it is finite and > 0."""
    value = float(dt)
    if not (math.isfinite(value) and value > 0.0):
        raise ModelInputError(f"{owner}: step size dt = {value!r} s must be finite and > 0")
    return value


def check_finite(owner: str, name: str, value: float) -> float:
    """Return value as float, or raise ModelInputError naming the input if not finite."""
    out = float(value)
    if not math.isfinite(out):
        raise ModelInputError(f"{owner}: input {name} = {out!r} is not finite")
    return out


def check_state(owner: str, state: Mapping[str, np.ndarray], shapes: Mapping[str, tuple]) -> None:
    """Raise ValueError unless `state` has exactly the keys and shapes of `shapes`."""
    missing = set(shapes) - set(state)
    extra = set(state) - set(shapes)
    if missing or extra:
        raise ValueError(
            f"{owner}: state keys do not match (missing {sorted(missing)}, "
            f"unexpected {sorted(extra)})"
        )
    for key, shape in shapes.items():
        got = np.shape(state[key])
        if got != shape:
            raise ValueError(f"{owner}: state[{key!r}] has shape {got}, expected {shape}")


class StepCache:
    """Per-dt cache of discrete coefficients: a pure function of dt, so it is not state
    (a restored controller rebuilds it bit for bit)."""

    def __init__(self, build: Callable[[float], tuple[float, ...]],
                 size: int = _CACHE_SIZE) -> None:
        self._build = build
        self._size = size
        self._items: dict[float, tuple[float, ...]] = {}

    def get(self, dt: float) -> tuple[float, ...]:
        item = self._items.get(dt)
        if item is None:
            if len(self._items) >= self._size:
                # Drop the oldest entry: insertion order is kept by dict.
                self._items.pop(next(iter(self._items)))
            item = self._build(dt)
            self._items[dt] = item
        return item

    def clear(self) -> None:
        self._items.clear()


def td_matrices(a: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation (Ad, Bd) of the TD: x_{k+1} = Ad x_k + Bd r, x = [v1, v2].

    The system matrix [[0, 1], [-a^2, -2a]] has the double eigenvalue -a, so its
    exponential has the closed form below (no scipy.linalg.expm needed). Bd follows from
    the fixed point [r, 0]: Bd = (I - Ad) [1, 0]^T.
    """
    at = a * dt
    ea = math.exp(-at)
    ad = np.array([[ea * (1.0 + at), ea * dt], [-a * a * dt * ea, ea * (1.0 - at)]])
    bd = np.array([1.0 - ad[0, 0], -ad[1, 0]])
    return ad, bd


@dataclass(frozen=True)
class TdParams:
    """a: fast factor, 1/s (double pole of the filter); larger is faster."""

    a: float = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.a) and self.a > 0.0):
            raise ModelInputError(f"TdParams: fast factor a = {self.a!r} must be finite and > 0")


class TrackingDifferentiator:
    """Linear TD; `step(dt, r)` advances by dt with r held and returns (v1, v2)."""

    _name = "TrackingDifferentiator"

    def __init__(self, params: TdParams | None = None, **overrides: float) -> None:
        base = params if params is not None else TdParams()
        self.params = replace(base, **overrides)
        self._cache = StepCache(self._coefficients)
        self.reset()

    def _coefficients(self, dt: float) -> tuple[float, float, float, float]:
        ad, _ = td_matrices(self.params.a, dt)
        return float(ad[0, 0]), float(ad[0, 1]), float(ad[1, 0]), float(ad[1, 1])

    def reset(self, v1: float = 0.0, v2: float = 0.0) -> None:
        """Set the filter state; controllers pass the measured output for a bumpless start."""
        self._v1 = check_finite(self._name, "v1", v1)
        self._v2 = check_finite(self._name, "v2", v2)

    def step(self, dt: float, r: float) -> tuple[float, float]:
        dt = check_step(self._name, dt)
        r = check_finite(self._name, "r", r)
        a11, a12, a21, a22 = self._cache.get(dt)
        v1, v2 = self._v1, self._v2
        # Written in the error v1 - r: the same map as Ad x + Bd r (Bd = (I - Ad) [1, 0]^T)
        # but without cancelling two large terms once a large r has been reached.
        e1 = v1 - r
        self._v1 = r + a11 * e1 + a12 * v2
        self._v2 = a21 * e1 + a22 * v2
        return self._v1, self._v2

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The discrete (Ad, Bd) used for step size dt (for inspection and tests)."""
        return td_matrices(self.params.a, check_step(self._name, dt))

    @property
    def v1(self) -> float:
        return self._v1

    @property
    def v2(self) -> float:
        return self._v2

    def get_state(self) -> dict[str, np.ndarray]:
        return {"v": np.array([self._v1, self._v2])}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        check_state(self._name, state, {"v": (2,)})
        v = np.asarray(state["v"], dtype=float)
        self._v1, self._v2 = float(v[0]), float(v[1])
