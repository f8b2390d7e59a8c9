"""Trim: the steady level flight of the vehicle in its own steady cavity.

At trim the vehicle flies straight and level at speed V and depth d (launch velocity
(V, 0, 0), no rotation), pitched nose up by theta, so that its angle of attack is
alpha = theta. The cavity is the steady cavity of the slice model for that pose: the
Cavity model is initialised with its "steady" pre-roll, the cavitator held at the trim
velocity, attitude and force (the force drives the axis drift), and the injection that holds
the requested length. Three loads must balance, in the body frame about the centre of mass:

    axial:   thrust + cavitator drag + weight component + planing (no axial part)  = 0
    normal:  cavitator normal force + planing force + weight component              = 0
    pitch:   cavitator moment + planing moment                                      = 0

The unknowns are theta, the horizontal rudder angle delta_h and the thrust. The thrust
enters the axial equation alone and linearly (it acts along the axis through the centre of
mass), so it is solved in closed form inside each evaluation; theta and delta_h are found by
a Newton-type root search (scipy.optimize.root, "hybr") on the normal and pitch equations.
Every load comes from the models themselves (VehicleModel, CavityModel): no equation is
written twice. docs/vehicle.md ("Trim") has the derivation and the tolerances.

A steady turn (TrimCondition.turn_rate r != 0, rad/s about the launch vertical, positive
to port) keeps the depth and the speed: the centre of mass moves on a horizontal circle of
radius V / |r|, the whole body rotating with omega = r about the launch vertical, so that
the body velocity and rate components are constant and every body-frame acceleration
d/dt(v_body), d/dt(omega) is zero (the loads then equal m omega x v, the centripetal force,
plus the gyroscopic moment). Two more unknowns, the body's yaw relative to its velocity
(the sideslip) and the vertical rudder delta_v, balance the side force and the yaw moment.
Roll: no load on this body makes a roll moment (the roll equation is satisfied by every
roll angle), so roll is neutral and not an unknown: the trim is taken at phi = 0, and the
body's roll rate is the steady turn's share of omega along its axis, p = r sin(theta).
The cavity is the same steady cavity of the slice model for the turning pose, built for
the cavitator's own velocity and force (the side force drives the lateral axis drift as
the lift drives the vertical one). By default the curvature of the path over the cavity's
length (s^2 / 2R: 0.6 mm at the transom in a 1 g turn at 70 m/s) is left out;
cavity_path="circle" builds the cavity by flying the Cavity model round the circle instead,
which moves the 1 g trim by 0.02 mrad in pitch and 0.7 mrad in yaw (docs/vehicle.md, 7.1).

No equilibrium exists when the afterbody cannot touch the cavity (a dry body has no load
behind the centre of mass to balance the cavitator's moment), when the cavity is shorter
than the body, or when the wetted tail would need to leave the cavity: the solver then
raises NoTrimError with the reason.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cavity import steady
from ..cavity.inputs import CavityInputs
from ..cavity.model import CavityModel
from ..cavity.params import CavityParams
from ..cavity.stations import GEOMETRY_FIELDS
from ..common.errors import ModelInputError, ModelValidityError
from ..common.frames import rotation_body_to_launch
from .attitude import quat_from_euler
from .model import VehicleModel
from .params import VehicleInputs, VehicleParams

ACCELERATION_TOL = 1e-6
"""Largest |linear acceleration| (m/s^2) and |angular acceleration| (rad/s^2) accepted."""


class NoTrimError(ModelValidityError):
    """No steady level flight exists for the condition (the message says why)."""


@dataclass(frozen=True)
class TrimCondition:
    """What the trim is asked for: speed (m/s), depth of the centre of mass (m, positive
    down), the cavity, either by its steady length (m) or by its cavitation number, and the
    turn rate (rad/s, 0 for straight flight)."""

    speed: float = 70.0
    depth: float = 5.0
    cavity_length: float | None = 1.8
    sigma_c: float | None = None
    turn_rate: float = 0.0
    """rad/s about the launch vertical, positive to port (heading increasing); 0: level"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ModelInputError(f"speed = {self.speed!r} m/s must be finite and > 0")
        if not math.isfinite(self.turn_rate):
            raise ModelInputError(f"turn_rate = {self.turn_rate!r} rad/s must be finite")
        if not math.isfinite(self.depth):
            raise ModelInputError(f"depth = {self.depth!r} m must be finite")
        if (self.cavity_length is None) == (self.sigma_c is None):
            raise ModelInputError("give the cavity by exactly one of cavity_length and sigma_c")
        for name in ("cavity_length", "sigma_c"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0.0):
                raise ModelInputError(f"{name} = {v!r} must be finite and > 0")

    @classmethod
    def for_lateral_acceleration(cls, speed: float, depth: float, acceleration: float,
                                 **cavity: float | None) -> TrimCondition:
        """The turn whose centripetal acceleration V r is `acceleration` (m/s^2, positive
        to port): r = acceleration / V."""
        return cls(speed, depth, turn_rate=acceleration / speed, **cavity)

    @property
    def lateral_acceleration(self) -> float:
        """V r, m/s^2 (positive toward port)."""
        return self.speed * self.turn_rate

    @property
    def turn_radius(self) -> float:
        """V / |r|, m (inf in straight flight)."""
        return math.inf if self.turn_rate == 0.0 else self.speed / abs(self.turn_rate)


