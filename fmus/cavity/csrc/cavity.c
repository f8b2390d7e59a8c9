/* One call of the Cavity model: n internal steps and the geometry at the body's stations.
 *
 * The compiled twin of the numpy reference (fmus/cavity/model.py orchestrating slices.py,
 * gas.py, leakage.py and stations.py); read those first, they say what every quantity
 * means and cite the equations. The same equations in plain C: tested against the numpy
 * reference to a stated tolerance (tests/fmus/cavity/test_kernel.py), not bit for bit.
 *
 * Memory: the SliceStore's blocks birth (N_BIRTH x cap) and state (N_STATE x cap),
 * row-major, live slices in the columns [lo, hi) youngest first; the model's scalars
 * (model.py SCALARS), its integers (model.py INDEX) and its 14 held inputs (inputs.py
 * INPUT_NAMES) are arrays the model owns, `work` (11 x cap) is the store's scratch for the
 * station lookup; the struct below is filled once per model.
 */

#include <math.h>
#include <stdint.h>
#include <string.h>

enum { TB, X, Y, Z, P, V, PINF, PKD, VOD, FY, FZ, CX, N_BIRTH };  /* store.py birth rows */
enum { S, D, W, HY, HZ, UYD, UZD, N_STATE };                      /* store.py state rows */

/* model.py SCALARS */
enum { MASS, INJECTED, LEAKED, VENTED, PATH, PX, PY, PZ, SPEED, P_INF, P_C, P_G, SIGMA_C,
       SIGMA_V, Q_OUT, M_OUT, VOLUME, S_MAX, LENGTH, PATH_CLOSURE, X_CLOSURE, N_SCALARS };
/* model.py INDEX */
enum { STEP, REGIME, INITIALIZED, LO, N_OPEN, HAS_MARKER, N_INDEX };
/* inputs.py INPUT_NAMES */
enum { IX, IY, IZ, IVX, IVY, IVZ, IPHI, ITHETA, IPSI, IFX, IFY, IFZ, IMDOT, IP_OVERRIDE,
       N_INPUTS };

/* flags of cavity_step */
enum { FROZEN = 1, OUTPUTS = 2, GUARD_POSITION = 4, GEOMETRY_AT_INPUT = 8,
       HOLD_OUTPUTS_WHEN_COLLAPSED = 16 };

/* results of cavity_step (model.py Status) */
enum { DONE = 0, BAD_INPUT = 1, OVERFLOW = 2, BAD_VOLUME = 3, BAD_PRESSURE = 4,
       BAD_ORDER = 5, BAD_LAYOUT = 6 };

enum { NATURAL = 0, REENTRANT_JET = 1, TWIN_VORTEX = 2 };  /* leakage.py regimes */

typedef struct {
    double *birth, *state, *work, *scalars, *inputs, *geometry, *outputs;
    int64_t *index;
    const double *stations;
    unsigned char *inside;
    int64_t cap, max_slices, slice_every, n_stations;
    int64_t leak_area_is_cavity, twin_vortex, drift_normal;
    double dt, rho, gravity, p_surface, p_vapour, gas_rt, min_sigma_c;
    double cavitator_diameter, cavitator_area, closure_area, cx0, icsep_a, leakage_gamma;
    double body_length;
    /* written by the call */
    int64_t position_replaced;
    double bad_value;
} cavity_call;

int64_t cavity_call_size(void) { return (int64_t)sizeof(cavity_call); }

static const double PI = 3.141592653589793;

/* leakage.py leakage_flow (paper's leakage equation, docs/physics.md §4) */
static int leakage_flow(const cavity_call *c, double speed, double sigma_v, double sigma_c,
                        double s_ref, double *q_out)
{
    if (sigma_c >= sigma_v) {
        *q_out = 0.0;
        return NATURAL;
    }
    if (c->twin_vortex) {
        const double dn = c->cavitator_diameter;
        const double froude = speed / sqrt(c->gravity * dn);
        const double s_pos = sigma_c > 0.0 ? sigma_c : 0.0;
        if (pow(s_pos, 1.5) * froude * froude < 1.5) {
            const double s2f2 = sigma_c * sigma_c * froude * froude;
            *q_out = 0.27 / (s2f2 * s2f2) * speed * dn * dn;
            return TWIN_VORTEX;
        }
    }
    *q_out = c->leakage_gamma * speed * s_ref * (sigma_v / sigma_c - 1.0);
    return REENTRANT_JET;
}

