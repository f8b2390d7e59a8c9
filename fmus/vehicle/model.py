"""6-DOF model of the supercavitating vehicle (paper Section 2.2), plain numpy.

Loads: weight (Eqs. 5-6), cavitator (Eqs. 7-10), planing of the wetted afterbody sections
(Eqs. 12-15, Paryshev, or the steady Logvinovich law), optional axial thrust. Equations of
motion about the centre of mass (Eqs. 16-17), quaternion attitude, fixed-step RK4.

advance(duration, inputs) holds the inputs over `duration` (an integer number of internal
steps dt). The cavity geometry enters only through the inputs, so within one advance the
planing coefficients are fixed: they are computed once (ParyshevForm.prepare) and every
RK4 stage evaluates a quadratic form. Outputs are computed on demand from the current state
and the last inputs, by the readable reference functions (forces.py, planing.py).

Frames, signs and names: docs/conventions.md; equations and choices: docs/vehicle.md.
"""

from __future__ import annotations

import ctypes
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..common import blas, native
from ..common.errors import ModelInputError, ModelValidityError
from ..common.state_copy import CopiedByState
from . import forces
from . import planing as pl
from .attitude import quat_from_euler
from .body import gradient_matrices, profile_radius, profile_slope
from .params import STATION_FIELDS, VehicleInputs, VehicleParams
from .rigid_body import inverse4

_DURATION_RTOL = 1e-9
_SCALAR_INPUTS = ("delta_h", "delta_v", "sigma", "thrust")

KERNEL_NAME = "vehicle"
KERNEL_SOURCES = Path(__file__).resolve().parent / "csrc"
# csrc/dynamics.c's constants: _rhs_constants (29), the step, the form and its
# coefficients, the outputs' own
_RK4_CONSTANTS = 68
_RK4_STEP = slice(29, 33)  # h, h / 2, h / 6, form (0 none, 1 Paryshev, 2 Logvinovich)
_RK4_PARYSHEV = slice(33, 53)  # conv (8), k_vx (4), k_vx2 (4), ax (4)
_RK4_LOGVINOVICH = slice(53, 61)  # x, cy, sy, c0, c1, r0, r1, coef
_RK4_OUTPUTS = slice(61, 68)  # Cx, rho, cavitator area, -m g, jx, jy, jz
_PACK_CONSTANTS = struct.Struct(f"={_RK4_CONSTANTS}d")
_NO_PARYSHEV = (0.0,) * (_RK4_PARYSHEV.stop - _RK4_PARYSHEV.start)
_NO_LOGVINOVICH = (0.0,) * (_RK4_LOGVINOVICH.stop - _RK4_LOGVINOVICH.start)
_NO_FORM = _NO_PARYSHEV + _NO_LOGVINOVICH


@dataclass
class _Kernel:
    """The compiled kernel of one model: its functions, the arrays they read and write,
    and their arguments (addresses taken once)."""

    rk4: Callable[..., int]
    outputs: Callable[..., None]
    work: np.ndarray
    state: np.ndarray
    out: np.ndarray
    consts: np.ndarray
    done: np.ndarray
    rk4_args: tuple
    output_args: tuple


