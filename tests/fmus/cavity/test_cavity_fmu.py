"""The Cavity FMU gives the plain model's numbers and reports bad input and collapse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.slave import initialize, open_slave
from fmus.cavity.model import CavityInputs, CavityModel, CavityParams

DEPTH = 5.0
FLOW = 0.012


def _inputs(k: int, h: float, depth: float = DEPTH, flow: float = FLOW) -> CavityInputs:
    t = k * h
    return CavityInputs(cavitator_position=np.array([70.0 * t, -depth, 0.0]),
                        cavitator_velocity=np.array([70.0, 0.0, 0.0]),
                        attitude=np.array([0.0, 0.002, 0.0]),
                        cavitator_force=np.array([-2000.0, 15.0, 0.0]),
                        ventilation_mass_flow=flow)


def _fmu_values(u: CavityInputs) -> dict[str, float]:
    values = {}
    for i, c in enumerate("xyz"):
        values[f"cavitator.position.{c}"] = float(u.cavitator_position[i])
        values[f"cavitator.velocity.{c}"] = float(u.cavitator_velocity[i])
        values[f"cavitator.force.{c}"] = float(u.cavitator_force[i])
    for i, a in enumerate(("phi", "theta", "psi")):
        values[f"attitude.{a}"] = float(u.attitude[i])
    values["ventilation.mass_flow"] = u.ventilation_mass_flow
    return values


def test_fmu_matches_plain_model(fmu_dir):
    h = 1e-3
    plain = CavityModel(CavityParams())
    plain.initialize(_inputs(0, h))
    slave = open_slave(fmu_dir / "Cavity.fmu")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.set(_fmu_values(_inputs(0, h)))
        slave.fmu.exitInitializationMode()
        assert slave.get("cavity.length") == plain.length
        for k in range(20):
            u = _inputs(k, h)
            slave.set(_fmu_values(u))
            slave.fmu.doStep(k * h, h)
            plain.advance(h, u)
        assert slave.get("cavity.length") == plain.length
        assert slave.get("cavity.pressure") == plain.pressure
        assert slave.get("sigma.cavity") == plain.sigma_c
        end = _inputs(20, h)
        geometry = plain.station_geometry(end)
        for k in (1, 10, 20):
            assert slave.get(f"station[{k}].radius") == geometry.radius[k - 1]
            assert slave.get(f"station[{k}].offset.y") == geometry.offset_y[k - 1]
        assert not slave.get("cavity.collapsed")
    finally:
        slave.free()


@pytest.mark.parametrize(("name", "value", "words"), [
    ("cavitator.velocity.x", math.nan, "input cavitator.velocity.x = nan"),
    ("cavitator.velocity.x", -70.0, "input cavitator.velocity.x = -70.0"),
    ("ventilation.mass_flow", -0.01, "input ventilation.mass_flow = -0.01 kg/s"),
])
def test_bad_input_is_discarded_and_named(fmu_dir, name, value, words):
    slave = open_slave(fmu_dir / "Cavity.fmu")
    try:
        initialize(slave, values=_fmu_values(_inputs(0, 1e-3)))
        before = slave.get("cavity.length")
        slave.set({name: value})
        with pytest.raises(FMICallException) as err:
            slave.fmu.doStep(0.0, 1e-3)
        assert err.value.status == 2
        assert words in slave.last_error()
        assert slave.get("cavity.length") == before
    finally:
        slave.free()


def test_step_not_a_multiple_of_the_internal_step_is_refused(fmu_dir):
    slave = open_slave(fmu_dir / "Cavity.fmu")
    try:
        initialize(slave, values=_fmu_values(_inputs(0, 1e-3)))
        with pytest.raises(FMICallException):
            slave.fmu.doStep(0.0, 1.5e-4)
        assert "not a positive integer multiple of the internal step" in slave.last_error()
    finally:
        slave.free()


def test_collapse_stops_with_a_message_and_keeps_outputs(fmu_dir):
    # a ventilated cavity at 15 m, then the ventilation stops: the natural cavity there is
    # about 0.6 m, shorter than the body
    slave = open_slave(fmu_dir / "Cavity.fmu")
    try:
        initialize(slave, values=_fmu_values(_inputs(0, 1e-2, depth=15.0, flow=0.08)))
        status = None
        for k in range(400):
            slave.set(_fmu_values(_inputs(k, 1e-2, depth=15.0, flow=0.0)))
            try:
                slave.fmu.doStep(k * 1e-2, 1e-2)
            except FMICallException as err:
                status = err.status
                break
        assert status is not None, "the cavity never collapsed"
        assert "the cavity collapsed" in slave.last_error()
        assert slave.get("cavity.collapsed")
        assert slave.get("cavity.length") >= 0.8  # the last valid value
    finally:
        slave.free()


def test_position_held_by_the_importer_is_replaced_by_the_flown_path(fmu_dir):
    # a tool that leaves the position input at its start value: the cavity must not fold
    slave = open_slave(fmu_dir / "Cavity.fmu")
    try:
        initialize(slave, values=_fmu_values(_inputs(0, 1e-3)))
        for k in range(30):
            slave.fmu.doStep(k * 1e-3, 1e-3)
        assert any(status == "warning" and "integrates the velocity" in text
                   for status, text in slave.messages)
        assert 1.5 < slave.get("cavity.length") < 2.2
    finally:
        slave.free()
