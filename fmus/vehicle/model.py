"""6-DOF model of the supercavitating vehicle (paper Section 2.2): the numpy reference and
its compiled step.

Loads (docs/physics.md §6-7): weight (Eqs. 5-6), cavitator (Eqs. 7-10), planing of the
wetted afterbody (Eqs. 12-15, Paryshev, integrated over the wetted length or per section;
or the steady Logvinovich law), axial thrust. Equations of motion about the centre of mass
(Eqs. 16-17, docs/physics.md §8) with the planing added mass in the mass matrix,
quaternion attitude, fixed-step RK4 at dt.

advance(duration, inputs) holds the inputs over `duration` (an integer number of internal
steps dt). The cavity enters only through the inputs, so each advance first turns them
into the points where the planing force acts and the added-mass matrix (`_prepare`, from
planing.py), then integrates (`_derivative`, `_integrate`). Outputs are functions of the
current state and the last inputs (`_loads`, `_outputs`).

Two implementations of one step, the same equations:
- this module with forces.py, planing.py, rigid_body.py and attitude.py: the reference,
  written to be read, which every option runs;
- csrc/dynamics.c, one C function that does a whole advance for Paryshev's planing law
  (integrated over the wetted length, the default, or at the wetted stations; either
  planing frame, either thrust mode, any body profile): the preparation from the station
  inputs, the RK4 steps and the outputs of output_vector() and section_state(). The tests
  hold it to the reference within a stated tolerance (tests/fmus/vehicle/test_kernel.py);
  the Logvinovich law runs the reference. outputs(), the per-section outputs and
  state_derivative() are always the reference's (they are not on the per-step path).

Frames, signs and names: docs/conventions.md; equations and choices: docs/vehicle.md.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..common import native
from ..common.errors import ModelInputError, ModelValidityError
from ..common.state_copy import CopiedByState
from . import forces
from . import planing as pl
from .attitude import euler_from_rotation, quat_from_euler, quat_rate, quat_to_rotation
from .body import gradient_matrices, profile_radius, profile_slope
from .params import STATION_FIELDS, VehicleInputs, VehicleParams
from .rigid_body import (
    N_STATE,
    OMEGA,
    QUAT,
    VEL,
    mass_matrix,
    newton_euler_rhs,
    normalized_quaternion,
    rk4_step,
)

_DURATION_RTOL = 1e-9
_SCALAR_INPUTS = ("delta_h", "delta_v", "sigma", "thrust")
_PLANE = np.array([1, 2, 4, 5])  # (vy, vz, wy, wz) in (v, w): where the added mass acts

KERNEL_NAME = "vehicle"
KERNEL_SOURCES = Path(__file__).resolve().parent / "csrc"

# vehicle_step's return codes (csrc/dynamics.c)
_OK, _BLEW_UP, _BAD_INPUT, _INVALID = 0, 1, 2, 3


class _KernelModel(ctypes.Structure):
    """csrc/dynamics.c's `vehicle_model`: the constants of one model and its arrays."""

    _p = ctypes.c_void_p
    _fields_ = [(name, ctypes.c_double) for name in (
        "mass", "jx", "jy", "jz", "gravity", "rho", "xc", "cavitator_area", "cx0", "dt",
        "cg_s")] + [(name, ctypes.c_int64) for name in (
            "cancel_drag", "water_plane", "n_stations", "n_sub", "n_knots", "sections")] + [
        (name, ctypes.c_void_p) for name in (
            "station_s", "lengths", "station_rb", "stencil", "d1", "d2", "d_samples", "rb_samples",
            "knots_s", "knots_r", "points")]


class _Kernel:
    """The compiled step bound to one model: its function, the constants and arrays it
    reads (kept alive here), the input staging arrays and the outputs."""

    def __init__(self, lib: ctypes.CDLL, model: VehicleModel) -> None:
        p = model.params
        k = model.n_stations
        quad = model._quad
        n_sub = quad.n_sub if quad is not None else 0
        size = lib.vehicle_model_size
        size.argtypes, size.restype = (), ctypes.c_int64
        if size() != ctypes.sizeof(_KernelModel):
            raise RuntimeError("csrc/dynamics.c's vehicle_model and model.py's _KernelModel "
                               "differ")
        # the three-point stencils of body.gradient_matrices, row by row
        first = np.array([min(max(i - 1, 0), max(k - 3, 0)) for i in range(k)], dtype=np.int64)
        d1, d2 = gradient_matrices(model.station_s)
        cols = first[:, None] + np.arange(3)[None, :]
        inside = cols < k
        cols = np.minimum(cols, k - 1)
        w1 = np.where(inside, np.take_along_axis(d1, cols, 1), 0.0)
        w2 = np.where(inside, np.take_along_axis(d2, cols, 1), 0.0)
        ks, kr = p.profile_knots()
        self.arrays = {
            "station_s": np.ascontiguousarray(model.station_s, dtype=float),
            "station_rb": np.ascontiguousarray(model.body_radius, dtype=float),
            "stencil": first, "d1": np.ascontiguousarray(w1), "d2": np.ascontiguousarray(w2),
            "lengths": np.ascontiguousarray(p.section_lengths(), dtype=float),
            # the sections law has no sub-sections: one unused sample per station
            "d_samples": np.ascontiguousarray(quad.d_samples if quad else np.zeros((k, 1))),
            "rb_samples": np.ascontiguousarray(quad.rb_samples if quad else np.zeros((k, 1))),
            "knots_s": np.ascontiguousarray(ks, dtype=float),
            "knots_r": np.ascontiguousarray(kr, dtype=float),
            "points": np.zeros((max(2 * n_sub, 1) * k, lib.vehicle_point_fields())),
        }
        self.model = _KernelModel(
            mass=p.mass, jx=p.inertia[0], jy=p.inertia[1], jz=p.inertia[2],
            gravity=p.gravity, rho=p.rho, xc=model._xc, cavitator_area=model._sn, cx0=p.cx0,
            dt=p.dt, cg_s=p.cg_s, cancel_drag=int(p.thrust_mode == "cancel_drag"),
            water_plane=int(model._water_plane), n_stations=k, n_sub=n_sub,
            n_knots=ks.size, sections=int(quad is None),
            **{name: native.pointer(a) for name, a in self.arrays.items()})
        vp = ctypes.c_void_p
        # a function object of this model's own, keeping the GIL (the step is short)
        self.step = ctypes.PYFUNCTYPE(ctypes.c_int, vp, vp, vp, vp, vp, vp, ctypes.c_int64,
                                      vp, vp)(("vehicle_step", lib))
        self.controls_in = np.zeros(len(_SCALAR_INPUTS))
        self.done = np.zeros(1, dtype=np.int64)
        self.out = np.zeros(len(OUTPUT_VECTOR) + k + 1)
        self.n_out = len(OUTPUT_VECTOR)
        ptr = native.pointer
        self.model_ptr = ctypes.addressof(self.model)
        # the model's own input copies and state, which the step updates in place
        self.own = (ptr(model._controls), ptr(model._inputs_rows), ptr(model._y))
        self.tail = (ptr(self.done), ptr(self.out))
        self.controls_ptr = ptr(self.controls_in)
        self.block: np.ndarray | None = None  # the last packed block, kept alive
        self.block_ptr = 0


