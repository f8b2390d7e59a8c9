"""Physical constants and the paper's parameters (Section 5.1), in SI units.

One place for every number that more than one model uses, so that the Cavity, the
Vehicle, the controllers and the DQN environment cannot drift apart.
"""

from __future__ import annotations

import math

RHO_WATER = 1000.0
"""Water density, kg/m^3 (the figures of docs/physics.md use 1000)."""
GRAVITY = 9.81
"""Gravitational acceleration, m/s^2."""
P_SURFACE = 101000.0
"""Ambient pressure at the free surface, Pa (paper Section 5.1)."""
P_VAPOUR = 2450.0
"""Vapour pressure of water, Pa (paper Section 5.1)."""
R_AIR = 287.05
"""Specific gas constant of air, J/(kg K)."""
T_GAS = 293.0
"""Cavity gas temperature, K (isothermal gas balance)."""

# Vehicle (paper Section 5.1)
VEHICLE_MASS = 7.599
VEHICLE_INERTIA = (1.0, 2.058, 2.058)
BODY_DIAMETER = 0.1
BODY_LENGTH = 0.8
CAVITATOR_DIAMETER = 0.035
CAVITATOR_CX0 = 0.82
CAVITATOR_AREA = math.pi * (CAVITATOR_DIAMETER / 2.0) ** 2
CAVITATOR_TO_CG = 0.5
"""Distance from the cavitator to the centre of mass along the axis, m. Chosen so that the
paper's ADRC gain b0 = q Sn Cx l / Jzz = 468.7 at 70 m/s holds (l = 0.499 m)."""

# Operating point
SPEED_NOMINAL = 70.0
CAVITY_LENGTH_REF = 1.8

# Cavity model
ICSEP_A = 2.0
"""Logvinovich's constant A of k = 4 pi / A^2 (docs/physics.md §2)."""
LEAKAGE_GAMMA = 0.015
"""Re-entrant-jet leakage coefficient gamma (paper: 0.015)."""

# Integration
DT_INTERNAL = 1e-4
"""Fixed internal step of the Cavity and Vehicle models, s (paper Section 5.1)."""


def ambient_pressure(depth: float) -> float:
    """Hydrostatic pressure at `depth` metres below the surface (depth positive down), Pa."""
    return P_SURFACE + RHO_WATER * GRAVITY * depth


def cavitator_drag_coefficient(sigma: float, cx0: float = CAVITATOR_CX0) -> float:
    """Disk cavitator drag coefficient Cx = Cx0 (1 + sigma)."""
    return cx0 * (1.0 + sigma)
