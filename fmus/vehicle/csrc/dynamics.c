/* One advance of VehicleModel (fmus/vehicle/model.py) for Paryshev's planing law, compiled:
 * the preparation from the station inputs, the RK4 steps and the outputs, in one call.
 *
 * The numpy code (model.py, forces.py, planing.py, rigid_body.py, attitude.py) is the
 * reference and documents the physics; this file repeats its equations in plain C, each
 * cited to docs/physics.md, and is tested against it to a tolerance
 * (tests/fmus/vehicle/test_kernel.py), not bit for bit: sums and products may round
 * differently. Covered: Paryshev's force integrated over the wetted length
 * (planing_integration "exact", planing.WettedQuadrature, the default) or at the wetted
 * stations ("sections"), either planing frame, either thrust mode, any piecewise-linear
 * body profile. The Logvinovich law runs the numpy code.
 *
 * vehicle_step(m, controls_in, stations_in, controls, stations, y, n, done, out):
 *   controls_in (4: delta_h, delta_v, sigma, thrust), stations_in (6 x K, the rows of
 *   params.STATION_FIELDS): the new inputs; checked, prepared, then copied into the
 *   model's own controls and stations; y (13) advanced n RK4 steps in place (n = 0: the
 *   inputs only); out: model.OUTPUT_VECTOR's values at the end, then the K section
 *   immersions and the number of wetted stations.
 * Returns 0; 1 when a step became non-finite (y the last finite state, *done the steps
 * completed); 2 for a non-finite input, sigma <= -1 or a negative radius, 3 for a body
 * outside the cavity where it is wetted: for 2 and 3 nothing has changed, and model.py
 * lets the reference name the problem.
 */

#include <math.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    double mass, jx, jy, jz, gravity, rho, xc, cavitator_area, cx0, dt, cg_s;
    int64_t cancel_drag, water_plane, n_stations, n_sub, n_knots;
    int64_t sections;          /* planing_integration "sections": each wetted station */
    const double *station_s;   /* K */
    const double *lengths;     /* K: section lengths (the sections law's weights) */
    const double *station_rb;  /* K: body radius at the stations */
    const int64_t *stencil;    /* K: first of the three stations of each gradient stencil */
    const double *d1, *d2;     /* K x 3: their weights for d/ds and d2/ds2 */
    const double *d_samples;   /* K x (2 n_sub + 1): sub-section ends and middles, s - s_i */
    const double *rb_samples;  /* K x (2 n_sub + 1): body radius there */
    const double *knots_s, *knots_r;  /* the body profile */
    double *points;            /* (max(2 n_sub, 1) K) x N_POINT: the points, see below */
} vehicle_model;

enum { MAX_STATIONS = 64, MAX_SUB = 16 };

int64_t vehicle_model_size(void) { return (int64_t)sizeof(vehicle_model); }
int64_t vehicle_max_stations(void) { return MAX_STATIONS; }
int64_t vehicle_max_subsections(void) { return MAX_SUB; }

static const double PI = 3.14159265358979323846;

enum { R, RD, OY, OZ, AY, AZ, N_ROWS };  /* the station inputs */

/* What the derivative needs of one quadrature point, fixed over the advance */
enum {
    P_X,      /* body x */
    P_CY, P_SY,  /* y_m = -offset / l_bc: from the cavity centre toward the section */
    P_EPS, P_L, P_U,  /* eps, l_bc, u = sin^2(B/2) = h / l_bc */
    P_IL, P_E1,  /* 1 / l_bc, eps / l_bc^2 */
    P_RA,     /* rho S_b times the quadrature weight */
    P_MY, P_MZ, P_MR,  /* added masses rho S_b (u (2 - u), u^2, 2 u), weighted */
    P_KY,     /* 2 rho S_b (1 - u): d m_y / du */
    P_AY, P_AZ, P_OY_S, P_OZ_S, P_RD, P_EPS_S, P_RD_S, P_R_SS, P_SIGMA_B,
    N_POINT
};

