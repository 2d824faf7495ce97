"""Results of closed-loop runs as data objects, plotted separately.

:class:`TrackingResult` holds one controller's run (states at the sample
instants, torques, estimates); :class:`Study` holds several controllers run on
the same scenario. Their ``.plot(figure)`` returns a :class:`udesmc.util.PlotResult`
(figure, axes, lines), the equivalents of the paper's Figures 4-7; nothing is drawn while computing.

One naming rule for plots, python-control's: a result draws itself with ``.plot()`` (which figure, a keyword:
``study.plot("errors")``), a function that draws something else is ``<thing>_plot`` (like ``control.bode_plot``);
the older ``plot_<figure>()`` methods remain as deprecated aliases.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cached_property

import warnings

import numpy as np

from ..util import PlotResult, ToDict
from .metrics import TrackingMetrics, decay_rate, tracking_metrics

__all__ = ["TrackingResult", "Study", "CONTROLLER_LABELS", "joint_colors", "envelope"]

CONTROLLER_LABELS = {"smc": "1. SMC", "pd-ude": "2. PD + UDE", "smc-ude": "3. SMC + UDE"}


def _label(name: str) -> str:
    return CONTROLLER_LABELS.get(name, name)


def _deprecated(old: str, new: str) -> None:
    warnings.warn(f"{old}() is deprecated; use {new}", DeprecationWarning, stacklevel=3)


def joint_colors(K: int) -> list:
    """One colour per joint, the same in every figure of the package (joint i -> ``joint_colors(K)[i]``).

    Parameters
    ----------
    K : int
        Number of joints.

    Returns
    -------
    list of tuple
        K RGBA colours (``tab10``, or samples of ``turbo`` beyond ten joints).
    """
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if K <= 10 else "turbo"]
    return [cmap(i) if K <= 10 else cmap(i / max(K - 1, 1)) for i in range(K)]


def envelope(t, y, bin_s: float = 0.1, min_bins: int = 100):
    """(t_mid, low, high, mean) of `y` over time bins of `bin_s` seconds, or None when the run is shorter than
    `min_bins` bins (then it is plotted as is).

    A signal in a limit cycle (oscillating faster than the figure can show) reads as its envelope
    (the band between the bins' min and max) and its bin mean, instead of a solid band.

    Parameters
    ----------
    t : array_like (n,)
        Sample times (s), increasing, evenly spaced.
    y : array_like (n,)
        The signal (any unit).
    bin_s : float
        Width of a bin (s).
    min_bins : int
        Fewest bins for which an envelope is returned.

    Returns
    -------
    tuple of ndarray (bins,) or None
        (bin mid time (s), min, max, mean) of `y` per bin; None for a short run.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 2:
        return None
    bins = int((t[-1] - t[0]) / bin_s)
    n = len(y) // bins if bins else 0
    if bins < min_bins or n < 4:
        return None
    m = n * bins
    yy = y[:m].reshape(bins, n)
    return t[:m].reshape(bins, n).mean(axis=1), yy.min(axis=1), yy.max(axis=1), yy.mean(axis=1)


def _trace(ax, t, y, color, label, ls="-", alpha: float = 0.3):
    """Plot `y` as a line, or, for a long run, as its min-max envelope (shaded) and its bin mean."""
    env = envelope(t, y)
    if env is None:
        ax.plot(t, y, color=color, ls=ls, lw=1.0, label=label)
        return
    tm, lo, hi, mean = env
    ax.fill_between(tm, lo, hi, color=color, alpha=alpha, lw=0, label=f"{label}: min-max over 0.1 s")
    ax.plot(tm, mean, color=color, ls=ls, lw=1.2, label=f"{label}: mean over 0.1 s")


def _legend_above(fig, axes) -> None:
    """One legend for the figure, outside the axes (below the panels), from the first panel's lines."""
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False)


