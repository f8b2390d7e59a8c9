"""Unsteady ventilated cavity: slices fixed in space (Logvinovich's independent expansion),
isothermal cavity gas, re-entrant-jet / twin-vortex leakage and axis drift (paper Sec. 2.1,
docs/physics.md §2, 4, 5). See docs/cavity.md.

One internal step of length dt follows the paper's Steps 2-5:
  2. a slice is born at the cavitator (every `slice_every` steps) with the current speed,
     ambient pressure and Cx = Cx0 (1 + sigma_c)                       (slices.birth);
  3. the cavity pressure p_c and the leakage were computed from the gas mass and volume at
     the end of the previous step and are held over this one            (gas.GasLaw);
  4. every slice's area advances exactly for the held p_c (S is quadratic in time then),
     the gas mass takes the injection minus the leakage, the cavitator moves
                                                                (slices.expand, gas.exchange);
  5. closure, volume, axis drift, then p_c and the leakage for the next step
                    (slices.first_closed, doubled_volume_ahead, drift, closure_point; gas).

This module orchestrates the numpy reference (`_run_numpy`); csrc/cavity.c does the same
steps and the station geometry in one compiled call when it can be had
(fmus/common/native.py, compiled.py), tested against the reference to a stated tolerance.
"""

from __future__ import annotations

import math

import numpy as np

from ..common.errors import ModelInputError, ModelValidityError
from ..common.state_copy import CopiedByState
from . import compiled, slices, steady
from . import store as st
from .compiled import Flags, Kernel, Status
from .gas import GasLaw, exchange
from .inputs import INPUT_NAMES, CavityInputs, check_packed, unpack, unpack_pose
from .leakage import NATURAL
from .params import CavityParams
from .slices import drift_force
from .stations import StationGeometry, station_geometry_into

__all__ = ["CavityInputs", "CavityModel", "CavityParams", "StationGeometry", "drift_force",
           "steady_ventilation_for_length"]

steady_ventilation_for_length = steady.steady_ventilation_for_length

SCALARS = ("mass", "injected", "leaked", "vented", "path", "x", "y", "z", "speed",
           "p_inf", "p_c", "p_g", "sigma_c", "sigma_v", "q_out", "m_out", "volume",
           "s_max", "length", "path_closure", "x_closure", "dt")
"""The model's scalar state, in the order of its `scalars` array (and of get_state)."""
INDEX = ("step", "regime", "initialized", "lo", "n_open", "has_marker")
OUTPUTS = ("length", "max_diameter", "volume", "pressure", "gas_pressure", "gas_mass",
           "ambient_pressure", "sigma_c", "sigma_v", "leakage_volume_flow", "leakage_mass_flow")
"""The scalar outputs advance_packed writes into `outputs`, in this order (the properties
of those names)."""
"""The model's integers, in the order of its `index` array (the last three: the store's)."""

(_MASS, _INJECTED, _LEAKED, _VENTED, _PATH, _X, _Y, _Z, _SPEED, _P_INF, _P_C, _P_G,
 _SIGMA_C, _SIGMA_V, _Q_OUT, _M_OUT, _VOLUME, _S_MAX, _LENGTH, _PATH_CLOSURE, _X_CLOSURE,
 _DT) = range(len(SCALARS))
_STEP, _REGIME, _INITIALIZED = range(3)
_N_STATE_INTS = 3  # get_state's "ints": step, regime, initialized
_FROZEN, _OUTPUTS, _GUARD, _AT_INPUT, _HOLD = (int(f) for f in Flags)
# advance_packed's flags, by geometry + hold_when_collapsed (plain ints: cheap to pass on)
_PACKED_FLAGS = (int(Flags.GUARD_POSITION), int(Flags.GUARD_POSITION | Flags.OUTPUTS),
                 int(Flags.GUARD_POSITION | Flags.OUTPUTS | Flags.HOLD_OUTPUTS_WHEN_COLLAPSED))


