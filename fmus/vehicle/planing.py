"""Planing force on the afterbody sections that touch the cavity wall.

Per unit length of the afterbody (paper Eqs. 12-15, signs restored: docs/vehicle.md):

    eps = R_cav - R_body,  h = l_bc - eps,  cos B = (eps - h) / (eps + h)
    F_y = -d/dt[ rho S_b (sin^2(B/2) (1 + cos^2(B/2)) V_y + 2 sin^2(B/2) V_R) ]
    F_z = -d/dt[ rho S_b sin^4(B/2) V_z ]

per unit length, in the immersion frame (y_m from the cavity centre toward the section
centre, z_m = x_body x y_m). With u = sin^2(B/2) = h / l_bc the three added masses are
m_y = rho S_b u (2 - u), m_z = rho S_b u^2 and m_R = 2 rho S_b u, and the rate of u is
du/dt = (eps V_n + V_R l_bc) / l_bc^2 = sin(B) dB/dt / 2, which stays finite at B = 0 and
B = pi where dB/dt alone does not.

The d/dt is read as the rate of the fluid momentum vector P = (m_y V_y + m_R V_R) y_m +
m_z V_z z_m in a cross-flow plane fixed in the water (slender-body, "independence"
reading of Paryshev's plane problem), so it includes the turning of y_m at
d(gamma)/dt = V_z / l_bc. The part m dV/dt proportional to the vehicle's acceleration is
returned separately as an added-mass tensor and solved with the rigid-body equations
(model.py); everything else is an explicit force. docs/vehicle.md has the derivation.

`paryshev_section_forces` is the force itself; `point_forces` feeds it the plane
velocities of points along the body from the station inputs, `added_mass_matrix` sums the
part proportional to the vehicle's acceleration. docs/physics.md §7 states the equations;
fmus/vehicle/csrc/dynamics.c repeats them for the compiled step, tested against these.

Where the force is evaluated along the body: at the station of each section (the midpoint
rule, planing_integration "sections"), or at Gauss points over the wetted part of each
section (`WettedQuadrature`, "exact"): the cavity geometry between the stations is the
quadratic through three stations that the water-plane gradients already assume, and the
wetted edge is located where the interpolated immersion changes sign, so that the force
is continuous in the immersion. Both give points in the station table's layout (columns
with their weights), so the loads do not depend on the choice.
"""

from __future__ import annotations

import math

import numpy as np

from .body import profile_radius, profile_slope


def immersion_geometry(r_cav: np.ndarray, r_body: np.ndarray,
                       l_bc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eps, h): nominal wall clearance R_cav - R_body and immersion depth l_bc - eps."""
    eps = np.asarray(r_cav, dtype=float) - np.asarray(r_body, dtype=float)
    return eps, np.asarray(l_bc, dtype=float) - eps


def cos_immersion_angle(eps: np.ndarray, h: np.ndarray) -> np.ndarray:
    """cos B = (eps - h) / (eps + h); B = 0 at first touch (h = 0), pi/2 at h = eps."""
    return (eps - h) / (eps + h)


def added_mass_coefficients(b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Added masses per rho S_b as functions of the immersion angle B:
    (sin^2(B/2) (1 + cos^2(B/2)), sin^4(B/2), 2 sin^2(B/2)) for V_y, V_z and V_R."""
    s2 = np.sin(np.asarray(b, dtype=float) / 2.0) ** 2
    return s2 * (2.0 - s2), s2 * s2, 2.0 * s2


def immersion_angle_rate(eps: np.ndarray, h: np.ndarray, v_n: np.ndarray,
                         v_r: np.ndarray) -> np.ndarray:
    """dB/dt = [(eps - h) V_n + (2 V_R + V_n)(eps + h)] / ((eps + h)^2 sin B), the exact
    derivative of cos B = (eps - h)/(eps + h) with d eps/dt = -V_R, dh/dt = V_R + V_n."""
    cb = cos_immersion_angle(eps, h)
    sb = np.sqrt(np.maximum(1.0 - cb * cb, 0.0))
    return ((eps - h) * v_n + (2.0 * v_r + v_n) * (eps + h)) / ((eps + h) ** 2 * sb)