typedef struct { double mass, vented, p_g, sigma_v, sigma_c, q_out, m_out; int regime; } gas_state;

/* gas.py GasLaw.state: blow-off, p_g = m R T / Vc, the cavitation numbers, the leakage */
static gas_state gas(const cavity_call *c, double mass, double vol, double s_max,
                     double p_inf, double speed)
{
    gas_state g;
    const double q = 0.5 * c->rho * speed * speed;
    double p_cap = p_inf - c->p_vapour - c->min_sigma_c * q;
    if (p_cap < 0.0)
        p_cap = 0.0;
    g.vented = 0.0;
    g.p_g = 0.0;
    if (mass > 0.0) {
        g.p_g = vol > 0.0 ? mass * c->gas_rt / vol : INFINITY;
        if (g.p_g > p_cap) {
            const double kept = p_cap * vol / c->gas_rt;
            g.vented = mass - kept;
            mass = kept;
            g.p_g = p_cap;
        }
    }
    g.mass = mass;
    g.sigma_v = (p_inf - c->p_vapour) / q;
    g.sigma_c = g.sigma_v - g.p_g / q;
    g.q_out = 0.0;
    g.m_out = 0.0;
    g.regime = NATURAL;
    if (g.p_g > 0.0) {
        const double s_ref = c->leak_area_is_cavity ? s_max : c->cavitator_area;
        g.regime = leakage_flow(c, speed, g.sigma_v, g.sigma_c, s_ref, &g.q_out);
        g.m_out = g.p_g / c->gas_rt * g.q_out;
    }
    return g;
}

/* Store the gas state as the model's (model.py _store_gas). */
static void keep_gas(double *sc, int64_t *ix, const cavity_call *c, gas_state g,
                     double p_inf, double speed)
{
    sc[MASS] = g.mass;
    sc[VENTED] += g.vented;
    sc[LEAKED] += g.vented;
    sc[SPEED] = speed;
    sc[P_INF] = p_inf;
    sc[P_G] = g.p_g;
    sc[P_C] = c->p_vapour + g.p_g;
    sc[SIGMA_V] = g.sigma_v;
    sc[SIGMA_C] = g.sigma_c;
    sc[Q_OUT] = g.q_out;
    sc[M_OUT] = g.m_out;
    ix[REGIME] = g.regime;
}

typedef struct { double r00, r01, r02, r10, r11, r12, r20, r21, r22; } rotation;

/* R_LB = Ry(psi) Rz(theta) Rx(phi) (fmus/common/frames.py, docs/physics.md §11) */
static rotation body_to_launch(double phi, double theta, double psi)
{
    const double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    rotation r;
    r.r00 = cp * ct;
    r.r01 = -cp * st * cf + sp * sf;
    r.r02 = cp * st * sf + sp * cf;
    r.r10 = st;
    r.r11 = ct * cf;
    r.r12 = -ct * sf;
    r.r20 = -sp * ct;
    r.r21 = sp * st * cf + cp * sf;
    r.r22 = -sp * st * sf + cp * cf;
    return r;
}

/* slices.py drift_force: the launch (y, z) force that drives the axis drift (§5) */
static void drift_force(const cavity_call *c, const double *u, double *f_y, double *f_z)
{
    const rotation r = body_to_launch(u[IPHI], u[ITHETA], u[IPSI]);
    const double fx = u[IFX], fy = u[IFY], fz = u[IFZ];
    double lx = r.r00 * fx + r.r01 * fy + r.r02 * fz;
    double ly = r.r10 * fx + r.r11 * fy + r.r12 * fz;
    double lz = r.r20 * fx + r.r21 * fy + r.r22 * fz;
    if (!c->drift_normal) {  /* "side": the body side force [0, F_y, F_z] rotated */
        *f_y = r.r11 * fy + r.r12 * fz;
        *f_z = r.r21 * fy + r.r22 * fz;
        return;
    }
    {
        const double vx = u[IVX], vy = u[IVY], vz = u[IVZ];
        const double along = (lx * vx + ly * vy + lz * vz) / (vx * vx + vy * vy + vz * vz);
        *f_y = ly - along * vy;
        *f_z = lz - along * vz;
    }
}

static double ambient(const cavity_call *c, const double *u, double y)
{
    const double p_override = u[IP_OVERRIDE];
    return p_override == p_override ? p_override : c->p_surface - c->rho * c->gravity * y;
}

