"""The variable tables of each controller role.

Every FMU of a role declares exactly these inputs and outputs (plus its own parameters and
extra outputs), so any FMU of the role drops in for another without rewiring.
"""

from __future__ import annotations

from ..common.variables import Var

VENTILATION_INPUTS = (
    Var("depth", "input", "m", "vehicle depth below the surface (positive down)", 0.0,
        min=-1.0, max=1000.0),
    Var("speed", "input", "m/s", "vehicle speed", 70.0, min=1.0, max=500.0),
    Var("cavity.length", "input", "m", "current cavity length", 1.8, min=0.0, max=100.0),
    Var("cavity.length_ref", "input", "m", "cavity length to hold", 1.8, min=0.0, max=100.0),
)
VENTILATION_OUTPUTS = (
    Var("ventilation.mass_flow", "output", "kg/s", "mass flow of injected air"),
)

PITCH_INPUTS = (
    Var("theta_ref", "input", "rad", "pitch angle command (positive nose up)", 0.0,
        min=-1.6, max=1.6),
    Var("theta", "input", "rad", "measured pitch angle", 0.0, min=-3.2, max=3.2),
    Var("omega_z", "input", "rad/s", "measured pitch rate (positive nose up)", 0.0,
        min=-100.0, max=100.0),
)
PITCH_OUTPUTS = (
    Var("delta_h", "output", "rad", "horizontal cavitator rudder angle (positive nose up)"),
)

DEPTH_INPUTS = (
    Var("depth_ref", "input", "m", "depth command (positive down)", 0.0,
        min=-1.0, max=1000.0),
    Var("depth", "input", "m", "measured depth (positive down)", 0.0, min=-10.0, max=1000.0),
    Var("depth_rate", "input", "m/s", "rate of depth (positive going down)", 0.0,
        min=-500.0, max=500.0),
)
DEPTH_OUTPUTS = (
    Var("theta_ref", "output", "rad", "pitch angle command for the pitch loop"),
)

SPEED_INPUTS = (
    Var("speed", "input", "m/s", "measured vehicle speed", 70.0, min=1.0, max=500.0),
    Var("speed_command", "input", "m/s", "speed to hold", 70.0, min=1.0, max=500.0),
    Var("sigma", "input", "1", "cavitation number of the cavity (for the drag Cx)", 0.035,
        min=0.0, max=10.0),
    Var("theta", "input", "rad", "measured pitch angle (for the weight's axial component)",
        0.0, min=-3.2, max=3.2),
)
SPEED_OUTPUTS = (
    Var("thrust", "output", "N", "axial thrust of the propulsion"),
)

ROLES = {
    "ventilation": (VENTILATION_INPUTS, VENTILATION_OUTPUTS),
    "pitch": (PITCH_INPUTS, PITCH_OUTPUTS),
    "depth": (DEPTH_INPUTS, DEPTH_OUTPUTS),
    "speed": (SPEED_INPUTS, SPEED_OUTPUTS),
}


def role_interface(role: str) -> tuple[set[str], set[str]]:
    """(input names, output names) that every FMU of `role` must have."""
    inputs, outputs = ROLES[role]
    return ({n for v in inputs for n in v.names()}, {n for v in outputs for n in v.names()})
