/* The RK4 steps and the scalar outputs of VehicleModel (fmus/vehicle/model.py), compiled.
 *
 * A transcription, operation for operation, of the Python kernel (_rhs, _integrate,
 * _evaluate_outputs and the planing forms' `force` in planing.py): the same IEEE
 * operations on the same operands in the same order, so that both give the same numbers
 * bit for bit (tests/fmus/vehicle/test_compiled.py). Where the Python code multiplies
 * through numpy's matmul or dot (the Paryshev form's q (z z^T), R v, the norms), this calls
 * the BLAS functions numpy calls (fmus/common/blas.py), which no C loop would round alike.
 * The Python code is the reference and documents the physics.
 *
 * c: the constants of the advance (model.py _RK4_CONSTANTS gives the order); q: the
 * Paryshev form's (4, 36) coefficients, or NULL; y: the 13 states, advanced in place.
 * Returns 0, or 1 when a step became non-finite: y then holds the last finite state and
 * *done the steps completed.
 */

#include <float.h>
#include <math.h>
#include <stdint.h>

#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
/* Excess precision (x87) would round differently from Python floats: build no library. */
#error "vehicle kernels need FLT_EVAL_METHOD == 0 (IEEE double arithmetic)"
#endif

enum {
    M, IM, MG, CJX, CJY, CJZ, XC, NCX, NCY, NCZ, KC, CANCEL, THRUST,
    A00, A01, A02, A03, A10, A11, A12, A13, A20, A21, A22, A23, A30, A31, A32, A33,
    H, H2, H6, FORM,
    /* ParyshevForm: conv ((a0, b0), ..., (a3, b3)), k_vx, k_vx2, ax */
    CONV, KVX = CONV + 8, KVX2 = KVX + 4, AX = KVX2 + 4,
    /* LogvinovichForm */
    L_X = AX + 4, L_CY, L_SY, L_C0, L_C1, L_R0, L_R1, L_COEF,
    /* the outputs' own: drag coefficient, rho, cavitator area, -m g, inertia */
    CD, RHO, SN, CG, JX, JY, JZ,
    N_CONSTANTS
};

enum { FORM_NONE = 0, FORM_PARYSHEV = 1, FORM_LOGVINOVICH = 2 };

typedef void (*gemv64_t)(int, int, int64_t, int64_t, double, const double *, int64_t,
                         const double *, int64_t, double, double *, int64_t);
typedef void (*gemv32_t)(int, int, int32_t, int32_t, double, const double *, int32_t,
                         const double *, int32_t, double, double *, int32_t);

int64_t vehicle_rk4_layout(void) { return N_CONSTANTS; }

typedef double (*ddot64_t)(int64_t, const double *, int64_t, const double *, int64_t);
typedef double (*ddot32_t)(int32_t, const double *, int32_t, const double *, int32_t);

typedef struct {
    const double *c;
    const double *q;
    void *gemv;
    int64_t gemv_int;
    void *ddot;
} kernel;

/* float(a @ b) and a.dot(b) of 3-vectors, as numpy computes them */
static double np_dot3(const kernel *k, const double *a, const double *b)
{
    if (k->gemv_int == 8)
        return 0.0 + ((ddot64_t)k->ddot)(3, a, 1, b, 1);
    return 0.0 + ((ddot32_t)k->ddot)(3, a, 1, b, 1);
}

/* r @ v for a row-major 3x3 r, as numpy's matmul computes it */
static void np_matvec3(const kernel *k, const double *r, const double *v, double *out)
{
    if (k->gemv_int == 8)
        ((gemv64_t)k->gemv)(101, 111, 3, 3, 1.0, r, 3, v, 1, 0.0, out, 1);
    else
        ((gemv32_t)k->gemv)(101, 111, 3, 3, 1.0, r, 3, v, 1, 0.0, out, 1);
}

