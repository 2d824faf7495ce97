"""The paper's simulation study and what the linear analysis says about it.

* :func:`paper_study` - the three controllers with the printed gains (Tables 2-4) on the
  scenario's true plant, batched in one run; :data:`PAPER_TABLE5` is the paper's Table 5.
* :func:`linear_comparison` - per joint, the measured decay of the error after the
  references stop beside the eigenvalues the linear analysis predicts, and the measured
  spread of r = b_true / b_nominal along the run beside the stable range of r.

The sound designs beyond the paper are in :mod:`udesmc.studies.sound`, the torque-limit
bound in :mod:`udesmc.studies.bound`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.engine import CONTROLLER_NAMES, paper_controllers, run
from ..sim.results import Study

__all__ = ["PAPER_TABLE5", "paper_study", "JointComparison", "linear_comparison", "predicted_spectrum"]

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
        The scenario on its true plant, with the nominal b the controllers use.
    gains : Gains
        The printed gains (Tables 2-4).
    names : sequence of str
        Controllers to run, batched.
    keep_going : bool
        Mark a diverged controller instead of raising (default True, so the others are still compared).
    **options
        Passed to :func:`udesmc.sim.engine.run` (estimator_torque, anti_windup, substeps, duration).

    Returns
    -------
    Study
        One :class:`~udesmc.sim.results.TrackingResult` per controller of `names`.
    """
    hold = setup.scenario.structure.hold
    return run(setup, paper_controllers(gains, setup.nominal_input, setup.sample_time, names, hold),
               keep_going=keep_going, **options)


def predicted_spectrum(ctrl, r: float = 1.0, sample_time: float | None = None) -> list[np.ndarray]:
    """Closed-loop eigenvalues (1/s) of each joint's linear loop as implemented, with r = b_true / b.

    The loop is :func:`udesmc.linear.loop.implemented_loop` of the controller with the switching term
    linearised (k sgn(s) ~ eta0 s): observer, UDE fed by the observer's rate for SMC + UDE and PD + UDE;
    the SMC baseline has no estimator and uses the true rates, so its error obeys
    e'' + r (lam + eta0) e' + r lam eta0 e = 0. With `sample_time` the sampled loop is used and its
    eigenvalues are returned as ln(z) / T_s (continuous-time equivalents). `r` may be one value per joint.

    Parameters
    ----------
    ctrl : udesmc.control.Controller
        The controller (SMC, PD + UDE or SMC + UDE) as the run builds it.
    r : float or array_like (K,)
        b_true / b_nominal of the plant.
    sample_time : float, optional
        T_s (s); None: the continuous loop.

    Returns
    -------
    list of ndarray
        Per joint, the loop's eigenvalues (1/s, complex): 5 with an estimator, 2 for the SMC baseline.
    """
    from ..linear.loop import implemented_loop

    spec = implemented_loop(ctrl, r=r, sample_time=sample_time, hold=ctrl.hold, linearise_switching=True).spectrum()
    return list(np.broadcast_to(spec, (ctrl.n_joints,) + spec.shape[-1:]))


def _stable_r(ctrl, sample_time):
    """Per joint (r_min, r_max) continuous and sampled; NaN where the tools give none."""
    K = ctrl.n_joints
    cont = np.full((K, 2), np.nan)
    samp = np.full((K, 2), np.nan)
    if ctrl.estimator is None:
        cont[:, 0], cont[:, 1] = 0.0, np.inf
        # largest r with the sampled 2 x 2 loop stable, every joint's bisection in one batch
        f = lambda r: np.max(np.real(np.stack(predicted_spectrum(ctrl, r, sample_time))), axis=-1) < 0  # noqa: E731
        lo, hi = np.full(K, 1e-6), np.full(K, 1e6)
        start = f(lo)
        for _ in range(80):
            mid = np.sqrt(lo * hi)
            ok = f(mid)
            lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
        samp[start] = np.stack([np.zeros(K), lo], axis=1)[start]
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

    Attributes
    ----------
    controller : str
        The design's name.
    measured_decay : ndarray (K,)
        Rate sigma (1/s) of the error rate after the references stop (fit of log|e'|).
    fit_residual : ndarray (K,)
        RMS residual of that fit (large: not one decaying exponential).
    predicted_dominant : ndarray (K,) complex
        Rightmost eigenvalue of the linear loop at r = 1 (1/s).
    predicted_dominant_r : ndarray (K,) complex
        The same with r = the run's mean b_true / b (the model's actual gain).
    r_min, r_max, r_mean : ndarray (K,)
        Measured b_true / b along the run (diag of H*(q)^-1 of the true plant).
    stable_r : ndarray (K, 2)
        Stable range of r in continuous time.
    stable_r_sampled : ndarray (K, 2)
        Stable range of r of the loop sampled at T_s.
    inside : ndarray (K,) of bool
        Whether the measured [r_min, r_max] lies inside the sampled stable range.
    notes : list of str
        Remarks on the run (its divergence message).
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

    #: JSON keys with their units (1/s for rates and eigenvalues; r and residuals are dimensionless)
    UNIT_KEYS = {"measured_decay": "measured_decay_1_s", "predicted_dominant": "predicted_dominant_1_s",
                 "predicted_dominant_r": "predicted_dominant_r_1_s"}

    def to_dict(self) -> dict:
        """The fields for JSON, units in the keys (``*_1_s``: 1/s).

        Returns
        -------
        dict
            Every field; ``measured_decay``, ``predicted_dominant`` and ``predicted_dominant_r``
            under their ``*_1_s`` keys.
        """
        return {self.UNIT_KEYS.get(k, k): getattr(self, k) for k in self.__dataclass_fields__}


def linear_comparison(study: Study, designs) -> dict:
    """{design name: JointComparison} for every design of `study` run with its own structure.

    Each design's controller is built as its run used it (:func:`udesmc.sim.design.prepared` on the run's
    own set-up). The decay is measured on [stop + 1 s, end] of each run; runs that diverged
    are compared up to their end.

    Parameters
    ----------
    study : Study
        From :func:`udesmc.sim.design.run_designs` (keyed by design name).
    designs : sequence of Design
        The designs of `study`; those not in it are left out.

    Returns
    -------
    dict
        {design name: JointComparison}, in the order of `designs`.
    """
    from ..sim.design import prepared

    out = {}
    for d in designs:
        if d.name not in study.names:
            continue
        res = study[d.name]
        c = prepared(d, res.setup).controller
        Ts = res.setup.sample_time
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
        out[d.name] = JointComparison(d.name, sigma, resid, dom1, dom_r, rmin, rmax, rmean, cont, samp, inside,
                                      notes)
    return out
