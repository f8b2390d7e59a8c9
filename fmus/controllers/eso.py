"""Third-order linear extended state observer (paper Eq. 30), discrete current-observer form.

Plant seen by the observer: y'' = f + b0 u, with the total disturbance f as a third state.
Continuous form (paper): z1' = z2 + beta1 e, z2' = z3 + beta2 e + b0 u, z3' = beta3 e with
e = y - z1 and the bandwidth parameterisation beta = (3 wo, 3 wo^2, wo^3).

Discrete form (Miklosovic and Gao; docs/physics.md §9.2): the model is held by a
zero-order hold over the step T and the correction uses the newest measurement,

    predict:  zp = Ad z + Bd u          Ad = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]]
                                         Bd = b0 [T^2/2, T, 0]
    correct:  z  = zp + L (y - zp[0])    L  = [1 - beta^3, 3/(2T) (1-beta)^2 (1+beta),
                                               (1-beta)^3 / T^2],  beta = exp(-wo T)

so that the estimation error obeys e_k = (I - L C) Ad e_{k-1} with all three eigenvalues at
exp(-wo T): the discrete image of the continuous triple pole at -wo, stable at every T. A
forward-Euler ESO, by contrast, loses stability near T = 2/wo alone and at a few ms in a
sampled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..common.errors import ModelInputError
from .base import Controller, check_finite, check_step, state_view
from .tracking_differentiator import StepCache

DEFAULT_WO = 150.0
"""Observer bandwidth of the paper, rad/s (beta = 450, 67500, 3375000)."""
_BETA_RTOL = 1e-9


def bandwidth_from_betas(betas: tuple[float, float, float]) -> float:
    """Return wo for gains in the bandwidth form (3 wo, 3 wo^2, wo^3); raise otherwise.

    The current-observer form places all poles at one point, so only gains of that form can
    be represented; a general (beta1, beta2, beta3) is rejected rather than approximated.
    """
    b1, b2, b3 = (float(b) for b in betas)
    if not all(math.isfinite(b) and b > 0.0 for b in (b1, b2, b3)):
        raise ModelInputError(f"ESO gains beta = {betas!r} must be finite and > 0")
    wo = b1 / 3.0
    for name, got, want in (("beta2", b2, 3.0 * wo**2), ("beta3", b3, wo**3)):
        if abs(got - want) > _BETA_RTOL * want:
            raise ModelInputError(
                f"ESO gains beta = {betas!r} are not of the bandwidth form (3 wo, 3 wo^2, wo^3): "
                f"with wo = beta1/3 = {wo!r}, {name} should be {want!r}, got {got!r}"
            )
    return wo


def eso_matrices(wo: float, b0: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, L) of the discrete current observer for step size dt."""
    t = dt
    ad = np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    bd = b0 * np.array([0.5 * t * t, t, 0.0])
    beta = math.exp(-wo * t)
    om = 1.0 - beta
    gain = np.array([1.0 - beta**3, 1.5 / t * om * om * (1.0 + beta), om**3 / (t * t)])
    return ad, bd, gain


def one_observer_spelling(overrides: dict[str, Any]) -> dict[str, Any]:
    """wo and betas are two spellings of one parameter: overriding one clears the other."""
    overrides = dict(overrides)
    if "betas" in overrides and "wo" not in overrides:
        overrides["wo"] = None
    if "wo" in overrides and "betas" not in overrides:
        overrides["betas"] = None
    return overrides


@dataclass(frozen=True)
class EsoParams:
    """wo: bandwidth, rad/s (None: 150, or derived from betas); b0: input gain; betas:
    optional paper-style gains (beta1, beta2, beta3), which must equal (3wo, 3wo^2, wo^3)."""

    wo: float | None = None
    b0: float = 468.7
    betas: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        wo = self.wo
        if self.betas is not None:
            from_betas = bandwidth_from_betas(self.betas)
            if wo is not None and abs(wo - from_betas) > _BETA_RTOL * from_betas:
                raise ModelInputError(
                    f"EsoParams: wo = {wo!r} contradicts betas = {self.betas!r} "
                    f"(which give wo = {from_betas!r})"
                )
            wo = from_betas
        elif wo is None:
            wo = DEFAULT_WO
        if not (math.isfinite(wo) and wo > 0.0):
            raise ModelInputError(f"EsoParams: bandwidth wo = {wo!r} must be finite and > 0")
        if not (math.isfinite(self.b0) and self.b0 != 0.0):
            raise ModelInputError(f"EsoParams: input gain b0 = {self.b0!r} must be finite, != 0")
        object.__setattr__(self, "wo", float(wo))

    @property
    def bandwidth(self) -> float:
        """wo as resolved by __post_init__ (never None once the params exist)."""
        return resolved_bandwidth(self.wo)


def resolved_bandwidth(wo: float | None) -> float:
    """A params' wo after its __post_init__ resolved it (from betas or the default)."""
    if wo is None:
        raise ModelInputError("the observer bandwidth wo was not resolved")
    return wo


class ExtendedStateObserver(Controller):
    """`step(dt, y, u)`: u is the input held over the elapsed dt, y the newest output."""

    _name = "ExtendedStateObserver"
    PARAMS = EsoParams
    VECTORS = {"z": ("z1", "z2", "z3")}
    params: EsoParams

    @classmethod
    def _parameters(cls, params: EsoParams | None, overrides: dict[str, Any]) -> EsoParams:
        return super()._parameters(params, one_observer_spelling(overrides))

    def _build(self) -> None:
        self._cache = StepCache(self._coefficients)

    def _coefficients(self, dt: float) -> tuple[float, ...]:
        ad, bd, gain = eso_matrices(self.params.bandwidth, self.params.b0, dt)
        # Only the non-trivial entries; step() applies the known structure of Ad and Bd.
        return (float(ad[0, 1]), float(ad[0, 2]), float(ad[1, 2]), float(bd[0]), float(bd[1]),
                float(gain[0]), float(gain[1]), float(gain[2]))

    def reset(self, z1: float = 0.0, z2: float = 0.0, z3: float = 0.0) -> None:
        self._z1 = check_finite(self._name, "z1", z1)
        self._z2 = check_finite(self._name, "z2", z2)
        self._z3 = check_finite(self._name, "z3", z3)

    def step(self, dt: float, y: float, u: float) -> tuple[float, float, float]:
        dt, y, u = self._checked(dt, y=y, u=u)
        a01, a02, a12, bd1, bd2, l1, l2, l3 = self._cache.get(dt)
        z1, z2, z3 = self._z1, self._z2, self._z3
        p1 = z1 + a01 * z2 + a02 * z3 + bd1 * u
        p2 = z2 + a12 * z3 + bd2 * u
        e = y - p1
        self._z1 = p1 + l1 * e
        self._z2 = p2 + l2 * e
        self._z3 = z3 + l3 * e
        return self._z1, self._z2, self._z3

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The discrete (Ad, Bd, L) used for step size dt (for inspection and tests)."""
        return eso_matrices(self.params.bandwidth, self.params.b0, check_step(self._name, dt))

    @property
    def wo(self) -> float:
        return self.params.bandwidth

    z1 = state_view("z1", "the estimated output")
    z2 = state_view("z2", "its estimated rate")
    z3 = state_view("z3", "the estimated total disturbance")
