"""Performance measures of a closed-loop run (Table 5 and beside it).

All functions take plain arrays sampled at the controller instants, so they
can be checked by hand on small inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..util import ToDict

__all__ = ["TrackingMetrics", "ratio_percent", "rms", "total_variation", "saturation_fraction",
           "decay_rate", "tracking_metrics"]


def ratio_percent(error, amplitude) -> np.ndarray:
    """Table 5's measure: ``100 max_t |e_i(t)| / A_i`` per joint (%).

    Parameters
    ----------
    error : array_like, shape (n, K)
        Tracking errors theta - theta_d (rad).
    amplitude : array_like, shape (K,)
        Reference amplitudes A_i (rad).

    Returns
    -------
    ndarray, shape (K,)
        The ratio (%).

    Examples
    --------
    >>> from udesmc.sim.metrics import ratio_percent
    >>> ratio_percent([[0.001, -0.004], [-0.002, 0.001]], [0.2, 0.2]).tolist()
    [1.0, 2.0]
    """
    e = np.asarray(error, dtype=float)
    A = np.asarray(amplitude, dtype=float)
    return 100.0 * np.max(np.abs(e), axis=0) / A


def rms(error) -> np.ndarray:
    """Root mean square over time, per column (same unit as `error`).

    Parameters
    ----------
    error : array_like, shape (n,) or (n, K)
        Samples in time along axis 0 (e.g. rad).

    Returns
    -------
    ndarray, shape (K,) (a scalar array for one column given as (n,))

    Examples
    --------
    >>> from udesmc.sim.metrics import rms
    >>> rms([[3.0], [-4.0]]).tolist()
    [3.5355339059327378]
    """
    e = np.asarray(error, dtype=float)
    return np.sqrt(np.mean(e * e, axis=0))


def total_variation(signal) -> np.ndarray:
    """Chattering measure: ``sum_k |u_{k+1} - u_k|`` per column (same unit as `signal`, e.g. N m).

    Parameters
    ----------
    signal : array_like, shape (n, K)
        Samples in time along axis 0 (e.g. torques, N m).

    Returns
    -------
    ndarray, shape (K,)

    Examples
    --------
    >>> from udesmc.sim.metrics import total_variation
    >>> total_variation([[0.0], [1.0], [-1.0]]).tolist()
    [3.0]
    """
    u = np.asarray(signal, dtype=float)
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0)


def saturation_fraction(tau_cmd, limit: float) -> np.ndarray:
    """Fraction of samples (0..1) in which ``|tau_cmd| > limit``, per joint.

    Parameters
    ----------
    tau_cmd : array_like, shape (n, K)
        Commanded (unsaturated) torques (N m).
    limit : float
        The actuator limit (N m).

    Returns
    -------
    ndarray, shape (K,)

    Examples
    --------
    >>> from udesmc.sim.metrics import saturation_fraction
    >>> saturation_fraction([[11.0, 1.0], [-3.0, -10.5]], 10.0).tolist()
    [0.5, 0.5]
    """
    u = np.asarray(tau_cmd, dtype=float)
    return np.mean(np.abs(u) > limit, axis=0)


def decay_rate(t, rate, *, floor: float = 1e-9):
    """Exponential decay rate sigma (1/s) of a signal that behaves as ``a exp(sigma t)``.

    Fits ``log|y|`` linearly in t (least squares), per column. Used on the
    error RATE after the references stop, which removes a constant offset of
    the error (a steady-state error) from the fit: if ``e = c + a exp(sigma t)``
    then ``e' = a sigma exp(sigma t)``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Times (s).
    rate : array_like, shape (n,) or (n, K)
        The signal, one column per joint (e.g. the error rate, rad/s).
    floor : float
        Samples with ``|y| <= floor`` are left out.

    Returns
    -------
    sigma : ndarray, shape (K,)
        NaN where fewer than 3 samples remain.
    fit_residual : ndarray, shape (K,)
        RMS residual of the fit of log|y| (0 for a pure exponential); a large
        value means the signal is not one decaying exponential (it oscillates
        or crosses zero).

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.sim.metrics import decay_rate
    >>> t = np.linspace(0.0, 2.0, 21)
    >>> s, r = decay_rate(t, np.exp(-0.5 * t)[:, None])
    >>> round(float(s[0]), 12), float(r[0]) < 1e-12
    (-0.5, True)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(rate, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    sig = np.full(y.shape[1], np.nan)
    res = np.full(y.shape[1], np.nan)
    for i in range(y.shape[1]):
        keep = np.abs(y[:, i]) > floor
        if keep.sum() < 3:
            continue
        tt, ly = t[keep], np.log(np.abs(y[keep, i]))
        A = np.vstack([tt, np.ones_like(tt)]).T
        coef, *_ = np.linalg.lstsq(A, ly, rcond=None)
        sig[i] = coef[0]
        res[i] = np.sqrt(np.mean((A @ coef - ly) ** 2))
    return sig, res


@dataclass(frozen=True)
class TrackingMetrics(ToDict):
    """Measures of one run, per joint unless stated.

    Attributes
    ----------
    ratio_percent : ndarray (K,)
        Table 5's ``100 max |e_i| / A_i`` (%).
    rms : ndarray (K,)
        RMS tracking error (rad).
    max_error : ndarray (K,)
        max |e| (rad).
    tv_tau : ndarray (K,)
        Total variation of the applied (saturated) controller torque (N m).
    saturation_fraction : ndarray (K,)
        Fraction of samples with |tau_cmd| > limit (0..1).
    base_attitude_max : float
        max |theta_0| of the base (rad).
    base_attitude_final : float
        theta_0 at the end (rad).
    momentum_drift : ndarray (3,)
        max over time of |p(t) - p(0)| for (p_x, p_y) (kg m/s) and L (kg m^2/s).
    """

    ratio_percent: np.ndarray
    rms: np.ndarray
    max_error: np.ndarray
    tv_tau: np.ndarray
    saturation_fraction: np.ndarray
    base_attitude_max: float
    base_attitude_final: float
    momentum_drift: np.ndarray

    def _dict_fields(self) -> dict:
        """Plain-data form: the fields, arrays as lists.

        Returns
        -------
        dict
            ``{field name: value}``.
        """
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


def tracking_metrics(error, amplitude, tau, tau_cmd, limit, base_attitude, momentum) -> TrackingMetrics:
    """All measures of :class:`TrackingMetrics` from the logged arrays.

    Parameters
    ----------
    error : array_like (n, K)
        Tracking errors theta - theta_d at the sample instants (rad).
    amplitude : array_like (K,)
        Reference amplitudes A_i (rad).
    tau : array_like (m, K)
        Applied (saturated) controller torques (N m).
    tau_cmd : array_like (m, K)
        Commanded torques (N m).
    limit : float
        Actuator limit (N m).
    base_attitude : array_like (n,)
        Base attitude theta_0 (rad).
    momentum : array_like (n, 3)
        Linear momentum (kg m/s, two entries) and angular momentum (kg m^2/s).

    Returns
    -------
    TrackingMetrics

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.sim.metrics import tracking_metrics
    >>> m = tracking_metrics(error=[[0.0], [0.02]], amplitude=[0.2], tau=[[1.0], [-1.0]],
    ...                      tau_cmd=[[1.0], [-12.0]], limit=10.0, base_attitude=[0.0, -0.01],
    ...                      momentum=np.zeros((2, 3)))
    >>> m.ratio_percent.tolist(), m.tv_tau.tolist(), m.saturation_fraction.tolist(), m.base_attitude_final
    ([10.0], [2.0], [0.5], -0.01)
    >>> sorted(m.to_dict())[:3]
    ['base_attitude_final', 'base_attitude_max', 'max_error']
    """
    e = np.asarray(error, dtype=float)
    th0 = np.asarray(base_attitude, dtype=float)
    p = np.asarray(momentum, dtype=float)
    return TrackingMetrics(
        ratio_percent=ratio_percent(e, amplitude), rms=rms(e), max_error=np.max(np.abs(e), axis=0),
        tv_tau=total_variation(tau), saturation_fraction=saturation_fraction(tau_cmd, limit),
        base_attitude_max=float(np.max(np.abs(th0))), base_attitude_final=float(th0[-1]),
        momentum_drift=np.max(np.abs(p - p[0]), axis=0))
