"""Eq. 59 through the Cavity FMU's own slave class (cosim.rl.eq59).

Tolerance: the run calls the same CavityModel code as a loop over the model itself would,
through the slave's FMI calls; the numbers are expected to be the same bits, and are
compared with rtol = 1e-12 (a reordering of one sum, were the slave to change, would
stay far below it; a changed step or input would not).
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.rl.eq59 import (
    cavity_parameters,
    eq59_pressure,
    eq59_speed,
    equivalent_depth,
    run_eq59,
)
from fmus.cavity.model import (
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)

RTOL = 1e-12


def _model_loop(flow_of, duration: float, control_dt: float, params: CavityParams):
    """The cavity stepped directly (no FMU): the oracle for the slave's run."""
    n = round(duration / control_dt)
    p0, v0 = float(eq59_pressure(0.0)), float(eq59_speed(0.0))
    depth = equivalent_depth(p0, params)
    model = CavityModel(params)
    inputs = CavityInputs(cavitator_position=np.array([0.0, -depth, 0.0]),
                          cavitator_velocity=np.array([v0, 0.0, 0.0]),
                          ventilation_mass_flow=steady_ventilation_for_length(
                              1.8, depth, v0, params),
                          ambient_pressure_override=p0, use_pressure_override=True)
    model.initialize(inputs)
    lengths, x = [], 0.0
    for k in range(n):
        t = k * control_dt
        speed = float(eq59_speed(t))
        lengths.append(model.length)
        inputs.cavitator_position = np.array([x, -depth, 0.0])
        inputs.cavitator_velocity = np.array([speed, 0.0, 0.0])
        inputs.ambient_pressure_override = float(eq59_pressure(t))
        inputs.ventilation_mass_flow = flow_of(model.length)
        model.advance(control_dt, inputs)
        x += speed * control_dt
    return np.array(lengths)


def test_eq59_through_the_cavity_slave_is_the_model_loop():
    params = CavityParams(dt=5e-4)

    def flow_of(length: float) -> float:  # a proportional law: the loop is closed
        return max(0.0, 3e-3 + 0.02 * (1.8 - length))

    res = run_eq59(lambda dt, depth, speed, length, ref: flow_of(length), duration=0.5,
                   params=params, transient=0.2)
    expected = _model_loop(flow_of, 0.5, 1e-3, params)
    np.testing.assert_allclose(res["length"], expected, rtol=RTOL, atol=0.0)
    assert np.ptp(res["length"]) > 1e-3  # the comparison is not void
    assert not res["collapsed"].any()


def test_eq59_meets_the_cavity_fmus_own_guards():
    with pytest.raises(RuntimeError, match=r"input ventilation.mass_flow = 200.0 kg/s is "
                                           r"outside its valid range \[0, 100\]"):
        run_eq59(lambda dt, depth, speed, length, ref: 200.0, duration=0.01, cavity_dt=5e-4)


def test_cavity_parameters_name_every_field_as_the_fmu_does():
    values = cavity_parameters(CavityParams(leakage_area="cavitator"))
    assert values["leakage_area"] == "cavitator" and values["dt"] == CavityParams().dt
    assert values["station[1].s"] == CavityParams().station_s[0]
    assert "station_s" not in values