class CavityModel(CopiedByState):
    """Unsteady cavity around a moving cavitator: the numpy reference, or the compiled
    kernel when it can be had (`kernels`); no FMI.

    Call `initialize(inputs)` once, then `advance(duration, inputs)` with the inputs held
    over `duration` (a positive integer multiple of params.dt). Between calls the cavitator
    moves along a straight line at the held velocity (position extrapolated from the
    inputs' position). Read the outputs from the properties; the geometry at the body's
    stations from `station_geometry`.

    A caller that steps often (the Cavity FMU) writes the inputs into `packed_inputs`
    (inputs.INPUT_NAMES) and calls `advance_packed`, which also writes the scalar outputs
    into `outputs` (OUTPUTS) and the station geometry into `geometry`: one compiled call
    per communication step.
    """

    def __init__(self, params: CavityParams | None = None, kernels: str = "auto") -> None:
        """kernels: "auto" runs the compiled kernel of csrc/ when it can be had (the numpy
        code's numbers to a stated tolerance; fmus/common/native.py), "numpy" never,
        "compiled" requires it."""
        self.params = params or CavityParams()
        k = self.params.station_array.size
        self.scalars = np.zeros(len(SCALARS))
        self.scalars[_DT] = self.params.dt
        self.index = np.zeros(len(INDEX), dtype=np.int64)
        self.store = st.SliceStore(self.params.max_slices, slots=self.index[_N_STATE_INTS:])
        self.packed_inputs = np.zeros(len(INPUT_NAMES))
        self.packed_inputs[-1] = math.nan  # no pressure override
        self.geometry = np.zeros((len(_GEOMETRY_ROWS), k))
        self.outputs = np.zeros(len(OUTPUTS))
        self.inside = np.zeros(k, dtype=bool)
        self._gas = GasLaw(self.params)
        lib = compiled.library(kernels)
        self._kernel = compiled.Kernel(lib, self) if lib is not None else None
        self._run_kernel = self._kernel.run if self._kernel is not None else None
        self._steps_for_duration: tuple[float, int] = (math.nan, 0)

    @property
    def kernels(self) -> str:
        """"compiled" or "numpy": which code steps this model."""
        return "compiled" if self._kernel is not None else "numpy"

    @property
    def _store(self) -> st.SliceStore:
        """The slice store under its earlier name (`store`)."""
        return self.store

    # ------------------------------------------------------------------ set-up
    def initialize(self, inputs: CavityInputs) -> None:
        """Reset to t = 0 and build the initial cavity for `inputs`: the steady cavity
        (params.initial_state = "steady") or none at all ("empty", growth from nothing)."""
        u = unpack(inputs)
        prm = self.params
        self.store.reset()
        sc = self.scalars
        sc[:] = 0.0
        sc[_DT] = prm.dt
        sc[_X:_Z + 1] = u[0:3]
        self.index[:_N_STATE_INTS] = (0, NATURAL, 0)
        self._check_ambient(u, 0)
        if prm.initial_state == "steady":
            self._build_steady(u)
        self.index[_INITIALIZED] = 1
        self._refresh_pressure(u)
        self.packed_inputs[:] = u

    def _build_steady(self, u: tuple[float, ...]) -> None:
        """Pre-roll the discrete model at the steady cavity pressure for the initial inputs
        until its first slice closes, so that the initial cavity is exactly what the slice
        model holds at steady state (the oldest slice was born one cavity age ago)."""
        prm = self.params
        speed = math.sqrt(u[3] ** 2 + u[4] ** 2 + u[5] ** 2)
        p_inf = self._ambient(u, u[1])
        sigma_c = steady.sigma_for_mass_flow(u[12], p_inf, speed, prm)
        q = 0.5 * prm.rho * speed * speed
        p_c = p_inf - sigma_c * q
        age = steady_age(sigma_c, speed, prm)
        n = prm.slice_every * (int(math.ceil(age / (prm.dt * prm.slice_every))) + 2)
        n = min(n, prm.slice_every * (prm.max_slices - 1))
        sc = self.scalars
        # Start one cavity age back along the held velocity, so that the run ends at t = 0
        # with the cavitator at the given position.
        back = n * prm.dt
        start = (u[0] - u[3] * back, u[1] - u[4] * back, u[2] - u[5] * back) + u[3:]
        self.index[_STEP] = -n
        sc[_PATH] = -speed * back
        sc[_P_C], sc[_P_G] = p_c, p_c - prm.p_vapour
        sc[_SIGMA_C], sc[_SPEED] = sigma_c, speed
        self.packed_inputs[:] = start
        self._steps(n, Flags.FROZEN)
        if not self.store.has_marker:
            raise ModelValidityError(
                f"the steady cavity for the initial inputs did not close within "
                f"max_slices = {prm.max_slices} slices (sigma_c = {sigma_c:.4g})"
            )
        sc[_MASS] = max(sc[_P_G], 0.0) * sc[_VOLUME] / prm.gas_rt
        sc[_INJECTED] = sc[_LEAKED] = sc[_VENTED] = 0.0

    # ----------------------------------------------------------------- stepping
    def advance(self, duration: float, inputs: CavityInputs) -> None:
        """Advance by `duration` s with `inputs` held (velocity, attitude, force and
        ventilation constant; position extrapolated along the velocity)."""
        n = self.steps_for(duration)
        self.packed_inputs[:] = unpack(inputs)
        self._advance(n, Flags(0))

    def advance_packed(self, n_steps: int, outputs: bool = True,
                       hold_when_collapsed: bool = False) -> bool:
        """Advance by n_steps internal steps (0: none) with the inputs held in
        `packed_inputs`, then (outputs) write the scalar outputs (OUTPUTS) into `outputs`
        and the station geometry for the pose at the end into `geometry` and `inside`
        (hold_when_collapsed: not when the cavity is then shorter than the body; the last
        ones stay): what the Cavity FMU does per communication step, one compiled call. An
        input position behind the path already flown is replaced by the flown position (a
        tool that holds the position input would fold the cavity onto itself); returns True
        when that happened."""
        flags = _PACKED_FLAGS[outputs + (outputs and hold_when_collapsed)]
        run = self._run_kernel
        if run is not None and n_steps > 0 and self.index.item(_INITIALIZED):
            status = run(n_steps, flags)  # the usual case, with no more Python than this
            if status:
                self._raise_for(status, n_steps, flags)
            return self._compiled().call.position_replaced != 0
        if n_steps == 0:
            return self._steps(0, flags)
        return self._advance(n_steps, flags)

    def steps_for(self, duration: float) -> int:
        """The number of internal steps in `duration` s; ModelInputError unless it is a
        positive integer multiple of dt (relative tolerance 1e-9)."""
        last, n = self._steps_for_duration
        if duration == last:
            return n
        dt = self.params.dt
        try:
            duration = float(duration)
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"duration = {duration!r} is not a number") from exc
        n = round(duration / dt) if math.isfinite(duration) else 0
        if n < 1 or abs(n * dt - duration) > 1e-9 * abs(duration):
            raise ModelInputError(
                f"duration = {duration!r} s is not a positive integer multiple of the internal "
                f"step dt = {dt!r} s (relative tolerance 1e-9)"
            )
        self._steps_for_duration = (duration, n)
        return n

    def _advance(self, n: int, flags: int) -> bool:
        if not self.index.item(_INITIALIZED):
            raise ModelInputError("advance() called before initialize() or after a "
                                  "ModelValidityError (call initialize or set_state first)")
        try:
            return self._steps(n, flags)
        except ModelValidityError:
            # The step stopped half way: the state is not consistent any more.
            self.index[_INITIALIZED] = 0
            raise

    def _steps(self, n: int, flags: int) -> bool:
        """n internal steps (and what `flags` asks for) on the packed inputs, compiled or
        numpy; returns whether the input position was replaced by the flown one."""
        if self._run_kernel is not None:
            status = self._run_kernel(n, flags)
            if status:
                self._raise_for(status, n, flags)
            return bool(self._compiled().call.position_replaced)
        return self._steps_numpy(n, flags)

    def _compiled(self) -> Kernel:
        """The compiled kernel, where the caller has just run it."""
        if self._kernel is None:
            raise RuntimeError("the cavity model has no compiled kernel")
        return self._kernel

    def _raise_for(self, status: int, n: int, flags: int) -> None:
        """The error for the compiled kernel's `status`, as the numpy code raises it."""
        if status not in (Status.BAD_INPUT, Status.BAD_LAYOUT, Status.BAD_ORDER):
            self.index[_INITIALIZED] = 0  # stopped half way: the state is inconsistent
        if status == Status.BAD_INPUT:
            u = self.packed_inputs
            if n == 0:
                unpack_pose(u[0:3], u[3:6], u[6:9])
            check_packed(u)
            self._check_ambient(tuple(u.tolist()), 0 if flags & _FROZEN else n)
            raise ModelInputError(f"the cavity model refused its inputs {u.tolist()}")
        t = self.index.item(_STEP) * self.params.dt
        bad = self._compiled().call.bad_value
        if status == Status.OVERFLOW:
            raise st.overflow(self.params.max_slices)
        if status == Status.BAD_VOLUME:
            self._fail(f"cavity volume became {bad} at t = {t:.6g} s")
        if status == Status.BAD_PRESSURE:
            self._fail(f"cavity pressure became {bad} at t = {t:.6g} s")
        if status == Status.BAD_ORDER:
            raise ModelValidityError(_ORDER_MESSAGE)
        raise RuntimeError(f"slice store indices out of range ({self.index.tolist()}, "
                           f"capacity {self.store.cap})")

    def _steps_numpy(self, n: int, flags: int) -> bool:
        u = tuple(self.packed_inputs.tolist())
        frozen = bool(flags & _FROZEN)
        replaced = False
        if n > 0:
            check_packed(self.packed_inputs)
            if not frozen:
                self._check_ambient(u, n)
            x_flown = self.scalars.item(_X)
            if flags & _GUARD and u[0] < x_flown - 1e-9 * max(1.0, abs(x_flown)):
                u = tuple(self.scalars[_X:_Z + 1].tolist()) + u[3:]
                replaced = True
            if not frozen:
                self._refresh_pressure(u)
            self._run_numpy(n, u, frozen)
        if flags & _OUTPUTS and not (flags & _HOLD
                                          and self.collapsed):
            self.outputs[:] = [getattr(self, name) for name in OUTPUTS]
            pose = u if flags & _AT_INPUT else (
                tuple(self.scalars[_X:_Z + 1].tolist()) + u[3:])
            self.inside[:] = station_geometry_into(self.store, self.params, pose,
                                                   self.scalars.item(_X_CLOSURE),
                                                   self.geometry)
        return replaced

    def _ambient(self, u: tuple[float, ...], y: float) -> float:
        p_override = u[13]
        return p_override if p_override == p_override else self.params.ambient_pressure(y)

    def _check_ambient(self, u: tuple[float, ...], n: int) -> None:
        # p_inf is linear in y along the held velocity, so both ends bound the whole step.
        prm = self.params
        for y in (u[1], u[1] + u[4] * n * prm.dt):
            p_inf = self._ambient(u, y)
            if p_inf <= prm.p_vapour:
                what = ("ambient_pressure_override" if u[13] == u[13]
                        else f"ambient pressure at depth {-y:g} m")
                raise ModelInputError(
                    f"{what} = {p_inf:g} Pa is at or below the vapour pressure "
                    f"{prm.p_vapour:g} Pa (expected > p_vapour: sigma_v <= 0 means no cavity)"
                )

    def _refresh_pressure(self, u: tuple[float, ...]) -> None:
        """Re-evaluate p_c and the leakage for new cavitator conditions (new speed, depth or
        pressure override), before the first step of an advance."""
        self.scalars[_X:_Z + 1] = u[0:3]
        speed = math.sqrt(u[3] * u[3] + u[4] * u[4] + u[5] * u[5])
        sc = self.scalars
        self._store_gas(self._gas.state(sc.item(_MASS), sc.item(_VOLUME), sc.item(_S_MAX),
                                        self._ambient(u, u[1]), speed),
                        self._ambient(u, u[1]), speed)

    def _store_gas(self, gas: tuple, p_inf: float, speed: float) -> None:
        """Keep GasLaw.state's result (mass, vented, p_g, sigma_v, sigma_c, q_out, m_out,
        regime) as the model's gas state."""
        mass, vented, p_g, sigma_v, sigma_c, q_out, m_out, regime = gas
        sc = self.scalars
        sc[_MASS] = mass
        sc[_VENTED] += vented
        sc[_LEAKED] += vented
        sc[_SPEED], sc[_P_INF], sc[_P_G] = speed, p_inf, p_g
        sc[_P_C] = self.params.p_vapour + p_g
        sc[_SIGMA_V], sc[_SIGMA_C], sc[_Q_OUT], sc[_M_OUT] = sigma_v, sigma_c, q_out, m_out
        self.index[_REGIME] = regime

    def _run_numpy(self, n: int, u: tuple[float, ...], frozen: bool) -> None:
        """The reference: n internal steps with inputs u held (the module docstring's Steps
        2-5). frozen=True holds p_c and exchanges no gas (the steady pre-roll)."""
        prm, sto, sc = self.params, self.store, self.scalars
        held = slices.held_inputs(u, prm)
        dt, sn, s_close = prm.dt, held.sn, prm.closure_area
        step = self.index.item(_STEP)
        path, mass, p_c, m_out = (sc.item(i) for i in (_PATH, _MASS, _P_C, _M_OUT))
        injected, leaked, vented = sc.item(_INJECTED), sc.item(_LEAKED), sc.item(_VENTED)
        vol, s_max = sc.item(_VOLUME), sc.item(_S_MAX)
        p_cl, x_cl = sc.item(_PATH_CLOSURE), sc.item(_X_CLOSURE)
        gas = None
        for k in range(n):
            if step % prm.slice_every == 0:  # Step 2
                slices.birth(sto, held, prm, k, step, path, p_c)
            lo, hi = sto.lo, sto.hi
            if hi == lo:  # nothing born yet
                step += 1
                path += held.speed * dt
                continue
            slices.expand(sto, lo, hi, held.pkd_fac, p_c)  # Step 4
            if not frozen:
                mass, leak = exchange(mass, held.inj, m_out, dt)
                injected += held.inj
                leaked += leak
            step += 1
            path += held.speed * dt
            sto.state[st.W, lo] = path - sto.birth[st.P, lo]  # the youngest slice's gap
            # Step 5: closure, volume ahead of every section, axis drift, the new volume
            j = slices.first_closed(sto, lo, hi, s_close)
            ahead_2 = slices.doubled_volume_ahead(sto, lo, hi, sn)
            s_max = float(sto.state[st.S, lo:hi].max())
            shed = 0.0
            n_open = sto.n_open
            if 0 <= j < n_open:
                if j < n_open - 1:  # a pinched-off bubble leaves with its share of the gas
                    shed = 0.5 * float(ahead_2[n_open - 1] - ahead_2[j])
                sto.n_open, sto.has_marker = j, True
            slices.drift(sto, lo, hi, ahead_2, held, prm)
            if sto.n_open:
                p_cl, x_cl, piece = slices.closure_point(sto, s_close)
                vol = 0.5 * float(ahead_2[sto.n_open - 1]) + piece
            else:
                vol, s_max, p_cl, x_cl = 0.0, 0.0, path, held.x0 + held.vx * (k + 1) * dt
            if not math.isfinite(vol):
                self._fail(f"cavity volume became {vol} at t = {step * dt:.6g} s")
            if shed > 0.0 and mass > 0.0:
                lost = mass * shed / (vol + shed)
                mass -= lost
                leaked += lost
                vented += lost
            if not frozen:  # Step 3 for the next step: pressure and leakage of the new state
                p_inf = slices.ambient_at(held, prm, held.y0 + held.vy * (k + 1) * dt)
                gas = self._gas.state(mass, vol, s_max, p_inf, held.speed)
                mass, leaked, vented = gas[0], leaked + gas[1], vented + gas[1]
                p_c, m_out = prm.p_vapour + gas[2], gas[6]
                if not math.isfinite(p_c):
                    self._fail(f"cavity pressure became {p_c} at t = {step * dt:.6g} s")
        # the state after the steps
        self.index[_STEP] = step
        sc[_PATH], sc[_INJECTED], sc[_LEAKED], sc[_VENTED] = path, injected, leaked, vented
        sc[_VOLUME], sc[_S_MAX], sc[_LENGTH] = vol, s_max, path - p_cl
        sc[_PATH_CLOSURE], sc[_X_CLOSURE] = p_cl, x_cl
        sc[_X:_Z + 1] = (held.x0 + held.vx * n * dt, held.y0 + held.vy * n * dt,
                         held.z0 + held.vz * n * dt)
        sc[_MASS] = mass
        sc[_SPEED] = held.speed
        if gas is not None:  # the gas state of the last step (its blow-off already booked)
            sc[_P_INF], sc[_P_G], sc[_P_C] = p_inf, gas[2], p_c
            sc[_SIGMA_V], sc[_SIGMA_C], sc[_Q_OUT], sc[_M_OUT] = gas[3:7]
            self.index[_REGIME] = gas[7]

    def _fail(self, what: str) -> None:
        self.index[_INITIALIZED] = 0
        raise ModelValidityError(f"cavity model blew up: {what} (state discarded; reinitialize)")

    # ------------------------------------------------------------------ outputs
    @property
    def time(self) -> float:
        """Model time, s (t = 0 at initialize)."""
        return self.index.item(_STEP) * self.params.dt

    @property
    def cavitator_position(self) -> np.ndarray:
        """Where the model's cavitator is now (launch frame, m): the last input position
        moved along the held velocity to the model time."""
        return self.scalars[_X:_Z + 1].copy()

    @property
    def length(self) -> float:
        """Cavity length, m: path distance from the cavitator to the interpolated closure."""
        return self.scalars.item(_LENGTH)

    @property
    def max_diameter(self) -> float:
        """Largest slice diameter, m."""
        return 2.0 * math.sqrt(self.scalars.item(_S_MAX) / math.pi)

    @property
    def volume(self) -> float:
        """Cavity volume, m^3."""
        return self.scalars.item(_VOLUME)

    @property
    def pressure(self) -> float:
        """Cavity pressure p_c = p_g + p_v, Pa."""
        return self.scalars.item(_P_C)

    @property
    def gas_pressure(self) -> float:
        """Partial pressure of the injected gas p_g, Pa."""
        return self.scalars.item(_P_G)

    @property
    def gas_mass(self) -> float:
        """Gas mass in the cavity, kg."""
        return self.scalars.item(_MASS)

    @property
    def sigma_c(self) -> float:
        """Cavity cavitation number 2 (p_inf - p_c) / (rho V^2) at the cavitator."""
        return self.scalars.item(_SIGMA_C)

    @property
    def sigma_v(self) -> float:
        """Vapour cavitation number 2 (p_inf - p_v) / (rho V^2) at the cavitator."""
        return self.scalars.item(_SIGMA_V)

    @property
    def ambient_pressure(self) -> float:
        """Ambient pressure at the cavitator (hydrostatic or the override), Pa."""
        return self.scalars.item(_P_INF)

    @property
    def leakage_volume_flow(self) -> float:
        """Q_out at cavity conditions, m^3/s."""
        return self.scalars.item(_Q_OUT)

    @property
    def leakage_mass_flow(self) -> float:
        """rho_g Q_out, kg/s."""
        return self.scalars.item(_M_OUT)

    @property
    def regime(self) -> int:
        """0 natural (no gas), 1 re-entrant jet, 2 twin vortex."""
        return self.index.item(_REGIME)

    @property
    def injected_mass_total(self) -> float:
        """Gas injected since initialize, kg."""
        return self.scalars.item(_INJECTED)

    @property
    def leaked_mass_total(self) -> float:
        """Gas lost since initialize (leakage + blow-off + pinched-off bubbles), kg."""
        return self.scalars.item(_LEAKED)

    @property
    def vented_mass_total(self) -> float:
        """Part of leaked_mass_total lost by blow-off and pinch-off, kg."""
        return self.scalars.item(_VENTED)

    @property
    def n_slices(self) -> int:
        """Number of open slices."""
        return self.store.n_open

    @property
    def closed(self) -> bool:
        """True once the cavity has a closure (False while it grows from nothing)."""
        return self.store.has_marker

    @property
    def collapsed(self) -> bool:
        """True when the cavity is shorter than the body (planing laws invalid)."""
        return self.scalars.item(_LENGTH) < self.params.body_length

    def station_geometry(self, inputs: CavityInputs) -> StationGeometry:
        """Cavity geometry at the body's stations for the current state and the pose in
        `inputs` (see StationGeometry)."""
        u = unpack(inputs)
        self.packed_inputs[:9] = u[:9]
        self._steps(0, Flags.OUTPUTS | Flags.GEOMETRY_AT_INPUT)
        radius, radius_rate, offset_y, offset_z, axis_velocity_y, axis_velocity_z = \
            self.geometry.copy()
        return StationGeometry(radius, radius_rate, offset_y, offset_z, axis_velocity_y,
                               axis_velocity_z, inside=self.inside.copy())

    def station_geometry_into(self, velocity: np.ndarray, attitude: np.ndarray,
                              out: np.ndarray) -> np.ndarray:
        """The station geometry for the pose at the model's time, written into `out` (6, K)
        in the order of StationGeometry's fields; returns `inside`. The cavitator is where
        the model has moved it (cavitator_position), with `velocity` and `attitude` (launch
        frame, rad) held: what station_geometry gives for that pose, without building it."""
        u = unpack_pose(self.cavitator_position, velocity, attitude)
        self.packed_inputs[:9] = u
        self._steps(0, Flags.OUTPUTS)
        out[...] = self.geometry
        return self.inside.copy()

    def share_geometry(self, out: np.ndarray) -> None:
        """Make `out` ((6, K) float64, C-contiguous, writeable; an FMU's output block) the
        array `geometry` that advance_packed writes."""
        self.geometry = self._shared("geometry", out)

    def share_outputs(self, out: np.ndarray) -> None:
        """Make `out` ((len(OUTPUTS),) float64, C-contiguous, writeable) the array
        `outputs` that advance_packed writes."""
        self.outputs = self._shared("outputs", out)

    def _shared(self, field: str, out: np.ndarray) -> np.ndarray:
        mine = getattr(self, field)
        if not (type(out) is np.ndarray and out.dtype == np.float64
                and out.shape == mine.shape and out.flags.c_contiguous
                and out.flags.writeable):
            raise ValueError(f"{field} must be a writeable C-contiguous float64 array of "
                             f"shape {mine.shape}")
        out[...] = mine
        if self._kernel is not None:
            self._kernel.point_at(field, out)
        return out

    # -------------------------------------------------------------------- state
    def get_state(self) -> dict[str, np.ndarray]:
        """Every internal quantity, as numpy arrays (copies)."""
        out = self.store.get_state()
        out["scalars"] = self.scalars.copy()
        out["ints"] = self.index[:_N_STATE_INTS].copy()
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state from get_state (same params); advance then repeats bit for bit
        (with the same kernels)."""
        try:
            scalars = np.asarray(state["scalars"], dtype=float)
            ints = np.asarray(state["ints"], dtype=np.int64)
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelInputError(f"cavity state is incomplete or malformed ({exc!r})") from exc
        if scalars.shape != (len(SCALARS),) or ints.shape != (_N_STATE_INTS,):
            raise ModelInputError(
                f"cavity state has {scalars.size} scalars and {ints.size} integers "
                f"(expected {len(SCALARS)} and {_N_STATE_INTS})"
            )
        if scalars[-1] != self.params.dt:
            raise ModelInputError(
                f"cavity state was saved with dt = {scalars[-1]!r} s "
                f"(this model: {self.params.dt!r})"
            )
        self.store.set_state(state)
        self.scalars[:] = scalars
        self.index[:_N_STATE_INTS] = ints
        self.index[_INITIALIZED] = int(bool(ints[_INITIALIZED]))


_GEOMETRY_ROWS = ("radius", "radius_rate", "offset_y", "offset_z", "axis_velocity_y",
                  "axis_velocity_z")
_ORDER_MESSAGE = (
    "slice positions are not ordered in launch x (the station lookup needs a cavitator path "
    "monotone in x: forward flight and cavitator positions that follow the velocity)")


def steady_age(sigma_c: float, speed: float, params: CavityParams) -> float:
    """Age, s, at which a slice of the steady cavity at sigma_c closes."""
    from .correlations import icsep_length  # local: keeps the module's import list short

    return icsep_length(sigma_c, params.cavitator_diameter, params.cx0, params.icsep_a,
                        params.closure) / speed