def _joint_grid(K: int, title: str):
    import matplotlib.pyplot as plt

    ncol = 2 if K > 1 else 1
    nrow = (K + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.3 * nrow + 0.6), sharex=True, squeeze=False,
                             layout="constrained")
    fig.suptitle(title)
    flat = axes.T.ravel() if ncol == 2 else axes.ravel()   # joints 1..K/2 in the left column (arm 1)
    for ax in axes.ravel()[K:]:
        ax.set_visible(False)
    for c in range(ncol):               # the lowest shown panel of each column carries the time axis
        shown = [r for r in range(nrow) if axes[r, c].get_visible()]
        if shown:
            axes[shown[-1], c].set_xlabel("time t (s)")
            axes[shown[-1], c].xaxis.set_tick_params(labelbottom=True)
    return fig, flat[:K]


@dataclass
class TrackingResult(ToDict):
    """One controller's closed-loop run on the true plant, sampled at T_s.

    Attributes
    ----------
    controller : str
        "smc", "pd-ude", "smc-ude" or another name.
    t : ndarray, shape (n + 1,)
        Sample instants (s).
    x : ndarray, shape (n + 1, 2N)
        Plant state (q, qd) at the instants; q = (x0 m, y0 m, theta_0 rad, theta_1..K rad).
    tau_cmd, tau, tau_est : ndarray, shape (n, K)
        Commanded torque, applied (saturated) controller torque, and the torque the
        estimators took, held over [t_k, t_k+1) (N m). The load torque is added to `tau`.
    rate_hat, d_hat : ndarray, shape (n, K)
        Observer rate (rad/s) and UDE estimate (rad/s^2) at t_k (the values the law used).
    ref : tuple of ndarray (n + 1, K)
        Reference position (rad), rate (rad/s), acceleration (rad/s^2).
    setup : ScenarioSetup
    wall_s : float
        Wall time of the run (s); for a batched run the batch's time divided by its size.
    diverged : str or None
        The divergence message when the run stopped early (arrays end there).
    options : dict
        How the run was made, e.g. ``estimator_torque``, ``anti_windup``, ``substeps`` of a
        sampled run, or ``{"mode": "continuous", "step": h (s)}``.
    """

    controller: str
    t: np.ndarray
    x: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    tau_est: np.ndarray
    rate_hat: np.ndarray
    d_hat: np.ndarray
    ref: tuple
    setup: object
    wall_s: float = 0.0
    diverged: str | None = None
    options: dict = field(default_factory=dict)

    def _dict_fields(self) -> dict:
        """The fields (the set-up with its robots as their parameters) and ``metrics``, the run's Table 5 and
        other measures (:class:`~udesmc.sim.metrics.TrackingMetrics`)."""
        return {**{f.name: getattr(self, f.name) for f in fields(self)}, "metrics": self.metrics}

    # -- views --------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self.x.shape[1] // 2

    @property
    def n_joints(self) -> int:
        return self.tau.shape[1]

    @property
    def q(self) -> np.ndarray:
        return self.x[:, :self.n_dof]

    @property
    def qd(self) -> np.ndarray:
        return self.x[:, self.n_dof:]

    @property
    def theta(self) -> np.ndarray:
        """Joint angles (rad), shape (n + 1, K)."""
        return self.q[:, self.n_dof - self.n_joints:]

    @property
    def theta_dot(self) -> np.ndarray:
        """True joint rates (rad/s), shape (n + 1, K)."""
        return self.qd[:, self.n_dof - self.n_joints:]

    @property
    def base_attitude(self) -> np.ndarray:
        """Base attitude theta_0 (rad), shape (n + 1,)."""
        return self.q[:, self.n_dof - self.n_joints - 1]

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = theta - theta_d (rad), shape (n + 1, K)."""
        return self.theta - self.ref[0][:len(self.t)]

    @cached_property
    def momentum(self) -> np.ndarray:
        """Total (p_x, p_y, L) of the true plant at the instants (kg m/s, kg m^2/s), shape (n + 1, 3)."""
        return self.setup.true_robot.momentum(self.q, self.qd)

    @cached_property
    def d_true(self) -> np.ndarray:
        """The true composite uncertainty of Eq. (8) at the instants t_k, shape (n, K) (rad/s^2).

        Eq. (9)-(10) define d by ``theta_ddot = d + b tau``; so
        ``d = theta_ddot_true - b tau_est`` with theta_ddot from the TRUE plant's forward
        dynamics at (q_k, qd_k) under the torque held over the sample (saturated
        controller torque + load torque) and the term of Eq. (40), and tau_est the
        torque the UDE is given (what it estimates d relative to). Everything the
        nominal model b tau does not explain - coupling, the +20 % parameters, the
        velocity terms C1 qd + C2, the load torque, Eq. (40), saturation when the
        estimators take the commanded torque - is in d.
        """
        n = len(self.tau)
        robot = self.setup.true_robot
        N, K = self.n_dof, self.n_joints
        Q = np.zeros((n, N))
        Q[:, N - K:] = self.tau + self.setup.load_torque
        xdot = robot.rhs(self.x[:n], Q, perturbation=self.setup.perturbation)
        thdd = xdot[:, N + N - K:]
        return thdd - self.setup.nominal_acceleration(self.tau_est)

    @cached_property
    def metrics(self) -> TrackingMetrics:
        """Table 5 and the other measures (see :class:`~udesmc.sim.metrics.TrackingMetrics`)."""
        return tracking_metrics(self.error, self.setup.scenario.reference.amplitude, self.tau,
                                self.tau_cmd, self.setup.saturation, self.base_attitude, self.momentum)

    def b_ratio(self) -> np.ndarray:
        """r_i(t) = b_true,i(q(t)) / b_i along the run, shape (n + 1, K).

        b_true,i is the i-th diagonal entry of H*(q)^-1 of the TRUE free-floating plant
        (the joint acceleration per unit joint torque with the base free), b the
        nominal gain the controller uses (Eq. 10). With a coupled nominal model (tau = H0 a)
        r_i is the i-th diagonal entry of H*(q)^-1 H0.

        Returns
        -------
        ndarray (n + 1, K)
            r (-) at the sample instants.
        """
        Hs = self.setup.true_robot.generalized_inertia(self.q)
        inv = np.linalg.inv(Hs)
        B0 = self.setup.nominal_input
        if B0.ndim == 2:
            return np.diagonal(inv @ np.linalg.inv(B0), axis1=-2, axis2=-1)
        return np.diagonal(inv, axis1=-2, axis2=-1) / B0

    def decay_after_stop(self, t_from: float | None = None, t_to: float | None = None):
        """Measured exponential rate of the error after the references stop (1/s), per joint.

        Fits ``log|e'(t)|`` (the error rate removes a steady-state offset) over
        [t_from, t_to]; default from 1 s after the stop to the end.

        Parameters
        ----------
        t_from : float, optional
            Start of the fit (s); default the reference stop time + 1 s.
        t_to : float, optional
            End of the fit (s); default the end of the run.

        Returns
        -------
        sigma : ndarray (K,)
            Decay rate per joint (1/s; negative: decaying).
        fit_residual : ndarray (K,)
            RMS residual of the log fit, as :func:`~udesmc.sim.metrics.decay_rate`.
        """
        stop = self.setup.scenario.reference.stop_time
        t0 = stop + 1.0 if t_from is None else t_from
        t1 = self.t[-1] if t_to is None else t_to
        sel = (self.t >= t0) & (self.t <= t1)
        edot = self.theta_dot - self.ref[1][:len(self.t)]
        return decay_rate(self.t[sel], edot[sel])

    def time_response(self):
        """The run as python-control ``TimeResponseData``.

        Returns
        -------
        control.TimeResponseData
            Time t (s); outputs the tracking errors e1..eK (rad); inputs the applied torques
            tau1..tauK (N m, the last held value repeated at the end); states x (q, qd).
        """
        import control as ct

        n = len(self.tau)
        K = self.n_joints
        u = np.vstack([self.tau, self.tau[-1:]]).T if n else np.zeros((K, len(self.t)))
        return ct.TimeResponseData(self.t, self.error.T, self.x.T, u,
                                   output_labels=[f"e{i + 1}" for i in range(K)],
                                   input_labels=[f"tau{i + 1}" for i in range(K)],
                                   title=f"{_label(self.controller)} on {self.setup.scenario.name}")

    # -- figures ------------------------------------------------------------------------
    def plot(self, figure: str = "errors"):
        """One figure of this run: "errors" (its tracking errors, rad, as Figure 5), "estimate" (Figure 6: the UDE
        estimate against the true d of Eq. 8, rad/s^2) or "rates" (Figure 7: observed against true rates, rad/s).

        Without a UDE (the SMC baseline) "estimate" draws the true d only, without an observer "rates" the true
        rates only. Long runs are drawn as envelopes (see :func:`envelope`) so a limit cycle stays readable.

        Parameters
        ----------
        figure : {"errors", "estimate", "rates"}

        Returns
        -------
        udesmc.util.PlotResult
            One axis per joint, in joint order (the spare panel of an odd joint count is hidden
            and not listed), time t (s) on the x axes.

        Raises
        ------
        ValueError
            If `figure` is none of the three.
        """
        if figure == "errors":
            return Study({self.controller: self}, self.setup).plot("errors")
        if figure == "estimate":
            return self._plot_estimate()
        if figure == "rates":
            return self._plot_rates()
        raise ValueError(f"figure = {figure!r}: must be one of 'errors', 'estimate', 'rates'")

    @property
    def has_ude(self) -> bool:
        """Whether the controller has a UDE (its estimate is not identically zero)."""
        return bool(np.any(self.d_hat != 0.0))

    @property
    def has_observer(self) -> bool:
        """Whether the controller estimated its rates (the SMC baseline takes the true rates)."""
        n = len(self.rate_hat)
        return bool(np.any(self.rate_hat != self.theta_dot[:n]))

    def plot_estimate(self):
        """Deprecated: ``plot("estimate")``.

        Returns
        -------
        udesmc.util.PlotResult
        """
        _deprecated("TrackingResult.plot_estimate", 'plot("estimate")')
        return self.plot("estimate")

    def plot_rates(self):
        """Deprecated: ``plot("rates")``.

        Returns
        -------
        udesmc.util.PlotResult
        """
        _deprecated("TrackingResult.plot_rates", 'plot("rates")')
        return self.plot("rates")

    def _plot_estimate(self):
        """Figure 6 equivalent: the UDE estimate d_hat against the true d of Eq. (8) (rad/s^2)."""
        title = (f"UDE estimate against the true composite uncertainty, {_label(self.controller)}" if self.has_ude
                 else f"True composite uncertainty d (Eq. 8), {_label(self.controller)} (no UDE)")
        fig, axes = _joint_grid(self.n_joints, title)
        tt = self.t[:len(self.d_hat)]
        d = self.d_true
        colors = joint_colors(self.n_joints)
        for i, ax in enumerate(axes):
            _trace(ax, tt, d[:, i], colors[i], "true d (Eq. 8)")
            if self.has_ude:
                _trace(ax, tt, self.d_hat[:, i], "k", "UDE estimate", ls="--", alpha=0.12)
            ax.set_ylabel(f"d{i + 1} (rad/s$^2$)")
        _legend_above(fig, axes)
        return PlotResult(fig, axes)

    def _plot_rates(self):
        """Figure 7 equivalent: observed against true joint rates (rad/s); the true rates only without an observer."""
        title = (f"Observed against true joint rates, {_label(self.controller)}" if self.has_observer
                 else f"Joint rates, {_label(self.controller)} (no observer: true rates used)")
        fig, axes = _joint_grid(self.n_joints, title)
        tt = self.t[:len(self.rate_hat)]
        colors = joint_colors(self.n_joints)
        for i, ax in enumerate(axes):
            _trace(ax, self.t, self.theta_dot[:, i], colors[i], "true rate")
            if self.has_observer:
                _trace(ax, tt, self.rate_hat[:, i], "k", "observer", ls="--", alpha=0.12)
            ax.set_ylabel(f"rate {i + 1} (rad/s)")
        _legend_above(fig, axes)
        return PlotResult(fig, axes)


@dataclass
class Study(ToDict):
    """Several controllers run on the same scenario: ``results[name] -> TrackingResult``.

    Parameters
    ----------
    results : dict
        ``{controller name: TrackingResult}``, in run order.
    setup : udesmc.sim.scenario.ScenarioSetup
        The scenario they ran on.
    wall_s : float
        Wall time of the whole study (s).
    """

    results: dict
    setup: object
    wall_s: float = 0.0

    def __getitem__(self, name: str) -> TrackingResult:
        return self.results[name]

    def __iter__(self):
        return iter(self.results)

    @property
    def names(self) -> list[str]:
        return list(self.results)

    def table5(self) -> dict:
        """Table 5 of this run: 100 max |e_i| / A_i per controller and joint.

        Returns
        -------
        dict
            ``{controller: ndarray (K,)}`` (%).
        """
        return {k: r.metrics.ratio_percent for k, r in self.results.items()}

    def summary(self) -> dict:
        """The main measures of every run.

        Returns
        -------
        dict
            ``{controller: {"ratio_percent" (K,) %, "rms" (K,) rad, "max_error" (K,) rad,
            "saturation_fraction" (K,) -, "tv_tau" (K,) N m, "base_attitude_max" rad, "wall_s" s,
            "diverged" str or None, "t_end" s}}``.
        """
        out = {}
        for k, r in self.results.items():
            m = r.metrics
            out[k] = {"ratio_percent": m.ratio_percent, "rms": m.rms, "max_error": m.max_error,
                      "saturation_fraction": m.saturation_fraction, "tv_tau": m.tv_tau,
                      "base_attitude_max": m.base_attitude_max, "wall_s": r.wall_s,
                      "diverged": r.diverged, "t_end": float(r.t[-1])}
        return out

    # -- figures (Figures 4-7) ----------------------------------------------------------
    def plot_references(self):
        """Deprecated: ``plot("references")``.

        Returns
        -------
        udesmc.util.PlotResult
        """
        _deprecated("Study.plot_references", 'plot("references")')
        return self.plot("references")

    def plot_errors(self, title: str = "Tracking errors"):
        """Deprecated: ``plot("errors", title=title)``.

        Parameters
        ----------
        title : str

        Returns
        -------
        udesmc.util.PlotResult
        """
        _deprecated("Study.plot_errors", 'plot("errors", title=...)')
        return self.plot("errors", title=title)

    def _plot_references(self):
        """Figure 4 equivalent: the joint references theta_d (rad)."""
        t = self.setup.times
        pos = self.setup.reference(t)[0]
        fig, axes = _joint_grid(pos.shape[1], "Joint references")
        colors = joint_colors(pos.shape[1])
        for i, ax in enumerate(axes):
            ax.plot(t, pos[:, i], lw=1.2, color=colors[i])
            ax.set_ylabel(f"theta_d{i + 1} (rad)")
        return PlotResult(fig, axes)

    def _plot_errors(self, title: str):
        """Figure 5 equivalent: tracking errors e = theta - theta_d of every controller (rad)."""
        first = next(iter(self.results.values()))
        fig, axes = _joint_grid(first.n_joints, title)
        for c, (name, r) in enumerate(self.results.items()):
            for i, ax in enumerate(axes):
                _trace(ax, r.t, r.error[:, i], f"C{c}", _label(name))
        for i, ax in enumerate(axes):
            ax.set_ylabel(f"e{i + 1} (rad)")
        _legend_above(fig, axes)
        return PlotResult(fig, axes)

    def plot(self, figure: str = "errors", controller: str = "smc-ude", title: str | None = None):
        """One of the paper's figures: "references" (4, the joint references theta_d, rad), "errors" (5, the
        tracking errors e = theta - theta_d of every controller, rad), "estimate" (6), "rates" (7) of one run.

        Parameters
        ----------
        figure : str
            ``"references"``, ``"errors"``, ``"estimate"`` or ``"rates"``.
        controller : str
            The run whose estimate or rates are drawn (Figures 6-7; :meth:`TrackingResult.plot`).
        title : str, optional
            The title of the "errors" figure (default "Tracking errors").

        Returns
        -------
        udesmc.util.PlotResult
            One axis per joint, in joint order (the spare panel of an odd joint count is hidden
            and not listed), time t (s) on the x axes.

        Raises
        ------
        KeyError
            If `controller` is not in the study (Figures 6-7).
        ValueError
            If `figure` is none of the four.
        """
        if figure == "references":
            return self._plot_references()
        if figure == "errors":
            return self._plot_errors("Tracking errors" if title is None else title)
        if figure in ("estimate", "rates"):
            if controller not in self.results:
                raise KeyError(f"controller {controller!r} not in this study ({', '.join(self.results)})")
            return self.results[controller].plot(figure)
        raise ValueError(f"figure = {figure!r}: must be one of 'references', 'errors', 'estimate', 'rates'")
