"""Designs judged with real sensors: every design under each joint-sensor profile, and its noise amplification.

:func:`sensor_study` runs each design under each profile (:mod:`udesmc.config.sensors`: exact angles, the
17-bit and 14-bit encoders by default), the profiles of one design batched as plants of one compiled
call, and judges every run by the one verdict rule (:func:`udesmc.sim.verdict.judge`). For each design
it evaluates the noise amplification of its loop as implemented
(:func:`udesmc.linear.noise.noise_amplification`, the true plant's H*^-1 at configurations along the
tracking phase) and sets the torque noise RMS it predicts for each profile beside the simulated one:
the RMS over the tracking phase of the commanded torque's difference from the exact-angle run. The
prediction is linear: where the run sits at the torque limit the simulated noise is what the limit
lets through, not what the loop commands (:attr:`ProfileRun.tracking_at_limit_share` says how much).
:meth:`SensorStudy.recommended` picks the design to use under the hardware profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..linear.noise import profile_sigma
from ..util import ToDict

__all__ = ["ProfileRun", "DesignSensors", "SensorStudy", "Agreement", "sensor_study", "profile_sigma",
           "CONFIGURATIONS", "LINEAR_SHARE", "AGREEMENT_FACTOR"]

#: Plant configurations along the tracking phase the noise amplification is averaged over.
CONFIGURATIONS = 3
#: A run's tracking phase is "off the limit" (the linear prediction applies) with some torque at the limit in at
#: most this share of its samples.
LINEAR_SHARE = 0.01
#: The predicted and simulated torque noise RMS agree when their ratio lies within [1 / this, this].
AGREEMENT_FACTOR = 1.5


def _predicted(sigma: float, h2) -> np.ndarray:
    """sigma times the H2 norms (N m); zeros for exact angles, also where the loop is unstable."""
    h2 = np.asarray(h2, dtype=float)
    return np.zeros_like(h2) if sigma == 0 else sigma * h2


@dataclass(frozen=True)
class ProfileRun(ToDict):
    """One design's run under one sensor profile.

    Attributes
    ----------
    profile : str
        The profile's name.
    largest_percent : float
        The largest Table 5 entry 100 max|e_i| / A_i (%).
    largest_joint : int
        Its joint (1-based).
    at_limit_share : float
        Share of samples with some joint's torque at the limit (0..1).
    tv_max_Nm : float
        The largest per-joint total variation of the applied torque (N m).
    verdict : udesmc.sim.verdict.Verdict
        The one verdict rule's.
    tracking_noise_rms : ndarray (K,)
        RMS over the tracking phase of the commanded torque minus the exact-angle run's (N m); zeros for
        exact angles.
    tracking_at_limit_share : float
        Share of the tracking phase's samples with some torque at the limit.
    predicted_rms : ndarray (K,)
        The torque noise RMS the linear analysis predicts for this profile (N m; inf for an unstable loop).
    torque_limit : float
        The actuator limit (N m).
    """

    profile: str
    largest_percent: float
    largest_joint: int
    at_limit_share: float
    tv_max_Nm: float
    verdict: object
    tracking_noise_rms: np.ndarray
    tracking_at_limit_share: float
    predicted_rms: np.ndarray
    torque_limit: float

    @property
    def flagged(self) -> bool:
        """Predicted torque noise RMS above :data:`udesmc.linear.noise.FLAG_FRACTION` of the limit, some joint."""
        from ..linear.noise import FLAG_FRACTION

        return bool(np.max(self.predicted_rms) > FLAG_FRACTION * self.torque_limit)


@dataclass(frozen=True)
class DesignSensors(ToDict):
    """One design under every profile, and its noise amplification.

    Attributes
    ----------
    name : str
    kind : str
        "smc", "pd-ude" or "smc-ude".
    role : str
        Where it comes from: "configuration", "grid" or "tuned".
    runs : dict
        {profile name: ProfileRun}.
    noise : udesmc.linear.noise.NoiseAmplification
        Its loop's amplification, `sigma` and `predicted_rms` for the hardware profile.
    """

    name: str
    kind: str
    role: str
    runs: dict
    noise: object

    def passes(self, profile: str) -> bool:
        """Whether its run under `profile` passes the verdict rule.

        Parameters
        ----------
        profile : str

        Returns
        -------
        bool
        """
        return bool(self.runs[profile].verdict.passes)


@dataclass(frozen=True)
class Agreement(ToDict):
    """The linear prediction of the torque noise against the simulation, for one design under one profile.

    Attributes
    ----------
    design : str
    profile : str
    predicted : ndarray (K,)
        Predicted torque noise RMS per joint (N m).
    simulated : ndarray (K,)
        Simulated, over the tracking phase (N m).
    ratio : ndarray (K,)
        simulated / predicted (NaN where the prediction is 0).
    linear : bool
        The run stays off the torque limit in the tracking phase (:data:`LINEAR_SHARE`), so the prediction applies.
    within : bool
        Every ratio within [1 / :data:`AGREEMENT_FACTOR`, :data:`AGREEMENT_FACTOR`].
    """

    design: str
    profile: str
    predicted: np.ndarray
    simulated: np.ndarray
    ratio: np.ndarray
    linear: bool
    within: bool


@dataclass(frozen=True)
class SensorStudy(ToDict):
    """The designs under the profiles (:func:`sensor_study`).

    Attributes
    ----------
    profiles : tuple of SensorProfile
        In the order run; the first is exact angles when it is among them.
    hardware : str
        The hardware profile's name (what a recommendation is judged under).
    designs : tuple of DesignSensors
    tracking_window_s : (float, float)
        The tracking phase the noise RMS are taken over (s).
    torque_limit : float
        (N m).
    sample_time : float
        (s).
    thresholds : dict
        The verdict rule's (:data:`udesmc.sim.verdict.THRESHOLDS`) and ``flag_fraction``.
    """

    profiles: tuple
    hardware: str
    designs: tuple
    tracking_window_s: tuple
    torque_limit: float
    sample_time: float
    thresholds: dict = field(default_factory=dict)

    def profile(self, name: str):
        """The profile of that name.

        Parameters
        ----------
        name : str

        Returns
        -------
        SensorProfile
        """
        return next(p for p in self.profiles if p.name == name)

    def recommended(self):
        """The design that passes the verdict rule under the hardware profile with the smallest largest Table 5
        entry; None when none does.

        Returns
        -------
        DesignSensors or None
        """
        ok = [d for d in self.designs if d.passes(self.hardware)]
        return min(ok, key=lambda d: d.runs[self.hardware].largest_percent) if ok else None

    def agreement(self) -> list:
        """The prediction against the simulation, for every design with a stable loop under every inexact profile.

        Returns
        -------
        list of Agreement
            In design, then profile order.
        """
        out = []
        for d in self.designs:
            if not d.noise.loop_stable:
                continue
            for p in self.profiles:
                if p.exact:
                    continue
                r = d.runs[p.name]
                pred, sim = np.asarray(r.predicted_rms, float), np.asarray(r.tracking_noise_rms, float)
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(pred > 0, sim / pred, np.nan)
                ok = bool(np.all(np.isfinite(ratio)) and np.all((ratio >= 1 / AGREEMENT_FACTOR)
                                                                & (ratio <= AGREEMENT_FACTOR)))
                out.append(Agreement(design=d.name, profile=p.name, predicted=pred, simulated=sim, ratio=ratio,
                                     linear=r.tracking_at_limit_share <= LINEAR_SHARE, within=ok))
        return out

    def _dict_fields(self) -> dict:
        """Plain data (JSON-ready).

        Returns
        -------
        dict
        """
        def run(r):
            return {"largest_percent": r.largest_percent, "largest_joint": r.largest_joint,
                    "at_limit_share": r.at_limit_share, "tv_max_Nm": r.tv_max_Nm,
                    "verdict": {k: v for k, v in r.verdict.to_dict().items() if k != "wall_s"},   # reproducible
                    "tracking_noise_rms_Nm": r.tracking_noise_rms.tolist(),
                    "tracking_at_limit_share": r.tracking_at_limit_share,
                    "predicted_rms_Nm": [None if not math.isfinite(x) else x for x in r.predicted_rms.tolist()],
                    "flagged": r.flagged}

        from ..model.summary import display_source

        rec = self.recommended()
        profiles = [p.to_dict() | {"source": display_source(str(p.source))} for p in self.profiles]   # as reports name files
        return {"profiles": profiles, "hardware": self.hardware,
                "recommended": None if rec is None else rec.name,
                "tracking_window_s": list(self.tracking_window_s), "torque_limit": self.torque_limit,
                "sample_time": self.sample_time, "thresholds": self.thresholds,
                "agreement": {"factor": AGREEMENT_FACTOR, "linear_share": LINEAR_SHARE,
                              "runs": [{"design": a.design, "profile": a.profile, "predicted_Nm": a.predicted.tolist(),
                                        "simulated_Nm": a.simulated.tolist(),
                                        "ratio": [None if not math.isfinite(x) else x for x in a.ratio.tolist()],
                                        "linear": a.linear, "within": a.within} for a in self.agreement()]},
                "designs": [{"name": d.name, "kind": d.kind, "role": d.role, "noise": d.noise.to_dict(),
                             "runs": {k: run(r) for k, r in d.runs.items()}} for d in self.designs]}


def sensor_study(setup, designs, profiles=None, hardware: str | None = None, roles=None,
                 duration: float | None = None) -> SensorStudy:
    """Every design under every sensor profile, judged by the one verdict rule, and its noise amplification.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant (its own ``[sensors]`` is replaced by each profile's).
    designs : sequence of Design
        Distinct names.
    profiles : sequence of (str, Path or SensorProfile), optional
        Default :data:`udesmc.config.sensors.STUDY_PROFILES`; exact angles are added first when absent
        (the simulated noise is measured against them).
    hardware : str, optional
        The hardware profile's name (default :data:`udesmc.config.sensors.HARDWARE_PROFILE`); added when absent.
    roles : dict, optional
        {design name: "configuration" | "grid" | "tuned"}; default "configuration".
    duration : float, optional
        Shorter runs (s).

    Returns
    -------
    SensorStudy

    Raises
    ------
    ConfigError
        For an unknown profile or a design that does not fit the robot.
    """
    import copy
    import dataclasses

    from ..config.sensors import EXACT, HARDWARE_PROFILE, STUDY_PROFILES, load_sensor_profile
    from ..linear.noise import FLAG_FRACTION, noise_amplification
    from ..linear.robustness import effective_input_matrices
    from ..sim.design import design_setup, prepared, run_together
    from ..sim.verdict import THRESHOLDS, judge_measures, reference_torque, verdict_measures
    from .report_data import outcome, phase_windows

    profs = [load_sensor_profile(p) for p in (profiles or STUDY_PROFILES)]
    hw = hardware or HARDWARE_PROFILE
    if hw not in [p.name for p in profs]:
        profs.append(load_sensor_profile(hw))
    if not any(p.exact for p in profs):
        profs.insert(0, load_sensor_profile(EXACT))
    exact = next(p.name for p in profs if p.exact)
    roles = roles or {}
    sc = setup.scenario
    setups = {p.name: dataclasses.replace(setup, scenario=p.apply(sc)) for p in profs}
    window = phase_windows(sc.reference, duration or sc.duration)["tracking"]
    t_cfg = np.linspace(window[0], window[1], CONFIGURATIONS + 2)[1:-1]
    Ms = effective_input_matrices(setup.true_robot, setup.reference(t_cfg)[0])
    limit = float(setup.saturation)
    n_tau = (sc.n_samples if duration is None else int(round(duration / sc.sample_time)))
    ref_tau = reference_torque(setup, np.arange(n_tau) * sc.sample_time)       # the same plant for every run
    out = []
    for d in designs:
        names = list(setups)
        first = prepared(d, setups[names[0]])     # the profiles change the measurement, not the controller
        runs = [first] + [dataclasses.replace(first, setup=design_setup(d, setups[k]),
                                              controller=copy.deepcopy(first.controller)) for k in names[1:]]
        study = run_together(runs, plants=[r.setup for r in runs], duration=duration, keep_going=True)
        results = dict(zip(names, study.results.values()))
        ctrl = first.controller
        st = d.structure
        na = noise_amplification(ctrl, Ms, sc.sample_time, profile_sigma(next(p for p in profs if p.name == hw)),
                                 limit, hold=st.hold, name=d.name)
        ref_t = results[exact]
        runs = {}
        for p in profs:
            r = results[p.name]
            o = outcome(r)
            v = judge_measures(verdict_measures(r, ref_tau), d.name, float(r.wall_s))
            n = min(len(r.tau_cmd), len(ref_t.tau_cmd))
            t = r.t[:n]
            sel = (t >= window[0]) & (t < window[1])
            diff = r.tau_cmd[:n][sel] - ref_t.tau_cmd[:n][sel]
            sim = np.sqrt(np.mean(diff ** 2, axis=0)) if sel.any() else np.full(setup.n_joints, np.nan)
            hit = np.abs(r.tau[:n][sel]) >= limit * (1 - 1e-9)
            runs[p.name] = ProfileRun(profile=p.name, largest_percent=o.largest_percent, largest_joint=o.largest_joint,
                                      at_limit_share=o.at_limit_fraction_percent / 100.0, tv_max_Nm=o.tv_tau_Nm,
                                      verdict=v, tracking_noise_rms=sim,
                                      tracking_at_limit_share=float(hit.any(axis=1).mean()) if sel.any() else 0.0,
                                      predicted_rms=_predicted(profile_sigma(p), na.h2_norm), torque_limit=limit)
        out.append(DesignSensors(name=d.name, kind=d.kind, role=roles.get(d.name, "configuration"), runs=runs,
                                 noise=na))
    return SensorStudy(profiles=tuple(profs), hardware=hw, designs=tuple(out), tracking_window_s=tuple(window),
                       torque_limit=limit, sample_time=float(sc.sample_time),
                       thresholds={**THRESHOLDS, "flag_fraction": FLAG_FRACTION})