def paryshev_section_forces(
    rho_area: np.ndarray, eps: np.ndarray, h: np.ndarray, yhat: np.ndarray, w: np.ndarray,
    dw: np.ndarray, v_r: np.ndarray, dv_r: np.ndarray, sigma_b: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Planing force on wetted sections (h > 0, eps > 0), reference form.

    rho_area: rho S_b times the section length (kg); yhat (2, K): unit immersion direction
    (cavity centre toward section centre) in body y-z; w (2, K): velocity of the section
    centre relative to the cavity centre in the cross-flow plane, body y-z; dw (2, K): its
    rate (including the vehicle's acceleration); v_r, dv_r: V_R = -d eps/dt and its rate;
    sigma_b: (dS_b/dt)/S_b in the plane (nonzero only where the body radius varies).
    Returns (f, f_m): the force in body y-z and in the immersion frame (y_m, z_m), (2, K).
    """
    l_bc = eps + h
    u = h / l_bc
    cy, sy = yhat[0], yhat[1]
    m_y = rho_area * u * (2.0 - u)
    m_z = rho_area * u * u
    m_r = 2.0 * rho_area * u
    v_y = cy * w[0] + sy * w[1]
    v_z = -sy * w[0] + cy * w[1]
    du = (eps * v_y + v_r * l_bc) / l_bc**2
    dm_y = 2.0 * rho_area * (1.0 - u) * du + sigma_b * m_y
    dm_z = 2.0 * rho_area * u * du + sigma_b * m_z
    dm_r = 2.0 * rho_area * du + sigma_b * m_r
    gamma_rate = v_z / l_bc
    # rates of the immersion-frame components of w: the frame turns at gamma_rate
    dv_y = cy * dw[0] + sy * dw[1] + gamma_rate * v_z
    dv_z = -sy * dw[0] + cy * dw[1] - gamma_rate * v_y
    p_y = m_y * v_y + m_r * v_r
    p_z = m_z * v_z
    dp_y = dm_y * v_y + m_y * dv_y + dm_r * v_r + m_r * dv_r
    dp_z = dm_z * v_z + m_z * dv_z
    # F = -dP/dt of P = p_y y_m + p_z z_m, with dy_m/dt = gamma_rate z_m, dz_m/dt = -gamma_rate y_m
    f_ym = -(dp_y - p_z * gamma_rate)
    f_zm = -(dp_z + p_y * gamma_rate)
    f = np.array([cy * f_ym - sy * f_zm, sy * f_ym + cy * f_zm])
    return f, np.array([f_ym, f_zm])


def added_mass_tensor(rho_area: np.ndarray, eps: np.ndarray, h: np.ndarray,
                      yhat: np.ndarray) -> np.ndarray:
    """Per-section added-mass tensor m_y y_m y_m^T + m_z z_m z_m^T in body y-z, (2, 2, K)."""
    u = h / (eps + h)
    m_z = rho_area * u * u
    dm = rho_area * u * (2.0 - u) - m_z
    t = dm * yhat[:, None, :] * yhat[None, :, :]
    t[0, 0] += m_z
    t[1, 1] += m_z
    return t


def logvinovich_force(rho: float, r_body: float, eps: float, h: float,
                      speed_sq_alpha: float) -> float:
    """Steady planing force magnitude (Logvinovich; Dzielski-Kurdila benchmark):
    rho pi R^2 V^2 alpha [1 - (R'/(h' + R'))^2] (1 + h')/(1 + 2 h'), R' = eps/R, h' = h/R.
    speed_sq_alpha is V^2 alpha. Positive pushes the body back toward the cavity axis."""
    if h <= 0.0:
        return 0.0
    hp = h / r_body
    ratio = eps / (eps + h)  # R'/(h' + R')
    return rho * math.pi * r_body**2 * speed_sq_alpha * (1.0 - ratio**2) * (1.0 + hp) / (
        1.0 + 2.0 * hp)


# Rows of the per-station table that model.py fills once per advance() and planing reads:
# body constants (filled at construction), the six cavity inputs in VehicleInputs order,
# their gradients along s, and the derived geometry.
(T_X, T_RHO_AREA, T_RB, T_RB_SLOPE, T_SIGMA_B,
 T_R, T_RD, T_OY, T_OZ, T_AY, T_AZ,
 T_R_S, T_RD_S, T_OY_S, T_OZ_S, T_EPS_S, T_R_SS,
 T_EPS, T_H, T_L) = range(20)
N_TABLE_ROWS = 20

def point_forces(tw: np.ndarray, v: np.ndarray, w: np.ndarray, acc: np.ndarray,
                 dw: np.ndarray, water_plane: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paryshev's force (2, n), body y-z, at the points tw (columns in the station-table
    layout: the wetted stations, or quadrature points with T_RHO_AREA = rho S_b times their
    weight), for the body velocity v, angular velocity w, acceleration acc and angular
    acceleration dw; with V_n and V_R. docs/physics.md §7, paper Eqs. 12-15.

    The plane velocities follow the station inputs (docs/vehicle.md, "Which d/dt"): in the
    water plane (planing_frame "water_plane") D/Dt = d/dt|station + v_x d/ds, so

        w_rel = v_section - axis_velocity - v_x d(offset)/ds     (body y-z)
        V_R   = -(radius_rate + v_x d eps/ds)
        dV_R/dt = -(2 v_x d(radius_rate)/ds + v_x^2 d2eps/ds2 + dv_x/dt d eps/ds)
        dw_rel/dt = (dv_y/dt + x dw_z/dt, dv_z/dt - x dw_y/dt) + (-v_x w_z, v_x w_y)

    and the literal station-following reading ("station") has no gradients and no
    convective term. The body-area growth of a sloping section in the plane is
    dS_b/dt = (2 R_b'/R_b) v_x S_b (T_SIGMA_B v_x).

    The force is linear in (acc, dw): with acc = (dv_x/dt, 0, 0) and dw = 0 it is the
    explicit part the equations of motion take (`explicit_planing_load`), the rest being
    -added_mass_matrix(tw) times the accelerations (docs/physics.md §8)."""
    vx = float(v[0])
    x = tw[T_X]
    yhat = -tw[T_OY:T_OZ + 1] / tw[T_L]
    rel = np.array([v[1] + x * w[2], v[2] - x * w[1]]) - tw[T_AY:T_AZ + 1] - (
        vx * tw[T_OY_S:T_OZ_S + 1])
    v_r = -(tw[T_RD] + vx * tw[T_EPS_S])
    v_n = yhat[0] * rel[0] + yhat[1] * rel[1]
    drel = np.array([acc[1] + x * dw[2], acc[2] - x * dw[1]])
    if water_plane:
        drel += np.array([-vx * w[2], vx * w[1]])[:, None]
    dv_r = -(2.0 * vx * tw[T_RD_S] + vx * vx * tw[T_R_SS] + acc[0] * tw[T_EPS_S])
    f, _ = paryshev_section_forces(tw[T_RHO_AREA], tw[T_EPS], tw[T_H], yhat, rel, drel, v_r,
                                   dv_r, tw[T_SIGMA_B] * vx)
    return f, v_n, v_r


def logvinovich_point_forces(tw: np.ndarray, rho: float, v: np.ndarray,
                             w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The steady law (`logvinovich_force`) at the points tw (the aftmost station, standing
    for the transom), as a force along -y_m with V^2 alpha = v_x (V_n + V_R): alpha is the
    rate at which the immersion grows per unit of travel in the cross-flow plane. Clamped
    at zero (a surface leaving the wall pushes nothing); no added mass. docs/physics.md §7."""
    zero = np.zeros(3)
    _, v_n, v_r = point_forces(tw, v, w, zero, zero, False)
    yhat = -tw[T_OY:T_OZ + 1] / tw[T_L]
    vx = float(v[0])
    mag = np.array([logvinovich_force(rho, float(tw[T_RB, j]), float(tw[T_EPS, j]),
                                      float(tw[T_H, j]), max(vx * float(v_n[j] + v_r[j]), 0.0))
                    for j in range(tw.shape[1])])
    return -mag * yhat, v_n, v_r


def generalized_force(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F_y, F_z, M_y, M_z) about the centre of mass of the forces f (2, n) applied on the
    axis at body x (Eq. 11: [x, 0, 0] x F = [0, -x F_z, x F_y])."""
    return np.array([f[0].sum(), f[1].sum(), -(x * f[1]).sum(), (x * f[0]).sum()])


def added_mass_matrix(tw: np.ndarray) -> np.ndarray:
    """The planing added mass on (dv_y, dv_z, dw_y, dw_z), 4 x 4: the sum over the points of
    J^T T J, T = added_mass_tensor, J = [[1, 0, 0, x], [0, 1, -x, 0]] (the point's plane
    acceleration dv + dw x [x, 0, 0]). Symmetric positive semi-definite (docs/physics.md §8)."""
    t = added_mass_tensor(tw[T_RHO_AREA], tw[T_EPS], tw[T_H], -tw[T_OY:T_OZ + 1] / tw[T_L])
    x = tw[T_X]
    n = x.size
    jac = np.zeros((n, 2, 4))
    jac[:, 0, 0] = 1.0
    jac[:, 0, 3] = x
    jac[:, 1, 1] = 1.0
    jac[:, 1, 2] = -x
    return np.einsum("nai,abn,nbj->ij", jac, t, jac)


_GAUSS = 1.0 / math.sqrt(3.0)  # two-point Gauss-Legendre abscissa on [-1, 1], weights 1


def _parabola_root(ha: np.ndarray, hm: np.ndarray, hb: np.ndarray) -> np.ndarray:
    """The root in [0, 1] of the parabola through (0, ha), (1/2, hm), (1, hb), where ha
    and hb have opposite signs (so exactly one root lies there): C + B t + A t^2 with
    C = ha, B = 4 hm - 3 ha - hb, A = 2 (ha + hb - 2 hm), by the cancellation-free form of
    the quadratic formula; where A vanishes, the root of the line."""
    b = 4.0 * hm - 3.0 * ha - hb
    a = 2.0 * (ha + hb - 2.0 * hm)
    disc = np.sqrt(np.maximum(b * b - 4.0 * a * ha, 0.0))
    q = -0.5 * (b + np.copysign(disc, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = ha / q
        t2 = q / a
    t = np.where((t1 >= 0.0) & (t1 <= 1.0), t1, t2)
    linear = ha / (ha - hb)  # the chord's root: a fallback that is always in [0, 1]
    return np.where((t >= 0.0) & (t <= 1.0), t, linear)


class WettedQuadrature:
    """Quadrature points over the wetted part of the afterbody (planing_integration "exact").

    Section i is the cell [s_i - ds_i/2, s_i + ds_i/2] around station i. Inside it every
    station input q (radius, its rate, offset, axis velocity) is the quadratic through the
    three stations of the gradient stencil (body.gradient_matrices), written about s_i:

        q(s) = q_i + q'_i d + q''_i d^2 / 2,   d = s - s_i,   q'_i = (D1 q)_i, q''_i = (D2 q)_i

    so that its slopes are the water-plane gradients the force already uses, evaluated where
    the point is. The immersion h(s) = |offset(s)| - (R_cav(s) - R_body(s)) is evaluated at
    the ends and the middle of `n_sub` equal sub-sections of each cell; where it changes
    sign across a sub-section the wetted edge is the root of the parabola through those
    three values (exactly one root lies between ends of opposite sign, so the edge moves
    continuously with the inputs; h is smooth there and the parabola is off by the order of
    h''' ds_sub^3). Two Gauss points then integrate the force over the wetted part of every
    sub-section. The force per unit length is finite at the wetted edge, so the integral
    grows continuously from zero as a section starts to wet.
    """

    def __init__(self, s: np.ndarray, lengths: np.ndarray, knots_s: np.ndarray,
                 knots_r: np.ndarray, rho: float, cg_s: float, n_sub: int) -> None:
        self.s = np.asarray(s, dtype=float)
        self.knots = (np.asarray(knots_s, dtype=float), np.asarray(knots_r, dtype=float))
        self.rho, self.cg_s, self.n_sub = float(rho), float(cg_s), int(n_sub)
        lengths = np.asarray(lengths, dtype=float)
        frac = np.arange(2 * self.n_sub + 1) / (2 * self.n_sub)
        # sub-section ends and middles as offsets d from the cell's station, (K, 2 n_sub + 1)
        self.d_samples = lengths[:, None] * (frac[None, :] - 0.5)
        self.rb_samples = profile_radius(self.s[:, None] + self.d_samples, *self.knots)
        self.d_lo = self.d_samples[:, 0:-1:2].ravel()
        self.d_hi = self.d_samples[:, 2::2].ravel()
        lo, hi = self.s - lengths / 2.0, self.s + lengths / 2.0
        ks, kr = self.knots
        slope = np.diff(kr) / np.diff(ks)
        # a sloping profile segment overlapping a cell: the body area grows in the plane
        self.cone = bool(any(
            slope[j] != 0.0 and np.any((np.minimum(hi, ks[j + 1]) - np.maximum(lo, ks[j])) > 0.0)
            for j in range(slope.size)))

    def points(self, rows: np.ndarray, d1: np.ndarray, d2: np.ndarray,
               water_plane: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """The wetted quadrature points as columns of a station-layout table
        (N_TABLE_ROWS, n) with T_RHO_AREA = rho S_b times the point's weight, and the index
        of each point's section; None when nothing is wetted. rows: the six station inputs
        (6, K); d1, d2: their first and second derivatives along s at the stations."""
        d = self.d_samples
        # rows 0..3 (radius, its rate, offset_y, offset_z); the rate's row is not used
        g = rows[:4, :, None] + d * (d1[:4, :, None] + (0.5 * d) * d2[:4, :, None])
        h = np.hypot(g[2], g[3]) - (g[0] - self.rb_samples)
        ha, hm, hb = h[:, 0:-1:2].ravel(), h[:, 1::2].ravel(), h[:, 2::2].ravel()
        wa, wb = ha > 0.0, hb > 0.0
        sel = np.flatnonzero(wa | wb)
        if sel.size == 0:
            return None
        da, db = self.d_lo[sel], self.d_hi[sel]
        lo, hi = da.copy(), db.copy()
        cell = sel // self.n_sub
        edge = np.flatnonzero(wa[sel] != wb[sel])
        if edge.size:
            j = sel[edge]
            root = da[edge] + (db[edge] - da[edge]) * _parabola_root(ha[j], hm[j], hb[j])
            lo[edge] = np.where(wa[j], da[edge], root)
            hi[edge] = np.where(wb[j], db[edge], root)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        dn = np.concatenate([mid - _GAUSS * half, mid + _GAUSS * half])
        weight = np.concatenate([half, half])
        cell = np.concatenate([cell, cell])
        return self._table(rows[:, cell], d1[:, cell], d2[:, cell], self.s[cell] + dn, dn,
                           weight, water_plane), cell

    def _table(self, q0: np.ndarray, q1: np.ndarray, q2: np.ndarray, s: np.ndarray,
               d: np.ndarray, weight: np.ndarray, water_plane: bool) -> np.ndarray:
        t = np.zeros((N_TABLE_ROWS, s.size))
        rb = profile_radius(s, *self.knots)
        slope = profile_slope(s, *self.knots)
        t[T_X] = self.cg_s - s
        t[T_RHO_AREA] = (self.rho * math.pi) * rb * rb * weight
        t[T_RB] = rb
        t[T_RB_SLOPE] = slope
        t[T_SIGMA_B] = 2.0 * slope / rb
        t[T_R:T_AZ + 1] = q0 + d * (q1 + (0.5 * d) * q2)
        if water_plane:
            t[T_R_S:T_OZ_S + 1] = q1[:4] + d * q2[:4]
            t[T_EPS_S] = t[T_R_S] - slope
            t[T_R_SS] = q2[0]
        np.subtract(t[T_R], rb, out=t[T_EPS])
        np.hypot(t[T_OY], t[T_OZ], out=t[T_L])
        np.subtract(t[T_L], t[T_EPS], out=t[T_H])
        # A Gauss point lies inside the wetted part, h > 0, up to the accuracy of the
        # wetted edge (and any dry dip of h narrower than a sub-section): such a point is
        # put on the wall, h = 0 and eps = l_bc, so that l_bc = eps + h holds for both forms
        dry = t[T_H] < 0.0
        if dry.any():
            t[T_EPS, dry] = t[T_L, dry]
            t[T_H, dry] = 0.0
        return t
