/* The station geometry of fmus/cavity/stations.py (station_geometry_into), compiled.
 *
 * A transcription, operation for operation, of the numpy code: the same IEEE operations on
 * the same operands in the same order, so that both give the same numbers bit for bit
 * (tests/fmus/cavity/test_compiled_stations.py). The Python code is the reference and says
 * what the quantities mean; read it first. Comments here say where the transcription
 * follows a numpy rule that is not plain C.
 *
 * Layout: birth (N_BIRTH x cap) and state (N_STATE x cap) are the SliceStore's row-major
 * blocks, the live slices in columns [lo, hi), the youngest first; the code works oldest
 * first, as the numpy code does after reversing its views. out is (6, K), row-major.
 */

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
/* Excess precision (x87) would round differently from numpy: build no library at all. */
#error "cavity kernels need FLT_EVAL_METHOD == 0 (IEEE double arithmetic)"
#endif

enum { B_X = 1, B_Y = 2, B_Z = 3 };                                    /* birth rows */
enum { S_AREA = 0, S_AREA_STEP = 1, S_HY = 3, S_HZ = 4, S_UYD = 5, S_UZD = 6 }; /* state */

/* The arguments, one struct so that Python makes one cheap ctypes call (mirrored by
 * stations.py _StationCall; cavity_station_call_size lets it check the layout). */
typedef struct {
    /* set once per store and station set */
    const double *birth;
    const double *state;
    int64_t cap;                  /* row length of both blocks */
    const double *stations;       /* s_k, m aft of the cavitator */
    int64_t n_stations;
    int64_t stations_ascending;   /* stations.py _ascending(s_k) */
    unsigned char *inside;        /* n_stations bytes, numpy bool */
    double *out;                  /* (6, n_stations), row-major */
    /* set per call, in this order (one struct.pack_into) */
    int64_t lo, hi;               /* live columns */
    double x_closure, dt, cavitator_radius;
    double x_cav, y_cav, z_cav, vx, phi, theta, psi; /* the pose, u[0:4] and u[6:9] */
} station_call;

int64_t cavity_station_call_size(void) { return (int64_t)sizeof(station_call); }

enum { GEOMETRY_DONE = 0, GEOMETRY_BAD_CALL = 1, GEOMETRY_NO_MEMORY = 2 };

static const double PI = 3.141592653589793; /* math.pi, the same double */

/* Called through volatile pointers so that gcc cannot merge sin(a) and cos(a) into one
 * sincos call, which need not round as the separate libm calls of Python's math module. */
static double (*volatile libm_cos)(double) = cos;
static double (*volatile libm_sin)(double) = sin;

/* np.maximum as numpy's x86 loops compute it (SSE maxsd, the first operand kept when it is
 * NaN): the second operand unless the first is larger or NaN, so max(-0.0, 0.0) is 0.0.
 * Here b is +0.0 or the cavitator radius, where the other platforms' rules agree. */
static double np_maximum(double a, double b) { return (a > b || isnan(a)) ? a : b; }

/* np.minimum's reduction: NaN if any element is NaN, else the smallest (the sign of a zero
 * result does not matter to the search it feeds). */
static double np_minimum(double a, double b) { return (a < b || isnan(a)) ? a : b; }

/* numpy's sort order for doubles (NaN last), the `less` of searchsorted. */
static int sort_less(double a, double b) { return a < b || (b != b && a == a); }

/* ndarray.searchsorted(key) (side='left') on the n values x_old[0], x_old[-1], ...: the
 * bisection of numpy's binsearch for a single key. */
static ptrdiff_t search_left_reversed(const double *x_old, ptrdiff_t n, double key)
{
    ptrdiff_t lo = 0, hi = n;
    while (lo < hi) {
        const ptrdiff_t mid = lo + ((hi - lo) >> 1);
        if (sort_less(x_old[-mid], key)) {
            lo = mid + 1;
        }
        else {
            hi = mid;
        }
    }
    return lo;
}

/* np.interp's index search (numpy/_core/src/multiarray/compiled_base.c,
 * binary_search_with_guess), with its guess: the last j with xp[j] <= key, -1 when key is
 * below xp[0], len when above xp[len - 1]. On sorted xp any search gives this j; keeping
 * numpy's path keeps the j it picks even when a NaN breaks the order. */
