"""End to end: the SpeedHold propulsion drives the Vehicle's thrust in the main scenario and
holds 70 m/s through the depth manoeuvre from its equilibrium start."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import simulate
from cosim.scenarios import scenario_path
from fmus.controllers.speed import cavitator_drag


@pytest.fixture(scope="module")
def run(fmu_dir):
    # the 1 ms step keeps the propulsion's 1 ms sampling (docs/master.md) at a tenth of
    # the default's macro steps
    return simulate("depth-dqn-adrc", fmu_dir=fmu_dir, progress=False, stop_time=3.0,
                    step=1e-3)


def test_the_propulsion_holds_the_speed_through_the_dive(run):
    r = run
    assert r.ok, r.status_line()
    assert r.metrics()["speed_max_dev_m_s"] <= 0.5
    speed = r.values["vehicle.speed"]
    assert np.abs(speed - 70.0).max() < 0.1  # from the very start: no start transient
    assert r.values["vehicle.depth"][-1] > 3.0  # the dive is under way
    assert np.all(r.values["speed.speed_command"] == 70.0)


def test_the_vehicle_flies_on_the_propulsions_thrust(run):
    r = run
    thrust = r.values["speed.thrust"]
    # the vehicle publishes the thrust it integrated with: the propulsion's, stepped
    # before it in the same macro step
    assert np.array_equal(r.values["vehicle.thrust"], thrust)
    # the initial thrust is the steady drag at the start (speed 70 m/s, level)
    sigma0 = r.values["cavity.sigma.cavity"][0]
    assert thrust[0] == pytest.approx(cavitator_drag(70.0, sigma0), rel=1e-9)


def test_every_vehicle_scenario_uses_the_propulsion():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the tomli backport (a dependency there)
        import tomli as tomllib

    for name in ("depth-dqn-adrc", "depth-dqn-pid", "depth-adrc-constant-cavity",
                 "depth-fixed-ventilation", "pitch-adrc-sine", "uncontrolled"):
        data = tomllib.loads(scenario_path(name).read_text())
        assert data["components"]["speed"]["fmu"] == "SpeedHold.fmu", name
        assert data["components"]["vehicle"]["parameters"]["thrust_mode"] == "input", name
        assert data["connections"]["speed.thrust"] == "vehicle.thrust_input", name
        assert "speed" in data["algorithm"]["order"], name
        assert data["metrics"]["speed_ref"] == "speed.speed_command", name
