/* The internal steps of CavityModel._run (fmus/cavity/model.py), compiled.
 *
 * A transcription, operation for operation, of the numpy loop: the same IEEE operations
 * on the same operands in the same order, so that both give the same numbers bit for bit
 * (tests/fmus/cavity/test_compiled.py). The Python code is the reference and documents
 * the physics; read it first. Comments here only say where the transcription follows a
 * numpy rule that is not plain C.
 *
 * Layout: birth (N_BIRTH x cap) and state (N_STATE x cap) are the SliceStore's row-major
 * blocks; the scalars travel in two arrays, `d` (doubles) and `n` (longs), whose indices
 * are the enums below (mirrored in model.py: _RUN_DOUBLES, _RUN_LONGS).
 *
 * Returns RUN_DONE, or stops before step k (n[K_NEXT]) with RUN_NEED_ROOM (Python makes
 * room in the store and calls again from there), RUN_BAD_VOLUME or RUN_BAD_PRESSURE
 * (Python raises ModelValidityError with n[STEP]); RUN_BAD_LAYOUT, before anything is
 * touched, when the store's indices would run outside its capacity.
 */

#include <float.h>
#include <math.h>
#include <stdint.h>

#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
/* Excess precision (x87) would round differently from numpy: build no library at all. */
#error "cavity kernels need FLT_EVAL_METHOD == 0 (IEEE double arithmetic)"
#endif

enum { TB, X, Y, Z, P, V, PINF, PKD, VOD, FY, FZ, CX };  /* birth rows */
enum { S, D, W, HY, HZ, UYD, UZD };                      /* state rows */

enum {
    /* held inputs of this advance */
    X0, Y0, Z0, VX, VY, VZ, FY_R, FZ_R, P_OVERRIDE, SPEED, Q, RATE_FAC, TWO_V_OVER_DT,
    U_BIRTH_Y, U_BIRTH_Z, INJ,
    /* constants of the model */
    DT, PKD_FAC, SN, S_CLOSE, RHO_GRAV, P_SURF, P_V, CX0, HALF_G,
    G_RHO, G_RT, G_MIN_SIGMA_C, G_DN, G_G, G_GAMMA,
    /* state, in and out */
    PATH, MASS, INJECTED, LEAKED, VENTED, P_C, M_OUT, VOL, S_MAX, P_CL, X_CL,
    /* gas state of the last step (out) */
    P_INF, P_G, SIGMA_V, SIGMA_C, Q_OUT,
    N_DOUBLES
};

enum {
    K_NEXT, N_STEPS, STEP, LO, N_OPEN, HAS_MARKER, FROZEN, OVERRIDE, EVERY, MAX_SLICES,
    S_REF_IS_CAVITY, TWIN_VORTEX, REGIME, GAS_DONE,
    N_LONGS
};

enum { RUN_DONE = 0, RUN_NEED_ROOM = 1, RUN_BAD_VOLUME = 2, RUN_BAD_PRESSURE = 3,
       RUN_BAD_LAYOUT = 4 };

int64_t cavity_run_layout(int64_t which) { return which == 0 ? N_DOUBLES : N_LONGS; }

/* np.maximum as numpy 2.4 computes it on x86 (SSE max): the second operand on a tie
 * (np.maximum(0.0, -0.0) is -0.0), NaN from either side */
static inline double np_maximum(double a, double b) { return (a > b || a != a) ? a : b; }

/* fmus/cavity/leakage.py leakage_flow; returns the regime */
static int64_t leakage_flow(double speed, double sigma_v, double sigma_c, double s_ref,
                         double dn, double gravity, double gamma, int64_t twin_vortex,
                         double *q_out)
{
    if (sigma_c >= sigma_v) {
        *q_out = 0.0;
        return 0;
    }
    if (twin_vortex) {
        double froude = speed / sqrt(gravity * dn);
        double s_pos = (0.0 > sigma_c) ? 0.0 : sigma_c;  /* Python max(sigma_c, 0.0) */
        if (pow(s_pos, 1.5) * froude * froude < 1.5) {
            double s2f2 = sigma_c * sigma_c * froude * froude;
            *q_out = 0.27 / (s2f2 * s2f2) * speed * dn * dn;
            return 2;
        }
    }
    *q_out = gamma * speed * s_ref * (sigma_v / sigma_c - 1.0);
    return 1;
}

