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

Two implementations: `paryshev_section_forces` is the readable reference (used for the
outputs and the tests); `ParyshevForm` expands the same force into a quadratic form in the
vehicle's velocities whose coefficients are fixed for an advance() call (the cavity inputs
are held), so that an RK4 stage costs a handful of numpy calls.

Where the force is evaluated along the body: at the station of each section (the midpoint
rule, planing_integration "sections"), or at Gauss points over the wetted part of each
section (`WettedQuadrature`, "exact"): the cavity geometry between the stations is the
quadratic through three stations that the water-plane gradients already assume, and the
wetted edge is located where the interpolated immersion changes sign, so that the force
is continuous in the immersion. Both feed the same ParyshevForm (its columns are points
along the body with their weights), so the integrator does not depend on the choice.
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

# The force of one section, along y_m and z_m, is a quadratic form in the plane velocities
# (V_y, V_z, V_R, 1) (1 for the linear terms): F_axis = sum_ab A_axis[a, b] V_a V_b. Its
# nonzero entries are linear in the per-section features
#     feats = [k_y e1, k_y/l, rs2 e1, rs2/l, m_r e1, m_r/l, (m_y - m_z)/l,
#              sigma_b m_y, sigma_b m_z, sigma_b m_r]
# with k_y = 2 rho S_b (1 - u), rs2 = 2 rho S_b, e1 = eps/l^2 (derivation: docs/vehicle.md):
#     y_m: V_y^2 -k_y e1, V_z^2 -(m_y - m_z)/l, V_R^2 -rs2/l, V_R V_y -(k_y/l + rs2 e1),
#          V_y -sigma_b m_y, V_R -sigma_b m_r
#     z_m: V_y V_z -(m_r e1 + (m_y - m_z)/l), V_z V_R -2 m_r/l, V_z -sigma_b m_z
# _A_OF_FEATS maps feats to the 2 x 16 entries of (A_y, A_z), flattened.
_A_OF_FEATS = np.zeros((2, 4, 4, 10))
for (_ax, _a, _b), _row in {
    (0, 0, 0): {0: 1.0},
    (0, 1, 1): {6: 1.0},
    (0, 2, 2): {3: 1.0},
    (0, 2, 0): {1: 1.0, 2: 1.0},
    (0, 0, 3): {7: 1.0},
    (0, 2, 3): {9: 1.0},
    (1, 0, 1): {4: 1.0, 6: 1.0},
    (1, 1, 2): {5: 2.0},
    (1, 1, 3): {8: 1.0},
}.items():
    for _f, _v in _row.items():
        _A_OF_FEATS[_ax, _a, _b, _f] = -_v
_A_OF_FEATS = _A_OF_FEATS.reshape(32, 10)


_multiply, _matmul = np.multiply, np.matmul  # bound once: ParyshevForm.force runs 4x a step


def _point_forms(x: np.ndarray) -> np.ndarray:
    """Per point at body x: the linear forms (w_y, w_z, V_R, 1) on z = (1, vx, vy, vz, wy,
    wz), with the columns 0 and 1 left for ParyshevForm.prepare to fill from the inputs."""
    b = np.zeros((x.size, 4, 6))
    b[:, 0, 2] = 1.0
    b[:, 0, 5] = x
    b[:, 1, 3] = 1.0
    b[:, 1, 4] = -x
    b[:, 3, 0] = 1.0
    return b


def _point_moments(x: np.ndarray) -> np.ndarray:
    """Per point: the columns 1, x, x^2 of ParyshevForm.prepare's sums (and 4 to fill)."""
    right = np.zeros((x.size, 7))
    right[:, 0] = 1.0
    right[:, 1] = x
    right[:, 2] = x * x
    return right


