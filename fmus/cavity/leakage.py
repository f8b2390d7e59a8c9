"""Gas leakage from a ventilated cavity (the paper's leakage equation, Eq. 5; docs/physics.md
§4).

Volumetric leakage Q_out (m^3/s at cavity conditions) for the two closure regimes of the
paper's leakage equation. Plain `math` on floats: the model calls this every internal step.

Confidence: the re-entrant-jet law is **M** (its form is classical; the paper's reference
area pi Rn^2 is probably an extraction slip for the cavity mid-section). The twin-vortex
branch and the regime criterion could not be recovered from the paper's text: the forms
here are **L** (branch) and **L-M** (criterion). Over the paper's envelope (55..85 m/s,
sigma_c >= 0.03) the criterion F is 40..200, far above 1.5, so only the re-entrant branch
is ever active; the twin-vortex branch exists to be switchable.
"""

from __future__ import annotations

import math

REENTRANT_JET = 1
TWIN_VORTEX = 2
NATURAL = 0

LEAKAGE_AREAS = ("cavity", "cavitator")
"""S_ref options: "cavity" = mid-section S_c (max slice area, default), "cavitator" = pi Rn^2."""

REGIME_THRESHOLD = 1.5
"""Re-entrant jet when F = sigma_c^1.5 Fr_n^2 >= 1.5 (**L-M**)."""

TWIN_VORTEX_COEFFICIENT = 0.27
"""C_Q = 0.27 / (sigma_c^4 Fr_n^4) in the twin-vortex regime (**L**)."""


def cavitator_froude(speed: float, dn: float, gravity: float) -> float:
    """Fr_n = V / sqrt(g Dn)."""
    return speed / math.sqrt(gravity * dn)


def regime_criterion(sigma_c: float, froude: float) -> float:
    """F = sigma_c^1.5 Fr_n^2 (**L-M**); re-entrant jet when F >= 1.5."""
    return max(sigma_c, 0.0) ** 1.5 * froude * froude


def reentrant_jet_flow(speed: float, s_ref: float, sigma_v: float, sigma_c: float,
                       gamma: float) -> float:
    """Q_out = gamma V S_ref (sigma_v / sigma_c - 1), clipped at 0 (**M**).

    No negative leakage: when sigma_c >= sigma_v (cavity pressure at or below the vapour
    pressure, i.e. no gas) the cavity does not leak gas. Requires sigma_c > 0.
    """
    if sigma_c >= sigma_v:
        return 0.0
    return gamma * speed * s_ref * (sigma_v / sigma_c - 1.0)


def twin_vortex_flow(speed: float, dn: float, sigma_c: float, froude: float) -> float:
    """Q_out = C_Q V Dn^2 with C_Q = 0.27 / (sigma_c^4 Fr_n^4) (**L**, not recoverable from
    the paper; a plausible form of the classical twin-vortex law). Requires sigma_c > 0."""
    s2f2 = sigma_c * sigma_c * froude * froude
    return TWIN_VORTEX_COEFFICIENT / (s2f2 * s2f2) * speed * dn * dn


def leakage_flow(speed: float, sigma_v: float, sigma_c: float, s_ref: float, dn: float,
                 gravity: float, gamma: float, twin_vortex: bool) -> tuple[float, int]:
    """Volumetric leakage and regime for the current cavitator conditions.

    Returns (Q_out, regime) with regime 0 natural (sigma_c >= sigma_v: no gas to leak),
    1 re-entrant jet, 2 twin vortex (only when `twin_vortex` is True and F < 1.5).
    `s_ref` is the re-entrant reference area already chosen by the caller (see
    LEAKAGE_AREAS). sigma_c must be > 0 (the model keeps it above its blow-off limit).
    """
    if sigma_c >= sigma_v:
        return 0.0, NATURAL
    if twin_vortex:
        froude = cavitator_froude(speed, dn, gravity)
        if regime_criterion(sigma_c, froude) < REGIME_THRESHOLD:
            return twin_vortex_flow(speed, dn, sigma_c, froude), TWIN_VORTEX
    return reentrant_jet_flow(speed, s_ref, sigma_v, sigma_c, gamma), REENTRANT_JET


def ventilation_coefficient(q: float, speed: float, dn: float) -> float:
    """C_Q = Q / (V Dn^2)."""
    return q / (speed * dn * dn)
