"""The sampled closed loop of B controllers on B plants: its one definition.

Per sample k and active plant b: measure the joint angles (delayed, noisy, quantised), complete
the estimators' first-order hold, take the rate and the UDE estimate from the estimator, evaluate
the law (:func:`udesmc.control.smc.feedback_law`), map it to torque (Eq. 11) or allocate it under
the torque limit, clip it at the actuator, add the load, integrate every plant over the sample
(RK4, the model's kernel), and advance every estimator (Eq. 14-18, 29, discretised).

The functions below are written in the loop subset of Python (:mod:`udesmc.sim.to_c`), with flat
row-major indices, so that one text is both backends:

The torque allocation is :func:`udesmc.control.allocation.allocate`, written the same way.

* the Python backend (:mod:`udesmc.sim.pyloop`) runs them as they stand, with the robot's
  dimensions (``NJOINT``, ``NDOF``, ``NPARAM``), the law, the plant step and the hooks of
  controllers written in Python supplied as globals;
* the compiled backend (:func:`udesmc.sim.compiled.closed_loop_source`) is these functions
  printed as C by :func:`udesmc.sim.to_c.function_source`, the law printed from the same
  :func:`~udesmc.control.smc.feedback_law`, the plant step the model's generated kernel.

The tests run both on the same plants and compare them sample for sample, and compare the loop with
the controllers' own ``output``/``advance`` and with scipy on the one-sample map.

Primitives (supplied per backend): ``law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)`` (Eq. 22-25);
``step_plants(B, active, p, x, Q, Ts, nsub, amp, wn)``: RK4 of every active plant over Ts with
its generalised force held, nonzero if a mass matrix failed; ``vector(n)``/``ivector(n)``: local
arrays; ``python_hook(b)``, ``hook_output``, ``hook_advance``: a controller written in Python
(its own ``output`` and ``advance``), in the Python backend only.
"""

# Names the backends supply (the robot's dimensions and the primitives above); defined here only
# so that the module imports and reads as Python.
NJOINT = NDOF = NPARAM = MAX_PLANTS = 0
law = step_plants = vector = ivector = nearbyint = udesmc_step = None
python_hook = hook_output = hook_advance = None

from ..control.allocation import allocate

__all__ = ["step_plants_c", "udesmc_sampled", "FUNCTIONS"]


def step_plants_c(B: "long", active: "const long *", p: "const double *", x: "double *", Q: "const double *",
                  Ts: "double", nsub: "long", amp: "const double *", wn: "const double *") -> "long":
    """The plant step of the compiled backend: the model's RK4 of each active plant, its own parameters.

    Parameters
    ----------
    B : int
        Plants.
    active : array (B,)
        0 for a stopped plant (not stepped).
    p : array (B, P)
        Each plant's parameter vector.
    x : array (B, 2N)
        States, advanced in place over Ts.
    Q : array (B, N)
        Generalised forces, held.
    Ts : float
        Sample period (s).
    nsub : int
        RK4 steps per sample.
    amp : array (B, K) or None
        Eq. (40) amplitudes (rad/s^2).
    wn : array (B,)
        Eq. (40) wavenumbers (1/rad).

    Returns
    -------
    int
        0, or 1 if a mass matrix was not positive definite.
    """
    for b in range(B):
        if active[b]:
            if udesmc_step(1, p + b * NPARAM, x + b * 2 * NDOF, Q + b * NDOF, Ts, nsub,
                           amp + b * NJOINT if amp is not None else amp, wn[b]):
                return 1
    return 0