static ptrdiff_t interp_search(double key, const double *xp, ptrdiff_t len, ptrdiff_t guess)
{
    enum { NEAR = 8 }; /* numpy's LIKELY_IN_CACHE_SIZE */
    ptrdiff_t imin = 0, imax = len;
    if (key > xp[len - 1]) {
        return len;
    }
    if (key < xp[0]) {
        return -1;
    }
    if (len <= 4) {
        ptrdiff_t i = 1;
        while (i < len && key >= xp[i]) {
            ++i;
        }
        return i - 1;
    }
    if (guess > len - 3) {
        guess = len - 3;
    }
    if (guess < 1) {
        guess = 1;
    }
    /* numpy's comparisons, not their negations: they differ when a NaN is met */
    if (key < xp[guess]) {
        if (!(key < xp[guess - 1])) {
            return guess - 1;
        }
        imax = guess - 1;
        if (guess > NEAR && key >= xp[guess - NEAR]) {
            imin = guess - NEAR;
        }
    }
    else if (key < xp[guess + 1]) {
        return guess;
    }
    else if (key < xp[guess + 2]) {
        return guess + 1;
    }
    else {
        imin = guess + 2;
        if (guess < len - NEAR - 1 && key < xp[guess + NEAR]) {
            imax = guess + NEAR;
        }
    }
    while (imin < imax) {
        const ptrdiff_t imid = imin + ((imax - imin) >> 1);
        if (key >= xp[imid]) {
            imin = imid + 1;
        }
        else {
            imax = imid;
        }
    }
    return imin - 1;
}

/* np.interp(x, xp, fp) at one x (not NaN, len >= 2) with j = interp_search(x, ...):
 * numpy's fill values, its exact-hit rule and its retry from the right end of the interval
 * when the left one gives NaN. */
static double interp_at(double x, ptrdiff_t j, const double *xp, const double *fp,
                        ptrdiff_t len)
{
    if (j == -1) {
        return fp[0];
    }
    if (j == len) {
        return fp[len - 1];
    }
    if (j == len - 1 || xp[j] == x) {
        return fp[j];
    }
    const double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    double res = slope * (x - xp[j]) + fp[j];
    if (isnan(res)) {
        res = slope * (x - xp[j + 1]) + fp[j + 1];
        if (isnan(res) && fp[j] == fp[j + 1]) {
            res = fp[j];
        }
    }
    return res;
}

/* Up to this many slices in the window, the per-slice rows live on the stack. */
#define STACK_SLICES 128
#define WORK_PER_SLICE 11 /* xs, 6 rows, xm, 3 chord rows */

/* station_geometry_into for hi - lo >= 2 slices (stations.py calls it after its own
 * checks): fills call->out and call->inside. Returns GEOMETRY_DONE, or an error code with
 * nothing written (Python then runs the numpy code). */