/* What inputs.check_packed and model.py _check_ambient refuse (Python names the fault);
 * with no steps to make, only the pose counts. */
static int inputs_bad(const cavity_call *c, const double *u, int64_t n_steps, int frozen)
{
    const int last = n_steps > 0 ? IP_OVERRIDE : IFX;
    int i;
    for (i = 0; i < last; i++)
        if (!isfinite(u[i]))
            return 1;
    if (!(u[IVX] > 0.0))
        return 1;
    if (n_steps == 0)
        return 0;
    if (!(u[IMDOT] >= 0.0))
        return 1;
    if (u[IP_OVERRIDE] == u[IP_OVERRIDE] && !(u[IP_OVERRIDE] > 0.0 && isfinite(u[IP_OVERRIDE])))
        return 1;
    if (!frozen) {
        const double y_end = u[IY] + u[IVY] * (double)n_steps * c->dt;
        if (!(ambient(c, u, u[IY]) > c->p_vapour) || !(ambient(c, u, y_end) > c->p_vapour))
            return 1;
    }
    return 0;
}

/* The internal steps (the paper's Steps 2-5; model.py _run_numpy). */
static int run_steps(cavity_call *c, const double *u, int64_t n_steps, int frozen)
{
    double *birth = c->birth, *state = c->state, *sc = c->scalars;
    int64_t *ix = c->index;
    const int64_t cap = c->cap, every = c->slice_every, max_slices = c->max_slices;
    double *b_x = birth + X * cap, *b_p = birth + P * cap, *b_pkd = birth + PKD * cap;
    double *b_vod = birth + VOD * cap, *b_fy = birth + FY * cap, *b_fz = birth + FZ * cap;
    double *r_s = state + S * cap, *r_d = state + D * cap, *r_w = state + W * cap;
    double *r_hy = state + HY * cap, *r_hz = state + HZ * cap;
    double *r_uy = state + UYD * cap, *r_uz = state + UZD * cap;
    const double dt = c->dt, rho = c->rho, sn = c->cavitator_area, s_close = c->closure_area;
    const double x0 = u[IX], y0 = u[IY], z0 = u[IZ], vx = u[IVX], vy = u[IVY], vz = u[IVZ];
    const double p_override = u[IP_OVERRIDE];
    const int override = p_override == p_override;
    const double rho_g = rho * c->gravity, half_g = 0.5 * c->gravity;
    const double speed = sqrt(vx * vx + vy * vy + vz * vz);
    const double q = 0.5 * rho * speed * speed;
    /* slices.py HeldInputs: what every step of this call holds */
    const double pkd_fac = 4.0 * PI / (c->icsep_a * c->icsep_a) / rho * dt * dt;
    const double rate_fac = 2.0 * PI / c->icsep_a * (0.5 * c->cavitator_diameter) * speed * dt;
    const double two_v_over_dt = 2.0 * speed / dt;
    const double inj = u[IMDOT] * dt;
    double f_y, f_z, fy_r, fz_r, u_birth_y, u_birth_z;
    int64_t step = ix[STEP], lo = ix[LO], n_open = ix[N_OPEN], has_marker = ix[HAS_MARKER];
    double path = sc[PATH], mass = sc[MASS], injected = sc[INJECTED], leaked = sc[LEAKED];
    double vented = sc[VENTED], p_c = sc[P_C], m_out = sc[M_OUT];
    double vol = sc[VOLUME], s_max = sc[S_MAX], p_cl = sc[PATH_CLOSURE];
    double x_cl = sc[X_CLOSURE], p_inf = sc[P_INF];
    int have_gas = 0, status = DONE;
    gas_state g = {0};
    int64_t k;

    drift_force(c, u, &f_y, &f_z);
    fy_r = -f_y / rho;
    fz_r = -f_z / rho;
    u_birth_y = fy_r / (two_v_over_dt * sn);
    u_birth_z = fz_r / (two_v_over_dt * sn);

    for (k = 0; k < n_steps; k++) {
        int64_t hi, i, j;
        double shed, acc, s_prev, cum_open_end, cum_j, cum_before_j;
        /* Step 2: birth at the cavitator */
        if (step % every == 0) {
            const double t_k = (double)k * dt, yb = y0 + vy * t_k;
            const double p_b = override ? p_override : c->p_surface - rho_g * yb;
            const double sigma_b = (p_b - p_c) / q;
            const double cx = sigma_b > 0.0 ? c->cx0 * (1.0 + sigma_b) : c->cx0;
            if (n_open + 1 > max_slices) {
                status = OVERFLOW;
                break;
            }
            if (lo <= 1) {  /* store.py make_room: the live block to the top */
                const int64_t n_live = n_open + has_marker, new_lo = cap - n_live;
                int row;
                for (row = 0; row < N_BIRTH; row++)
                    memmove(birth + row * cap + new_lo, birth + row * cap + lo,
                            (size_t)n_live * sizeof(double));
                for (row = 0; row < N_STATE; row++)
                    memmove(state + row * cap + new_lo, state + row * cap + lo,
                            (size_t)n_live * sizeof(double));
                lo = new_lo;
            }
            lo -= 1;
            birth[TB * cap + lo] = (double)step * dt;
            b_x[lo] = x0 + vx * t_k;
            birth[Y * cap + lo] = yb;
            birth[Z * cap + lo] = z0 + vz * t_k;
            b_p[lo] = path;
            birth[V * cap + lo] = speed;
            birth[PINF * cap + lo] = p_b;
            b_pkd[lo] = pkd_fac * p_b;
            b_vod[lo] = two_v_over_dt;
            b_fy[lo] = fy_r;
            b_fz[lo] = fz_r;
            birth[CX * cap + lo] = cx;
            r_s[lo] = sn;
            r_d[lo] = rate_fac * sqrt(cx);
            r_w[lo] = 0.0;
            r_hy[lo] = 0.0;
            r_hz[lo] = 0.0;
            r_uy[lo] = u_birth_y;
            r_uz[lo] = u_birth_z;
            n_open += 1;
        }
        hi = lo + n_open + has_marker;
        if (hi == lo) {
            step += 1;
            path += speed * dt;
            continue;
        }
        if (!frozen) {  /* gas.py exchange: dm = (mdot_in - rho_g Q_out) dt, clipped */
            double leak = m_out * dt;
            if (leak > mass + inj)
                leak = mass + inj;
            mass = mass + inj - leak;
            injected += inj;
            leaked += leak;
        }
        step += 1;
        path += speed * dt;
        r_w[lo] = path - b_p[lo];  /* the youngest slice's gap to the cavitator */
        /* One pass over the live sections (model.py _run_numpy's Step 4 and Step 5):
         * - Step 4, exact for the held p_c: S += D - dt^2 a / 2, D -= dt^2 a (Eq. 1);
         * - the closure: the first section from the cavitator at the closure area;
         * - acc = 2 Vol_ahead by the trapezoid rule, the cavitator's Sn closing the
         *   first gap, and the axis drift (Eq. 2 corrected), trapezoid rule in time: u
         *   holds the half-step increments u dt / 2. */
        j = -1;
        acc = 0.0;
        s_prev = sn;
        s_max = -INFINITY;
        cum_open_end = cum_j = cum_before_j = 0.0;
        {
            const double pkd_pc = pkd_fac * p_c;
            for (i = lo; i < hi; i++) {
                const double a = b_pkd[i] - pkd_pc;
                const double d_i = r_d[i] - a;
                const double s_i = (r_s[i] + d_i) + 0.5 * a;
                const double inv_den = 1.0 / ((s_i > sn ? s_i : sn) * b_vod[i]);
                double uy, uz;
                r_d[i] = d_i;
                r_s[i] = s_i;
                if (j < 0 && s_i <= s_close) {
                    j = i - lo;
                    cum_before_j = acc;
                }
                acc += s_i * r_w[i] + s_prev * r_w[i];
                s_prev = s_i;
                if (i - lo == n_open - 1)
                    cum_open_end = acc;
                if (i - lo == j)
                    cum_j = acc;
                if (s_i > s_max)
                    s_max = s_i;
                uy = (b_fy[i] + acc * half_g) * inv_den;
                uz = b_fz[i] * inv_den;
                r_hy[i] += r_uy[i] + uy;
                r_hz[i] += r_uz[i] + uz;
                r_uy[i] = uy;
                r_uz[i] = uz;
            }
        }
        shed = 0.0;
        if (j >= 0 && j < n_open) {
            if (j < n_open - 1)
                shed = 0.5 * (cum_open_end - cum_j);  /* a pinched-off bubble */
            n_open = j;
            has_marker = 1;
            cum_open_end = cum_before_j;
        }
        if (n_open) {  /* volume and closure point, interpolated in S to the closure area */
            const int64_t io = lo + n_open - 1;
            vol = 0.5 * cum_open_end;
            if (has_marker) {
                const double s_o = r_s[io], s_m = r_s[io + 1];
                const double p_o = b_p[io], x_o = b_x[io];
                double f = s_o > s_m ? (s_o - s_close) / (s_o - s_m) : 1.0;
                f = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
                p_cl = p_o - f * (p_o - b_p[io + 1]);
                x_cl = x_o + f * (b_x[io + 1] - x_o);
                vol += 0.5 * (s_o + s_close) * (p_o - p_cl);
            }
            else {
                p_cl = b_p[io];
                x_cl = b_x[io];
            }
        }
        else {
            vol = 0.0;
            s_max = 0.0;
            p_cl = path;
            x_cl = x0 + vx * (double)(k + 1) * dt;
        }
        if (!isfinite(vol)) {
            c->bad_value = vol;
            status = BAD_VOLUME;
            break;
        }
        if (shed > 0.0 && mass > 0.0) {
            const double lost = mass * shed / (vol + shed);
            mass -= lost;
            leaked += lost;
            vented += lost;
        }
        if (!frozen) {  /* Step 3 for the next step */
            p_inf = override ? p_override : c->p_surface - rho_g * (y0 + vy * (double)(k + 1) * dt);
            g = gas(c, mass, vol, s_max, p_inf, speed);
            have_gas = 1;
            mass = g.mass;
            leaked += g.vented;
            vented += g.vented;
            p_c = c->p_vapour + g.p_g;
            m_out = g.m_out;
            if (!isfinite(p_c)) {
                c->bad_value = p_c;
                status = BAD_PRESSURE;
                break;
            }
        }
    }
    /* model.py _finish */
    ix[STEP] = step;
    ix[LO] = lo;
    ix[N_OPEN] = n_open;
    ix[HAS_MARKER] = has_marker;
    sc[PATH] = path;
    sc[INJECTED] = injected;
    sc[MASS] = mass;
    sc[LEAKED] = leaked;
    sc[VENTED] = vented;
    sc[VOLUME] = vol;
    sc[S_MAX] = s_max;
    sc[LENGTH] = path - p_cl;
    sc[PATH_CLOSURE] = p_cl;
    sc[X_CLOSURE] = x_cl;
    sc[PX] = x0 + vx * (double)n_steps * dt;
    sc[PY] = y0 + vy * (double)n_steps * dt;
    sc[PZ] = z0 + vz * (double)n_steps * dt;
    sc[SPEED] = speed;
    if (have_gas) {
        sc[P_INF] = p_inf;
        sc[P_G] = g.p_g;
        sc[SIGMA_V] = g.sigma_v;
        sc[SIGMA_C] = g.sigma_c;
        sc[Q_OUT] = g.q_out;
        sc[M_OUT] = g.m_out;
        sc[P_C] = p_c;
        ix[REGIME] = g.regime;
    }
    return status;
}