class ParyshevForm:
    """The Paryshev force of the wetted sections as a quadratic form, for one advance().

    With the cavity inputs held, each section's geometry (eps, h, y_m, added masses) is
    fixed and its force is a polynomial of degree two in the state z = (1, vx, vy, vz, wy,
    wz): the plane velocities (V_y, V_z, V_R, 1) = L z are linear in z and the force along
    y_m, z_m is a quadratic form in them. `prepare` sums the sections into q (4, 36), so
    that the generalized force (Fy, Fz, My, Mz) about the centre of mass is q (z z^T) +
    vx (...) + dvx ax: two numpy calls per RK4 stage.
    Not included: the acceleration-proportional reaction -M_a dw/dt, returned as `mass4`
    (4x4 on (dvy, dvz, dwy, dwz)) for the mass matrix, and `ax`, the coefficient of dvx,
    which the model knows first because the planing force has no axial component.

    Plane velocities from the station-following inputs (planing_frame "water_plane"):

        w   = v_section - axis_velocity - vx d(offset)/ds        (body y-z)
        V_R = -(radius_rate + vx d eps/ds)
        dV_R/dt = -(2 vx d(radius_rate)/ds + vx^2 d2eps/ds2 + dvx d eps/ds)
        dw/dt   = (dvy + x dwz, dvz - x dwy) + (-vx wz, vx wy)

    and zero gradients without the (-vx wz, vx wy) term for the "station" reading.
    """

    def __init__(self, x: np.ndarray) -> None:
        # per station: body-frame linear forms (w_y, w_z, V_R, 1) on z, columns 0 and 1
        # to be filled from the inputs; and the columns 1, x, x^2 of the sums below
        self._b = _point_forms(x)
        self._right = _point_moments(x)
        self._zz = np.empty((6, 6))
        self._zz_flat = self._zz.reshape(36)
        self._gen = np.empty(4)
        self._z = np.ones(6)
        self._z_column = self._z[:, None]
        self.q = np.zeros((4, 36))
        self.k_vx = self.k_vx2 = self.ax = [0.0] * 4
        self.conv = ((0.0, 0.0),) * 4
        self.mass4 = ((0.0,) * 4,) * 4

    def prepare(self, tw: np.ndarray, wet: np.ndarray | None, cone: bool, convective: bool,
                vx0: float) -> None:
        """tw: the station table's columns of the wetted stations, whose indices are wet; or
        (wet None) columns of any points along the body in the same table layout, T_X their
        body x and T_RHO_AREA rho S_b times their quadrature weight (WettedQuadrature).
        cone: a point has a sloping radius (T_SIGMA_B = 2 R_b'/R_b != 0), whose area growth
        in the plane uses the advance's initial speed vx0."""
        n = tw.shape[1]
        q2 = np.empty((2, n))  # (e1, 1/l)
        il = q2[1]
        np.divide(1.0, tw[T_L], out=il)
        u = tw[T_H] * il  # sin^2(B/2) = h/l
        yh = tw[T_OY:T_OZ + 1] * -il  # y_m = -offset/l: from the cavity centre outward
        cy, sy = yh
        p3 = np.empty((3, n))  # (k_y, rs2, m_r) with k_y = 2 rho S_b (1 - u)
        rs2 = np.multiply(tw[T_RHO_AREA], 2.0, out=p3[1])
        m_r = np.multiply(rs2, u, out=p3[2])
        np.subtract(rs2, m_r, out=p3[0])
        left = np.empty((7, n))
        m_z = np.multiply(m_r, 0.5 * u, out=left[2])
        m_y = np.subtract(m_r, m_z, out=left[3])
        dm = m_y - m_z
        np.multiply(tw[T_EPS], il * il, out=q2[0])
        feats = np.empty((10 if cone else 7, n))
        np.multiply(p3[:, None, :], q2[None, :, :], out=feats[:6].reshape(3, 2, n))
        np.multiply(dm, il, out=feats[6])
        if cone:
            # growth of the body section in the plane, dS_b/dt = sigma_b S_b
            sig = tw[T_SIGMA_B] * vx0
            np.multiply(sig, m_y, out=feats[7])
            np.multiply(sig, m_z, out=feats[8])
            np.multiply(sig, m_r, out=feats[9])

        # immersion-frame forms L: rows w_y, w_z rotated by E = [[cy, sy], [-sy, cy]]
        lf = self._b[wet] if wet is not None else _point_forms(tw[T_X])
        np.negative(tw[T_AY:T_AZ + 1].T, out=lf[:, :2, 0])
        np.negative(tw[T_RD], out=lf[:, 2, 0])
        np.negative(tw[T_OY_S:T_EPS_S + 1].T, out=lf[:, :3, 1])
        e = np.empty((n, 2, 2))
        e[:, 0] = yh.T
        e[:, 1, 0] = -sy
        e[:, 1, 1] = cy
        lf[:, :2] = e @ lf[:, :2]
        # rows 0, 1 of L on (vy, vz, wy, wz) are also the weights of a unit force along
        # y_m, z_m in (Fy, Fz, My, Mz) (virtual work)
        wts = lf[:, :2, 2:]
        # per section and axis: L^T A_axis L (6 x 6), then weighted into (Fy, Fz, My, Mz)
        per_axis = (feats.T @ _A_OF_FEATS[:, :feats.shape[0]].T).reshape(n, 2, 4, 4)
        lal = lf.transpose(0, 2, 1)[:, None] @ (per_axis @ lf[:, None])
        np.matmul(wts.reshape(-1, 4).T, lal.reshape(-1, 36), out=self.q)

        # one product for the added-mass sums and the m_R dV_R/dt terms:
        # rows dm cy^2, dm cy sy, m_z, m_y, m_r drd/ds, m_r deps/ds, m_r d2eps/ds2 against
        # columns 1, x, x^2 and the y_m weights
        np.multiply(dm * cy, yh, out=left[:2])
        np.multiply(m_r, tw[T_RD_S], out=left[4])
        np.multiply(m_r, tw[T_EPS_S:T_R_SS + 1], out=left[5:])
        right = self._right[wet] if wet is not None else _point_moments(tw[T_X])
        right[:, 3:] = wts[:, 0, :]
        s = (left @ right).tolist()
        self.k_vx = [2.0 * v for v in s[4][3:]]
        self.ax = s[5][3:]
        self.k_vx2 = s[6][3:]
        # tensor (Myy, Myz, Mzz) = (m_z + dm cy^2, dm cy sy, m_y - dm cy^2), moments 0..2
        yy0, yy1, yy2 = (s[2][j] + s[0][j] for j in range(3))
        yz0, yz1, yz2 = s[1][:3]
        zz0, zz1, zz2 = (s[3][j] - s[0][j] for j in range(3))
        # the convective part of -M_a dw/dt, summed into (Fy, Fz, My, Mz) = vx (a wy + b wz)
        if convective:
            self.conv = ((-yz0, yy0), (-zz0, yz0), (zz1, -yz1), (-yz1, yy1))
        else:
            self.conv = ((0.0, 0.0),) * 4
        # sum J^T M_a J with J = [[1, 0, 0, x], [0, 1, -x, 0]] on (dvy, dvz, dwy, dwz)
        self.mass4 = ((yy0, yz0, -yz1, yy1),
                      (yz0, zz0, -zz1, yz1),
                      (-yz1, -zz1, zz2, -yz2),
                      (yy1, yz1, -yz2, yy2))

    def force(self, vx: float, vy: float, vz: float, wy: float, wz: float,
              dvx: float) -> tuple[float, float, float, float]:
        """Generalized force (Fy, Fz, My, Mz) without the added-mass reaction."""
        z = self._z
        z[1] = vx
        z[2] = vy
        z[3] = vz
        z[4] = wy
        z[5] = wz
        _multiply(self._z_column, z, self._zz)
        _matmul(self.q, self._zz_flat, self._gen)
        fy, fz, my, mz = self._gen.tolist()
        (a0, b0), (a1, b1), (a2, b2), (a3, b3) = self.conv
        k1, k2, ka = self.k_vx, self.k_vx2, self.ax
        vx2 = vx * vx
        return (fy + vx * (a0 * wy + b0 * wz + k1[0]) + vx2 * k2[0] + dvx * ka[0],
                fz + vx * (a1 * wy + b1 * wz + k1[1]) + vx2 * k2[1] + dvx * ka[1],
                my + vx * (a2 * wy + b2 * wz + k1[2]) + vx2 * k2[2] + dvx * ka[2],
                mz + vx * (a3 * wy + b3 * wz + k1[3]) + vx2 * k2[3] + dvx * ka[3])