/* fmus/cavity/gas.py GasLaw.state: g = (mass, vented, p_g, sigma_v, sigma_c, q_out, m_out) */
static int64_t gas_state(const double *d, const int64_t *n, double mass, double vol, double s_max,
                      double p_inf, double speed, double *g)
{
    double q = 0.5 * d[G_RHO] * speed * speed;
    double p_cap = p_inf - d[P_V] - d[G_MIN_SIGMA_C] * q;
    double vented = 0.0, p_g = 0.0, sigma_v, sigma_c, q_out;
    int64_t regime;
    if (p_cap < 0.0)
        p_cap = 0.0;
    if (mass > 0.0) {
        p_g = vol > 0.0 ? mass * d[G_RT] / vol : INFINITY;
        if (p_g > p_cap) {
            double kept = p_cap * vol / d[G_RT];
            vented = mass - kept;
            mass = kept;
            p_g = p_cap;
        }
    }
    sigma_v = (p_inf - d[P_V]) / q;
    sigma_c = sigma_v - p_g / q;
    g[0] = mass;
    g[1] = vented;
    g[2] = p_g;
    g[3] = sigma_v;
    g[4] = sigma_c;
    if (p_g > 0.0) {
        double s_ref = n[S_REF_IS_CAVITY] ? s_max : d[SN];
        regime = leakage_flow(speed, sigma_v, sigma_c, s_ref, d[G_DN], d[G_G], d[G_GAMMA],
                              n[TWIN_VORTEX], &q_out);
        g[5] = q_out;
        g[6] = p_g / d[G_RT] * q_out;
        return regime;
    }
    g[5] = 0.0;
    g[6] = 0.0;
    return 0;
}

