"""Limit cycles of a joint's loop as implemented with the torque saturation, by the describing function.

Each joint's loop is linear except for the actuator's saturation |tau| <= limit (the rest
as in the per-joint analysis: decoupled plant theta'' = r b tau, observer + UDE fed by the
observer's rate, the switching term linearised, k sgn(s) ~ eta0 s, references zero). Cut
at the saturation, the loop is

    tau_cmd = -L(s) u,   u = sat(tau_cmd),

with L the linear system from the saturated torque u (into the plant and, with the paper's
``estimator_torque = "saturated"``, into the estimator) to -tau_cmd. A sinusoid
tau_cmd = a sin(w t) is passed with gain N(a) (the saturation's describing function,
N = 1 for a <= limit, falling to 0 as a grows), so harmonic balance asks for

    1 + N(a) L(jw) = 0,   i.e.   L(jw) = -1/N(a) on (-inf, -1]:

a limit cycle of amplitude a (N m, of the commanded torque) at frequency w (rad/s) where
the Nyquist curve of L crosses the negative real axis left of -1. It is stable (an
attracting oscillation) when a slightly larger amplitude makes the loop with gain N(a)
decay and a slightly smaller one makes it grow: the closed-loop pole of 1 + N L near jw
crosses to the left half-plane as a grows. :func:`describing_function` uses
python-control's ``describing_function_response`` and ``saturation_nonlinearity``;
:func:`harmonic_balance` is an independent solve (scipy root finding on Im L(jw) = 0 and
the closed-form saturation describing function) that the tests compare with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.estimator import Estimator
from ..errors import DesignError
from ..util import PlotResult, ToDict
from .joint import LoopParameters, controller_system, plant_system

__all__ = ["saturation_loop", "saturation_gain", "inverse_saturation_gain", "harmonic_balance",
           "describing_function", "LimitCyclePrediction", "JointDescribingFunction", "DEFAULT_OMEGA"]

#: frequency grid of the Nyquist curves (rad/s)
DEFAULT_OMEGA = np.logspace(-1.0, 3.5, 300)


def saturation_loop(params: LoopParameters, j: int, r: float = 1.0, estimator_torque: str = "saturated"):
    """The linear part of joint `j`'s loop cut at the saturation, as python-control systems.

    Built by ``control.interconnect`` from the linear analysis's own blocks
    (:func:`~udesmc.linear.joint.plant_system` with gain r b,
    :meth:`udesmc.control.Estimator.linear_system`, :func:`~udesmc.linear.joint.controller_system`).

    Parameters
    ----------
    params : LoopParameters
        Typically with the switching term linearised.
    j : int
        Joint (0-based).
    r : float
        b_true / b_nominal of the plant (1: the controllers' own decoupled model).
    estimator_torque : {"saturated", "commanded"}
        Which torque the estimator takes (the scenario's ``controller.estimator_torque``).

    Returns
    -------
    L : control.StateSpace
        SISO, from the saturated torque u (N m) to -tau_cmd (N m).
    P : control.StateSpace
        SISO, from u (N m) to theta (rad) (the tracking error with the references zero).
    """
    import control as ct

    if estimator_torque not in ("saturated", "commanded"):
        raise DesignError(f"estimator_torque = {estimator_torque!r}: must be 'saturated' or 'commanded'")
    est = Estimator(params.b[j:j + 1], params.observer_gain()[j:j + 1], params.tf[j:j + 1])
    plant = plant_system(r * params.b[j], name="plant")
    estimator = est.linear_system(0, name="estimator")
    ctrl = controller_system(params, j, name="controller")
    zero_ref = ct.ss(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((3, 0)), np.zeros((3, 0)),
                     outputs=["ref_pos", "ref_vel", "ref_acc"], name="reference")
    conns = [["estimator.theta", "plant.theta"], ["controller.theta", "plant.theta"],
             ["controller.x_hat2", "estimator.x_hat2"], ["controller.d_hat", "estimator.d_hat"],
             ["controller.ref_pos", "reference.ref_pos"], ["controller.ref_vel", "reference.ref_vel"],
             ["controller.ref_acc", "reference.ref_acc"]]
    inputs = ["plant.tau"]
    if estimator_torque == "saturated":
        inputs.append("estimator.tau")
    else:
        conns.append(["estimator.tau", "controller.tau"])
    sysu = ct.interconnect([plant, estimator, ctrl, zero_ref], connections=conns, inplist=[inputs], inputs=["u"],
                           outlist=["controller.tau", "plant.theta"], outputs=["tau_cmd", "theta"],
                           check_unused=False, name=f"cut_joint{j + 1}")
    A, B, C, D = (np.asarray(m) for m in (sysu.A, sysu.B, sysu.C, sysu.D))
    L = ct.ss(A, B, -C[:1], -D[:1], inputs=["u"], outputs=["minus_tau_cmd"], name=f"L_joint{j + 1}")
    P = ct.ss(A, B, C[1:], D[1:], inputs=["u"], outputs=["theta"], name=f"P_joint{j + 1}")
    return L, P


def saturation_gain(a, limit: float) -> np.ndarray:
    """Describing function N(a) of the symmetric saturation at `limit` for input amplitude `a` (closed form).

        N = 1 (a <= limit),  N = (2/pi) (asin(l/a) + (l/a) sqrt(1 - (l/a)^2))  (a > limit).

    Parameters
    ----------
    a : array_like
        Amplitude of the sinusoidal input (N m), >= 0.
    limit : float
        Saturation limit l (N m), > 0.

    Returns
    -------
    ndarray
        N(a) (-), in (0, 1], the shape of `a`.

    Examples
    --------
    >>> from udesmc.linear.describing import saturation_gain
    >>> float(saturation_gain(5.0, 10.0)), round(float(saturation_gain(20.0, 10.0)), 6)
    (1.0, 0.608998)
    """
    a = np.asarray(a, dtype=float)
    x = np.clip(float(limit) / np.maximum(a, 1e-300), 0.0, 1.0)
    return np.where(a <= limit, 1.0, (2.0 / np.pi) * (np.arcsin(x) + x * np.sqrt(1.0 - x * x)))


def inverse_saturation_gain(n: float, limit: float) -> float:
    """The amplitude a > limit with N(a) = n, 0 < n < 1 (scipy ``brentq`` on :func:`saturation_gain`).

    Parameters
    ----------
    n : float
        Describing gain (-), 0 < n < 1.
    limit : float
        Saturation limit (N m).

    Returns
    -------
    float
        The amplitude a (N m), to about 1e-14 relative.

    Raises
    ------
    udesmc.errors.DesignError
        If `n` is not in (0, 1).
    """
    from scipy.optimize import brentq

    if not 0.0 < n < 1.0:
        raise DesignError(f"describing gain {n!r} must lie in (0, 1) for a saturated amplitude")
    hi = float(limit) * 2.0
    while saturation_gain(hi, limit) > n:
        hi *= 2.0
    return float(brentq(lambda a: float(saturation_gain(a, limit)) - n, float(limit), hi, xtol=1e-14 * hi,
                        rtol=1e-15, maxiter=200))


def _matrices(L) -> tuple:
    """(A, B, C, D) of a StateSpace, or the tuple itself."""
    return tuple(np.asarray(m, dtype=float) for m in ((L.A, L.B, L.C, L.D) if hasattr(L, "A") else L))


def _response(L, w):
    """L(jw) for a SISO StateSpace or (A, B, C, D), by solving (jw I - A) x = B (no python-control call)."""
    A, B, C, D = _matrices(L)
    n = A.shape[0]
    w = np.atleast_1d(np.asarray(w, dtype=float))
    M = 1j * w[:, None, None] * np.eye(n) - A
    x = np.linalg.solve(M, np.broadcast_to(B, (w.size, n, 1)))
    return (C @ x)[:, 0, 0] + D[0, 0]


def harmonic_balance(L, limit: float, omega=None) -> list[tuple[float, float]]:
    """Solutions (a N m, w rad/s) of 1 + N(a) L(jw) = 0 by root finding (independent of python-control).

    Sign changes of Im L(jw) on `omega` are refined by scipy ``brentq``; where Re L(jw) < -1 there,
    a follows from N(a) = -1 / Re L(jw) (:func:`inverse_saturation_gain`).

    Parameters
    ----------
    L : control.StateSpace or tuple
        The SISO loop cut at the saturation (:func:`saturation_loop`), or its (A, B, C, D).
    limit : float
        Saturation limit (N m).
    omega : array_like, optional
        Frequency grid searched for sign changes (rad/s); default :data:`DEFAULT_OMEGA`.

    Returns
    -------
    list of (float, float)
        (amplitude a of tau_cmd in N m, frequency w in rad/s) of each solution, by increasing w.
    """
    from scipy.optimize import brentq

    w = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    im = _response(L, w).imag
    out = []
    for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        wc = brentq(lambda x: float(_response(L, x)[0].imag), w[i], w[i + 1], xtol=1e-13 * w[i + 1], rtol=1e-15)
        re = float(_response(L, wc)[0].real)
        if re < -1.0:
            out.append((inverse_saturation_gain(-1.0 / re, limit), float(wc)))
    return out


@dataclass
class LimitCyclePrediction(ToDict):
    """One predicted limit cycle of a joint's loop.

    Attributes
    ----------
    amplitude : float
        a, amplitude of the commanded torque tau_cmd (N m).
    frequency : float
        w (rad/s).
    gain : float
        N(a), the saturation's describing function there (-).
    error_amplitude : float
        Amplitude of the tracking error it implies, N(a) a |P(jw)| (rad), the first harmonic.
    stable : bool
        Attracting (see the module notes): growth_below > 0 > growth_above.
    growth_below, growth_above : float
        Real parts (1/s) of the closed-loop pole near jw with the gain of amplitudes 1 % below
        and above a.
    """

    amplitude: float
    frequency: float
    gain: float
    error_amplitude: float
    stable: bool
    growth_below: float
    growth_above: float

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Every field by name.
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class JointDescribingFunction(ToDict):
    """The describing-function analysis of one joint's loop (see :func:`describing_function`).

    Attributes
    ----------
    joint : int
        Joint number, 1-based.
    law : str
        The controller (``"smc-ude"`` or ``"pd-ude"``).
    r : float
        b_true / b_nominal of the plant (-).
    limit : float
        Saturation limit (N m).
    predictions : list of LimitCyclePrediction
        Predicted limit cycles (empty: none predicted).
    linear_stable : bool
        The loop without saturation (N = 1) is asymptotically stable.
    linear_max_real : float
        Real part of its rightmost closed-loop eigenvalue (1/s).
    omega : ndarray (W,)
        Frequencies of the Nyquist curve (rad/s).
    nyquist : ndarray (W,) complex
        L(jw) on omega (-).
    amplitudes : ndarray (M,)
        Torque amplitudes of the locus (N m).
    locus : ndarray (M,)
        -1/N(a) on amplitudes (-).
    loop : tuple
        (A, B, C, D) of the L of :func:`saturation_loop`.
    """

    joint: int
    law: str
    r: float
    limit: float
    predictions: list
    linear_stable: bool
    linear_max_real: float
    omega: np.ndarray = field(repr=False)
    nyquist: np.ndarray = field(repr=False)
    amplitudes: np.ndarray = field(repr=False)
    locus: np.ndarray = field(repr=False)
    loop: object = field(default=None, repr=False)

    def response(self, w) -> np.ndarray:
        """L(jw) at frequencies `w`.

        Parameters
        ----------
        w : array_like
            Frequencies (rad/s).

        Returns
        -------
        ndarray complex
            L(jw) (-), one per frequency (1-D).
        """
        return _response(self.loop, w)

    @property
    def stable_cycle(self) -> LimitCyclePrediction | None:
        """The stable predicted limit cycle of largest amplitude, or None."""
        st = [p for p in self.predictions if p.stable]
        return max(st, key=lambda p: p.amplitude) if st else None

    def _dict_fields(self) -> dict:
        """Plain-data form, without the curves.

        Returns
        -------
        dict
            ``joint``, ``law``, ``r``, ``limit``, ``linear_stable``, ``linear_max_real`` and ``predictions``.
        """
        return {"joint": self.joint, "law": self.law, "r": self.r, "limit": self.limit,
                "linear_stable": self.linear_stable, "linear_max_real": self.linear_max_real,
                "predictions": [p.to_dict() for p in self.predictions]}

    def plot(self, ax=None):
        """Nyquist curve of L(jw) and the locus -1/N(a), predicted limit cycles marked.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default: a new figure with one axis.

        Returns
        -------
        udesmc.util.PlotResult
            The figure of the axes and that one axis (Re L against Im L, both -).
        """
        from matplotlib.figure import Figure

        fig = None
        if ax is None:
            fig = Figure(figsize=(6.4, 4.8))
            ax = fig.subplots()
        z = self.nyquist
        ax.plot(z.real, z.imag, lw=1.2, label="L(jw), w > 0")
        ax.plot(z.real, -z.imag, lw=0.8, ls=":", color="C0", label="L(jw), w < 0")
        ax.plot(self.locus.real, self.locus.imag, lw=2.5, color="C3", alpha=0.6,
                label=f"-1/N(a), a = {self.amplitudes[0]:.3g} to {self.amplitudes[-1]:.3g} N m")
        for p in self.predictions:
            ax.plot([-1.0 / p.gain], [0.0], "o", ms=8, mfc="C2" if p.stable else "none", mec="C2",
                    label=f"{'stable' if p.stable else 'unstable'} cycle: a = {p.amplitude:.3g} N m, "
                          f"w = {p.frequency:.3g} rad/s")
        lim = max([4.0] + [2.0 / p.gain for p in self.predictions])
        ax.set_xlim(-lim, 0.5 * lim)
        ax.set_ylim(-0.75 * lim, 0.75 * lim)
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.axvline(0.0, color="0.7", lw=0.6)
        ax.set_xlabel("Re L(jw) (-)")
        ax.set_ylabel("Im L(jw) (-)")
        ax.set_title(f"{self.law}, joint {self.joint}, r = {self.r:.3g}: describing function of |tau| <= "
                     f"{self.limit:g} N m", fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
        if fig is not None:
            fig.tight_layout()
        return PlotResult(ax.figure, [ax])


def _growth(L, gain: float, w: float) -> float:
    """Real part (1/s) of the eigenvalue of the loop 1 + gain L closest to jw."""
    A, B, C, D = _matrices(L)
    k = gain / (1.0 + gain * D[0, 0])
    eig = np.linalg.eigvals(A - k * B @ C)
    return float(eig[np.argmin(np.abs(eig - 1j * w))].real)


def _polish(L, limit: float, a: float, w: float) -> tuple[float, float]:
    """An intersection (a N m, w rad/s) of python-control's describing-function response solved to machine precision.

    python-control's refinement stops at its optimiser's tolerance (1e-11 relative here), where the growth rates
    either side of the cycle still move in their ninth digit; for the saturation N(a) is real, so the intersection
    is Im L(jw) = 0 (scipy ``brentq`` in a bracket around w, as :func:`harmonic_balance` solves it) and
    N(a) = -1 / Re L(jw). Returned unchanged where no sign change of Im L brackets w or Re L(jw) >= -1 there.
    """
    from scipy.optimize import brentq

    def im(x):
        return float(_response(L, x)[0].imag)

    for h in (1e-8, 1e-6, 1e-4, 1e-2):
        lo, hi = w * (1.0 - h), w * (1.0 + h)
        if im(lo) * im(hi) < 0.0:
            wc = float(brentq(im, lo, hi, xtol=1e-15 * w, rtol=1e-15))
            re = float(_response(L, wc)[0].real)
            return (inverse_saturation_gain(-1.0 / re, limit), wc) if re < -1.0 else (a, w)
    return a, w


def describing_function_response_local(ct, L, F, a, omega_bracket):
    """python-control's intersections on a fine grid around one coarse intersection (a N m, omega bracket)."""
    w = np.linspace(float(omega_bracket[0]), float(omega_bracket[-1]), 80)
    amps = a * np.linspace(0.8, 1.25, 91)
    amps = amps[amps > F.ub * (1 + 1e-9)]
    return ct.describing_function_response(L, F, amps, omega=w, refine=True).intersections or []


def describing_function(params: LoopParameters, j: int, limit: float, r: float = 1.0,
                        estimator_torque: str = "saturated", omega=None, amplitudes=None) -> JointDescribingFunction:
    """Predicted limit cycles of joint `j`'s loop with the torque saturation, python-control's describing function.

    Parameters
    ----------
    params : LoopParameters
    j : int
        Joint (0-based).
    limit : float
        Torque limit (N m).
    r : float
        b_true / b_nominal (1: the controllers' own decoupled model).
    estimator_torque : {"saturated", "commanded"}
    omega : array_like, optional
        Frequencies (rad/s), default :data:`DEFAULT_OMEGA`.
    amplitudes : array_like, optional
        Amplitudes (N m) of the -1/N(a) locus, default limit x [1.001, 1e4] on a log grid.

    Returns
    -------
    JointDescribingFunction

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config import load_gains
    >>> from udesmc.linear import LoopParameters
    >>> from udesmc.linear.describing import describing_function
    >>> p = LoopParameters.from_gains(load_gains().pd_ude, np.ones(6), linearise_switching=True)
    >>> describing_function(p, 0, 10.0).predictions      # its own model (r = 1): no limit cycle
    []
    >>> dfa = describing_function(p, 0, 10.0, r=15.0)
    >>> [(round(c.amplitude), round(c.frequency, 1), c.stable) for c in dfa.predictions]
    [(67, 58.5, True)]
    """
    import warnings

    import control as ct

    limit = float(limit)
    w = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    amps = (limit * np.logspace(np.log10(1.001), 4.0, 16) if amplitudes is None
            else np.asarray(amplitudes, dtype=float))
    L, P = saturation_loop(params, j, r, estimator_torque)
    F = ct.saturation_nonlinearity(limit)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        coarse = ct.describing_function_response(L, F, amps, omega=w, refine=True).intersections or []
        found = []
        for a, wc in coarse:
            # second pass on a fine local grid: python-control's first guess interpolates a linearly between
            # the coarse amplitudes, and its refinement (scipy minimize) stops at precision loss near there
            i = int(np.clip(np.searchsorted(w, wc), 2, w.size - 2))
            local = describing_function_response_local(ct, L, F, float(a), w[i - 2:i + 2])
            found += local if local else [(a, wc)]
    preds = []
    for a, wc in found:
        a, wc = _polish(L, limit, float(a), float(wc))
        n = float(saturation_gain(a, limit))
        below, above = _growth(L, float(saturation_gain(0.99 * a, limit)), wc), \
            _growth(L, float(saturation_gain(1.01 * a, limit)), wc)
        preds.append(LimitCyclePrediction(amplitude=a, frequency=wc, gain=n,
                                          error_amplitude=float(n * a * abs(_response(P, wc)[0])),
                                          stable=bool(above < 0.0 < below), growth_below=below, growth_above=above))
    preds.sort(key=lambda p: p.amplitude)
    lin = float(np.max(np.linalg.eigvals(np.asarray(L.A) - np.asarray(L.B) @ np.asarray(L.C)
                                         / (1.0 + float(np.asarray(L.D)[0, 0]))).real))
    law = params.law
    return JointDescribingFunction(joint=j + 1, law=law, r=float(r), limit=limit, predictions=preds,
                                   linear_stable=bool(lin < 0.0), linear_max_real=lin, omega=w,
                                   nyquist=_response(L, w), amplitudes=amps,
                                   locus=-1.0 / saturation_gain(amps, limit) + 0j, loop=_matrices(L))
