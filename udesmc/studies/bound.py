"""What no controller with |tau| <= limit can do better than: a lower bound on Table 5 from the torque limit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TorqueLimitBound", "torque_limit_bound", "min_max_tracking_error"]


@dataclass
class TorqueLimitBound:
    """A controller-independent lower bound on Table 5 from the torque limit (see :func:`torque_limit_bound`).

    bound_percent : lower bound on max_i 100 max_t |e_i(t)| / A_i (%), over all controllers with |tau| <= limit;
    direction : the joint-space direction u (unit vector) that gives it; accel_limit : the bound a on
    |d^2/dt^2 u^T theta| (rad/s^2); worst_time : where the best trajectory of u^T theta has its largest error (s);
    per_joint_percent : (K,) the same bound for each joint alone (u = the joint's unit vector): no controller
    brings joint i's Table 5 entry below it; per_joint_time : (K,) where each of those errors occurs (s).
    """

    bound_percent: float
    direction: np.ndarray
    accel_limit: float
    worst_time: float
    candidates: list
    per_joint_percent: np.ndarray = None
    per_joint_time: np.ndarray = None

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def min_max_tracking_error(zd, accel_limit: float, dt: float):
    """Smallest max_k |z_k - zd_k| over trajectories from rest at 0 with |z''| <= accel_limit (linear programme).

    The grid has step `dt` (s); |z''| <= a implies second differences <= a dt^2 and
    |z_1 - z_0| <= a dt^2 / 2, so the optimum is a lower bound for the continuous problem.
    Returns ``(optimum, z)`` or None if the solver fails.

    Examples
    --------
    A ramp of slope v from rest: the lag cannot drop below v^2 / (2 a).

    >>> import numpy as np
    >>> from udesmc.studies.bound import min_max_tracking_error
    >>> t = np.arange(0.0, 3.0, 0.001)
    >>> e, _ = min_max_tracking_error(0.5 * t, 2.0, 0.001)
    >>> abs(e - 0.5 ** 2 / (2 * 2.0)) < 1e-3
    True
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    zd = np.asarray(zd, dtype=float)
    n, a = zd.size, float(accel_limit)
    D2 = sp.diags([np.ones(n - 2), -2.0 * np.ones(n - 2), np.ones(n - 2)], [0, 1, 2], shape=(n - 2, n))
    I = sp.identity(n, format="csr")
    col = sp.csr_matrix(np.ones((n, 1)))
    d1 = sp.csr_matrix(([-1.0, 1.0], ([0, 0], [0, 1])), shape=(1, n))
    pad2, pad1 = sp.csr_matrix((n - 2, 1)), sp.csr_matrix((1, 1))
    A_ub = sp.vstack([sp.hstack([D2, pad2]), sp.hstack([-D2, pad2]), sp.hstack([I, -col]), sp.hstack([-I, -col]),
                      sp.hstack([d1, pad1]), sp.hstack([-d1, pad1])]).tocsr()
    b_ub = np.concatenate([np.full(2 * (n - 2), a * dt * dt), zd, -zd, [0.5 * a * dt * dt] * 2])
    A_eq = sp.csr_matrix(([1.0], ([0], [0])), shape=(1, n + 1))
    c = np.zeros(n + 1)
    c[-1] = 1.0
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[0.0], bounds=[(None, None)] * n + [(0, None)],
                  method="highs")
    return (float(res.x[-1]), res.x[:n]) if res.success else None