int cavity_run(double *birth, double *state, int64_t cap, double *tmp_a, double *tmp_b,
               double *cum_row, double *d, int64_t *n)
{
    double *b_x = birth + X * cap, *b_p = birth + P * cap, *b_pkd = birth + PKD * cap;
    double *b_vod = birth + VOD * cap, *b_fy = birth + FY * cap, *b_fz = birth + FZ * cap;
    double *r_s = state + S * cap, *r_d = state + D * cap, *r_w = state + W * cap;
    double *r_hy = state + HY * cap, *r_hz = state + HZ * cap;
    double *r_uy = state + UYD * cap, *r_uz = state + UZD * cap;

    const double x0 = d[X0], y0 = d[Y0], z0 = d[Z0], vx = d[VX], vy = d[VY], vz = d[VZ];
    const double speed = d[SPEED], q = d[Q], dt = d[DT], sn = d[SN], s_close = d[S_CLOSE];
    const double half_g = d[HALF_G], p_v = d[P_V];
    const int64_t every = n[EVERY], max_slices = n[MAX_SLICES], frozen = n[FROZEN];
    const int64_t override = n[OVERRIDE], n_steps = n[N_STEPS];

    int64_t step = n[STEP], lo = n[LO], n_open = n[N_OPEN], has_marker = n[HAS_MARKER];
    double path = d[PATH], mass = d[MASS], injected = d[INJECTED], leaked = d[LEAKED];
    double vented = d[VENTED], p_c = d[P_C], m_out = d[M_OUT];
    double vol = d[VOL], s_max = d[S_MAX], p_cl = d[P_CL], x_cl = d[X_CL];
    const double inj = d[INJ];
    double g[7];
    int64_t regime = n[REGIME], gas_done = n[GAS_DONE];
    double p_inf = d[P_INF];
    int status = RUN_DONE;
    int64_t k;

    /* No index below may leave the store: refuse a layout the Python side should never
     * hand over, rather than write past the arrays. */
    if (lo < 1 || n_open < 0 || n_open > max_slices || (has_marker != 0 && has_marker != 1)
            || lo + n_open + has_marker > cap || max_slices + 2 > cap)
        return RUN_BAD_LAYOUT;
    for (k = n[K_NEXT]; k < n_steps; k++) {
        int64_t hi, i, j, m;
        double pkd_pc, shed;
        if (step % every == 0) {
            double t_k = (double)k * dt;
            double yb = y0 + vy * t_k;
            double p_b = override ? d[P_OVERRIDE] : d[P_SURF] - d[RHO_GRAV] * yb;
            double sigma_b = (p_b - p_c) / q;
            double cx = sigma_b > 0.0 ? d[CX0] * (1.0 + sigma_b) : d[CX0];
            if (lo <= 1 || n_open >= max_slices) {
                status = RUN_NEED_ROOM;
                break;
            }
            lo -= 1;
            birth[TB * cap + lo] = (double)step * dt;
            birth[X * cap + lo] = x0 + vx * t_k;
            birth[Y * cap + lo] = yb;
            birth[Z * cap + lo] = z0 + vz * t_k;
            birth[P * cap + lo] = path;
            birth[V * cap + lo] = speed;
            birth[PINF * cap + lo] = p_b;
            birth[PKD * cap + lo] = d[PKD_FAC] * p_b;
            birth[VOD * cap + lo] = d[TWO_V_OVER_DT];
            birth[FY * cap + lo] = d[FY_R];
            birth[FZ * cap + lo] = d[FZ_R];
            birth[CX * cap + lo] = cx;
            r_s[lo] = sn;
            r_d[lo] = d[RATE_FAC] * sqrt(cx);
            r_w[lo] = 0.0;
            r_hy[lo] = 0.0;
            r_hz[lo] = 0.0;
            r_uy[lo] = d[U_BIRTH_Y];
            r_uz[lo] = d[U_BIRTH_Z];
            n_open += 1;
        }
        hi = has_marker ? lo + n_open + 1 : lo + n_open;
        if (hi == lo) {
            step += 1;
            path += speed * dt;
            continue;
        }
        m = hi - lo;
        /* Step 4 */
        pkd_pc = d[PKD_FAC] * p_c;
        for (i = lo; i < hi; i++) {
            double a = b_pkd[i] - pkd_pc;
            r_d[i] -= a;
            a *= 0.5;
            r_s[i] += r_d[i];
            r_s[i] += a;
            tmp_a[i] = a;
        }
        if (!frozen) {
            double leak = m_out * dt;
            if (leak > mass + inj)
                leak = mass + inj;
            mass = mass + inj - leak;
            injected += inj;
            leaked += leak;
        }
        step += 1;
        path += speed * dt;
        r_w[lo] = path - b_p[lo];
        /* Step 5: argmax of (s <= s_close) is the first true entry, else 0 */
        j = 0;
        for (i = 0; i < m; i++) {
            if (r_s[lo + i] <= s_close) {
                j = i;
                break;
            }
        }
        r_s[lo - 1] = sn;
        {
            double acc = 0.0;
            for (i = lo; i < hi; i++) {
                double sw = r_s[i] * r_w[i];
                sw += r_s[i - 1] * r_w[i];
                /* np.add.accumulate: sequential, the first entry copied */
                acc = (i == lo) ? sw : acc + sw;
                cum_row[i] = acc;
            }
        }
        shed = 0.0;
        if (r_s[lo + j] <= s_close && j < n_open) {
            if (j < n_open - 1)
                shed = 0.5 * (cum_row[lo + n_open - 1] - cum_row[lo + j]);
            n_open = j;
            has_marker = 1;
        }
        /* axis drift */
        for (i = lo; i < hi; i++) {
            double a, sw;
            r_hy[i] += r_uy[i];
            r_hz[i] += r_uz[i];
            a = np_maximum(r_s[i], sn);
            a *= b_vod[i];
            r_uy[i] = b_fy[i] / a;
            r_uz[i] = b_fz[i] / a;
            sw = cum_row[i] * half_g;
            sw /= a;
            r_uy[i] = r_uy[i] + sw;
            r_hy[i] += r_uy[i];
            r_hz[i] += r_uz[i];
            tmp_a[i] = a;
            tmp_b[i] = sw;
        }
        if (n_open) {
            int64_t io = lo + n_open - 1;
            vol = 0.5 * cum_row[io];
            s_max = r_s[lo];
            for (i = lo + 1; i < hi; i++)
                s_max = np_maximum(s_max, r_s[i]);
            if (has_marker) {
                double s_o = r_s[io], s_m = r_s[io + 1];
                double f = s_o > s_m ? (s_o - s_close) / (s_o - s_m) : 1.0;
                double p_o, x_o;
                f = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
                p_o = b_p[io];
                p_cl = p_o - f * (p_o - b_p[io + 1]);
                x_o = b_x[io];
                x_cl = x_o + f * (b_x[io + 1] - x_o);
                vol += 0.5 * (s_o + s_close) * (p_o - p_cl);
            } else {
                p_cl = b_p[io];
                x_cl = b_x[io];
            }
        } else {
            vol = 0.0;
            s_max = 0.0;
            p_cl = path;
            x_cl = x0 + vx * (double)(k + 1) * dt;
        }
        if (!isfinite(vol)) {
            status = RUN_BAD_VOLUME;
            break;
        }
        if (shed > 0.0 && mass > 0.0) {
            double lost = mass * shed / (vol + shed);
            mass -= lost;
            leaked += lost;
            vented += lost;
        }
        if (!frozen) {
            p_inf = override ? d[P_OVERRIDE]
                             : d[P_SURF] - d[RHO_GRAV] * (y0 + vy * (double)(k + 1) * dt);
            regime = gas_state(d, n, mass, vol, s_max, p_inf, speed, g);
            gas_done = 1;
            mass = g[0];
            leaked += g[1];
            vented += g[1];
            p_c = p_v + g[2];
            m_out = g[6];
            d[P_G] = g[2];
            d[SIGMA_V] = g[3];
            d[SIGMA_C] = g[4];
            d[Q_OUT] = g[5];
            if (!isfinite(p_c)) {
                status = RUN_BAD_PRESSURE;
                break;
            }
        }
    }
    n[K_NEXT] = k;
    n[STEP] = step;
    n[LO] = lo;
    n[N_OPEN] = n_open;
    n[HAS_MARKER] = has_marker;
    n[REGIME] = regime;
    n[GAS_DONE] = gas_done;
    d[PATH] = path;
    d[MASS] = mass;
    d[INJECTED] = injected;
    d[LEAKED] = leaked;
    d[VENTED] = vented;
    d[P_C] = p_c;
    d[M_OUT] = m_out;
    d[VOL] = vol;
    d[S_MAX] = s_max;
    d[P_CL] = p_cl;
    d[X_CL] = x_cl;
    d[P_INF] = p_inf;
    return status;
}