def udesmc_sampled(k0: "long", n: "long", B: "long", p: "const double *", x: "double *", Ts: "double",
                   nsub: "long", amp: "const double *", wn: "const double *", R: "long", ref: "const double *",
                   ref_of: "const long *",
                   gains: "const double *", M: "const double *", E: "const double *", B0: "const double *",
                   limit: "const double *", true_rate: "const long *", active: "const long *",
                   noise: "const double *", quant: "const double *", delay: "const long *",
                   Ad: "const double *", Bd: "const double *", G1: "const double *", Cd: "const double *",
                   xe: "double *", sat: "const double *", load: "const double *", use_sat: "long",
                   bounds: "const double *", X: "double *", tau_cmd: "double *", tau_sat: "double *",
                   rate_hat: "double *", d_hat: "double *") -> "long":
    """The sampled closed loop of B controllers on B plants, samples k0 .. n-1.

    Per sample k and active plant b (``active[b] != 0``):

    * record X[k, b] = x_b; if x_b is non-finite or beyond `bounds`, return k (nothing of sample k
      done, so that a caller can stop that plant and call again from k);
    * the measured angles theta: x_b's joint angles `delay[b]` samples earlier (at rest, 0, before
      the start), plus noise[b, k], rounded to the encoder quantum quant[b] (0: none);
    * first-order hold: xe += G1 theta (the update begun at k - 1 completed; k > 0);
    * rate = the true joint rates (true_rate[b]) or Cd row 0 . xe; d_hat = Cd row 1 . xe (per joint);
    * a = law(theta, rate, ref[ref_of[b], k], gains_b) - d_hat; tau_cmd = M_b a, or allocate(B0_b, a, limit_b)
      where limit_b > 0 and max |M_b a| > limit_b; tau = clip(tau_cmd, +-sat_b);
    * Q_b = (0, 0, 0, tau + load_b); every active plant is integrated over Ts (``step_plants``);
    * xe = Ad xe + Bd (theta, E_b^T tau_e) with tau_e = tau (use_sat) or tau_cmd.

    Shapes (row-major, flat): x (B, 2N); ref (R, n, 3K) [pos, vel, acc], plant b tracking row ref_of[b]; gains (B, 5, K) rows kp, kv,
    lam, D, eta0; M, E, B0 (B, K, K); limit, sat, quant (B,); true_rate, active, delay (B,) longs;
    noise (B, n, K) or None; Ad (B, K, 3, 3); Bd (B, K, 3, 2); G1 (B, K, 3) or None; Cd (B, K, 2, 3);
    xe (B, K, 3); load (B, K); amp (B, K) or None; wn (B,); bounds (2N,); logs X (n + 1, B, 2N),
    tau_cmd, tau_sat, rate_hat, d_hat (B, n, K). A stopped plant's rows are neither computed nor written.

    Parameters
    ----------
    k0, n, B, p, x, Ts, nsub, amp, wn, R, ref, ref_of, gains, M, E, B0, limit, true_rate, active, noise, quant, delay, Ad, Bd, G1, Cd, xe, sat, load, use_sat, bounds, X, tau_cmd, tau_sat, rate_hat, d_hat
        As above (:class:`udesmc.sim.compiled.SampledLoop` names each one).

    Returns
    -------
    int
        n when done; k if a plant left the bounds at sample k; -(1 + k) if a mass matrix failed at k
        (or B exceeds MAX_PLANTS).
    """
    K: int = NJOINT
    S: int = 2 * NDOF
    Q = vector(MAX_PLANTS * NDOF)
    th = vector(MAX_PLANTS * NJOINT)
    a = vector(NJOINT)
    tc = vector(NJOINT)
    nx = vector(3)
    if B > MAX_PLANTS:
        return -(1 + k0)
    for k in range(k0, n):
        for b in range(B):
            if active[b]:
                for i in range(S):
                    X[(k * B + b) * S + i] = x[b * S + i]
                for i in range(S):
                    if not (abs(x[b * S + i]) <= bounds[i]):
                        return k
        for b in range(B):
            if not active[b]:
                continue
            for j in range(K):
                m: float = X[((k - delay[b]) * B + b) * S + 3 + j] if k >= delay[b] else 0.0
                if noise is not None:
                    m += noise[(b * n + k) * K + j]
                th[b * K + j] = quant[b] * nearbyint(m / quant[b]) if quant[b] > 0.0 else m
            rk: int = (ref_of[b] * n + k) * 3 * K
            if python_hook(b):
                hook_output(b, k, th, x, tc, rate_hat, d_hat)
            else:
                g: int = b * 5 * K
                for j in range(K):
                    e: int = (b * K + j) * 3
                    c: int = (b * K + j) * 6
                    if G1 is not None and k > 0:
                        for i in range(3):
                            xe[e + i] += G1[e + i] * th[b * K + j]
                    rate: float = (x[b * S + NDOF + 3 + j] if true_rate[b]
                                   else Cd[c] * xe[e] + Cd[c + 1] * xe[e + 1] + Cd[c + 2] * xe[e + 2])
                    d: float = Cd[c + 3] * xe[e] + Cd[c + 4] * xe[e + 1] + Cd[c + 5] * xe[e + 2]
                    a[j] = law(th[b * K + j], rate, ref[rk + j], ref[rk + K + j], ref[rk + 2 * K + j], gains[g + j],
                               gains[g + K + j], gains[g + 2 * K + j], gains[g + 3 * K + j], gains[g + 4 * K + j]) - d
                    rate_hat[(b * n + k) * K + j] = rate
                    d_hat[(b * n + k) * K + j] = d
                tmax: float = 0.0
                for i in range(K):
                    t: float = 0.0
                    for j in range(K):
                        t += M[(b * K + i) * K + j] * a[j]
                    tc[i] = t
                    if abs(t) > tmax:
                        tmax = abs(t)
                if limit[b] > 0.0 and tmax > limit[b]:
                    allocate(B0, b * K * K, a, limit[b], tc)
            for i in range(3):
                Q[b * NDOF + i] = 0.0
            for i in range(K):
                u: float = tc[i]
                tau_cmd[(b * n + k) * K + i] = u
                if u > sat[b]:
                    u = sat[b]
                elif u < -sat[b]:
                    u = -sat[b]
                tau_sat[(b * n + k) * K + i] = u
                Q[b * NDOF + 3 + i] = u + load[b * K + i]
        if step_plants(B, active, p, x, Q, Ts, nsub, amp, wn):
            return -(1 + k)
        for b in range(B):
            if not active[b]:
                continue
            te: int = (b * n + k) * K
            if python_hook(b):
                hook_advance(b, k, th, tau_sat if use_sat else tau_cmd)
            else:
                for j in range(K):
                    v: float = 0.0
                    for i in range(K):
                        v += (tau_sat[te + i] if use_sat else tau_cmd[te + i]) * E[(b * K + i) * K + j]
                    e2: int = (b * K + j) * 3
                    for i in range(3):
                        nx[i] = (Ad[(e2 + i) * 3] * xe[e2] + Ad[(e2 + i) * 3 + 1] * xe[e2 + 1]
                                 + Ad[(e2 + i) * 3 + 2] * xe[e2 + 2] + Bd[(e2 + i) * 2] * th[b * K + j]
                                 + Bd[(e2 + i) * 2 + 1] * v)
                    for i in range(3):
                        xe[e2 + i] = nx[i]
    for b in range(B):
        if active[b]:
            for i in range(S):
                X[(n * B + b) * S + i] = x[b * S + i]
    return n


#: The definition's functions in the order the C translation unit needs them, with whether each is
#: a helper of that unit (``static``); ``step_plants_c`` is printed as ``step_plants``.
FUNCTIONS = ((allocate, True), (step_plants_c, True), (udesmc_sampled, False))
