"""Vehicle FMU: the 6-DOF supercavitating vehicle (paper Section 2.2) over `VehicleModel`.

The station inputs (cavity radius, its rate, axis offset and axis velocity at each of the K
stations) sit in one contiguous block of the FMU's storage, and the four scalar inputs in
another; the model is bound to both (VehicleModel.bind_inputs) and its compiled step reads
them where they are. A doStep is then the base class's input check, one advance_bound()
and three slice copies of the model's output array into the storage: no VehicleInputs, no
dictionary per step. Outputs are those at the end of the step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..common import native
from ..common.errors import ModelInputError
from ..common.fmu_base import SupercavSlave
from ..common.variables import Var
from .model import KERNEL_NAME, OUTPUT_VECTOR, VehicleModel
from .params import VehicleInputs, VehicleParams

_D = VehicleParams()
K = len(_D.station_s)
_NO_CONTACT = VehicleInputs.no_contact(_D)

# (FMU name, unit, description, start values): in the order of params.STATION_FIELDS
_STATIONS = (
    ("station[{}].radius", "m", "cavity radius at the station", _NO_CONTACT.station_radius),
    ("station[{}].radius_rate", "m/s", "rate of the cavity radius following the station",
     _NO_CONTACT.station_radius_rate),
    ("station[{}].offset.y", "m", "cavity centre minus body axis, body y",
     _NO_CONTACT.station_offset_y),
    ("station[{}].offset.z", "m", "cavity centre minus body axis, body z",
     _NO_CONTACT.station_offset_z),
    ("station[{}].axis_velocity.y", "m/s", "velocity of the cavity centre line, body y",
     _NO_CONTACT.station_axis_velocity_y),
    ("station[{}].axis_velocity.z", "m/s", "velocity of the cavity centre line, body z",
     _NO_CONTACT.station_axis_velocity_z),
)

# (FMU name, unit, description, model output key, component index or None)
_OUTPUTS: list[tuple[str, str, str, str, int | None]] = []
for _name, _unit, _desc, _key in (
        ("position", "m", "position of the centre of mass, launch frame", "position"),
        ("velocity", "m/s", "velocity of the centre of mass, body frame", "velocity_body"),
        ("velocity_launch", "m/s", "velocity of the centre of mass, launch frame",
         "velocity_launch"),
        ("omega", "rad/s", "angular velocity, body frame (z: pitch rate)", "omega"),
        ("cavitator.position", "m", "cavitator centre, launch frame", "cavitator_position"),
        ("cavitator.velocity", "m/s", "cavitator centre velocity, launch frame",
         "cavitator_velocity"),
        ("cavitator.force", "N", "cavitator force, body frame", "cavitator_force"),
        ("planing.force", "N", "planing force, body frame", "planing_force"),
        ("planing.moment", "N.m", "planing moment about the centre of mass, body frame",
         "planing_moment"),
        ("gravity.force", "N", "weight, body frame", "gravity_force"),
        ("force", "N", "total external force, body frame", "total_force"),
        ("moment", "N.m", "total external moment about the centre of mass, body frame",
         "total_moment")):
    for _i, _c in enumerate("xyz"):
        _OUTPUTS.append((f"{_name}.{_c}", _unit, _desc, _key, _i))
for _i, _a in enumerate(("phi", "theta", "psi")):
    _OUTPUTS.append((f"attitude.{_a}", "rad", "attitude (roll, pitch, yaw)", "attitude", _i))
_OUTPUTS += [
    ("alpha", "rad", "angle of attack atan2(-v_y, v_x)", "alpha", None),
    ("beta", "rad", "sideslip asin(v_z / |v|)", "beta", None),
    ("speed", "m/s", "speed of the centre of mass", "speed", None),
    ("thrust", "N", "axial thrust", "thrust", None),
]

_REAL_PARAMETERS = (
    ("mass", "kg", "vehicle mass"),
    ("body_diameter", "m", "body diameter"),
    ("body_length", "m", "body length"),
    ("cavitator_diameter", "m", "disk cavitator diameter"),
    ("cx0", "1", "cavitator drag coefficient at sigma = 0 (Cx = Cx0 (1 + sigma))"),
    ("cavitator_s", "m", "cavitator position along the axis"),
    ("cg_s", "m", "centre of mass, aft of the cavitator"),
    ("gc_s", "m", "geometric centre, aft of the cavitator"),
    ("rho", "kg/m3", "water density"),
    ("gravity", "m/s2", "gravitational acceleration"),
    ("dt", "s", "internal RK4 step"),
)
_VECTOR_PARAMETERS = (
    ("inertia", "kg.m2", "principal moments of inertia about the centre of mass", "xyz"),
    ("initial_position", "m", "initial position of the centre of mass, launch frame", "xyz"),
    ("initial_velocity", "m/s", "initial velocity, body frame", "xyz"),
    ("initial_attitude", "rad", "initial attitude", ("phi", "theta", "psi")),
    ("initial_omega", "rad/s", "initial angular velocity, body frame", "xyz"),
)


class Vehicle(SupercavSlave):
    MODEL_NAME = "Vehicle"
    DESCRIPTION = ("6-DOF supercavitating vehicle: gravity, cavitator force from the two "
                   "rudder angles, Paryshev planing force per body section, RK4")
    STEP_SIZE = 1e-4
    VARIABLES = (
        Var("delta_h", "input", "rad", "horizontal cavitator rudder (positive nose up)", 0.0,
            min=-1.6, max=1.6),
        Var("delta_v", "input", "rad", "vertical cavitator rudder", 0.0, min=-1.6, max=1.6),
        Var("sigma", "input", "1", "cavitation number of the cavity (for Cx)", 0.03,
            min=0.0, max=10.0),
        Var("thrust_input", "input", "N", "axial thrust when thrust_mode = 'input'", 0.0,
            min=-1e7, max=1e7),
        *(Var(name, "input", unit, desc, tuple(start.tolist()), size=K, min=-1e4, max=1e4)
          for name, unit, desc, start in _STATIONS),
        *(Var(name, "output", unit, desc) for name, unit, desc, _, _ in _OUTPUTS),
        Var("depth", "output", "m", "depth of the centre of mass (positive down)"),
        Var("depth_rate", "output", "m/s", "rate of depth (positive going down)"),
        Var("planing.wetted_sections", "output", "1", "number of wetted sections", 0),
        Var("section[{}].immersion", "output", "m", "immersion depth h of the section "
            "(0 when dry)", size=K),
        *(Var(name, "parameter", unit, desc, getattr(_D, name), min=0.0 if name not in (
            "cavitator_s", "cg_s", "gc_s") else None) for name, unit, desc in _REAL_PARAMETERS),
        *(Var(name + ".{}", "parameter", unit, desc, tuple(float(x) for x in getattr(_D, name)),
              components=comps) for name, unit, desc, comps in _VECTOR_PARAMETERS),
        Var("station[{}].s", "parameter", "m", "station position aft of the cavitator",
            tuple(_D.station_s), size=K, min=0.0),
        Var("planing_law", "parameter", "1", "'paryshev' (default) or 'logvinovich' (steady "
            "law, for cross-checks)", _D.planing_law),
        Var("planing_frame", "parameter", "1", "frame of the planing momentum derivative",
            _D.planing_frame),
        Var("planing_integration", "parameter", "1", "'exact' (default: Paryshev's force "
            "integrated over the wetted length, continuous in the immersion) or 'sections' "
            "(each section at its station)", _D.planing_integration),
        Var("thrust_mode", "parameter", "1", "'cancel_drag' (thrust equals the cavitator "
            "drag: constant speed) or 'input'", _D.thrust_mode),
    )

    def _params(self) -> VehicleParams:
        vectors: dict[str, Any] = {name: tuple(self.view(name + ".{}").tolist())
                                   for name, *_ in _VECTOR_PARAMETERS}
        return VehicleParams(
            **{name: self.value(name) for name, _, _ in _REAL_PARAMETERS},
            **vectors,
            station_s=tuple(self.view("station[{}].s").tolist()),
            planing_law=self.value("planing_law"), planing_frame=self.value("planing_frame"),
            planing_integration=self.value("planing_integration"),
            thrust_mode=self.value("thrust_mode"))

    def check_parameters(self) -> None:
        # VehicleParams checks its own values (mass > 0, ...), whatever the inputs
        self._params()
        u = self.value("initial_velocity.x")
        if not u > 0.0:
            raise ModelInputError(
                f"initial_velocity.x = {u!r} m/s: the vehicle must start moving forward "
                "(> 0 along its body axis), or there is no cavity and no cavitator force")

    def create_model(self) -> VehicleModel:
        model = VehicleModel(self._params())
        if model.kernels == "numpy":
            self.log("Vehicle: integrating with the Python kernel, the same equations slower "
                     f"(compiled kernel: {native.reason(KERNEL_NAME)})")
        # the model reads its inputs from the storage itself: the station block is one
        # slice of it, and so are the four scalars when they are consecutive (else they
        # are copied into an array of their own at each step)
        first = self.blocks[_STATIONS[0][0]].start
        stations = self.real[first:first + 6 * K].reshape(6, K)
        controls = [self.vr[n] for n in ("delta_h", "delta_v", "sigma", "thrust_input")]
        if controls == list(range(controls[0], controls[0] + 4)):
            self._controls, self._copy_controls = self.real[controls[0]:controls[0] + 4], None
        else:
            self._controls, self._copy_controls = np.zeros(4), np.array(controls)
        # where the model's output array goes: OUTPUT_VECTOR's values into one slice of
        # the storage when the table lists them in its order (it does), else by index
        where = {(key, i): self.vr[name] for name, _, _, key, i in _OUTPUTS}
        where[("depth", None)] = self.vr["depth"]
        where[("depth_rate", None)] = self.vr["depth_rate"]
        vrs = [where[item] for item in OUTPUT_VECTOR]
        if len(where) != len(OUTPUT_VECTOR):
            raise AssertionError("Vehicle: the output table and VehicleModel.OUTPUT_VECTOR "
                                 "differ")
        consecutive = vrs == list(range(vrs[0], vrs[0] + len(vrs)))
        self._out_index = (slice(vrs[0], vrs[0] + len(vrs)) if consecutive
                           else np.array(vrs, dtype=np.intp))
        self._n_out = len(vrs)
        self._vr_wetted = self.vr["planing.wetted_sections"]
        self._immersion = self.view("section[{}].immersion")
        model.bind_inputs(self._controls, stations)
        if self._copy_controls is not None:
            self._controls[:] = self.real[self._copy_controls]
        delta_h, delta_v, sigma = self._controls.tolist()[:3]
        model.initialize(VehicleInputs.from_stations(delta_h, delta_v, sigma, stations,
                                                     thrust=float(self._controls[3])))
        return model

    def initialize_outputs(self) -> None:
        self._publish()

    def _publish(self) -> None:
        out = self.model.output_array()
        n = self._n_out
        self.real[self._out_index] = out[:n]
        self._immersion[:] = out[n:n + K]
        self.other[self._vr_wetted] = int(out[n + K])

    def step(self, time: float, dt: float) -> None:
        if self._copy_controls is not None:
            self._controls[:] = self.real[self._copy_controls]
        self.model.advance_bound(dt)
        self._publish()

    def get_model_state(self) -> dict[str, Any]:
        return self.model.get_state()

    def set_model_state(self, state: Any) -> None:
        self.model.set_state({k: np.asarray(v) for k, v in state.items()})
