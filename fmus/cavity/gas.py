"""Cavity gas: isothermal ideal gas, p_c = p_g + p_v with p_g = m R T / Vc, the mass
balance dm/dt = mdot_in - rho_g Q_out (the paper's Eq. 4 in mass form, docs/physics.md §4,
**H**), the blow-off limit, and the leakage of the current state (leakage.py)."""

from __future__ import annotations

import math

from .leakage import NATURAL, leakage_flow
from .params import CavityParams


class GasLaw:
    """Pressure and leakage of the cavity gas; constants bound once, called every step."""

    def __init__(self, params: CavityParams) -> None:
        self.rho = params.rho
        self.p_v = params.p_vapour
        self.rt = params.gas_rt
        self.min_sigma_c = params.min_sigma_c
        self.s_ref_is_cavity = params.leakage_area == "cavity"
        self.sn = params.cavitator_area
        self.dn = params.cavitator_diameter
        self.g = params.gravity
        self.gamma = params.leakage_gamma
        self.twin_vortex = params.twin_vortex

    def state(self, mass: float, vol: float, s_max: float, p_inf: float,
              speed: float) -> tuple[float, float, float, float, float, float, float, int]:
        """Gas state for gas mass `mass` kg in volume `vol` m^3 at the cavitator conditions:
        p_g = m R T / Vc, p_c = p_g + p_v (Eq. 4, docs/physics.md §4), the cavitation numbers
        and the leakage (Eq. 5, leakage.py).

        Returns (mass, vented, p_g, sigma_v, sigma_c, q_out, m_out, regime): the mass left
        after blow-off, the mass vented by it, the gas pressure, both cavitation numbers,
        the leakage volume and mass flows and the leakage regime.

        Blow-off: a cavity cannot hold gas above p_inf - p_v - min_sigma_c q (q = rho V^2/2);
        the excess leaves at once. It matters while the cavity grows from a tiny volume and
        when the ambient pressure drops abruptly; at steady state it never binds.
        """
        q = 0.5 * self.rho * speed * speed
        p_cap = p_inf - self.p_v - self.min_sigma_c * q
        if p_cap < 0.0:
            p_cap = 0.0
        vented = 0.0
        p_g = 0.0
        if mass > 0.0:
            p_g = mass * self.rt / vol if vol > 0.0 else math.inf
            if p_g > p_cap:
                kept = p_cap * vol / self.rt
                vented = mass - kept
                mass = kept
                p_g = p_cap
        sigma_v = (p_inf - self.p_v) / q
        sigma_c = sigma_v - p_g / q
        if p_g > 0.0:
            s_ref = s_max if self.s_ref_is_cavity else self.sn
            q_out, regime = leakage_flow(speed, sigma_v, sigma_c, s_ref, self.dn, self.g,
                                         self.gamma, self.twin_vortex)
            return mass, vented, p_g, sigma_v, sigma_c, q_out, p_g / self.rt * q_out, regime
        return mass, vented, p_g, sigma_v, sigma_c, 0.0, 0.0, NATURAL


def exchange(mass: float, injected: float, leak_mass_flow: float,
             dt: float) -> tuple[float, float]:
    """One step of dm/dt = mdot_in - rho_g Q_out (docs/physics.md §4) with the leakage
    mass flow held: (the new mass, the mass leaked). The leak is clipped to the gas there
    is, so no mass goes negative."""
    leak = min(leak_mass_flow * dt, mass + injected)
    return mass + injected - leak, leak