class LogvinovichForm:
    """The steady law applied at one section (the aftmost, standing for the transom), as a
    point force along -y_m with V^2 alpha = vx (V_n + V_R): alpha is the rate at which the
    immersion grows per unit of travel in the cross-flow plane. Clamped at zero: a steady
    planing surface that is leaving the wall pushes nothing. No added mass."""

    __slots__ = ("x", "cy", "sy", "c0", "c1", "r0", "r1", "coef", "mass4", "ax")

    def prepare(self, x: float, rho: float, r_body: float, eps: float, h: float,
                yhat: tuple[float, float], axis_v: tuple[float, float],
                off_s: tuple[float, float], rd: float, eps_s: float) -> None:
        cy, sy = yhat
        self.x, self.cy, self.sy = x, cy, sy
        # V_n = c0 + c1 vx + cy (vy + x wz) + sy (vz - x wy);  V_R = r0 + r1 vx
        self.c0 = -(cy * axis_v[0] + sy * axis_v[1])
        self.c1 = -(cy * off_s[0] + sy * off_s[1])
        self.r0, self.r1 = -rd, -eps_s
        self.coef = logvinovich_force(rho, r_body, eps, h, 1.0)
        self.mass4 = ((0.0,) * 4,) * 4
        self.ax = (0.0,) * 4

    def force(self, vx: float, vy: float, vz: float, wy: float, wz: float,
              dvx: float) -> tuple[float, float, float, float]:
        x, cy, sy = self.x, self.cy, self.sy
        v_n = self.c0 + self.c1 * vx + cy * (vy + x * wz) + sy * (vz - x * wy)
        f = self.coef * max(vx * (v_n + self.r0 + self.r1 * vx), 0.0)
        return (-f * cy, -f * sy, x * f * sy, -x * f * cy)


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
