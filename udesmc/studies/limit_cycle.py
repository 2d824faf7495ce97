"""Limit cycles at the torque limit: the describing function's prediction against the nonlinear runs.

For each design with a UDE (the paper's PD + UDE and SMC + UDE with their printed gains by default;
any robot's designs; not those with torque allocation or a coupled nominal model, see
:func:`eligible`) and each joint:

* predicted - :func:`udesmc.linear.describing.describing_function` on the joint's loop as
  implemented (switching term linearised, the saturation the only nonlinearity), with the
  plant's input gain r b: r = 1 for the design's own decoupled model
  (:mod:`udesmc.sim.decoupled`), and for the full model the r the run shows, the mean over
  the measuring window of diag(H*(q)^-1)_i / b_i of the true plant (the per-joint analysis's
  view of the coupled robot: the other joints and the base free, their torques ignored);
* measured - the sampled runs of :func:`udesmc.sim.engine.run` on both plants, after the
  references stop and a settling time: the amplitude of the commanded torque and of the
  tracking error (half their peak-to-peak), the frequency of the spectrum's peak of the
  commanded torque, and the fraction of samples at the limit (a cycle is present when it
  reaches ``min_saturated_fraction``).

Each row's verdict: the prediction holds when both say "no limit cycle", or when both have
one and the measured amplitude and frequency are within ``tolerance`` of the predicted
stable cycle (ratios measured / predicted); the deciding number is stored with it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..util import PlotResult, ToDict
from ..linear import LoopParameters
from ..linear.describing import JointDescribingFunction, LimitCyclePrediction, describing_function
from ..sim.decoupled import decoupled_setup

__all__ = ["MeasuredCycle", "LimitCycleRow", "LimitCycleStudy", "limit_cycle_study", "measure_cycle", "eligible",
           "MODELS"]

MODELS = ("decoupled", "full")


@dataclass
class MeasuredCycle(ToDict):
    """The oscillation of one joint in a run's window [start, end] (s).

    Attributes
    ----------
    amplitude_tau : float
        Half peak-to-peak of the commanded torque tau_cmd (N m).
    amplitude_error : float
        Half peak-to-peak of theta - ref_pos (rad).
    frequency : float
        Peak of the spectrum of tau_cmd (rad/s).
    saturated_fraction : float
        Fraction of the samples with |tau_cmd| > limit (-).
    present : bool
        saturated_fraction >= the study's threshold (a limit cycle is there).
    """

    amplitude_tau: float
    amplitude_error: float
    frequency: float
    saturated_fraction: float
    present: bool

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Every field by name.
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _peak_frequency(y: np.ndarray, dt: float) -> float:
    """Frequency (rad/s) of the largest spectral peak of `y` (mean removed, Hann window, zero padding
    x16, parabolic interpolation of the log magnitude); NaN for a constant signal."""
    y = np.asarray(y, dtype=float) - np.mean(y)
    if not np.any(np.abs(y) > 1e-12 * max(1.0, float(np.max(np.abs(y))))):
        return float("nan")
    n = 16 * y.size
    mag = np.abs(np.fft.rfft(y * np.hanning(y.size), n))
    k = int(np.argmax(mag[1:])) + 1
    if 1 <= k < mag.size - 1 and np.all(mag[k - 1:k + 2] > 0):
        a, b, c = np.log(mag[k - 1:k + 2])
        den = a - 2 * b + c
        k = k + (0.5 * (a - c) / den if den != 0 else 0.0)
    return float(2.0 * np.pi * k / (n * dt))


def measure_cycle(result, joint: int, limit: float, start: float, min_saturated_fraction: float) -> MeasuredCycle:
    """:class:`MeasuredCycle` of joint `joint` (0-based) of a :class:`~udesmc.sim.results.TrackingResult`
    over [start, end of the run].

    Parameters
    ----------
    result : TrackingResult
        The run.
    joint : int
        Joint index, 0-based.
    limit : float
        The torque limit (N m).
    start : float
        Start of the measurement window (s).
    min_saturated_fraction : float
        Fraction of samples beyond the limit from which the cycle counts as present (-).

    Returns
    -------
    MeasuredCycle

    Raises
    ------
    udesmc.errors.ConfigError
        If the window holds fewer than 16 samples.
    """
    t = result.t[:-1]
    m = t >= start
    if m.sum() < 16:
        raise ConfigError("", "window", start, f"leaves {int(m.sum())} samples of the run (need 16)")
    N = result.x.shape[1] // 2
    K = result.tau_cmd.shape[1]
    tau = result.tau_cmd[m, joint]
    err = result.x[:-1, N - K + joint][m] - result.ref[0][:-1, joint][m]
    frac = float(np.mean(np.abs(tau) > limit))
    return MeasuredCycle(amplitude_tau=float(0.5 * (tau.max() - tau.min())),
                         amplitude_error=float(0.5 * (err.max() - err.min())),
                         frequency=_peak_frequency(tau, float(t[1] - t[0])), saturated_fraction=frac,
                         present=bool(frac >= min_saturated_fraction))


@dataclass
class LimitCycleRow(ToDict):
    """Predicted against measured for one (model, controller, joint).

    Attributes
    ----------
    model : str
        ``"decoupled"`` or ``"full"``.
    controller : str
        ``"pd-ude"`` or ``"smc-ude"``.
    joint : int
        Joint number, 1-based.
    r : float
        b_true / b_nominal the prediction used (-).
    predicted : LimitCyclePrediction or None
        The stable predicted cycle of largest amplitude (None: none predicted).
    n_predicted : int
        Number of predicted cycles, stable or not.
    measured : MeasuredCycle
        What the run shows.
    amplitude_ratio, frequency_ratio : float
        Measured / predicted (NaN unless both exist).
    holds : bool
        The verdict: the prediction holds within the tolerance (or both say "no cycle").
    decided_by : str
        The name of the number that decides it (``"max |ratio - 1|"`` or ``"saturated fraction"``).
    deciding_value : float
        That number.
    """

    model: str
    controller: str
    joint: int
    r: float
    predicted: LimitCyclePrediction | None
    n_predicted: int
    measured: MeasuredCycle
    amplitude_ratio: float
    frequency_ratio: float
    holds: bool
    decided_by: str
    deciding_value: float

    def _dict_fields(self) -> dict:
        """Plain-data form (the prediction and measurement as their dicts).

        Returns
        -------
        dict
            Every field by name.
        """
        return {"model": self.model, "controller": self.controller, "joint": self.joint, "r": self.r,
                "predicted": None if self.predicted is None else self.predicted.to_dict(),
                "n_predicted": self.n_predicted, "measured": self.measured.to_dict(),
                "amplitude_ratio": self.amplitude_ratio, "frequency_ratio": self.frequency_ratio,
                "holds": self.holds, "decided_by": self.decided_by, "deciding_value": self.deciding_value}


def _verdict(pred: LimitCyclePrediction | None, meas: MeasuredCycle, tol: float):
    if pred is None or not meas.present:
        same = (pred is None) == (not meas.present)
        return float("nan"), float("nan"), same, "saturated fraction", meas.saturated_fraction
    ra = meas.amplitude_tau / pred.amplitude
    rw = meas.frequency / pred.frequency
    worst = float(max(abs(ra - 1.0), abs(rw - 1.0)))
    return float(ra), float(rw), worst <= tol, "max |ratio - 1|", worst


@dataclass
class LimitCycleStudy(ToDict):
    """Result of :func:`limit_cycle_study`.

    Attributes
    ----------
    rows : list of LimitCycleRow
        Models x controllers x joints.
    analyses : dict
        ``{(model, controller): [JointDescribingFunction per joint]}``.
    window : (float, float)
        Start and end of the measurement (s).
    limit : float
        Torque limit (N m).
    tolerance : float
        Relative tolerance of the verdict (-).
    min_saturated_fraction : float
        Threshold of "present" (-).
    estimator_torque : dict
        {design: what its estimator took, ``"saturated"`` or ``"commanded"``}.
    wall_s : dict
        ``{"runs": s, "describing_function": s}`` (not in :meth:`to_dict`: wall times are not results).
    skipped : dict
        {design: why it is not analysed} (:func:`eligible`).
    """

    rows: list
    analyses: dict = field(repr=False)
    window: tuple
    limit: float
    tolerance: float
    min_saturated_fraction: float
    estimator_torque: dict
    wall_s: dict
    skipped: dict = field(default_factory=dict)

    def row(self, model: str, controller: str, joint: int) -> LimitCycleRow:
        """The row of one (model, controller, joint).

        Parameters
        ----------
        model : str
            ``"decoupled"`` or ``"full"``.
        controller : str
            The controller's name.
        joint : int
            Joint number, 1-based.

        Returns
        -------
        LimitCycleRow

        Raises
        ------
        KeyError
            If the study has no such row.
        """
        for r in self.rows:
            if (r.model, r.controller, r.joint) == (model, controller, joint):
                return r
        raise KeyError((model, controller, joint))

    def example(self) -> tuple[str, int] | None:
        """(controller, joint 1-based) to show: the first full-model row with a predicted stable cycle,
        else the first row; None without rows.

        Returns
        -------
        tuple of (str, int) or None
        """
        if not self.rows:
            return None
        for r in self.rows:
            if r.model == "full" and r.predicted is not None:
                return r.controller, r.joint
        return self.rows[0].controller, self.rows[0].joint

    def holds(self, model: str | None = None) -> np.ndarray:
        """The verdicts of the rows (of one model), in row order.

        Parameters
        ----------
        model : str, optional
            Only this model's rows; default all.

        Returns
        -------
        ndarray of bool
        """
        return np.array([r.holds for r in self.rows if model is None or r.model == model])

    def _dict_fields(self) -> dict:
        """Plain-data form: settings, verdict counts per model, rows and analyses.

        Returns
        -------
        dict
        """
        return {"window_s": list(self.window), "limit": self.limit, "tolerance": self.tolerance,
                "min_saturated_fraction": self.min_saturated_fraction, "estimator_torque": self.estimator_torque,
                "skipped": dict(self.skipped), "holds_all": {m: bool(self.holds(m).all()) for m in MODELS},
                "holds_count": {m: int(self.holds(m).sum()) for m in MODELS},
                "rows": [r.to_dict() for r in self.rows],
                "analyses": {f"{m}/{c}": [a.to_dict() for a in v] for (m, c), v in self.analyses.items()}}

    def plot(self, controller: str = "paper-pd-ude", joint: int = 1):
        """The describing-function plots of one joint (1-based) on both models side by side, the measured
        cycle marked: -1/N(a) at the measured amplitude, and L(jw) at the measured frequency.

        Parameters
        ----------
        controller : str
            The controller whose analyses are drawn.
        joint : int
            Joint number, 1-based.

        Returns
        -------
        udesmc.util.PlotResult
            One axis per model that has the controller (Re L against Im L, both -).
        """
        from matplotlib.figure import Figure

        from ..linear.describing import saturation_gain

        models = [m for m in MODELS if (m, controller) in self.analyses]
        fig = Figure(figsize=(6.2 * len(models), 5.0))
        axes = fig.subplots(1, len(models), squeeze=False)[0]
        for ax, m in zip(axes, models):
            dfa: JointDescribingFunction = self.analyses[(m, controller)][joint - 1]
            dfa.plot(ax=ax)
            meas = self.row(m, controller, joint).measured
            if meas.present:
                n = float(saturation_gain(meas.amplitude_tau, self.limit))
                ax.plot([-1.0 / n], [0.0], "x", ms=9, color="k",
                        label=f"measured: -1/N(a) at a = {meas.amplitude_tau:.3g} N m")
                z = dfa.response(meas.frequency)[0]
                ax.plot([z.real], [z.imag], "+", ms=11, color="k",
                        label=f"measured: L(jw) at w = {meas.frequency:.3g} rad/s")
                lim = 1.15 * max(-ax.get_xlim()[0], 1.0 / n, abs(z.real), abs(z.imag) / 0.75)
                ax.set_xlim(-lim, 0.5 * lim)
                ax.set_ylim(-0.75 * lim, 0.75 * lim)
                ax.legend(fontsize=7, loc="lower left")
            ax.set_title(f"{m} model: " + ax.get_title(), fontsize=8)
        fig.tight_layout()
        return PlotResult(fig, axes)


def eligible(design) -> str | None:
    """Why `design` cannot enter the per-joint describing-function analysis, or None when it can.

    Parameters
    ----------
    design : Design

    Returns
    -------
    str or None
        The reason: no UDE, torque allocation, or a coupled nominal model (the per-joint loop takes one
        input gain b_i per joint).
    """
    st = design.structure
    if design.kind not in ("pd-ude", "smc-ude"):
        return "no UDE; the per-joint loop as implemented needs one"
    if st.torque == "allocate":
        return "torque allocation; the saturation is then not the only nonlinearity"
    if st.nominal == "coupled" or (st.nominal == "explicit" and st.H0 is not None):
        return "a coupled nominal model H0; the per-joint loop takes one input gain b_i per joint"
    return None


def limit_cycle_study(setup, designs, settle: float = 1.0, tolerance: float = 0.2,
                      min_saturated_fraction: float = 0.05, models=MODELS) -> LimitCycleStudy:
    """Predicted (describing function) against measured (nonlinear runs) limit cycles, per joint.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the full model (:func:`udesmc.sim.scenario.prepare`).
    designs : sequence of Design
        The designs to study; those :func:`eligible` refuses are listed in ``skipped`` with the reason.
        Each runs as ``udesmc simulate --design`` runs it (its nominal model, hold, estimator feed).
    settle : float
        The window starts `settle` s after the references stop (s).
    tolerance : float
        Relative tolerance on amplitude and frequency for "the prediction holds".
    min_saturated_fraction : float
        Fraction of the window's samples at the limit from which a limit cycle counts as present.
    models : sequence of {"decoupled", "full"}
        The plant models run: each design's own decoupled model (r = 1) and the full robot.

    Returns
    -------
    LimitCycleStudy
        Rows keyed by design name.

    Raises
    ------
    ConfigError
        For an unknown model or a window outside the run.
    """
    from ..sim.design import design_setup, prepared, run_designs

    bad = [m for m in models if m not in MODELS]
    if bad:
        raise ConfigError("", "models", bad[0], f"must be one of {', '.join(MODELS)}")
    sc = setup.scenario
    start = sc.reference.stop_time + float(settle)
    if not start < sc.duration:
        raise ConfigError(sc.source, "duration", sc.duration, f"leaves no window after the stop + {settle:g} s")
    limit = setup.saturation
    skipped = {d.name: why for d in designs if (why := eligible(d)) is not None}
    chosen = [d for d in designs if d.name not in skipped]
    feeds, rows, analyses = {}, [], {}
    t_runs = t_df = 0.0
    for d in chosen:
        feed = feeds[d.name] = d.structure.estimator_feed
        own = design_setup(d, setup)
        t0 = time.perf_counter()
        runs = {m: run_designs(decoupled_setup(own) if m == "decoupled" else own, [d], keep_going=True)[d.name]
                for m in models}
        t_runs += time.perf_counter() - t0
        t0 = time.perf_counter()
        params = LoopParameters.from_controller(prepared(d, setup, continuous=True).controller,
                                                linearise_switching=True)
        for m in models:
            res = runs[m]
            if m == "decoupled":
                r = np.ones(setup.n_joints)
            else:
                sel = res.t >= start
                r = res.b_ratio()[sel].mean(axis=0)
            dfs = []
            for j in range(setup.n_joints):
                dfa = describing_function(params, j, limit, r=float(r[j]), estimator_torque=feed)
                dfs.append(dfa)
                meas = measure_cycle(res, j, limit, start, min_saturated_fraction)
                pred = dfa.stable_cycle
                ra, rw, ok, what, val = _verdict(pred, meas, tolerance)
                rows.append(LimitCycleRow(model=m, controller=d.name, joint=j + 1, r=float(r[j]), predicted=pred,
                                          n_predicted=len(dfa.predictions), measured=meas, amplitude_ratio=ra,
                                          frequency_ratio=rw, holds=bool(ok), decided_by=what, deciding_value=val))
            analyses[(m, d.name)] = dfs
        t_df += time.perf_counter() - t0
    return LimitCycleStudy(rows=rows, analyses=analyses, window=(start, sc.duration), limit=limit,
                           tolerance=float(tolerance), min_saturated_fraction=float(min_saturated_fraction),
                           estimator_torque=feeds, wall_s={"runs": t_runs, "describing_function": t_df},
                           skipped=skipped)
