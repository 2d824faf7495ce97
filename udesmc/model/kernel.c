/* Hand-written part of the compiled udesmc model kernel. The code generator
 * (udesmc.model.codegen.c_source) puts "#define NDOF", "#define NJOINT", "#define NPARAM",
 * the prototypes of the exported functions (from the table udesmc.model.abi.MODEL_FUNCTIONS:
 * a definition here that disagrees with it does not compile) and the generated function
 *     static void hc(const double *p, const double *q, const double *qd, double *H, double *c)
 * (mass matrix H row-major N x N, velocity terms c, Eq. 1-4) in front of this file.
 * All exported functions work on batches of n configurations stored row by row. */
#include <math.h>

/* In-place Cholesky factorisation and solve of A x = b (A symmetric positive definite,
 * N x N row-major, only the lower triangle read); b is overwritten with x. The reciprocals
 * of the pivots are kept so the solve multiplies instead of dividing. Returns 0, or 1 if A
 * is not positive definite. */
static int chol_solve(double *A, double *b) {
    double inv[NDOF];
    for (int j = 0; j < NDOF; ++j) {
        double *Aj = A + j * NDOF;
        double d = Aj[j];
        for (int k = 0; k < j; ++k) d -= Aj[k] * Aj[k];
        if (!(d > 0.0)) return 1;
        const double r = 1.0 / sqrt(d);
        inv[j] = r;
        for (int i = j + 1; i < NDOF; ++i) {
            double *Ai = A + i * NDOF;
            double s = Ai[j];
            for (int k = 0; k < j; ++k) s -= Ai[k] * Aj[k];
            Ai[j] = s * r;
        }
    }
    for (int i = 0; i < NDOF; ++i) {
        const double *Ai = A + i * NDOF;
        double s = b[i];
        for (int k = 0; k < i; ++k) s -= Ai[k] * b[k];
        b[i] = s * inv[i];
    }
    for (int i = NDOF - 1; i >= 0; --i) {
        double s = b[i];
        for (int k = i + 1; k < NDOF; ++k) s -= A[k * NDOF + i] * b[k];
        b[i] = s * inv[i];
    }
    return 0;
}

void udesmc_hc(long n, const double *p, const double *q, const double *qd, double *H, double *c) {
    for (long i = 0; i < n; ++i) hc(p, q + i * NDOF, qd + i * NDOF, H + i * NDOF * NDOF, c + i * NDOF);
}

/* qdd = H^-1 (Q - c) (+ amp_j sin(wn theta_j) on the joints); returns 0 or 1 (not positive definite). */
static int accel(const double *p, const double *q, const double *qd, const double *Q,
                 const double *amp, double wn, double *qdd) {
    double H[NDOF * NDOF], c[NDOF];
    hc(p, q, qd, H, c);
    for (int i = 0; i < NDOF; ++i) qdd[i] = Q[i] - c[i];
    if (chol_solve(H, qdd)) return 1;
    if (amp)
        for (int j = 0; j < NJOINT; ++j) qdd[3 + j] += amp[j] * sin(wn * q[3 + j]);
    return 0;
}

long udesmc_fd(long n, const double *p, const double *q, const double *qd, const double *Q,
               const double *amp, double wn, double *qdd) {
    long bad = 0;
    for (long i = 0; i < n; ++i)
        bad += accel(p, q + i * NDOF, qd + i * NDOF, Q + i * NDOF, amp, wn, qdd + i * NDOF);
    return bad;
}

/* State x = (q, qd), 2N; xdot = (qd, qdd). */
static int rhs(const double *p, const double *x, const double *Q, const double *amp, double wn, double *xdot) {
    for (int i = 0; i < NDOF; ++i) xdot[i] = x[NDOF + i];
    return accel(p, x, x + NDOF, Q, amp, wn, xdot + NDOF);
}

/* Classical RK4 over dt in nsub equal substeps with Q held (zero-order hold), for n plants;
 * x is updated in place. Returns 0, or 1 + the index of the first plant whose mass matrix failed. */
long udesmc_step(long n, const double *p, double *x, const double *Q, double dt, long nsub,
                 const double *amp, double wn) {
    const double h = dt / (double)nsub;
    double k1[2 * NDOF], k2[2 * NDOF], k3[2 * NDOF], k4[2 * NDOF], y[2 * NDOF];
    for (long b = 0; b < n; ++b) {
        double *xb = x + b * 2 * NDOF;
        const double *Qb = Q + b * NDOF;
        for (long s = 0; s < nsub; ++s) {
            int bad = rhs(p, xb, Qb, amp, wn, k1);
            for (int i = 0; i < 2 * NDOF; ++i) y[i] = xb[i] + 0.5 * h * k1[i];
            bad |= rhs(p, y, Qb, amp, wn, k2);
            for (int i = 0; i < 2 * NDOF; ++i) y[i] = xb[i] + 0.5 * h * k2[i];
            bad |= rhs(p, y, Qb, amp, wn, k3);
            for (int i = 0; i < 2 * NDOF; ++i) y[i] = xb[i] + h * k3[i];
            bad |= rhs(p, y, Qb, amp, wn, k4);
            if (bad) return 1 + b;
            for (int i = 0; i < 2 * NDOF; ++i) xb[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    return 0;
}