/* ParyshevForm.force */
static void paryshev(const kernel *k, double vx, double vy, double vz, double wy, double wz,
                     double dvx, double *out)
{
    const double *c = k->c;
    double z[6] = {1.0, vx, vy, vz, wy, wz};
    double zz[36], gen[4], vx2 = vx * vx;
    int i, j;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++)
            zz[6 * i + j] = z[i] * z[j];
    /* np.matmul(q, zz_flat): cblas_dgemv(RowMajor, NoTrans, 4, 36, 1, q, 36, zz, 1, 0, gen, 1) */
    if (k->gemv_int == 8)
        ((gemv64_t)k->gemv)(101, 111, 4, 36, 1.0, k->q, 36, zz, 1, 0.0, gen, 1);
    else
        ((gemv32_t)k->gemv)(101, 111, 4, 36, 1.0, k->q, 36, zz, 1, 0.0, gen, 1);
    for (i = 0; i < 4; i++) {
        double a = c[CONV + 2 * i], b = c[CONV + 2 * i + 1];
        out[i] = gen[i] + vx * (a * wy + b * wz + c[KVX + i]) + vx2 * c[KVX2 + i]
                 + dvx * c[AX + i];
    }
}

/* LogvinovichForm.force */
static void logvinovich(const double *c, double vx, double vy, double vz, double wy,
                        double wz, double *out)
{
    double x = c[L_X], cy = c[L_CY], sy = c[L_SY];
    double v_n = c[L_C0] + c[L_C1] * vx + cy * (vy + x * wz) + sy * (vz - x * wy);
    double a = vx * (v_n + c[L_R0] + c[L_R1] * vx);
    double f = c[L_COEF] * ((0.0 > a) ? 0.0 : a);  /* Python max(a, 0.0) */
    out[0] = -f * cy;
    out[1] = -f * sy;
    out[2] = x * f * sy;
    out[3] = -x * f * cy;
}

/* VehicleModel._rhs's closure: d = dy/dt (13, state order) */
static void rhs(const kernel *k, double vx, double vy, double vz, double q0, double q1,
                double q2, double q3, double wx, double wy, double wz, double *d)
{
    const double *c = k->c;
    double r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3;
    double r01 = 2.0 * (q1 * q2 - q0 * q3);
    double r02 = 2.0 * (q1 * q3 + q0 * q2);
    double r10 = 2.0 * (q1 * q2 + q0 * q3);
    double r11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3;
    double r12 = 2.0 * (q2 * q3 - q0 * q1);
    double r20 = 2.0 * (q1 * q3 - q0 * q2);
    double r21 = 2.0 * (q2 * q3 + q0 * q1);
    double r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3;
    double xc = c[XC], ncx = c[NCX], ncy = c[NCY], ncz = c[NCZ], m = c[M], mg = c[MG];
    double vcy = vy + wz * xc;
    double vcz = vz - wy * xc;
    double fc = -c[KC] * (vx * ncx + vcy * ncy + vcz * ncz)
                * sqrt(vx * vx + vcy * vcy + vcz * vcz);
    double fcy = fc * ncy;
    double fcz = fc * ncz;
    double fx = -mg * r10 + (c[CANCEL] == 0.0 ? c[THRUST] + fc * ncx : 0.0);
    double dvx = fx * c[IM] - (wy * vz - wz * vy);
    double by = -mg * r11 + fcy - m * (wz * vx - wx * vz);
    double bz = -mg * r12 + fcz - m * (wx * vy - wy * vx);
    double bmy = -xc * fcz - c[CJY] * wz * wx;
    double bmz = xc * fcy - c[CJZ] * wx * wy;
    if (c[FORM] != FORM_NONE) {
        double p[4];
        if (c[FORM] == FORM_PARYSHEV)
            paryshev(k, vx, vy, vz, wy, wz, dvx, p);
        else
            logvinovich(c, vx, vy, vz, wy, wz, p);
        by += p[0];
        bz += p[1];
        bmy += p[2];
        bmz += p[3];
    }
    d[0] = r00 * vx + r01 * vy + r02 * vz;
    d[1] = r10 * vx + r11 * vy + r12 * vz;
    d[2] = r20 * vx + r21 * vy + r22 * vz;
    d[3] = dvx;
    d[4] = c[A00] * by + c[A01] * bz + c[A02] * bmy + c[A03] * bmz;
    d[5] = c[A10] * by + c[A11] * bz + c[A12] * bmy + c[A13] * bmz;
    d[6] = -0.5 * (q1 * wx + q2 * wy + q3 * wz);
    d[7] = 0.5 * (q0 * wx + q2 * wz - q3 * wy);
    d[8] = 0.5 * (q0 * wy + q3 * wx - q1 * wz);
    d[9] = 0.5 * (q0 * wz + q1 * wy - q2 * wx);
    d[10] = -c[CJX] * wy * wz;
    d[11] = c[A20] * by + c[A21] * bz + c[A22] * bmy + c[A23] * bmz;
    d[12] = c[A30] * by + c[A31] * bz + c[A32] * bmy + c[A33] * bmz;
}

