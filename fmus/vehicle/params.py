"""Parameters and inputs of the vehicle model (paper Section 5.1 defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..common import constants as c
from ..common.errors import ModelInputError
from .body import check_profile, profile_radius, section_centres

PLANING_LAWS = ("paryshev", "logvinovich")
PLANING_FRAMES = ("water_plane", "station")
PLANING_INTEGRATIONS = ("exact", "sections")
THRUST_MODES = ("cancel_drag", "input")

STATION_FIELDS = ("station_radius", "station_radius_rate", "station_offset_y",
                  "station_offset_z", "station_axis_velocity_y", "station_axis_velocity_z")


def _vec3(name: str, value: tuple[float, ...]) -> None:
    if len(value) != 3 or not all(math.isfinite(float(v)) for v in value):
        raise ModelInputError(f"{name} = {value!r} must be three finite numbers")


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle, body, planing and integration parameters (SI units).

    Axial positions `*_s` are metres aft of the cavitator. The body frame's origin is the
    centre of mass (cg_s); `gc_s` (geometric centre) only serves the paper's Eq. 6
    diagnostic `gravity_moment_gc`, since the equations are written about the centre of mass.
    `inertia` is principal, about the centre of mass. `body_profile_s/_r` are the knots of
    the piecewise-linear radius profile (None radii: cavitator radius at s = 0, full radius
    from s = 0.3 m). `section_length` None: the (uniform) station spacing.
    `planing_integration` (Paryshev law only): "exact" integrates the force over the wetted
    length of each section (cavity geometry interpolated between the stations, wetted edge
    located where the immersion changes sign; `planing_subsections` sub-sections per
    section, two Gauss points each), continuous in the immersion; "sections" evaluates each
    section at its centre (midpoint rule, a section's force switches on when its centre
    wets). docs/vehicle.md explains both.
    """

    mass: float = c.VEHICLE_MASS
    inertia: tuple[float, float, float] = c.VEHICLE_INERTIA
    body_diameter: float = c.BODY_DIAMETER
    body_length: float = c.BODY_LENGTH
    cavitator_diameter: float = c.CAVITATOR_DIAMETER
    cx0: float = c.CAVITATOR_CX0
    cavitator_s: float = 0.0
    cg_s: float = c.CAVITATOR_TO_CG
    gc_s: float = 0.4
    rho: float = c.RHO_WATER
    gravity: float = c.GRAVITY
    station_s: tuple[float, ...] = field(default_factory=section_centres)
    section_length: float | None = None
    body_profile_s: tuple[float, ...] = (0.0, 0.3, c.BODY_LENGTH)
    body_profile_r: tuple[float, ...] | None = None
    planing_law: str = "paryshev"
    planing_frame: str = "water_plane"
    planing_integration: str = "exact"
    planing_subsections: int = 2
    thrust_mode: str = "cancel_drag"
    dt: float = c.DT_INTERNAL
    initial_time: float = 0.0
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_velocity: tuple[float, float, float] = (c.SPEED_NOMINAL, 0.0, 0.0)
    initial_attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_omega: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        positive = ("mass", "body_diameter", "body_length", "cavitator_diameter", "rho", "dt")
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ModelInputError(f"{name} = {v!r} must be finite and > 0")
        for name in ("cx0", "gravity"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ModelInputError(f"{name} = {v!r} must be finite and >= 0")
        for name in ("cavitator_s", "cg_s", "gc_s", "initial_time"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ModelInputError(f"{name} = {v!r} must be finite")
        if len(self.inertia) != 3 or not all(math.isfinite(j) and j > 0 for j in self.inertia):
            raise ModelInputError(f"inertia = {self.inertia!r} must be three finite values > 0")
        for name in ("initial_position", "initial_velocity", "initial_attitude",
                     "initial_omega"):
            _vec3(name, getattr(self, name))
        if self.cg_s <= self.cavitator_s:
            raise ModelInputError(f"cg_s = {self.cg_s} must lie aft of cavitator_s = "
                                  f"{self.cavitator_s}")
        for name, allowed in (("planing_law", PLANING_LAWS), ("planing_frame", PLANING_FRAMES),
                              ("planing_integration", PLANING_INTEGRATIONS),
                              ("thrust_mode", THRUST_MODES)):
            if getattr(self, name) not in allowed:
                raise ModelInputError(f"{name} = {getattr(self, name)!r}: expected one of "
                                      f"{allowed}")
        n_sub = self.planing_subsections
        if isinstance(n_sub, bool) or not isinstance(n_sub, (int, np.integer)) or n_sub < 1:
            raise ModelInputError(f"planing_subsections = {n_sub!r} must be an integer >= 1")
        s = np.asarray(self.station_s, dtype=float)
        if s.ndim != 1 or s.size < 1 or not np.all(np.isfinite(s)):
            raise ModelInputError(f"station_s = {self.station_s!r} must be finite numbers")
        if np.any(np.diff(s) <= 0.0):
            raise ModelInputError(f"station_s = {self.station_s!r} must increase strictly")
        ks, kr = self.profile_knots()
        check_profile(ks, kr)
        if s[0] < ks[0] or s[-1] > ks[-1]:
            raise ModelInputError(f"stations {s[0]}..{s[-1]} m lie outside the body profile "
                                  f"{ks[0]}..{ks[-1]} m")
        if np.any(profile_radius(s, ks, kr) <= 0.0):
            raise ModelInputError("the body radius must be > 0 at every station")
        ds = self.section_lengths()
        if not np.all(np.isfinite(ds) & (ds > 0.0)):
            raise ModelInputError(f"section_length = {self.section_length!r} must be > 0")

    def profile_knots(self) -> tuple[np.ndarray, np.ndarray]:
        ks = np.asarray(self.body_profile_s, dtype=float)
        if self.body_profile_r is None:
            r = self.body_diameter / 2.0
            kr = np.where(ks < 0.3, self.cavitator_diameter / 2.0
                          + (r - self.cavitator_diameter / 2.0) * ks / 0.3, r)
        else:
            kr = np.asarray(self.body_profile_r, dtype=float)
        return ks, kr

    def section_lengths(self) -> np.ndarray:
        s = np.asarray(self.station_s, dtype=float)
        if self.section_length is not None:
            return np.full(s.size, float(self.section_length))
        if s.size < 2:
            raise ModelInputError("section_length must be given with a single station")
        d = np.diff(s)
        if np.max(np.abs(d - d[0])) > 1e-9 * d[0]:
            raise ModelInputError("station_s is not uniform: give section_length explicitly")
        return np.full(s.size, float(d[0]))

    @property
    def n_stations(self) -> int:
        return len(self.station_s)


@dataclass
class VehicleInputs:
    """Inputs held over one advance().

    delta_h, delta_v: cavitator rudder angles, rad; sigma: cavitation number of the cavity
    (Cx = cx0 (1 + sigma)); thrust: axial thrust, N, used when thrust_mode = "input".
    Per station (arrays of shape (K,), from the cavity, body frame):
    station_radius: cavity radius, m; station_radius_rate: its rate following the station,
    m/s; station_offset_y/_z: cavity centre minus body-axis point, m;
    station_axis_velocity_y/_z: velocity of the cavity-centre-line point at the station
    (following the station), m/s.
    """

    delta_h: float
    delta_v: float
    sigma: float
    station_radius: np.ndarray
    station_radius_rate: np.ndarray
    station_offset_y: np.ndarray
    station_offset_z: np.ndarray
    station_axis_velocity_y: np.ndarray
    station_axis_velocity_z: np.ndarray
    thrust: float = 0.0

    @classmethod
    def from_stations(cls, delta_h: float, delta_v: float, sigma: float, stations: np.ndarray,
                      thrust: float = 0.0) -> VehicleInputs:
        """Inputs whose six station arrays are the rows of one (6, K) array, in the order of
        STATION_FIELDS. The model then copies them in one call (the fast path for an FMU
        wrapper whose station inputs sit in one block); update `stations` in place."""
        stations = np.asarray(stations, dtype=float)
        if stations.ndim != 2 or stations.shape[0] != len(STATION_FIELDS):
            raise ModelInputError(f"stations has shape {stations.shape}, expected "
                                  f"({len(STATION_FIELDS)}, K)")
        rows = tuple(stations[i] for i in range(len(STATION_FIELDS)))
        radius, radius_rate, offset_y, offset_z, axis_velocity_y, axis_velocity_z = rows
        out = cls(delta_h, delta_v, sigma, radius, radius_rate, offset_y, offset_z,
                  axis_velocity_y, axis_velocity_z, thrust=thrust)
        # the block behind the rows, for packed_stations (not a dataclass field)
        out.__dict__["_stations"] = stations
        out.__dict__["_rows"] = rows
        return out

    def packed_stations(self) -> np.ndarray | None:
        """The (6, K) block behind from_stations() inputs, or None (also when a field has
        been reassigned since, so that the block would no longer be the truth)."""
        block = self.__dict__.get("_stations")
        if block is None:
            return None
        r = self.__dict__["_rows"]
        if (self.station_radius is r[0] and self.station_radius_rate is r[1]
                and self.station_offset_y is r[2] and self.station_offset_z is r[3]
                and self.station_axis_velocity_y is r[4]
                and self.station_axis_velocity_z is r[5]):
            return block
        return None

    @classmethod
    def no_contact(cls, params: VehicleParams, delta_h: float = 0.0, delta_v: float = 0.0,
                   sigma: float = 0.0) -> VehicleInputs:
        """A cavity twice the body radius, centred: every section dry."""
        ks, kr = params.profile_knots()
        r = 2.0 * profile_radius(np.asarray(params.station_s, dtype=float), ks, kr)
        z = np.zeros(r.size)
        return cls(delta_h, delta_v, sigma, r, z, z.copy(), z.copy(), z.copy(), z.copy())