int cavity_station_geometry(const station_call *call)
{
    const ptrdiff_t lo = (ptrdiff_t)call->lo, hi = (ptrdiff_t)call->hi;
    const ptrdiff_t n = hi - lo, cap = (ptrdiff_t)call->cap;
    const ptrdiff_t n_k = (ptrdiff_t)call->n_stations;
    const double *s_k = call->stations, *birth = call->birth, *state = call->state;
    double *out = call->out;
    const double x_closure = call->x_closure, dt = call->dt;
    const double cavitator_radius = call->cavitator_radius;
    const double x_cav = call->x_cav, y_cav = call->y_cav, z_cav = call->z_cav;
    const double vx = call->vx, phi = call->phi, theta = call->theta, psi = call->psi;
    if (n < 2 || lo < 0 || hi > cap) {
        return GEOMETRY_BAD_CALL;
    }
    /* R_LB, entry by entry with the Python expressions (unary minus binds first) */
    const double cf = libm_cos(phi), sf = libm_sin(phi);
    const double ct = libm_cos(theta), st = libm_sin(theta);
    const double cp = libm_cos(psi), sp = libm_sin(psi);
    const double r00 = cp * ct, r01 = -cp * st * cf + sp * sf, r02 = cp * st * sf + sp * cf;
    const double r10 = st, r11 = ct * cf, r12 = -ct * sf;
    const double r20 = -sp * ct, r21 = sp * st * cf + cp * sf, r22 = -sp * st * sf + cp * cf;
    const double vel_y = r01 * vx, vel_z = r02 * vx; /* c[10], c[11] */

    /* the window of slices around the stations: xk = x_cav - s_k r00 at its extremes */
    double x_min, x_max;
    if (call->stations_ascending) {
        const double first = x_cav - s_k[0] * r00, last = x_cav - s_k[n_k - 1] * r00;
        if (r00 >= 0.0) {
            x_min = last;
            x_max = first;
        }
        else {
            x_min = first;
            x_max = last;
        }
    }
    else {
        x_min = x_max = x_cav - s_k[0] * r00;
        for (ptrdiff_t k = 1; k < n_k; ++k) {
            const double xk = x_cav - s_k[k] * r00;
            x_min = np_minimum(x_min, xk);
            x_max = np_maximum(x_max, xk);
        }
    }
    const double *x_oldest = birth + B_X * cap + (hi - 1); /* xs[i] = x_oldest[-i] */
    ptrdiff_t j0 = search_left_reversed(x_oldest, n, x_min) - 2;
    ptrdiff_t j1 = search_left_reversed(x_oldest, n, x_max) + 2;
    if (j0 < 0) {
        j0 = 0;
    }
    if (j1 > n) {
        j1 = n;
    }
    if (j1 - j0 < 2) {
        if (j0 == 0) {
            j1 = 2;
        }
        else {
            j0 = j1 - 2;
        }
    }
    const ptrdiff_t m = j1 - j0;

    double stack_work[STACK_SLICES * WORK_PER_SLICE];
    double *work = stack_work;
    if (m > STACK_SLICES) {
        work = malloc((size_t)m * WORK_PER_SLICE * sizeof(double));
        if (work == NULL) {
            return GEOMETRY_NO_MEMORY;
        }
    }
    double *xs = work;       /* m */
    double *f = xs + m;      /* 6 rows of m: rs, cy, cz, rdot, uyd, uzd */
    double *xm = f + 6 * m;  /* m - 1 chord midpoints */
    double *ch = xm + m;     /* 3 rows of m - 1: chord slopes of rs, cy, cz */
    double *rs = f, *cy = f + m, *cz = f + 2 * m, *rdot = f + 3 * m;
    double *uyd = f + 4 * m, *uzd = f + 5 * m;
    const double inv_pi = 1.0 / PI;               /* rs *= 1.0 / math.pi */
    const double rate_scale = 2.0 * PI * dt;      /* rdot *= 2.0 * math.pi * dt */
    const double two_over_dt = 2.0 / dt;          /* w *= 2.0 / dt */
    for (ptrdiff_t i = 0; i < m; ++i) {
        const ptrdiff_t col = hi - 1 - j0 - i; /* oldest first */
        xs[i] = birth[B_X * cap + col];
        double r = np_maximum(state[S_AREA * cap + col], 0.0);
        r = sqrt(r * inv_pi);
        rs[i] = r;
        cy[i] = birth[B_Y * cap + col] + state[S_HY * cap + col];
        cz[i] = birth[B_Z * cap + col] + state[S_HZ * cap + col];
        const double rate_den = np_maximum(r, cavitator_radius) * rate_scale;
        rdot[i] = state[S_AREA_STEP * cap + col] / rate_den;
        uyd[i] = state[S_UYD * cap + col];
        uzd[i] = state[S_UZD * cap + col];
    }
    for (ptrdiff_t i = 0; i < m - 1; ++i) {
        double dx = xs[i + 1] - xs[i];
        xm[i] = (xs[i + 1] + xs[i]) * 0.5;
        if (dx == 0.0) {
            dx = INFINITY; /* dx[dx == 0.0] = np.inf */
        }
        for (int r = 0; r < 3; ++r) {
            ch[r * (m - 1) + i] = (f[r * m + i + 1] - f[r * m + i]) / dx;
        }
    }

    /* Station by station; np.interp's guess carries from one station to the next, and its
     * search depends on x and xp alone, so one search serves all rows sharing xp. */
    ptrdiff_t j = 0, jm = 0;
    const ptrdiff_t n_mid = m - 1;
    for (ptrdiff_t k = 0; k < n_k; ++k) {
        const double s = s_k[k];
        const double xk = x_cav - s * r00, pos_y = y_cav - s * r10, pos_z = z_cav - s * r20;
        double at[6], vs[3];
        if (isnan(xk)) { /* np.interp returns x itself */
            for (int r = 0; r < 6; ++r) {
                at[r] = xk;
            }
        }
        else {
            j = interp_search(xk, xs, m, j);
            for (int r = 0; r < 6; ++r) {
                at[r] = interp_at(xk, j, xs, f + r * m, m);
            }
        }
        if (n_mid == 1) { /* numpy's one-point rule: fp[0] for every x, NaN included */
            for (int r = 0; r < 3; ++r) {
                vs[r] = ch[r];
            }
        }
        else if (isnan(xk)) {
            for (int r = 0; r < 3; ++r) {
                vs[r] = xk;
            }
        }
        else {
            jm = interp_search(xk, xm, n_mid, jm);
            for (int r = 0; r < 3; ++r) {
                vs[r] = interp_at(xk, jm, xm, ch + r * n_mid, n_mid);
            }
        }
        for (int r = 0; r < 3; ++r) {
            vs[r] = vs[r] * vx;
        }
        const double off_y = at[1] - pos_y, off_z = at[2] - pos_z;
        const double w_y = at[4] * two_over_dt + vs[1], w_z = at[5] * two_over_dt + vs[2];
        const int inside = xk >= x_closure && xk <= x_cav;
        call->inside[k] = (unsigned char)inside;
        if (inside) {
            out[0 * n_k + k] = at[0];
            out[1 * n_k + k] = at[3] + vs[0];
            out[2 * n_k + k] = r11 * off_y + r21 * off_z;
            out[3 * n_k + k] = r12 * off_y + r22 * off_z;
            out[4 * n_k + k] = (vel_y + r11 * w_y) + r21 * w_z;
            out[5 * n_k + k] = (vel_z + r12 * w_y) + r22 * w_z;
        }
        else {
            for (int r = 0; r < 6; ++r) {
                out[r * n_k + k] = 0.0;
            }
        }
    }
    if (work != stack_work) {
        free(work);
    }
    return GEOMETRY_DONE;
}