static void stage(const kernel *k, const double *y, double step, const double *prev,
                  double *d)
{
    rhs(k, y[3] + step * prev[3], y[4] + step * prev[4], y[5] + step * prev[5],
        y[6] + step * prev[6], y[7] + step * prev[7], y[8] + step * prev[8],
        y[9] + step * prev[9], y[10] + step * prev[10], y[11] + step * prev[11],
        y[12] + step * prev[12], d);
}

int vehicle_rk4(double *y, int64_t n, const double *c, const double *q, void *gemv,
                int64_t gemv_int, int64_t *done)
{
    kernel k = {c, q, gemv, gemv_int, 0};
    double h = c[H], h2 = c[H2], h6 = c[H6];
    double a[13], b[13], cc[13], d[13], y1[13];
    int64_t s;
    int i;
    for (s = 0; s < n; s++) {
        double norm, sum = 0.0;
        rhs(&k, y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12], a);
        stage(&k, y, h2, a, b);
        stage(&k, y, h2, b, cc);
        stage(&k, y, h, cc, d);
        for (i = 0; i < 13; i++)
            y1[i] = y[i] + h6 * (a[i] + 2.0 * (b[i] + cc[i]) + d[i]);
        norm = sqrt(y1[6] * y1[6] + y1[7] * y1[7] + y1[8] * y1[8] + y1[9] * y1[9]);
        for (i = 0; i < 13; i++)  /* Python's sum(y): sequential */
            sum += y1[i];
        if (!(isfinite(sum) && norm > 0.0)) {
            *done = s;
            return 1;
        }
        for (i = 0; i < 6; i++)
            y[i] = y1[i];
        for (i = 6; i < 10; i++)
            y[i] = y1[i] / norm;
        for (i = 10; i < 13; i++)
            y[i] = y1[i];
    }
    *done = n;
    return 0;
}