/* np.interp(x, xp, fp) on ascending xp (len >= 1), given j = the last index with
 * xp[j] <= x (-1 when none): numpy's end values and its form of the line. */
static double interp(double x, int64_t j, const double *xp, const double *fp, int64_t len)
{
    if (j < 0)
        return fp[0];
    if (j >= len - 1)
        return fp[len - 1];
    if (xp[j] == x)
        return fp[j];
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j];
}

/* the last index with xp[j] <= x in ascending xp, -1 when none (bisection) */
static int64_t last_at_or_below(const double *xp, int64_t len, double x)
{
    int64_t a = 0, b = len;  /* answer + 1 in [a, b] */
    while (a < b) {
        const int64_t mid = a + (b - a) / 2;
        if (xp[mid] <= x)
            a = mid + 1;
        else
            b = mid;
    }
    return a - 1;
}

/* The first i with xs(i) >= x, xs(i) = x_young[-i] the slices' x oldest first (ascending). */
static int64_t first_at_or_above(const double *x_oldest, int64_t n, double x)
{
    int64_t a = 0, b = n;
    while (a < b) {
        const int64_t mid = a + (b - a) / 2;
        if (x_oldest[-mid] < x)
            a = mid + 1;
        else
            b = mid;
    }
    return a;
}

/* stations.py station_geometry_into (docs/cavity.md "Station geometry"), on the slices
 * around the stations only (two more on each side than the interpolation needs). */
