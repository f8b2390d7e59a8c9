"""Unsteady ventilated cavity: slices fixed in space (Logvinovich's independent expansion),
isothermal cavity gas, re-entrant-jet / twin-vortex leakage and axis drift (paper Sec. 2.1,
docs/physics.md §2, 4, 5). See docs/cavity.md.

One internal step of length dt follows the paper's Steps 2-5:
  2. a slice is born at the cavitator (every `slice_every` steps) with the current speed,
     ambient pressure and Cx = Cx0 (1 + sigma_c);
  3. the cavity pressure p_c and the leakage were computed from the gas mass and volume at
     the end of the previous step and are held over this one;
  4. every slice's area advances exactly for the held p_c (S is quadratic in time then),
     the gas mass takes the injection minus the leakage, the cavitator moves;
  5. closure, volume, axis drift, then p_c and the leakage for the next step.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from ..common.errors import ModelInputError, ModelValidityError
from ..common.state_copy import CopiedByState
from . import compiled, steady
from . import store as st
from .gas import GasLaw
from .inputs import CavityInputs, unpack, unpack_pose
from .leakage import NATURAL
from .params import CavityParams
from .stations import StationGeometry, station_geometry, station_geometry_into

__all__ = ["CavityInputs", "CavityModel", "CavityParams", "StationGeometry",
           "steady_ventilation_for_length"]

steady_ventilation_for_length = steady.steady_ventilation_for_length

# Scalar state, in the order saved by get_state.
_SCALARS = ("mass", "injected", "leaked", "vented", "path", "x", "y", "z", "speed",
            "p_inf", "p_c", "p_g", "sigma_c", "sigma_v", "q_out", "m_out", "volume",
            "s_max", "length", "path_closure", "x_closure", "dt")
_INTS = ("step", "regime", "initialized")

# The scalar arrays of csrc/slices.c's cavity_run, in the order of its enums.
_RUN_DOUBLES = (
    "x0", "y0", "z0", "vx", "vy", "vz", "fy_r", "fz_r", "p_override", "speed", "q", "rate_fac",
    "two_v_over_dt", "u_birth_y", "u_birth_z", "inj",
    "dt", "pkd_fac", "sn", "s_close", "rho_grav", "p_surf", "p_v", "cx0", "half_g",
    "g_rho", "g_rt", "g_min_sigma_c", "g_dn", "g_g", "g_gamma",
    "path", "mass", "injected", "leaked", "vented", "p_c", "m_out", "volume", "s_max",
    "path_closure", "x_closure",
    "p_inf", "p_g", "sigma_v", "sigma_c", "q_out")
_RUN_LONGS = ("k_next", "n_steps", "step", "lo", "n_open", "has_marker", "frozen", "override",
              "every", "max_slices", "s_ref_is_cavity", "twin_vortex", "regime", "gas_done")
_RUN_INPUTS = slice(0, 16)  # x0 .. inj
_RUN_STATE = slice(31, 42)  # path .. x_closure
_RUN_DONE, _RUN_NEED_ROOM, _RUN_BAD_VOLUME, _RUN_BAD_PRESSURE, _RUN_BAD_LAYOUT = range(5)


class CavityModel(CopiedByState):
    """Unsteady cavity around a moving cavitator; plain numpy, no FMI.

    Call `initialize(inputs)` once, then `advance(duration, inputs)` with the inputs held
    over `duration` (a positive integer multiple of params.dt). Between calls the cavitator
    moves along a straight line at the held velocity (position extrapolated from the
    inputs' position). Read the outputs from the properties; the geometry at the body's
    stations from `station_geometry`.
    """

    def __init__(self, params: CavityParams | None = None, kernels: str = "auto") -> None:
        """kernels: "auto" runs the compiled kernels of csrc/ when they can be had (the same
        numbers as the numpy code, bit for bit; fmus/common/native.py), "numpy" never,
        "compiled" requires them."""
        self.params = params or CavityParams()
        self._store = st.SliceStore(self.params.max_slices)
        self._gas = GasLaw(self.params)
        self._rows = self._bind_rows()
        prm = self.params
        # constants of every internal step, in the order _run unpacks them
        kr = 4.0 * math.pi / (prm.icsep_a ** 2) / prm.rho
        self._consts = (prm.dt, prm.rho, kr * prm.dt * prm.dt,
                        2.0 * math.pi / prm.icsep_a * prm.cavitator_radius, prm.cavitator_area,
                        prm.closure_area, prm.slice_every, prm.rho * prm.gravity,
                        prm.p_surface, prm.p_vapour, prm.cx0, self._store.max_slices)
        self._sc = dict.fromkeys(_SCALARS, 0.0)
        self._sc["dt"] = self.params.dt
        self._step = 0
        self._regime = NATURAL
        self._initialized = False
        self._lib = compiled.library(kernels)
        self._kernel = self._bind_kernel() if self._lib is not None else None

    @property
    def kernels(self) -> str:
        """"compiled" or "numpy": which code steps this model."""
        return "compiled" if self._lib is not None else "numpy"

    def _bind_kernel(self) -> tuple:
        lib = self._lib
        # a function object of this model's own that keeps the GIL (the arrays it writes
        # are the model's; releasing and taking the GIL back costs more than the call)
        fn = ctypes.PYFUNCTYPE(ctypes.c_int, *(ctypes.c_void_p,) * 2, ctypes.c_int64,
                               *(ctypes.c_void_p,) * 5)(("cavity_run", lib))
        layout = lib["cavity_run_layout"]
        layout.argtypes, layout.restype = (ctypes.c_int64,), ctypes.c_int64
        if (layout(0), layout(1)) != (len(_RUN_DOUBLES), len(_RUN_LONGS)):
            raise RuntimeError("csrc/slices.c and model.py disagree on cavity_run's layout")
        sto, prm = self._store, self.params
        d = np.zeros(len(_RUN_DOUBLES))
        ints = np.zeros(len(_RUN_LONGS), dtype=np.int64)
        # the constants, in the order and with the expressions of _consts and GasLaw
        gas = self._gas
        d[16:31] = (prm.dt, self._consts[2], prm.cavitator_area, prm.closure_area,
                    prm.rho * prm.gravity, prm.p_surface, prm.p_vapour, prm.cx0,
                    0.5 * prm.gravity, gas.rho, gas.rt, gas.min_sigma_c, gas.dn, gas.g,
                    gas.gamma)
        ints[8:12] = (prm.slice_every, sto.max_slices, int(gas.s_ref_is_cavity),
                      int(gas.twin_vortex))
        ptr = compiled.pointer
        args = (ptr(sto.birth), ptr(sto.state), sto.cap, ptr(sto.tmp_a), ptr(sto.tmp_b),
                ptr(sto.cum), ptr(d), ptr(ints))
        return fn, args, d, ints

    def _bind_rows(self) -> tuple:
        # Row views and 0-d constants made once: creating them costs as much per step as the
        # arithmetic on ~260 slices.
        sto, prm = self._store, self.params
        b, z = sto.birth, sto.state
        consts = (0.5, prm.cavitator_area, prm.closure_area, 0.5 * prm.gravity)
        return (b, z, b[st.X], b[st.P], b[st.PKD], b[st.VOD], b[st.FY:st.FZ + 1], z[st.S],
                z[st.D], z[st.W], z[st.HY:st.HZ + 1], z[st.UYD:st.UZD + 1], z[st.UYD],
                sto.tmp_a, sto.tmp_b, sto.cum, sto.mask) + tuple(np.array(c) for c in consts)

    # ------------------------------------------------------------------ set-up
    def initialize(self, inputs: CavityInputs) -> None:
        """Reset to t = 0 and build the initial cavity for `inputs`: the steady cavity
        (params.initial_state = "steady") or none at all ("empty", growth from nothing)."""
        u = unpack(inputs)
        prm = self.params
        self._store.reset()
        sc = self._sc
        for key in _SCALARS:
            sc[key] = 0.0
        sc["dt"] = prm.dt
        sc["x"], sc["y"], sc["z"] = u[0], u[1], u[2]
        self._step = 0
        self._regime = NATURAL
        self._check_ambient(u, 0)
        if prm.initial_state == "steady":
            self._build_steady(u)
        self._initialized = True
        self._refresh_pressure(u)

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
        sc = self._sc
        # Start one cavity age back along the held velocity, so that the run ends at t = 0
        # with the cavitator at the given position.
        back = n * prm.dt
        start = (u[0] - u[3] * back, u[1] - u[4] * back, u[2] - u[5] * back) + u[3:]
        self._step = -n
        sc["path"] = -speed * back
        sc["p_c"], sc["p_g"] = p_c, p_c - prm.p_vapour
        sc["sigma_c"], sc["speed"] = sigma_c, speed
        self._run(n, start, frozen=True)
        if not self._store.has_marker:
            raise ModelValidityError(
                f"the steady cavity for the initial inputs did not close within "
                f"max_slices = {prm.max_slices} slices (sigma_c = {sigma_c:.4g})"
            )
        sc["mass"] = max(sc["p_g"], 0.0) * sc["volume"] / prm.gas_rt
        sc["injected"] = sc["leaked"] = sc["vented"] = 0.0

    # ----------------------------------------------------------------- stepping
    def advance(self, duration: float, inputs: CavityInputs) -> None:
        """Advance by `duration` s with `inputs` held (velocity, attitude, force and
        ventilation constant; position extrapolated along the velocity)."""
        if not self._initialized:
            raise ModelInputError("advance() called before initialize() or after a "
                                  "ModelValidityError (call initialize or set_state first)")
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
        u = unpack(inputs)
        self._check_ambient(u, n)
        self._refresh_pressure(u)
        try:
            self._run(n, u, frozen=False)
        except ModelValidityError:
            # The step stopped half way: the state is not consistent any more.
            self._initialized = False
            raise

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
        sc = self._sc
        sc["x"], sc["y"], sc["z"] = u[0], u[1], u[2]
        speed = math.sqrt(u[3] * u[3] + u[4] * u[4] + u[5] * u[5])
        self._apply_gas(self._ambient(u, u[1]), speed)

    def _apply_gas(self, p_inf: float, speed: float) -> None:
        sc = self._sc
        (mass, vented, p_g, sigma_v, sigma_c, q_out, m_out,
         regime) = self._gas.state(sc["mass"], sc["volume"], sc["s_max"], p_inf, speed)
        sc["mass"] = mass
        sc["vented"] += vented
        sc["leaked"] += vented
        sc["speed"], sc["p_inf"], sc["p_g"] = speed, p_inf, p_g
        sc["p_c"] = self.params.p_vapour + p_g
        sc["sigma_v"], sc["sigma_c"], sc["q_out"], sc["m_out"] = sigma_v, sigma_c, q_out, m_out
        self._regime = regime

    def _held(self, u: tuple[float, ...]) -> tuple[float, ...]:
        """What the steps of an advance hold, in the order of the kernel's input block
        (_RUN_INPUTS): position, velocity, the side force's per-slice terms, p_override
        (nan: hydrostatic), speed, dynamic pressure, slice-birth factors, injected mass."""
        x0, y0, z0, vx, vy, vz, phi, theta, psi, fx, fy, fz, mdot, p_override = u
        dt, rho, rate_c, sn = self.params.dt, self.params.rho, self._consts[3], self._consts[4]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        fy_l, fz_l = drift_force(self.params.drift_force, (vx, vy, vz), (phi, theta, psi),
                                 (fx, fy, fz))
        # stored per slice as -F / rho
        fy_r, fz_r = -fy_l / rho, -fz_l / rho
        q = 0.5 * rho * speed * speed
        rate_fac = rate_c * speed * dt
        two_v_over_dt = 2.0 * speed / dt  # den = 2 V S / dt gives half-step increments
        # Drift rate at birth (nothing ahead yet, S = Sn): the trapezoid's first half step.
        u_birth_y, u_birth_z = fy_r / (two_v_over_dt * sn), fz_r / (two_v_over_dt * sn)
        return (x0, y0, z0, vx, vy, vz, fy_r, fz_r, p_override, speed, q, rate_fac,
                two_v_over_dt, u_birth_y, u_birth_z, mdot * dt)

    def _run(self, n: int, u: tuple[float, ...], frozen: bool) -> None:
        """n internal steps with inputs u held. frozen=True keeps p_c fixed (steady pre-roll)."""
        held = self._held(u)
        if self._kernel is not None:
            self._run_compiled(n, held, frozen)
        else:
            self._run_numpy(n, held, frozen)

    def _run_compiled(self, n: int, held: tuple[float, ...], frozen: bool) -> None:
        """_run_numpy's steps in csrc/slices.c: the same numbers, bit for bit."""
        fn, args, d, ints = self._kernel
        sto, sc = self._store, self._sc
        d[_RUN_INPUTS] = held
        d[_RUN_STATE] = (sc["path"], sc["mass"], sc["injected"], sc["leaked"], sc["vented"],
                         sc["p_c"], sc["m_out"], sc["volume"], sc["s_max"],
                         sc["path_closure"], sc["x_closure"])
        ints[0:8] = (0, n, self._step, sto.lo, sto.n_open, sto.has_marker, frozen,
                     held[8] == held[8])
        ints[13] = 0
        status = fn(*args)
        while status == _RUN_NEED_ROOM:
            sto.lo, sto.n_open, sto.has_marker = ints.item(3), ints.item(4), bool(ints.item(5))
            sto.make_room()
            ints[3] = sto.lo
            status = fn(*args)
        if status == _RUN_BAD_LAYOUT:  # nothing was changed
            raise RuntimeError(f"slice store indices out of range (lo {sto.lo}, open "
                               f"{sto.n_open}, marker {sto.has_marker}, capacity {sto.cap})")
        step, lo, n_open, has_marker = ints[2:6].tolist()
        dt = self.params.dt
        if status == _RUN_BAD_VOLUME:
            self._fail(f"cavity volume became {d.item(38)} at t = {step * dt:.6g} s")
        if status == _RUN_BAD_PRESSURE:
            self._fail(f"cavity pressure became {d.item(36)} at t = {step * dt:.6g} s")
        (path, mass, injected, leaked, vented, p_c, m_out, vol, s_max, p_cl, x_cl, p_inf,
         p_g, sigma_v, sigma_c, q_out) = d[31:47].tolist()
        gas_out = ((mass, 0.0, p_g, sigma_v, sigma_c, q_out, m_out, ints.item(12))
                   if ints.item(13) else None)
        sto.lo, sto.n_open, sto.has_marker = lo, n_open, bool(has_marker)
        self._finish(n, held, step, path, injected, mass, leaked, vented, vol, s_max, p_cl,
                     x_cl, p_inf, p_c, gas_out)

    def _finish(self, n: int, held: tuple[float, ...], step: int, path: float,
                injected: float, mass: float, leaked: float, vented: float, vol: float,
                s_max: float, p_cl: float, x_cl: float, p_inf: float, p_c: float,
                gas_out: tuple | None) -> None:
        """The state after an advance's steps, written back (both code paths)."""
        sc, dt = self._sc, self.params.dt
        x0, y0, z0, vx, vy, vz = held[:6]
        self._step = step
        sc["path"], sc["injected"], sc["mass"], sc["leaked"], sc["vented"] = (
            path, injected, mass, leaked, vented)
        sc["volume"], sc["s_max"], sc["length"] = vol, s_max, path - p_cl
        sc["path_closure"], sc["x_closure"] = p_cl, x_cl
        sc["x"], sc["y"], sc["z"] = x0 + vx * n * dt, y0 + vy * n * dt, z0 + vz * n * dt
        sc["speed"] = held[9]
        if gas_out is not None:
            sc["p_inf"] = p_inf
            sc["p_g"], sc["sigma_v"], sc["sigma_c"], sc["q_out"], sc["m_out"] = gas_out[2:7]
            sc["p_c"] = p_c
            self._regime = gas_out[7]

    def _run_numpy(self, n: int, held: tuple[float, ...], frozen: bool) -> None:
        """The reference steps (numpy on the live slices); see the module docstring."""
        sto = self._store
        sc = self._sc
        (x0, y0, z0, vx, vy, vz, fy_r, fz_r, p_override, speed, q, rate_fac, two_v_over_dt,
         u_birth_y, u_birth_z, inj) = held
        override = p_override == p_override
        (dt, rho, pkd_fac, rate_c, sn, s_close, every, rho_grav, p_surf, p_v, cx0,
         max_slices) = self._consts
        gas = self._gas.state
        (birth, state, r_x, r_p, r_pkd, r_vod, r_f2, r_s, r_d, r_w, r_h2, r_u2, r_uy,
         tmp_a, tmp_b, cum_row, mask_row, c_half, c_sn, c_close, c_g) = self._rows
        accumulate, reduce_max = np.add.accumulate, np.maximum.reduce
        add, subtract, multiply, divide, maximum, less_equal = (
            np.add, np.subtract, np.multiply, np.divide, np.maximum, np.less_equal)
        step, path = self._step, sc["path"]
        mass, injected, leaked, vented = sc["mass"], sc["injected"], sc["leaked"], sc["vented"]
        p_c, m_out = sc["p_c"], sc["m_out"]
        lo, n_open, has_marker = sto.lo, sto.n_open, sto.has_marker
        vol, s_max, p_cl, x_cl = sc["volume"], sc["s_max"], sc["path_closure"], sc["x_closure"]
        gas_out = None
        p_inf = sc["p_inf"]
        for k in range(n):
            # Step 2: birth at the cavitator, Cx from the birth sigma_c.
            if step % every == 0:
                t_k = k * dt
                yb = y0 + vy * t_k
                p_b = p_override if override else p_surf - rho_grav * yb
                sigma_b = (p_b - p_c) / q
                # Only a steady pre-roll climbing faster than its held p_c allows could
                # give sigma_b < 0; clamp rather than take the root of a negative Cx.
                cx = cx0 * (1.0 + sigma_b) if sigma_b > 0.0 else cx0
                if lo <= 1 or n_open >= max_slices:
                    sto.lo, sto.n_open, sto.has_marker = lo, n_open, has_marker
                    sto.make_room()
                    lo = sto.lo
                lo -= 1
                birth[:, lo] = (step * dt, x0 + vx * t_k, yb, z0 + vz * t_k, path, speed, p_b,
                                pkd_fac * p_b, two_v_over_dt, fy_r, fz_r, cx)
                state[:, lo] = (sn, rate_fac * math.sqrt(cx), 0.0, 0.0, 0.0, u_birth_y, u_birth_z)
                n_open += 1
            hi = lo + n_open + 1 if has_marker else lo + n_open
            if hi == lo:
                step += 1
                path += speed * dt
                continue
            # Step 4: S += D - dt^2 a / 2, D -= dt^2 a, with D = dt dS/dt and
            # a = k (p_inf_i - p_c) / rho: exact while p_c is held over the step. The closed
            # marker is advanced too, so the closure interpolation sees one time level.
            a = tmp_a[lo:hi]
            subtract(r_pkd[lo:hi], pkd_fac * p_c, a)
            d = r_d[lo:hi]
            d -= a
            a *= c_half
            s = r_s[lo:hi]
            s += d
            s += a
            if not frozen:
                leak = m_out * dt
                if leak > mass + inj:
                    leak = mass + inj
                mass = mass + inj - leak
                injected += inj
                leaked += leak
            step += 1
            path += speed * dt
            r_w[lo] = path - r_p.item(lo)
            # Step 5: the closure is the first closed slice counted from the cavitator (the
            # marker itself when nothing new closed).
            msk = mask_row[lo:hi]
            less_equal(s, c_close, msk)
            j = int(msk.argmax())
            # Trapezoid volume over each slice's gap w to its younger neighbour (or to the
            # cavitator, whose section Sn sits in the free column lo - 1): cum = 2 Vol_ahead.
            r_s[lo - 1] = sn
            w = r_w[lo:hi]
            sw = tmp_b[lo:hi]
            multiply(s, w, sw)
            multiply(r_s[lo - 1:hi - 1], w, a)
            sw += a
            cum = cum_row[lo:hi]
            accumulate(sw, 0, None, cum)
            shed = 0.0
            if msk.item(j) and j < n_open:
                if j < n_open - 1:
                    shed = 0.5 * (cum.item(n_open - 1) - cum.item(j))  # pinched-off bubble
                n_open, has_marker = j, True
            # Axis drift (paper Eq. 2 corrected): u_y = (g Vol_ahead - F_y/rho) / (V S),
            # u_z = -F_z/rho / (V S), with S >= Sn bounding 1/R^2 near closure; h advances
            # by the trapezoid rule, so u2 holds half-step increments u dt / 2. Computed on
            # all live slices: the extra ones are the marker and slices that just left.
            h2 = r_h2[:, lo:hi]
            u2 = r_u2[:, lo:hi]
            h2 += u2
            maximum(s, c_sn, out=a)
            a *= r_vod[lo:hi]
            divide(r_f2[:, lo:hi], a, u2)
            multiply(cum, c_g, sw)
            sw /= a
            add(u2[0], sw, u2[0])  # u2[0] is u_y's row
            h2 += u2
            if n_open:
                io = lo + n_open - 1
                vol = 0.5 * cum.item(n_open - 1)
                s_max = float(reduce_max(s))
                if has_marker:
                    s_o, s_m = r_s.item(io), r_s.item(io + 1)
                    f = (s_o - s_close) / (s_o - s_m) if s_o > s_m else 1.0
                    f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
                    p_o = r_p.item(io)
                    p_cl = p_o - f * (p_o - r_p.item(io + 1))
                    x_o = r_x.item(io)
                    x_cl = x_o + f * (r_x.item(io + 1) - x_o)
                    vol += 0.5 * (s_o + s_close) * (p_o - p_cl)
                else:
                    p_cl, x_cl = r_p.item(io), r_x.item(io)
            else:
                vol, s_max, p_cl, x_cl = 0.0, 0.0, path, x0 + vx * (k + 1) * dt
            if not math.isfinite(vol):
                self._fail(f"cavity volume became {vol} at t = {step * dt:.6g} s")
            if shed > 0.0 and mass > 0.0:
                lost = mass * shed / (vol + shed)
                mass -= lost
                leaked += lost
                vented += lost
            if not frozen:
                # Step 3 for the next step: pressure and leakage of the new state.
                p_inf = p_override if override else p_surf - rho_grav * (y0 + vy * (k + 1) * dt)
                gas_out = gas(mass, vol, s_max, p_inf, speed)
                mass = gas_out[0]
                leaked += gas_out[1]
                vented += gas_out[1]
                p_c = p_v + gas_out[2]
                m_out = gas_out[6]
                if not math.isfinite(p_c):
                    self._fail(f"cavity pressure became {p_c} at t = {step * dt:.6g} s")
        sto.lo, sto.n_open, sto.has_marker = lo, n_open, has_marker
        self._finish(n, held, step, path, injected, mass, leaked, vented, vol, s_max, p_cl,
                     x_cl, p_inf, p_c, gas_out)

    def _fail(self, what: str) -> None:
        self._initialized = False
        raise ModelValidityError(f"cavity model blew up: {what} (state discarded; reinitialize)")

    # ------------------------------------------------------------------ outputs
    @property
    def time(self) -> float:
        """Model time, s (t = 0 at initialize)."""
        return self._step * self.params.dt

    @property
    def cavitator_position(self) -> np.ndarray:
        """Where the model's cavitator is now (launch frame, m): the last input position
        moved along the held velocity to the model time."""
        sc = self._sc
        return np.array([sc["x"], sc["y"], sc["z"]])

    @property
    def length(self) -> float:
        """Cavity length, m: path distance from the cavitator to the interpolated closure."""
        return self._sc["length"]

    @property
    def max_diameter(self) -> float:
        """Largest slice diameter, m."""
        return 2.0 * math.sqrt(self._sc["s_max"] / math.pi)

    @property
    def volume(self) -> float:
        """Cavity volume, m^3."""
        return self._sc["volume"]

    @property
    def pressure(self) -> float:
        """Cavity pressure p_c = p_g + p_v, Pa."""
        return self._sc["p_c"]

    @property
    def gas_pressure(self) -> float:
        """Partial pressure of the injected gas p_g, Pa."""
        return self._sc["p_g"]

    @property
    def gas_mass(self) -> float:
        """Gas mass in the cavity, kg."""
        return self._sc["mass"]

    @property
    def sigma_c(self) -> float:
        """Cavity cavitation number 2 (p_inf - p_c) / (rho V^2) at the cavitator."""
        return self._sc["sigma_c"]

    @property
    def sigma_v(self) -> float:
        """Vapour cavitation number 2 (p_inf - p_v) / (rho V^2) at the cavitator."""
        return self._sc["sigma_v"]

    @property
    def ambient_pressure(self) -> float:
        """Ambient pressure at the cavitator (hydrostatic or the override), Pa."""
        return self._sc["p_inf"]

    @property
    def leakage_volume_flow(self) -> float:
        """Q_out at cavity conditions, m^3/s."""
        return self._sc["q_out"]

    @property
    def leakage_mass_flow(self) -> float:
        """rho_g Q_out, kg/s."""
        return self._sc["m_out"]

    @property
    def regime(self) -> int:
        """0 natural (no gas), 1 re-entrant jet, 2 twin vortex."""
        return self._regime

    @property
    def injected_mass_total(self) -> float:
        """Gas injected since initialize, kg."""
        return self._sc["injected"]

    @property
    def leaked_mass_total(self) -> float:
        """Gas lost since initialize (leakage + blow-off + pinched-off bubbles), kg."""
        return self._sc["leaked"]

    @property
    def vented_mass_total(self) -> float:
        """Part of leaked_mass_total lost by blow-off and pinch-off, kg."""
        return self._sc["vented"]

    @property
    def n_slices(self) -> int:
        """Number of open slices."""
        return self._store.n_open

    @property
    def closed(self) -> bool:
        """True once the cavity has a closure (False while it grows from nothing)."""
        return self._store.has_marker

    @property
    def collapsed(self) -> bool:
        """True when the cavity is shorter than the body (planing laws invalid)."""
        return self._sc["length"] < self.params.body_length

    def station_geometry(self, inputs: CavityInputs) -> StationGeometry:
        """Cavity geometry at the body's stations for the current state and the pose in
        `inputs` (see StationGeometry)."""
        u = unpack(inputs)
        return station_geometry(self._store, self.params, u, self._sc["x_closure"],
                                lib=self._lib)

    def station_geometry_into(self, velocity: np.ndarray, attitude: np.ndarray,
                              out: np.ndarray) -> np.ndarray:
        """The station geometry for the pose at the model's time, written into `out` (6, K)
        in the order of StationGeometry's fields; returns `inside`. The cavitator is where
        the model has moved it (cavitator_position), with `velocity` and `attitude` (launch
        frame, rad) held: what station_geometry gives for that pose, without building it
        (the Cavity FMU's per-step path)."""
        sc = self._sc
        x, y, z = sc["x"], sc["y"], sc["z"]
        v = velocity.tolist() if type(velocity) is np.ndarray else None
        a = attitude.tolist() if type(attitude) is np.ndarray else None
        if (v is None or a is None or len(v) != 3 or len(a) != 3 or velocity.ndim != 1
                or attitude.ndim != 1 or type(v[0]) is not float or type(a[0]) is not float
                or not math.isfinite(x + y + z + v[0] + v[1] + v[2] + a[0] + a[1] + a[2])
                or v[0] <= 0.0):
            # anything unusual: the checked path, which names what is wrong
            u = unpack_pose(self.cavitator_position, velocity, attitude)
        else:
            u = (x, y, z, *v, *a)
        return station_geometry_into(self._store, self.params, u, sc["x_closure"], out,
                                     lib=self._lib)

    # -------------------------------------------------------------------- state
    def get_state(self) -> dict[str, np.ndarray]:
        """Every internal quantity, as numpy arrays (copies)."""
        out = self._store.get_state()
        out["scalars"] = np.array([self._sc[k] for k in _SCALARS])
        out["ints"] = np.array([self._step, self._regime, int(self._initialized)], dtype=np.int64)
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state from get_state (same params); advance then repeats bit for bit."""
        try:
            scalars = np.asarray(state["scalars"], dtype=float)
            ints = np.asarray(state["ints"], dtype=np.int64)
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelInputError(f"cavity state is incomplete or malformed ({exc!r})") from exc
        if scalars.shape != (len(_SCALARS),) or ints.shape != (len(_INTS),):
            raise ModelInputError(
                f"cavity state has {scalars.size} scalars and {ints.size} integers "
                f"(expected {len(_SCALARS)} and {len(_INTS)})"
            )
        if scalars[-1] != self.params.dt:
            raise ModelInputError(
                f"cavity state was saved with dt = {scalars[-1]!r} s "
                f"(this model: {self.params.dt!r})"
            )
        self._store.set_state(state)
        for key, value in zip(_SCALARS, scalars.tolist(), strict=True):
            self._sc[key] = value
        self._step, self._regime, init = (int(v) for v in ints)
        self._initialized = bool(init)


def drift_force(form: str, velocity: tuple[float, float, float],
                attitude: tuple[float, float, float],
                force_body: tuple[float, float, float]) -> tuple[float, float]:
    """The launch-frame (y, z) components of the cavitator force that drive the axis drift.

    form "normal": the force R_LB F (all three body components) less its part along the
    cavitator's velocity through the water, i.e. the lift of the disk; "side": the body
    side force [0, F_y, F_z] rotated into the launch frame. R_LB = Ry(psi) Rz(theta) Rx(phi)
    (fmus/common/frames.py), written out."""
    phi, theta, psi = attitude
    fx, fy, fz = force_body
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st_ = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # rows 2-3, columns 2-3 of R_LB: the side force
    f_y = ct * cf * fy - ct * sf * fz
    f_z = (sp * st_ * cf + cp * sf) * fy + (cp * cf - sp * st_ * sf) * fz
    if form == "side":
        return f_y, f_z
    f_x = cp * ct * fx + (sp * sf - cp * st_ * cf) * fy + (cp * st_ * sf + sp * cf) * fz
    f_y += st_ * fx
    f_z += -sp * ct * fx
    vx, vy, vz = velocity
    along = (f_x * vx + f_y * vy + f_z * vz) / (vx * vx + vy * vy + vz * vz)
    return f_y - along * vy, f_z - along * vz


def steady_age(sigma_c: float, speed: float, params: CavityParams) -> float:
    """Age, s, at which a slice of the steady cavity at sigma_c closes."""
    from .correlations import icsep_length  # local: keeps the module's import list short

    return icsep_length(sigma_c, params.cavitator_diameter, params.cx0, params.icsep_a,
                        params.closure) / speed
