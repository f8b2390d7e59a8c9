"""Second-order linear tracking differentiator (paper Eq. 29).

Continuous form, with r the command and a the fast factor:

    v1' = v2
    v2' = -a^2 (v1 - r) - 2 a v2

It is a critically damped second-order filter (double pole at -a): v1 follows r without
overshoot and v2 is the derivative of v1. It is discretised exactly under a zero-order hold
of r over each step, so it is stable and overshoot-free at any step size.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..common.errors import ModelInputError
from .base import Controller, check_finite, check_step, state_view
from .base import check_state as check_state  # the input and state checks, importable here too

_CACHE_SIZE = 16
"""Discrete matrices kept per controller; a master rarely uses more than a few step sizes,
and the bound keeps an adaptive master from growing the cache without limit."""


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


class TrackingDifferentiator(Controller):
    """Linear TD; `step(dt, r)` advances by dt with r held and returns (v1, v2)."""

    _name = "TrackingDifferentiator"
    PARAMS = TdParams
    VECTORS = {"v": ("v1", "v2")}
    params: TdParams

    def _build(self) -> None:
        self._cache = StepCache(self._coefficients)

    def _coefficients(self, dt: float) -> tuple[float, float, float, float]:
        ad, _ = td_matrices(self.params.a, dt)
        return float(ad[0, 0]), float(ad[0, 1]), float(ad[1, 0]), float(ad[1, 1])

    def reset(self, v1: float = 0.0, v2: float = 0.0) -> None:
        """Set the filter state; controllers pass the measured output for a bumpless start."""
        self._v1 = check_finite(self._name, "v1", v1)
        self._v2 = check_finite(self._name, "v2", v2)

    def step(self, dt: float, r: float) -> tuple[float, float]:
        dt, r = self._checked(dt, r=r)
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

    v1 = state_view("v1", "the filtered command")
    v2 = state_view("v2", "its rate")