@dataclass
class TrimPoint:
    """A solved trim. Angles in rad, forces in N (body frame), moments in N m. In a turn the
    velocity is along launch x at the instant described, the body yawed from it by `yaw`."""

    condition: TrimCondition
    theta: float
    delta_h: float
    thrust: float
    sigma_c: float
    mass_flow: float
    cavity_length: float
    cavitator_force: np.ndarray
    planing_force: np.ndarray
    planing_moment: np.ndarray
    gravity_force: np.ndarray
    wetted_sections: int
    """sections whose centre is immersed"""
    loaded_sections: int
    """sections carrying planing force (with the continuous law, also partly wetted ones)"""
    section_immersion: np.ndarray
    acceleration: np.ndarray
    angular_acceleration: np.ndarray
    stations: np.ndarray
    """(6, K) station geometry of the steady cavity (rows as VehicleInputs.from_stations)."""
    evaluations: int
    vehicle_params: VehicleParams = field(repr=False)
    cavity_params: CavityParams = field(repr=False)
    yaw: float = 0.0
    """yaw of the body from its velocity, positive nose to port (0 in straight flight)"""
    delta_v: float = 0.0

    @property
    def attitude(self) -> tuple[float, float, float]:
        """(phi, theta, psi): roll is neutral on this body and taken as 0."""
        return (0.0, self.theta, self.yaw)

    @property
    def body_velocity(self) -> np.ndarray:
        return body_velocity(self.condition.speed, self.theta, self.yaw)

    @property
    def omega(self) -> np.ndarray:
        """Body angular velocity, rad/s: the turn rate about the launch vertical."""
        return body_rate(self.condition.turn_rate, self.theta, self.yaw)

    @property
    def alpha(self) -> float:
        """Angle of attack atan2(-v_y, v_x): equal to theta in level flight."""
        v = self.body_velocity
        return math.atan2(-v[1], v[0])

    @property
    def beta(self) -> float:
        """Sideslip asin(v_z / V), rad (positive: the flow from starboard, nose to port)."""
        return math.asin(float(self.body_velocity[2]) / self.condition.speed)

    @property
    def position(self) -> np.ndarray:
        """Centre of mass, launch frame (y = -depth)."""
        return np.array([0.0, -self.condition.depth, 0.0])

    def vehicle_inputs(self) -> VehicleInputs:
        return VehicleInputs.from_stations(self.delta_h, self.delta_v, self.sigma_c,
                                           self.stations.copy(), thrust=self.thrust)

    def initial_vehicle_params(self, base: VehicleParams | None = None) -> VehicleParams:
        """`base` (default: the trim's) starting at this trim, thrust from the input."""
        return dataclasses.replace(
            base if base is not None else self.vehicle_params,
            initial_position=tuple(self.position.tolist()),
            initial_velocity=tuple(self.body_velocity.tolist()),
            initial_attitude=self.attitude, initial_omega=tuple(self.omega.tolist()),
            thrust_mode="input")

    def to_dict(self) -> dict[str, Any]:
        c = self.condition
        return {
            "speed_m_s": c.speed, "depth_m": c.depth,
            "cavity_length_m": self.cavity_length, "sigma_c": self.sigma_c,
            "mass_flow_kg_s": self.mass_flow,
            "theta_rad": self.theta, "alpha_rad": self.alpha, "delta_h_rad": self.delta_h,
            "thrust_N": self.thrust,
            "turn_rate_rad_s": c.turn_rate, "lateral_acceleration_m_s2": c.lateral_acceleration,
            "yaw_rad": self.yaw, "beta_rad": self.beta, "delta_v_rad": self.delta_v,
            "omega_rad_s": self.omega.tolist(),
            "cavitator_force_N": self.cavitator_force.tolist(),
            "planing_force_N": self.planing_force.tolist(),
            "planing_moment_N_m": self.planing_moment.tolist(),
            "gravity_force_N": self.gravity_force.tolist(),
            "wetted_sections": self.wetted_sections,
            "loaded_sections": self.loaded_sections,
            "section_immersion_m": self.section_immersion.tolist(),
            "residual_acceleration_m_s2": self.acceleration.tolist(),
            "residual_angular_acceleration_rad_s2": self.angular_acceleration.tolist(),
            "evaluations": self.evaluations,
            "tolerance": ACCELERATION_TOL,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def table(self) -> str:
        """A readable summary."""
        c = self.condition
        rows = [
            ("speed", f"{c.speed:.3f}", "m/s"),
            ("depth (centre of mass)", f"{c.depth:.3f}", "m"),
            ("cavity length", f"{self.cavity_length:.4f}", "m"),
            ("cavity cavitation number sigma_c", f"{self.sigma_c:.5f}", ""),
            ("ventilation mass flow", f"{self.mass_flow * 1e3:.3f}", "g/s"),
            ("pitch theta = angle of attack", f"{self.theta * 1e3:.3f}",
             f"mrad ({math.degrees(self.theta):.3f} deg)"),
            ("rudder delta_h", f"{self.delta_h * 1e3:.3f}",
             f"mrad ({math.degrees(self.delta_h):.3f} deg)"),
            ("thrust", f"{self.thrust:.2f}", "N"),
            ("cavitator force x, y", f"{self.cavitator_force[0]:.2f}, "
             f"{self.cavitator_force[1]:.3f}", "N"),
            ("planing force y", f"{self.planing_force[1]:.3f}", "N"),
            ("planing moment z", f"{self.planing_moment[2]:.4f}", "N m"),
            ("weight x, y", f"{self.gravity_force[0]:.3f}, {self.gravity_force[1]:.3f}",
             "N"),
            ("sections carrying planing force", f"{self.loaded_sections}",
             f"(centres wetted: {self.wetted_sections})"),
            ("largest |residual acceleration|",
             f"{float(np.max(np.abs(self.acceleration))):.2e}", "m/s^2"),
            ("largest |residual angular acceleration|",
             f"{float(np.max(np.abs(self.angular_acceleration))):.2e}", "rad/s^2"),
        ]
        if c.turn_rate != 0.0 or self.delta_v != 0.0:
            rows[5] = ("pitch theta", f"{self.theta * 1e3:.3f}",
                       f"mrad ({math.degrees(self.theta):.3f} deg)")
            rows[6:6] = [
                ("turn rate (to port > 0)", f"{c.turn_rate * 1e3:.3f}",
                 f"mrad/s ({math.degrees(c.turn_rate):.3f} deg/s)"),
                ("turn radius", f"{c.turn_radius:.1f}", "m"),
                ("lateral acceleration V r", f"{c.lateral_acceleration:.3f}",
                 f"m/s^2 ({c.lateral_acceleration / self.vehicle_params.gravity:.3f} g)"),
                ("angle of attack alpha", f"{self.alpha * 1e3:.3f}", "mrad"),
                ("yaw from the velocity (sideslip beta)", f"{self.yaw * 1e3:.3f}",
                 f"mrad (beta {self.beta * 1e3:.3f} mrad)"),
                ("body rates p, q, r", ", ".join(f"{w * 1e3:.3f}" for w in self.omega),
                 "mrad/s"),
            ]
            rows.insert(rows.index(next(r for r in rows if r[0] == "thrust")),
                        ("vertical rudder delta_v", f"{self.delta_v * 1e3:.3f}",
                         f"mrad ({math.degrees(self.delta_v):.3f} deg)"))
            rows.insert(rows.index(next(r for r in rows if r[0] == "planing force y")) + 1,
                        ("planing force z, cavitator force z",
                         f"{self.planing_force[2]:.3f}, {self.cavitator_force[2]:.3f}", "N"))
        width = max(len(r[0]) for r in rows)
        kind = ("straight and level flight" if c.turn_rate == 0.0 else
                "steady level turn")
        lines = [f"trim: {kind} (tolerance {ACCELERATION_TOL:g})"]
        lines += [f"  {name:<{width}}  {value:>16}  {unit}" for name, value, unit in rows]
        return "\n".join(lines)


def body_velocity(speed: float, theta: float, yaw: float) -> np.ndarray:
    """Body components of the velocity (speed, 0, 0) along launch x for a body at pitch
    theta and yaw `yaw` (roll 0): R_LB^T [V, 0, 0]."""
    ct, st, cy, sy = math.cos(theta), math.sin(theta), math.cos(yaw), math.sin(yaw)
    return speed * np.array([ct * cy, -st * cy, sy])


def body_rate(turn_rate: float, theta: float, yaw: float) -> np.ndarray:
    """Body components of a rotation `turn_rate` about the launch vertical, for a body at
    pitch theta (roll 0; the yaw does not enter): R_LB^T [0, r, 0] = r (sin theta,
    cos theta, 0)."""
    del yaw  # a rotation about the vertical commutes with the yaw
    return turn_rate * np.array([math.sin(theta), math.cos(theta), 0.0])


def steady_cavity_for(model: VehicleModel, params: CavityParams, attitude: np.ndarray,
                      mass_flow: float) -> tuple[np.ndarray, CavityModel, np.ndarray]:
    """The steady cavity of the slice model for the cavitator as `model` has it now
    (position, velocity, force; evaluate it first) held at `attitude` and `mass_flow`:
    (station block (6, K) in the rows of VehicleInputs.from_stations, the cavity model,
    which stations lie inside the cavity)."""
    inputs = CavityInputs(cavitator_position=np.asarray(model.cavitator_position, dtype=float),
                          cavitator_velocity=np.asarray(model.cavitator_velocity, dtype=float),
                          attitude=np.asarray(attitude, dtype=float),
                          cavitator_force=np.asarray(model.cavitator_force, dtype=float),
                          ventilation_mass_flow=mass_flow)
    cav = CavityModel(dataclasses.replace(params, initial_state="steady"), kernels="auto")
    cav.initialize(inputs)
    geometry = cav.station_geometry(inputs)
    block = np.vstack([getattr(geometry, f) for f in GEOMETRY_FIELDS])
    return block, cav, np.asarray(geometry.inside)


CAVITY_PATHS = ("straight", "circle")
"""How a turn's cavity is built: "straight", the steady cavity of the turning pose laid along
the cavitator's present velocity (steady_cavity_for); "circle", that cavity then advanced by
the Cavity model itself while the cavitator flies the turn's circle, for CIRCLE_AGES cavity
ages, so that every slice was born on the circle (about ten times the cost)."""
CIRCLE_AGES = 1.5


def turning_cavity_for(model: VehicleModel, params: CavityParams, attitude: np.ndarray,
                       mass_flow: float, turn_rate: float, centre_of_mass: np.ndarray,
                       ) -> tuple[np.ndarray, CavityModel, np.ndarray]:
    """steady_cavity_for's result for a vehicle in a steady turn at `turn_rate` (rad/s about
    the launch vertical) whose centre of mass is at `centre_of_mass` moving along launch x:
    the cavity model starts from its steady cavity CIRCLE_AGES cavity ages back on the circle
    and advances, one internal step at a time, with the cavitator's position, velocity and
    yaw rotated along the circle (its body force is the same all the way round)."""
    position = np.asarray(model.cavitator_position, dtype=float)
    velocity = np.asarray(model.cavitator_velocity, dtype=float)
    force = np.asarray(model.cavitator_force, dtype=float)
    speed = float(np.linalg.norm(model.velocity_launch))
    centre = np.asarray(centre_of_mass, dtype=float) - np.array([0.0, 0.0, speed / turn_rate])
    phi, theta, psi = (float(a) for a in attitude)

    def inputs(t: float) -> CavityInputs:
        turned = rotation_body_to_launch(0.0, 0.0, turn_rate * t)
        return CavityInputs(cavitator_position=centre + turned @ (position - centre),
                            cavitator_velocity=turned @ velocity,
                            attitude=np.array([phi, theta, psi + turn_rate * t]),
                            cavitator_force=force, ventilation_mass_flow=mass_flow)

    _, straight, _ = steady_cavity_for(model, params, attitude, mass_flow)
    cp = dataclasses.replace(params, initial_state="steady")
    n = int(math.ceil(CIRCLE_AGES * straight.length / speed / cp.dt))
    cav = CavityModel(cp, kernels="auto")
    cav.initialize(inputs(-n * cp.dt))
    for k in range(n, 0, -1):
        cav.advance(cp.dt, inputs(-k * cp.dt))
    now = inputs(0.0)
    geometry = cav.station_geometry(now)
    block = np.vstack([getattr(geometry, f) for f in GEOMETRY_FIELDS])
    return block, cav, np.asarray(geometry.inside)


def _describe(condition: TrimCondition) -> str:
    cavity = (f"cavity {condition.cavity_length:g} m" if condition.cavity_length is not None
              else f"sigma_c {condition.sigma_c:g}")
    turn = (f", turning at {condition.turn_rate:g} rad/s" if condition.turn_rate != 0.0
            else "")
    return f"{condition.speed:g} m/s, depth {condition.depth:g} m, {cavity}{turn}"


class _Evaluator:
    """Accelerations of the vehicle in its steady cavity for a trial (theta, delta_h) and,
    in a turn, (yaw, delta_v)."""

    def __init__(self, condition: TrimCondition, vehicle: VehicleParams,
                 cavity: CavityParams, cavity_path: str = "straight") -> None:
        if cavity_path not in CAVITY_PATHS:
            raise ModelInputError(f"cavity_path = {cavity_path!r}: expected one of "
                                  f"{CAVITY_PATHS}")
        self.cavity_path = cavity_path
        self.condition = condition
        self.cavity_params = dataclasses.replace(cavity, initial_state="steady")
        self.vehicle_params = dataclasses.replace(vehicle, thrust_mode="input")
        self.model = VehicleModel(self.vehicle_params, kernels="numpy")
        self.model.initialize()
        self.evaluations = 0
        v = condition.speed
        y_cg = -condition.depth
        x_c = vehicle.cg_s - vehicle.cavitator_s
        p_inf = self.cavity_params.ambient_pressure(y_cg)  # at the centre of mass
        if condition.sigma_c is not None:
            self.sigma_c = float(condition.sigma_c)
        else:
            assert condition.cavity_length is not None  # TrimCondition asks for one of the two
            self.sigma_c = steady.sigma_for_length(float(condition.cavity_length),
                                                   self.cavity_params)
        self._x_c = x_c
        self._p_inf_cg = p_inf
        if p_inf - self.sigma_c * 0.5 * cavity.rho * v * v <= cavity.p_vapour:
            raise NoTrimError(
                f"sigma_c = {self.sigma_c:.4g} at {v} m/s and {condition.depth} m needs a "
                f"cavity pressure below the vapour pressure: the natural cavity is already "
                f"longer than asked (no ventilated cavity this short)")

    def _state(self, theta: float, yaw: float) -> np.ndarray:
        y = np.zeros(13)
        y[1] = -self.condition.depth
        y[3:6] = body_velocity(self.condition.speed, theta, yaw)
        y[6:10] = quat_from_euler(0.0, theta, yaw)
        y[10:13] = body_rate(self.condition.turn_rate, theta, yaw)
        return y

    def _set(self, theta: float, yaw: float, inputs: VehicleInputs) -> VehicleModel:
        m = self.model
        state = m.get_state()
        state["y"] = self._state(theta, yaw)
        m.set_state(state)
        m.evaluate(inputs)
        return m

    def cavity(self, theta: float, yaw: float, delta_h: float, delta_v: float,
               ) -> tuple[np.ndarray, CavityModel, float]:
        """(station block (6, K), the cavity model, its mass flow) for the trial pose."""
        m = self._set(theta, yaw, VehicleInputs.no_contact(
            self.vehicle_params, delta_h=delta_h, delta_v=delta_v, sigma=self.sigma_c))
        p_inf = self.cavity_params.ambient_pressure(float(m.cavitator_position[1]))
        mdot = steady.mass_flow(self.sigma_c, p_inf, self.condition.speed, self.cavity_params)
        if self.cavity_path == "circle" and self.condition.turn_rate != 0.0:
            block, cav, inside = turning_cavity_for(
                m, self.cavity_params, np.array([0.0, theta, yaw]), mdot,
                self.condition.turn_rate, np.array([0.0, -self.condition.depth, 0.0]))
        else:
            block, cav, inside = steady_cavity_for(m, self.cavity_params,
                                                   np.array([0.0, theta, yaw]), mdot)
        if not np.all(inside):
            raise NoTrimError(
                f"the steady cavity ({cav.length:.3f} m) does not reach every body station: "
                f"the body ({self.vehicle_params.body_length:g} m) sticks out of it")
        return block, cav, mdot

    def accelerations(self, theta: float, delta_h: float, yaw: float = 0.0,
                      delta_v: float = 0.0,
                      ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, CavityModel, float]:
        """(body acceleration, angular acceleration, thrust, stations, cavity, mass flow)
        with the thrust that zeroes the axial acceleration."""
        self.evaluations += 1
        block, cav, mdot = self.cavity(theta, yaw, delta_h, delta_v)
        sigma = cav.sigma_c
        m = self._set(theta, yaw, VehicleInputs.from_stations(delta_h, delta_v, sigma,
                                                              block.copy(), thrust=0.0))
        # the thrust acts along the body axis through the centre of mass, with no added
        # mass on that axis: a_x is a_x(0) + T / m exactly
        thrust = -self.vehicle_params.mass * float(m.acceleration[0])
        m = self._set(theta, yaw, VehicleInputs.from_stations(delta_h, delta_v, sigma,
                                                              block.copy(), thrust=thrust))
        return (np.asarray(m.acceleration, dtype=float).copy(),
                np.asarray(m.angular_acceleration, dtype=float).copy(), thrust, block, cav,
                mdot)


def initial_guess(condition: TrimCondition, vehicle: VehicleParams, sigma_c: float,
                  ) -> tuple[float, float]:
    """(theta, delta_h) from a two-force balance: the weight shared between the cavitator
    and a planing force at the transom, the cavitator's normal force Cx q S_n sin(delta_h)
    for small angles, and a pitch of a tail just touching a cavity whose half-width
    clearance is (Dc - D)/2 over the distance from the cavitator to the transom. A
    starting point for the root search only."""
    w = vehicle.mass * vehicle.gravity
    x_c = vehicle.cg_s - vehicle.cavitator_s
    x_p = float(vehicle.station_s[-1]) - vehicle.cg_s
    f_c = w * x_p / (x_c + x_p)
    q = 0.5 * vehicle.rho * condition.speed ** 2
    s_n = math.pi * vehicle.cavitator_diameter ** 2 / 4.0
    cx = vehicle.cx0 * (1.0 + sigma_c)
    delta_h = math.asin(min(1.0, f_c / (cx * q * s_n)))
    d_c = vehicle.cavitator_diameter * math.sqrt(1.0 + cx / sigma_c)
    clearance = max(0.5 * (d_c - vehicle.body_diameter), 1e-4)
    theta = math.atan(clearance / (float(vehicle.station_s[-1]) - vehicle.cavitator_s))
    return theta, delta_h


_JACOBIAN_STEP = 1e-6
"""Difference step of the Newton search, rad. The cavity's stations come from discrete
slices, so the residual is smooth only on scales above about 1e-7 rad."""
_MAX_STEP = 5e-3
"""Largest change of theta or delta_h per Newton step, rad: a pitch far from the trim
pushes the body out of its cavity, where the loads are not defined."""


def _newton(residual: Any, x0: np.ndarray, max_iter: int = 60,
            ) -> tuple[np.ndarray, str]:
    """Damped Newton with a central-difference Jacobian, each step limited to _MAX_STEP
    and halved until the residual norm falls."""
    x = x0.copy()
    n = x.size
    r = residual(x)
    for it in range(max_iter):
        norm = float(np.max(np.abs(r)))
        if norm <= 0.1 * ACCELERATION_TOL:
            return x, f"converged in {it} Newton steps"
        jac = np.empty((n, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = _JACOBIAN_STEP
            jac[:, k] = (residual(x + e) - residual(x - e)) / (2.0 * _JACOBIAN_STEP)
        try:
            step = -np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            return x, "singular Jacobian (the loads do not depend on the unknowns here)"
        biggest = float(np.max(np.abs(step)))
        if biggest > _MAX_STEP:
            step *= _MAX_STEP / biggest
        for _ in range(30):
            trial = x + step
            r_trial = residual(trial)
            if float(np.max(np.abs(r_trial))) < norm:
                x, r = trial, r_trial
                break
            step *= 0.5
        else:
            return x, "no step reduces the residual (a local minimum of the imbalance)"
    return x, f"no convergence in {max_iter} Newton steps"


def turn_guess(level: TrimPoint, turn_rate: float) -> tuple[float, float, float, float]:
    """(theta, delta_h, yaw, delta_v) for a turn from the level trim at the same speed and
    cavity: the load the body carries, weight plus centripetal force m V r, leans toward
    the turn's centre by chi = atan(V r / g), and so, roughly, does the tail's contact with
    the cavity wall: the incidence and the rudder of level flight turned by chi, the rudder
    scaled with the load. A starting point for the root search only."""
    g = level.vehicle_params.gravity
    a_lat = level.condition.speed * turn_rate
    chi = math.atan2(a_lat, g)
    load = math.hypot(a_lat, g) / g
    return (level.theta * math.cos(chi), level.delta_h * load * math.cos(chi),
            level.theta * math.sin(chi), level.delta_h * load * math.sin(chi))


def solve_trim(condition: TrimCondition, vehicle: VehicleParams | None = None,
               cavity: CavityParams | None = None, guess: tuple[float, ...] | None = None,
               max_iter: int = 60, lateral: bool | None = None,
               cavity_path: str = "straight") -> TrimPoint:
    """Steady level flight or a steady level turn for `condition` (see the module
    docstring); NoTrimError when none exists or the search does not converge to
    ACCELERATION_TOL.

    The unknowns are (theta, delta_h) in straight flight and (theta, delta_h, yaw, delta_v)
    in a turn; `lateral=True` solves for all four in straight flight too (the symmetric
    answer, yaw = delta_v = 0, is then found rather than assumed). `guess` has as many
    values as there are unknowns; by default a two-force balance for level flight and the
    level trim turned toward the turn's centre for a turn (turn_guess). `cavity_path` says
    how a turn's cavity is built (CAVITY_PATHS)."""
    vp = vehicle if vehicle is not None else VehicleParams()
    cp = cavity if cavity is not None else CavityParams(station_s=tuple(vp.station_s),
                                                        body_length=vp.body_length)
    lateral = condition.turn_rate != 0.0 if lateral is None else bool(lateral)
    ev = _Evaluator(condition, vp, cp, cavity_path)
    if guess is not None:
        start = tuple(float(v) for v in guess)
    elif lateral:
        level = solve_trim(dataclasses.replace(condition, turn_rate=0.0), vp, cp,
                           max_iter=max_iter)
        start = turn_guess(level, condition.turn_rate)
    else:
        start = initial_guess(condition, vp, ev.sigma_c)
    unknowns = 4 if lateral else 2
    if len(start) != unknowns:
        names = "theta, delta_h, yaw, delta_v" if lateral else "theta, delta_h"
        raise ModelInputError(f"guess has {len(start)} values: expected {unknowns} ({names})")
    failures: list[str] = []

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            acc, ang, *_ = ev.accelerations(*(float(v) for v in x))
        except ModelValidityError as exc:
            failures.append(str(exc))
            return np.full(unknowns, 1e3)
        if lateral:
            return np.array([acc[1], ang[2], acc[2], ang[1]])
        return np.array([acc[1], ang[2]])

    x, message = _newton(residual, np.asarray(start, dtype=float), max_iter)
    theta, delta_h = float(x[0]), float(x[1])
    yaw, delta_v = (float(x[2]), float(x[3])) if lateral else (0.0, 0.0)
    kind = "steady level turn" if condition.turn_rate != 0.0 else "steady level flight"
    try:
        acc, ang, thrust, block, cav, mdot = ev.accelerations(theta, delta_h, yaw, delta_v)
    except ModelValidityError as exc:
        raise NoTrimError(f"no {kind} at {_describe(condition)}: {exc}") from exc
    worst = max(float(np.max(np.abs(acc))), float(np.max(np.abs(ang))))
    if not worst <= ACCELERATION_TOL:
        why = f"; last model error: {failures[-1]}" if failures else ""
        lateral_text = (f", yaw = {yaw * 1e3:.3f} mrad, delta_v = {delta_v * 1e3:.3f} mrad"
                        if lateral else "")
        raise NoTrimError(
            f"no {kind} found at {_describe(condition)}: the search stopped at "
            f"theta = {theta * 1e3:.3f} mrad, "
            f"delta_h = {delta_h * 1e3:.3f} mrad{lateral_text} with residual accelerations "
            f"{np.array2string(acc, precision=3)} m/s^2 and "
            f"{np.array2string(ang, precision=3)} rad/s^2 ({message}){why}")
    m = ev.model
    return TrimPoint(
        condition=condition, theta=theta, delta_h=delta_h, thrust=thrust,
        sigma_c=cav.sigma_c, mass_flow=mdot, cavity_length=cav.length,
        cavitator_force=np.asarray(m.cavitator_force, dtype=float).copy(),
        planing_force=np.asarray(m.planing_force, dtype=float).copy(),
        planing_moment=np.asarray(m.planing_moment, dtype=float).copy(),
        gravity_force=np.asarray(m.gravity_force, dtype=float).copy(),
        wetted_sections=int(m.wetted_sections),
        loaded_sections=int(np.count_nonzero(np.hypot(np.asarray(m.section_force_y),
                                                      np.asarray(m.section_force_z)))),
        section_immersion=np.asarray(m.section_immersion, dtype=float).copy(),
        acceleration=acc, angular_acceleration=ang, stations=block,
        evaluations=ev.evaluations, vehicle_params=ev.vehicle_params,
        cavity_params=ev.cavity_params, yaw=yaw, delta_v=delta_v)


SCHEDULE_DEPTH = 10.0
"""Depth, m, at which the trim schedule is solved. With the cavity given by its length the
trim does not depend on depth (the cavity's shape is set by sigma_c, the axis drift by g and
V), which the tests check; 10 m keeps the natural cavity shorter than every length of the
table over its speeds."""


SCHEDULE_SPEEDS = (55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0)
SCHEDULE_LENGTHS = (1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4)
"""The default grid: the paper's speed envelope, and cavity lengths around the paper's
1.8 m. Bilinear interpolation on it is within 0.05 mrad of the trim (the pitch is curved
in the length: 0.1 m steps)."""


TURN_SPEEDS = (55.0, 70.0, 85.0)
TURN_LENGTHS = (1.6, 1.8, 2.0, 2.2, 2.4)
TURN_ACCELERATIONS = (2.5, 5.0, 7.5, 10.0, 12.5)
"""The turn grid, coarser in speed and length than the level one: it holds the change of the
trim from level flight, which varies slowly with both (within 0.4 mrad of the solver between
its points at 1 g), over lateral accelerations to 1.27 g."""


def trim_schedule(speeds: tuple[float, ...] = SCHEDULE_SPEEDS,
                  lengths: tuple[float, ...] = SCHEDULE_LENGTHS,
                  vehicle: VehicleParams | None = None, cavity: CavityParams | None = None,
                  turn: bool = True) -> dict[str, Any]:
    """Trim pitch, rudder and thrust over a grid of speeds (m/s) and cavity lengths (m):
    the table a depth controller interpolates for its trim feed-forward; with `turn`, also
    the steady turn's change of it (turn_trim_schedule) under the key "turn"."""
    theta = np.empty((len(speeds), len(lengths)))
    delta_h = np.empty_like(theta)
    thrust = np.empty_like(theta)
    guess: tuple[float, float] | None = None
    for i, v in enumerate(speeds):
        for j, length in enumerate(lengths):
            point = solve_trim(TrimCondition(float(v), SCHEDULE_DEPTH, float(length)),
                               vehicle, cavity, guess=guess)
            theta[i, j], delta_h[i, j], thrust[i, j] = point.theta, point.delta_h, point.thrust
            guess = (point.theta, point.delta_h)
        guess = (float(theta[i, 0]), float(delta_h[i, 0]))
    table: dict[str, Any] = {
        "speed_m_s": [float(v) for v in speeds],
        "cavity_length_m": [float(v) for v in lengths], "depth_m": SCHEDULE_DEPTH,
        "theta_rad": theta.tolist(), "delta_h_rad": delta_h.tolist(),
        "thrust_N": thrust.tolist()}
    if turn:
        table["turn"] = turn_trim_schedule(vehicle=vehicle, cavity=cavity)
    return table


def turn_trim_schedule(speeds: tuple[float, ...] = TURN_SPEEDS,
                       lengths: tuple[float, ...] = TURN_LENGTHS,
                       accelerations: tuple[float, ...] = TURN_ACCELERATIONS,
                       vehicle: VehicleParams | None = None,
                       cavity: CavityParams | None = None) -> dict[str, Any]:
    """The steady level turn against level flight over speeds (m/s), cavity lengths (m) and
    lateral accelerations V r (m/s^2, to port; a starboard turn is the mirror image, the
    same pitch and the opposite yaw and vertical rudder): the change of the trim pitch, and
    the turn's yaw and vertical rudder, arrays (speeds, lengths, accelerations)."""
    shape = (len(speeds), len(lengths), len(accelerations))
    pitch_change, yaw, delta_v = np.empty(shape), np.empty(shape), np.empty(shape)
    for i, v in enumerate(speeds):
        for j, length in enumerate(lengths):
            level = solve_trim(TrimCondition(float(v), SCHEDULE_DEPTH, float(length)),
                               vehicle, cavity)
            guess: tuple[float, ...] | None = None
            for k, a in enumerate(accelerations):
                condition = TrimCondition.for_lateral_acceleration(
                    float(v), SCHEDULE_DEPTH, float(a), cavity_length=float(length))
                point = solve_trim(condition, vehicle, cavity,
                                   guess=guess or turn_guess(level, condition.turn_rate))
                guess = (point.theta, point.delta_h, point.yaw, point.delta_v)
                pitch_change[i, j, k] = point.theta - level.theta
                yaw[i, j, k], delta_v[i, j, k] = point.yaw, point.delta_v
    return {"speed_m_s": [float(v) for v in speeds],
            "cavity_length_m": [float(v) for v in lengths],
            "lateral_acceleration_m_s2": [float(a) for a in accelerations],
            "pitch_change_rad": pitch_change.tolist(), "yaw_rad": yaw.tolist(),
            "delta_v_rad": delta_v.tolist()}