def torque_limit_bound(setup, dt: float = 0.02, joint_steps: int = 4) -> TorqueLimitBound:
    """Lower bound on the largest Table 5 entry that ANY controller with |tau_i| <= limit can reach.

    For a direction u in joint space, z = u^T theta obeys z'' = (H*^-1 u)^T tau + u^T g with g the
    joint acceleration at zero controller torque (velocity terms, load torque, Eq. 40). Evaluated
    along the reference (q = q_d, the base velocity from zero momentum), |z''| <= a with
    a = max_t (limit ||H*^-1 u||_1 + |u^T g|). Starting from rest at z = 0, the smallest possible
    max_t |z - u^T theta_d| under |z''| <= a is a linear programme on a grid of step `dt`
    (second differences <= a dt^2, a relaxation, so its optimum is a valid lower bound). As
    |u^T e| <= ||u||_1 max_i |e_i|, max_i max_t |e_i| >= optimum / ||u||_1. Directions tried: the
    eigenvectors of H* at the start and at the stop and the maximisers of the ramp formulas
    (u^T v)^2 / (2 a ||u||_1) (start, from rest) and (u^T v)^2 / (8 a ||u||_1) (the stop's kink);
    the joints' unit vectors give the per-joint bounds (on a grid `joint_steps` times finer). Table 5 takes max |e| over the whole run
    from t = 0, which is what is bounded.

    The LP and the projection |u^T e| <= ||u||_1 max_i |e_i| are exact. What is not: the inertia
    and the velocity terms are taken along the reference, so the bound holds for errors small enough
    that q stays close to q_d (a first-order statement; the report says so). The term of Eq. (40)
    is NOT taken along the reference: it changes sign every 0.05 rad of error (wavenumber 20 pi), so
    its worst case sum_i |u_i| amplitude_i enters a instead.
    """
    from scipy.optimize import minimize

    from ..model.nominal import joint_trajectory_configurations

    sc = setup.scenario
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    t = np.arange(int(round(sc.duration / dt)) + 1) * dt
    pos, vel, _ = setup.reference(np.minimum(t, np.nextafter(sc.duration, 0.0)))
    q = joint_trajectory_configurations(robot, pos)
    H = robot.mass_matrix(q)
    vb = -np.linalg.solve(H[:, :N - K, :N - K], (H[:, :N - K, N - K:] @ vel[..., None]))[..., 0]  # zero momentum
    x = np.concatenate([q, np.concatenate([vb, vel], axis=1)], axis=1)
    Q = np.zeros((len(t), N))
    Q[:, N - K:] = setup.load_torque
    g = robot.rhs(x, Q, perturbation=None)[:, 2 * N - K:]          # velocity terms and load torque
    pert = np.zeros(K) if setup.perturbation is None else np.abs(np.asarray(setup.perturbation[0], dtype=float))
    Minv = np.linalg.inv(robot.generalized_inertia(q))
    lim = setup.saturation
    amp = np.asarray(sc.reference.amplitude, dtype=float)

    def accel(u):
        return float(np.max(lim * np.abs(Minv @ u).sum(axis=1) + np.abs(g @ u)) + pert @ np.abs(u))

    sub = slice(None, None, 10)                             # the direction search uses every 10th configuration
    Msub, gsub = Minv[sub], g[sub]

    def ramp(u, k, div):
        u = u / np.linalg.norm(u)
        a = np.max(lim * np.abs(Msub @ u).sum(axis=1) + np.abs(gsub @ u)) + pert @ np.abs(u)
        return -(u @ vel[k]) ** 2 / (div * a * np.abs(u).sum())

    k_stop = int(np.searchsorted(t, sc.reference.stop_time)) - 1
    cands = [np.linalg.eigh(np.linalg.inv(Minv[k]))[1][:, -1] for k in (0, max(k_stop, 0))]
    for k, div in ((0, 2.0), (max(k_stop, 0), 8.0)):
        best = min((minimize(ramp, np.random.default_rng(s).normal(size=K), args=(k, div), method="Nelder-Mead",
                             options={"maxiter": 3000, "xatol": 1e-7, "fatol": 1e-12}) for s in range(6)),
                   key=lambda r: r.fun)
        cands.append(best.x / np.linalg.norm(best.x))

    def bound(u, times, positions, h):
        a = accel(u)
        zd = positions @ u
        opt = min_max_tracking_error(zd, a, h)
        if opt is None:
            return None
        e_dir, z = opt
        return (e_dir / np.abs(u).sum(), u, a, float(times[int(np.argmax(np.abs(z - zd)))]))

    results = [r for r in (bound(u, t, pos, dt) for u in cands) if r is not None]
    # one joint alone can be driven hard, so its bound is small: a finer grid resolves it
    fine = joint_steps
    tf = np.arange(int(round(sc.duration / dt * fine)) + 1) * (dt / fine)
    tf = np.minimum(tf, np.nextafter(sc.duration, 0.0))
    pos_f = setup.reference(tf)[0]
    joint = [bound(u, tf, pos_f, dt / fine) for u in np.eye(K)]
    best = max(results + [r for r in joint if r is not None], key=lambda r: r[0])
    pct = 100.0 * best[0] / float(np.max(amp))
    per = np.array([np.nan if r is None else 100.0 * r[0] / amp[i] for i, r in enumerate(joint)])
    per_t = np.array([np.nan if r is None else r[3] for r in joint])
    return TorqueLimitBound(bound_percent=pct, direction=best[1], accel_limit=best[2], worst_time=best[3],
                            candidates=[100.0 * r[0] / float(np.max(amp)) for r in results],
                            per_joint_percent=per, per_joint_time=per_t)
