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

The cavity is the Cavity FMU's own slave class run in this process (cosim.inprocess),
driven through its FMI calls: its guards (the inputs' ranges, the cavitator position
that may not fall behind the flown path) are the FMU's, and the numbers are those of the
Cavity FMU stepped at the control step. A collapse does not stop the run
(stop_on_collapse false): the series show it, as the cavity's `collapsed` output.

    python -m cosim.rl.eq59 [policy.npz]   # prints the DQN and PI deviations
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from fmpy.fmi1 import FMICallException

from cosim.inprocess import PythonFMU
from fmus.cavity.model import CavityParams, steady_ventilation_for_length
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


def cavity_parameters(params: CavityParams) -> dict[str, Any]:
    """The Cavity FMU's parameter values for `params` (every field under its own name,
    the station positions as station[k].s)."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if f.name == "station_s":
            values.update({f"station[{k}].s": float(s) for k, s in enumerate(value, 1)})
        else:
            values[f.name] = value
    return values


class _Cavity:
    """The Cavity FMU's slave class in this process, set up for a run of Eq. 59."""

    INPUTS = ("cavitator.position.x", "cavitator.velocity.x", "ambient_pressure.override",
              "ventilation.mass_flow")
    OUTPUTS = ("cavity.length", "sigma.cavity")

    def __init__(self, params: CavityParams, start: dict[str, Any]) -> None:
        from fmus.cavity.cavity_fmu import Cavity

        self.fmu = PythonFMU(Cavity, "cavity", None)
        refs = self.fmu.references()
        self._inputs = [refs[name][0] for name in self.INPUTS]
        self._outputs = [refs[name][0] for name in self.OUTPUTS]
        self._collapsed = [refs["cavity.collapsed"][0]]
        fmu = self.fmu
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.set_values({**cavity_parameters(params), "stop_on_collapse": False, **start})
        fmu.exitInitializationMode()
        self._check("initialisation")

    def _check(self, when: str) -> None:
        bad = [text for status, text in self.fmu.messages if status in ("error", "fatal")]
        if bad:
            raise RuntimeError(f"the Cavity FMU refused the Eq. 59 run at {when}: {bad[-1]}")

    def outputs(self) -> tuple[float, float]:
        length, sigma = self.fmu.getReal(self._outputs)
        return length, sigma

    def collapsed(self) -> bool:
        return bool(self.fmu.getBoolean(self._collapsed)[0])

    def step(self, t: float, dt: float, x: float, speed: float, pressure: float,
             flow: float) -> None:
        self.fmu.setReal(self._inputs, [x, speed, pressure, flow])
        try:
            self.fmu.doStep(t, dt)
        except FMICallException:
            self._check(f"t = {t:g} s")
            raise RuntimeError(f"the Cavity FMU's step at t = {t:g} s failed: "
                               f"{self.fmu.messages[-1][1] if self.fmu.messages else ''}"
                               ) from None


def run_eq59(policy_fn: VentilationController | PolicyFn, *, duration: float = 5.0,
             control_dt: float = 1e-3, cavity_dt: float = 1e-4,
             length_ref: float = constants.CAVITY_LENGTH_REF, transient: float = 1.0,
             params: CavityParams | None = None) -> dict[str, Any]:
    """Close the loop over Eq. 59; returns the time series (arrays at every control step,
    start of step) and the deviation statistics over t >= `transient`:
    max_deviation, mean_abs_deviation (m), plus 'window' (start, end) s. The cavity's
    internal step is `params.dt` (default `cavity_dt`)."""
    policy = as_policy_fn(policy_fn)
    prm = params or CavityParams(dt=cavity_dt)
    n = round(duration / control_dt)
    p0, v0 = float(eq59_pressure(0.0)), float(eq59_speed(0.0))
    depth_level = equivalent_depth(p0, prm)
    # the flow that holds L_ref at t = 0: the hydrostatic depth of p(0) gives the same p_inf
    flow = steady_ventilation_for_length(length_ref, depth_level, v0, prm)
    cavity = _Cavity(prm, {"cavitator.position.y": -depth_level, "cavitator.velocity.x": v0,
                           "ventilation.mass_flow": flow, "ambient_pressure.override": p0,
                           "ambient_pressure.use_override": True})
    out = {key: np.zeros(n) for key in ("time", "speed", "pressure", "depth", "length",
                                        "mass_flow", "sigma_c")}
    collapsed = np.zeros(n, dtype=bool)
    x = 0.0
    for k in range(n):
        t = k * control_dt
        speed, pressure = float(eq59_speed(t)), float(eq59_pressure(t))
        depth = equivalent_depth(pressure, prm)
        length, sigma_c = cavity.outputs()
        flow = float(policy(control_dt, depth, speed, length, length_ref))
        if not (math.isfinite(flow) and flow >= 0.0):
            raise ValueError(f"controller returned mass flow {flow!r} kg/s at t = {t:g} s")
        for key, value in (("time", t), ("speed", speed), ("pressure", pressure),
                           ("depth", depth), ("length", length), ("mass_flow", flow),
                           ("sigma_c", sigma_c)):
            out[key][k] = value
        collapsed[k] = cavity.collapsed()
        cavity.step(t, control_dt, x, speed, pressure, flow)
        x += speed * control_dt
    window = out["time"] >= transient - 1e-12
    deviation = np.abs(out["length"][window] - length_ref)
    out.update(max_deviation=float(deviation.max()), mean_abs_deviation=float(deviation.mean()),
               window=(transient, duration), length_ref=length_ref, collapsed=collapsed)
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
