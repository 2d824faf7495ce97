/* Hand-written part of the compiled closed loops (udesmc.sim.compiled). The generator puts
 * the model's kernel source (udesmc.model: NDOF, NJOINT, hc, accel, rhs, udesmc_step), the law
 *     static double law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)
 * (udesmc.control.smc.feedback_law printed to C), "#define MAX_PLANTS" and the prototypes of
 * the table udesmc.sim.compiled.CLOSED_LOOP_FUNCTIONS in front of this file. */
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

/* Torque allocation of one controller (udesmc.control.controllers.allocate_torque, the same
 * active-set method step for step): the torque with |tau_i| <= lim whose acceleration B0 tau is
 * closest to a in the 2-norm. tau holds M a on entry (B0 tau = a, outside the box) and the
 * allocated torque on return. The free torques are solved by least squares through a
 * Householder QR of B0's free columns. B0: NJOINT x NJOINT row-major. */
static void allocate(const double *B0, const double *a, double lim, double *tau) {
    const int K = NJOINT;
    int fixed[NJOINT], cols[NJOINT];
    double amax = 0.0, bmax = 0.0;
    for (int i = 0; i < K; ++i) {
        fixed[i] = 0;
        if (fabs(a[i]) > amax) amax = fabs(a[i]);
        for (int j = 0; j < K; ++j)
            if (fabs(B0[i * K + j]) > bmax) bmax = fabs(B0[i * K + j]);
    }
    const double tol = 1e-12 * (1.0 + amax) * bmax;
    for (int it = 0; it < 30; ++it) {
        int viol = 0;
        for (int i = 0; i < K; ++i)
            if (!fixed[i] && fabs(tau[i]) > lim) {
                fixed[i] = 1;
                tau[i] = tau[i] > 0.0 ? lim : -lim;
                viol = 1;
            }
        if (!viol) {
            double r[NJOINT];               /* B0 tau - a, then the gradient B0^T r */
            for (int i = 0; i < K; ++i) {
                r[i] = -a[i];
                for (int j = 0; j < K; ++j) r[i] += B0[i * K + j] * tau[j];
            }
            int best = -1;
            double push = -INFINITY;
            for (int j = 0; j < K; ++j) {
                if (!fixed[j]) continue;
                double g = 0.0;
                for (int i = 0; i < K; ++i) g += B0[i * K + j] * r[i];
                g *= tau[j] > 0.0 ? 1.0 : (tau[j] < 0.0 ? -1.0 : 0.0);
                if (g > push) { push = g; best = j; }
            }
            if (best < 0 || push <= tol) break;
            fixed[best] = 0;
        }
        int nf = 0;
        for (int j = 0; j < K; ++j)
            if (!fixed[j]) cols[nf++] = j;
        if (nf == 0) continue;
        double A[NJOINT * NJOINT], rhs[NJOINT];   /* A: K x nf, column-major */
        for (int i = 0; i < K; ++i) {
            rhs[i] = a[i];
            for (int j = 0; j < K; ++j)
                if (fixed[j]) rhs[i] -= B0[i * K + j] * tau[j];
            for (int c = 0; c < nf; ++c) A[c * K + i] = B0[i * K + cols[c]];
        }
        for (int c = 0; c < nf; ++c) {      /* Householder QR, Q^T applied to rhs as it goes */
            double *v = A + c * K, norm = 0.0;
            for (int i = c; i < K; ++i) norm += v[i] * v[i];
            norm = sqrt(norm);
            if (norm == 0.0) continue;
            const double alpha = v[c] > 0.0 ? -norm : norm;
            v[c] -= alpha;
            double vv = 0.0;
            for (int i = c; i < K; ++i) vv += v[i] * v[i];
            for (int d = c + 1; d < nf; ++d) {
                double *w = A + d * K, s = 0.0;
                for (int i = c; i < K; ++i) s += v[i] * w[i];
                s = 2.0 * s / vv;
                for (int i = c; i < K; ++i) w[i] -= s * v[i];
            }
            double s = 0.0;
            for (int i = c; i < K; ++i) s += v[i] * rhs[i];
            s = 2.0 * s / vv;
            for (int i = c; i < K; ++i) rhs[i] -= s * v[i];
            v[c] = alpha;                   /* R's diagonal */
        }
        for (int c = nf - 1; c >= 0; --c) { /* R x = (Q^T rhs)[:nf] */
            double s = rhs[c];
            for (int d = c + 1; d < nf; ++d) s -= A[d * K + c] * tau[cols[d]];
            tau[cols[c]] = A[c * K + c] != 0.0 ? s / A[c * K + c] : 0.0;
        }
    }
    for (int i = 0; i < K; ++i) {
        if (tau[i] > lim) tau[i] = lim;
        else if (tau[i] < -lim) tau[i] = -lim;
    }
}

