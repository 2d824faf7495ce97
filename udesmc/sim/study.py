"""The paper's simulation study and what the linear analysis says about it.

* :func:`paper_study` - the three controllers with the printed gains (Tables 2-4) on the
  scenario's true plant, batched in one run; :data:`PAPER_TABLE5` is the paper's Table 5.
* :func:`linear_comparison` - per joint, the measured decay of the error after the
  references stop beside the eigenvalues the linear analysis predicts, and the measured
  spread of r = b_true / b_nominal along the run beside the stable range of r.
* :func:`sound_design_study` - a separate run with a nominal model and SMC + UDE gains from
  the design tools of :mod:`udesmc.linear` (stable coupled loop with a margin), on the
  SAME scenario: a diagonal b, or (beyond the paper) a full H0 with torque allocation;
  :func:`zoh_counterpart` runs the same gains with the paper's zero-order-hold estimator.
* :func:`torque_limit_bound` - what no controller with |tau| <= limit can do better than.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .engine import CONTROLLER_NAMES, paper_controllers, run
from .results import Study

__all__ = ["PAPER_TABLE5", "paper_study", "JointComparison", "linear_comparison", "SoundDesign",
           "sound_design_study", "zoh_counterpart", "predicted_spectrum", "gain_spread", "TorqueLimitBound",
           "torque_limit_bound", "min_max_tracking_error"]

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
    hold = setup.scenario.controller.estimator_hold
    return run(setup, paper_controllers(gains, setup.nominal_input, setup.sample_time, names, hold),
               keep_going=keep_going, **options)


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
    """A nominal model and SMC + UDE gains from :func:`udesmc.linear.robustness.propose_design` and its run.

    design : the ProposedDesign run; study : its run on the scenario (controller "smc-ude");
    paper_b : the scenario's b; screening : {label: Table 5 row (%)} of the shortlisted designs on the
    design model (the NOMINAL robot with the scenario's references, torque limit and load torque,
    without Eq. 40: what a designer can simulate), empty when no shortlist was simulated;
    torque_limit : the allocation limit the controller used (N m) or None.
    """

    design: object
    study: Study
    paper_b: np.ndarray
    screening: dict = field(default_factory=dict)
    torque_limit: float | None = None

    @property
    def result(self):
        return self.study["smc-ude"]

    def window_ratios(self, start_transient: float = 3.0) -> dict:
        """100 max|e_i| / A_i (%) over parts of the run: {"start": [0, t1), "tracking": [t1, stop), "after stop": [stop, end]}.

        Table 5 takes the whole run; the parts show where its largest entries come from (the
        start from rest against references moving at A w, the stop's rate jump, or the tracking itself).
        """
        r = self.result
        stop = r.setup.scenario.reference.stop_time
        amp = np.asarray(r.setup.scenario.reference.amplitude, dtype=float)
        e = np.abs(r.error)
        out = {}
        for name, lo, hi in (("start", 0.0, start_transient), ("tracking", start_transient, stop),
                             ("after stop", stop, np.inf)):
            sel = (r.t >= lo) & (r.t < hi)
            out[name] = 100.0 * e[sel].max(axis=0) / amp if sel.any() else np.full(amp.shape, np.nan)
        return out

    @property
    def at_limit_fraction(self) -> float:
        """Fraction of samples with some joint's applied torque at the limit (allocation or clipping)."""
        r = self.result
        return float(np.mean(np.any(np.abs(r.tau) >= r.setup.saturation * (1 - 1e-9), axis=1)))


def _design_inputs(setup, plants):
    from .reference import reference
    from .scenario import true_plant

    sc = setup.scenario
    t = np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 241)
    angles = reference(sc.reference, t)[0]
    return angles, ((true_plant(setup.robot, sc),) if plants is None else plants)


