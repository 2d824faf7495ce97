"""Sound designs beyond the paper, run on the paper's scenario.

* :func:`sound_design_study` - a separate run with a nominal model and SMC + UDE gains from
  the design tools of :mod:`udesmc.linear` (stable coupled loop with a margin), on the
  SAME scenario: a diagonal b, or (beyond the paper) a full H0 with torque allocation;
  :func:`zoh_counterpart` runs the same gains with the paper's zero-order-hold estimator.
* :func:`gain_spread` - how far a diagonal b can match the coupled input matrix.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from ..sim.engine import run
from ..sim.results import Study
from ..util import ToDict

__all__ = ["SoundDesign", "sound_design_study", "zoh_counterpart", "gain_spread"]


@dataclass
class SoundDesign(ToDict):
    """A nominal model and SMC + UDE gains from :func:`udesmc.linear.search.propose_design` and its run.

    Attributes
    ----------
    design : udesmc.linear.search.ProposedDesign
        The design that was run.
    study : Study
        Its run on the scenario (controller ``"smc-ude"``).
    paper_b : ndarray (K,)
        The scenario's nominal b (1/(kg m^2)), for comparison.
    screening : dict
        ``{design label: Table 5 row (K,) (%)}`` of the shortlisted designs on the design model (the
        NOMINAL robot with the scenario's references, torque limit and load torque, without Eq. 40:
        what a designer can simulate); empty when no shortlist was simulated.
    torque_limit : float or None
        The allocation limit the controller used (N m), None without allocation.
    result : TrackingResult
        The run of the design (``study["smc-ude"]``).
    """

    design: object
    study: Study
    paper_b: np.ndarray
    screening: dict = field(default_factory=dict)
    torque_limit: float | None = None

    @property
    def result(self):
        return self.study["smc-ude"]

    @property
    def at_limit_fraction(self) -> float:
        """Fraction of samples with some joint's applied torque at the limit (allocation or clipping)."""
        r = self.result
        return float(np.mean(np.any(np.abs(r.tau) >= r.setup.saturation * (1 - 1e-9), axis=1)))


def _design_inputs(setup, plants):
    from ..config.reference import reference
    from ..sim.scenario import true_plant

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

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant; the design sees only ``setup.robot`` (the nominal robot).
    margin : float
        Required margin of the coupled loop (1/s).
    plants : sequence of SpaceRobot, optional
        Robustness plants of the search; default the nominal robot with the scenario's scaling.
    nominal : str
        ``"diagonal"`` or ``"coupled"``.
    holds : sequence of str
        Estimator holds the search may choose (``"zoh"``, ``"foh"``).
    screen : bool
        Simulate the shortlist on the design model and run the best of it.
    **options
        Passed to :func:`udesmc.sim.engine.run` (e.g. ``duration``, ``substeps``).

    Returns
    -------
    SoundDesign

    Raises
    ------
    DesignError
        If the tools find no design with the margin.
    """
    from ..linear.search import propose_design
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

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario the sound design ran on.
    sound : SoundDesign
        The design whose lam and eta0 are kept.
    margin : float
        Required margin (1/s).
    plants : sequence of SpaceRobot, optional
        Robustness plants, as for :func:`sound_design_study`.
    **options
        Passed to :func:`udesmc.sim.engine.run` (e.g. ``duration``, ``substeps``).

    Returns
    -------
    SoundDesign or None
        The ZOH design's run; None when the design already uses ZOH or no ZOH estimator passes.
    """
    from ..errors import DesignError
    from ..linear.search import propose_design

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
        The robot whose H* is matched.
    joint_angles : array_like, shape (n, K)
        Configurations (rad); the base at the zero pose.

    Returns
    -------
    dict
        ``spread_mean_diag``: the spread (-) for b = the mean of diag H*^-1; ``spread_best``: the
        smallest spread found (-); ``b_best`` (K,): the b reaching it (1/(kg m^2)).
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
