"""Parameters of the unsteady cavity model: every constant, SI units, defaults from
fmus/common/constants.py."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..common import constants
from ..common.errors import ModelInputError
from . import validation
from .leakage import LEAKAGE_AREAS

CLOSURES = ("cavitator", "zero")
DRIFT_FORCES = ("normal", "side")
INITIAL_STATES = ("steady", "empty")


def _default_stations() -> tuple[float, ...]:
    # Centres of 20 equal sections spanning the wetted-candidate part of the body, s = 0.3..0.8 m.
    n, s0, s1 = 20, 0.3, 0.8
    width = (s1 - s0) / n
    return tuple(s0 + (k + 0.5) * width for k in range(n))


@dataclass
class CavityParams:
    """All constants of the cavity model.

    leakage_area: re-entrant-jet reference area, "cavity" (mid-section S_c = max slice area;
        default, the classical form, settles a 1.8 m cavity in about 1.5 s) or "cavitator"
        (pi Rn^2, the paper's text; about 24x less leakage, settles far slower than 5 s).
    twin_vortex: allow the twin-vortex branch when F = sigma_c^1.5 Fr_n^2 < 1.5; False forces
        the re-entrant-jet law everywhere.
    closure: which section area ends the cavity, "cavitator" (S back to pi Rn^2, default,
        the definition behind Lc = A sqrt(Cx) Dn / sigma and check 3) or "zero" (S = 0).
    min_sigma_c: blow-off limit. Gas pressure is capped so that sigma_c >= min_sigma_c; gas
        beyond the cap escapes and is counted as leaked. Only active in start-up transients
        (tiny cavity, strong injection) and if the ambient pressure drops abruptly.
    dt: internal step, s. slice_every: a slice is born every `slice_every` internal steps.
    max_slices: capacity of the slice store (the cavity's open slices plus one closed
        marker); exceeding it raises ModelValidityError.
    station_s: station positions, m aft of the cavitator along the body axis.
    initial_state: "steady" (the steady cavity for the initial inputs) or "empty" (growth
        from nothing).
    drift_force: which cavitator force drives the axis drift (paper Eq. 2): "normal"
        (default) the component of the whole force normal to the cavitator's velocity
        through the water, its lift (Logvinovich: the axis moves with the impulse given to
        the water across the cavitator's path); "side" the body-frame side force (y, z)
        rotated into the launch frame, the earlier form. docs/cavity.md, "Axis drift".
    """

    rho: float = constants.RHO_WATER
    gravity: float = constants.GRAVITY
    p_surface: float = constants.P_SURFACE
    p_vapour: float = constants.P_VAPOUR
    gas_constant: float = constants.R_AIR
    gas_temperature: float = constants.T_GAS
    cavitator_diameter: float = constants.CAVITATOR_DIAMETER
    cx0: float = constants.CAVITATOR_CX0
    icsep_a: float = constants.ICSEP_A
    leakage_gamma: float = constants.LEAKAGE_GAMMA
    leakage_area: str = "cavity"
    twin_vortex: bool = True
    closure: str = "cavitator"
    min_sigma_c: float = 0.005
    dt: float = constants.DT_INTERNAL
    slice_every: int = 1
    max_slices: int = 4000
    station_s: tuple[float, ...] = field(default_factory=_default_stations)
    body_length: float = constants.BODY_LENGTH
    initial_state: str = "steady"
    drift_force: str = "normal"

    def __post_init__(self) -> None:
        for name in ("rho", "gravity", "p_surface", "gas_constant", "gas_temperature",
                     "cavitator_diameter", "cx0", "icsep_a", "leakage_gamma", "min_sigma_c",
                     "dt", "body_length"):
            validation.positive(f"CavityParams.{name}", getattr(self, name))
        validation.non_negative("CavityParams.p_vapour", self.p_vapour, "Pa")
        validation.choice("CavityParams.leakage_area", self.leakage_area, LEAKAGE_AREAS)
        validation.choice("CavityParams.closure", self.closure, CLOSURES)
        validation.choice("CavityParams.initial_state", self.initial_state, INITIAL_STATES)
        validation.choice("CavityParams.drift_force", self.drift_force, DRIFT_FORCES)
        for name in ("slice_every", "max_slices"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ModelInputError(f"CavityParams.{name} = {value!r} (expected an integer >= 1)")
        if self.max_slices < 3:
            raise ModelInputError(f"CavityParams.max_slices = {self.max_slices} (expected >= 3)")
        self.station_s = tuple(float(s) for s in self.station_s)
        if not self.station_s:
            raise ModelInputError("CavityParams.station_s is empty (expected at least one station)")
        for k, s in enumerate(self.station_s):
            validation.non_negative(f"CavityParams.station_s[{k}]", s, "m")

    @property
    def station_array(self) -> np.ndarray:
        """station_s as a read-only array (cached: the station lookup runs every step)."""
        key, cached = self.__dict__.get("_station_cache", (None, None))
        if key is not self.station_s:
            cached = np.array(self.station_s, dtype=float)
            cached.flags.writeable = False
            self.__dict__["_station_cache"] = (self.station_s, cached)
        return cached

    @property
    def cavitator_radius(self) -> float:
        return 0.5 * self.cavitator_diameter

    @property
    def cavitator_area(self) -> float:
        """Sn = pi Rn^2."""
        return math.pi * self.cavitator_radius ** 2

    @property
    def closure_area(self) -> float:
        """Section area at which a slice closes (see `closure`)."""
        return self.cavitator_area if self.closure == "cavitator" else 0.0

    @property
    def gas_rt(self) -> float:
        """R T of the isothermal cavity gas, J/kg."""
        return self.gas_constant * self.gas_temperature

    def ambient_pressure(self, y: float) -> float:
        """Hydrostatic pressure at launch-frame height y (depth = -y), Pa."""
        return self.p_surface - self.rho * self.gravity * y
