"""The closed loops: their one definition (the sampled loop of B controllers on B plants, and the
continuous loop of a law without states).

**Sampled** (:func:`udesmc_sampled`). Per sample k and active plant b: measure the joint angles
(delayed, noisy, quantised), complete the estimators' first-order hold, take the rate and the UDE
estimate from the estimator, evaluate the law (:func:`udesmc.control.smc.feedback_law`), map it
to torque (Eq. 11) or allocate it under the torque limit (:func:`udesmc.control.allocation.allocate`,
written the same way), clip it at the actuator, add the load, integrate every plant over the
sample (:func:`~udesmc.model.rk4.rk4`, the model's derivative), and advance every estimator (Eq. 14-18, 29, discretised).

**Continuous** (:func:`loop_deriv`, :func:`loop_rhs`, :func:`loop_rk4`). The law in every RK4 stage
(no hold), either at the true joint rates (:func:`cl_force`, a law without states) or with the
estimators in continuous time (:func:`cle_deriv`: Eq. 14, 18, 29, 30); tau = M a or allocated,
clipped, plus the load (:func:`torque_map` and :func:`actuator`, which the sampled loop uses too);
the derivative of n states for scipy's integrators, and fixed-step RK4 (exported as
``udesmc_cl_rhs``/``udesmc_cl_rk4`` and ``udesmc_cle_rhs``/``udesmc_cle_rk4``).

The functions below are written in the loop subset of Python (:mod:`udesmc.sim.to_c`), with flat
row-major indices, so that one text is both backends:

* the Python backend (:mod:`udesmc.sim.pyloop`) runs them as they stand, with the robot's
  dimensions (``NJOINT``, ``NDOF``, ``NPARAM``), the law, the plants' derivative and the
  hooks of controllers written in Python supplied as globals;
* the compiled backend (:func:`udesmc.sim.compiled.closed_loop_source`) is these functions
  printed as C by :func:`udesmc.sim.to_c.function_source`, the law printed from the same
  :func:`~udesmc.control.smc.feedback_law`, the plant's step and derivative the model's generated kernel.

The tests run both on the same plants and compare them sample for sample (and step for step), and
compare the loops with the controllers' own ``output``/``advance`` and with scipy (the one-sample
map; :func:`udesmc.sim.engine.closed_loop_rhs`, the controller's own ``output``, for the continuous loop).

Primitives (supplied per backend): ``law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)`` (Eq. 22-25);
``plants_rhs(B, active, p, y, Q, amp, wn, out)``: the derivative (Eq. 1-6, 40) of B plants, each with its
own parameters, force held (a plant whose mass matrix fails gets a non-finite derivative, as numpy's
arithmetic leaves it; a stopped one a zero derivative); ``rhs_at(p, x, xo, Q, amp, wn, xdot, xdo)``:
the plant's derivative of the state at x[xo:] into xdot[xdo:], nonzero if the mass
matrix failed; ``vector(n)``/``ivector(n)``: local arrays; ``python_hook(b)``, ``hook_output``,
``hook_advance``, ``hook_torque``: a controller written in Python (its own ``output`` and
``advance``), in the Python backend only.

RK4 is written once, :func:`udesmc.model.rk4.rk4` (beside the model, whose in-place stepper runs it too): the sampled loop's plant step (:func:`udesmc_step_plants`, the force held
over a sample) and the continuous loops' steps (:func:`loop_rk4`, the law in every stage) both call it; the
actuator (clip, load) once, :func:`actuator`, and the continuous loop's force once, :func:`cl_force` (without
states) and :func:`cle_deriv` (with the estimators), both through :func:`torque_map` and :func:`actuator`.
"""

# Names the backends supply (the robot's dimensions and the primitives above); defined here only
# so that the module imports and reads as Python.
NJOINT = NDOF = NPARAM = MAX_PLANTS = 0
law = plants_rhs = vector = ivector = nearbyint = rhs = rhs_at = None
inf = float("inf")
python_hook = hook_output = hook_advance = hook_torque = None

from ..control.allocation import allocate
from ..model.rk4 import rk4