int64_t vehicle_point_fields(void) { return N_POINT; }

typedef struct {
    const vehicle_model *m;
    int64_t n_points;
    double nc[3], kc, thrust;
    double minv[4][4];  /* inverse of diag(m, m, Jy, Jz) + added mass on (vy, vz, wy, wz) */
    double mass4[4][4];
} prepared;

/* ------------------------------------------------------------------ geometry */

/* body.profile_radius (np.interp) and profile_slope (the segment aft of a knot) */
static double profile_radius(const vehicle_model *m, double s)
{
    const double *ks = m->knots_s, *kr = m->knots_r;
    int64_t j, n = m->n_knots;
    if (s <= ks[0])
        return kr[0];
    if (s >= ks[n - 1])
        return kr[n - 1];
    for (j = 0; j < n - 2 && s >= ks[j + 1]; j++)
        ;
    return kr[j] + (kr[j + 1] - kr[j]) / (ks[j + 1] - ks[j]) * (s - ks[j]);
}

static double profile_slope(const vehicle_model *m, double s)
{
    const double *ks = m->knots_s, *kr = m->knots_r;
    int64_t j, n = m->n_knots;
    for (j = 0; j < n - 2 && s >= ks[j + 1]; j++)
        ;
    return (kr[j + 1] - kr[j]) / (ks[j + 1] - ks[j]);
}

/* planing._parabola_root: the root in [0, 1] of the parabola through (0, ha), (1/2, hm),
 * (1, hb), ha and hb of opposite signs; the chord's root where that fails */
static double parabola_root(double ha, double hm, double hb)
{
    double b = 4.0 * hm - 3.0 * ha - hb;
    double a = 2.0 * (ha + hb - 2.0 * hm);
    double disc = sqrt(fmax(b * b - 4.0 * a * ha, 0.0));
    double q = -0.5 * (b + copysign(disc, b));
    double t1 = ha / q, t2 = q / a, t;
    t = (t1 >= 0.0 && t1 <= 1.0) ? t1 : t2;
    return (t >= 0.0 && t <= 1.0) ? t : ha / (ha - hb);
}

/* One quadrature point of section i at d = s - s_i with weight w (docs/physics.md §7,
 * planing.WettedQuadrature._table); returns 0, or 3 when eps <= 0 where it is wetted. */
static int add_point(const vehicle_model *m, prepared *pr, const double *q0, const double *q1,
                     const double *q2, int64_t i, double d, double w)
{
    int64_t k = m->n_stations, r;
    double g[N_ROWS], s = m->station_s[i] + d, rb = profile_radius(m, s);
    double slope = profile_slope(m, s), eps, l, h;
    double *p = m->points + N_POINT * pr->n_points;
    for (r = 0; r < N_ROWS; r++)  /* the stations' quadratic: q + d (q' + d q''/2) */
        g[r] = q0[r * k + i] + d * (q1[r * k + i] + (0.5 * d) * q2[r * k + i]);
    eps = g[R] - rb;
    l = sqrt(g[OY] * g[OY] + g[OZ] * g[OZ]);
    h = l - eps;
    if (h < 0.0) {  /* inside the wetted part up to the edge's accuracy: put on the wall */
        eps = l;
        h = 0.0;
    }
    if (eps <= 0.0)
        return 3;
    p[P_X] = m->cg_s - s;
    p[P_CY] = -g[OY] / l;
    p[P_SY] = -g[OZ] / l;
    p[P_EPS] = eps;
    p[P_L] = l;
    p[P_U] = h / l;
    p[P_IL] = 1.0 / l;
    p[P_E1] = eps / (l * l);
    p[P_RA] = (m->rho * PI) * rb * rb * w;
    p[P_MY] = p[P_RA] * p[P_U] * (2.0 - p[P_U]);
    p[P_MZ] = p[P_RA] * p[P_U] * p[P_U];
    p[P_MR] = 2.0 * p[P_RA] * p[P_U];
    p[P_KY] = 2.0 * p[P_RA] * (1.0 - p[P_U]);
    p[P_AY] = g[AY];
    p[P_AZ] = g[AZ];
    p[P_RD] = g[RD];
    if (m->water_plane) {  /* water-plane gradients at the point */
        p[P_OY_S] = q1[OY * k + i] + d * q2[OY * k + i];
        p[P_OZ_S] = q1[OZ * k + i] + d * q2[OZ * k + i];
        p[P_RD_S] = q1[RD * k + i] + d * q2[RD * k + i];
        p[P_EPS_S] = q1[R * k + i] + d * q2[R * k + i] - slope;
        p[P_R_SS] = q2[R * k + i];
    } else {
        p[P_OY_S] = p[P_OZ_S] = p[P_RD_S] = p[P_EPS_S] = p[P_R_SS] = 0.0;
    }
    p[P_SIGMA_B] = 2.0 * slope / rb;
    pr->n_points++;
    return 0;
}

