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

    def use(self, integration: str) -> None:
        """Continue with another planing_integration from the same state and inputs."""
        state = self.vehicle.get_state()
        self.vehicle = VehicleModel(replace(self.vehicle.params,
                                            planing_integration=integration))
        self.vehicle.initialize(self.inputs)
        self.vehicle.set_state(state)
        self.vehicle.evaluate(self.inputs)

    def kick(self, pitch_rate: float) -> None:
        """Add pitch_rate (rad/s) to the angular velocity about body z."""
        state = self.vehicle.get_state()
        state["y"][12] += pitch_rate
        self.vehicle.set_state(state)
        self.vehicle.evaluate(self.inputs)

    def run(self, duration: float, h: float, pitch: object = None) -> np.ndarray:
        """Coupled steps of h; returns (time, planing force y, pitch, depth) per step.
        pitch: a pitch controller (step(dt, theta_ref=, theta=, omega_z=) -> rudder) held
        at the initial pitch, or None for the rudder held."""
        veh, cav, ci = self.vehicle, self.cavity, self.cavity_inputs
        theta_ref = veh.attitude[1]
        out = []
        for _ in range(round(duration / h)):
            v = veh.output_vector()
            if pitch is not None:
                self.inputs.delta_h = pitch.step(h, theta_ref=theta_ref, theta=v[37],
                                                 omega_z=v[11])
            ci.cavitator_position[:] = v[12:15]
            ci.cavitator_velocity[:] = v[15:18]
            ci.attitude[:] = v[36:39]
            ci.cavitator_force[:] = v[18:21]
            cav.advance(h, ci)
            self._publish()
            veh.advance(h, self.inputs)
            w = veh.output_vector()
            out.append((veh.time, w[22], w[37], w[43]))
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
        f = Flight(theta, delta_h, VehicleParams(), CavityParams())
        if integration == "sections":
            f.use(integration)
        f.kick(0.05)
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


def main(argv: list[str] | None = None) -> int:
    """The 10 s runs of docs/vehicle.md ("Along the body"): trim, kick, then the planing
    force's ripple over the last 5 s."""
    import argparse

    from fmus.controllers.pid import PidParams, PidPitch

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--integration", default="exact", help="for the run (the trim is exact)")
    ap.add_argument("--kick", type=float, default=0.05, help="initial pitch rate, rad/s")
    ap.add_argument("--held", action="store_true", help="rudder held instead of the PID")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--duration", type=float, default=10.0)
    a = ap.parse_args(argv)
    theta, delta_h, f = trim()
    print(f"trim: pitch {theta * 1e3:.6f} mrad, rudder {delta_h * 1e3:.6f} mrad, planing "
          f"{f.vehicle.planing_force[1]:.6f} N on {f.vehicle.wetted_length * 1e3:.2f} mm")
    if a.integration != "exact":
        f.use(a.integration)
    f.kick(a.kick)
    pitch = None
    if not a.held:
        pitch = PidPitch(PidParams(delta_initial=delta_h))
        pitch._integral = delta_h  # the integral starts at the trim rudder
    rec = f.run(a.duration, a.step, pitch)
    tail = rec[rec[:, 0] > a.duration / 2]
    force = tail[:, 1]
    print(f"last {a.duration / 2:g} s: planing {force.mean():.6f} N, ripple "
          f"{np.ptp(force):.3g} N ({np.ptp(force) / abs(force.mean()):.3g} of the mean), "
          f"pitch {tail[:, 2].mean() * 1e3:.4f} mrad +- {np.ptp(tail[:, 2]) * 5e2:.3g}, "
          f"depth {rec[-1, 3]:.4f} m at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