__all__ = ["torque_map", "actuator", "plants_rhs_c", "derivative", "rk4", "udesmc_step_plants", "udesmc_sampled", "rhs_at_c", "cl_force", "udesmc_cl_rhs",
           "udesmc_cl_rk4", "cle_deriv", "loop_deriv", "loop_rhs", "loop_rk4", "udesmc_cle_rhs", "udesmc_cle_rk4", "FUNCTIONS", "C_NAMES"]


def plants_rhs_c(B: "long", active: "const long *", p: "const double *", y: "const double *", Q: "const double *",
                 amp: "const double *", wn: "const double *", out: "double *") -> "long":
    """The derivative of B plants in the compiled backend: the model kernel's rhs of each active plant, its own parameters.

    Parameters
    ----------
    B : int
        Plants.
    active : array (B,)
        0 for a stopped plant (its derivative is 0: it stays where it is).
    p : array (B, P)
        Each plant's parameter vector.
    y : array (B, 2N)
        States (q, qd).
    Q : array (B, N)
        Generalised forces.
    amp : array (B, K) or None
        Eq. (40) amplitudes (rad/s^2).
    wn : array (B,)
        Eq. (40) wavenumbers (1/rad).
    out : array (B, 2N)
        Receives (qd, qdd) of each plant.

    Returns
    -------
    int
        0. A plant whose mass matrix is not positive definite (a state gone non-finite or numerically singular)
        gets a non-finite derivative, so that its state becomes non-finite, as the numpy backend's arithmetic
        leaves it: the loop reports it diverged at the next sample, the same way on both backends, and the
        other plants run on.
    """
    S: int = 2 * NDOF
    for b in range(B):
        if active[b]:
            if rhs(p + b * NPARAM, y + b * S, Q + b * NDOF, amp + b * NJOINT if amp is not None else amp, wn[b],
                   out + b * S):
                for i in range(S):
                    out[b * S + i] = inf - inf      # not a number
        else:
            for i in range(S):
                out[b * S + i] = 0.0
    return 0


def derivative(kind: "long", B: "long", active: "const long *", p: "const double *", y: "const double *",
               Q: "const double *", amp: "const double *", wn: "const double *", r: "const double *", ro: "long",
               g: "const double *", M: "const double *", B0: "const double *", limit: "double", E: "const double *",
               Ac: "const double *", Bc: "const double *", Cc: "const double *", sat: "double",
               load: "const double *", use_sat: "long", out: "double *") -> "long":
    """The derivative RK4 integrates (:func:`~udesmc.model.rk4.rk4`): B plants with their forces held (kind 2, ``plants_rhs``), or one
    state of a continuous loop at the references r[ro:] (kind 0 or 1, :func:`loop_deriv`).

    Parameters
    ----------
    kind : int
        0: the loop of a law without states; 1: with estimator states; 2: the plants, force held.
    B, active, Q
        Kind 2: the plants, which of them move, their forces (B, N); else 1 and not read.
    p, amp, wn
        The plants' parameters and Eq. (40) amplitudes and wavenumbers ((B, P), (B, K) or None, (B,)); one row
        for a loop.
    y : array
        The state(s) at which the derivative is taken.
    r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat
        The loop's (:func:`cle_deriv`); a plant step does not read them.
    out : array
        Receives the derivative, the shape of `y`.

    Returns
    -------
    int
        0, or nonzero if a loop's mass matrix was not positive definite.
    """
    if kind == 2:
        return plants_rhs(B, active, p, y, Q, amp, wn, out)
    return loop_deriv(kind, y, 0, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, p, amp, wn[0], out, 0)


def udesmc_step_plants(B: "long", active: "const long *", p: "const double *", x: "double *", Q: "const double *",
                       Ts: "double", nsub: "long", amp: "const double *", wn: "const double *") -> "long":
    """The plant step of the sampled loop: :func:`~udesmc.model.rk4.rk4` of every active plant over Ts in nsub steps, its force held.

    Parameters
    ----------
    B : int
        Plants (at most MAX_PLANTS).
    active : array (B,)
        0 for a stopped plant (not moved).
    p : array (B, P)
        Each plant's parameter vector.
    x : array (B, 2N)
        States, advanced in place over Ts.
    Q : array (B, N)
        Generalised forces, held (zero-order hold).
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
        0, or -1 if B exceeds MAX_PLANTS (nothing done). A plant whose mass matrix is not positive definite is left
        with a non-finite state (``plants_rhs``); the others run on.
    """
    k1 = vector(MAX_PLANTS * 2 * NDOF)
    k2 = vector(MAX_PLANTS * 2 * NDOF)
    k3 = vector(MAX_PLANTS * 2 * NDOF)
    k4 = vector(MAX_PLANTS * 2 * NDOF)
    z = vector(MAX_PLANTS * 2 * NDOF)
    if B > MAX_PLANTS:
        return -1
    h: float = Ts / nsub
    for s in range(nsub):
        rk4(2, B, active, p, x, h, Q, amp, wn, Q, 0, Q, Q, Q, 0.0, Q, Q, Q, Q, 0.0, Q, 0, k1, k2, k3, k4, z)
    return 0