/* Invert a symmetric positive definite 4 x 4 matrix (Gauss-Jordan, no pivoting needed) */
static void inverse4(const double a_in[4][4], double inv[4][4])
{
    double a[4][4];
    int i, j, c;
    memcpy(a, a_in, sizeof a);
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++)
            inv[i][j] = i == j ? 1.0 : 0.0;
    for (c = 0; c < 4; c++) {
        double piv = a[c][c];
        for (j = 0; j < 4; j++) {
            a[c][j] /= piv;
            inv[c][j] /= piv;
        }
        for (i = 0; i < 4; i++) {
            double f = a[i][c];
            if (i == c || f == 0.0)
                continue;
            for (j = 0; j < 4; j++) {
                a[i][j] -= f * a[c][j];
                inv[i][j] -= f * inv[c][j];
            }
        }
    }
}

/* model._prepare for the exact law: check the inputs, the quadrature points, the added
 * mass (planing.added_mass_matrix) and the cavitator's normal and drag factor (§6). */
static int prepare(const vehicle_model *m, const double *controls, const double *st,
                   prepared *pr, double *immersion, int64_t *wetted)
{
    int64_t k = m->n_stations, ns = 2 * m->n_sub + 1, i, j, r;
    double d1[N_ROWS * MAX_STATIONS], d2[N_ROWS * MAX_STATIONS], sum = 0.0;
    double dh = controls[0], dv = controls[1], sigma = controls[2], ch;
    if (k > MAX_STATIONS || m->n_sub > MAX_SUB)
        return 2;  /* beyond this file's stack arrays (model.py does not bind it then) */
    for (i = 0; i < 4; i++)
        sum += controls[i];
    for (i = 0; i < N_ROWS * k; i++)
        sum += st[i];
    if (!isfinite(sum) || !(sigma > -1.0))
        return 2;
    *wetted = 0;
    for (i = 0; i < k; i++) {  /* station geometry: eps, l_bc, h (§7) */
        double eps = st[R * k + i] - m->station_rb[i];
        double oy = st[OY * k + i], oz = st[OZ * k + i], h = sqrt(oy * oy + oz * oz) - eps;
        if (st[R * k + i] < 0.0)
            return 2;
        if (eps <= 0.0 && h > 0.0)
            return 3;
        immersion[i] = h > 0.0 ? h : 0.0;
        *wetted += h > 0.0;
    }
    for (r = 0; r < N_ROWS; r++)  /* d/ds, d2/ds2 (body.gradient_matrices) */
        for (i = 0; i < k; i++) {
            int64_t f = m->stencil[i];
            double a = 0.0, b = 0.0;
            for (j = 0; j < 3 && f + j < k; j++) {
                a += m->d1[3 * i + j] * st[r * k + f + j];
                b += m->d2[3 * i + j] * st[r * k + f + j];
            }
            d1[r * k + i] = a;
            d2[r * k + i] = b;
        }
    pr->m = m;
    pr->n_points = 0;
    if (m->sections) {  /* the midpoint rule: each wetted station, weighted by its length */
        for (i = 0; i < k; i++)
            if (immersion[i] > 0.0 && add_point(m, pr, st, d1, d2, i, 0.0, m->lengths[i]))
                return 3;
        i = k;  /* no quadrature */
    } else {
        i = 0;
    }
    for (; i < k; i++) {  /* the wetted part of each sub-section, two Gauss points */
        const double *ds = m->d_samples + ns * i, *rbs = m->rb_samples + ns * i;
        double h[2 * MAX_SUB + 1];
        int64_t s;
        for (j = 0; j < ns; j++) {
            double d = ds[j], g[4];
            for (r = 0; r < 4; r++)
                g[r] = st[r * k + i] + d * (d1[r * k + i] + (0.5 * d) * d2[r * k + i]);
            h[j] = sqrt(g[OY] * g[OY] + g[OZ] * g[OZ]) - (g[R] - rbs[j]);
        }
        for (s = 0; s < m->n_sub; s++) {
            double ha = h[2 * s], hm = h[2 * s + 1], hb = h[2 * s + 2];
            double lo = ds[2 * s], hi = ds[2 * s + 2], mid, half, gauss = 1.0 / sqrt(3.0);
            if (!(ha > 0.0 || hb > 0.0))
                continue;
            if ((ha > 0.0) != (hb > 0.0)) {
                double root = lo + (hi - lo) * parabola_root(ha, hm, hb);
                if (ha > 0.0)
                    hi = root;
                else
                    lo = root;
            }
            mid = 0.5 * (lo + hi);
            half = 0.5 * (hi - lo);
            if (add_point(m, pr, st, d1, d2, i, mid - gauss * half, half)
                || add_point(m, pr, st, d1, d2, i, mid + gauss * half, half))
                return 3;
        }
    }
    {   /* added mass: sum of J^T (m_z I + (m_y - m_z) y_m y_m^T) J (§8) */
        double a[4][4] = {{0}};
        int64_t n;
        for (n = 0; n < pr->n_points; n++) {
            const double *p = m->points + N_POINT * n;
            double x = p[P_X], cy = p[P_CY], sy = p[P_SY];
            double mz = p[P_MZ], dm = p[P_MY] - mz;
            double tyy = mz + dm * cy * cy, tyz = dm * cy * sy, tzz = mz + dm * sy * sy;
            /* J = [[1, 0, 0, x], [0, 1, -x, 0]] on (dvy, dvz, dwy, dwz) */
            double jt[4][2] = {{1.0, 0.0}, {0.0, 1.0}, {0.0, -x}, {x, 0.0}};
            double t[2][2] = {{tyy, tyz}, {tyz, tzz}};
            int b, c;
            for (b = 0; b < 4; b++)
                for (c = 0; c < 4; c++)
                    a[b][c] += jt[b][0] * (t[0][0] * jt[c][0] + t[0][1] * jt[c][1])
                               + jt[b][1] * (t[1][0] * jt[c][0] + t[1][1] * jt[c][1]);
        }
        memcpy(pr->mass4, a, sizeof a);
        a[0][0] += m->mass;
        a[1][1] += m->mass;
        a[2][2] += m->jy;
        a[3][3] += m->jz;
        inverse4(a, pr->minv);
    }
    ch = cos(dh);  /* forces.cavitator_normal, Cx = Cx0 (1 + sigma) */
    pr->nc[0] = ch * cos(dv);
    pr->nc[1] = -sin(dh);
    pr->nc[2] = ch * sin(dv);
    pr->kc = m->cx0 * (1.0 + sigma) * 0.5 * m->rho * m->cavitator_area;
    pr->thrust = controls[3];
    return 0;
}

