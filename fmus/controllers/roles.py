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
    Var("turn_rate", "input", "rad/s", "rate of the turn being flown, either side (the "
        "heading guidance's planned rate), for the trim of the turn; 0: level flight", 0.0,
        min=-10.0, max=10.0),
)
DEPTH_OUTPUTS = (
    Var("theta_ref", "output", "rad", "pitch angle command for the pitch loop"),
)

HEADING_INPUTS = (
    Var("psi_ref", "input", "rad", "heading (yaw) angle command (positive nose to port)", 0.0,
        min=-100.0, max=100.0),
    Var("psi", "input", "rad", "measured heading angle", 0.0, min=-100.0, max=100.0),
    Var("omega_y", "input", "rad/s", "measured yaw rate, body y (positive nose to port)",
        0.0, min=-100.0, max=100.0),
)
HEADING_OUTPUTS = (
    Var("delta_v", "output", "rad", "vertical cavitator rudder angle (positive nose to "
        "port)"),
)

GUIDANCE_INPUTS = (
    Var("heading_command", "input", "rad", "heading to reach (positive to port)", 0.0,
        min=-100.0, max=100.0),
    Var("psi", "input", "rad", "measured heading angle", 0.0, min=-100.0, max=100.0),
)
GUIDANCE_OUTPUTS = (
    Var("psi_ref", "output", "rad", "heading reference for the heading loop"),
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

SENSOR_UNITS = ("m", "m/s", "rad", "rad/s")
"""Unit of each channel of a Sensor FMU (the count and the units are fixed at build: a
connection checks units). The shipped systems measure depth, depth rate, pitch angle and
pitch rate with them."""
SENSOR_CHANNELS = len(SENSOR_UNITS)
SENSOR_INPUTS = tuple(
    Var(f"u[{k}]", "input", unit, f"true value of channel {k}", 0.0)
    for k, unit in enumerate(SENSOR_UNITS, start=1))
SENSOR_OUTPUTS = tuple(
    Var(f"y[{k}]", "output", unit, f"measured value of channel {k}")
    for k, unit in enumerate(SENSOR_UNITS, start=1))

ROLES = {
    "ventilation": (VENTILATION_INPUTS, VENTILATION_OUTPUTS),
    "pitch": (PITCH_INPUTS, PITCH_OUTPUTS),
    "depth": (DEPTH_INPUTS, DEPTH_OUTPUTS),
    "speed": (SPEED_INPUTS, SPEED_OUTPUTS),
    "heading": (HEADING_INPUTS, HEADING_OUTPUTS),
    "guidance": (GUIDANCE_INPUTS, GUIDANCE_OUTPUTS),
    "sensor": (SENSOR_INPUTS, SENSOR_OUTPUTS),
}


OPTIONAL_INPUTS: dict[str, frozenset[str]] = {"depth": frozenset({"turn_rate"})}
"""Role inputs an FMU of the role may lack: a depth loop for level flight needs no turn
rate. A system that connects one to an FMU without it fails its connection check."""


def role_interface(role: str, optional: bool = False) -> tuple[set[str], set[str]]:
    """(input names, output names) that every FMU of `role` must have; with `optional`,
    the inputs it may also have (OPTIONAL_INPUTS) are included."""
    inputs, outputs = ROLES[role]
    names_in = {n for v in inputs for n in v.names()}
    if not optional:
        names_in -= OPTIONAL_INPUTS.get(role, frozenset())
    return names_in, {n for v in outputs for n in v.names()}
