"""Search for a sound design: a nominal model and SMC + UDE gains whose coupled loop keeps a margin.

:func:`propose_design` screens a grid of candidates per joint with the design tools of
:mod:`udesmc.linear.design`, then checks the survivors on the coupled loop of
:mod:`udesmc.linear.robustness`, continuous and sampled; :class:`ProposedDesign` is what it returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DesignError
from ._threads import small_matrix_work
from ..control._spectra import poly_from_roots
from ..util import ToDict
from .design import evaluate_designs
from .error_system import quadratic_roots
from .joint import LoopParameters
from .loop import gain_modes, realisation
from .robustness import _inverse_inertia, effective_gain_range, modal_margins, modal_tracking, reference_phasors

__all__ = ["ProposedDesign", "propose_design", "DEFAULT_GRID", "COUPLED_GRID", "BUDGET_GRID"]


@dataclass
class ProposedDesign(ToDict):
    """A nominal model and SMC + UDE gains found by :func:`propose_design`, with the checks they passed.

    Attributes
    ----------
    b : ndarray (K,)
        Nominal input gains (1/(kg m^2)); ones for a coupled nominal model.
    b_scale : float
        Factor on diag(H*^-1) of the nominal robot that gave `b` (1 when coupled).
    nominal : str
        ``"diagonal"`` or ``"coupled"``.
    H0 : ndarray (K, K) or None
        The coupled model's full H0 (kg m^2), None when diagonal.
    hold : str
        The sampled estimator's hold (``"zoh"`` or ``"foh"``).
    lam, eta0, D, tf : ndarray (K,)
        SMC + UDE gains: slope (1/s), reaching gain (rad/s^2), bound (rad/s^2), t_f (s).
    observer_gain : ndarray (K, 2)
        [beta1, beta2] per joint (1/s, 1/s^2), Eq. (29).
    estimator_poles : ndarray (3,) complex
        The poles of observer + UDE placed as implemented (1/s).
    observer_poles : ndarray (K, 2) complex
        Eigenvalues of A - L C (1/s).
    margin : float
        Continuous margin of the coupled loop, worst over plants and configurations (1/s).
    sample_time : float
        T_s of the sampled check (s).
    sampled_margin : float
        The margin of the loop sampled at `sample_time` (1/s).
    per_joint_margin : ndarray (K,)
        Margins of the decoupled loops at r = 1 (1/s).
    gain_ratio_range : ndarray (2,)
        Smallest and largest effective gain (eigenvalue of H*^-1 diag(1/b), or of H*^-1 H0 when
        coupled) over plants and configurations (-).
    r_range : ndarray (K, 2)
        The per-joint stable range of r these gains give.
    required_margin : float
        The margin the search asked for (1/s).
    candidates : int
        Number of candidate designs evaluated.
    passed : int
        How many met the margin.
    predicted_ratio : ndarray (K,)
        Predicted steady-state max |e| / amplitude (-; NaN without a reference).
    torque_prediction : udesmc.linear.budget.TorquePrediction or None
        With a torque budget: what the design's loop predicts against it (None without one).
    alternatives : list of ProposedDesign
        Further designs that passed, one per (lam, eta0), each with its best estimator poles and
        hold by the same prediction (for a check by simulation, :mod:`udesmc.studies.sound`).
    controller_input : ndarray
        What the controller takes as b: b (K,), or H0^-1 (K, K) when coupled.
    """

    b: np.ndarray
    b_scale: float
    lam: np.ndarray
    eta0: np.ndarray
    D: np.ndarray
    tf: np.ndarray
    observer_gain: np.ndarray
    estimator_poles: np.ndarray
    observer_poles: np.ndarray
    margin: float
    sample_time: float
    sampled_margin: float
    per_joint_margin: np.ndarray
    gain_ratio_range: np.ndarray
    r_range: np.ndarray
    required_margin: float
    candidates: int
    passed: int
    predicted_ratio: np.ndarray
    nominal: str = "diagonal"
    H0: np.ndarray | None = None
    hold: str = "zoh"
    torque_prediction: object = None
    alternatives: list = field(default_factory=list)

    @property
    def controller_input(self) -> np.ndarray:
        """What the controller takes as b: b (K,), or H0^-1 (K, K) for the coupled nominal model."""
        return self.b if self.H0 is None else np.linalg.inv(self.H0)

    def loop_parameters(self, linearise_switching: bool = True) -> LoopParameters:
        """The linear-loop parameters of the continuous-time controller of this design.

        Parameters
        ----------
        linearise_switching : bool
            Linearise the switching term eta0 s (the search's own assumption).

        Returns
        -------
        LoopParameters
        """
        return LoopParameters.from_controller(self.controller(None), linearise_switching)

    def controller(self, sample_time, torque_limit=None):
        """The design as a :class:`udesmc.control.SMCUDE` at `sample_time` (s) (None: analysis only).

        Parameters
        ----------
        sample_time : float or None
            Controller sample period T_s (s); None: continuous, for analysis only.
        torque_limit : float, optional
            Torque limit (N m) for the torque allocation under the limit
            (see :mod:`udesmc.control.controllers`).

        Returns
        -------
        udesmc.control.SMCUDE
        """
        from ..control import SMCUDE

        return SMCUDE(self.lam, self.eta0, self.D, self.tf, self.observer_poles, self.controller_input, sample_time,
                      self.hold, torque_limit)

    def label(self) -> str:
        """A one-line name of the design: nominal model, lam, eta0, estimator poles, hold.

        Returns
        -------
        str
        """
        return (f"{self.nominal} H0, lam {self.lam[0]:g}, eta0 {self.eta0[0]:g}, estimator poles "
                + ", ".join(f"{p.real:.4g}" for p in self.estimator_poles) + f", {self.hold.upper()}")

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            The attributes by name, without `alternatives`.
        """
        keys = ("b", "b_scale", "nominal", "H0", "hold", "lam", "eta0", "D", "tf", "observer_gain", "estimator_poles",
                "observer_poles", "margin", "sample_time", "sampled_margin", "per_joint_margin", "gain_ratio_range",
                "r_range", "required_margin", "candidates", "passed", "predicted_ratio")
        out = {k: getattr(self, k) for k in keys}
        if self.torque_prediction is not None:
            out["torque_prediction"] = self.torque_prediction.to_dict()
        return out


#: Significant digits of the diagonal b's base (the mean of diag(H*(q)^-1)): well above any tolerance of the design,
#: well below the 1e-16 relative rounding of the inverse that differs between BLAS kernels.
B0_DIGITS = 12
DEFAULT_GRID = {"b_scale": (0.35, 0.5, 0.7), "lam": (10.0, 20.0, 30.0), "eta0": (0.3, 1.0, 2.0),
                "slowest_pole": (40.0, 80.0, 120.0), "spacing": (1.6, 2.5)}
#: Candidates for the coupled nominal model: the effective gains are near 1, so the position loop
#: (-lam, -eta0) and the estimator can be much faster than with a diagonal b.
COUPLED_GRID = {"b_scale": (1.0,), "lam": (10.0, 20.0, 40.0), "eta0": (3.0, 10.0),
                "slowest_pole": (100.0, 200.0, 400.0), "spacing": (2.5,)}
#: Candidates under a torque budget (:mod:`udesmc.linear.budget`): :data:`DEFAULT_GRID` extended down to the slow
#: position loops and estimators a real angle sensor and a short run's torque total variation may call for.
BUDGET_GRID = {"b_scale": (0.35, 0.5, 0.7), "lam": (1.0, 2.0, 5.0, 10.0, 20.0, 30.0),
               "eta0": (0.3, 1.0, 2.0), "slowest_pole": (5.0, 10.0, 20.0, 40.0, 80.0, 120.0),
               "spacing": (2.5,)}
#: Candidates whose run the budget simulates at once (in the order of their predicted tracking error).
BUDGET_CHUNK = 16


def _within_budget(passed, budget, sample_time, fastest):
    """The entries of `passed` (best first) that fit `budget`, best first, and {id(entry): prediction}; when none
    fits, the one entry closest to it: the smallest worst ratio of those whose run was predicted, or, when the noise
    alone kept every one from that, of the noise's (its run then predicted too)."""
    from .budget import predict_torques

    def predict(entries, run):
        out = {}
        for hold in {e[3] for e in entries}:
            group = [e for e in entries if e[3] == hold]
            for c in range(0, len(group), BUDGET_CHUNK if run else len(group)):
                part = group[c:c + (BUDGET_CHUNK if run else len(group))]
                out.update(zip(map(id, part), predict_torques([e[4] for e in part], budget, sample_time, hold, run)))
        return out

    screened = [e for e in passed if fastest[e[2]] <= budget.pole_limit]
    if not screened:                             # every estimator beyond the pole limit: the slowest
        e = min(passed, key=lambda e: fastest[e[2]])
        return [e], predict([e], True)
    pred, ran, fits = {}, [], []
    for c in range(0, len(screened), 4 * BUDGET_CHUNK):      # best first; the noise alone screens cheaply
        chunk = screened[c:c + 4 * BUDGET_CHUNK]
        pred.update(predict(chunk, False))
        ok = [e for e in chunk if pred[id(e)].fits]
        pred.update(predict(ok, True))
        ran += ok
        fits += [e for e in ok if pred[id(e)].fits]
        if fits:
            return fits, pred
    closest = min(ran or screened, key=lambda e: pred[id(e)].worst)
    if not ran:                                  # its run predicted too, for the quantity that binds
        pred.update(predict([closest], True))
    return [closest], pred


@small_matrix_work
def propose_design(nominal_robot, joint_angles, plants=(), sample_time: float = 1e-3, margin: float = 0.5,
                   safety: float = 1.25, D: float = 0.005, grid: dict | None = None,
                   n_configurations: int = 21, reference_spec=None, nominal: str = "diagonal",
                   nominal_matrix=None, holds=("zoh",), budget=None) -> ProposedDesign:
    """Search a nominal model and SMC + UDE gains whose coupled loop is stable with `margin` (1/s).

    ``nominal="diagonal"``: b = b_scale * mean along `joint_angles` of diag(H*(q)^-1) of
    `nominal_robot` (the input gain a joint meets when the others are free); the loops see
    H*^-1 diag(1/b). ``nominal="coupled"`` (beyond the paper): H0 = `nominal_matrix` (default the
    mean of H*(q) of `nominal_robot` along `joint_angles`), tau = H0 a, unit per-joint gains; the
    loops see H*^-1 H0. Every candidate of `grid` (default :data:`DEFAULT_GRID` or
    :data:`COUPLED_GRID`; same gains for every joint, estimator poles -a, -a rho, -a rho^2 placed as
    implemented) is screened per joint (:func:`udesmc.linear.design.evaluate_designs`: its stable r
    range must contain the effective gains with the factor `safety`), then checked on the coupled
    loop, continuous and sampled with each hold of `holds`, for the nominal robot and each robot of
    `plants` at `n_configurations` configurations along the trajectory. Among the candidates whose
    worst-case margin reaches `margin`, the one with the smallest predicted steady-state tracking
    error of the sampled loop for `reference_spec` (:func:`tracking_error_amplitude`, worst joint
    relative to its amplitude) is returned; without `reference_spec`, the one with the largest margin.

    With a torque `budget` (:class:`udesmc.linear.budget.TorqueBudget`; a diagonal nominal model only) the
    grid defaults to :data:`BUDGET_GRID` and only the candidates whose loop fits it are returned, in the
    same order (:func:`udesmc.linear.budget.predict_torques` on the budget's input matrix): estimator
    poles within ``budget.pole_limit``, predicted torque noise RMS within ``budget.rms_limit``, predicted
    torque total variation (the run along the references plus the measurement noise's) within
    ``budget.tv_limit`` on every joint. Since the predicted tracking error falls as the estimator and the
    position loop get faster, that is the fastest loop the budget allows. When no candidate fits, the one
    closest to it (the smallest worst ratio) is returned; its ``torque_prediction`` says which quantity binds.

    Every candidate's loop is the composer's (:func:`udesmc.linear.loop.implemented_loop`); since a
    candidate gives every joint the same gains, its coupled loop is evaluated through the modes of
    the input matrices (:func:`udesmc.linear.robustness.modal_margins`), all candidates in one batch.

    Parameters
    ----------
    nominal_robot : udesmc.model.SpaceRobot
        The robot the controller assumes (b or H0 come from it).
    joint_angles : array_like (T, K)
        Joint angles along the reference (rad).
    plants : sequence of udesmc.model.SpaceRobot
        Further true plants the coupled loop must be stable with.
    sample_time : float
        T_s of the sampled check (s).
    margin : float
        Required worst-case margin (1/s), >= 0.
    safety : float
        Factor by which each candidate's stable r range must exceed the effective gains (-).
    D : float
        Bound of the UDE error given to every candidate (rad/s^2).
    grid : dict, optional
        Candidate values: ``b_scale``, ``lam`` (1/s), ``eta0`` (rad/s^2), ``slowest_pole`` (1/s) and
        ``spacing`` rho (-); default :data:`DEFAULT_GRID` or :data:`COUPLED_GRID`.
    n_configurations : int
        Configurations along `joint_angles` the coupled loop is checked at.
    reference_spec : udesmc.config.scenario.ReferenceSpec, optional
        References whose predicted tracking error ranks the candidates.
    nominal : str
        ``"diagonal"`` or ``"coupled"``.
    nominal_matrix : array_like (K, K), optional
        H0 of the coupled model (kg m^2); default the mean of H* along the trajectory.
    holds : sequence of str
        Estimator holds to try (``"zoh"``, ``"foh"``).
    budget : udesmc.linear.budget.TorqueBudget, optional
        Limits on the predicted torque (see above).

    Returns
    -------
    ProposedDesign
        The best candidate, the others that passed in ``alternatives``.

    Raises
    ------
    DesignError
        If no candidate reaches `margin`; the message gives the best margin found.
    """
    import itertools

    from ..control._checks import HOLDS

    margin = float(margin)
    if not np.isfinite(margin) or margin < 0:
        raise DesignError(f"margin = {margin!r}: must be finite and >= 0 (1/s)")
    if nominal not in ("diagonal", "coupled"):
        raise DesignError(f"nominal = {nominal!r}: must be 'diagonal' or 'coupled'")
    holds = tuple(holds)
    if not holds or any(h not in HOLDS for h in holds):
        raise DesignError(f"holds = {holds!r}: each must be one of {', '.join(HOLDS)}")
    if budget is not None and nominal != "diagonal":
        raise DesignError("a torque budget is for a diagonal nominal model only")
    base = COUPLED_GRID if nominal == "coupled" else (DEFAULT_GRID if budget is None else BUDGET_GRID)
    grid = {**base, **(grid or {})}
    if nominal == "coupled":
        grid["b_scale"] = (1.0,)                 # H0 is the model itself; the per-joint gain is 1
    ang_all = np.asarray(joint_angles, dtype=float)
    pick = np.linspace(0, ang_all.shape[0] - 1, min(n_configurations, ang_all.shape[0])).round().astype(int)
    ang = ang_all[pick]
    mats = np.concatenate([_inverse_inertia(rb, ang) for rb in (nominal_robot, *plants)])
    K = mats.shape[-1]
    H0 = None
    if nominal == "coupled":
        from ..model.nominal import joint_trajectory_configurations

        if nominal_matrix is None:
            H0 = nominal_robot.generalized_inertia(joint_trajectory_configurations(nominal_robot, ang_all)).mean(0)
        else:
            H0 = np.asarray(nominal_matrix, dtype=float)
        H0 = 0.5 * (H0 + H0.T)
        mats = mats @ H0
        b0 = np.ones(K)
    else:
        b0 = np.diagonal(_inverse_inertia(nominal_robot, ang), axis1=-2, axis2=-1).mean(axis=0)
        # at B0_DIGITS significant digits: the inverses' last digits depend on the BLAS kernel, and b goes into the
        # design file the report writes (and into every run of it), which should read the same on every machine
        b0 = np.array([float(f"{x:.{B0_DIGITS}g}") for x in b0])
    combos = list(itertools.product(grid["lam"], grid["eta0"], grid["slowest_pole"], grid["spacing"]))
    lam, eta0, a, rho = (np.array(x, dtype=float) for x in zip(*combos))
    poles = -np.stack([a, a * rho, a * rho * rho], axis=-1)
    c = np.stack([np.ones_like(a), -poles.sum(-1), poles[:, 0] * poles[:, 1] + poles[:, 0] * poles[:, 2]
                  + poles[:, 1] * poles[:, 2], -poles.prod(-1)], axis=-1)
    beta1, beta2, tf = c[:, 1], c[:, 2], c[:, 2] / c[:, 3]
    batch = evaluate_designs(lam, eta0, beta1, beta2, tf)
    n_cand = 0
    evaluated = []                               # (scale, i, hold, cont, samp, ...) in the order scale, candidate, hold
    passed = []                                  # (score, scale, i, hold, p, cont, samp, lo, hi, ratio)
    components = None if reference_spec is None else reference_phasors(reference_spec)
    amp = None if reference_spec is None else np.where(np.asarray(reference_spec.amplitude) > 0,
                                                        np.asarray(reference_spec.amplitude, dtype=float), np.inf)

    def joint_params(i, b):
        return LoopParameters(b=b, kp=np.full(K, eta0[i] * lam[i]), kv=np.full(K, lam[i] + eta0[i]),
                              beta1=np.full(K, beta1[i]), beta2=np.full(K, beta2[i]), tf=np.full(K, tf[i]),
                              lam=np.full(K, lam[i]), eta0=np.full(K, eta0[i]), D=np.full(K, D), linearised=True)

    for scale in grid["b_scale"]:
        b = scale * b0
        if nominal == "coupled":
            lo, hi = effective_gain_range(mats / scale)
        else:
            lo, hi = effective_gain_range(mats, b)
        n_cand += len(combos)
        keep = np.flatnonzero((batch.margin >= margin) & (batch.r_min * safety <= lo) & (batch.r_max >= safety * hi))
        if keep.size == 0:
            continue
        # the candidates as the "joints" of one realisation (b = 1: b cancels), the robot's joints as modes
        cands = realisation(LoopParameters(b=np.ones(keep.size), kp=eta0[keep] * lam[keep], kv=lam[keep] + eta0[keep],
                                           beta1=beta1[keep], beta2=beta2[keep], tf=tf[keep], lam=lam[keep],
                                           eta0=eta0[keep], D=np.full(keep.size, D), linearised=True))
        modes = gain_modes(mats, np.diag(1.0 / b))
        cont = modal_margins(cands, modes[0])
        samp = {}
        ratio = {}
        for hold in holds:
            sel = np.flatnonzero(cont >= margin)
            samp[hold] = np.full(keep.size, -np.inf)
            if sel.size:
                samp[hold][sel] = modal_margins(cands.take(sel), modes[0], sample_time, hold)
            ok = np.flatnonzero(np.minimum(cont, samp[hold]) >= margin)
            ratio[hold] = {}
            if ok.size and components is not None:
                pred = modal_tracking(cands.take(ok), modes, components, sample_time, hold,
                                      stable=np.ones(ok.size, dtype=bool)) / amp
                ratio[hold] = dict(zip(ok.tolist(), pred))
        for c, i in enumerate(keep):
            for hold in holds:
                evaluated.append((scale, i, hold, cont[c], samp[hold][c], c, keep))
                m_i = min(cont[c], samp[hold][c])
                if m_i < margin:
                    continue
                if components is None:
                    score, r_i = m_i, np.full(K, np.nan)
                else:
                    r_i = ratio[hold][c]
                    score = -float(np.max(r_i))
                passed.append((score, scale, i, hold, joint_params(i, b), float(cont[c]), float(samp[hold][c]), lo, hi,
                               r_i))
    n_pass = len(passed)
    if not passed:
        # the sampled margins skipped above (continuous margin already short) decide the best one reported
        best_margin = -np.inf
        for scale, i, hold, c_m, s_m, c, keep in evaluated:
            if not np.isfinite(s_m):
                b = scale * b0
                cands = realisation(joint_params(i, np.ones(K)).joint(0))
                modes = gain_modes(mats, np.diag(1.0 / b))
                s_m = modal_margins(cands, modes[0], sample_time, hold)[0]
            best_margin = max(best_margin, min(c_m, s_m))
        raise DesignError(f"no candidate of the grid gives a coupled-loop margin of {margin:g} 1/s "
                          f"(the best reaches {best_margin:.3g} 1/s)")
    passed.sort(key=lambda x: -x[0])
    prediction = {}
    if budget is not None:
        passed, prediction = _within_budget(passed, budget, sample_time, np.max(np.abs(poles), axis=-1))

    def make(entry):
        score, scale, i, hold, p, cont, samp, lo, hi, ratio = entry
        c_i = poly_from_roots(poles[i] + 0j).real            # as design_estimator places them (exact here)
        observer_poles = np.sort_complex(quadratic_roots(c_i[1], c_i[2]))
        return ProposedDesign(
            b=scale * b0, b_scale=float(scale), lam=p.lam, eta0=p.eta0, D=p.D, tf=p.tf,
            observer_gain=p.observer_gain(), estimator_poles=np.sort_complex(poles[i] + 0j),
            observer_poles=np.broadcast_to(observer_poles, (K, 2)).copy(), margin=cont,
            sample_time=sample_time, sampled_margin=samp, per_joint_margin=np.full(K, batch.margin[i]),
            gain_ratio_range=np.array([lo, hi]), r_range=np.tile([batch.r_min[i], batch.r_max[i]], (K, 1)),
            required_margin=margin, candidates=n_cand * len(holds), passed=n_pass, predicted_ratio=ratio,
            nominal=nominal, H0=None if H0 is None else H0.copy(), hold=hold,
            torque_prediction=prediction.get(id(entry)))

    best = make(passed[0])
    seen = {(lam[passed[0][2]], eta0[passed[0][2]])}
    for entry in passed[1:]:
        key = (lam[entry[2]], eta0[entry[2]])
        if key not in seen:
            seen.add(key)
            best.alternatives.append(make(entry))
    return best
