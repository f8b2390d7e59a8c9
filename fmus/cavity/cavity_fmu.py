"""Cavity FMU: the unsteady ventilated cavity (paper Section 2.1) over `CavityModel`.

Inputs are the vehicle's state at the start of the step (as a Jacobi master gives them, or
a Gauss-Seidel master that steps the Cavity before the Vehicle). The station geometry is
output for the pose at the end of the step, the cavitator moved along its velocity and
the attitude held, so that the Vehicle's next step sees the cavity where its
stations will be.

A cavity shorter than the body makes the planing laws meaningless (paper Section 5.6).
With `stop_on_collapse` (default) a collapse ends the run: do_step reports the failure
with a message, the outputs keep their last valid values and `cavity.collapsed` is true.
With `stop_on_collapse` false the run goes on with `cavity.collapsed` true, for studies of
the collapse itself.
"""

from __future__ import annotations

import math

import numpy as np

from ..common import constants as c
from ..common import native
from ..common.errors import ModelValidityError
from ..common.fmu_base import Fmi2Status, SupercavSlave
from ..common.variables import Var, vector
from . import compiled
from .inputs import INPUT_NAMES, CavityInputs
from .model import OUTPUTS, SCALARS, CavityModel
from .params import CavityParams
from .stations import GEOMETRY_FIELDS

_D = CavityParams()
K = len(_D.station_s)

_GEOMETRY = (
    ("station[{}].radius", "m", "cavity radius at the station (0 behind the closure)",
     "radius"),
    ("station[{}].radius_rate", "m/s", "rate of the cavity radius following the station",
     "radius_rate"),
    ("station[{}].offset.y", "m", "cavity centre minus body axis at the station, body y",
     "offset_y"),
    ("station[{}].offset.z", "m", "cavity centre minus body axis at the station, body z",
     "offset_z"),
    ("station[{}].axis_velocity.y", "m/s", "velocity of the cavity centre line at the "
     "station, body y", "axis_velocity_y"),
    ("station[{}].axis_velocity.z", "m/s", "velocity of the cavity centre line at the "
     "station, body z", "axis_velocity_z"),
)

# (name, unit, description, the model's output: model.OUTPUTS, in its order)
_SCALAR_OUTPUTS = (
    ("cavity.length", "m", "cavity length from the cavitator to the closure", "length"),
    ("cavity.max_diameter", "m", "largest cavity diameter", "max_diameter"),
    ("cavity.volume", "m3", "cavity volume", "volume"),
    ("cavity.pressure", "Pa", "cavity pressure p_c = p_g + p_v", "pressure"),
    ("cavity.gas_pressure", "Pa", "partial pressure of the injected gas", "gas_pressure"),
    ("cavity.gas_mass", "kg", "gas mass in the cavity", "gas_mass"),
    ("cavity.ambient_pressure", "Pa", "ambient pressure at the cavitator",
     "ambient_pressure"),
    ("sigma.cavity", "1", "cavitation number 2 (p_inf - p_c) / (rho V^2)", "sigma_c"),
    ("sigma.vapour", "1", "vapour cavitation number 2 (p_inf - p_v) / (rho V^2)", "sigma_v"),
    ("leakage.volume_flow", "m3/s", "gas leakage at cavity conditions",
     "leakage_volume_flow"),
    ("leakage.mass_flow", "kg/s", "gas leakage mass flow", "leakage_mass_flow"),
)
_X = SCALARS.index("x")

# (name, unit, description, min); a bound of 0 on a quantity that must be positive leaves
# the exact message to CavityParams' own checks.
_REAL_PARAMETERS = (
    ("rho", "kg/m3", "water density", 0.0),
    ("gravity", "m/s2", "gravitational acceleration", 0.0),
    ("p_surface", "Pa", "ambient pressure at the free surface", 0.0),
    ("p_vapour", "Pa", "vapour pressure", None),
    ("gas_constant", "J/(kg.K)", "specific gas constant of the injected gas", 0.0),
    ("gas_temperature", "K", "cavity gas temperature (isothermal)", 0.0),
    ("cavitator_diameter", "m", "disk cavitator diameter", 0.0),
    ("cx0", "1", "cavitator drag coefficient at sigma = 0 (Cx = Cx0 (1 + sigma))", 0.0),
    ("icsep_a", "1", "Logvinovich's constant A of k = 4 pi / A^2", 0.0),
    ("leakage_gamma", "1", "re-entrant-jet leakage coefficient gamma", 0.0),
    ("min_sigma_c", "1", "blow-off limit on the cavitation number", 0.0),
    ("dt", "s", "internal step", 0.0),
    ("body_length", "m", "body length (a shorter cavity counts as collapsed)", 0.0),
)


