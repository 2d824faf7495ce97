"""The paper's simulation study and what the linear analysis says about it.

* :func:`paper_study` - the three controllers with the printed gains (Tables 2-4) on the
  scenario's true plant, batched in one run; :data:`PAPER_TABLE5` is the paper's Table 5.
* :func:`simulate` - designs run on the scenario's true plant (under one or more sensor profiles), each
  judged by the verdict rule, beside the paper's Table 5 where the configuration is the paper's: what
  ``udesmc simulate`` prints (:class:`SimulationResult`).
* :func:`linear_comparison` - per joint, the measured decay of the error after the
  references stop beside the eigenvalues the linear analysis predicts, and the measured
  spread of r = b_true / b_nominal along the run beside the stable range of r.

The sound designs beyond the paper are in :mod:`udesmc.studies.sound`, the torque-limit
bound in :mod:`udesmc.studies.bound`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..sim.design import run_designs
from ..sim.engine import CONTROLLER_NAMES, paper_controllers, run
from ..sim.results import Study
from ..sim.scenario import prepare
from ..sim.verdict import THRESHOLDS, judge, rule_text
from ..util import ToDict
from .defaults import is_paper_configuration

__all__ = ["PAPER_TABLE5", "paper_study", "JointComparison", "linear_comparison", "predicted_spectrum", "simulate",
           "SimulationResult", "sensor_label"]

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
class JointComparison(ToDict):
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

    def _dict_fields(self) -> dict:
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


def sensor_label(profile, scenario) -> str:
    """How the joint angles of a run are measured, in a few words.

    Parameters
    ----------
    profile : SensorProfile or None
        The profile applied to the scenario; None: the scenario's own ``[sensors]`` table.
    scenario : Scenario
        The scenario as run (the profile applied).

    Returns
    -------
    str
        The profile's :meth:`~udesmc.config.sensors.SensorProfile.label`, or the scenario's table, or
        "exact angles (the scenario has no [sensors] table)".
    """
    if profile is not None:
        return profile.label()
    m = scenario.sensors
    if m is None:
        return "exact angles (the scenario has no [sensors] table)"
    return (f"the scenario's [sensors] table ({m.counts_per_rev} counts/rev, noise up to {max(m.noise):.3g} rad, "
            f"delay {m.delay} samples)")


def _sensor_doc(profile, scenario) -> dict:
    m = scenario.sensors
    return {"profile": profile, "label": sensor_label(profile, scenario),
            "exact": m is None, "counts_per_rev": 0 if m is None else m.counts_per_rev,
            "noise": None if m is None else list(m.noise), "delay": 0 if m is None else m.delay}


@dataclass
class SimulationResult(ToDict):
    """Designs run on the scenario's true plant under each sensor profile, judged, beside the paper's Table 5.

    What :func:`simulate` returns and ``udesmc simulate`` prints (its ``--json`` is :meth:`to_dict`).

    Attributes
    ----------
    config : Configuration
        The robot, scenario and designs the command resolved (:func:`udesmc.studies.defaults.configuration`).
    designs : list of Design
        The designs run, in order.
    profiles : list of SensorProfile or None
        The sensor profiles; None: the scenario's own ``[sensors]`` table.
    scenarios : list of Scenario
        The scenario under each profile.
    studies : list of Study
        The runs under each profile (``studies[i][design name]``).
    verdicts : list of dict
        ``{design name: Verdict}`` (:func:`udesmc.sim.verdict.judge`) under each profile.
    duration : float
        The length of the runs (s).
    paper_table5 : dict
        ``{design name: the paper's Table 5 row (%)}`` when the paper's values are comparable, else empty.
    paper_reason : str or None
        Why the paper's Table 5 is not comparable with this run; None when it is.
    figures : tuple of str
        The figure files written beside the run (names, by the caller), empty for none.
    """

    config: object
    designs: list
    profiles: list
    scenarios: list
    studies: list
    verdicts: list
    duration: float
    paper_table5: dict = field(default_factory=dict)
    paper_reason: str | None = None
    figures: tuple = ()

    @property
    def study(self) -> Study:
        """The runs under the first profile."""
        return self.studies[0]

    def _dict_fields(self) -> dict:
        """The command's document: robot and scenario files, each design (kind, file, nominal model, b), the
        runs' measures and verdicts under the first profile, the verdict rule, every profile's verdicts and
        measures (``by_sensors``), the paper's Table 5 or why it is not shown, and the figures written."""
        sc, study = self.scenarios[0], self.studies[0]
        return {"robot": self.config.robot.params.source, "scenario": sc.source,
                "designs": {d.name: {"kind": d.kind, "source": d.source, "nominal": d.structure.nominal,
                                     "b": study[d.name].setup.b} for d in self.designs},
                "sample_time": sc.sample_time, "duration": self.duration, "wall_s": study.wall_s,
                "sensors": _sensor_doc(self.profiles[0], sc),
                "controllers": study.summary(), "verdicts": self.verdicts[0],
                "verdict_rule": {"text": rule_text(), "thresholds": dict(THRESHOLDS)},
                "by_sensors": [{"sensors": _sensor_doc(p, s_p), "verdicts": vs, "controllers": st.summary()}
                               for p, s_p, st, vs in zip(self.profiles, self.scenarios, self.studies, self.verdicts)],
                "paper_table5": self.paper_table5 or None, "paper_table5_not_shown": self.paper_reason,
                "figures": list(self.figures)}


def _paper_reason(config, designs, duration, scenario) -> str | None:
    """None when the paper's Table 5 is comparable with this run (:func:`~udesmc.studies.defaults.is_paper_configuration`
    of the designs as run), else why not."""
    if scenario.sensors is not None:
        return "the joint angles are not measured exactly"
    if not config.paper_robot:
        return "the robot is not the paper's"
    if not is_paper_configuration(config.robot.params, config.scenario, designs):
        return "the scenario or the designs are not the paper's"
    if duration < config.scenario.duration:
        return f"the run is {duration:g} s, not the scenario's {config.scenario.duration:g} s"
    return None


def simulate(config, designs=None, profiles=(None,), duration: float | None = None) -> SimulationResult:
    """Run each design on the scenario's true plant under each sensor profile and judge every run.

    Each design runs on its own (:func:`udesmc.sim.design.run_designs`: its nominal model, estimator and wall
    time); each run is judged by the one verdict rule (:func:`udesmc.sim.verdict.judge`). The paper's Table 5
    is attached only when it is comparable: the robot, the scenario and the designs as run are the paper's
    (:func:`udesmc.studies.defaults.is_paper_configuration`), the angles exact, the run full length.

    Parameters
    ----------
    config : Configuration
        The robot, scenario and designs (:func:`udesmc.studies.defaults.configuration`).
    designs : sequence of Design, optional
        The designs to run (e.g. some of ``config.designs`` with another nominal model); default
        ``config.designs``.
    profiles : sequence of SensorProfile or None
        The sensor profiles (:func:`udesmc.config.sensors.load_sensor_profile`); None: the scenario's own
        ``[sensors]`` table. Every design runs under each.
    duration : float, optional
        Run only the first `duration` seconds (default: the scenario's duration).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ConfigError
        If there is no design or no profile.
    """
    designs = list(config.designs if designs is None else designs)
    profiles = list(profiles)
    if not designs:
        raise ConfigError("", "designs", [], "no design is given")
    if not profiles:
        raise ConfigError("", "sensors", [], "no sensor profile is given")
    sc = config.scenario
    scenarios = [sc if p is None else p.apply(sc) for p in profiles]
    studies = [run_designs(prepare(s_p, config.robot), designs, duration=duration) for s_p in scenarios]
    verdicts = [{k: judge(st[k]) for k in st.names} for st in studies]
    length = sc.duration if duration is None else duration
    reason = _paper_reason(config, designs, length, scenarios[0])
    paper = {} if reason else {d.name: PAPER_TABLE5[d.kind] for d in designs}
    return SimulationResult(config=config, designs=designs, profiles=profiles, scenarios=scenarios, studies=studies,
                            verdicts=verdicts, duration=length, paper_table5=paper, paper_reason=reason)
