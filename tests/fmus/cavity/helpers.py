"""Shared set-ups for the cavity tests."""

from __future__ import annotations

import numpy as np

from fmus.cavity.model import CavityInputs, CavityModel, CavityParams

RHO_Q70 = 0.5 * 1000.0 * 70.0**2


def inputs(depth: float = 5.0, speed: float = 70.0, mdot: float = 0.0, x: float = 0.0,
           **kw: object) -> CavityInputs:
    return CavityInputs(
        cavitator_position=np.array([x, -depth, 0.0]),
        cavitator_velocity=np.array([speed, 0.0, 0.0]),
        ventilation_mass_flow=mdot,
        **kw,
    )


def follow(model: CavityModel, inp: CavityInputs, duration: float) -> None:
    """Advance with the inputs' position moved to where the held velocity has taken the
    cavitator (as the vehicle would report it)."""
    model.advance(duration, inp)
    inp.cavitator_position = inp.cavitator_position + inp.cavitator_velocity * duration


def natural_at_sigma(sigma: float, speed: float = 70.0, **params: object) -> CavityModel:
    """Natural cavity at a prescribed sigma through the pressure override, grown from
    nothing until its first slice has closed (plus a margin of 20 steps)."""
    p_vap = 2450.0
    p_inf = p_vap + sigma * 0.5 * 1000.0 * speed**2
    model = CavityModel(CavityParams(initial_state="empty", **params))
    inp = inputs(speed=speed, ambient_pressure_override=p_inf, use_pressure_override=True)
    model.initialize(inp)
    dt = model.params.dt
    while not model.closed:
        follow(model, inp, 50 * dt)
    follow(model, inp, 20 * dt)
    return model