/* ------------------------------------------------------------------ dynamics */

/* Explicit planing load (Fy, Fz, My, Mz) of the points (planing.point_forces with the
 * accelerations (dvx, 0, 0) and dw = 0, paryshev_section_forces; §7) */
static void planing_load(const prepared *pr, const double *v, const double *w, double dvx,
                         double *gen)
{
    const vehicle_model *m = pr->m;
    double vx = v[0], cx = m->water_plane ? -vx * w[2] : 0.0;
    double cz = m->water_plane ? vx * w[1] : 0.0;
    int64_t n;
    gen[0] = gen[1] = gen[2] = gen[3] = 0.0;
    for (n = 0; n < pr->n_points; n++) {
        const double *p = m->points + N_POINT * n;
        double x = p[P_X], cy = p[P_CY], sy = p[P_SY], il = p[P_IL], ra = p[P_RA];
        double sigma_b = p[P_SIGMA_B] * vx;
        /* plane velocities relative to the cavity centre, and their explicit rates */
        double wy = v[1] + x * w[2] - p[P_AY] - vx * p[P_OY_S];
        double wz = v[2] - x * w[1] - p[P_AZ] - vx * p[P_OZ_S];
        double v_r = -(p[P_RD] + vx * p[P_EPS_S]);
        double dv_r = -(2.0 * vx * p[P_RD_S] + vx * vx * p[P_R_SS] + dvx * p[P_EPS_S]);
        /* added masses m_y, m_z, m_R and their rates (du/dt = (eps V_y + V_R l) / l^2) */
        double m_y = p[P_MY], m_z = p[P_MZ], m_r = p[P_MR];
        double v_y = cy * wy + sy * wz, v_z = -sy * wy + cy * wz;
        double du = p[P_E1] * v_y + v_r * il;
        double dm_y = p[P_KY] * du + sigma_b * m_y;
        double dm_z = m_r * du + sigma_b * m_z;  /* 2 rho S_b u du */
        double dm_r = 2.0 * ra * du + sigma_b * m_r;
        double gamma = v_z * il;  /* the immersion frame turns at V_z / l_bc */
        double dv_y = cy * cx + sy * cz + gamma * v_z;
        double dv_z = -sy * cx + cy * cz - gamma * v_y;
        double p_y = m_y * v_y + m_r * v_r, p_z = m_z * v_z;
        double dp_y = dm_y * v_y + m_y * dv_y + dm_r * v_r + m_r * dv_r;
        double dp_z = dm_z * v_z + m_z * dv_z;
        double f_ym = -(dp_y - p_z * gamma), f_zm = -(dp_z + p_y * gamma);  /* F = -dP/dt */
        double fy = cy * f_ym - sy * f_zm, fz = sy * f_ym + cy * f_zm;
        gen[0] += fy;
        gen[1] += fz;
        gen[2] -= x * fz;  /* [x, 0, 0] x F (Eq. 11) */
        gen[3] += x * fy;
    }
}