static int station_geometry(cavity_call *c, const double *pose)
{
    const int64_t lo = c->index[LO];
    const int64_t n = c->index[N_OPEN] + c->index[HAS_MARKER], cap = c->cap;
    const int64_t hi = lo + n, n_k = c->n_stations;
    const double *birth = c->birth, *state = c->state, *s_k = c->stations;
    double *out = c->geometry;
    const double x_cav = pose[IX], y_cav = pose[IY], z_cav = pose[IZ], vx = pose[IVX];
    const double dt = c->dt, rn = 0.5 * c->cavitator_diameter;
    const double x_closure = c->scalars[X_CLOSURE];
    /* work rows (store.py work, 11 x cap): the window's slices oldest first, ascending x */
    double *xs = c->work, *xm = xs + cap, *f[6], *ch[3];
    double x_min, x_max;
    int64_t i, k, j0, j1, m;
    rotation r;
    if (n < 2) {
        for (k = 0; k < 6 * n_k; k++)
            out[k] = 0.0;
        for (k = 0; k < n_k; k++)
            c->inside[k] = 0;
        return DONE;
    }
    for (i = lo; i + 1 < hi; i++)
        if (birth[X * cap + i] < birth[X * cap + i + 1])
            return BAD_ORDER;
    for (i = 0; i < 6; i++)
        f[i] = xs + (2 + i) * cap;
    for (i = 0; i < 3; i++)
        ch[i] = xs + (8 + i) * cap;
    r = body_to_launch(pose[IPHI], pose[ITHETA], pose[IPSI]);
    x_min = x_max = x_cav - s_k[0] * r.r00;
    for (k = 1; k < n_k; k++) {
        const double xk = x_cav - s_k[k] * r.r00;
        x_min = xk < x_min ? xk : x_min;
        x_max = xk > x_max ? xk : x_max;
    }
    j0 = first_at_or_above(birth + X * cap + hi - 1, n, x_min) - 2;
    j1 = first_at_or_above(birth + X * cap + hi - 1, n, x_max) + 2;
    j0 = j0 < 0 ? 0 : j0;
    j1 = j1 > n ? n : j1;
    if (j1 - j0 < 2) {
        if (j0 == 0)
            j1 = 2;
        else
            j0 = j1 - 2;
    }
    m = j1 - j0;
    for (i = 0; i < m; i++) {
        const int64_t col = hi - 1 - (j0 + i);
        const double s_area = state[S * cap + col];
        const double rs = sqrt((s_area > 0.0 ? s_area : 0.0) / PI);
        xs[i] = birth[X * cap + col];
        f[0][i] = rs;
        f[1][i] = birth[Y * cap + col] + state[HY * cap + col];
        f[2][i] = birth[Z * cap + col] + state[HZ * cap + col];
        /* dR/dt = dS/dt / (2 pi R), R >= Rn */
        f[3][i] = state[D * cap + col] / ((rs > rn ? rs : rn) * 2.0 * PI * dt);
        f[4][i] = state[UYD * cap + col];
        f[5][i] = state[UZD * cap + col];
    }
    for (i = 0; i + 1 < m; i++) {
        const double dx = xs[i + 1] - xs[i];
        const double inv_dx = dx == 0.0 ? 0.0 : 1.0 / dx;  /* born at one point: no slope */
        int row;
        xm[i] = 0.5 * (xs[i + 1] + xs[i]);
        for (row = 0; row < 3; row++)
            ch[row][i] = (f[row][i + 1] - f[row][i]) * inv_dx;
    }
    for (k = 0; k < n_k; k++) {
        const double s = s_k[k];
        const double xk = x_cav - s * r.r00, pos_y = y_cav - s * r.r10, pos_z = z_cav - s * r.r20;
        const int64_t j = last_at_or_below(xs, m, xk), jm = last_at_or_below(xm, m - 1, xk);
        double at[6], vs[3], off_y, off_z, w_y, w_z;
        int row;
        c->inside[k] = (unsigned char)(xk >= x_closure && xk <= x_cav);
        if (!c->inside[k]) {
            for (row = 0; row < 6; row++)
                out[row * n_k + k] = 0.0;
            continue;
        }
        for (row = 0; row < 6; row++)
            at[row] = interp(xk, j, xs, f[row], m);
        for (row = 0; row < 3; row++)
            vs[row] = interp(xk, jm, xm, ch[row], m - 1) * vx;
        off_y = at[1] - pos_y;
        off_z = at[2] - pos_z;
        w_y = at[4] * (2.0 / dt) + vs[1];
        w_z = at[5] * (2.0 / dt) + vs[2];
        out[0 * n_k + k] = at[0];
        out[1 * n_k + k] = at[3] + vs[0];
        out[2 * n_k + k] = r.r11 * off_y + r.r21 * off_z;
        out[3 * n_k + k] = r.r12 * off_y + r.r22 * off_z;
        out[4 * n_k + k] = r.r01 * vx + r.r11 * w_y + r.r21 * w_z;
        out[5 * n_k + k] = r.r02 * vx + r.r12 * w_y + r.r22 * w_z;
    }
    return DONE;
}

