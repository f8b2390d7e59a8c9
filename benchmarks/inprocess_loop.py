"""The depth scenarios stepped in-process: the FMUs' models called directly, no FMI.

    python benchmarks/inprocess_loop.py [--scenario depth-dqn-adrc] [--step 1e-4]
                                        [--stop-time 10] [--timed]

Baseline (b) of `supercav bench`: the same system as the co-simulation of a depth scenario
(`depth-dqn-adrc`, `depth-dqn-pid`, `depth-adrc-constant-cavity`), with the models of the
FMUs (CavityModel, VehicleModel, the controller classes of fmus/controllers, the DQN's numpy
policy) called directly from one Python loop: no FMI, no FMPy, no pythonfmu. Everything
else is what the master and the FMU wrappers do, so that the two runs give the same numbers
(tests/cosim/test_bench.py checks it bit for bit):

- the components step in the scenario's order (Gauss-Seidel: each reads the newest outputs
  of the others) at t_k = start + k h, a component with step multiple m every m-th step
  over m h;
- initialisation repeats the master's: every model is built from its FMU's input start
  values, then Gauss-Seidel sweeps rebuild each from the others' initial outputs until
  nothing changes (at most cosim.master.INIT_SWEEPS);
- each component's step does what its FMU's do_step does around the model (the Cavity's
  guard against a position behind the flown path, its collapse check and the station
  geometry for the pose at the end of the step; the controllers' held step size; the DQN's
  decision interval), and the outputs are the values the FMU publishes.

The wiring is the one of the depth scenarios (the [connections] of
cosim/scenarios/depth-*.toml); the order, step multiples, signals and the controllers'
parameters are read from the scenario file (and the Vehicle's thrust_mode, with the
SpeedHold propulsion driving its thrust), and a scenario that sets other parameters of the
Cavity, the Vehicle or the DQN is refused rather than run differently.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from cosim.master import INIT_SWEEPS  # noqa: E402
from cosim.signals import parse_signal  # noqa: E402
from cosim.system import read_toml, resolve_source  # noqa: E402
from fmus.cavity.cavity_fmu import Cavity as CavityFmu  # noqa: E402  (start values only)
from fmus.cavity.model import CavityInputs, CavityModel, CavityParams  # noqa: E402
from fmus.common.errors import ModelValidityError  # noqa: E402
from fmus.controllers.dqn_policy import DqnPolicy  # noqa: E402
from fmus.controllers.trim_schedule import SCHEDULE_FILE, scheduled_trim_pitch  # noqa: E402
from fmus.vehicle.model import VehicleModel  # noqa: E402
from fmus.vehicle.params import VehicleInputs, VehicleParams  # noqa: E402
from fmus.vehicle.vehicle_fmu import Vehicle as VehicleFmu  # noqa: E402  (start values only)

POLICY = ROOT / "fmus" / "controllers" / "data" / "dqn_policy.npz"
SCHEDULE = ROOT / "fmus" / "controllers" / "data" / SCHEDULE_FILE
CHUNK = 2048  # macro steps per block of precomputed signal values (cosim.master._CHUNK)
K = len(CavityParams().station_s)

# what the in-process run records, by the master's names (all of them are outputs)
RECORDED = ("vehicle.depth", "vehicle.depth_rate", "vehicle.position.x", "vehicle.position.y",
            "vehicle.attitude.theta", "vehicle.omega.z", "vehicle.speed", "vehicle.alpha",
            "vehicle.planing.force.y", "vehicle.planing.force.z", "vehicle.planing.moment.z",
            "cavity.cavity.length", "cavity.cavity.max_diameter", "cavity.cavity.pressure",
            "cavity.sigma.cavity", "ventilation.ventilation.mass_flow", "pitch.delta_h",
            "depth.theta_ref", "cavity.station[20].radius", "cavity.station[20].offset.y")

_CONTROLLERS = {  # FMU file -> (role, module of its slave class under fmus.controllers)
    "PitchADRC.fmu": ("pitch", "pitch_adrc_fmu"),
    "PitchPID.fmu": ("pitch", "pitch_pid_fmu"),
    "DepthLoop.fmu": ("depth", "depth_loop_fmu"),
    "VentilationPI.fmu": ("ventilation", "ventilation_pi_fmu"),
    "VentilationConstant.fmu": ("ventilation", "ventilation_constant_fmu"),
    "SpeedHold.fmu": ("speed", "speed_hold_fmu"),
}
_ROLE_OUTPUT = {"depth": ("theta_ref", "theta_ref"), "pitch": ("delta_h", "delta_h"),
                "ventilation": ("ventilation.mass_flow", "mass_flow"),
                "speed": ("thrust", "thrust")}
"""role -> (the FMU output the loop passes on, the Bus attribute that holds it)"""
_BUS_INPUT = {"depth_ref": "depth_ref", "depth": "depth", "depth_rate": "depth_rate",
              "theta_ref": "theta_ref", "theta": "theta", "omega_z": "omega_z",
              "speed": "speed", "cavity.length": "length", "cavity.length_ref": "length_ref",
              "speed_command": "speed_command", "sigma": "sigma"}
"""FMU input name of a controller -> the Bus attribute that drives it"""


def _starts(variables: tuple) -> dict[str, Any]:
    return {n: s for v in variables for n, s in zip(v.names(), v.starts, strict=True)}


class Bus:
    """The newest value of every connected signal (the master's buffer, by attribute)."""

    def __init__(self) -> None:
        vs, cs = _starts(VehicleFmu.VARIABLES), _starts(CavityFmu.VARIABLES)
        # vehicle -> cavity, depth, pitch, ventilation
        self.cav_pos = np.zeros(3)
        self.cav_vel = np.zeros(3)
        self.cav_force = np.zeros(3)
        self.attitude = np.zeros(3)
        self.depth = self.depth_rate = self.speed = self.theta = self.omega_z = 0.0
        # cavity -> vehicle, ventilation: the station block in the Vehicle's input order
        self.stations = np.zeros((6, K))
        self.sigma = 0.0
        self.length = 0.0
        # controllers
        self.theta_ref = self.delta_h = self.mass_flow = 0.0
        self.thrust = float(vs["thrust_input"])
        # signals
        self.depth_ref = self.length_ref = 0.0
        self.speed_command = 0.0
        self.vehicle_starts, self.cavity_starts = vs, cs

    def snapshot(self) -> tuple:
        return (tuple(self.cav_pos.tolist()), tuple(self.cav_vel.tolist()),
                tuple(self.cav_force.tolist()), tuple(self.attitude.tolist()), self.depth,
                self.depth_rate, self.speed, self.theta, self.omega_z,
                self.stations.tobytes(), self.sigma, self.length, self.theta_ref,
                self.delta_h, self.mass_flow, self.thrust)


# ----------------------------------------------------------------------------- components
class CavityStep:
    """What the Cavity FMU does around CavityModel (fmus/cavity/cavity_fmu.py)."""

    name = "cavity"

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        st = bus.cavity_starts
        self.params = CavityParams()
        self.inputs = CavityInputs(
            cavitator_position=np.array([st[f"cavitator.position.{c}"] for c in "xyz"]),
            cavitator_velocity=np.array([st[f"cavitator.velocity.{c}"] for c in "xyz"]),
            attitude=np.array([st[f"attitude.{a}"] for a in ("phi", "theta", "psi")]),
            cavitator_force=np.array([st[f"cavitator.force.{c}"] for c in "xyz"]),
            ventilation_mass_flow=float(st["ventilation.mass_flow"]),
            ambient_pressure_override=float(st["ambient_pressure.override"]),
            use_pressure_override=bool(st["ambient_pressure.use_override"]))
        self.model: CavityModel | None = None

    def take_inputs(self) -> None:
        bus, inputs = self.bus, self.inputs
        inputs.cavitator_position[:] = bus.cav_pos
        inputs.cavitator_velocity[:] = bus.cav_vel
        inputs.attitude[:] = bus.attitude
        inputs.cavitator_force[:] = bus.cav_force
        inputs.ventilation_mass_flow = bus.mass_flow

    def build(self) -> None:
        self.model = CavityModel(self.params)
        self.model.initialize(self.inputs)
        self.publish()

    def step(self, t: float, dt: float) -> None:
        self.take_inputs()
        model, inputs = self.model, self.inputs
        measured = inputs.cavitator_position
        flown = model.cavitator_position
        if measured[0] < flown[0] - 1e-9 * max(1.0, abs(flown[0])):
            inputs.cavitator_position = flown
        try:
            model.advance(dt, inputs)
        finally:
            inputs.cavitator_position = measured
        if model.collapsed:
            raise ModelValidityError(f"the cavity collapsed at t = {t:.6g} s")
        self.publish()

    def publish(self) -> None:
        model, bus = self.model, self.bus
        bus.sigma = model.sigma_c
        bus.length = model.length
        model.station_geometry_into(self.inputs.cavitator_velocity, self.inputs.attitude,
                                    bus.stations)

    def recorded(self) -> dict[str, float]:
        model = self.model
        return {"cavity.cavity.length": model.length,
                "cavity.cavity.max_diameter": model.max_diameter,
                "cavity.cavity.pressure": model.pressure, "cavity.sigma.cavity": model.sigma_c,
                "cavity.station[20].radius": float(self.bus.stations[0, -1]),
                "cavity.station[20].offset.y": float(self.bus.stations[2, -1])}


class VehicleStep:
    """What the Vehicle FMU does around VehicleModel (fmus/vehicle/vehicle_fmu.py)."""

    name = "vehicle"

    def __init__(self, bus: Bus, thrust_mode: str | None = None) -> None:
        self.bus = bus
        st = bus.vehicle_starts
        self.params = VehicleParams() if thrust_mode is None else VehicleParams(
            thrust_mode=thrust_mode)
        self.block = np.array([[st[f"station[{k}].{f}"] for k in range(1, K + 1)] for f in (
            "radius", "radius_rate", "offset.y", "offset.z", "axis_velocity.y",
            "axis_velocity.z")])
        self.inputs = VehicleInputs.from_stations(st["delta_h"], st["delta_v"], st["sigma"],
                                                  self.block, thrust=st["thrust_input"])
        self.model: VehicleModel | None = None
        self.last: list[float] = []

    def take_inputs(self) -> None:
        bus, inputs = self.bus, self.inputs
        self.block[:] = bus.stations
        inputs.delta_h = bus.delta_h
        inputs.sigma = bus.sigma
        inputs.thrust = bus.thrust

    def build(self) -> None:
        self.model = VehicleModel(self.params)
        self.model.initialize(self.inputs)
        self.publish()

    def step(self, t: float, dt: float) -> None:
        self.take_inputs()
        self.model.advance(dt, self.inputs)
        self.publish()

    def publish(self) -> None:
        model, bus = self.model, self.bus
        v = model.output_vector()  # in the order of fmus.vehicle.model.OUTPUT_VECTOR
        model.section_state()
        bus.cav_pos[:] = v[12:15]
        bus.cav_vel[:] = v[15:18]
        bus.cav_force[:] = v[18:21]
        bus.attitude[:] = v[36:39]
        bus.depth, bus.depth_rate, bus.speed = v[43], v[44], v[41]
        bus.theta, bus.omega_z = v[37], v[11]
        self.last = v

    def recorded(self) -> dict[str, float]:
        v = self.last
        return {"vehicle.depth": v[43], "vehicle.depth_rate": v[44],
                "vehicle.position.x": v[0], "vehicle.position.y": v[1],
                "vehicle.attitude.theta": v[37], "vehicle.omega.z": v[11],
                "vehicle.speed": v[41], "vehicle.alpha": v[39],
                "vehicle.planing.force.y": v[22], "vehicle.planing.force.z": v[23],
                "vehicle.planing.moment.z": v[26]}


class ControllerStep:
    """What fmus/controllers/controller_slave.py does: the controller class of the FMU built
    from its parameters (the table's start values, or the scenario's), stepped over the
    held time on the inputs at the start of the step; its outputs published after."""

    def __init__(self, bus: Bus, name: str, slave: type,
                 parameters: dict[str, Any] | None = None) -> None:
        self.bus, self.name, self.slave = bus, name, slave
        starts = _starts(slave.VARIABLES)
        values = {**starts, **(parameters or {})}
        unknown = set(parameters or {}) - set(slave.PARAMETERS)
        if unknown:
            raise ValueError(f"{slave.__name__}: unknown parameter(s) {sorted(unknown)}")
        # the FMU keeps a Real parameter as a float64, an Integer as an int
        self.kwargs = {kw: type(starts[n])(values[n]) for n, kw in slave.PARAMETERS.items()}
        if values.get("trim_feedforward"):  # what DepthLoop's FMU reads from its resources
            self.kwargs["trim_pitch"], _ = scheduled_trim_pitch(
                SCHEDULE, float(values["speed"]), float(values["trim.cavity_length"]))
        self.inputs = [(kw, _BUS_INPUT[n]) for n, kw in slave.INPUTS.items()]
        output, self.target = _ROLE_OUTPUT[name]
        self.signal = slave.SIGNALS[output]
        self.model: Any = None
        self.last: float | None = None

    def build(self) -> None:
        self.model = self.slave.CONTROLLER(**self.kwargs)
        if self.name == "speed":  # SpeedHold starts from its initial inputs (its FMU does)
            self.model.start(**{kw: getattr(self.bus, attr) for kw, attr in self.inputs})
        self.last = None
        self.publish()

    def step(self, t: float, dt: float) -> None:
        held = dt if self.last is None else self.last
        bus = self.bus
        self.model.step(held, **{kw: getattr(bus, attr) for kw, attr in self.inputs})
        self.last = dt
        self.publish()

    def publish(self) -> None:
        setattr(self.bus, self.target, self.model.signals()[self.signal])


class DqnStep:
    """What fmus/controllers/ventilation_dqn_fmu.py does around DqnPolicy."""

    name = "ventilation"

    def __init__(self, bus: Bus, policy: Path = POLICY) -> None:
        self.bus = bus
        self.path = policy
        self.model: DqnPolicy | None = None
        self.interval = 0.0

    def kwargs(self) -> dict[str, float]:
        bus = self.bus
        return {"depth": bus.depth, "speed": bus.speed, "cavity_length": bus.length,
                "cavity_length_ref": bus.length_ref}

    def build(self) -> None:
        self.model = DqnPolicy.load(self.path)
        self.interval = 0.0 or self.model.decision_interval  # parameter default 0: the policy's
        # the FMU's initial decision (initial_decision, default on): for the cavity at its
        # reference, from the initial inputs
        inputs = self.kwargs()
        ref = inputs["cavity_length_ref"]
        inputs["cavity_length"] = ref if ref > 0.0 else self.model.length_ref
        self.model.decide(**inputs)
        self.bus.mass_flow = self.model.mass_flow

    def step(self, t: float, dt: float) -> None:
        self.model.step(dt, decision_interval=self.interval, **self.kwargs())
        self.bus.mass_flow = self.model.mass_flow


# ----------------------------------------------------------------------------- the system
class InProcessSystem:
    """A depth scenario's components, wired and stepped as the master does."""

    def __init__(self, scenario: str = "depth-dqn-adrc", step: float | None = None,
                 stop_time: float | None = None, multiples: dict[str, int] | None = None,
                 policy: Path = POLICY) -> None:
        raw = read_toml(resolve_source(scenario))
        self.name = raw.get("name", scenario)
        exp = raw.get("experiment", {})
        self.start = float(exp.get("start_time", 0.0))
        self.stop = float(stop_time if stop_time is not None else exp["stop_time"])
        self.h = float(step if step is not None else exp["step"])
        self.n = round((self.stop - self.start) / self.h)
        comps = raw["components"]
        for name, comp in comps.items():
            extra = dict(comp.get("parameters") or {})
            if Path(comp["fmu"]).name == "Vehicle.fmu":
                extra.pop("thrust_mode", None)  # VehicleStep takes it
            if extra and Path(comp["fmu"]).name not in _CONTROLLERS:
                raise ValueError(f"{scenario}: parameters of {name} are not supported "
                                 "in-process (only the controllers')")
        mult = dict(exp.get("step_multiples", {}))
        mult.update({k: c["step_multiple"] for k, c in comps.items() if "step_multiple" in c})
        mult.update(multiples or {})
        self.bus = bus = Bus()
        made: dict[str, Any] = {}
        for name, comp in comps.items():
            fmu = Path(comp["fmu"]).name
            if fmu == "Cavity.fmu" and name == "cavity":
                made[name] = CavityStep(bus)
            elif fmu == "Vehicle.fmu" and name == "vehicle":
                made[name] = VehicleStep(bus, comp.get("parameters", {}).get("thrust_mode"))
            elif fmu == "VentilationDQN.fmu" and name == "ventilation":
                made[name] = DqnStep(bus, policy)
            elif fmu in _CONTROLLERS and _CONTROLLERS[fmu][0] == name:
                role, module = _CONTROLLERS[fmu]
                slave = getattr(importlib.import_module(f"fmus.controllers.{module}"),
                                fmu.removesuffix(".fmu"))
                made[name] = ControllerStep(bus, role, slave, comp.get("parameters"))
            else:
                raise ValueError(f"{scenario}: component {name} ({fmu}) is not one of the "
                                 "depth scenarios' components")
        algorithm = raw.get("algorithm", {})
        if algorithm.get("method", "gauss-seidel") != "gauss-seidel":
            raise ValueError(f"{scenario}: only Gauss-Seidel is stepped in-process")
        order = algorithm.get("order", list(comps))
        self.components = [made[name] for name in order]
        self.every = [int(mult.get(name, 1)) for name in order]
        self.signals = []
        for sname, table in raw.get("signals", {}).items():
            sig, problems = parse_signal(sname, table)
            if problems or sig is None:
                raise ValueError(f"{scenario}: signals.{sname}: {problems}")
            targets = sig.targets
            attr = {"depth.depth_ref": "depth_ref",
                    "ventilation.cavity.length_ref": "length_ref",
                    "speed.speed_command": "speed_command"}
            if len(targets) != 1 or targets[0] not in attr:
                raise ValueError(f"{scenario}: signal {sname} drives {targets}")
            self.signals.append((sig, attr[targets[0]]))
        rec = raw.get("record", {})
        self.rec_every = round(float(rec.get("interval", self.h)) / self.h)
        self.record = np.full((self.n // self.rec_every + 1, len(RECORDED)), np.nan)
        self.rows = 0
        self.timings = {c.name: 0.0 for c in self.components}

    # ---------------------------------------------------------------- initialisation
    def _set_signals(self, t: float) -> None:
        for sig, attr in self.signals:
            setattr(self.bus, attr, sig.value_at(t))

    def initialize(self) -> None:
        """The master's initialisation: build from the start values, then sweeps."""
        bus = self.bus
        # every FMU is built from its own start values first: the Cavity's and the Vehicle's
        # are in their constructors; of the controllers only SpeedHold's initial output
        # depends on its inputs, and the sweeps rebuild it from the others' outputs
        for comp in self.components:
            comp.build()
        self._set_signals(self.start)
        previous = bus.snapshot()
        for _ in range(INIT_SWEEPS):
            for comp in self.components:
                if isinstance(comp, (CavityStep, VehicleStep)):
                    comp.take_inputs()
                comp.build()
            now = bus.snapshot()
            if now == previous:
                break
            previous = now
        self._record()

    def _record(self) -> None:
        bus = self.bus
        out = {"ventilation.ventilation.mass_flow": bus.mass_flow, "pitch.delta_h": bus.delta_h,
               "depth.theta_ref": bus.theta_ref}
        for comp in self.components:
            if isinstance(comp, (CavityStep, VehicleStep)):
                out.update(comp.recorded())
        self.record[self.rows] = [out[name] for name in RECORDED]
        self.rows += 1

    # ---------------------------------------------------------------- stepping
    def run(self, timed: bool = False) -> float:
        """Step to the stop time; returns the wall time of the stepping (s)."""
        steps = [(c.step, every, c.name) for c, every in zip(self.components, self.every,
                                                             strict=True)]
        n, h, start, rec_every = self.n, self.h, self.start, self.rec_every
        varying = [(s, a) for s, a in self.signals if not s.is_constant]
        bus, timings, clock = self.bus, self.timings, time.perf_counter
        chunk: list[list[float]] = []
        t0 = clock()
        for k in range(n):
            if varying and k % CHUNK == 0:  # as the master: signal values by blocks
                times = start + np.arange(k + 1, min(n, k + CHUNK) + 1) * h
                chunk = [sig.evaluate(times).tolist() for sig, _ in varying]
            t = start + k * h
            for step, every, name in steps:
                dt = h
                if every != 1:
                    if k % every:
                        continue
                    dt = every * h if k + every <= n else (n - k) * h
                if timed:
                    c0 = clock()
                    step(t, dt)
                    timings[name] += clock() - c0
                else:
                    step(t, dt)
            for (_, attr), values in zip(varying, chunk, strict=True):
                setattr(bus, attr, values[k % CHUNK])
            if (k + 1) % rec_every == 0:
                self._record()
        return clock() - t0

    def result(self) -> dict[str, np.ndarray]:
        return {name: self.record[:self.rows, j] for j, name in enumerate(RECORDED)}

    def calls(self) -> dict[str, int]:
        """Steps taken per component."""
        return {c.name: -(-self.n // every) for c, every in zip(self.components, self.every,
                                                                 strict=True)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="depth-dqn-adrc")
    p.add_argument("--step", type=float, default=None)
    p.add_argument("--stop-time", type=float, default=None)
    p.add_argument("--timed", action="store_true", help="time each component's steps")
    args = p.parse_args(argv)
    system = InProcessSystem(args.scenario, args.step, args.stop_time)
    system.initialize()
    wall = system.run(timed=args.timed)
    sim = system.stop - system.start
    print(f"{system.name}: {sim:g} s at h = {system.h:g} s in {wall:.2f} s wall "
          f"({sim / wall:.2f} x real time); final depth {system.bus.depth:.6f} m, "
          f"cavity length {system.bus.length:.6f} m")
    if args.timed:
        for name, total in system.timings.items():
            print(f"  {name:12s} {total / system.calls()[name] * 1e6:8.1f} us per step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
