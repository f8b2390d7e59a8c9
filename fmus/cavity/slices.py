"""The cavity's cross-sections ("slices"): birth, independent expansion, closure, volume and
axis drift, in numpy on the live columns of the SliceStore (the reference the compiled
kernel csrc/cavity.c is tested against).

Each slice stays where the cavitator passed it (Logvinovich's independence principle) and
expands in its own plane under the pressure difference p_inf,i - p_c (paper Eq. 1,
docs/physics.md §2); its centre drifts with the cavitator's lift and the buoyancy of the
cavity ahead of it (paper Eq. 2 corrected, docs/physics.md §5). model.py calls these
functions in the order of the paper's Steps 2, 4 and 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import store as st
from .params import CavityParams


@dataclass(frozen=True)
class HeldInputs:
    """What every internal step of one advance holds (the inputs are held over it)."""

    x0: float
    y0: float
    z0: float
    vx: float
    vy: float
    vz: float
    speed: float
    q: float
    """Dynamic pressure rho V^2 / 2, Pa."""
    p_override: float
    """The ambient pressure override, Pa; nan: hydrostatic."""
    inj: float
    """Injected gas mass per step, mdot dt, kg."""
    fy_r: float
    fz_r: float
    """-F_n / rho: the drift-driving force (drift_force) as stored with each slice."""
    pkd_fac: float
    """k dt^2 / rho: a slice's step change of dt dS/dt is pkd_fac (p_inf,i - p_c)."""
    rate_fac: float
    """dt dS/dt of a new slice over sqrt(Cx): (2 pi / A) Rn V dt (docs/physics.md §2)."""
    two_v_over_dt: float
    u_birth_y: float
    u_birth_z: float
    """Half-step drift increments u dt / 2 of a new slice (S = Sn, nothing ahead of it)."""
    sn: float
    """The cavitator's area pi Rn^2, m^2: a new slice's, and the bound S >= Sn of the drift."""


def held_inputs(u: tuple[float, ...], params: CavityParams) -> HeldInputs:
    """The held quantities for the packed inputs `u` (inputs.INPUT_NAMES)."""
    x0, y0, z0, vx, vy, vz, phi, theta, psi, fx, fy, fz, mdot, p_override = u
    prm = params
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    f_y, f_z = drift_force(prm.drift_force, (vx, vy, vz), (phi, theta, psi), (fx, fy, fz))
    fy_r, fz_r = -f_y / prm.rho, -f_z / prm.rho
    two_v_over_dt = 2.0 * speed / prm.dt
    sn = prm.cavitator_area
    return HeldInputs(
        x0=x0, y0=y0, z0=z0, vx=vx, vy=vy, vz=vz, speed=speed, q=0.5 * prm.rho * speed * speed,
        p_override=p_override, inj=mdot * prm.dt, fy_r=fy_r, fz_r=fz_r,
        # d2S/dt2 = -k (p_inf - p_c) / rho, k = 4 pi / A^2 (Eq. 1, §2)
        pkd_fac=4.0 * math.pi / (prm.icsep_a * prm.icsep_a) / prm.rho * prm.dt * prm.dt,
        # dS/dt(0) = (2 pi / A) sqrt(Cx) Rn V (§2)
        rate_fac=2.0 * math.pi / prm.icsep_a * prm.cavitator_radius * speed * prm.dt,
        two_v_over_dt=two_v_over_dt,
        u_birth_y=fy_r / (two_v_over_dt * sn), u_birth_z=fz_r / (two_v_over_dt * sn), sn=sn)