class Cavity(SupercavSlave):
    MODEL_NAME = "Cavity"
    DESCRIPTION = ("Unsteady ventilated supercavity: independent cross-section expansion of "
                   "slices fixed in space, isothermal gas balance with re-entrant-jet or "
                   "twin-vortex leakage, axis drift under gravity and cavitator lift")
    STEP_SIZE = 1e-4
    VARIABLES = (
        vector("cavitator.position", "input", "m", "cavitator position, launch frame"),
        Var("cavitator.velocity.{}", "input", "m/s", "cavitator velocity, launch frame "
            "(x must be positive: forward flight)", components="x", start=70.0, min=1e-3,
            max=1000.0),
        Var("cavitator.velocity.{}", "input", "m/s", "cavitator velocity, launch frame",
            components="yz", start=0.0, min=-1000.0, max=1000.0),
        Var("attitude.{}", "input", "rad", "attitude (phi, theta, psi)",
            components=("phi", "theta", "psi"), min=-7.0, max=7.0),
        vector("cavitator.force", "input", "N", "cavitator force, body frame", min=-1e7,
               max=1e7),
        Var("ventilation.mass_flow", "input", "kg/s", "mass flow of injected air", 0.0,
            min=0.0, max=100.0),
        Var("ambient_pressure.override", "input", "Pa", "ambient pressure used instead of "
            "the hydrostatic one when ambient_pressure.use_override", c.P_SURFACE, min=0.0,
            max=1e9),
        Var("ambient_pressure.use_override", "input", "1", "drive the ambient pressure by "
            "ambient_pressure.override", False),
        *(Var(name, "output", unit, desc) for name, unit, desc, _ in _SCALAR_OUTPUTS),
        Var("cavity.regime", "output", "1", "0 natural, 1 re-entrant jet, 2 twin vortex", 0),
        Var("cavity.slices", "output", "1", "number of open slices", 0),
        Var("cavity.collapsed", "output", "1", "the cavity is shorter than the body", False),
        *(Var(name, "output", unit, desc, size=K) for name, unit, desc, _ in _GEOMETRY),
        *(Var(name, "parameter", unit, desc, getattr(_D, name), min=lo)
          for name, unit, desc, lo in _REAL_PARAMETERS),
        Var("station[{}].s", "parameter", "m", "station position aft of the cavitator",
            tuple(_D.station_s), size=K, min=0.0),
        Var("slice_every", "parameter", "1", "a slice is born every n internal steps",
            _D.slice_every, min=1, max=1000),
        Var("max_slices", "parameter", "1", "capacity of the slice store", _D.max_slices,
            min=3, max=10_000_000),
        Var("leakage_area", "parameter", "1", "re-entrant-jet reference area: 'cavity' "
            "(mid-section, default) or 'cavitator' (pi Rn^2, the paper's text)",
            _D.leakage_area),
        Var("twin_vortex", "parameter", "1", "allow the twin-vortex leakage branch",
            _D.twin_vortex),
        Var("closure", "parameter", "1", "section area that ends the cavity: 'cavitator' "
            "(pi Rn^2) or 'zero'", _D.closure),
        Var("initial_state", "parameter", "1", "'steady' (steady cavity for the initial "
            "inputs) or 'empty' (growth from nothing)", _D.initial_state),
        Var("drift_force", "parameter", "1", "cavitator force that drives the axis drift: "
            "'normal' (default: normal to the cavitator's velocity, its lift) or 'side' "
            "(body side force rotated into the launch frame)", _D.drift_force),
        Var("stop_on_collapse", "parameter", "1", "end the run with an error when the "
            "cavity becomes shorter than the body", True),
    )

    def create_model(self) -> CavityModel:
        names = [name for name, *_ in _REAL_PARAMETERS]
        params = CavityParams(
            **{name: self.value(name) for name in names},
            station_s=tuple(self.view("station[{}].s").tolist()),
            slice_every=self.value("slice_every"), max_slices=self.value("max_slices"),
            leakage_area=self.value("leakage_area"), twin_vortex=self.value("twin_vortex"),
            closure=self.value("closure"), initial_state=self.value("initial_state"),
            drift_force=self.value("drift_force"))
        model = CavityModel(params)
        if model.kernels == "numpy":
            self.log("Cavity: running the numpy code, the same numbers to rounding, slower "
                     f"(compiled kernel: {native.reason(compiled.NAME)})")
        vr = self.vr
        # where each packed input (inputs.INPUT_NAMES) sits in the Real storage; the last,
        # the pressure override, is replaced by nan when it is not in use
        self._input_vrs = np.array(
            [vr[f"cavitator.position.{c}"] for c in "xyz"]
            + [vr[f"cavitator.velocity.{c}"] for c in "xyz"]
            + [vr[f"attitude.{a}"] for a in ("phi", "theta", "psi")]
            + [vr[f"cavitator.force.{c}"] for c in "xyz"]
            + [vr["ventilation.mass_flow"], vr["ambient_pressure.override"]], dtype=np.intp)
        assert len(self._input_vrs) == len(INPUT_NAMES)
        self._vr_use = vr["ambient_pressure.use_override"]
        # the six geometry rows sit one after the other in the storage, in the order of
        # StationGeometry's fields: the model writes them as one (6, K) block
        first = self.blocks[_GEOMETRY[0][0]].start
        if ([self.blocks[name].start for name, *_ in _GEOMETRY]
                != [first + i * K for i in range(len(_GEOMETRY))]
                or [attr for *_, attr in _GEOMETRY] != list(GEOMETRY_FIELDS)):
            raise AssertionError("Cavity: the station outputs are not one block")
        model.share_geometry(self.real[first:first + len(_GEOMETRY) * K].reshape(-1, K))
        # the scalar outputs: one block of the storage in the order of model.OUTPUTS
        first = self.vr[_SCALAR_OUTPUTS[0][0]]
        if ([self.vr[name] for name, *_ in _SCALAR_OUTPUTS]
                != list(range(first, first + len(OUTPUTS)))
                or [attr for *_, attr in _SCALAR_OUTPUTS] != list(OUTPUTS)):
            raise AssertionError("Cavity: the scalar outputs are not one block")
        model.share_outputs(self.real[first:first + len(OUTPUTS)])
        self._vr_regime = vr["cavity.regime"]
        self._vr_slices = vr["cavity.slices"]
        self._vr_collapsed = vr["cavity.collapsed"]
        self._stop_on_collapse = self.value("stop_on_collapse")
        self._warned_position = False
        self._take_inputs(model)
        model.initialize(_unpacked(model.packed_inputs))
        return model

    def _take_inputs(self, model: CavityModel) -> None:
        u = model.packed_inputs
        self.real.take(self._input_vrs, out=u)
        if not self.other[self._vr_use]:
            u[-1] = math.nan

    def initialize_outputs(self) -> None:
        self.model.advance_packed(0)
        self._publish()
        if self.model.collapsed:
            self.log(f"Cavity: the initial cavity ({self.model.length:.3f} m) is shorter than "
                     f"the body ({self.model.params.body_length} m)")

    def _publish(self) -> None:
        """The integer and boolean outputs (the model writes the Real ones in place)."""
        model, other = self.model, self.other
        other[self._vr_regime] = model.regime
        other[self._vr_slices] = model.n_slices
        other[self._vr_collapsed] = model.collapsed

    def step(self, time: float, dt: float) -> None:
        model, other = self.model, self.other
        u = model.packed_inputs
        self.real.take(self._input_vrs, out=u)
        if not other[self._vr_use]:
            u[-1] = math.nan
        flown_x = model.scalars.item(_X) if not self._warned_position else 0.0
        # one call: the steps, the scalar outputs (in place) and the station geometry where
        # the stations are at the end of the step (the cavitator moved along its velocity,
        # the attitude held); outputs held when the run stops on a collapse
        if model.advance_packed(model.steps_for(dt), True, self._stop_on_collapse):
            # The slices lie where the cavitator already passed; an input position behind
            # that (held constant by a tool that does not drive it, say) would fold the
            # cavity onto itself, so the cavity flies on its own along the velocity.
            if not self._warned_position:
                self.log(f"Cavity: at t = {time:.6g} s cavitator.position.x = "
                         f"{u[0]:.6g} m lies behind where the cavitator already was "
                         f"({flown_x:.6g} m); the cavity integrates the velocity instead "
                         "while that lasts", Fmi2Status.warning)
                self._warned_position = True
        collapsed = model.collapsed
        if collapsed and self._stop_on_collapse:
            other[self._vr_collapsed] = True
            raise ModelValidityError(
                f"the cavity collapsed: its length {model.length:.3f} m is shorter than "
                f"the body ({model.params.body_length:.3f} m), so the planing-force "
                "model no longer holds (set stop_on_collapse = false to go on)")
        other[self._vr_regime] = model.regime
        other[self._vr_slices] = model.n_slices
        other[self._vr_collapsed] = collapsed

    def get_model_state(self) -> dict[str, np.ndarray]:
        return self.model.get_state()


def _unpacked(u: np.ndarray) -> CavityInputs:
    """CavityInputs holding the packed inputs `u` (inputs.INPUT_NAMES)."""
    override = u.item(13)
    return CavityInputs(cavitator_position=u[0:3].copy(), cavitator_velocity=u[3:6].copy(),
                        attitude=u[6:9].copy(), cavitator_force=u[9:12].copy(),
                        ventilation_mass_flow=u.item(12),
                        ambient_pressure_override=override if override == override else 0.0,
                        use_pressure_override=override == override)
