"""The UDE filter G_f = 1/(1 + t_f s) (Eq. 15), the estimation-error transfer 1 - G_f, and
the filter the loop actually realises.

With the true rate (Eq. 35) d_hat = G_f d and d_tilde = (1 - G_f) d. As implemented
(the UDE fed by the observer's rate, :mod:`udesmc.control.estimator`) the transfer
from d to d_hat is

    G_impl(s) = (beta2 / t_f) / (s^3 + beta1 s^2 + beta2 s + beta2 / t_f),

still 1 at s = 0 (constant disturbances are removed), but third order, with the
lightly damped pair of the cubic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control._checks import positive_scalar
from ..util import PlotResult, ToDict

__all__ = ["ude_filter", "estimation_error_filter", "implemented_filter", "FilterResponse", "filter_response",
           "bandwidth"]


def ude_filter(tf: float):
    """G_f(s) = 1 / (1 + t_f s), Eq. (15), as a ``control.TransferFunction`` (input d, output d_hat).

    Parameters
    ----------
    tf : float
        UDE filter time constant t_f (s), > 0.

    Returns
    -------
    control.TransferFunction
        Named ``G_f``, input ``d``, output ``d_hat`` (both rad/s^2).

    Raises
    ------
    udesmc.errors.DesignError
        If `tf` is not finite and > 0.
    """
    import control as ct

    tf = positive_scalar(tf, "tf")
    return ct.tf([1.0], [tf, 1.0], inputs="d", outputs="d_hat", name="G_f")


def estimation_error_filter(tf: float):
    """1 - G_f(s) = t_f s / (1 + t_f s): d -> d_tilde with the true rate (Eq. 35-36).

    Parameters
    ----------
    tf : float
        UDE filter time constant t_f (s), > 0.

    Returns
    -------
    control.TransferFunction
        Named ``one_minus_G_f``, input ``d``, output ``d_tilde`` (both rad/s^2).

    Raises
    ------
    udesmc.errors.DesignError
        If `tf` is not finite and > 0.
    """
    import control as ct

    tf = positive_scalar(tf, "tf")
    return ct.tf([tf, 0.0], [tf, 1.0], inputs="d", outputs="d_tilde", name="one_minus_G_f")


def implemented_filter(beta1: float, beta2: float, tf: float):
    """d -> d_hat as implemented: (beta2/t_f) / (s^3 + beta1 s^2 + beta2 s + beta2/t_f).

    The UDE of Eq. (18) fed by the observer of Eq. (29) instead of the true rate.

    Parameters
    ----------
    beta1, beta2 : float
        Observer gain L = [beta1, beta2] (1/s, 1/s^2), Eq. (29).
    tf : float
        UDE filter time constant t_f (s), > 0.

    Returns
    -------
    control.TransferFunction
        Named ``G_impl``, input ``d``, output ``d_hat``; unit DC gain.

    Raises
    ------
    udesmc.errors.DesignError
        If `tf` is not finite and > 0.
    """
    import control as ct

    tf = positive_scalar(tf, "tf")
    return ct.tf([beta2 / tf], [1.0, beta1, beta2, beta2 / tf], inputs="d", outputs="d_hat", name="G_impl")


def _eval(num, den, w):
    s = 1j * np.asarray(w)
    return np.polyval(num, s) / np.polyval(den, s)


def bandwidth(num, den, w_max: float = 1e6) -> float:
    """-3 dB frequency (rad/s) of a low-pass with unit DC gain: first w where |G(jw)| = 1/sqrt(2).

    Found by bisection on a log grid (the magnitude need not be monotonic).

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator coefficients in s, highest power first (``numpy.polyval`` order).
    w_max : float
        Highest frequency searched (rad/s).

    Returns
    -------
    float
        The first -3 dB crossing (rad/s), refined to about 1e-12 relative; inf if the magnitude
        stays above 1/sqrt(2) up to `w_max`.
    """
    w = np.logspace(-4, np.log10(w_max), 4001)
    mag = np.abs(_eval(num, den, w))
    below = np.flatnonzero(mag < 1 / np.sqrt(2))
    if below.size == 0:
        return float("inf")
    k = below[0]
    lo, hi = w[max(k - 1, 0)], w[k]
    for _ in range(80):
        mid = np.sqrt(lo * hi)
        if abs(_eval(num, den, mid)) < 1 / np.sqrt(2):
            hi = mid
        else:
            lo = mid
    return float(np.sqrt(lo * hi))


@dataclass
class FilterResponse(ToDict):
    """Frequency responses of G_f and 1 - G_f (and, given the observer gain, of G_impl and 1 - G_impl).

    Attributes
    ----------
    tf : float
        UDE filter time constant t_f (s).
    frequency : ndarray (F,)
        Frequencies of the responses (rad/s).
    magnitude, phase : dict
        ``{filter name: ndarray (F,)}``: absolute value (-) and phase (rad); names ``"G_f"``,
        ``"1 - G_f"`` and, with an observer gain, ``"G_impl"``, ``"1 - G_impl"``.
    bandwidth : dict
        ``{name: -3 dB frequency (rad/s)}`` of the low-pass filters (G_f: 1/t_f).
    ref_frequency : float
        Frequency of the references (rad/s).
    attenuation : dict
        ``{name: |1 - G(j ref_frequency)|}``, the fraction of a disturbance at the reference
        frequency left in d_tilde.
    title : str
        Title of :meth:`plot` (default: one naming t_f).
    """

    tf: float
    frequency: np.ndarray
    magnitude: dict
    phase: dict
    bandwidth: dict
    ref_frequency: float
    attenuation: dict
    title: str = ""

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready), without the response arrays.

        Returns
        -------
        dict
            ``tf`` (s), ``bandwidth`` (rad/s per filter), ``ref_frequency`` (rad/s), ``attenuation`` (-).
        """
        return {"tf": self.tf, "bandwidth": self.bandwidth, "ref_frequency": self.ref_frequency,
                "attenuation": self.attenuation}

    def plot(self):
        """Bode magnitude and phase of each filter.

        Returns
        -------
        udesmc.util.PlotResult
            ``axes[0]``: magnitude (dB), ``axes[1]``: phase (deg), against frequency (rad/s),
            one line per filter, the reference frequency dotted.
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 6))
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
        for name in self.magnitude:
            line, = ax_m.semilogx(self.frequency, 20 * np.log10(np.maximum(self.magnitude[name], 1e-300)),
                                  label=name)
            ax_p.semilogx(self.frequency, np.degrees(self.phase[name]), color=line.get_color())
        ax_m.axvline(self.ref_frequency, color="0.5", ls=":", label="reference frequency")
        ax_p.axvline(self.ref_frequency, color="0.5", ls=":")
        ax_m.axhline(-3.0, color="0.7", lw=0.8)
        ax_m.set_ylim(-80, 15)
        ax_m.set_ylabel("magnitude (dB)")
        ax_p.set_ylabel("phase (deg)")
        ax_p.set_xlabel("frequency (rad/s)")
        ax_m.legend(fontsize=8)
        ax_m.set_title(self.title or f"UDE filter, t_f = {self.tf:g} s")
        fig.tight_layout()
        return PlotResult(fig, [ax_m, ax_p])


def filter_response(tf: float, observer_gain=None, ref_frequency: float = 0.4 * np.pi,
                    frequency=None, title: str = "") -> FilterResponse:
    """Frequency responses of G_f, 1 - G_f (Eq. 15, 35) and, with `observer_gain`, of the filter as implemented.

    Parameters
    ----------
    tf : float
        t_f (s).
    observer_gain : (beta1, beta2), optional
        Observer gain (1/s, 1/s^2); with it the implemented filter G_impl and 1 - G_impl are added.
    ref_frequency : float
        Frequency (rad/s) of the references (the paper's w = 0.4 pi rad/s).
    frequency : array_like, optional
        Frequencies (rad/s); default 1e-2 .. 1e4 rad/s.
    title : str
        Title of the plot (default: one naming t_f).

    Returns
    -------
    FilterResponse

    Raises
    ------
    udesmc.errors.DesignError
        If `tf` is not finite and > 0.

    Examples
    --------
    >>> from udesmc.linear.filter import filter_response
    >>> r = filter_response(0.05)
    >>> round(r.bandwidth["G_f"], 6)          # 1 / t_f
    20.0
    >>> round(r.attenuation["1 - G_f"], 6)    # |j w t_f / (1 + j w t_f)| at w = 0.4 pi
    0.062708
    """
    tf = positive_scalar(tf, "tf")
    w = np.logspace(-2, 4, 600) if frequency is None else np.asarray(frequency, dtype=float)
    tfs = {"G_f": ([1.0], [tf, 1.0]), "1 - G_f": ([tf, 0.0], [tf, 1.0])}
    if observer_gain is not None:
        b1, b2 = (float(x) for x in observer_gain)
        den = [1.0, b1, b2, b2 / tf]
        tfs["G_impl"] = ([b2 / tf], den)
        tfs["1 - G_impl"] = ([1.0, b1, b2, 0.0], den)
    mag, ph, bw, att = {}, {}, {}, {}
    for name, (num, den) in tfs.items():
        g = _eval(num, den, w)
        mag[name], ph[name] = np.abs(g), np.unwrap(np.angle(g))
        if not name.startswith("1 - "):
            bw[name] = bandwidth(num, den)
        else:
            att[name] = float(abs(_eval(num, den, ref_frequency)))
    return FilterResponse(tf, w, mag, ph, bw, float(ref_frequency), att, title)