def drift_force(form: str, velocity: tuple[float, float, float],
                attitude: tuple[float, float, float],
                force_body: tuple[float, float, float]) -> tuple[float, float]:
    """The launch-frame (y, z) components of the cavitator force that drive the axis drift
    (paper Eq. 2, docs/physics.md §5; docs/cavity.md "Axis drift").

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


def ambient_at(held: HeldInputs, params: CavityParams, y: float) -> float:
    """Ambient pressure at launch height y: the override, or hydrostatic p_surface - rho g y
    (docs/physics.md §1, §11: depth = -y)."""
    p = held.p_override
    return p if p == p else params.p_surface - params.rho * params.gravity * y


def birth(store: st.SliceStore, held: HeldInputs, params: CavityParams, k: int, step: int,
          path: float, p_c: float) -> None:
    """Step 2: a slice born at the cavitator, k steps into the advance, at its ambient
    pressure, with S = Sn, dS/dt = (2 pi / A) sqrt(Cx) Rn V and Cx = Cx0 (1 + sigma) from
    that pressure and the held p_c (docs/physics.md §1-2)."""
    dt = params.dt
    t_k = k * dt
    y_b = held.y0 + held.vy * t_k
    p_b = ambient_at(held, params, y_b)
    sigma_b = (p_b - p_c) / held.q
    # Only a steady pre-roll climbing faster than its held p_c allows could give
    # sigma_b < 0; clamp rather than take the root of a negative Cx.
    cx = params.cx0 * (1.0 + sigma_b) if sigma_b > 0.0 else params.cx0
    if store.lo <= 1 or store.n_open >= store.max_slices:
        store.make_room()
    lo = store.lo - 1
    store.lo = lo
    store.birth[:, lo] = (step * dt, held.x0 + held.vx * t_k, y_b, held.z0 + held.vz * t_k,
                          path, held.speed, p_b, held.pkd_fac * p_b, held.two_v_over_dt,
                          held.fy_r, held.fz_r, cx)
    store.state[:, lo] = (held.sn, held.rate_fac * math.sqrt(cx), 0.0, 0.0, 0.0,
                          held.u_birth_y, held.u_birth_z)
    store.n_open += 1


def expand(store: st.SliceStore, lo: int, hi: int, pkd_fac: float, p_c: float) -> None:
    """Step 4: every live section one step on for the held p_c, exactly (S is quadratic in
    time while p_c is held; paper Eq. 1, docs/physics.md §2):
    S += D - dt^2 a / 2, D -= dt^2 a, with D = dt dS/dt and a = k (p_inf,i - p_c) / rho.
    The closed marker is advanced too, so the closure interpolation sees one time level."""
    a = store.birth[st.PKD, lo:hi] - pkd_fac * p_c
    d = store.state[st.D, lo:hi]
    d -= a
    s = store.state[st.S, lo:hi]
    s += d
    s += 0.5 * a


def first_closed(store: st.SliceStore, lo: int, hi: int, s_close: float) -> int:
    """Step 5: index (from lo) of the first section, counted from the cavitator, whose area
    has fallen to the closure area; -1 when none has."""
    closed = np.flatnonzero(store.state[st.S, lo:hi] <= s_close)
    return int(closed[0]) if closed.size else -1


def doubled_volume_ahead(store: st.SliceStore, lo: int, hi: int, sn: float) -> np.ndarray:
    """2 Vol_ahead at every live section: the trapezoid rule over each section's gap w to
    its younger neighbour, the cavitator's section Sn closing the first gap."""
    s = store.state[st.S, lo:hi]
    w = store.state[st.W, lo:hi]
    ahead = np.empty_like(s)
    ahead[0] = sn
    ahead[1:] = s[:-1]
    return np.cumsum(s * w + ahead * w)


def drift(store: st.SliceStore, lo: int, hi: int, volume_ahead_2: np.ndarray,
          held: HeldInputs, params: CavityParams) -> None:
    """Axis drift (paper Eq. 2 corrected, docs/physics.md §5):
    u_y = (g Vol_ahead - F_n,y / rho) / (V S), u_z = -F_n,z / rho / (V S), S >= Sn bounding
    1/R^2 near closure. The centre h advances by the trapezoid rule: the state holds the
    half-step increments u dt / 2 (stored per slice: -F_n / rho and 2 V / dt)."""
    b, z = store.birth, store.state
    h = z[st.HY:st.HZ + 1, lo:hi]
    half_steps = z[st.UYD:st.UZD + 1, lo:hi]
    h += half_steps
    den = np.maximum(z[st.S, lo:hi], held.sn) * b[st.VOD, lo:hi]
    half_steps[0] = b[st.FY, lo:hi] / den + volume_ahead_2 * (0.5 * params.gravity) / den
    half_steps[1] = b[st.FZ, lo:hi] / den
    h += half_steps


def closure_point(store: st.SliceStore, s_close: float) -> tuple[float, float, float]:
    """The closure between the last open slice and the marker, interpolated linearly in S
    to the closure area: (path coordinate, launch x, the volume of the piece between the
    last open slice and the closure). Without a marker, the last open slice itself."""
    io = store.lo + store.n_open - 1
    b, s = store.birth, store.state[st.S]
    p_o, x_o = b[st.P, io], b[st.X, io]
    if not store.has_marker:
        return float(p_o), float(x_o), 0.0
    s_o, s_m = float(s[io]), float(s[io + 1])
    f = (s_o - s_close) / (s_o - s_m) if s_o > s_m else 1.0
    f = min(max(f, 0.0), 1.0)
    p_cl = p_o - f * (p_o - b[st.P, io + 1])
    x_cl = x_o + f * (b[st.X, io + 1] - x_o)
    return float(p_cl), float(x_cl), 0.5 * (s_o + s_close) * float(p_o - p_cl)