/* The one entry point: n_steps internal steps with the inputs held (FROZEN: the steady
 * pre-roll, p_c held and no gas exchange), then (OUTPUTS) the scalar outputs and the
 * station geometry for the pose at the end, at the model's position (GEOMETRY_AT_INPUT:
 * at the inputs' position). GUARD_POSITION: an input position behind the flown one is
 * replaced by the flown one (position_replaced says so). HOLD_OUTPUTS_WHEN_COLLAPSED: no
 * outputs when the cavity ends up shorter than the body (an FMU keeps its last valid ones
 * then). On BAD_INPUT and BAD_LAYOUT nothing has changed. */
int cavity_step(cavity_call *c, int64_t n_steps, int64_t flags)
{
    double *u = c->inputs, *sc = c->scalars;
    const int frozen = (flags & FROZEN) != 0;
    int status = DONE;
    double pose[N_INPUTS];
    c->position_replaced = 0;
    if (c->index[LO] < 1 || c->index[N_OPEN] < 0 || c->index[N_OPEN] > c->max_slices
            || (c->index[HAS_MARKER] != 0 && c->index[HAS_MARKER] != 1)
            || c->index[LO] + c->index[N_OPEN] + c->index[HAS_MARKER] > c->cap
            || c->max_slices + 2 > c->cap || c->slice_every < 1)
        return BAD_LAYOUT;
    if (inputs_bad(c, u, n_steps, frozen))
        return BAD_INPUT;
    memcpy(pose, u, sizeof pose);
    if (n_steps > 0) {
        if ((flags & GUARD_POSITION)
                && u[IX] < sc[PX] - 1e-9 * (fabs(sc[PX]) > 1.0 ? fabs(sc[PX]) : 1.0)) {
            pose[IX] = sc[PX];
            pose[IY] = sc[PY];
            pose[IZ] = sc[PZ];
            c->position_replaced = 1;
        }
        if (!frozen) {  /* model.py _refresh_pressure */
            const double speed = sqrt(pose[IVX] * pose[IVX] + pose[IVY] * pose[IVY]
                                      + pose[IVZ] * pose[IVZ]);
            const double p_inf = ambient(c, pose, pose[IY]);
            sc[PX] = pose[IX];
            sc[PY] = pose[IY];
            sc[PZ] = pose[IZ];
            keep_gas(sc, c->index, c, gas(c, sc[MASS], sc[VOLUME], sc[S_MAX], p_inf, speed),
                     p_inf, speed);
        }
        status = run_steps(c, pose, n_steps, frozen);
        if (status != DONE)
            return status;
    }
    if ((flags & OUTPUTS) && !((flags & HOLD_OUTPUTS_WHEN_COLLAPSED)
                               && sc[LENGTH] < c->body_length)) {
        double *out = c->outputs;  /* model.py OUTPUTS */
        out[0] = sc[LENGTH];
        out[1] = 2.0 * sqrt(sc[S_MAX] / PI);
        out[2] = sc[VOLUME];
        out[3] = sc[P_C];
        out[4] = sc[P_G];
        out[5] = sc[MASS];
        out[6] = sc[P_INF];
        out[7] = sc[SIGMA_C];
        out[8] = sc[SIGMA_V];
        out[9] = sc[Q_OUT];
        out[10] = sc[M_OUT];
        if (!(flags & GEOMETRY_AT_INPUT)) {
            pose[IX] = sc[PX];
            pose[IY] = sc[PY];
            pose[IZ] = sc[PZ];
        }
        status = station_geometry(c, pose);
    }
    return status;
}