class VehicleModel(CopiedByState):
    """Vehicle dynamics; see the module docstring. Call initialize() before advance()."""

    def __init__(self, params: VehicleParams | None = None, kernels: str = "auto") -> None:
        """kernels: "auto" steps with csrc/dynamics.c when it can be had and covers the
        parameters (fmus/common/native.py), "numpy" never, "compiled" requires it."""
        p = params if params is not None else VehicleParams()
        self.params = p
        k = p.n_stations
        self.n_stations = k
        s = np.asarray(p.station_s, dtype=float)
        self.station_s = s
        ks, kr = p.profile_knots()
        rb = profile_radius(s, ks, kr)
        slope = profile_slope(s, ks, kr)
        self.body_radius = rb
        table = np.zeros((pl.N_TABLE_ROWS, k))
        table[pl.T_X] = p.cg_s - s
        table[pl.T_RHO_AREA] = p.rho * math.pi * rb**2 * p.section_lengths()
        table[pl.T_RB] = rb
        table[pl.T_RB_SLOPE] = slope
        table[pl.T_SIGMA_B] = 2.0 * slope / rb
        self._table = table
        self._inputs_rows = table[pl.T_R:pl.T_AZ + 1]  # the six station inputs, in order
        self._stage = np.empty_like(self._inputs_rows)
        self._water_plane = p.planing_frame == "water_plane"
        # the continuous law's quadrature over the wetted length (None: the sections law
        # or the Logvinovich law, at the stations)
        self._quad: pl.WettedQuadrature | None = None
        if p.planing_law == "paryshev" and p.planing_integration == "exact":
            self._quad = pl.WettedQuadrature(s, p.section_lengths(), ks, kr, p.rho, p.cg_s,
                                             p.planing_subsections)
        self._d1, self._d2 = gradient_matrices(s)
        self._xc = p.cg_s - p.cavitator_s
        self._sn = math.pi * p.cavitator_diameter**2 / 4.0
        self._inertia = np.asarray(p.inertia, dtype=float)
        self._controls = np.zeros(len(_SCALAR_INPUTS))
        self._y = np.zeros(N_STATE)
        self._step = 0
        self._t0 = p.initial_time
        self._initialized = False
        self._prepared = False  # the reference's preparation holds for the last inputs
        self._fresh = False  # the compiled step's outputs hold for the state and inputs
        self._out: dict[str, Any] | None = None
        self._points: np.ndarray | None = None  # where the planing force acts (table layout)
        self._cells = np.zeros(0, dtype=np.intp)  # the section of each point
        self._mass4 = np.zeros((4, 4))
        self._wet_mask = np.zeros(k, dtype=bool)
        self._bound: tuple | None = None  # bind_inputs()
        self._kernel = self._bind_kernel(kernels)

    @property
    def kernels(self) -> str:
        """"compiled" or "numpy": which code steps this model."""
        return "compiled" if self._kernel is not None else "numpy"

    def _bind_kernel(self, kernels: str) -> _Kernel | None:
        lib = native.library(KERNEL_NAME, KERNEL_SOURCES, kernels)
        if lib is None:
            return None
        if self.params.planing_law != "paryshev":
            native.refuse(KERNEL_NAME, "the compiled step covers Paryshev's planing law; "
                          f"planing_law {self.params.planing_law!r} runs the numpy code",
                          kernels)
            return None
        for name in ("vehicle_point_fields", "vehicle_max_stations", "vehicle_max_subsections"):
            getattr(lib, name).argtypes, getattr(lib, name).restype = (), ctypes.c_int64
        n_sub = self._quad.n_sub if self._quad is not None else 0
        if (self.n_stations > lib.vehicle_max_stations()
                or n_sub > lib.vehicle_max_subsections()):
            native.refuse(KERNEL_NAME, f"{self.n_stations} stations of {n_sub} "
                          f"sub-sections: more than the compiled step's arrays hold "
                          f"({lib.vehicle_max_stations()}, {lib.vehicle_max_subsections()})",
                          kernels)
            return None
        return _Kernel(lib, self)

    # ------------------------------------------------------------------ lifecycle
    def initialize(self, inputs: VehicleInputs | None = None) -> None:
        """Reset the state to the initial conditions and take the inputs (default: a dry
        cavity, VehicleInputs.no_contact)."""
        p = self.params
        self._y[0:3] = p.initial_position
        self._y[3:6] = p.initial_velocity
        self._y[6:10] = quat_from_euler(*p.initial_attitude)
        self._y[10:13] = p.initial_omega
        self._step = 0
        self._t0 = float(p.initial_time)
        self._initialized = True
        self._out = None
        self._fresh = False
        try:
            self._take(inputs if inputs is not None else VehicleInputs.no_contact(p), 0)
        except (ModelInputError, ModelValidityError):
            self._initialized = False
            raise

    def evaluate(self, inputs: VehicleInputs) -> None:
        """Take new inputs without advancing time (the outputs then reflect them)."""
        self._require_initialized()
        self._take(inputs, 0)

    def advance(self, duration: float, inputs: VehicleInputs) -> None:
        """Integrate over `duration` (a positive integer multiple of dt) with inputs held.

        A bad input or a geometry outside the planing formula's validity raises before the
        model changes (ModelInputError, ModelValidityError); a blow-up keeps the last finite
        state and raises ModelValidityError."""
        if not self._initialized:
            self._require_initialized()
        self._take(inputs, self._substeps(duration))

    def _take(self, inputs: VehicleInputs, n: int) -> None:
        """Take the inputs and integrate n steps (n = 0: only take them), compiled when
        the kernel is bound; on a bad input leave the previous inputs in place."""
        k = self._kernel
        if k is not None:
            try:
                k.controls_in[0] = inputs.delta_h
                k.controls_in[1] = inputs.delta_v
                k.controls_in[2] = inputs.sigma
                k.controls_in[3] = inputs.thrust
            except (TypeError, ValueError):
                k = None  # the reference's checks name the culprit
        if k is not None:
            block = inputs.packed_stations()
            if block is None or block is not k.block:
                if (block is None or block.shape != self._inputs_rows.shape
                        or block.dtype != np.float64 or not block.flags.c_contiguous):
                    block = self._stack_stations(inputs)
                if block is not k.block:  # the same array next time: its address is kept
                    k.block, k.block_ptr = block, block.ctypes.data
            if self._kernel_step(k.controls_ptr, k.block_ptr, n):
                return
            # a bad input or a geometry outside the formula's validity: the reference finds
            # it and says what it is (and, should it find none, runs the step itself)
        controls, block = self._checked(inputs)
        old_rows, old_controls = self._inputs_rows.copy(), self._controls.copy()
        self._controls[:] = controls
        self._inputs_rows[:] = block
        self._out = None
        self._fresh = False
        try:
            self._prepare()
        except (ModelInputError, ModelValidityError):
            self._inputs_rows[:] = old_rows
            self._controls[:] = old_controls
            self._prepared = False
            raise
        self._integrate(n)

    def _kernel_step(self, controls: int, stations: int, n: int) -> bool:
        """The compiled step on the inputs at these addresses: True when it is done,
        False when the inputs are refused (the reference is to name the problem)."""
        k = self._kernel
        assert k is not None  # only called where the kernel is bound
        status = k.step(k.model_ptr, controls, stations, *k.own, n, *k.tail)
        if status == _OK:
            self._step += n
            self._prepared = False
            self._out = None
            self._fresh = True
            return True
        if status == _BLEW_UP:
            self._step += k.done.item(0)
            self._prepared = self._fresh = False
            self._out = None
            self._blew_up()
        return False

    def bind_inputs(self, controls: np.ndarray, stations: np.ndarray) -> None:
        """Read the inputs of advance_bound() from these arrays, which the caller updates
        in place (an FMU's storage): controls (4,) = (delta_h, delta_v, sigma, thrust),
        stations (6, K) in the order of STATION_FIELDS, both float64 and C-contiguous."""
        k = len(self.station_s)
        if (controls.shape != (len(_SCALAR_INPUTS),) or stations.shape != (6, k)
                or controls.dtype != np.float64 or stations.dtype != np.float64
                or not (controls.flags.c_contiguous and stations.flags.c_contiguous)):
            raise ValueError(f"bind_inputs: controls {controls.shape} and stations "
                             f"{stations.shape} must be C-contiguous float64 arrays of "
                             f"shapes (4,) and (6, {k})")
        self._bound = (controls, stations, native.pointer(controls), native.pointer(stations),
                       VehicleInputs.from_stations(0.0, 0.0, 0.0, stations))
        self._bound_duration = (math.nan, 0)

    def advance_bound(self, duration: float) -> None:
        """advance(duration, the inputs of bind_inputs()): the per-step path of an FMU,
        which builds no VehicleInputs and reads no attribute per step."""
        if self._bound is None:
            raise RuntimeError("VehicleModel.advance_bound: call bind_inputs() first")
        controls, _, controls_ptr, stations_ptr, inputs = self._bound
        last, n = self._bound_duration
        if duration != last:
            n = self._substeps(duration)
            self._bound_duration = (duration, n)
        if (self._kernel is not None and self._initialized
                and self._kernel_step(controls_ptr, stations_ptr, n)):
            return
        inputs.delta_h, inputs.delta_v, inputs.sigma, inputs.thrust = controls.tolist()
        self.advance(duration, inputs)

    def output_array(self) -> np.ndarray:
        """OUTPUT_VECTOR's values, then the K section immersions, then the number of
        wetted sections: with the compiled step its own output array (read it before the
        next call; do not write to it), else made by the reference."""
        k = self._kernel
        if k is not None and (self._fresh or self._refresh_kernel_outputs()):
            return k.out
        immersion, wetted = self.section_state()
        return np.concatenate([self.output_vector(), immersion, [wetted]])

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, np.ndarray]:
        """Everything that determines the future: state vector, step counter, start time,
        last inputs. set_state(get_state()) then advance() reproduces the run bit for bit."""
        return {
            "y": self._y.copy(),
            "step": np.array([self._step], dtype=np.int64),
            "t0": np.array([self._t0]),
            "controls": self._controls.copy(),
            "stations": self._inputs_rows.copy(),
            "initialized": np.array([self._initialized]),
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        try:
            y = np.asarray(state["y"], dtype=float)
            stations = np.asarray(state["stations"], dtype=float)
            controls = np.asarray(state["controls"], dtype=float)
            step = int(np.asarray(state["step"]).reshape(-1)[0])
            t0 = float(np.asarray(state["t0"]).reshape(-1)[0])
            initialized = bool(np.asarray(state["initialized"]).reshape(-1)[0])
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise ModelInputError(f"vehicle state is malformed: {exc!r}") from exc
        if y.shape != (13,) or stations.shape != self._inputs_rows.shape or controls.shape != (
                len(_SCALAR_INPUTS),):
            raise ModelInputError(
                f"vehicle state shapes y {y.shape}, stations {stations.shape}, controls "
                f"{controls.shape} do not match this model (13,), {self._inputs_rows.shape}, "
                f"({len(_SCALAR_INPUTS)},)")
        self._y[:] = y
        self._inputs_rows[:] = stations
        self._controls[:] = controls
        self._step = step
        self._t0 = t0
        self._initialized = initialized
        self._prepared = False
        self._fresh = False
        self._out = None

    # ------------------------------------------------------------------ inputs
    def _require_initialized(self) -> None:
        if not self._initialized:
            raise RuntimeError("VehicleModel: call initialize() first")

    def _substeps(self, duration: float) -> int:
        dt = self.params.dt
        try:
            d = float(duration)
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"duration = {duration!r} is not a number") from exc
        if not (math.isfinite(d) and d > 0.0):
            raise ModelInputError(f"duration = {duration!r} must be finite and > 0")
        n = round(d / dt)
        if n < 1 or abs(n * dt - d) > _DURATION_RTOL * d:
            raise ModelInputError(f"duration = {d!r} s is not a positive integer multiple of "
                                  f"the internal step dt = {dt!r} s")
        return n

    def _checked(self, inputs: VehicleInputs) -> tuple[tuple[float, ...], np.ndarray]:
        """The inputs as (controls, (6, K) station block), or ModelInputError."""
        dh, dv, sigma, thrust = (inputs.delta_h, inputs.delta_v, inputs.sigma, inputs.thrust)
        try:
            controls = (float(dh), float(dv), float(sigma), float(thrust))
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"delta_h, delta_v, sigma, thrust = {dh!r}, {dv!r}, "
                                  f"{sigma!r}, {thrust!r}: not all numbers") from exc
        if not math.isfinite(controls[0] + controls[1] + controls[2] + controls[3]):
            for name, v in zip(_SCALAR_INPUTS, controls, strict=True):
                if not math.isfinite(v):
                    raise ModelInputError(f"{name} = {v!r} is not finite")
        if controls[2] <= -1.0:
            raise ModelInputError(f"sigma = {controls[2]!r} must be > -1 (Cx = cx0 (1 + sigma) "
                                  "would not be a drag)")
        block = inputs.packed_stations()
        if block is None or block.shape != self._inputs_rows.shape:
            block = self._stack_stations(inputs)
        # one sum tells finite from not (overflow to inf only on absurd values, which the
        # slow path below then names)
        if not math.isfinite(float(block.sum())):
            self._name_non_finite(block)
        return controls, block

    def _stack_stations(self, inputs: VehicleInputs) -> np.ndarray:
        k = self.n_stations
        stage = self._stage
        for i, name in enumerate(STATION_FIELDS):
            a = getattr(inputs, name)
            if np.shape(a) != (k,):
                raise ModelInputError(f"{name} has shape {np.shape(a)}, expected ({k},): one "
                                      "value per station")
            stage[i] = a
        return stage

    def _name_non_finite(self, block: np.ndarray) -> None:
        for name, row in zip(STATION_FIELDS, block, strict=True):
            bad = np.flatnonzero(~np.isfinite(row))
            if bad.size:
                i = int(bad[0])
                raise ModelInputError(
                    f"{name}[{i + 1}] = {float(row[i])!r} (station s = "
                    f"{self.station_s[i]:.4f} m) is not finite")

    # ------------------------------------------------------------------ preparation
    def _prepare(self) -> None:
        """For the current inputs: the station geometry (docs/physics.md §7: eps, l_bc, h),
        its validity, the points where the planing force acts and the added-mass matrix;
        the cavitator normal and drag factor (§6)."""
        p = self.params
        t = self._table
        np.hypot(t[pl.T_OY], t[pl.T_OZ], out=t[pl.T_L])
        np.subtract(t[pl.T_R], t[pl.T_RB], out=t[pl.T_EPS])
        np.subtract(t[pl.T_L], t[pl.T_EPS], out=t[pl.T_H])
        if np.min(t[pl.T_EPS]) <= 0.0:
            self._check_validity()
        self._wet_mask = t[pl.T_H] > 0.0
        rows = t[pl.T_R:pl.T_AZ + 1]
        d1 = rows @ self._d1.T  # d/ds and d2/ds2 at the stations (body.gradient_matrices)
        d2 = rows @ self._d2.T
        if self._water_plane:
            # the water-plane gradients of the station-following inputs (docs/vehicle.md)
            t[pl.T_R_S:pl.T_OZ_S + 1] = d1[:4]
            t[pl.T_R_SS] = d2[0]
            np.subtract(t[pl.T_R_S], t[pl.T_RB_SLOPE], out=t[pl.T_EPS_S])
        wet = np.flatnonzero(self._wet_mask)
        points, cells = None, wet
        if self._quad is not None:
            found = self._quad.points(rows, d1, d2, self._water_plane)
            if found is not None:
                points, cells = found
                self._check_points(points, cells)
        elif p.planing_law == "logvinovich":
            if wet.size and wet[-1] == self.n_stations - 1:  # the transom wetted
                points, cells = t[:, -1:].copy(), wet[-1:]
        elif wet.size:
            points = t[:, wet]
        self._points = points
        self._cells = cells if points is not None else np.zeros(0, dtype=np.intp)
        self._mass4 = (pl.added_mass_matrix(points)
                       if points is not None and p.planing_law == "paryshev"
                       else np.zeros((4, 4)))
        # the accelerations solve M a = rhs with this matrix in every stage: inverted once
        self._mass6_inv = np.linalg.inv(mass_matrix(p.mass, self._inertia, self._mass4))
        dh, dv, sigma, thrust = self._controls.tolist()
        self._nc = forces.cavitator_normal(dh, dv)
        self._cx = forces.cavitator_drag_coefficient(p.cx0, sigma)
        self._thrust = thrust
        self._prepared = True

    def _check_points(self, tw: np.ndarray, cell: np.ndarray) -> None:
        bad = np.flatnonzero(tw[pl.T_EPS] <= 0.0)
        if bad.size:
            j = int(bad[0])
            i = int(cell[j])
            s = self.params.cg_s - float(tw[pl.T_X, j])
            raise ModelValidityError(
                f"section {i + 1} (station s = {self.station_s[i]:.4f} m), at s = {s:.4f} m: "
                f"cavity radius {tw[pl.T_R, j]:.5g} m <= body radius {tw[pl.T_RB, j]:.5g} m "
                f"where the body is wetted (interpolated between the stations); the planing "
                f"formula needs the body inside the cavity, R_cav > R_body")

    def _check_validity(self) -> None:
        t = self._table
        if np.any(t[pl.T_R] < 0.0):
            i = int(np.flatnonzero(t[pl.T_R] < 0.0)[0])
            raise ModelInputError(f"station_radius[{i + 1}] = {float(t[pl.T_R, i])!r} (station s = "
                                  f"{self.station_s[i]:.4f} m) must be >= 0")
        bad = np.flatnonzero((t[pl.T_EPS] <= 0.0) & (t[pl.T_H] > 0.0))
        if bad.size:
            i = int(bad[0])
            raise ModelValidityError(
                f"station {i + 1} (s = {self.station_s[i]:.4f} m): cavity radius "
                f"{t[pl.T_R, i]:.5g} m <= body radius {t[pl.T_RB, i]:.5g} m (immersion "
                f"h = {t[pl.T_H, i]:.5g} m); the planing formula needs the body inside the "
                f"cavity, R_cav > R_body ({bad.size} station(s) affected)")

    # ------------------------------------------------------------------ dynamics
    def _loads(self, y: np.ndarray) -> dict[str, Any]:
        """The loads at state y for the prepared inputs, and the accelerations they give:
        the right-hand side of the equations of motion (docs/physics.md §6-8)."""
        p = self.params
        v, q, w = y[VEL], y[QUAT], y[OMEGA]
        r = quat_to_rotation(q)
        gravity = forces.gravity_body(p.mass, p.gravity, r)  # Eq. 5
        v_c = forces.point_velocity(v, w, self._xc)  # Eq. 7
        f_c = forces.cavitator_force(v_c, self._nc, self._cx, p.rho, self._sn)  # Eqs. 8-10
        m_c = forces.axis_point_moment(self._xc, f_c)  # Eq. 11
        # thrust along the axis: cancels the cavitator's axial force, or the input value
        thrust = -float(f_c[0]) if p.thrust_mode == "cancel_drag" else self._thrust
        force = gravity + f_c + np.array([thrust, 0.0, 0.0])
        rhs = newton_euler_rhs(p.mass, self._inertia, v, w, force, m_c)  # Eqs. 16-17
        planing = np.zeros(4)  # (F_y, F_z, M_y, M_z) of the planing, explicit part
        tw = self._points
        if tw is not None:
            # no planing force is axial, so dv_x/dt comes first; the force depends on it
            # where the wall slopes (dV_R/dt)
            acc = np.array([rhs[0] / p.mass, 0.0, 0.0])
            if p.planing_law == "paryshev":
                f, _, _ = pl.point_forces(tw, v, w, acc, np.zeros(3), self._water_plane)
            else:
                f, _, _ = pl.logvinovich_point_forces(tw, p.rho, v, w)
            planing = pl.generalized_force(tw[pl.T_X], f)
            rhs[_PLANE] += planing
        acc6 = self._mass6_inv @ rhs
        # the planing load with its added-mass reaction -M_a a (docs/physics.md §8)
        planing_total = planing - self._mass4 @ acc6[_PLANE]
        return {"rotation": r, "gravity": gravity, "v_c": v_c, "f_c": f_c, "m_c": m_c,
                "thrust": thrust, "planing": planing_total, "acc": acc6}

    def _derivative(self, y: np.ndarray) -> np.ndarray:
        """dy/dt (13, state order) at y for the prepared inputs."""
        loads = self._loads(y)
        d = np.empty(N_STATE)
        d[0:3] = loads["rotation"] @ y[VEL]  # dp/dt = R v
        d[VEL] = loads["acc"][:3]
        d[QUAT] = quat_rate(y[QUAT], y[OMEGA])  # dq/dt = q (x) (0, w) / 2
        d[OMEGA] = loads["acc"][3:]
        return d

    def _integrate(self, n: int) -> None:
        """n RK4 steps of dt, the quaternion renormalised after each (docs/physics.md §8)."""
        h = self.params.dt
        y = self._y.copy()
        for _ in range(n):
            with np.errstate(over="ignore", invalid="ignore"):
                stepped = rk4_step(self._derivative, y, h)
            try:
                y = normalized_quaternion(stepped)
            except ValueError:
                self._y[:] = y
                self._blew_up()
            self._step += 1
        self._y[:] = y

    def _blew_up(self) -> None:
        h = self.params.dt
        raise ModelValidityError(
            f"integration blew up at t = {self._t0 + (self._step + 1) * h:.6g} s "
            f"(step {self._step + 1}): the state became non-finite; the last finite "
            f"state, at t = {self.time:.6g} s, is kept")

    def _reference(self) -> None:
        """Make the reference's preparation hold for the last inputs (the compiled step
        does not keep it)."""
        self._require_initialized()
        if not self._prepared:
            self._prepare()

    def state_derivative(self) -> np.ndarray:
        """dy/dt at the current state and the last inputs, in state order (13: position of
        the centre of mass (launch), body velocity, quaternion, body angular velocity), by
        the reference's right-hand side, without advancing. With set_state() and
        evaluate() this is the vector field a trim or a linearisation needs."""
        self._reference()
        return self._derivative(self._y)

    # ------------------------------------------------------------------ outputs
    def output_vector(self) -> list[float]:
        """The scalar outputs in the order of OUTPUT_VECTOR, as floats: the same numbers as
        outputs() (from the compiled step when it ran), without building it (the FMU's
        per-step path)."""
        k = self._kernel
        if k is None or not (self._fresh or self._refresh_kernel_outputs()):
            out = self._outputs()
            y = self._y
            state = {"position": y[0:3], "velocity_body": y[VEL], "omega": y[OMEGA],
                     "depth": -y.item(1), "depth_rate": -out["velocity_launch"].item(1)}
            return [float((out[key] if key in out else state[key]) if i is None
                          else (out[key] if key in out else state[key])[i])
                    for key, i in OUTPUT_VECTOR]
        return k.out[:k.n_out].tolist()

    def _refresh_kernel_outputs(self) -> bool:
        """The compiled outputs at the current state and last inputs (after set_state, or
        a step the reference took): True, or False when the compiled step refuses the
        inputs (that the reference took), and the reference's outputs are to be used."""
        self._require_initialized()
        k = self._kernel
        assert k is not None  # only called where the kernel is bound
        if k.step(k.model_ptr, k.own[0], k.own[1], *k.own, 0, *k.tail) != _OK:
            return False
        self._fresh = True
        return True

    def section_state(self) -> tuple[np.ndarray, int]:
        """(section_immersion, wetted_sections) for the last inputs (read-only array)."""
        self._require_initialized()
        k = self._kernel
        if k is not None and (self._fresh or self._refresh_kernel_outputs()):
            immersion = k.out[k.n_out:k.n_out + self.n_stations].copy()
            wetted = int(k.out[k.n_out + self.n_stations])
        else:
            self._reference()
            immersion = np.where(self._wet_mask, self._table[pl.T_H], 0.0)
            wetted = int(np.count_nonzero(self._wet_mask))
        immersion.flags.writeable = False
        return immersion, wetted

    def _outputs(self) -> dict[str, Any]:
        """Outputs at the current state and last inputs, by the reference (the per-section
        outputs, a second evaluation of the planing formulas, only when asked for)."""
        if self._out is not None:
            return self._out
        self._reference()
        p = self.params
        y = self._y
        v = y[VEL]
        loads = self._loads(y)
        r = loads["rotation"]
        acc = loads["acc"]
        fp, mp = np.zeros(3), np.zeros(3)
        if self._points is not None:
            fp[1:], mp[1:] = loads["planing"][:2], loads["planing"][2:]
        thrust = np.array([loads["thrust"], 0.0, 0.0])
        g_b = loads["gravity"]
        # Eq. 6 about the geometric centre f, r_gf = [x_g - x_f, 0, 0] = [gc_s - cg_s, 0, 0]
        arm = p.gc_s - p.cg_s
        speed = float(np.sqrt(v @ v))
        immersion = np.where(self._wet_mask, self._table[pl.T_H], 0.0)
        t = self._table
        self._out = {
            "rotation": r,
            "attitude": np.array(euler_from_rotation(r)),
            "velocity_launch": r @ v,
            "acceleration": acc[:3].copy(),
            "angular_acceleration": acc[3:].copy(),
            "alpha": math.atan2(-float(v[1]), float(v[0])),
            "beta": math.asin(max(-1.0, min(1.0, float(v[2]) / speed))) if speed > 0.0
            else 0.0,
            "speed": speed,
            "cavitator_position": y[0:3] + r[:, 0] * self._xc,
            "cavitator_velocity": r @ loads["v_c"],
            "cavitator_force": loads["f_c"],
            "cavitator_moment": loads["m_c"],
            "gravity_force": g_b,
            "gravity_moment_gc": forces.gravity_moment(np.array([arm, 0.0, 0.0]), g_b),
            "thrust": loads["thrust"],
            "planing_force": fp,
            "planing_moment": mp,
            "section_immersion": immersion,
            "total_force": g_b + loads["f_c"] + thrust + fp,
            "total_moment": loads["m_c"] + mp,
            "wetted_sections": int(np.count_nonzero(self._wet_mask)),
            "wetted_length": self._wetted_length(),
            # l_bc >= R_cav + R_body: the section is wholly outside the cavity, where the
            # planing formulas are extrapolated (not an error: the paper runs through it)
            "outside_sections": int(np.count_nonzero(t[pl.T_L] >= t[pl.T_R] + t[pl.T_RB])),
        }
        return self._out

    def _wetted_length(self) -> float:
        """Length of the afterbody in contact with the cavity wall, m: the quadrature
        weights of the wetted points (exact integration), or the lengths of the sections
        whose station is wetted (midpoint rule and the Logvinovich law)."""
        if self._quad is not None:
            tw = self._points
            if tw is None:
                return 0.0
            return float(np.sum(tw[pl.T_RHO_AREA] / (self.params.rho * math.pi
                                                     * tw[pl.T_RB] ** 2)))
        return float(np.sum(self.params.section_lengths()[self._wet_mask]))

    def _section_outputs(self) -> dict[str, Any]:
        out = self._outputs()
        if "section_force_y" in out:
            return out
        k = self.n_stations
        sec = np.zeros((2, k))
        mom = np.zeros((2, k))
        v_n = np.zeros(k)
        v_r = np.zeros(k)
        tw = self._points
        if tw is not None:
            p = self.params
            y = self._y
            v, w = y[VEL], y[OMEGA]
            acc, dw = out["acceleration"], out["angular_acceleration"]
            wet = np.flatnonzero(self._wet_mask)
            if p.planing_law == "logvinovich":
                wet = wet[-1:]
            # the points' forces at the current accelerations (so with the added-mass
            # reaction), summed per section; V_n, V_R at the wetted stations
            if p.planing_law == "paryshev":
                f, vn_p, vr_p = pl.point_forces(tw, v, w, acc, dw, self._water_plane)
            else:
                f, vn_p, vr_p = pl.logvinovich_point_forces(tw, p.rho, v, w)
            cell = self._cells
            x = tw[pl.T_X]
            sec[0] = np.bincount(cell, f[0], k)
            sec[1] = np.bincount(cell, f[1], k)
            mom[0] = np.bincount(cell, -x * f[1], k)
            mom[1] = np.bincount(cell, x * f[0], k)
            if self._quad is None:
                v_n[cell], v_r[cell] = vn_p, vr_p
            elif wet.size:
                _, v_n[wet], v_r[wet] = pl.point_forces(self._table[:, wet], v, w, acc, dw,
                                                        self._water_plane)
        out.update(section_force_y=sec[0], section_force_z=sec[1], section_moment_y=mom[0],
                   section_moment_z=mom[1], section_normal_velocity=v_n,
                   section_radial_velocity=v_r)
        return out

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        return self._t0 + self._step * self.params.dt

    @property
    def position(self) -> np.ndarray:
        return self._y[0:3].copy()

    @property
    def depth(self) -> float:
        return -float(self._y[1])

    @property
    def quaternion(self) -> np.ndarray:
        return self._y[6:10].copy()

    @property
    def velocity_body(self) -> np.ndarray:
        return self._y[3:6].copy()

    @property
    def omega(self) -> np.ndarray:
        return self._y[10:13].copy()

    @property
    def rotation(self) -> np.ndarray:
        """R_LB (3, 3): body to launch frame."""
        return self._get("rotation")

    @property
    def attitude(self) -> np.ndarray:
        """(phi, theta, psi), rad, y-z-x sequence; theta in [-pi/2, pi/2]."""
        return self._get("attitude")

    @property
    def velocity_launch(self) -> np.ndarray:
        """Velocity of the centre of mass, launch frame, m/s."""
        return self._get("velocity_launch")

    @property
    def acceleration(self) -> np.ndarray:
        """d/dt of the body-frame velocity components, m/s^2."""
        return self._get("acceleration")

    @property
    def angular_acceleration(self) -> np.ndarray:
        """d(omega)/dt, body frame, rad/s^2."""
        return self._get("angular_acceleration")

    @property
    def alpha(self) -> float:
        """Angle of attack atan2(-v_y, v_x), rad."""
        return self._get("alpha")

    @property
    def beta(self) -> float:
        """Sideslip asin(v_z / |v|), rad."""
        return self._get("beta")

    @property
    def speed(self) -> float:
        """|v|, m/s."""
        return self._get("speed")

    @property
    def cavitator_position(self) -> np.ndarray:
        """Cavitator centre, launch frame, m."""
        return self._get("cavitator_position")

    @property
    def cavitator_velocity(self) -> np.ndarray:
        """Cavitator-centre velocity, launch frame, m/s."""
        return self._get("cavitator_velocity")

    @property
    def cavitator_force(self) -> np.ndarray:
        """Force on the cavitator, body frame, N."""
        return self._get("cavitator_force")

    @property
    def cavitator_moment(self) -> np.ndarray:
        """Its moment about the centre of mass, body frame, N m."""
        return self._get("cavitator_moment")

    @property
    def gravity_force(self) -> np.ndarray:
        """Weight, body frame, N."""
        return self._get("gravity_force")

    @property
    def gravity_moment_gc(self) -> np.ndarray:
        """Moment of the weight about the geometric centre (paper Eq. 6), N m. Diagnostic only:
        the equations are written about the centre of mass, where it vanishes."""
        return self._get("gravity_moment_gc")

    @property
    def thrust(self) -> float:
        """Axial thrust, N (minus the cavitator's axial force in cancel_drag)."""
        return self._get("thrust")

    @property
    def planing_force(self) -> np.ndarray:
        """Sum of the section forces, body frame, N."""
        return self._get("planing_force")

    @property
    def planing_moment(self) -> np.ndarray:
        """Their moment about the centre of mass, body frame, N m."""
        return self._get("planing_moment")

    @property
    def section_immersion(self) -> np.ndarray:
        """Immersion depth h per station (K,), 0 where dry, m."""
        return self._get("section_immersion")

    @property
    def section_force_y(self) -> np.ndarray:
        """Planing force per section, body y (K,), N."""
        return self._get("section_force_y")

    @property
    def section_force_z(self) -> np.ndarray:
        """Planing force per section, body z (K,), N."""
        return self._get("section_force_z")

    @property
    def section_moment_y(self) -> np.ndarray:
        """Moment of each section's planing force about the centre of mass, body y (K,),
        N m (with the exact integration the force is spread over the section's wetted
        part, so this is not x_i times section_force_z)."""
        return self._get("section_moment_y")

    @property
    def section_moment_z(self) -> np.ndarray:
        """As section_moment_y, body z (K,), N m."""
        return self._get("section_moment_z")

    @property
    def section_normal_velocity(self) -> np.ndarray:
        """V_n = d l_bc/dt in the active planing frame, per loaded section (K,), m/s."""
        return self._get("section_normal_velocity")

    @property
    def section_radial_velocity(self) -> np.ndarray:
        """V_R = -d eps/dt in the active planing frame, per loaded section (K,), m/s."""
        return self._get("section_radial_velocity")

    @property
    def total_force(self) -> np.ndarray:
        """All external forces, body frame, N."""
        return self._get("total_force")

    @property
    def total_moment(self) -> np.ndarray:
        """All external moments about the centre of mass, N m."""
        return self._get("total_moment")

    @property
    def wetted_sections(self) -> int:
        """Number of stations with h > 0."""
        return self._get("wetted_sections")

    @property
    def wetted_length(self) -> float:
        """Length of the afterbody touching the cavity wall, m (see _wetted_length)."""
        return self._get("wetted_length")

    @property
    def outside_sections(self) -> int:
        """Number of stations wholly outside the cavity (l_bc >= R_cav + R_body), where the
        planing formulas are extrapolated."""
        return self._get("outside_sections")

    def _get(self, name: str) -> Any:
        out = self._outputs()
        value = out[name] if name in out else self._section_outputs()[name]
        return value.copy() if isinstance(value, np.ndarray) else value

    def outputs(self, sections: bool = True) -> dict[str, Any]:
        """All outputs, by name (copies). sections=False leaves out the per-section forces
        and plane velocities, which cost a second evaluation of the planing formulas."""
        src = self._section_outputs() if sections else self._outputs()
        out = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in src.items()}
        out.update(time=self.time, position=self.position, depth=self.depth,
                   velocity_body=self.velocity_body, omega=self.omega,
                   quaternion=self.quaternion)
        return out



