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

/* State x = (q, qd), 2N; xdot = (qd, qdd). The closed loops' extension (udesmc.sim.compiled) integrates it:
 * RK4 is written once, in the loop subset (udesmc.model.rk4.rk4), and printed after this file. */
static int rhs(const double *p, const double *x, const double *Q, const double *amp, double wn, double *xdot) {
    for (int i = 0; i < NDOF; ++i) xdot[i] = x[NDOF + i];
    return accel(p, x, x + NDOF, Q, amp, wn, xdot + NDOF);
}