def torque_map(a: "const double *", M: "const double *", mo: "long", B0: "const double *", limit: "double",
               tc: "double *") -> "void":
    """The commanded torque of every loop: tau_cmd = M a (Eq. 11), or the torque allocated under the limit.

    Allocation (:func:`udesmc.control.allocation.allocate`) replaces M a where ``limit > 0`` and
    max |M a| > limit.

    Parameters
    ----------
    a : array (K,)
        The acceleration asked for (rad/s^2).
    M : array
        tau = M a; the K x K matrix used starts at `mo`.
    mo : int
        Its offset, and that of `B0`'s matrix.
    B0 : array
        The allocation's input matrix (read only when it allocates).
    limit : float
        The allocation's torque limit (N m); 0 for none.
    tc : array (K,)
        Receives tau_cmd (N m).

    Returns
    -------
    None
    """
    K: int = NJOINT
    tmax: float = 0.0
    for i in range(K):
        t: float = 0.0
        for j in range(K):
            t += M[mo + i * K + j] * a[j]
        tc[i] = t
        if abs(t) > tmax:
            tmax = abs(t)
    if limit > 0.0 and tmax > limit:
        allocate(B0, mo, a, limit, tc)


def actuator(tc: "const double *", sat: "double", load: "const double *", lo: "long", ts: "double *", Q: "double *",
             qo: "long") -> "void":
    """The actuator of every loop: tau = clip(tau_cmd, +-sat), and the generalised force Q = (0, 0, 0, tau + load).

    Parameters
    ----------
    tc : array (K,)
        tau_cmd (N m).
    sat : float
        Actuator limit (N m).
    load : array
        Load torque (N m); the K values used start at `lo`.
    lo : int
        Their offset.
    ts : array (K,)
        Receives tau (N m).
    Q : array
        Receives the generalised force from offset `qo` (N values).
    qo : int
        Its offset.

    Returns
    -------
    None
    """
    for i in range(3):
        Q[qo + i] = 0.0
    for i in range(NJOINT):
        u: float = tc[i]
        if u > sat:
            u = sat
        elif u < -sat:
            u = -sat
        ts[i] = u
        Q[qo + 3 + i] = u + load[lo + i]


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

    * record X[k, b] = x_b (every active plant); if some x_b is non-finite or beyond `bounds`, return k
      (nothing more of sample k done, so that a caller can stop those plants and call again from k);
    * the measured angles theta: x_b's joint angles `delay[b]` samples earlier (at rest, 0, before
      the start), plus noise[b, k], rounded to the encoder quantum quant[b] (0: none);
    * first-order hold: xe += G1 theta (the update begun at k - 1 completed; k > 0);
    * rate = the true joint rates (true_rate[b]) or Cd row 0 . xe; d_hat = Cd row 1 . xe (per joint);
    * a = law(theta, rate, ref[ref_of[b], k], gains_b) - d_hat; tau_cmd = M_b a, or allocate(B0_b, a, limit_b)
      where limit_b > 0 and max |M_b a| > limit_b; tau = clip(tau_cmd, +-sat_b);
    * Q_b = (0, 0, 0, tau + load_b); every active plant is integrated over Ts (:func:`udesmc_step_plants`);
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
        n when done; k if a plant left the bounds at sample k (a plant whose mass matrix failed has a non-finite
        state at the next sample); -(1 + k0) if B exceeds MAX_PLANTS.
    """
    K: int = NJOINT
    S: int = 2 * NDOF
    Q = vector(MAX_PLANTS * NDOF)
    th = vector(MAX_PLANTS * NJOINT)
    a = vector(NJOINT)
    tc = vector(NJOINT)
    ts = vector(NJOINT)
    nx = vector(3)
    if B > MAX_PLANTS:
        return -(1 + k0)
    for k in range(k0, n):
        for b in range(B):
            if active[b]:
                for i in range(S):
                    X[(k * B + b) * S + i] = x[b * S + i]
        for b in range(B):              # every plant recorded first: each one that left is stopped at its own state
            if active[b]:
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
                torque_map(a, M, b * K * K, B0, limit[b], tc)
            actuator(tc, sat[b], load, b * K, ts, Q, b * NDOF)
            for i in range(K):
                tau_cmd[(b * n + k) * K + i] = tc[i]
                tau_sat[(b * n + k) * K + i] = ts[i]
        udesmc_step_plants(B, active, p, x, Q, Ts, nsub, amp, wn)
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


def rhs_at_c(p: "const double *", x: "const double *", xo: "long", Q: "const double *", amp: "const double *",
             wn: "double", xdot: "double *", xdo: "long") -> "long":
    """The plant's derivative in the compiled backend: the model kernel's rhs of the state at x[xo:] into xdot[xdo:].

    Parameters
    ----------
    p : array (P,)
        The plant's parameter vector.
    x : array
        States; the one used starts at `xo` (2N values).
    xo : int
        Its offset.
    Q : array (N,)
        Generalised force.
    amp : array (K,) or None
        Eq. (40) amplitudes (rad/s^2).
    wn : float
        Eq. (40) wavenumber (1/rad).
    xdot : array
        Receives (qd, qdd) from offset `xdo`.
    xdo : int
        Its offset.

    Returns
    -------
    int
        0, or 1 if the mass matrix was not positive definite.
    """
    return rhs(p, x + xo, Q, amp, wn, xdot + xdo)


def cl_force(x: "const double *", xo: "long", r: "const double *", ro: "long", g: "const double *",
             M: "const double *", sat: "double", load: "const double *", Q: "double *") -> "void":
    """Generalised force of the continuous closed loop of a law without states (true joint rates).

    v_j = law(theta_j, rate_j, references, gains of joint j) for the state at x[xo:] and the
    references at r[ro:] (pos, vel, acc; each K); tau = M v (Eq. 11; a controller written in Python
    gives its own torque instead, in the Python backend); Q = (0, 0, 0, clip(tau, +-sat) + load).

    Parameters
    ----------
    x : array
        States; the one used starts at `xo` (q, qd; 2N values).
    xo : int
        Its offset.
    r : array
        References; the ones used start at `ro` (3K values).
    ro : int
        Their offset.
    g : array (5, K)
        Rows kp, kv, lam, D, eta0.
    M : array (K, K)
        tau = M v.
    sat : float
        Actuator limit (N m).
    load : array (K,)
        Load torque (N m).
    Q : array (N,)
        Receives the generalised force.

    Returns
    -------
    None
    """
    K: int = NJOINT
    v = vector(NJOINT)
    tc = vector(NJOINT)
    ts = vector(NJOINT)
    if python_hook(0):
        hook_torque(x, xo, r, ro, tc)
    else:
        for j in range(K):
            v[j] = law(x[xo + 3 + j], x[xo + NDOF + 3 + j], r[ro + j], r[ro + K + j], r[ro + 2 * K + j], g[j],
                       g[K + j], g[2 * K + j], g[3 * K + j], g[4 * K + j])
        torque_map(v, M, 0, M, 0.0, tc)
    actuator(tc, sat, load, 0, ts, Q, 0)


def loop_deriv(kind: "long", y: "const double *", yo: "long", r: "const double *", ro: "long", g: "const double *",
               M: "const double *", B0: "const double *", limit: "double", E: "const double *", Ac: "const double *",
               Bc: "const double *", Cc: "const double *", sat: "double", load: "const double *", use_sat: "long",
               p: "const double *", amp: "const double *", wn: "double", out: "double *", oo: "long") -> "long":
    """The derivative of a continuous loop: without states (kind 0, :func:`cl_force`) or with estimator states (kind 1,
    :func:`cle_deriv`); the arguments of the estimator loop, those a loop without states does not read ignored.

    Parameters
    ----------
    kind : int
        0: the loop of a law without states (state 2N); 1: with estimator states (2N + 3K).
    y, yo, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, p, amp, wn, out, oo
        As in :func:`cle_deriv`.

    Returns
    -------
    int
        0, or 1 if the mass matrix was not positive definite.
    """
    if kind == 0:
        Q = vector(NDOF)
        cl_force(y, yo, r, ro, g, M, sat, load, Q)
        return rhs_at(p, y, yo, Q, amp, wn, out, oo)
    return cle_deriv(y, yo, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, p, amp, wn, out, oo)


def loop_rhs(kind: "long", n: "long", p: "const double *", y: "const double *", r: "const double *",
             g: "const double *", M: "const double *", B0: "const double *", limit: "double", E: "const double *",
             Ac: "const double *", Bc: "const double *", Cc: "const double *", sat: "double", load: "const double *",
             use_sat: "long", amp: "const double *", wn: "double", ydot: "double *") -> "long":
    """The derivative of a continuous loop (:func:`loop_deriv`) for n states, all at the references r (3K).

    Parameters
    ----------
    kind, n, p, y, r, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, ydot
        y and ydot (n, width), width 2N (kind 0) or 2N + 3K (kind 1); the rest as in :func:`cle_deriv`.

    Returns
    -------
    int
        0, or 1 + the first row whose mass matrix was not positive definite.
    """
    W: int = 2 * NDOF + 3 * NJOINT * kind
    for b in range(n):
        if loop_deriv(kind, y, b * W, r, 0, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, p, amp, wn, ydot,
                      b * W):
            return 1 + b
    return 0


def loop_rk4(kind: "long", n: "long", p: "const double *", y: "double *", h: "double", ref: "const double *",
             g: "const double *", M: "const double *", B0: "const double *", limit: "double", E: "const double *",
             Ac: "const double *", Bc: "const double *", Cc: "const double *", sat: "double", load: "const double *",
             use_sat: "long", amp: "const double *", wn: "double", bounds: "const double *", every: "long",
             rec: "double *") -> "long":
    """Classical RK4 with step h over n steps of a continuous loop (:func:`loop_deriv`), the law at every stage.

    ref: per step the references at t_k, t_k + h/2 and t_{k+1} from the left, (n, 3 stages, 3, K).
    y (its width: 2N, or 2N + 3K with the estimators) advances in place; rec receives the initial state
    and the state after every `every` steps.

    Parameters
    ----------
    kind, n, p, y, h, ref, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, bounds, every, rec
        As above; bounds (2N,) of the plant's |q|, |qd|; the rest as in :func:`cle_deriv`.

    Returns
    -------
    int
        0; k + 1 if the plant's state after step k is non-finite or beyond `bounds` (y then holding it);
        -(k + 1) if a mass matrix was not positive definite in step k.
    """
    W: int = 2 * NDOF + 3 * NJOINT * kind
    k1 = vector(2 * NDOF + 3 * NJOINT)
    k2 = vector(2 * NDOF + 3 * NJOINT)
    k3 = vector(2 * NDOF + 3 * NJOINT)
    k4 = vector(2 * NDOF + 3 * NJOINT)
    z = vector(2 * NDOF + 3 * NJOINT)
    one = ivector(1)
    wv = vector(1)
    one[0] = 1
    wv[0] = wn
    r: int = 1
    for i in range(W):
        rec[i] = y[i]
    for k in range(n):
        if rk4(kind, 1, one, p, y, h, y, amp, wv, ref, k * 9 * NJOINT, g, M, B0, limit, E, Ac, Bc, Cc, sat, load,
               use_sat, k1, k2, k3, k4, z):
            return -(k + 1)
        if (k + 1) % every == 0:
            for i in range(W):
                rec[r * W + i] = y[i]
            r += 1
        for i in range(2 * NDOF):
            if not (abs(y[i]) <= bounds[i]):
                return k + 1
    return 0


def udesmc_cl_rhs(n: "long", p: "const double *", y: "const double *", r: "const double *", g: "const double *",
                  M: "const double *", sat: "double", load: "const double *", amp: "const double *", wn: "double",
                  ydot: "double *") -> "long":
    """Derivative of the continuous closed loop of a law without states (:func:`cl_force`) for n states at the references r.

    Parameters
    ----------
    n, p, y, r, g, M, sat, load, amp, wn, ydot
        y and ydot (n, 2N); r (3K,) [pos, vel, acc]; the rest as in :func:`cl_force` and :func:`rhs_at_c`.

    Returns
    -------
    int
        0, or 1 + the first row whose mass matrix was not positive definite.
    """
    return loop_rhs(0, n, p, y, r, g, M, M, 0.0, M, M, M, M, sat, load, 0, amp, wn, ydot)


def udesmc_cl_rk4(n: "long", p: "const double *", y: "double *", h: "double", ref: "const double *",
                  g: "const double *", M: "const double *", sat: "double", load: "const double *",
                  amp: "const double *", wn: "double", bounds: "const double *", every: "long",
                  rec: "double *") -> "long":
    """RK4 with step h over n steps of the continuous closed loop of a law without states (:func:`loop_rk4`, kind 0).

    Parameters
    ----------
    n, p, y, h, ref, g, M, sat, load, amp, wn, bounds, every, rec
        y (2N) advances in place; rec (1 + n // every, 2N); the rest as in :func:`loop_rk4`.

    Returns
    -------
    int
        0; k + 1 if the state after step k is non-finite or beyond `bounds`; -(k + 1) if a mass matrix
        was not positive definite in step k.
    """
    return loop_rk4(0, n, p, y, h, ref, g, M, M, 0.0, M, M, M, M, sat, load, 0, amp, wn, bounds, every, rec)


def cle_deriv(y: "const double *", yo: "long", r: "const double *", ro: "long", g: "const double *",
              M: "const double *", B0: "const double *", limit: "double", E: "const double *", Ac: "const double *",
              Bc: "const double *", Cc: "const double *", sat: "double", load: "const double *", use_sat: "long",
              p: "const double *", amp: "const double *", wn: "double", out: "double *", oo: "long") -> "long":
    """Derivative of the continuous closed loop with estimator states (observer + UDE in continuous time).

    The state at y[yo:] is (q, qd, e) with e = (x_hat1[0..K-1], x_hat2[...], z[...]); per joint j the
    estimator's outputs are rate_j, d_j = Cc_j e_j (Eq. 30, 18), the law a_j = law(theta_j, rate_j,
    references, gains) - d_j; tau_cmd = M a (Eq. 11), or allocate(B0, a, limit) where limit > 0 and
    max |M a| > limit; tau = clip(tau_cmd, +-sat); the plant moves with Q = (0, 0, 0, tau + load), the
    estimator with e_j' = Ac_j e_j + Bc_j (theta_j, u_j), u = E^T tau_e and tau_e = tau (use_sat) or
    tau_cmd (Eq. 14, 29). The derivative goes to out[oo:].

    Parameters
    ----------
    y : array
        States; the one used starts at `yo` (2N + 3K values).
    yo : int
        Its offset.
    r : array
        References; the ones used start at `ro` (pos, vel, acc; 3K values).
    ro : int
        Their offset.
    g : array (5, K)
        Rows kp, kv, lam, D, eta0.
    M : array (K, K)
        tau = M a.
    B0 : array (K, K)
        The allocation's input matrix.
    limit : float
        The allocation's torque limit (N m); 0 for none.
    E : array (K, K)
        u = E^T tau_e (the nominal model's input matrix for a coupled one, else the identity).
    Ac, Bc, Cc : arrays (K, 3, 3), (K, 3, 2), (K, 2, 3)
        Each joint's estimator: states, inputs (theta, u), outputs (rate, d).
    sat : float
        Actuator limit (N m).
    load : array (K,)
        Load torque (N m).
    use_sat : int
        Nonzero: the estimator takes the saturated torque.
    p, amp, wn
        The plant's parameters and Eq. (40) (:func:`rhs_at_c`).
    out : array
        Receives y' from offset `oo` (2N + 3K values).
    oo : int
        Its offset.

    Returns
    -------
    int
        0, or 1 if the mass matrix was not positive definite.
    """
    K: int = NJOINT
    S: int = 2 * NDOF
    a = vector(NJOINT)
    tc = vector(NJOINT)
    ts = vector(NJOINT)
    Q = vector(NDOF)
    for j in range(K):
        c: int = j * 6
        rate: float = Cc[c] * y[yo + S + j] + Cc[c + 1] * y[yo + S + K + j] + Cc[c + 2] * y[yo + S + 2 * K + j]
        d: float = Cc[c + 3] * y[yo + S + j] + Cc[c + 4] * y[yo + S + K + j] + Cc[c + 5] * y[yo + S + 2 * K + j]
        a[j] = law(y[yo + 3 + j], rate, r[ro + j], r[ro + K + j], r[ro + 2 * K + j], g[j], g[K + j], g[2 * K + j],
                   g[3 * K + j], g[4 * K + j]) - d
    torque_map(a, M, 0, B0, limit, tc)
    actuator(tc, sat, load, 0, ts, Q, 0)
    if rhs_at(p, y, yo, Q, amp, wn, out, oo):
        return 1
    for j in range(K):
        v: float = 0.0
        for i in range(K):
            v += (ts[i] if use_sat else tc[i]) * E[i * K + j]
        for i in range(3):
            m: int = (j * 3 + i) * 3
            out[oo + S + i * K + j] = (Ac[m] * y[yo + S + j] + Ac[m + 1] * y[yo + S + K + j]
                                       + Ac[m + 2] * y[yo + S + 2 * K + j] + Bc[(j * 3 + i) * 2] * y[yo + 3 + j]
                                       + Bc[(j * 3 + i) * 2 + 1] * v)
    return 0


def udesmc_cle_rhs(n: "long", p: "const double *", y: "const double *", r: "const double *", g: "const double *",
                   M: "const double *", B0: "const double *", limit: "double", E: "const double *",
                   Ac: "const double *", Bc: "const double *", Cc: "const double *", sat: "double",
                   load: "const double *", use_sat: "long", amp: "const double *", wn: "double",
                   ydot: "double *") -> "long":
    """Derivative of the continuous closed loop with estimator states (:func:`cle_deriv`) for n states at the references r.

    Parameters
    ----------
    n, p, y, r, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, ydot
        y and ydot (n, 2N + 3K); r (3K,) [pos, vel, acc]; the rest as in :func:`cle_deriv`.

    Returns
    -------
    int
        0, or 1 + the first row whose mass matrix was not positive definite.
    """
    return loop_rhs(1, n, p, y, r, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, ydot)


def udesmc_cle_rk4(n: "long", p: "const double *", y: "double *", h: "double", ref: "const double *",
                   g: "const double *", M: "const double *", B0: "const double *", limit: "double",
                   E: "const double *", Ac: "const double *", Bc: "const double *", Cc: "const double *",
                   sat: "double", load: "const double *", use_sat: "long", amp: "const double *", wn: "double",
                   bounds: "const double *", every: "long", rec: "double *") -> "long":
    """RK4 with step h over n steps of the continuous closed loop with estimator states (:func:`loop_rk4`, kind 1).

    Parameters
    ----------
    n, p, y, h, ref, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, bounds, every, rec
        y (2N + 3K) advances in place; rec (1 + n // every, 2N + 3K); the rest as in :func:`loop_rk4`.

    Returns
    -------
    int
        0; k + 1 if the plant's state after step k is non-finite or beyond `bounds`; -(k + 1) if a mass
        matrix was not positive definite in step k.
    """
    return loop_rk4(1, n, p, y, h, ref, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat, amp, wn, bounds, every,
                    rec)


#: The definition's functions in the order the C translation unit needs them, with whether each is
#: a helper of that unit (``static``).
FUNCTIONS = ((allocate, True), (torque_map, True), (actuator, True), (rhs_at_c, True), (cl_force, True),
             (cle_deriv, True), (loop_deriv, True), (loop_rhs, True), (plants_rhs_c, True), (derivative, True),
             (rk4, True), (udesmc_step_plants, False), (udesmc_sampled, False), (loop_rk4, True),
             (udesmc_cl_rhs, False), (udesmc_cl_rk4, False), (udesmc_cle_rhs, False), (udesmc_cle_rk4, False))
#: The functions the compiled backend prints under another name (the Python backend supplies its own).
C_NAMES = {plants_rhs_c: "plants_rhs", rhs_at_c: "rhs_at"}
