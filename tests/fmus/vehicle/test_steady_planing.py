"""Steady planing of the vehicle in its own cavity at 5 m, 70 m/s, 1.8 m cavity.

Trim: level flight at 70 m/s with the centre of mass at 5 m, the cavity the steady cavity
of the slice model for that pose (ventilated for 1.8 m), thrust balancing the drag and the
weight's axial component; pitch and rudder solved (scipy) so that the normal and angular
accelerations vanish. Then the coupled Cavity + Vehicle models are stepped as the
co-simulation does (cavity first, its station geometry to the vehicle), rudder and thrust
held at trim."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import root

from fmus.cavity.model import CavityInputs, CavityModel, CavityParams
from fmus.cavity.steady import steady_ventilation_for_length
from fmus.common.frames import rotation_body_to_launch
from fmus.vehicle.model import VehicleModel
from fmus.vehicle.params import VehicleInputs, VehicleParams

V, DEPTH, LENGTH = 70.0, 5.0, 1.8
GUESS = (0.0455, 0.0137)  # pitch, rudder (rad): a little above trim, the tail wetted


class Flight:
    """A Vehicle and its Cavity, set up at a pose (pitch, rudder) of level flight."""

    def __init__(self, theta: float, delta_h: float, vehicle: VehicleParams,
                 cavity: CavityParams) -> None:
        vb = rotation_body_to_launch(0.0, theta, 0.0).T @ np.array([V, 0.0, 0.0])
        p = replace(vehicle, initial_position=(0.0, -DEPTH, 0.0), initial_velocity=tuple(vb),
                    initial_attitude=(0.0, theta, 0.0), thrust_mode="input")
        self.vehicle = VehicleModel(p)
        self.block = np.zeros((6, p.n_stations))
        self.inputs = VehicleInputs.no_contact(p, delta_h=delta_h)
        self.vehicle.initialize(self.inputs)
        mdot = steady_ventilation_for_length(LENGTH, DEPTH, V, cavity)
        for _ in range(5):  # cavitator force and cavity (sigma, geometry) agree
            self.cavity_inputs = self._cavity_inputs(mdot)
            self.cavity = CavityModel(cavity)
            self.cavity.initialize(self.cavity_inputs)
            self._publish()
            self.inputs.thrust = 0.0
            self.vehicle.evaluate(self.inputs)
            self.inputs.thrust = -float(self.vehicle.total_force[0])
            self.vehicle.evaluate(self.inputs)

    def _cavity_inputs(self, mdot: float) -> CavityInputs:
        v = self.vehicle.output_vector()
        return CavityInputs(cavitator_position=np.array(v[12:15]),
                            cavitator_velocity=np.array(v[15:18]),
                            attitude=np.array(v[36:39]), cavitator_force=np.array(v[18:21]),
                            ventilation_mass_flow=mdot)

    def _publish(self) -> None:
        ci = self.cavity_inputs
        self.cavity.station_geometry_into(ci.cavitator_velocity, ci.attitude, self.block)
        self.inputs = VehicleInputs.from_stations(self.inputs.delta_h, 0.0,
                                                  self.cavity.sigma_c, self.block,
                                                  thrust=self.inputs.thrust)

    def run(self, duration: float, h: float) -> np.ndarray:
        """Coupled steps of h; returns (time, planing force y, pitch) per step."""
        veh, cav, ci = self.vehicle, self.cavity, self.cavity_inputs
        out = []
        for _ in range(round(duration / h)):
            v = veh.output_vector()
            ci.cavitator_position[:] = v[12:15]
            ci.cavitator_velocity[:] = v[15:18]
            ci.attitude[:] = v[36:39]
            ci.cavitator_force[:] = v[18:21]
            cav.advance(h, ci)
            self._publish()
            veh.advance(h, self.inputs)
            w = veh.output_vector()
            out.append((veh.time, w[22], w[37]))
        return np.array(out)


def trim(vehicle: VehicleParams | None = None, cavity: CavityParams | None = None,
         guess: tuple[float, float] = GUESS) -> tuple[float, float, Flight]:
    """(pitch, rudder, the trimmed Flight). Start the search where the tail is wetted:
    a dry tail has no pitch derivative of the loads, and the search would leave."""
    vehicle = vehicle or VehicleParams()
    cavity = cavity or CavityParams()

    def residual(x: np.ndarray) -> list[float]:
        f = Flight(float(x[0]), float(x[1]), vehicle, cavity)
        return [f.vehicle.acceleration[1], f.vehicle.angular_acceleration[2]]

    sol = root(residual, guess, method="hybr", options={"xtol": 1e-10, "factor": 0.1})
    assert sol.success, sol.message
    theta, delta_h = (float(x) for x in sol.x)
    return theta, delta_h, Flight(theta, delta_h, vehicle, cavity)


@pytest.fixture(scope="module")
def trimmed() -> tuple[float, float, Flight]:
    return trim()


def test_trim_is_a_planing_equilibrium(trimmed: tuple) -> None:
    theta, delta_h, flight = trimmed
    veh = flight.vehicle
    assert np.abs(veh.acceleration).max() < 1e-6
    assert np.abs(veh.angular_acceleration).max() < 1e-6
    assert 0.0 < veh.wetted_length < 0.025  # the tail alone, less than one section
    # the planing force carries the weight the cavitator's lift does not, at the tail
    assert 30.0 < veh.planing_force[1] < 70.0
    arm = -veh.planing_moment[2] / veh.planing_force[1]
    assert 0.8 - 0.5 - veh.wetted_length < arm < 0.3


def test_trim_does_not_depend_on_the_integration_resolution(trimmed: tuple) -> None:
    theta, _, flight = trimmed
    n = VehicleParams().planing_subsections
    theta_half, _, half = trim(VehicleParams(planing_subsections=max(n // 2, 1)))
    assert abs(theta_half - theta) < 1e-4  # 0.1 mrad
    assert half.vehicle.planing_force[1] == pytest.approx(flight.vehicle.planing_force[1],
                                                          rel=1e-2)


def test_steady_planing_is_stable_and_the_section_law_slaps(trimmed: tuple) -> None:
    """Kicked in pitch at trim (rudder and thrust held), the continuous law settles back to
    steady planing; the midpoint law, from the same state, keeps slapping its tail."""
    theta, delta_h, _ = trimmed
    flows = {}
    for integration in ("exact", "sections"):
        f = Flight(theta, delta_h, VehicleParams(planing_integration="exact"), CavityParams())
        if integration == "sections":
            state = f.vehicle.get_state()
            f.vehicle = VehicleModel(replace(f.vehicle.params, planing_integration=integration))
            f.vehicle.initialize(f.inputs)
            f.vehicle.set_state(state)
        state = f.vehicle.get_state()
        state["y"][12] += 0.05  # rad/s
        f.vehicle.set_state(state)
        f.vehicle.evaluate(f.inputs)
        rec = f.run(1.0, 1e-3)
        tail = rec[rec[:, 0] > 0.5, 1]
        flows[integration] = np.ptp(tail) / abs(tail.mean())
    assert flows["exact"] < 0.05
    assert flows["sections"] > 0.5


def test_the_drift_from_the_lift_lowers_the_trim_pitch(trimmed: tuple) -> None:
    """The pitched cavitator's lift (its drag's component across the path, about -60 N)
    throws the axis up, instead of the +27 N body side force throwing it down: the tail
    meets the wall at a smaller pitch."""
    theta, _, _ = trimmed
    theta_side, _, _ = trim(cavity=CavityParams(drift_force="side"), guess=(0.0475, 0.0137))
    assert 1e-3 < theta_side - theta < 3e-3
