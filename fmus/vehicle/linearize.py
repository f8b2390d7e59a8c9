"""Linear model of the vehicle about a trim point: A, B, C, D by central differences of the
models' own right-hand side.

State x (12): position of the centre of mass (launch x, y, z), body velocity (u, v, w),
Euler angles (phi, theta, psi) of R_LB = Ry(psi) Rz(theta) Rx(phi), body angular velocity
(p, q, r) = omega. Inputs u (3): delta_h, delta_v (rad), thrust (N). Outputs y: depth,
speed, alpha, beta, phi, theta, psi, omega (3), planing force y, z (N).

Two readings of the cavity, both from the models (docs/vehicle.md, "Linear model"):

- "frozen": the station geometry stays at its trim value in the body frame, as the
  Vehicle sees it within one exchange step. It gives the vehicle's response faster than
  the cavity re-forms (a cavity 1.8 m long at 70 m/s renews itself in about 26 ms).
- "quasi-steady": for every perturbed state, the cavity is the steady cavity of the slice
  model for that pose, velocity and cavitator force (the Cavity model's steady pre-roll).
  It holds for motions slower than the cavity's renewal, and gives the depth and attitude
  their effect through the cavity's position relative to the body.

The Euler-angle rates come from omega through the exact kinematic map of the y-z-x
sequence (singular at theta = +-90 deg only).

About a steady turn the trim is not a rest point of every state: x, z and psi change at
constant rates (the circle), and A holds the deviations' dynamics at the instant the trim
describes (velocity along launch x). x, z and psi stay cyclic (nothing depends on them), so
the modes without them are those of the turn itself. The quasi-steady cavity of a perturbed
turning pose is the straight steady cavity of that pose, as in the trim's default.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..common.frames import rotation_body_to_launch
from .attitude import quat_from_euler
from .model import VehicleModel
from .params import VehicleInputs
from .trim import TrimPoint, steady_cavity_for

STATES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s",
               "rad/s")
INPUTS = ("delta_h", "delta_v", "thrust")
INPUT_UNITS = ("rad", "rad", "N")
OUTPUTS = ("depth", "speed", "alpha", "beta", "phi", "theta", "psi", "omega_x", "omega_y",
           "omega_z", "planing_force_y", "planing_force_z")
OUTPUT_UNITS = ("m", "m/s", "rad", "rad", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s",
                "N", "N")
CAVITY_READINGS = ("frozen", "quasi-steady")

NEUTRAL_BAND = 0.01
"""|Re(lambda)| below this, 1/s, is reported as neutral: time constants beyond 100 s are
within the finite differences' resolution (the roll and depth integrators sit there)."""
CYCLIC_STATES = ("x", "z", "psi")
"""Coordinates nothing depends on (translation along launch x and z, yaw: symmetries of
level flight and of a level turn): each adds a zero eigenvalue, and the modes are computed
without them."""
# Scales that make eigenvector components comparable across units: 0.1 m, 1 m/s, 10 mrad,
# 0.1 rad/s.
_STATE_SCALE = np.array([0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 0.01, 0.01, 0.01, 0.1, 0.1, 0.1])
# Central-difference steps per state and input: small against the trim's scales (mm,
# cm/s, 10 urad) and large against the models' rounding.
_STATE_STEP = np.array([1e-4, 1e-4, 1e-4, 1e-3, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-4, 1e-4,
                        1e-4])
_INPUT_STEP = np.array([1e-5, 1e-5, 1e-2])


def euler_rates(phi: float, theta: float, omega: np.ndarray) -> np.ndarray:
    """(dphi, dtheta, dpsi)/dt for body angular velocity omega: omega = E (rates) with the
    columns of E the body-frame axes of the three elementary rotations."""
    rx_t = rotation_body_to_launch(phi, 0.0, 0.0).T
    rz_t = rotation_body_to_launch(0.0, theta, 0.0).T
    e = np.column_stack([[1.0, 0.0, 0.0], rx_t @ [0.0, 0.0, 1.0],
                         rx_t @ rz_t @ [0.0, 1.0, 0.0]])
    return np.linalg.solve(e, np.asarray(omega, dtype=float))