class VehicleModel(CopiedByState):
    """Vehicle dynamics; see the module docstring. Call initialize() before advance()."""

    def __init__(self, params: VehicleParams | None = None, kernels: str = "auto") -> None:
        """kernels: "auto" integrates with the compiled RK4 of csrc/ when it can be had
        (the same numbers as the Python kernel, bit for bit; fmus/common/native.py),
        "numpy" never, "compiled" requires it."""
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
        x = p.cg_s - s
        table = np.zeros((pl.N_TABLE_ROWS, k))
        table[pl.T_X] = x
        table[pl.T_RHO_AREA] = p.rho * math.pi * rb**2 * p.section_lengths()
        table[pl.T_RB] = rb
        table[pl.T_RB_SLOPE] = slope
        table[pl.T_SIGMA_B] = 2.0 * slope / rb
        self._table = table
        self._inputs_rows = table[pl.T_R:pl.T_AZ + 1]  # the six station inputs, in order
        self._stage = np.empty_like(self._inputs_rows)
        self._cone = bool(np.any(slope != 0.0))
        self._water_plane = p.planing_frame == "water_plane"
        # the continuous law's quadrature over the wetted length (None: sections' midpoints)
        self._quad: pl.WettedQuadrature | None = None
        if p.planing_law == "paryshev" and p.planing_integration == "exact":
            self._quad = pl.WettedQuadrature(s, p.section_lengths(), ks, kr, p.rho, p.cg_s,
                                             p.planing_subsections)
            self._cone = self._cone or self._quad.cone
        self._points: tuple[np.ndarray, np.ndarray] | None = None
        d1, d2 = gradient_matrices(s)
        self._d1t = np.ascontiguousarray(d1.T)
        self._d2t = np.ascontiguousarray(d2.T)
        self._xc = p.cg_s - p.cavitator_s
        self._sn = math.pi * p.cavitator_diameter**2 / 4.0
        self._jx, self._jy, self._jz = (float(j) for j in p.inertia)
        self._controls = np.zeros(len(_SCALAR_INPUTS))
        self._y = np.zeros(13)
        self._step = 0
        self._t0 = p.initial_time
        self._initialized = False
        self._prepared = False
        self._out: dict[str, Any] | None = None
        self._sections: tuple[np.ndarray, int] | None = None
        self._wet_mask = np.zeros(k, dtype=bool)
        self._wet = np.zeros(0, dtype=np.intp)
        self._f: Callable[..., tuple[float, ...]] | None = None
        self._form: pl.ParyshevForm | pl.LogvinovichForm | None = None
        self._paryshev = pl.ParyshevForm(x)
        self._rk4 = self._bind_kernel(kernels)

    @property
    def kernels(self) -> str:
        """"compiled" or "numpy": which code integrates this model."""
        return "compiled" if self._rk4 is not None else "numpy"

    def _bind_kernel(self, kernels: str) -> tuple | None:
        lib = native.library(KERNEL_NAME, KERNEL_SOURCES, kernels)
        found = blas.numpy_blas() if lib is not None else None
        if found is None:
            if lib is not None:
                native.refuse(KERNEL_NAME, "the vehicle's compiled kernel needs numpy's BLAS "
                              "dgemv and ddot (to round the products as numpy does), which "
                              "were not found", kernels)
            return None
        gemv, ddot, int_size = found
        # function objects of this model's own that keep the GIL (see the cavity's)
        p = ctypes.c_void_p
        rk4 = ctypes.PYFUNCTYPE(ctypes.c_int, p, ctypes.c_int64, p, p, p, ctypes.c_int64,
                                p)(("vehicle_rk4", lib))
        outputs = ctypes.PYFUNCTYPE(None, p, p, p, p, ctypes.c_int64, p, p)(
            ("vehicle_outputs", lib))
        for name, want in (("vehicle_rk4_layout", _RK4_CONSTANTS),
                           ("vehicle_outputs_size", len(OUTPUT_VECTOR))):
            size = lib[name]
            size.argtypes, size.restype = (), ctypes.c_int64
            if size() != want:
                raise RuntimeError("csrc/dynamics.c and model.py disagree on a layout")
        ptr = native.pointer
        work, state, out = np.zeros(13), np.zeros(13), np.zeros(len(OUTPUT_VECTOR))
        consts = np.zeros(_RK4_CONSTANTS)
        done = np.zeros(1, dtype=np.int64)
        common = (ptr(consts), ptr(self._paryshev.q), gemv, int_size)
        return _Kernel(rk4, outputs, work, state, out, consts, done,
                       (ptr(work), *common, ptr(done)), (ptr(state), *common, ddot, ptr(out)))

    def _pack_kernel(self) -> None:
        """The compiled kernel's constants for the frozen coefficients (after _prepare),
        written with one struct.pack_into (a numpy assignment per group costs more)."""
        p = self.params
        h = p.dt
        form = self._form
        if form is None:
            kind, coefficients = 0.0, _NO_FORM
        elif form is self._paryshev:
            (c0, c1), (c2, c3), (c4, c5), (c6, c7) = form.conv
            kind, coefficients = 1.0, (c0, c1, c2, c3, c4, c5, c6, c7, *form.k_vx,
                                       *form.k_vx2, *form.ax, *_NO_LOGVINOVICH)
        else:
            kind, coefficients = 2.0, (*_NO_PARYSHEV, form.x, form.cy, form.sy, form.c0,
                                       form.c1, form.r0, form.r1, form.coef)
        _PACK_CONSTANTS.pack_into(
            self._rk4.consts, 0, *self._rhs_constants(), h, 0.5 * h, h / 6.0, kind,
            *coefficients, forces.cavitator_drag_coefficient(p.cx0, self._controls.item(2)),
            p.rho, self._sn, -p.mass * p.gravity, self._jx, self._jy, self._jz)

    # ------------------------------------------------------------------ lifecycle
    def initialize(self, inputs: VehicleInputs | None = None) -> None:
        """Reset the state to the initial conditions and take the inputs (default: a dry
        cavity, VehicleInputs.no_contact)."""
        p = self.params
        y = np.empty(13)
        y[0:3] = p.initial_position
        y[3:6] = p.initial_velocity
        y[6:10] = quat_from_euler(*p.initial_attitude)
        y[10:13] = p.initial_omega
        self._y = y
        self._step = 0
        self._t0 = float(p.initial_time)
        self._initialized = True
        self._out = None
        try:
            self._take(inputs if inputs is not None else VehicleInputs.no_contact(p))
        except (ModelInputError, ModelValidityError):
            self._initialized = False
            raise

    def evaluate(self, inputs: VehicleInputs) -> None:
        """Take new inputs without advancing time (the outputs then reflect them)."""
        self._require_initialized()
        self._take(inputs)

    def advance(self, duration: float, inputs: VehicleInputs) -> None:
        """Integrate over `duration` (a positive integer multiple of dt) with inputs held.

        A bad input or a geometry outside the planing formula's validity raises before the
        model changes (ModelInputError, ModelValidityError); a blow-up keeps the last finite
        state and raises ModelValidityError."""
        self._require_initialized()
        n = self._substeps(duration)
        self._take(inputs)
        self._integrate(n)

    def _take(self, inputs: VehicleInputs) -> None:
        """Check, load and freeze new inputs; on error leave the previous ones in place.
        Inputs equal to the last ones keep the frozen coefficients (they would come out
        bit-identical), unless a sloping section makes them depend on the state."""
        controls, block = self._checked(inputs)
        if (self._prepared and not self._cone and controls == tuple(self._controls.tolist())
                and np.array_equal(block, self._inputs_rows)):
            return
        old_rows, old_controls = self._inputs_rows.copy(), self._controls.copy()
        self._controls[:] = controls
        self._inputs_rows[:] = block
        self._out = None
        try:
            self._prepare()
        except (ModelInputError, ModelValidityError):
            self._inputs_rows[:] = old_rows
            self._controls[:] = old_controls
            self._prepared = False
            raise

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
        self._y = y.copy()
        self._inputs_rows[:] = stations
        self._controls[:] = controls
        self._step = step
        self._t0 = t0
        self._initialized = initialized
        self._prepared = False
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
        """Freeze the loads' coefficients for the current inputs (and, for the body-area
        growth of sloping sections only, the current vx)."""
        p = self.params
        self._sections = None
        dh, dv, sigma, thrust = self._controls.tolist()
        ch = math.cos(dh)
        self._nc = (ch * math.cos(dv), -math.sin(dh), ch * math.sin(dv))
        self._nc_array = np.array(self._nc)
        self._kc = forces.cavitator_drag_coefficient(p.cx0, sigma) * 0.5 * p.rho * self._sn
        self._thrust = thrust
        self._vx0 = self._y.item(3)
        t = self._table
        np.hypot(t[pl.T_OY], t[pl.T_OZ], t[pl.T_L])
        np.subtract(t[pl.T_R], t[pl.T_RB], t[pl.T_EPS])
        np.subtract(t[pl.T_L], t[pl.T_EPS], t[pl.T_H])
        if np.minimum.reduce(t[pl.T_EPS]) <= 0.0:
            self._check_validity()
        self._wet_mask = t[pl.T_H] > 0.0
        wet = self._wet_mask.nonzero()[0]
        self._wet = wet
        form: pl.ParyshevForm | pl.LogvinovichForm | None = None
        self._points = None
        if self._quad is not None:
            form = self._prepare_exact()
        elif wet.size:
            if self._water_plane:
                # gradients along s turn the station-following rates into rates in the
                # water plane (docs/vehicle.md)
                np.matmul(t[pl.T_R:pl.T_OZ + 1], self._d1t, out=t[pl.T_R_S:pl.T_OZ_S + 1])
                np.matmul(t[pl.T_R], self._d2t, out=t[pl.T_R_SS])
                np.subtract(t[pl.T_R_S], t[pl.T_RB_SLOPE], out=t[pl.T_EPS_S])
            if p.planing_law == "paryshev":
                form = self._paryshev
                form.prepare(t[:, wet], wet, self._cone, self._water_plane, self._vx0)
            elif wet[-1] == self.n_stations - 1:
                form = pl.LogvinovichForm()
                c = t[:, -1].tolist()
                form.prepare(c[pl.T_X], p.rho, c[pl.T_RB], c[pl.T_EPS], c[pl.T_H],
                             (-c[pl.T_OY] / c[pl.T_L], -c[pl.T_OZ] / c[pl.T_L]),
                             (c[pl.T_AY], c[pl.T_AZ]), (c[pl.T_OY_S], c[pl.T_OZ_S]),
                             c[pl.T_RD], c[pl.T_EPS_S])
        self._form = form
        m, jy, jz = p.mass, self._jy, self._jz
        if form is None:
            self._minv = ((1.0 / m, 0.0, 0.0, 0.0), (0.0, 1.0 / m, 0.0, 0.0),
                          (0.0, 0.0, 1.0 / jy, 0.0), (0.0, 0.0, 0.0, 1.0 / jz))
        else:
            a = form.mass4
            self._minv = inverse4((
                (a[0][0] + m, a[0][1], a[0][2], a[0][3]),
                (a[1][0], a[1][1] + m, a[1][2], a[1][3]),
                (a[2][0], a[2][1], a[2][2] + jy, a[2][3]),
                (a[3][0], a[3][1], a[3][2], a[3][3] + jz)))
        if self._rk4 is None:
            self._f = self._rhs()  # the kernel of these coefficients, until the next
        else:
            self._f = None  # made when outputs() asks for it: the steps run compiled
            self._pack_kernel()
        self._prepared = True

    def _prepare_exact(self) -> pl.ParyshevForm | None:
        """The continuous law: Paryshev's force integrated over the wetted length
        (planing.WettedQuadrature), prepared as the same quadratic form."""
        t = self._table
        rows = t[pl.T_R:pl.T_AZ + 1]
        d1 = rows @ self._d1t
        d2 = rows @ self._d2t
        if self._water_plane:
            # the stations' own water-plane rates, for the per-section outputs
            t[pl.T_R_S:pl.T_OZ_S + 1] = d1[:4]
            t[pl.T_R_SS] = d2[0]
            np.subtract(t[pl.T_R_S], t[pl.T_RB_SLOPE], out=t[pl.T_EPS_S])
        points = self._quad.points(rows, d1, d2, self._water_plane)
        if points is None:
            return None
        tw, cell = points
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
        self._points = points
        self._paryshev.prepare(tw, None, self._cone, self._water_plane, self._vx0)
        return self._paryshev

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

    # ------------------------------------------------------------------ integration
    def _rhs_constants(self) -> tuple[float, ...]:
        """The frozen coefficients of the kernel, in the order of _RK4_CONSTANTS up to the
        inverse mass matrix (the Python closure and the compiled kernel take them from
        here)."""
        p = self.params
        m = p.mass
        jx, jy, jz = self._jx, self._jy, self._jz
        (a00, a01, a02, a03), (a10, a11, a12, a13), (a20, a21, a22, a23), (
            a30, a31, a32, a33) = self._minv
        ncx, ncy, ncz = self._nc
        return (m, 1.0 / m, m * p.gravity, (jz - jy) / jx, jx - jz, jy - jx, self._xc,
                ncx, ncy, ncz, self._kc, float(p.thrust_mode == "cancel_drag"), self._thrust,
                a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33)

    def _rhs(self) -> Callable[..., tuple[float, ...]]:
        """dy/dt as a closure over the frozen coefficients, on Python floats.

        Arguments: body velocity, quaternion, body angular velocity (the position does
        not enter); returns the 13 derivatives in state order.
        """
        (m, im, mg, cjx, cjy, cjz, xc, ncx, ncy, ncz, kc, cancel, thrust,
         a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23,
         a30, a31, a32, a33) = self._rhs_constants()
        # thrust along the axis: cancels the cavitator's axial force, or the input value
        cancel = cancel != 0.0
        planing = self._form.force if self._form is not None else None
        sqrt = math.sqrt

        def rhs(vx: float, vy: float, vz: float, q0: float, q1: float, q2: float, q3: float,
                wx: float, wy: float, wz: float) -> tuple[float, ...]:
            # R_LB from the quaternion (homogeneous form)
            r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
            r01 = 2.0 * (q1 * q2 - q0 * q3)
            r02 = 2.0 * (q1 * q3 + q0 * q2)
            r10 = 2.0 * (q1 * q2 + q0 * q3)
            r11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
            r12 = 2.0 * (q2 * q3 - q0 * q1)
            r20 = 2.0 * (q1 * q3 - q0 * q2)
            r21 = 2.0 * (q2 * q3 + q0 * q1)
            r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
            # cavitator (Eqs. 7-10)
            vcy = vy + wz * xc
            vcz = vz - wy * xc
            fc = -kc * (vx * ncx + vcy * ncy + vcz * ncz) * sqrt(vx * vx + vcy * vcy + vcz * vcz)
            fcy = fc * ncy
            fcz = fc * ncz
            # the axial equation first: no planing force is axial, but on sloping walls its
            # added mass reacts to dvx
            fx = -mg * r10 + (thrust + fc * ncx if not cancel else 0.0)
            dvx = fx * im - (wy * vz - wz * vy)
            by = -mg * r11 + fcy - m * (wz * vx - wx * vz)
            bz = -mg * r12 + fcz - m * (wx * vy - wy * vx)
            bmy = -xc * fcz - cjy * wz * wx
            bmz = xc * fcy - cjz * wx * wy
            if planing is not None:
                fy, fz, my, mz = planing(vx, vy, vz, wy, wz, dvx)
                by += fy
                bz += fz
                bmy += my
                bmz += mz
            return (r00 * vx + r01 * vy + r02 * vz,
                    r10 * vx + r11 * vy + r12 * vz,
                    r20 * vx + r21 * vy + r22 * vz,
                    dvx,
                    a00 * by + a01 * bz + a02 * bmy + a03 * bmz,
                    a10 * by + a11 * bz + a12 * bmy + a13 * bmz,
                    -0.5 * (q1 * wx + q2 * wy + q3 * wz),
                    0.5 * (q0 * wx + q2 * wz - q3 * wy),
                    0.5 * (q0 * wy + q3 * wx - q1 * wz),
                    0.5 * (q0 * wz + q1 * wy - q2 * wx),
                    -cjx * wy * wz,
                    a20 * by + a21 * bz + a22 * bmy + a23 * bmz,
                    a30 * by + a31 * bz + a32 * bmy + a33 * bmz)

        return rhs

    def _integrate(self, n: int) -> None:
        self._out = None
        h = self.params.dt
        if self._rk4 is not None:
            k = self._rk4
            k.work[:] = self._y
            y, *rest = k.rk4_args
            status = k.rk4(y, n, *rest)
            self._step += k.done.item(0)
            self._y = k.work.copy()
            if status:
                self._blew_up(h)
            return
        h2 = 0.5 * h
        h6 = h / 6.0
        f = self._f
        px, py, pz, vx, vy, vz, q0, q1, q2, q3, wx, wy, wz = self._y.tolist()
        for _ in range(n):
            # classical RK4, unrolled on floats: this loop is the model's hot path
            a = f(vx, vy, vz, q0, q1, q2, q3, wx, wy, wz)
            b = f(vx + h2 * a[3], vy + h2 * a[4], vz + h2 * a[5], q0 + h2 * a[6],
                  q1 + h2 * a[7], q2 + h2 * a[8], q3 + h2 * a[9], wx + h2 * a[10],
                  wy + h2 * a[11], wz + h2 * a[12])
            c = f(vx + h2 * b[3], vy + h2 * b[4], vz + h2 * b[5], q0 + h2 * b[6],
                  q1 + h2 * b[7], q2 + h2 * b[8], q3 + h2 * b[9], wx + h2 * b[10],
                  wy + h2 * b[11], wz + h2 * b[12])
            d = f(vx + h * c[3], vy + h * c[4], vz + h * c[5], q0 + h * c[6],
                  q1 + h * c[7], q2 + h * c[8], q3 + h * c[9], wx + h * c[10],
                  wy + h * c[11], wz + h * c[12])
            y = [px + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
                 py + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
                 pz + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
                 vx + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
                 vy + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]),
                 vz + h6 * (a[5] + 2.0 * (b[5] + c[5]) + d[5]),
                 q0 + h6 * (a[6] + 2.0 * (b[6] + c[6]) + d[6]),
                 q1 + h6 * (a[7] + 2.0 * (b[7] + c[7]) + d[7]),
                 q2 + h6 * (a[8] + 2.0 * (b[8] + c[8]) + d[8]),
                 q3 + h6 * (a[9] + 2.0 * (b[9] + c[9]) + d[9]),
                 wx + h6 * (a[10] + 2.0 * (b[10] + c[10]) + d[10]),
                 wy + h6 * (a[11] + 2.0 * (b[11] + c[11]) + d[11]),
                 wz + h6 * (a[12] + 2.0 * (b[12] + c[12]) + d[12])]
            # keep |q| = 1: RK4 does not conserve it
            norm = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
            if not (math.isfinite(sum(y)) and norm > 0.0):
                self._y = np.array([px, py, pz, vx, vy, vz, q0, q1, q2, q3, wx, wy, wz])
                self._blew_up(h)
            px, py, pz, vx, vy, vz = y[:6]
            q0, q1, q2, q3 = y[6] / norm, y[7] / norm, y[8] / norm, y[9] / norm
            wx, wy, wz = y[10:]
            self._step += 1
        self._y = np.array([px, py, pz, vx, vy, vz, q0, q1, q2, q3, wx, wy, wz])

    def _blew_up(self, h: float) -> None:
        raise ModelValidityError(
            f"integration blew up at t = {self._t0 + (self._step + 1) * h:.6g} s "
            f"(step {self._step + 1}): the state became non-finite; the last finite "
            f"state, at t = {self.time:.6g} s, is kept")

    # ------------------------------------------------------------------ outputs
    def _evaluate_outputs(self) -> tuple:
        """The outputs at the current state and last inputs, on Python floats (numpy only
        for the rotation products and the norms, whose rounding is numpy's): the vector
        of OUTPUT_VECTOR, the rotation R_LB, the accelerations d of the kernel and the
        cavitator force factor. The accelerations come from the integration kernel; the
        planing totals follow from them as the remainder of m (dv/dt + w x v) and
        J dw/dt + w x J w."""
        self._require_initialized()
        if not self._prepared or self._cone:
            # with sloping sections the coefficients depend on vx: re-freeze them at the
            # current state so that the outputs are a function of (state, inputs) alone
            self._prepare()
        p = self.params
        y = self._y
        v = y[3:6]
        px, py, pz, vx, vy, vz, q0, q1, q2, q3, wx, wy, wz = y.tolist()
        # R_LB (attitude.quat_to_rotation, on the same floats)
        r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        r01 = 2 * (q1 * q2 - q0 * q3)
        r02 = 2 * (q1 * q3 + q0 * q2)
        r10 = 2 * (q1 * q2 + q0 * q3)
        r11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
        r12 = 2 * (q2 * q3 - q0 * q1)
        r20 = 2 * (q1 * q3 - q0 * q2)
        r21 = 2 * (q2 * q3 + q0 * q1)
        r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        r = np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]])
        if self._f is None:
            self._f = self._rhs()
        d = self._f(vx, vy, vz, q0, q1, q2, q3, wx, wy, wz)
        sigma = self._controls.item(2)
        xc = self._xc
        # cavitator (forces.point_velocity, cavitator_force, axis_point_moment)
        v_c = np.array([vx, vy + wz * xc, vz - wy * xc])
        v_n = float(v_c @ self._nc_array)
        k_c = (-forces.cavitator_drag_coefficient(p.cx0, sigma) * 0.5 * p.rho * v_n
               * math.sqrt(float(v_c.dot(v_c))) * self._sn)
        ncx, ncy, ncz = self._nc
        fcx, fcy, fcz = k_c * ncx, k_c * ncy, k_c * ncz
        mcy, mcz = -xc * fcz, xc * fcy
        # weight (forces.gravity_body)
        c_g = -p.mass * p.gravity
        gx, gy, gz = c_g * r10, c_g * r11, c_g * r12
        thrust = -fcx if p.thrust_mode == "cancel_drag" else self._thrust
        jx, jy, jz = self._jx, self._jy, self._jz
        m = p.mass
        ax, ay, az, dwx, dwy, dwz = d[3], d[4], d[5], d[10], d[11], d[12]
        # m (acc + w x v) and J dw + w x (J w)
        tfx = m * (ax + (wy * vz - wz * vy))
        tfy = m * (ay + (wz * vx - wx * vz))
        tfz = m * (az + (wx * vy - wy * vx))
        jwx, jwy, jwz = jx * wx, jy * wy, jz * wz
        tmx = jx * dwx + (wy * jwz - wz * jwy)
        tmy = jy * dwy + (wz * jwx - wx * jwz)
        tmz = jz * dwz + (wx * jwy - wy * jwx)
        if self._form is None:  # exactly zero, not a rounding remainder
            fpx = fpy = fpz = mpx = mpy = mpz = 0.0
        else:
            fpx = tfx - gx - fcx - thrust
            fpy = tfy - gy - fcy
            fpz = tfz - gz - fcz
            mpx, mpy, mpz = tmx - 0.0, tmy - mcy, tmz - mcz
        speed = math.sqrt(float(v.dot(v)))  # np.linalg.norm(v)
        # euler_from_rotation
        theta = math.asin(min(1.0, max(-1.0, r10)))
        phi = math.atan2(-r12, r11)
        psi = math.atan2(-r20, r00)
        vlx, vly, vlz = (r @ v).tolist()
        vcx, vcy, vcz = (r @ v_c).tolist()
        values = [px, py, pz, vx, vy, vz, vlx, vly, vlz, wx, wy, wz,
                  px + r00 * xc, py + r10 * xc, pz + r20 * xc, vcx, vcy, vcz,
                  fcx, fcy, fcz, fpx, fpy, fpz, mpx, mpy, mpz, gx, gy, gz,
                  tfx, tfy, tfz, tmx, tmy, tmz, phi, theta, psi,
                  math.atan2(-vy, vx),
                  math.asin(max(-1.0, min(1.0, vz / speed))) if speed > 0.0 else 0.0,
                  speed, thrust, -py, -vly]
        return values, r, d, (mcy, mcz)

    def state_derivative(self) -> np.ndarray:
        """dy/dt at the current state and the last inputs, in state order (13: position of
        the centre of mass (launch), body velocity, quaternion, body angular velocity), by
        the integration kernel's own right-hand side, without advancing. With set_state()
        and evaluate() this is the vector field a trim or a linearisation needs."""
        self._require_initialized()
        if not self._prepared or self._cone:
            self._prepare()  # as _evaluate_outputs does
        if self._f is None:
            self._f = self._rhs()
        return np.array(self._f(*self._y.tolist()[3:]))

    def output_vector(self) -> list[float]:
        """The scalar outputs in the order of OUTPUT_VECTOR, as floats: the same numbers as
        outputs(), without building it (the FMU's per-step path)."""
        k = self._rk4
        if k is None:
            return self._evaluate_outputs()[0]
        self._require_initialized()
        if not self._prepared or self._cone:
            self._prepare()  # as _evaluate_outputs does
        k.state[:] = self._y
        k.outputs(*k.output_args)
        return k.out.tolist()

    def section_state(self) -> tuple[np.ndarray, int]:
        """(section_immersion, wetted_sections) for the last inputs (read-only array)."""
        self._require_initialized()
        if not self._prepared:  # the immersion depends on the inputs alone, never on vx
            self._prepare()
        if self._sections is None:
            immersion = np.where(self._wet_mask, self._table[pl.T_H], 0.0)
            immersion.flags.writeable = False
            self._sections = (immersion, int(self._wet.size))
        return self._sections

    def _outputs(self) -> dict[str, Any]:
        """Outputs at the current state and last inputs (see _evaluate_outputs). The
        per-section outputs (a second, readable evaluation of the planing formulas) are
        computed only when asked for."""
        if self._out is not None:
            return self._out
        values, r, d, (mcy, mcz) = self._evaluate_outputs()
        immersion, wetted = self.section_state()
        p = self.params
        # Eq. 6 about the geometric centre f, r_gf = [x_g - x_f, 0, 0] = [gc_s - cg_s, 0, 0]
        arm = p.gc_s - p.cg_s
        g_b = values[27:30]

        def vec(i: int) -> np.ndarray:
            return np.array(values[i:i + 3])

        self._out = {
            "rotation": r,
            "attitude": vec(36),
            "velocity_launch": vec(6),
            "acceleration": np.array(d[3:6]),
            "angular_acceleration": np.array(d[10:13]),
            "alpha": values[39],
            "beta": values[40],
            "speed": values[41],
            "cavitator_position": vec(12),
            "cavitator_velocity": vec(15),
            "cavitator_force": vec(18),
            "cavitator_moment": np.array([0.0, mcy, mcz]),
            "gravity_force": vec(27),
            "gravity_moment_gc": np.array([0.0, -arm * g_b[2], arm * g_b[1]]),
            "thrust": values[42],
            "planing_force": vec(21),
            "planing_moment": vec(24),
            "section_immersion": immersion.copy(),
            "total_force": vec(30),
            "total_moment": vec(33),
            "wetted_sections": wetted,
            "wetted_length": self._wetted_length(),
            # l_bc >= R_cav + R_body: the section is wholly outside the cavity, where the
            # planing formulas are extrapolated (not an error: the paper runs through it)
            "outside_sections": int(np.count_nonzero(
                self._table[pl.T_L] >= self._table[pl.T_R] + self._table[pl.T_RB])),
        }
        return self._out

    def _wetted_length(self) -> float:
        """Length of the afterbody in contact with the cavity wall, m: the quadrature
        weights of the wetted points (exact integration), or the lengths of the sections
        whose station is wetted (midpoint rule and the Logvinovich law)."""
        if self._points is not None:
            tw = self._points[0]
            return float(np.sum(tw[pl.T_RHO_AREA] / (self.params.rho * math.pi
                                                     * tw[pl.T_RB] ** 2)))
        if self._quad is not None:
            return 0.0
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
        if self._form is not None:
            wet = np.flatnonzero(self._table[pl.T_H] > 0.0)
            if self.params.planing_law == "logvinovich":
                wet = wet[-1:]
            y = self._y
            motion = (y[3:6], y[10:13], out["acceleration"], out["angular_acceleration"])
            if self._points is None:
                sec[:, wet], v_n[wet], v_r[wet] = self._section_forces(self._table[:, wet],
                                                                       *motion)
                x = self._table[pl.T_X, wet]
                mom[0, wet], mom[1, wet] = -x * sec[1, wet], x * sec[0, wet]
            else:
                # the quadrature points' forces summed per section; V_n, V_R at the
                # wetted stations
                tw, cell = self._points
                f, _, _ = self._section_forces(tw, *motion)
                sec[0] = np.bincount(cell, f[0], k)
                sec[1] = np.bincount(cell, f[1], k)
                x = tw[pl.T_X]
                mom[0] = np.bincount(cell, -x * f[1], k)
                mom[1] = np.bincount(cell, x * f[0], k)
                if wet.size:
                    _, v_n[wet], v_r[wet] = self._section_forces(self._table[:, wet], *motion)
        out.update(section_force_y=sec[0], section_force_z=sec[1], section_moment_y=mom[0],
                   section_moment_z=mom[1], section_normal_velocity=v_n,
                   section_radial_velocity=v_r)
        return out

    def _section_forces(self, tw: np.ndarray, v: np.ndarray, w: np.ndarray, acc: np.ndarray,
                        dw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Force (2, n) of the active law on the table columns tw (wetted stations, or the
        quadrature points with their weights) by the reference formulas, at the current
        accelerations (so it includes the added-mass reaction), and V_n, V_R."""
        p = self.params
        vx = float(v[0])
        x = tw[pl.T_X]
        yhat = -tw[pl.T_OY:pl.T_OZ + 1] / tw[pl.T_L]
        rel = np.array([v[1] + x * w[2], v[2] - x * w[1]]) - tw[pl.T_AY:pl.T_AZ + 1] - (
            vx * tw[pl.T_OY_S:pl.T_OZ_S + 1])
        v_r = -(tw[pl.T_RD] + vx * tw[pl.T_EPS_S])
        v_n = yhat[0] * rel[0] + yhat[1] * rel[1]
        if p.planing_law == "logvinovich":
            mag = pl.logvinovich_force(p.rho, float(tw[pl.T_RB, 0]), float(tw[pl.T_EPS, 0]),
                                       float(tw[pl.T_H, 0]), max(vx * float(v_n[0] + v_r[0]),
                                                                  0.0))
            return -mag * yhat, v_n, v_r
        conv = self._water_plane
        drel = np.array([acc[1] + x * dw[2] - (vx * w[2] if conv else 0.0),
                         acc[2] - x * dw[1] + (vx * w[1] if conv else 0.0)])
        dv_r = -(2.0 * vx * tw[pl.T_RD_S] + vx * vx * tw[pl.T_R_SS] + acc[0] * tw[pl.T_EPS_S])
        sigma_b = tw[pl.T_SIGMA_B] * self._vx0 if self._cone else 0.0
        f, _ = pl.paryshev_section_forces(tw[pl.T_RHO_AREA], tw[pl.T_EPS], tw[pl.T_H], yhat,
                                          rel, drel, v_r, dv_r, sigma_b)
        return f, v_n, v_r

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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs tens of microseconds on 3-vectors (axis handling); this is the formula
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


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
