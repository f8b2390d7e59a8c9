"""Inputs of the cavity model and their checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..common.errors import ModelInputError
from . import validation


def _zeros() -> np.ndarray:
    return np.zeros(3)


@dataclass
class CavityInputs:
    """What the vehicle and the ventilation controller tell the cavity, held over a step.

    cavitator_position, cavitator_velocity: launch frame, m and m/s (x component > 0).
    attitude: (phi, theta, psi), rad, see docs/conventions.md.
    cavitator_force: body frame, N (x drag; y, z side forces drive the axis drift).
    ventilation_mass_flow: injected air, kg/s, >= 0.
    ambient_pressure_override / use_pressure_override: when enabled, the ambient pressure
        at the cavitator (and at every slice born meanwhile) is this value, Pa, instead of
        the hydrostatic p_surface + rho g depth.
    """

    cavitator_position: np.ndarray = field(default_factory=_zeros)
    cavitator_velocity: np.ndarray = field(default_factory=lambda: np.array([70.0, 0.0, 0.0]))
    attitude: np.ndarray = field(default_factory=_zeros)
    cavitator_force: np.ndarray = field(default_factory=_zeros)
    ventilation_mass_flow: float = 0.0
    ambient_pressure_override: float = 0.0
    use_pressure_override: bool = False


def _vector(name: str, unit: str, vec: object) -> list[float]:
    # Fast path for the usual float ndarray; anything odd goes through the checked path so
    # that the message names the exact component.
    xs = vec.tolist() if isinstance(vec, np.ndarray) and vec.ndim == 1 else None
    if xs is not None and len(xs) == 3:
        a, b, c = xs
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            return [float(a), float(b), float(c)]
    try:
        arr = np.asarray(vec, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{name} = {vec!r} is not a vector of 3 reals") from exc
    if arr.shape != (3,):
        raise ModelInputError(f"{name} has {arr.size} components (expected 3)")
    return [validation.finite(f"{name}[{k}]", arr[k], unit) for k in range(3)]


def unpack_pose(position: object, velocity: object, attitude: object) -> tuple[float, ...]:
    """The first nine floats of unpack() for a pose alone (what the station geometry needs):
    x, y, z, vx, vy, vz, phi, theta, psi, with the same checks and messages."""
    out = _vector("cavitator_position", "m", position)
    out += _vector("cavitator_velocity", "m/s", velocity)
    out += _vector("attitude", "rad", attitude)
    if out[3] <= 0.0:
        raise ModelInputError(
            f"cavitator_velocity[0] = {out[3]:g} m/s is out of range (expected > 0: the cavity "
            "model needs forward flight)"
        )
    return tuple(out)


def unpack(inputs: CavityInputs) -> tuple[float, ...]:
    """Check `inputs` and return them as 14 floats:
    x, y, z, vx, vy, vz, phi, theta, psi, fx, fy, fz, mdot, p_override (nan when disabled).

    Raises ModelInputError naming the offending variable, its value and the expected range.
    """
    out = _vector("cavitator_position", "m", inputs.cavitator_position)
    out += _vector("cavitator_velocity", "m/s", inputs.cavitator_velocity)
    out += _vector("attitude", "rad", inputs.attitude)
    out += _vector("cavitator_force", "N", inputs.cavitator_force)
    if out[3] <= 0.0:
        raise ModelInputError(
            f"cavitator_velocity[0] = {out[3]:g} m/s is out of range (expected > 0: the cavity "
            "model needs forward flight)"
        )
    mdot = inputs.ventilation_mass_flow
    if not (type(mdot) is float and 0.0 <= mdot < math.inf):
        mdot = validation.non_negative("ventilation_mass_flow", mdot, "kg/s")
    out.append(mdot)
    if inputs.use_pressure_override:
        out.append(validation.positive("ambient_pressure_override",
                                       inputs.ambient_pressure_override, "Pa"))
    else:
        out.append(math.nan)
    return tuple(out)


INPUT_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "fx", "fy", "fz", "mdot",
               "p_override")
"""The packed inputs (what `unpack` returns, and the model's `packed_inputs` array holds):
launch position and velocity, attitude, body-frame cavitator force, injected mass flow and
the ambient pressure override (nan: hydrostatic)."""

_PACKED_FIELDS = (("cavitator_position", "m", 0), ("cavitator_velocity", "m/s", 3),
                  ("attitude", "rad", 6), ("cavitator_force", "N", 9))


def check_packed(u: np.ndarray) -> None:
    """Raise ModelInputError, with the message `unpack` gives, for what `unpack` refuses in
    packed inputs (the compiled kernel refuses the same and leaves the message to this)."""
    values = u.tolist()
    override = values[13]
    if (math.isfinite(sum(values[:13])) and values[3] > 0.0 and values[12] >= 0.0
            and (override != override or 0.0 < override < math.inf)):
        return  # the usual case: nothing to name
    for name, unit, first in _PACKED_FIELDS:
        for k in range(3):
            validation.finite(f"{name}[{k}]", values[first + k], unit)
    unpack_pose(values[0:3], values[3:6], values[6:9])
    validation.non_negative("ventilation_mass_flow", values[12], "kg/s")
    if values[13] == values[13]:
        validation.positive("ambient_pressure_override", values[13], "Pa")