@dataclass
class LinearModel:
    """dx/dt = A dx + B du, dy = C dx + D du about `trim` (deviations from it)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    cavity: str
    trim: TrimPoint

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.a)

    def modes(self, threshold: float = 1e-9) -> list[dict[str, Any]]:
        """Eigenvalues (one per conjugate pair) of A without the cyclic states, with
        frequency, damping and the states that dominate the eigenvector (each component
        divided by a typical scale of its state: 0.1 m, 1 m/s, 10 mrad, 0.1 rad/s)."""
        keep = [i for i, name in enumerate(STATES) if name not in CYCLIC_STATES]
        values, vectors = np.linalg.eig(self.a[np.ix_(keep, keep)])
        out: list[dict[str, object]] = []
        for k in np.argsort(-values.real):
            lam = values[k]
            if lam.imag < -threshold:
                continue
            vec = np.abs(vectors[:, k]) / _STATE_SCALE[keep]
            share = vec / vec.max() if vec.max() > 0 else vec
            dominant = [STATES[keep[i]] for i in np.argsort(-share) if share[i] > 0.3][:4]
            wn = abs(lam)
            out.append({
                "real": float(lam.real), "imag": float(abs(lam.imag)),
                "natural_frequency_rad_s": float(wn),
                "damping": float(-lam.real / wn) if wn > threshold else None,
                "unstable": bool(lam.real > NEUTRAL_BAND),
                "neutral": bool(abs(lam.real) <= NEUTRAL_BAND),
                "dominant_states": dominant,
            })
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything as named arrays (what `supercav linearize` writes as .npz)."""
        return {"A": self.a, "B": self.b, "C": self.c, "D": self.d, "x0": self.x0,
                "u0": self.u0, "y0": self.y0, "states": np.array(STATES),
                "inputs": np.array(INPUTS), "outputs": np.array(OUTPUTS),
                "state_units": np.array(STATE_UNITS), "input_units": np.array(INPUT_UNITS),
                "output_units": np.array(OUTPUT_UNITS), "eigenvalues": self.eigenvalues,
                "cavity": np.array(self.cavity)}

    def table(self) -> str:
        turn = self.trim.condition.turn_rate
        where = "the trim" if turn == 0.0 else f"the steady turn at {turn:g} rad/s"
        lines = [f"linear model about {where} ({self.cavity} cavity): 12 states, "
                 f"{len(INPUTS)} inputs, {len(OUTPUTS)} outputs; modes without the cyclic "
                 f"states {', '.join(CYCLIC_STATES)}",
                 "  eigenvalue (1/s)             wn (rad/s)  damping  dominant states"]
        for m in self.modes():
            lam = f"{m['real']:+.4g}" + (f" +- {m['imag']:.4g}j" if m["imag"] else "")
            zeta = "" if m["damping"] is None else f"{m['damping']:+.3f}"
            flag = "  UNSTABLE" if m["unstable"] else "  neutral" if m["neutral"] else ""
            lines.append(f"  {lam:<28} {m['natural_frequency_rad_s']:10.4g}  {zeta:>7}  "
                         f"{', '.join(m['dominant_states'])}{flag}")
        return "\n".join(lines)


class _Plant:
    """f(x, u) and g(x, u) of the vehicle in the chosen cavity reading."""

    def __init__(self, trim: TrimPoint, cavity: str) -> None:
        if cavity not in CAVITY_READINGS:
            raise ValueError(f"cavity = {cavity!r}: expected one of {CAVITY_READINGS}")
        self.trim = trim
        self.cavity = cavity
        self.params = dataclasses.replace(trim.vehicle_params, thrust_mode="input")
        self.model = VehicleModel(self.params, kernels="numpy")
        self.model.initialize()

    def _load(self, x: np.ndarray, u: np.ndarray) -> VehicleModel:
        m = self.model
        y = np.empty(13)
        y[0:3] = x[0:3]
        y[3:6] = x[3:6]
        y[6:10] = quat_from_euler(float(x[6]), float(x[7]), float(x[8]))
        y[10:13] = x[9:12]
        state = m.get_state()
        state["y"] = y
        m.set_state(state)
        delta_h, delta_v, thrust = (float(v) for v in u)
        if self.cavity == "frozen":
            stations, sigma = self.trim.stations, self.trim.sigma_c
        else:
            stations, sigma = self._steady_cavity(m, x, delta_h, delta_v)
        m.evaluate(VehicleInputs.from_stations(delta_h, delta_v, sigma, stations.copy(),
                                               thrust=thrust))
        return m

    def _steady_cavity(self, m: VehicleModel, x: np.ndarray, delta_h: float,
                       delta_v: float) -> tuple[np.ndarray, float]:
        m.evaluate(VehicleInputs.no_contact(self.params, delta_h, delta_v,
                                            sigma=self.trim.sigma_c))
        block, cav, _ = steady_cavity_for(m, self.trim.cavity_params, x[6:9],
                                          self.trim.mass_flow)
        return block, cav.sigma_c

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        m = self._load(x, u)
        dx = np.empty(12)
        dx[0:3] = m.velocity_launch
        dx[3:6] = m.acceleration
        dx[6:9] = euler_rates(float(x[6]), float(x[7]), x[9:12])
        dx[9:12] = m.angular_acceleration
        return dx

    def output(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        m = self._load(x, u)
        f = m.planing_force
        return np.array([m.depth, m.speed, m.alpha, m.beta, *x[6:9], *x[9:12], f[1], f[2]])


def _jacobian(fun, x0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    cols = []
    for i, h in enumerate(steps):
        e = np.zeros_like(x0)
        e[i] = h
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2.0 * h))
    return np.column_stack(cols)


def linearize(trim: TrimPoint, cavity: str = "quasi-steady") -> LinearModel:
    """The linear model about `trim` with the cavity read as `cavity` (module docstring)."""
    plant = _Plant(trim, cavity)
    x0 = np.zeros(12)
    x0[0:3] = trim.position
    x0[3:6] = trim.body_velocity
    x0[6:9] = trim.attitude
    x0[9:12] = trim.omega
    u0 = np.array([trim.delta_h, trim.delta_v, trim.thrust])
    a = _jacobian(lambda x: plant.derivative(x, u0), x0, _STATE_STEP)
    b = _jacobian(lambda u: plant.derivative(x0, u), u0, _INPUT_STEP)
    c = _jacobian(lambda x: plant.output(x, u0), x0, _STATE_STEP)
    d = _jacobian(lambda u: plant.output(x0, u), u0, _INPUT_STEP)
    return LinearModel(a, b, c, d, x0, u0, plant.output(x0, u0), cavity, trim)