/* The sampled closed loop of B controllers on B plants (the engine's compiled sampled mode),
 * samples k0 .. n-1. Per sample k and active plant b (active[b] != 0):
 *   record X[k, b] = x_b; if x_b is non-finite or beyond `bounds`, return k (nothing of
 *   sample k done, so a caller can stop that plant and call again from k);
 *   first-order hold: xe += G1 theta_k (the update begun at k - 1 completed, k > 0);
 *   rate = the true joint rates (true_rate[b]) or Cd row 0 . xe, d_hat = Cd row 1 . xe (per joint);
 *   a = law(theta, rate, ref_k, gains_b) - d_hat;  tau_cmd = M_b a, or allocate(B0_b, a, limit_b)
 *   where limit_b > 0 and max |M_b a| > limit_b;  tau = clip(tau_cmd);
 *   Q_b = (0, 0, 0, tau + load); every active plant is integrated over Ts by RK4 (nsub steps);
 *   xe = Ad xe + Bd (theta_k, E_b tau_e) with tau_e = tau (use_sat) or tau_cmd.
 * Shapes (row-major): x (B, 2N); ref (n, 3K) [pos, vel, acc]; gains (B, 5, K); M, E, B0 (B, K, K);
 * limit (B,) (0: no allocation);
 * Ad (B, K, 3, 3); Bd (B, K, 3, 2); G1 (B, K, 3) or NULL; Cd (B, K, 2, 3); xe (B, K, 3);
 * logs X (n + 1, B, 2N), tau_cmd, tau, rate_hat, d_hat (B, n, K). A stopped plant's rows are
 * neither computed nor written. Returns n when done; -(1 + k) if a mass matrix failed at k. */
