"""Steady relations of the slice model: the cavity the unsteady model settles to when the
cavitator conditions and the injection are held constant.

Steady slices are the parabola S(t) = Sn + S0' t - k dp t^2 / (2 rho), so
Lc = A sqrt(Cx) Dn / sigma_c (closure "cavitator"), S_c = Sn (1 + Cx / sigma_c), and the gas
balance mdot_in = rho_g Q_out(sigma_c) with rho_g = (p_c - p_v) / (R T) closes the set.
"""

from __future__ import annotations

from scipy.optimize import brentq

from ..common.errors import ModelInputError
from . import correlations, validation
from .leakage import leakage_flow
from .params import CavityParams


def sigma_for_length(length: float, params: CavityParams) -> float:
    """The cavity cavitation number whose steady slice-model length is `length`, m."""
    validation.positive("length", length, "m")

    def excess(sigma: float) -> float:
        return correlations.icsep_length(sigma, params.cavitator_diameter, params.cx0,
                                         params.icsep_a, params.closure) - length

    return brentq(excess, 1e-6, 50.0, xtol=1e-15, rtol=1e-13)


def max_area(sigma_c: float, params: CavityParams) -> float:
    """Steady mid-section S_c = Sn (1 + Cx / sigma_c), m^2."""
    cx = correlations.drag_coefficient(sigma_c, params.cx0)
    return params.cavitator_area * (1.0 + cx / sigma_c)


def leakage(sigma_c: float, p_inf: float, speed: float, params: CavityParams) -> tuple[float, int]:
    """Steady (Q_out m^3/s, regime) of a cavity at sigma_c."""
    q = 0.5 * params.rho * speed * speed
    sigma_v = (p_inf - params.p_vapour) / q
    s_ref = max_area(sigma_c, params) if params.leakage_area == "cavity" else params.cavitator_area
    return leakage_flow(speed, sigma_v, sigma_c, s_ref, params.cavitator_diameter,
                        params.gravity, params.leakage_gamma, params.twin_vortex)


def mass_flow(sigma_c: float, p_inf: float, speed: float, params: CavityParams) -> float:
    """Injected mass flow, kg/s, that holds a steady cavity at sigma_c."""
    q = 0.5 * params.rho * speed * speed
    p_g = p_inf - sigma_c * q - params.p_vapour
    if p_g <= 0.0:
        return 0.0
    flow, _ = leakage(sigma_c, p_inf, speed, params)
    return p_g / params.gas_rt * flow


def sigma_for_mass_flow(mdot: float, p_inf: float, speed: float, params: CavityParams) -> float:
    """Steady sigma_c for a held injection `mdot`, kg/s, at ambient pressure p_inf.

    Bounded below by params.min_sigma_c (the blow-off limit of the unsteady model).
    """
    validation.non_negative("ventilation_mass_flow", mdot, "kg/s")
    q = 0.5 * params.rho * speed * speed
    sigma_v = (p_inf - params.p_vapour) / q
    if sigma_v <= 0.0:
        raise ModelInputError(
            f"ambient pressure p_inf = {p_inf:g} Pa is at or below the vapour pressure "
            f"{params.p_vapour:g} Pa (expected p_inf > p_vapour: sigma_v <= 0 means no cavity)"
        )
    lo = params.min_sigma_c
    if mdot == 0.0 or sigma_v <= lo:
        return sigma_v if mdot == 0.0 else min(lo, sigma_v)
    if mass_flow(lo, p_inf, speed, params) <= mdot:
        return lo
    return brentq(lambda s: mass_flow(s, p_inf, speed, params) - mdot, lo, sigma_v,
                  xtol=1e-15, rtol=1e-13)


def steady_ventilation_for_length(length: float, depth: float, speed: float,
                                  params: CavityParams | None = None) -> float:
    """Injected air, kg/s, that holds a steady cavity of `length` m at `depth` m, `speed` m/s.

    Uses the model's own steady relations (slice-law length, S_c = Sn (1 + Cx / sigma_c),
    the configured leakage law). Returns 0 when the natural cavity is already at least
    that long (ventilation can only lengthen a cavity).
    """
    params = params or CavityParams()
    validation.finite("depth", depth, "m")
    validation.positive("speed", speed, "m/s")
    sigma_c = sigma_for_length(length, params)
    p_inf = params.p_surface + params.rho * params.gravity * depth
    q = 0.5 * params.rho * speed * speed
    if p_inf - sigma_c * q <= params.p_vapour:
        return 0.0
    return mass_flow(sigma_c, p_inf, speed, params)


def steady_length_for_mass_flow(mdot: float, depth: float, speed: float,
                                params: CavityParams | None = None) -> float:
    """Inverse of `steady_ventilation_for_length`: the steady length, m, for `mdot` kg/s."""
    params = params or CavityParams()
    p_inf = params.p_surface + params.rho * params.gravity * depth
    sigma_c = sigma_for_mass_flow(mdot, p_inf, speed, params)
    return correlations.icsep_length(sigma_c, params.cavitator_diameter, params.cx0,
                                     params.icsep_a, params.closure)

