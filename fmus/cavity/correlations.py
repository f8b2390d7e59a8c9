"""Steady cavity correlations for a disk cavitator (docs/physics.md §2-3).

Closed-form and scalar: they validate the unsteady slice model and feed its steady
relations (fmus/cavity/steady.py). Confidence marks follow the reference: H high,
M medium, L low. Lengths and diameters in m, pressures in Pa, speeds in m/s.
"""

from __future__ import annotations

import math

from ..common import constants
from ..common.errors import ModelInputError
from . import validation


def cavitation_number(p_inf: float, p_c: float, speed: float,
                      rho: float = constants.RHO_WATER) -> float:
    """sigma = 2 (p_inf - p_c) / (rho V^2). **H**"""
    validation.positive("speed", speed, "m/s")
    return 2.0 * (p_inf - p_c) / (rho * speed * speed)


def cavity_pressure(sigma: float, p_inf: float, speed: float,
                    rho: float = constants.RHO_WATER) -> float:
    """Inverse of `cavitation_number`: p_c = p_inf - sigma rho V^2 / 2."""
    return p_inf - 0.5 * sigma * rho * speed * speed


def drag_coefficient(sigma: float, cx0: float = constants.CAVITATOR_CX0) -> float:
    """Disk cavitator drag coefficient Cx = Cx0 (1 + sigma). **H**"""
    return cx0 * (1.0 + sigma)


def savchenko_diameter(sigma: float, dn: float = constants.CAVITATOR_DIAMETER,
                       cx0: float = constants.CAVITATOR_CX0) -> float:
    """Savchenko's maximum cavity diameter Dc = Dn sqrt(Cx / sigma). **M**"""
    validation.positive("sigma", sigma)
    return dn * math.sqrt(drag_coefficient(sigma, cx0) / sigma)


def savchenko_length(sigma: float, dn: float = constants.CAVITATOR_DIAMETER) -> float:
    """Savchenko's cavity length Lc = Dn (1.92 / sigma - 3). **M**"""
    validation.positive("sigma", sigma)
    return dn * (1.92 / sigma - 3.0)


def sigma_for_savchenko_length(length: float, dn: float = constants.CAVITATOR_DIAMETER) -> float:
    """The cavitation number at which Savchenko's length equals `length`."""
    validation.positive("length", length, "m")
    return 1.92 / (length / dn + 3.0)


def garabedian_length_ratio(sigma: float) -> float:
    """Garabedian's slenderness Lc / Dc = sqrt(ln(1/sigma) / sigma), valid for sigma < 1. **H**"""
    validation.positive("sigma", sigma)
    if sigma >= 1.0:
        raise ModelInputError(f"sigma = {sigma:g} is out of range (expected < 1)")
    return math.sqrt(math.log(1.0 / sigma) / sigma)


def expansion_coefficient(a: float = constants.ICSEP_A) -> float:
    """Logvinovich's k = 4 pi / A^2 of d2S/dt2 = -k dp / rho. **M**"""
    return 4.0 * math.pi / (a * a)


def initial_area_rate(cx: float, rn: float, speed: float, a: float = constants.ICSEP_A) -> float:
    """dS/dt of a fresh section, (2 pi / A) sqrt(Cx) Rn V. **M-H** (energy balance)"""
    return 2.0 * math.pi / a * math.sqrt(cx) * rn * speed


def icsep_diameter(sigma: float, dn: float = constants.CAVITATOR_DIAMETER,
                   cx0: float = constants.CAVITATOR_CX0) -> float:
    """Steady-limit maximum diameter of the slice law, Dc = Dn sqrt(1 + Cx / sigma).

    Independent of A: the parabola's apex is Sn (1 + Cx / sigma) for every A.
    """
    validation.positive("sigma", sigma)
    return dn * math.sqrt(1.0 + drag_coefficient(sigma, cx0) / sigma)


def icsep_length(sigma: float, dn: float = constants.CAVITATOR_DIAMETER,
                 cx0: float = constants.CAVITATOR_CX0, a: float = constants.ICSEP_A,
                 closure: str = "cavitator") -> float:
    """Steady-limit length of the slice law at constant dp.

    closure="cavitator": distance until the section returns to Sn, Lc = A sqrt(Cx) Dn / sigma
    (the reference's definition). closure="zero": distance until S = 0 (0.9 % longer at
    sigma = 0.03, 1.2 % at sigma = 0.04).
    """
    validation.positive("sigma", sigma)
    cx = drag_coefficient(sigma, cx0)
    base = a * math.sqrt(cx) * dn / sigma
    if closure == "cavitator":
        return base
    validation.choice("closure", closure, ("cavitator", "zero"))
    # S(tau) = Sn + b tau - a tau^2 / 2 reaches 0 at tau_0 = tau_n (1 + sqrt(1 + 2 a Sn / b^2))
    # / 2, and 2 a Sn / b^2 = Sn / (S_max - Sn) = sigma / Cx.
    ratio = cx / sigma
    return base * 0.5 * (1.0 + math.sqrt(1.0 + 1.0 / ratio))
