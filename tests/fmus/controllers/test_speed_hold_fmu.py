"""SpeedHold FMU: the role `speed` interface, the numpy law's numbers step for step, and
the initial thrust computed from the inputs set in initialisation mode."""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from cosim.catalog import CATALOG
from cosim.slave import initialize, open_slave
from fmus.controllers.roles import role_interface
from fmus.controllers.speed import SpeedHold, cavitator_drag

START = {"speed": 69.0, "speed_command": 70.0, "sigma": 0.04, "theta": 0.05}
# (dt, inputs) with a change of step size half way
STEPS = [(1e-3 if k < 30 else 2.5e-3,
          {"speed": 69.0 + 0.02 * k, "speed_command": 70.0, "sigma": 0.04 - 1e-4 * k,
           "theta": 0.05 * math.cos(0.1 * k)}) for k in range(60)]


@pytest.mark.parametrize("item", [s for s in CATALOG if s.role == "speed"],
                         ids=lambda s: s.name)
def test_every_fmu_of_the_speed_role_has_its_interface(fmu_dir, item):
    md = read_model_description(str(fmu_dir / f"{item.name}.fmu"))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    role_inputs, role_outputs = role_interface("speed")
    assert inputs == role_inputs
    assert role_outputs <= outputs


def test_speed_role_is_in_the_catalog():
    assert [s.name for s in CATALOG if s.role == "speed"] == ["SpeedHold"]


@pytest.mark.parametrize("params", [{}, {"kp": 20.0, "max_thrust": 2020.0,
                                         "time_constant": 0.02}])
def test_fmu_matches_the_numpy_law(fmu_dir, params):
    plain = SpeedHold(**params)
    plain.start(**START)
    slave = open_slave(fmu_dir / "SpeedHold.fmu")
    try:
        initialize(slave, values={**params, **START})
        assert slave.get("thrust") == plain.thrust
        t, held = 0.0, STEPS[0][0]
        for dt, inputs in STEPS:
            slave.set(inputs)
            slave.fmu.doStep(t, dt)
            t += dt
            plain.step(held, **inputs)  # the FMU integrates over the time it held its output
            held = dt
            s = plain.signals()
            assert slave.get("thrust") == s["thrust"]
            assert slave.get("thrust_command") == s["command"]
            assert slave.get("pi.integral") == s["integral"]
    finally:
        slave.free()


def test_initial_thrust_is_the_equilibrium_of_the_inputs_set_in_initialisation(fmu_dir):
    slave = open_slave(fmu_dir / "SpeedHold.fmu")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.set({"speed": 70.0, "speed_command": 70.0, "sigma": 0.05, "theta": 0.0})
        first = slave.get("thrust")  # an initial unknown, read in initialisation mode
        assert first == pytest.approx(cavitator_drag(70.0, 0.05), rel=1e-12)
        # a master's later sweep brings the loop's other initial outputs
        slave.set({"sigma": 0.03, "theta": 0.1})
        steady = cavitator_drag(70.0, 0.03) + 7.599 * 9.81 * math.sin(0.1)
        assert slave.get("thrust") == pytest.approx(steady, rel=1e-12)
        slave.fmu.exitInitializationMode()
        assert slave.get("thrust") == pytest.approx(steady, rel=1e-12)
        assert slave.get("pi.integral") == pytest.approx(0.0, abs=1e-9)
        slave.fmu.doStep(0.0, 1e-3)  # at equilibrium nothing moves
        assert slave.get("thrust") == pytest.approx(steady, rel=1e-12)
    finally:
        slave.free()