typedef struct {
    double r[9], v_c[3], f_c[3], thrust, gravity[3], planing[4], acc[6];
} loads;

/* model._loads: loads and accelerations at state y (§6-8) */
static void evaluate(const prepared *pr, const double *y, loads *o, double *d)
{
    const vehicle_model *m = pr->m;
    const double *v = y + 3, *q = y + 6, *w = y + 10;
    double q0 = q[0], q1 = q[1], q2 = q[2], q3 = q[3], *r = o->r;
    double jx = m->jx, jy = m->jy, jz = m->jz, mass = m->mass, xc = m->xc, vn, vc, f[3];
    double rhs[6], b[4];
    int i, j;
    /* attitude.quat_to_rotation: R_LB */
    r[0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3;
    r[1] = 2 * (q1 * q2 - q0 * q3);
    r[2] = 2 * (q1 * q3 + q0 * q2);
    r[3] = 2 * (q1 * q2 + q0 * q3);
    r[4] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3;
    r[5] = 2 * (q2 * q3 - q0 * q1);
    r[6] = 2 * (q1 * q3 - q0 * q2);
    r[7] = 2 * (q2 * q3 + q0 * q1);
    r[8] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3;
    for (i = 0; i < 3; i++)  /* weight R_LB^T [0, -m g, 0] (Eq. 5) */
        o->gravity[i] = -mass * m->gravity * r[3 + i];
    o->v_c[0] = v[0];  /* cavitator velocity and force (Eqs. 7-10) */
    o->v_c[1] = v[1] + w[2] * xc;
    o->v_c[2] = v[2] - w[1] * xc;
    vn = o->v_c[0] * pr->nc[0] + o->v_c[1] * pr->nc[1] + o->v_c[2] * pr->nc[2];
    vc = sqrt(o->v_c[0] * o->v_c[0] + o->v_c[1] * o->v_c[1] + o->v_c[2] * o->v_c[2]);
    for (i = 0; i < 3; i++)
        o->f_c[i] = -pr->kc * vn * vc * pr->nc[i];
    o->thrust = m->cancel_drag ? -o->f_c[0] : pr->thrust;
    for (i = 0; i < 3; i++)
        f[i] = o->gravity[i] + o->f_c[i];
    f[0] += o->thrust;
    /* Newton-Euler right-hand side [F - m w x v, M - w x J w] (Eqs. 16-17) */
    rhs[0] = f[0] - mass * (w[1] * v[2] - w[2] * v[1]);
    rhs[1] = f[1] - mass * (w[2] * v[0] - w[0] * v[2]);
    rhs[2] = f[2] - mass * (w[0] * v[1] - w[1] * v[0]);
    rhs[3] = 0.0 - (w[1] * jz * w[2] - w[2] * jy * w[1]);
    rhs[4] = -xc * o->f_c[2] - (w[2] * jx * w[0] - w[0] * jz * w[2]);
    rhs[5] = xc * o->f_c[1] - (w[0] * jy * w[1] - w[1] * jx * w[0]);
    planing_load(pr, v, w, rhs[0] / mass, o->planing);
    b[0] = rhs[1] + o->planing[0];
    b[1] = rhs[2] + o->planing[1];
    b[2] = rhs[4] + o->planing[2];
    b[3] = rhs[5] + o->planing[3];
    o->acc[0] = rhs[0] / mass;
    o->acc[3] = rhs[3] / jx;
    for (i = 0; i < 4; i++) {
        double a = 0.0;
        for (j = 0; j < 4; j++)
            a += pr->minv[i][j] * b[j];
        o->acc[i < 2 ? 1 + i : 2 + i] = a;
    }
    {   /* the planing load with its added-mass reaction -M_a a */
        double a4[4] = {o->acc[1], o->acc[2], o->acc[4], o->acc[5]};
        for (i = 0; i < 4; i++)
            for (j = 0; j < 4; j++)
                o->planing[i] -= pr->mass4[i][j] * a4[j];
    }
    if (d) {  /* dy/dt: dp/dt = R v, dv/dt, dq/dt = q (x) (0, w) / 2, dw/dt */
        for (i = 0; i < 3; i++)
            d[i] = r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
        d[3] = o->acc[0];
        d[4] = o->acc[1];
        d[5] = o->acc[2];
        d[6] = 0.5 * (-q1 * w[0] - q2 * w[1] - q3 * w[2]);
        d[7] = 0.5 * (q0 * w[0] + q2 * w[2] - q3 * w[1]);
        d[8] = 0.5 * (q0 * w[1] - q1 * w[2] + q3 * w[0]);
        d[9] = 0.5 * (q0 * w[2] + q1 * w[1] - q2 * w[0]);
        d[10] = o->acc[3];
        d[11] = o->acc[4];
        d[12] = o->acc[5];
    }
}

/* rigid_body.rk4_step then normalized_quaternion; 1 when the step is not finite */
static int rk4(const prepared *pr, double *y)
{
    double k1[13], k2[13], k3[13], k4[13], t[13], norm, sum = 0.0, h = pr->m->dt;
    loads o;
    int i;
    evaluate(pr, y, &o, k1);
    for (i = 0; i < 13; i++)
        t[i] = y[i] + 0.5 * h * k1[i];
    evaluate(pr, t, &o, k2);
    for (i = 0; i < 13; i++)
        t[i] = y[i] + 0.5 * h * k2[i];
    evaluate(pr, t, &o, k3);
    for (i = 0; i < 13; i++)
        t[i] = y[i] + h * k3[i];
    evaluate(pr, t, &o, k4);
    for (i = 0; i < 13; i++) {
        t[i] = y[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        sum += t[i];
    }
    norm = sqrt(t[6] * t[6] + t[7] * t[7] + t[8] * t[8] + t[9] * t[9]);
    if (!(isfinite(sum) && norm > 0.0))
        return 1;
    for (i = 6; i < 10; i++)
        t[i] /= norm;
    memcpy(y, t, sizeof t);
    return 0;
}

/* model._outputs, in the order of model.OUTPUT_VECTOR */
static void outputs(const prepared *pr, const double *y, double *out)
{
    const double *v = y + 3, *w = y + 10;
    double xc = pr->m->xc, speed, st, *r, fp[3], mp[3], mc[3];
    loads o;
    int i;
    evaluate(pr, y, &o, 0);
    r = o.r;
    fp[0] = 0.0, fp[1] = o.planing[0], fp[2] = o.planing[1];
    mp[0] = 0.0, mp[1] = o.planing[2], mp[2] = o.planing[3];
    mc[0] = 0.0, mc[1] = -xc * o.f_c[2], mc[2] = xc * o.f_c[1];
    for (i = 0; i < 3; i++) {
        out[i] = y[i];                                                     /* position */
        out[3 + i] = v[i];                                                 /* velocity */
        out[6 + i] = r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
        out[9 + i] = w[i];                                                 /* omega */
        out[12 + i] = y[i] + r[3 * i] * xc;                  /* cavitator position */
        out[15 + i] = r[3 * i] * o.v_c[0] + r[3 * i + 1] * o.v_c[1] + r[3 * i + 2] * o.v_c[2];
        out[18 + i] = o.f_c[i];
        out[21 + i] = fp[i];
        out[24 + i] = mp[i];
        out[27 + i] = o.gravity[i];
        out[30 + i] = o.gravity[i] + o.f_c[i] + (i == 0 ? o.thrust : 0.0) + fp[i];
        out[33 + i] = mc[i] + mp[i];
    }
    /* attitude.euler_from_rotation */
    st = r[3] < -1.0 ? -1.0 : (r[3] > 1.0 ? 1.0 : r[3]);
    out[36] = atan2(-r[5], r[4]);
    out[37] = asin(st);
    out[38] = atan2(-r[6], r[0]);
    speed = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    out[39] = atan2(-v[1], v[0]);  /* alpha */
    if (speed > 0.0) {
        double a = v[2] / speed;
        out[40] = asin(a < -1.0 ? -1.0 : (a > 1.0 ? 1.0 : a));  /* beta */
    } else {
        out[40] = 0.0;
    }
    out[41] = speed;
    out[42] = o.thrust;
    out[43] = -y[1];     /* depth */
    out[44] = -out[7];   /* depth rate */
}

enum { N_OUTPUTS = 45 };

int vehicle_step(const vehicle_model *m, const double *controls_in, const double *stations_in,
                 double *controls, double *stations, double *y, int64_t n, int64_t *done,
                 double *out)
{
    prepared pr;
    int64_t k = m->n_stations, s, wetted = 0;
    double immersion[MAX_STATIONS];
    int status = prepare(m, controls_in, stations_in, &pr, immersion, &wetted);
    if (status)
        return status;
    if (controls != controls_in)
        memcpy(controls, controls_in, 4 * sizeof(double));
    if (stations != stations_in)
        memcpy(stations, stations_in, N_ROWS * k * sizeof(double));
    for (s = 0; s < n; s++)
        if (rk4(&pr, y)) {
            *done = s;
            return 1;
        }
    *done = n;
    outputs(&pr, y, out);
    memcpy(out + N_OUTPUTS, immersion, k * sizeof(double));
    out[N_OUTPUTS + k] = (double)wetted;
    return 0;
}