/* _evaluate_outputs' vector (OUTPUT_VECTOR's 45 values) for the state y */
void vehicle_outputs(const double *y, const double *c, const double *q, void *gemv,
                     int64_t gemv_int, void *ddot, double *out)
{
    kernel k = {c, q, gemv, gemv_int, ddot};
    double px = y[0], py = y[1], pz = y[2], vx = y[3], vy = y[4], vz = y[5];
    double q0 = y[6], q1 = y[7], q2 = y[8], q3 = y[9], wx = y[10], wy = y[11], wz = y[12];
    double r[9], d[13], v_c[3], vl[3], vc[3];
    double xc = c[XC], m = c[M], jx = c[JX], jy = c[JY], jz = c[JZ];
    double v_n, k_c, fcx, fcy, fcz, mcy, mcz, gx, gy, gz, thrust, speed, lim;
    double ax, ay, az, dwx, dwy, dwz, tfx, tfy, tfz, jwx, jwy, jwz, tmx, tmy, tmz;
    double fpx, fpy, fpz, mpx, mpy, mpz, theta, phi, psi;
    r[0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3;
    r[1] = 2 * (q1 * q2 - q0 * q3);
    r[2] = 2 * (q1 * q3 + q0 * q2);
    r[3] = 2 * (q1 * q2 + q0 * q3);
    r[4] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3;
    r[5] = 2 * (q2 * q3 - q0 * q1);
    r[6] = 2 * (q1 * q3 - q0 * q2);
    r[7] = 2 * (q2 * q3 + q0 * q1);
    r[8] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3;
    rhs(&k, vx, vy, vz, q0, q1, q2, q3, wx, wy, wz, d);
    v_c[0] = vx;
    v_c[1] = vy + wz * xc;
    v_c[2] = vz - wy * xc;
    v_n = np_dot3(&k, v_c, &c[NCX]);
    k_c = -c[CD] * 0.5 * c[RHO] * v_n * sqrt(np_dot3(&k, v_c, v_c)) * c[SN];
    fcx = k_c * c[NCX];
    fcy = k_c * c[NCY];
    fcz = k_c * c[NCZ];
    mcy = -xc * fcz;
    mcz = xc * fcy;
    gx = c[CG] * r[3];
    gy = c[CG] * r[4];
    gz = c[CG] * r[5];
    thrust = c[CANCEL] != 0.0 ? -fcx : c[THRUST];
    ax = d[3], ay = d[4], az = d[5], dwx = d[10], dwy = d[11], dwz = d[12];
    tfx = m * (ax + (wy * vz - wz * vy));
    tfy = m * (ay + (wz * vx - wx * vz));
    tfz = m * (az + (wx * vy - wy * vx));
    jwx = jx * wx, jwy = jy * wy, jwz = jz * wz;
    tmx = jx * dwx + (wy * jwz - wz * jwy);
    tmy = jy * dwy + (wz * jwx - wx * jwz);
    tmz = jz * dwz + (wx * jwy - wy * jwx);
    if (c[FORM] == FORM_NONE) {
        fpx = fpy = fpz = mpx = mpy = mpz = 0.0;
    } else {
        fpx = tfx - gx - fcx - thrust;
        fpy = tfy - gy - fcy;
        fpz = tfz - gz - fcz;
        mpx = tmx - 0.0;
        mpy = tmy - mcy;
        mpz = tmz - mcz;
    }
    speed = sqrt(np_dot3(&k, &y[3], &y[3]));
    /* Python's min(1.0, max(-1.0, r10)) */
    lim = r[3] > -1.0 ? r[3] : -1.0;
    lim = lim < 1.0 ? lim : 1.0;
    theta = asin(lim);
    phi = atan2(-r[5], r[4]);
    psi = atan2(-r[6], r[0]);
    np_matvec3(&k, r, &y[3], vl);
    np_matvec3(&k, r, v_c, vc);
    {
        double v[45] = {px, py, pz, vx, vy, vz, vl[0], vl[1], vl[2], wx, wy, wz,
                        px + r[0] * xc, py + r[3] * xc, pz + r[6] * xc, vc[0], vc[1], vc[2],
                        fcx, fcy, fcz, fpx, fpy, fpz, mpx, mpy, mpz, gx, gy, gz,
                        tfx, tfy, tfz, tmx, tmy, tmz, phi, theta, psi,
                        atan2(-vy, vx), 0.0, speed, thrust, -py, -vl[1]};
        int i;
        if (speed > 0.0) {
            /* Python's max(-1.0, min(1.0, vz / speed)) */
            double a = vz / speed;
            a = a < 1.0 ? a : 1.0;
            a = a > -1.0 ? a : -1.0;
            v[40] = asin(a);
        }
        for (i = 0; i < 45; i++)
            out[i] = v[i];
    }
}

int64_t vehicle_outputs_size(void) { return 45; }