OUTPUT_VECTOR: tuple[tuple[str, int | None], ...] = (
    *((key, i) for key in ("position", "velocity_body", "velocity_launch", "omega",
                           "cavitator_position", "cavitator_velocity", "cavitator_force",
                           "planing_force", "planing_moment", "gravity_force", "total_force",
                           "total_moment", "attitude") for i in range(3)),
    ("alpha", None), ("beta", None), ("speed", None), ("thrust", None), ("depth", None),
    ("depth_rate", None))
"""What VehicleModel.output_vector() holds: (key of outputs(), component) in order;
depth_rate is minus the y component of velocity_launch (the rate of depth)."""

OUTPUTS: tuple[str, ...] = (
    "rotation",
    "attitude",
    "velocity_launch",
    "acceleration",
    "angular_acceleration",
    "alpha",
    "beta",
    "speed",
    "cavitator_position",
    "cavitator_velocity",
    "cavitator_force",
    "cavitator_moment",
    "gravity_force",
    "gravity_moment_gc",
    "thrust",
    "planing_force",
    "planing_moment",
    "section_immersion",
    "section_force_y",
    "section_force_z",
    "section_moment_y",
    "section_moment_z",
    "section_normal_velocity",
    "section_radial_velocity",
    "total_force",
    "total_moment",
    "wetted_sections",
    "wetted_length",
    "outside_sections",
)
"""Names of the derived outputs (evaluated at the current state and the last inputs)."""