long udesmc_sampled(long k0, long n, long B, const double *p, double *x, double Ts, long nsub,
                    const double *amp, const double *wn, const double *ref, const double *gains, const double *M,
                    const double *E, const double *B0, const double *limit,
                    const long *true_rate, const long *active, const double *noise, const double *quant,
                    const long *delay, const double *Ad,
                    const double *Bd, const double *G1, const double *Cd, double *xe, const double *sat,
                    const double *load, long use_sat, const double *bounds, double *X, double *tau_cmd,
                    double *tau_sat, double *rate_hat, double *d_hat) {
    const int K = NJOINT, S = 2 * NDOF;
    double Q[MAX_PLANTS * NDOF];
    double th[MAX_PLANTS * NJOINT];
    if (B > MAX_PLANTS) return -(1 + k0);
    for (long k = k0; k < n; ++k) {
        const double *rk = ref + k * 3 * K;
        for (long b = 0; b < B; ++b) {
            if (!active[b]) continue;
            double *xb = x + b * S;
            for (int i = 0; i < S; ++i) X[(k * B + b) * S + i] = xb[i];
            for (int i = 0; i < S; ++i)
                if (!(fabs(xb[i]) <= bounds[i])) return k;
        }
        for (long b = 0; b < B; ++b) {
            if (!active[b]) continue;
            const double *xb = x + b * S, *g = gains + b * 5 * K, *Mb = M + b * K * K;
            double *eb = xe + b * K * 3, *Qb = Q + b * NDOF, *thb = th + b * K;
            double a[NJOINT];
            /* the measured angles: delay[b] samples old (rest, 0, before the start), noise, encoder quantum */
            const double *seen = k >= delay[b] ? X + ((k - delay[b]) * B + b) * S : 0;
            const double qb = quant[b];
            for (int j = 0; j < K; ++j) {
                double *e = eb + 3 * j;
                const double *c = Cd + (b * K + j) * 6;
                double m = seen ? seen[3 + j] : 0.0;
                if (noise) m += noise[(b * n + k) * K + j];
                thb[j] = qb > 0.0 ? qb * nearbyint(m / qb) : m;
                if (G1 && k > 0)
                    for (int i = 0; i < 3; ++i) e[i] += G1[(b * K + j) * 3 + i] * thb[j];
                const double rate = true_rate[b] ? xb[NDOF + 3 + j] : c[0] * e[0] + c[1] * e[1] + c[2] * e[2];
                const double d = c[3] * e[0] + c[4] * e[1] + c[5] * e[2];
                a[j] = law(thb[j], rate, rk[j], rk[K + j], rk[2 * K + j], g[j], g[K + j], g[2 * K + j],
                           g[3 * K + j], g[4 * K + j]) - d;
                rate_hat[(b * n + k) * K + j] = rate;
                d_hat[(b * n + k) * K + j] = d;
            }
            double tc[NJOINT], tmax = 0.0;
            for (int i = 0; i < K; ++i) {
                double t = 0.0;
                for (int j = 0; j < K; ++j) t += Mb[i * K + j] * a[j];
                tc[i] = t;
                if (fabs(t) > tmax) tmax = fabs(t);
            }
            if (limit[b] > 0.0 && tmax > limit[b]) allocate(B0 + b * K * K, a, limit[b], tc);
            for (int i = 0; i < 3; ++i) Qb[i] = 0.0;
            const double sb = sat[b], *lb = load + b * K;
            for (int i = 0; i < K; ++i) {
                double t = tc[i];
                tau_cmd[(b * n + k) * K + i] = t;
                if (t > sb) t = sb;
                else if (t < -sb) t = -sb;
                tau_sat[(b * n + k) * K + i] = t;
                Qb[3 + i] = t + lb[i];
            }
        }
        for (long b = 0; b < B; ++b) {
            if (!active[b]) continue;
            long bad = udesmc_step(1, p + b * NPARAM, x + b * S, Q + b * NDOF, Ts, nsub, amp ? amp + b * K : 0, wn[b]);
            if (bad) return -(1 + k);
        }
        for (long b = 0; b < B; ++b) {
            if (!active[b]) continue;
            const double *te = (use_sat ? tau_sat : tau_cmd) + (b * n + k) * K, *Eb = E + b * K * K;
            double *eb = xe + b * K * 3, *thb = th + b * K;
            for (int j = 0; j < K; ++j) {
                double u = 0.0, *e = eb + 3 * j, nx[3];
                for (int i = 0; i < K; ++i) u += te[i] * Eb[i * K + j];
                const double *A = Ad + (b * K + j) * 9, *Bm = Bd + (b * K + j) * 6;
                for (int i = 0; i < 3; ++i)
                    nx[i] = A[3 * i] * e[0] + A[3 * i + 1] * e[1] + A[3 * i + 2] * e[2] + Bm[2 * i] * thb[j]
                            + Bm[2 * i + 1] * u;
                for (int i = 0; i < 3; ++i) e[i] = nx[i];
            }
        }
    }
    for (long b = 0; b < B; ++b)
        if (active[b])
            for (int i = 0; i < S; ++i) X[(n * B + b) * S + i] = x[b * S + i];
    return n;
}
