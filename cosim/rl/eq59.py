"""The paper's robustness scenario (Eq. 59): speed and ambient pressure vary sinusoidally,

    V(t) = 70 + 5 sin(3 t) m/s,    p(t) = 120000 + 20000 sin(3 t) Pa,    L_ref = 1.8 m,

for 5 s, with a ventilation controller closing the loop on the cavity model at the FMU's
internal step (1e-4 s). The vehicle flies level at the depth of the mean pressure; the
pressure at the cavitator is the model's ambient-pressure override, and the controller is
told the hydrostatic depth of that pressure, (p - p_surface) / (rho g), -0.10 .. 3.98 m.
The cavity starts steady at the t = 0 conditions under the flow that holds 1.8 m.

The deviation is measured after the initial transient, over t in [transient, duration]
(default [1, 5] s: the first second covers the cavity's settling time of about 1.5 s
scaled down by the steady start, and the first swing of the sinusoid).

    python -m cosim.rl.eq59 [policy.npz]   # prints the DQN and PI deviations
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from fmus.cavity.model import (
    CavityInputs,
    CavityModel,
    CavityParams,
    steady_ventilation_for_length,
)
from fmus.common import constants

PolicyFn = Callable[[float, float, float, float, float], float]
"""(dt, depth m, speed m/s, cavity length m, length_ref m) -> air mass flow kg/s, called
once per control step with the state at the start of the step; the flow is held over it."""

DEFAULT_POLICY = Path(__file__).resolve().parents[2] / "fmus/controllers/data/dqn_policy.npz"


class VentilationController(Protocol):
    def step(self, dt: float, *, depth: float, speed: float, cavity_length: float,
             cavity_length_ref: float) -> float: ...


def as_policy_fn(controller: VentilationController | PolicyFn) -> PolicyFn:
    """A role controller (anything with the ventilation `step`) as a PolicyFn."""
    if not hasattr(controller, "step"):
        return controller  # already a function

    def policy(dt: float, depth: float, speed: float, length: float, length_ref: float) -> float:
        return controller.step(dt, depth=depth, speed=speed, cavity_length=length,
                               cavity_length_ref=length_ref)

    return policy


def eq59_speed(t: np.ndarray | float) -> np.ndarray | float:
    return 70.0 + 5.0 * np.sin(3.0 * t)


def eq59_pressure(t: np.ndarray | float) -> np.ndarray | float:
    return 120000.0 + 20000.0 * np.sin(3.0 * t)


def equivalent_depth(pressure: float, params: CavityParams) -> float:
    """Hydrostatic depth whose ambient pressure is `pressure`, m (negative above p_surface)."""
    return (pressure - params.p_surface) / (params.rho * params.gravity)


def run_eq59(policy_fn: VentilationController | PolicyFn, *, duration: float = 5.0,
             control_dt: float = 1e-3, cavity_dt: float = 1e-4,
             length_ref: float = constants.CAVITY_LENGTH_REF, transient: float = 1.0,
             params: CavityParams | None = None) -> dict[str, Any]:
    """Close the loop over Eq. 59; returns the time series (arrays at every control step,
    start of step) and the deviation statistics over t >= `transient`:
    max_deviation, mean_abs_deviation (m), plus 'window' (start, end) s."""
    policy = as_policy_fn(policy_fn)
    prm = params or CavityParams(dt=cavity_dt)
    n = round(duration / control_dt)
    model = CavityModel(prm)
    p0 = float(eq59_pressure(0.0))
    depth_level = equivalent_depth(float(eq59_pressure(0.0)), prm)
    # the flow that holds L_ref at t = 0: the hydrostatic depth of p(0) gives the same p_inf
    flow = steady_ventilation_for_length(length_ref, equivalent_depth(p0, prm),
                                         float(eq59_speed(0.0)), prm)
    inputs = CavityInputs(cavitator_position=np.array([0.0, -depth_level, 0.0]),
                          cavitator_velocity=np.array([float(eq59_speed(0.0)), 0.0, 0.0]),
                          ventilation_mass_flow=flow, ambient_pressure_override=p0,
                          use_pressure_override=True)
    model.initialize(inputs)
    out = {key: np.zeros(n) for key in ("time", "speed", "pressure", "depth", "length",
                                        "mass_flow", "sigma_c")}
    x = 0.0
    for k in range(n):
        t = k * control_dt
        speed, pressure = float(eq59_speed(t)), float(eq59_pressure(t))
        depth = equivalent_depth(pressure, prm)
        length = model.length
        flow = float(policy(control_dt, depth, speed, length, length_ref))
        if not (math.isfinite(flow) and flow >= 0.0):
            raise ValueError(f"controller returned mass flow {flow!r} kg/s at t = {t:g} s")
        for key, value in (("time", t), ("speed", speed), ("pressure", pressure),
                           ("depth", depth), ("length", length), ("mass_flow", flow),
                           ("sigma_c", model.sigma_c)):
            out[key][k] = value
        inputs.cavitator_position = np.array([x, -depth_level, 0.0])
        inputs.cavitator_velocity = np.array([speed, 0.0, 0.0])
        inputs.ambient_pressure_override = pressure
        inputs.ventilation_mass_flow = flow
        model.advance(control_dt, inputs)
        x += speed * control_dt
    window = out["time"] >= transient - 1e-12
    deviation = np.abs(out["length"][window] - length_ref)
    out.update(max_deviation=float(deviation.max()), mean_abs_deviation=float(deviation.mean()),
               window=(transient, duration), length_ref=length_ref)
    return out


def baseline_pi(flow_initial: float = 0.0, feedforward: bool = False) -> VentilationController:
    """The project's PI ventilation controller (fmus/controllers/ventilation.py)."""
    from fmus.controllers.ventilation import PiVentilation

    return PiVentilation(flow_initial=flow_initial, feedforward=feedforward)


def steady_flow_at_start(length_ref: float = constants.CAVITY_LENGTH_REF,
                         params: CavityParams | None = None) -> float:
    prm = params or CavityParams()
    return steady_ventilation_for_length(length_ref, equivalent_depth(
        float(eq59_pressure(0.0)), prm), float(eq59_speed(0.0)), prm)


def main(argv: list[str] | None = None) -> int:
    from fmus.controllers.dqn_policy import DqnPolicy

    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DEFAULT_POLICY
    runs = {"DQN": DqnPolicy.load(path),
            "PI": baseline_pi(flow_initial=steady_flow_at_start()),
            "PI + feed-forward": baseline_pi(feedforward=True)}
    for name, controller in runs.items():
        res = run_eq59(controller)
        lo, hi = res["window"]
        print(f"{name:18s} max |L - 1.8| over [{lo:g}, {hi:g}] s = {res['max_deviation']:.4f} m, "
              f"mean {res['mean_abs_deviation']:.4f} m, "
              f"L in [{res['length'][res['time'] >= lo].min():.3f}, "
              f"{res['length'][res['time'] >= lo].max():.3f}] m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