def sound_design_study(setup, margin: float = 0.5, plants=None, nominal: str = "diagonal",
                       holds=("zoh", "foh"), screen: bool = True, **options) -> SoundDesign:
    """Design with the linear tools from the NOMINAL robot and run it on the SAME scenario.

    The design sees the nominal robot and, as robustness plants, the nominal robot with
    the scenario's parameter scaling (the stated +20 % uncertainty) unless `plants` is given;
    it never sees the run. ``nominal="diagonal"``: b is a multiple of the mean diag(H*(q)^-1)
    along the references (the joint acceleration per unit torque with the other joints and the
    base free). ``nominal="coupled"`` (beyond the paper): H0 is the full mean of H*(q) of the
    nominal robot (:func:`udesmc.model.nominal.nominal_model` ``"coupled"``), tau = H0 a, with
    torque allocation under the scenario's limit; the linear search returns one design per
    (lam, eta0) and, with `screen`, they are simulated on the design model (nominal robot, no
    Eq. 40; see :class:`SoundDesign`) and the one with the smallest largest Table 5 entry is run
    on the scenario. `holds` are the estimator holds the search may choose.

    Raises
    ------
    DesignError
        If the tools find no design with the margin.
    """
    from ..linear.robustness import propose_design
    from ..model.nominal import nominal_model

    sc = setup.scenario
    angles, plants = _design_inputs(setup, plants)
    if nominal == "coupled":
        nm = nominal_model(setup.robot, sc.reference, method="coupled")
        d = propose_design(setup.robot, angles, plants=plants, sample_time=sc.sample_time, margin=margin,
                           reference_spec=sc.reference, nominal="coupled", nominal_matrix=nm.matrix, holds=holds)
        designed = dataclasses.replace(setup, nominal=nm)
        limit = setup.saturation
    else:
        d = propose_design(setup.robot, angles, plants=plants, sample_time=sc.sample_time, margin=margin,
                           reference_spec=sc.reference, holds=holds)
        b = np.asarray(d.b, dtype=float)
        designed = dataclasses.replace(setup, nominal=SimpleNamespace(method="design", b=b, H0=1.0 / b))
        limit = None
    screening = {}
    shortlist = [d] + list(d.alternatives)
    if screen and len(shortlist) > 1:
        model = dataclasses.replace(designed, true_robot=setup.robot, perturbation=None)
        trial = run(model, [c.controller(sc.sample_time, limit) for c in shortlist], keep_going=True, **options)
        rows = trial.table5()
        worst = [float(np.max(rows[n])) if trial[n].diverged is None else np.inf for n in trial.names]
        screening = {c.label(): rows[n] for c, n in zip(shortlist, trial.names)}
        d = shortlist[int(np.argmin(worst))]
    study = run(designed, [d.controller(sc.sample_time, limit)], keep_going=True, **options)
    return SoundDesign(design=d, study=study, paper_b=setup.b, screening=screening, torque_limit=limit)


def zoh_counterpart(setup, sound: SoundDesign, margin: float = 0.5, plants=None, **options) -> SoundDesign | None:
    """The sound design's lam and eta0 with the best estimator the zero-order hold allows, run on the same scenario.

    Shows what the first-order hold buys on the full model (the estimator poles a FOH design uses
    may be unstable with ZOH, so the ZOH estimator is searched again, linear checks only).
    Returns None when the design already uses ZOH or no ZOH estimator passes.
    """
    from ..errors import DesignError
    from ..linear.robustness import propose_design

    d = sound.design
    if d.hold == "zoh":
        return None
    sc = setup.scenario
    angles, plants = _design_inputs(setup, plants)
    grid = {"lam": (float(d.lam[0]),), "eta0": (float(d.eta0[0]),)}
    if d.nominal == "diagonal":
        grid["b_scale"] = (d.b_scale,)
    try:
        z = propose_design(setup.robot, angles, plants=plants, sample_time=sc.sample_time, margin=margin,
                           reference_spec=sc.reference, nominal=d.nominal, nominal_matrix=d.H0, holds=("zoh",),
                           grid=grid)
    except DesignError:
        return None
    designed = sound.result.setup
    study = run(designed, [z.controller(sc.sample_time, sound.torque_limit)], keep_going=True, **options)
    return SoundDesign(design=z, study=study, paper_b=setup.b, torque_limit=sound.torque_limit)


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
