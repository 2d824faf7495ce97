/* The continuous closed loop of a law without states (udesmc.sim.compiled). The generator puts
 * the model's kernel source (udesmc.model: NDOF, NJOINT, hc, accel, rhs, udesmc_step), the law
 *     static double law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)
 * (udesmc.control.smc.feedback_law printed to C), "#define MAX_PLANTS" and the prototypes of
 * the table udesmc.sim.compiled.CLOSED_LOOP_FUNCTIONS in front of this file, and the sampled loop
 * (udesmc.sim.loop printed to C) after it. */
#include <math.h>

/* Generalised force of the closed loop of a law without states at state x and references r
 * (pos, vel, acc; each NJOINT): v_j = law(theta_j, rate_j, r..., gains of joint j), then
 * tau = clip(M v, -sat, sat) + load on the joints, zero on the base. g: rows kp, kv, lam, D,
 * eta0 (5 x NJOINT); M: NJOINT x NJOINT row-major (tau = M v, diag(1/b) for the paper's b). */
static void cl_force(const double *x, const double *r, const double *g, const double *M, double sat,
                     const double *load, double *Q) {
    double v[NJOINT];
    for (int j = 0; j < NJOINT; ++j)
        v[j] = law(x[3 + j], x[NDOF + 3 + j], r[j], r[NJOINT + j], r[2 * NJOINT + j], g[j], g[NJOINT + j],
                   g[2 * NJOINT + j], g[3 * NJOINT + j], g[4 * NJOINT + j]);
    for (int i = 0; i < 3; ++i) Q[i] = 0.0;
    for (int i = 0; i < NJOINT; ++i) {
        double t = 0.0;
        for (int j = 0; j < NJOINT; ++j) t += M[i * NJOINT + j] * v[j];
        if (t > sat) t = sat;
        else if (t < -sat) t = -sat;
        Q[3 + i] = t + load[i];
    }
}

/* Derivative of the continuous closed loop (see cl_force) for n states x (rows of 2N), all at
 * the references r (pos, vel, acc; 3 NJOINT). Returns 0, or 1 + the first failing row. */
long udesmc_cl_rhs(long n, const double *p, const double *x, const double *r, const double *g,
                   const double *M, double sat, const double *load, const double *amp, double wn,
                   double *xdot) {
    double Q[NDOF];
    for (long b = 0; b < n; ++b) {
        cl_force(x + b * 2 * NDOF, r, g, M, sat, load, Q);
        if (rhs(p, x + b * 2 * NDOF, Q, amp, wn, xdot + b * 2 * NDOF)) return 1 + b;
    }
    return 0;
}

/* Classical RK4 with step h over n steps of the continuous closed loop (the law evaluated at
 * every stage, see cl_force). ref: per step the references at t_k, t_k + h/2 and t_{k+1} from
 * the left, (n, 3 stages, 3 NJOINT). x (2N) advances in place; rec receives the initial state
 * and the state after every `every` steps (rows of 2N). Returns 0; k + 1 if the state after
 * step k is non-finite or beyond `bounds` (2N), x then holding it; -(k + 1) if the mass
 * matrix was not positive definite in step k. */
long udesmc_cl_rk4(long n, const double *p, double *x, double h, const double *ref, const double *g,
                   const double *M, double sat, const double *load, const double *amp, double wn,
                   const double *bounds, long every, double *rec) {
    double k1[2 * NDOF], k2[2 * NDOF], k3[2 * NDOF], k4[2 * NDOF], y[2 * NDOF], Q[NDOF];
    const long S = 9 * NJOINT;
    long r = 1;
    for (int i = 0; i < 2 * NDOF; ++i) rec[i] = x[i];
    for (long k = 0; k < n; ++k) {
        const double *rk = ref + k * S;
        int bad;
        cl_force(x, rk, g, M, sat, load, Q);
        bad = rhs(p, x, Q, amp, wn, k1);
        for (int i = 0; i < 2 * NDOF; ++i) y[i] = x[i] + 0.5 * h * k1[i];
        cl_force(y, rk + 3 * NJOINT, g, M, sat, load, Q);
        bad |= rhs(p, y, Q, amp, wn, k2);
        for (int i = 0; i < 2 * NDOF; ++i) y[i] = x[i] + 0.5 * h * k2[i];
        cl_force(y, rk + 3 * NJOINT, g, M, sat, load, Q);
        bad |= rhs(p, y, Q, amp, wn, k3);
        for (int i = 0; i < 2 * NDOF; ++i) y[i] = x[i] + h * k3[i];
        cl_force(y, rk + 6 * NJOINT, g, M, sat, load, Q);
        bad |= rhs(p, y, Q, amp, wn, k4);
        if (bad) return -(k + 1);
        for (int i = 0; i < 2 * NDOF; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if ((k + 1) % every == 0) {
            for (int i = 0; i < 2 * NDOF; ++i) rec[r * 2 * NDOF + i] = x[i];
            ++r;
        }
        for (int i = 0; i < 2 * NDOF; ++i)
            if (!(fabs(x[i]) <= bounds[i])) return k + 1;
    }
    return 0;
}
