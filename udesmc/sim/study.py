"""The paper's simulation study and what the linear analysis says about it.

* :func:`paper_study` - the three controllers with the printed gains (Tables 2-4) on the
  scenario's true plant, batched in one run; :data:`PAPER_TABLE5` is the paper's Table 5.
* :func:`linear_comparison` - per joint, the measured decay of the error after the
  references stop beside the eigenvalues the linear analysis predicts, and the measured
  spread of r = b_true / b_nominal along the run beside the stable range of r.
* :func:`sound_design_study` - a separate run with a nominal b and SMC + UDE gains from
  the design tools of :mod:`udesmc.linear` (stable coupled loop with a margin), on the
  SAME scenario.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .engine import CONTROLLER_NAMES, paper_controllers, run
from .results import Study

__all__ = ["PAPER_TABLE5", "paper_study", "JointComparison", "linear_comparison", "SoundDesign",
           "sound_design_study", "predicted_spectrum", "gain_spread", "TorqueLimitBound", "torque_limit_bound",
           "min_max_tracking_error"]

#: Table 5 of the paper: 100 max|e_i| / A_i (%) per joint, controllers 1-3.
PAPER_TABLE5 = {
    "smc": (2.10, 0.87, 0.96, 4.10, 2.62, 3.14),
    "pd-ude": (1.75, 1.92, 5.50, 4.71, 2.23, 2.10),
    "smc-ude": (0.70, 0.35, 0.44, 2.27, 0.35, 0.23),
}


def paper_study(setup, gains, names=CONTROLLER_NAMES, keep_going: bool = True, **options) -> Study:
    """Run the paper's controllers (printed gains, the setup's nominal b) on the setup's plant.

    Parameters
    ----------
    setup : ScenarioSetup
    gains : Gains
    names : sequence of str
        Controllers to run, batched.
    keep_going : bool
        Mark a diverged controller instead of raising (default True, so the others are still compared).
    **options
        Passed to :func:`udesmc.sim.engine.run` (estimator_torque, anti_windup, substeps, duration).
    """
    return run(setup, paper_controllers(gains, setup.b, setup.sample_time, names), keep_going=keep_going, **options)


def predicted_spectrum(ctrl, r: float = 1.0, sample_time: float | None = None) -> list[np.ndarray]:
    """Closed-loop eigenvalues (1/s) of each joint's linear loop as implemented, with r = b_true / b.

    SMC + UDE and PD + UDE use :mod:`udesmc.linear` (observer, UDE fed by the observer's rate,
    switching term linearised, k sgn(s) ~ eta0 s). The SMC baseline has no estimator; its error
    obeys e'' + r (lam + eta0) e' + r lam eta0 e = 0 (switching term linearised, true rates).
    With `sample_time` the sampled loop is used and its eigenvalues are returned as
    ln(z) / T_s (continuous-time equivalents).
    """
    K = ctrl.n_joints
    if ctrl.estimator is None:
        lam, eta0 = np.asarray(ctrl.lam), np.asarray(ctrl.eta0)
        out = []
        for j in range(K):
            A = np.array([[0.0, 1.0], [-r * lam[j] * eta0[j], -r * (lam[j] + eta0[j])]])
            if sample_time is not None:
                from scipy.linalg import expm

                # plant e'' = r u with u = -(kp e + kv e') held over the sample
                aug = np.zeros((3, 3))
                aug[:2, :2] = [[0.0, 1.0], [0.0, 0.0]]
                aug[1, 2] = r
                E = expm(aug * sample_time)
                Kf = np.array([[lam[j] * eta0[j], lam[j] + eta0[j]]])
                Phi = E[:2, :2] - E[:2, 2:] @ Kf
                out.append(np.log(np.linalg.eigvals(Phi).astype(complex)) / sample_time)
            else:
                out.append(np.linalg.eigvals(A))
        return out
    from ..linear import LoopParameters
    from ..linear.error_system import implemented_matrix

    p = LoopParameters.from_controller(ctrl, linearise_switching=True)
    out = []
    for j in range(K):
        if sample_time is None:
            out.append(np.linalg.eigvals(implemented_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j], r)))
        else:
            from ..linear.robustness import sampled_loop_matrix

            z = np.linalg.eigvals(sampled_loop_matrix(p, j, r, sample_time)).astype(complex)
            out.append(np.log(z) / sample_time)
    return out


def _stable_r(ctrl, sample_time):
    """Per joint (r_min, r_max) continuous and sampled; NaN where the tools give none."""
    K = ctrl.n_joints
    cont = np.full((K, 2), np.nan)
    samp = np.full((K, 2), np.nan)
    if ctrl.estimator is None:
        cont[:, 0], cont[:, 1] = 0.0, np.inf
        for j in range(K):                   # largest r with the sampled 2 x 2 loop stable (bisection)
            lo, hi = 1e-6, 1e6
            f = lambda r: np.max(np.real(predicted_spectrum(ctrl, r, sample_time)[j])) < 0  # noqa: E731
            if not f(lo):
                continue
            for _ in range(80):
                mid = np.sqrt(lo * hi)
                lo, hi = (mid, hi) if f(mid) else (lo, mid)
            samp[j] = (0.0, lo)
        return cont, samp
    from ..linear import LoopParameters
    from ..linear.robustness import sampled_r_range, stable_r_range

    p = LoopParameters.from_controller(ctrl, linearise_switching=True)
    lo, hi = stable_r_range(p.kp, p.kv, p.beta1, p.beta2, p.tf)
    cont[:, 0], cont[:, 1] = lo, hi
    for j in range(K):
        samp[j] = sampled_r_range(p, j, sample_time)
    return cont, samp


@dataclass
class JointComparison:
    """Linear against nonlinear for one controller (arrays per joint).

    measured_decay : rate sigma (1/s) of the error rate after the references stop (fit of log|e'|);
    fit_residual : RMS residual of that fit (large: not one decaying exponential);
    predicted_dominant : rightmost eigenvalue of the linear loop at r = 1 (1/s, complex);
    predicted_dominant_r : the same with r = the run's mean b_true / b (the model's actual gain);
    r_min, r_max, r_mean : measured b_true / b along the run (diag of H*(q)^-1 of the true plant);
    stable_r : (K, 2) stable range of r in continuous time; stable_r_sampled : (K, 2) at T_s;
    inside : whether the measured [r_min, r_max] lies inside the sampled stable range.
    """

    controller: str
    measured_decay: np.ndarray
    fit_residual: np.ndarray
    predicted_dominant: np.ndarray
    predicted_dominant_r: np.ndarray
    r_min: np.ndarray
    r_max: np.ndarray
    r_mean: np.ndarray
    stable_r: np.ndarray
    stable_r_sampled: np.ndarray
    inside: np.ndarray
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def linear_comparison(study: Study, gains) -> dict:
    """{controller: JointComparison} for every controller of `study` (the paper's controllers).

    The decay is measured on [stop + 1 s, end] of each run; runs that diverged are
    compared up to their end.
    """
    setup = study.setup
    Ts = setup.sample_time
    ctrls = {c.name: c for c in paper_controllers(gains, setup.b, Ts, [n for n in study.names
                                                                      if n in CONTROLLER_NAMES])}
    out = {}
    for name, c in ctrls.items():
        res = study[name]
        sigma, resid = res.decay_after_stop()
        ratio = res.b_ratio()
        rmin, rmax, rmean = ratio.min(axis=0), ratio.max(axis=0), ratio.mean(axis=0)
        pred1 = predicted_spectrum(c, 1.0)
        dom1 = np.array([e[np.argmax(e.real)] for e in pred1])
        dom_r = np.array([predicted_spectrum(c, float(rmean[j]))[j][np.argmax(predicted_spectrum(
            c, float(rmean[j]))[j].real)] for j in range(c.n_joints)])
        cont, samp = _stable_r(c, Ts)
        inside = (rmin >= samp[:, 0]) & (rmax <= samp[:, 1])
        notes = []
        if res.diverged:
            notes.append(res.diverged)
        out[name] = JointComparison(name, sigma, resid, dom1, dom_r, rmin, rmax, rmean, cont, samp, inside, notes)
    return out


@dataclass
class SoundDesign:
    """A nominal b and SMC + UDE gains from :func:`udesmc.linear.robustness.propose_design` and its run."""

    design: object
    study: Study
    paper_b: np.ndarray

    @property
    def result(self):
        return self.study["smc-ude"]


def sound_design_study(setup, margin: float = 0.5, plants=None, **options) -> SoundDesign:
    """Design with the linear tools from the NOMINAL robot and run it on the SAME scenario.

    The design sees the nominal robot and, as robustness plants, the nominal robot with
    the scenario's parameter scaling (the stated +20 % uncertainty) unless `plants` is given;
    it never sees the run. b is a multiple of the mean diag(H*(q)^-1) along the references
    (the joint acceleration per unit torque with the other joints and the base free).

    Raises
    ------
    DesignError
        If the tools find no design with the margin.
    """
    from ..linear.robustness import propose_design
    from .reference import reference
    from .scenario import true_plant

    sc = setup.scenario
    t = np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 241)
    angles = reference(sc.reference, t)[0]
    if plants is None:
        plants = (true_plant(setup.robot, sc),)
    d = propose_design(setup.robot, angles, plants=plants, sample_time=sc.sample_time, margin=margin)

    b = np.asarray(d.b, dtype=float)
    designed = dataclasses.replace(setup, nominal=SimpleNamespace(method="design", b=b, H0=1.0 / b))
    study = run(designed, [d.controller(sc.sample_time)], keep_going=True, **options)
    return SoundDesign(design=d, study=study, paper_b=setup.b)


def gain_spread(robot, joint_angles) -> dict:
    """How far a per-joint (diagonal) b can match the coupled input matrix H*(q)^-1.

    The UDE loops see the input matrix R(q) = H*(q)^-1 diag(1/b); its eigenvalues are real and
    positive. Returns the spread max eig / min eig over the configurations for b = the mean
    diag H*^-1 and the smallest spread any diagonal b reaches (Nelder-Mead on log b), with that b.

    Parameters
    ----------
    robot : SpaceRobot
    joint_angles : array_like, shape (n, K)
        Configurations (rad); the base at the zero pose.
    """
    from scipy.optimize import minimize

    from ..model.nominal import joint_trajectory_configurations

    M = np.linalg.inv(robot.generalized_inertia(joint_trajectory_configurations(robot, joint_angles)))

    def spread(log_inv_b):
        d = np.exp(0.5 * log_inv_b)
        ev = np.linalg.eigvalsh(d[:, None] * M * d[None, :])
        return float(np.log(ev.max() / ev.min()))

    b0 = np.diagonal(M, axis1=-2, axis2=-1).mean(axis=0)
    x0 = -np.log(b0)
    res = minimize(spread, x0, method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-5, "fatol": 1e-8})
    best = min(res.fun, spread(x0))
    return {"spread_mean_diag": float(np.exp(spread(x0))), "spread_best": float(np.exp(best)),
            "b_best": np.exp(-res.x) if res.fun <= spread(x0) else b0}


@dataclass
class TorqueLimitBound:
    """A controller-independent lower bound on Table 5 from the torque limit (see :func:`torque_limit_bound`).

    bound_percent : lower bound on max_i 100 max_t |e_i(t)| / A_i (%), over all controllers with |tau| <= limit;
    direction : the joint-space direction u (unit vector) that gives it; accel_limit : the bound a on
    |d^2/dt^2 u^T theta| (rad/s^2); worst_time : where the best trajectory of u^T theta has its largest error (s).
    """

    bound_percent: float
    direction: np.ndarray
    accel_limit: float
    worst_time: float
    candidates: list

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
    >>> from udesmc.sim.study import min_max_tracking_error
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


def torque_limit_bound(setup, dt: float = 0.02) -> TorqueLimitBound:
    """Lower bound on the largest Table 5 entry that ANY controller with |tau_i| <= limit can reach.

    For a direction u in joint space, z = u^T theta obeys z'' = (H*^-1 u)^T tau + u^T g with g the
    joint acceleration at zero controller torque (velocity terms, load torque, Eq. 40). Evaluated
    along the reference (q = q_d, the base velocity from zero momentum), |z''| <= a with
    a = max_t (limit ||H*^-1 u||_1 + |u^T g|). Starting from rest at z = 0, the smallest possible
    max_t |z - u^T theta_d| under |z''| <= a is a linear programme on a grid of step `dt`
    (second differences <= a dt^2, a relaxation, so its optimum is a valid lower bound). As
    |u^T e| <= ||u||_1 max_i |e_i|, max_i max_t |e_i| >= optimum / ||u||_1. Directions tried: the
    eigenvectors of H* at the start and at the stop and the maximisers of the ramp formulas
    (u^T v)^2 / (2 a ||u||_1) (start, from rest) and (u^T v)^2 / (8 a ||u||_1) (the stop's kink).
    The inertia is taken along the reference, so the bound holds for errors small enough that
    q stays close to q_d (a first-order statement; the report says so).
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
    g = robot.rhs(x, Q, perturbation=setup.perturbation)[:, 2 * N - K:]
    Minv = np.linalg.inv(robot.generalized_inertia(q))
    lim = setup.saturation
    amp = np.asarray(sc.reference.amplitude, dtype=float)

    def accel(u):
        return float(np.max(lim * np.abs(Minv @ u).sum(axis=1) + np.abs(g @ u)))

    sub = slice(None, None, 10)                             # the direction search uses every 10th configuration
    Msub, gsub = Minv[sub], g[sub]

    def ramp(u, k, div):
        u = u / np.linalg.norm(u)
        a = np.max(lim * np.abs(Msub @ u).sum(axis=1) + np.abs(gsub @ u))
        return -(u @ vel[k]) ** 2 / (div * a * np.abs(u).sum())

    k_stop = int(np.searchsorted(t, sc.reference.stop_time)) - 1
    cands = [np.linalg.eigh(np.linalg.inv(Minv[k]))[1][:, -1] for k in (0, max(k_stop, 0))]
    for k, div in ((0, 2.0), (max(k_stop, 0), 8.0)):
        best = min((minimize(ramp, np.random.default_rng(s).normal(size=K), args=(k, div), method="Nelder-Mead",
                             options={"maxiter": 3000, "xatol": 1e-7, "fatol": 1e-12}) for s in range(6)),
                   key=lambda r: r.fun)
        cands.append(best.x / np.linalg.norm(best.x))
    n = len(t)
    results = []
    for u in cands:
        a = accel(u)
        zd = pos @ u
        opt = min_max_tracking_error(zd, a, dt)
        if opt is None:
            continue
        e_dir, z = opt
        results.append((e_dir / np.abs(u).sum(), u, a, float(t[int(np.argmax(np.abs(z - zd)))])))
    best = max(results, key=lambda r: r[0])
    pct = 100.0 * best[0] / float(np.max(amp))
    return TorqueLimitBound(bound_percent=pct, direction=best[1], accel_limit=best[2], worst_time=best[3],
                            candidates=[100.0 * r[0] / float(np.max(amp)) for r in results])
