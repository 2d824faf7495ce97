"""Robustness of the loop as implemented: input-gain mismatch, sampling, and the coupled robot.

The UDE absorbs a mismatch r = b_true / b_nominal into d, which then depends on tau;
every loop below is the composer's, :func:`udesmc.linear.loop.implemented_loop`, here per
joint with the plant's gain r b. Its characteristic polynomial is affine in r (r scales one row):
p(s; r) = p0(s) + r p1(s), so the r at which a root crosses the imaginary axis are found
exactly (:func:`stable_r_range`): s = 0 gives p0(0) + r p1(0) = 0, s = j w needs
Re/Im parts that vanish together, a polynomial in w^2 whose real roots give the candidates.

The analysis uses the switching term linearised about the sliding surface
(k sgn(s) ~ eta0 s, ``LoopParameters(..., linearise_switching=True)``); with the printed
K = [0, lam/b] the loop has an eigenvalue at 0 for every r (marginal at best).

Sampling: the controller runs at T_s with the estimator discretised exactly (ZOH, the
same matrices the simulation uses, :func:`udesmc.control.estimator.discretise_matrices`) and the
torque held over the sample; the plant is discretised exactly with ZOH. With
``hold="foh"`` (beyond the paper) the estimator takes theta linear between samples: its
update to k + 1 uses theta_{k+1} = the plant's angle at k + 1 (a current estimator).

Coupled nominal model (beyond the paper): with tau = H0 a and unit per-joint gains the
loops see the input matrix H*(q)^-1 H0 (:func:`effective_input_matrices`); every function
below that takes an input matrix takes that product, with ``LoopParameters.b`` = 1.

Coupled check: the six joints' loops with the true free-floating input matrix
H*(q)^-1 in place of diag(r b), frozen at configurations along the reference (the
velocity-dependent terms, small at the paper's 0.08 rad/s, are left out). When the joints share
their realisation (every design of :mod:`udesmc.linear.search`) its eigenvalues and responses are
those of the per-joint loops at r = eig(H*^-1 T) (:func:`coupled_eigenvalues`, :func:`modal_tracking`),
a few hundred 5 x 5 problems instead of 30 x 30 ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control._checks import positive_scalar
from ..control._spectra import charpoly
from ..errors import DesignError
from ..util import PlotResult, ToDict
from ._threads import single_blas_thread, small_matrix_work
from .joint import LoopParameters
from .loop import Realisation, compose, gain_modes, realisation

__all__ = ["stable_r_range", "MismatchSweep", "mismatch_sweep", "sampled_r_range",
           "max_stable_sample_time", "InputGainSpread", "input_gain_spread", "CoupledLoop", "coupled_loop",
           "coupled_margins", "coupled_eigenvalues", "modal_margins", "modal_tracking", "reference_phasors", "tracking_error_amplitude", "effective_input_matrices",
           "effective_gain_range", "loop_parameters_of"]


def loop_parameters_of(kp, kv, beta1, beta2, tf) -> LoopParameters:
    """LoopParameters of the designs (kp, kv, beta1, beta2, tf) broadcast and flattened to (N,), b = 1
    (b cancels in the loop as implemented), for the composer (:mod:`udesmc.linear.loop`).

    Parameters
    ----------
    kp : array_like
        Feedback on the angle error (1/s^2).
    kv : array_like
        Feedback on the rate error (1/s).
    beta1, beta2 : array_like
        Observer gain L (1/s, 1/s^2), Eq. (29).
    tf : array_like
        UDE time constant t_f (s).
        The five broadcast against each other.

    Returns
    -------
    LoopParameters
        N = size of the broadcast shape "joints", lam = kv, eta0 = D = 0.
    """
    kp, kv, beta1, beta2, tf = (np.ravel(x).astype(float) for x in
                                np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (kp, kv, beta1, beta2, tf))))
    one = np.ones(kp.shape)
    return LoopParameters(b=one, kp=kp, kv=kv, beta1=beta1, beta2=beta2, tf=tf, lam=kv, eta0=0 * one, D=0 * one)


def _poly_r(kp, kv, beta1, beta2, tf):
    """p0, p1 (..., 6): det(sI - A(r)) = p0 + r p1 for the loop as implemented, and its eigenvalues at r = 1."""
    shape = np.broadcast_shapes(*(np.shape(x) for x in (kp, kv, beta1, beta2, tf)))
    real = realisation(loop_parameters_of(kp, kv, beta1, beta2, tf))
    A0, A1 = compose(real, r=0.0).A, compose(real, r=1.0).A
    c0, c1 = charpoly(A0), charpoly(A1)
    eig1 = np.linalg.eigvals(A1)
    n = A1.shape[-1]
    return c0.reshape(shape + (n + 1,)), (c1 - c0).reshape(shape + (n + 1,)), eig1.reshape(shape + (n,))


def _even_odd(p):
    """For p (..., n+1) highest first: p(jw) = A(w) + j B(w); returns coefficient arrays in w, highest first."""
    n = p.shape[-1] - 1
    powers = np.arange(n, -1, -1)
    jpow = (1j) ** powers                                   # (j w)^k = j^k w^k
    coeff = p * jpow
    return coeff.real, coeff.imag                          # A(w) and B(w) coefficients on w^k


def _batched_real_positive_roots(coeffs):
    """Real positive roots of polynomials (..., m+1) highest first, via batched companion eigenvalues.

    Returns an array (..., m) with NaN where a root is not real and positive.
    """
    c = np.asarray(coeffs, dtype=float)
    shape, m = c.shape[:-1], c.shape[-1] - 1
    c = c.reshape(-1, m + 1)
    out = np.full((c.shape[0], m), np.nan)
    if m == 0:
        return out.reshape(shape + (0,))
    scale = np.max(np.abs(c), axis=-1, keepdims=True)
    cn = c / np.where(scale == 0, 1.0, scale)
    ok = np.abs(cn[:, 0]) > 1e-13
    comp = np.zeros((c.shape[0], m, m))
    comp[:, 0, :] = -cn[:, 1:] / np.where(ok, cn[:, 0], 1.0)[:, None]
    idx = np.arange(m - 1)
    comp[:, idx + 1, idx] = 1.0
    roots = np.linalg.eigvals(comp)
    good = ok[:, None] & (np.abs(roots.imag) <= 1e-7 * (1 + np.abs(roots.real))) & (roots.real > 0)
    out[:] = np.where(good, roots.real, np.nan)
    for i in np.flatnonzero(~ok):             # a vanishing leading coefficient: numpy.roots drops it
        r = np.roots(c[i])
        r = r[(np.abs(r.imag) <= 1e-7 * (1 + np.abs(r.real))) & (r.real > 0)].real
        out[i] = np.nan
        out[i, :r.size] = r
    return out.reshape(shape + (m,))


@small_matrix_work
def stable_r_range(kp, kv, beta1, beta2, tf):
    """Exact continuous-time range (r_min, r_max) of r = b_true / b_nominal around r = 1 with a stable loop.

    Vectorised: arguments broadcast, results have their shape. NaN when the loop is not
    asymptotically stable at r = 1; r_min may be 0 and r_max inf.

    Parameters
    ----------
    kp : array_like
        Feedback on the angle error (1/s^2).
    kv : array_like
        Feedback on the rate error (1/s).
    beta1, beta2 : array_like
        Observer gain L (1/s, 1/s^2), Eq. (29).
    tf : array_like
        UDE time constant t_f (s).

    Returns
    -------
    r_min, r_max : ndarray
        The ends of the stable interval of r (-), the broadcast shape of the inputs.

    Examples
    --------
    >>> from udesmc.linear.robustness import stable_r_range
    >>> lo, hi = stable_r_range(0.7, 7.1, 135.0, 4050.0, 0.05)
    >>> round(float(lo), 6), round(float(hi), 4)
    (0.005257, 5.5174)
    """
    kp, kv, beta1, beta2, tf = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (kp, kv, beta1, beta2, tf)))
    p0, p1, eig1 = _poly_r(kp, kv, beta1, beta2, tf)
    a0, b0 = _even_odd(p0)
    a1, b1 = _even_odd(p1)
    # cross(w) = A0 B1 - A1 B0 (polynomial in w, odd): its positive roots are the candidate frequencies
    conv = lambda x, y: _batched_convolve(x, y)
    cross = conv(a0, b1) - conv(a1, b0)                       # degree 2n, highest first
    w = _batched_real_positive_roots(_trim_leading(cross))
    with np.errstate(divide="ignore", invalid="ignore"):
        aw0 = _polyval(a0, w)
        aw1 = _polyval(a1, w)
        bw0 = _polyval(b0, w)
        bw1 = _polyval(b1, w)
        use_a = np.abs(aw1) >= np.abs(bw1)
        r_w = np.where(use_a, -aw0 / aw1, -bw0 / bw1)
        r_0 = -p0[..., -1] / p1[..., -1]
    cands = np.concatenate([r_w, r_0[..., None]], axis=-1)
    cands = np.where(np.isfinite(cands) & (cands > 0), cands, np.nan)
    below = np.where(cands < 1.0, cands, -np.inf)
    above = np.where(cands > 1.0, cands, np.inf)
    lo = np.nanmax(np.where(np.isnan(below), -np.inf, below), axis=-1)
    hi = np.nanmin(np.where(np.isnan(above), np.inf, above), axis=-1)
    lo = np.where(np.isfinite(lo), lo, 0.0)
    stable1 = np.max(eig1.real, axis=-1) < -1e-9 * np.max(np.abs(eig1), axis=-1)   # a zero eigenvalue is not stable
    return np.where(stable1, lo, np.nan), np.where(stable1, hi, np.nan)


def _trim_leading(c):
    """Drop leading columns that are zero in every row (keeps the batch rectangular)."""
    c = np.asarray(c)
    tol = 1e-12 * np.max(np.abs(c), axis=-1, keepdims=True)
    nz = np.any(np.abs(c) > tol, axis=tuple(range(c.ndim - 1)))
    first = int(np.argmax(nz)) if nz.any() else c.shape[-1] - 1
    return c[..., first:]


def _batched_convolve(x, y):
    n, m = x.shape[-1], y.shape[-1]
    out = np.zeros(np.broadcast_shapes(x.shape[:-1], y.shape[:-1]) + (n + m - 1,))
    for i in range(n):
        out[..., i:i + m] += x[..., i:i + 1] * y
    return out


def _polyval(c, w):
    out = np.zeros(np.broadcast_shapes(c.shape[:-1] + (1,), w.shape))
    for k in range(c.shape[-1]):
        out = out * w + c[..., k:k + 1]
    return out


@dataclass
class MismatchSweep(ToDict):
    """Closed-loop eigenvalues of each joint against r = b_true / b_nominal.

    Attributes
    ----------
    r : ndarray (n_r,)
        The ratios b_true / b_nominal swept (-).
    eigenvalues : ndarray (K, n_r, 5) complex
        Continuous-time eigenvalues of each joint's loop (1/s).
    max_real : ndarray (K, n_r)
        Their largest real part (1/s).
    r_range : ndarray (K, 2)
        Exact continuous-time stable range (:func:`stable_r_range`).
    sample_time : float or None
        T_s (s) of the sampled loop, None without one.
    spectral_radius : ndarray (K, n_r) or None
        Spectral radius of the sampled loop (when sample_time is given).
    r_range_sampled : ndarray (K, 2) or None
        Stable range of the sampled loop (when sample_time is given).
    marks : dict
        ``{label: (K, 2) r intervals}`` to shade in :meth:`plot` (e.g. the spread along the trajectory).
    """

    r: np.ndarray
    eigenvalues: np.ndarray
    max_real: np.ndarray
    r_range: np.ndarray
    sample_time: float | None = None
    spectral_radius: np.ndarray | None = None
    r_range_sampled: np.ndarray | None = None
    marks: dict = field(default_factory=dict)

    def _dict_fields(self) -> dict:
        """Plain-data form, without the swept arrays.

        Returns
        -------
        dict
            ``r_range``, ``sample_time`` (s), ``r_range_sampled`` when sampled, and ``marks``.
        """
        d = {"r_range": self.r_range, "sample_time": self.sample_time}
        if self.r_range_sampled is not None:
            d["r_range_sampled"] = self.r_range_sampled
        d["marks"] = self.marks
        return d

    def plot(self):
        """Largest real part of the eigenvalues (and sampled spectral radius) against r.

        Returns
        -------
        udesmc.util.PlotResult
            ``axes[0]``: the largest real part (1/s) per joint against r, the stable ranges in
            :attr:`marks` shaded; ``axes[1]`` (when the sweep was sampled): the spectral radius
            of the sampled loop minus one.
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.5, 4.5 if self.spectral_radius is None else 7))
        n_ax = 1 if self.spectral_radius is None else 2
        axes = fig.subplots(n_ax, 1, sharex=True, squeeze=False)[:, 0]
        hatches = ("", "//", "..")
        for k in range(self.max_real.shape[0]):
            line, = axes[0].semilogx(self.r, self.max_real[k], label=f"joint {k + 1}")
            for n, (label, iv) in enumerate(self.marks.items()):
                axes[0].axvspan(iv[k][0], iv[k][1], color=line.get_color(), alpha=0.15, hatch=hatches[n % 3],
                                label=label if k == 0 else None)
            if n_ax == 2:
                axes[1].semilogx(self.r, self.spectral_radius[k] - 1.0, color=line.get_color())
        axes[0].axhline(0.0, color="k", lw=0.8)
        axes[0].set_yscale("symlog", linthresh=0.1)
        axes[0].set_ylabel("largest real part (1/s)")
        axes[0].set_title("Loop as implemented against r = b_true / b_nominal")
        if n_ax == 2:
            axes[1].axhline(0.0, color="k", lw=0.8)
            axes[1].set_yscale("symlog", linthresh=1e-4)
            axes[1].set_ylabel(f"spectral radius - 1, T_s = {self.sample_time * 1e3:g} ms")
        axes[-1].set_xlabel("r = b_true / b_nominal (-)")
        axes[0].legend(fontsize=7, ncol=3)
        fig.tight_layout()
        return PlotResult(fig, axes)


def _radius(A) -> np.ndarray:
    return np.max(np.abs(np.linalg.eigvals(A)), axis=-1)


def _affine_in_r(real: Realisation, sample_time, hold: str = "zoh"):
    """r -> the per-joint loops at r (..., K, n, n): the composed loop is affine in r (r scales the plant's
    input), so two compositions serve every r of a sweep or a bisection."""
    A0 = compose(real, r=0.0, sample_time=sample_time, hold=hold).A
    dA = compose(real, r=1.0, sample_time=sample_time, hold=hold).A - A0
    return lambda r: A0 + np.asarray(r, dtype=float)[..., None, None, None] * dA


def _refine(fun, lo: float, hi: float, points: int = 64, rounds: int = 8) -> float:
    """Boundary between fun(lo) True and fun(hi) False on a log scale (the last True point found), `points`
    evaluations per round in one batch (`fun` takes an array); 8 rounds of 64 narrow the bracket by
    65^8 > 2^48, as 48 bisections would."""
    for _ in range(rounds):
        x = np.geomspace(lo, hi, points + 2)
        ok = np.asarray(fun(x[1:-1]), dtype=bool)
        k = int(np.argmin(ok)) if not ok.all() else points      # first False among the interior points
        lo, hi = x[k], x[k + 1]
    return float(lo)


@small_matrix_work
def sampled_r_range(params: LoopParameters, j: int, sample_time: float, r_grid=None) -> tuple[float, float]:
    """Range of r around 1 with a stable sampled loop (spectral radius < 1), grid then bisection.

    The loop of joint `j` is the composer's (:func:`udesmc.linear.loop.implemented_loop`) sampled at
    `sample_time` (s) with the ZOH estimator. Returns (nan, nan) if the sampled loop is unstable at r = 1.

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters.
    j : int
        Joint index, 0-based.
    sample_time : float
        T_s (s), > 0.
    r_grid : array_like, optional
        Ratios searched before the bisection (default: 1201 points from 1e-3 to 1e3).

    Returns
    -------
    r_min, r_max : float
        The stable interval of r around 1 (r_min may be 0, r_max inf).

    Raises
    ------
    udesmc.errors.DesignError
        If `sample_time` is not finite and > 0.
    """
    grid = np.logspace(-3, 3, 1201) if r_grid is None else np.asarray(r_grid, dtype=float)
    loop_at = _affine_in_r(realisation(params).take([j]), positive_scalar(sample_time, "sample_time"))
    stable = lambda r: _radius(loop_at(r))[..., 0] < 1  # noqa: E731
    if not stable(np.array([1.0]))[0]:
        return float("nan"), float("nan")
    ok = stable(grid)
    below = np.flatnonzero(~ok & (grid < 1))
    above = np.flatnonzero(~ok & (grid > 1))
    # between the last unstable grid point below 1 (first above 1) and r = 1 every grid point is stable
    lo = 0.0 if below.size == 0 else _refine(lambda r: ~stable(r), grid[below[-1]], grid[below[-1] + 1])
    hi = float("inf") if above.size == 0 else _refine(stable, grid[above[0] - 1], grid[above[0]])
    return float(lo), float(hi)


@small_matrix_work
def max_stable_sample_time(params: LoopParameters, j: int, r: float = 1.0, t_max: float = 1.0) -> float:
    """Largest T_s (s) below which the sampled loop of joint `j` is stable for every smaller T_s on a log grid.

    The grid (121 points from 1e-5 s) is composed in batches of 16 up to its first unstable T_s, which
    is refined in 16 rounds of 8 sample times (9^16 > 2^48: the precision of 48 bisections).

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters.
    j : int
        Joint index, 0-based.
    r : float
        b_true / b_nominal of the plant.
    t_max : float
        Largest T_s searched (s); returned when every grid point is stable.

    Returns
    -------
    float
        The largest stable T_s (s).

    Raises
    ------
    udesmc.errors.DesignError
        If the loop is unstable even at the grid's smallest T_s (1e-5 s).
    """
    real = realisation(params).take([j])
    stable = lambda ts: _radius(compose(real, r=r, sample_time=np.atleast_1d(ts)[:, None]).A)[:, 0] < 1  # noqa: E731
    grid = np.logspace(-5, np.log10(t_max), 121)
    if not stable(grid[:1])[0]:
        raise DesignError(f"joint {j + 1}: the sampled loop is unstable even at T_s = {grid[0]:g} s")
    for start in range(1, grid.size, 16):                 # the grid in batches, up to its first unstable T_s
        bad = np.flatnonzero(~stable(grid[start:start + 16]))
        if bad.size:
            k = start + int(bad[0])
            return _refine(stable, grid[k - 1], grid[k], points=8, rounds=16)
    return float(grid[-1])


@small_matrix_work
def mismatch_sweep(params: LoopParameters, r=None, sample_time: float | None = None, marks=None) -> MismatchSweep:
    """Eigenvalues of every joint's loop against r (continuous, and sampled when `sample_time` is given).

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters (K joints).
    r : array_like, optional
        Ratios b_true / b_nominal (default: 241 points from 0.01 to 10^1.5).
    sample_time : float, optional
        T_s (s); with it the sampled loop's spectral radius and stable range are added.
    marks : dict, optional
        ``{label: (K, 2) r intervals}`` to shade in the plot.

    Returns
    -------
    MismatchSweep
    """
    r = np.logspace(-2, 1.5, 241) if r is None else np.asarray(r, dtype=float)
    K = params.n_joints
    real = realisation(params)
    eig = np.moveaxis(np.linalg.eigvals(_affine_in_r(real, None)(r)), 0, 1)        # (K, n_r, n)
    rng = np.empty((K, 2))
    lo, hi = stable_r_range(params.kp, params.kv, params.beta1, params.beta2, params.tf)
    rng[:, 0], rng[:, 1] = lo, hi
    out = MismatchSweep(r=r, eigenvalues=eig, max_real=eig.real.max(axis=-1), r_range=rng,
                        marks=dict(marks or {}))
    if sample_time is not None:
        out.sample_time = positive_scalar(sample_time, "sample_time")
        out.spectral_radius = _radius(_affine_in_r(real, out.sample_time)(r)).T
        out.r_range_sampled = np.array([sampled_r_range(params, j, sample_time) for j in range(K)])
    return out


@dataclass
class InputGainSpread(ToDict):
    """r_i(t) = (H*(q(t))^-1)_ii / b_i along the reference for one choice of nominal b.

    Attributes
    ----------
    method : str
        Where b came from (``"paper"`` or ``"free_floating"``; free text).
    time : ndarray (T,)
        Time along the reference (s).
    r : ndarray (T, K)
        The ratio true / nominal input gain of each joint (-).
    b : ndarray (K,)
        The nominal input gains (1/(kg m^2)).
    r_min, r_max : ndarray (K,)
        Smallest and largest r of each joint along the reference.
    """

    method: str
    time: np.ndarray
    r: np.ndarray
    b: np.ndarray

    @property
    def r_min(self) -> np.ndarray:
        return self.r.min(axis=0)

    @property
    def r_max(self) -> np.ndarray:
        return self.r.max(axis=0)

    def _dict_fields(self) -> dict:
        """Plain-data form, without the time series.

        Returns
        -------
        dict
            ``method``, ``b``, ``r_min``, ``r_max``.
        """
        return {"method": self.method, "b": self.b, "r_min": self.r_min, "r_max": self.r_max}


def input_gain_spread(true_robot, b, joint_angles, time=None, method: str = "") -> InputGainSpread:
    """The true input gain of each joint, (H*^-1)_ii of `true_robot`, over the nominal b (K,), along `joint_angles` (T, K).

    Parameters
    ----------
    true_robot : udesmc.model.SpaceRobot
        The true plant (its generalized inertia H* at each configuration).
    b : array_like (K,)
        Nominal input gains (1/(kg m^2)).
    joint_angles : array_like (T, K)
        Joint angles along the reference (rad); the base attitude follows from zero momentum.
    time : array_like (T,), optional
        The times of the rows (s); default 0, 1, 2, ...
    method : str
        Label of where `b` came from.

    Returns
    -------
    InputGainSpread
    """
    from ..model.nominal import joint_trajectory_configurations

    q = joint_trajectory_configurations(true_robot, joint_angles)
    Minv = np.linalg.inv(true_robot.generalized_inertia(q))
    r = np.diagonal(Minv, axis1=-2, axis2=-1) / np.asarray(b)[None, :]
    t = np.arange(r.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return InputGainSpread(method, t, r, np.asarray(b, dtype=float))


@dataclass
class CoupledLoop(ToDict):
    """Eigenvalues of the coupled K-joint loop at configurations along the reference.

    Parameters
    ----------
    time : ndarray (T,)
        Times of the configurations along the reference (s).
    eigenvalues : ndarray (T, 5K) complex
        Eigenvalues of the coupled loop at each configuration (1/s).
    label : str
        Which design and nominal b this is, for plots and reports.

    Attributes
    ----------
    max_real : ndarray (T,)
        Largest real part at each configuration (1/s).
    worst : float
        max(max_real) (1/s).
    stable : bool
        worst < 0.
    """

    time: np.ndarray
    eigenvalues: np.ndarray
    label: str = ""

    @property
    def max_real(self) -> np.ndarray:
        return self.eigenvalues.real.max(axis=-1)

    @property
    def worst(self) -> float:
        return float(self.max_real.max())

    @property
    def stable(self) -> bool:
        return self.worst < 0

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            ``label``, ``max_real_part`` (the worst, 1/s) and ``stable``.
        """
        return {"label": self.label, "max_real_part": self.worst, "stable": self.stable}

    def plot(self):
        """Largest real part of the coupled loop's eigenvalues along the reference.

        Returns
        -------
        udesmc.util.PlotResult
            One axis: :attr:`max_real` (1/s) against :attr:`time` (s), zero marked.
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 3.8))
        ax = fig.subplots()
        ax.plot(self.time, self.max_real)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("time along the reference (s)")
        ax.set_ylabel("largest real part (1/s)")
        ax.set_title(f"Coupled loop with H*(q)^-1 of the true robot{': ' + self.label if self.label else ''}")
        fig.tight_layout()
        return PlotResult(fig)


def _modes(real: Realisation, input_matrices):
    """(lambda, V, V^-1) of the stack when the joints share their realisation (see :mod:`udesmc.linear.loop`),
    else None."""
    if not real.shared():
        return None
    return gain_modes(input_matrices, real.torque_map())


def coupled_eigenvalues(params, input_matrices, sample_time: float | None = None, hold: str = "zoh",
                        linearise_switching: bool = False) -> np.ndarray:
    """Eigenvalues (..., K n) of the coupled loop (:func:`udesmc.linear.loop.implemented_loop` with `input_matrices`),
    continuous (1/s) or sampled (z). Joints that share their realisation are evaluated per mode
    (the per-joint loops at r = eig(M T), :mod:`udesmc.linear.loop`), otherwise on the coupled matrix.

    Parameters
    ----------
    params : LoopParameters
        The K joints' loop parameters.
    input_matrices : array_like (..., K, K)
        The input matrices the joints see (e.g. H*(q)^-1, 1/(kg m^2)).
    sample_time : float, optional
        Controller sample period T_s (s); None: continuous time.
    hold : str
        The estimator's treatment of the measured angle between samples, ``"zoh"`` or ``"foh"``.
    linearise_switching : bool
        Linearise the switching term eta0 s if `params` do not already.

    Returns
    -------
    ndarray (..., K n) complex
        Continuous eigenvalues (1/s) or sampled ones (z-plane, -).
    """
    real = realisation(params, linearise_switching)
    M = np.asarray(input_matrices, dtype=float)
    modes = _modes(real, M)
    if modes is None:
        return compose(real, M, sample_time=sample_time, hold=hold).eigenvalues()
    ev = compose(real.take([0]), r=modes[0][..., None], sample_time=sample_time, hold=hold).eigenvalues()
    return ev.reshape(M.shape[:-2] + (-1,))


def coupled_loop(params: LoopParameters, true_robot, joint_angles, time=None, label: str = "",
                 nominal_matrix=None) -> CoupledLoop:
    """The coupled loop with the true input matrix H*(q)^-1 of `true_robot` at each row of `joint_angles` (T, K).

    With a coupled nominal model pass its H0 as `nominal_matrix` (the loops see H*^-1 H0, see
    :func:`effective_input_matrices`).

    Parameters
    ----------
    params : LoopParameters
        The K joints' loop parameters.
    true_robot : udesmc.model.SpaceRobot
        The true plant.
    joint_angles : array_like (T, K)
        Joint angles along the reference (rad).
    time : array_like (T,), optional
        Times of the rows (s); default 0, 1, 2, ...
    label : str
        Label of the result.
    nominal_matrix : array_like (K, K), optional
        H0 of a coupled nominal model (kg m^2).

    Returns
    -------
    CoupledLoop
    """
    Minv = effective_input_matrices(true_robot, joint_angles, nominal_matrix)
    with single_blas_thread():
        eig = coupled_eigenvalues(params, Minv)
    t = np.arange(eig.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return CoupledLoop(t, eig, label)


def _inverse_inertia(robot, joint_angles):
    from ..model.nominal import joint_trajectory_configurations

    q = joint_trajectory_configurations(robot, joint_angles)
    return np.linalg.inv(robot.generalized_inertia(q))


def modal_margins(candidates: Realisation, gains, sample_time: float | None = None, hold: str = "zoh") -> np.ndarray:
    """Margins (N,) (1/s) of N candidate designs, each shared by every joint, over the stack of the
    joints' effective gains `gains` (..., K) (eigenvalues of M T): -max Re(eig) continuous, or
    -ln(spectral radius) / T_s sampled.

    Parameters
    ----------
    candidates : udesmc.linear.loop.Realisation
        N candidate designs, one realisation each.
    gains : array_like (..., K)
        The effective gains r of the modes (-).
    sample_time : float, optional
        Controller sample period T_s (s); None: continuous time.
    hold : str
        The estimator's treatment of the measured angle between samples, ``"zoh"`` or ``"foh"``.

    Returns
    -------
    ndarray (N,)
        The worst margin of each candidate over the stack (1/s; negative: unstable).
    """
    ev = compose(candidates, r=np.reshape(gains, (-1, 1)), sample_time=sample_time, hold=hold).eigenvalues()
    if sample_time is None:
        return -ev.real.max(axis=(0, 2))
    return -np.log(np.abs(ev).max(axis=(0, 2))) / sample_time


@small_matrix_work
def coupled_margins(params: LoopParameters, input_matrices, sample_time: float | None = None,
                    hold: str = "zoh") -> tuple[float, float]:
    """(continuous margin, sampled margin) in 1/s over a stack of input matrices (..., K, K).

    The continuous margin is -max Re(eig); the sampled one -ln(spectral radius) / T_s (NaN without T_s).

    Parameters
    ----------
    params : LoopParameters
        The K joints' loop parameters.
    input_matrices : array_like (..., K, K)
        The input matrices the joints see.
    sample_time : float, optional
        Controller sample period T_s (s); None: continuous time.
    hold : str
        The estimator's treatment of the measured angle between samples, ``"zoh"`` or ``"foh"``.

    Returns
    -------
    continuous, sampled : float
        The two margins (1/s).

    Raises
    ------
    udesmc.errors.DesignError
        If `sample_time` is given and not finite and > 0.
    """
    cont = -float(np.max(coupled_eigenvalues(params, input_matrices).real))
    if sample_time is None:
        return cont, float("nan")
    rho = float(np.max(np.abs(coupled_eigenvalues(params, input_matrices, positive_scalar(sample_time, "sample_time"),
                                                  hold))))
    return cont, float(-np.log(rho) / sample_time)


def effective_input_matrices(true_robot, joint_angles, nominal_matrix=None) -> np.ndarray:
    """The input matrix the per-joint loops see, (T, K, K), at each row of `joint_angles` (T, K).

    H*(q)^-1 of `true_robot` (per-joint b, the gains b_ii in the loop parameters), or
    H*(q)^-1 H0 with a coupled nominal model (`nominal_matrix` = H0 (K, K), kg m^2; loop b = 1).

    Parameters
    ----------
    true_robot : udesmc.model.SpaceRobot
        The true plant.
    joint_angles : array_like (T, K)
        Joint angles along the reference (rad).
    nominal_matrix : array_like (K, K), optional
        H0 of a coupled nominal model (kg m^2).

    Returns
    -------
    ndarray (T, K, K)
        H*^-1 (1/(kg m^2)) or H*^-1 H0 (-).
    """
    M = _inverse_inertia(true_robot, joint_angles)
    return M if nominal_matrix is None else M @ np.asarray(nominal_matrix, dtype=float)


def effective_gain_range(input_matrices, b=None) -> np.ndarray:
    """(min, max) over the stack of the eigenvalues of M diag(1/b) (b None: of M itself).

    They are the joints' effective gains r of the coupled loop: real and positive when M is the
    product of two symmetric positive definite matrices (H*^-1 with diag(1/b) or with H0).

    Parameters
    ----------
    input_matrices : array_like (..., K, K)
        The stack of input matrices.
    b : array_like (K,), optional
        Nominal input gains (1/(kg m^2)).

    Returns
    -------
    ndarray (2,)
        The smallest and largest eigenvalue (-).
    """
    M = np.asarray(input_matrices, dtype=float)
    if b is not None:
        s = np.sqrt(1.0 / np.asarray(b, dtype=float))
        ev = np.linalg.eigvalsh(s[:, None] * M * s[None, :])
    else:
        ev = np.linalg.eigvals(M).real
    return np.array([float(ev.min()), float(ev.max())])


def reference_phasors(spec) -> list[tuple[float, np.ndarray]]:
    """The references of a :class:`udesmc.config.scenario.ReferenceSpec` as (w rad/s, phasor (K,)) components.

    ref_pos(t) = sum Re(P e^(j w t)): "sin" gives -j A at w, "one_minus_cos" A at 0 and -A at w, "zero" nothing.

    Parameters
    ----------
    spec : udesmc.config.scenario.ReferenceSpec
        The references (the stop time is ignored: a steady-state analysis).

    Returns
    -------
    list of (float, ndarray (K,) complex)
        Two components: (0, the constant parts) and (w, the phasors at w) (rad/s, rad).
    """
    A = np.asarray(spec.amplitude, dtype=float)
    kind = np.asarray(spec.shape)
    at_w = np.where(kind == "sin", -1j * A, np.where(kind == "one_minus_cos", -A + 0j, 0j))
    dc = np.where(kind == "one_minus_cos", A + 0j, 0j)
    return [(0.0, dc), (float(spec.frequency), at_w)]


def _reference_vectors(components, K):
    """(s-independent) per component: w (rad/s), P (K,) and the reference vector (K, 3) (ref_pos, ref_vel, ref_acc)."""
    for w, P in components:
        P = np.asarray(P)
        if np.any(P):
            yield w, P, np.stack([P, 1j * w * P, -w * w * P], axis=-1)


def _point(w, sample_time):
    return 1j * w if sample_time is None else np.exp(1j * w * sample_time)


def modal_tracking(candidates: Realisation, modes, components, sample_time: float | None = None,
                   hold: str = "zoh", stable=None) -> np.ndarray:
    """:func:`tracking_error_amplitude` (N, K) of N candidate designs each shared by every joint, from the
    modes (lambda (..., K), V, V^-1) of the stack: the per-joint loops at r = lambda_k driven by V^-1 ref.

    Parameters
    ----------
    candidates : udesmc.linear.loop.Realisation
        N candidate designs, each shared by every joint.
    modes : tuple
        (lambda (..., K), V (..., K, K), V^-1 (..., K, K)): the modal decomposition of the stack
        (:func:`udesmc.linear.loop.gain_modes`).
    components : list of (float, ndarray (K,))
        Reference components (w rad/s, phasor rad), see :func:`reference_phasors`.
    sample_time : float, optional
        Controller sample period T_s (s); None: continuous time.
    hold : str
        The estimator's treatment of the measured angle between samples, ``"zoh"`` or ``"foh"``.
    stable : array_like (N,) of bool, optional
        Known stability of the candidates (e.g. from :func:`modal_margins`); None: computed here.

    Returns
    -------
    ndarray (N, K)
        Error amplitude bound per candidate and joint (rad), inf for an unstable candidate.
    """
    lam, V, Vi = modes
    K = lam.shape[-1]
    loop = compose(candidates, r=lam[..., None], sample_time=sample_time, hold=hold)     # (..., K, N, n, n)
    if stable is None:
        ev = loop.eigenvalues()
        unstable = (ev.real.max(axis=-1) >= 0) if sample_time is None else (np.abs(ev).max(axis=-1) >= 1)
        unstable = unstable.reshape(-1, unstable.shape[-1]).any(axis=0)                 # (N,)
    else:
        unstable = ~np.asarray(stable, dtype=bool)
    n = loop.A.shape[-1]
    total = np.zeros(lam.shape[:-1] + (candidates.n_joints, K))
    for w, P, ref in _reference_vectors(components, K):
        modal_ref = Vi @ ref                                                              # (..., K, 3)
        rhs = loop.B @ modal_ref[..., :, None, :, None]                                   # (..., K, N, n, 1)
        X = np.linalg.solve(_point(w, sample_time) * np.eye(n) - loop.A, rhs)[..., 0, 0]  # theta of each mode
        theta = np.einsum("...ik,...kn->...ni", V, X)                                     # (..., N, K)
        total = total + np.abs(theta - P)
    out = total.reshape(-1, candidates.n_joints, K).max(axis=0)
    out[unstable] = np.inf
    return out


@small_matrix_work
def tracking_error_amplitude(params: LoopParameters, input_matrices, components,
                             sample_time: float | None = None, hold: str = "zoh") -> np.ndarray:
    """Steady-state tracking-error amplitude per joint (rad) of the coupled linear loop, worst over the stack.

    For each (w, P) of `components` (see :func:`reference_phasors`) the coupled loop of
    :func:`udesmc.linear.loop.implemented_loop` (continuous, or with `sample_time` sampled and evaluated at
    z = exp(j w T_s), references sampled and held like the controller does, `hold` the estimator's) is
    driven by ref_pos = P, ref_vel = j w P, ref_acc = -w^2 P; the error phasors' magnitudes are summed
    over components (a bound on the largest |theta - ref_pos| once transients have died out).

    Parameters
    ----------
    params : LoopParameters
        The K joints' loop parameters.
    input_matrices : array_like (..., K, K)
        The input matrices the joints see.
    components : list of (float, ndarray (K,))
        Reference components (w rad/s, phasor rad), see :func:`reference_phasors`.
    sample_time : float, optional
        Controller sample period T_s (s); None: continuous time.
    hold : str
        The estimator's treatment of the measured angle between samples, ``"zoh"`` or ``"foh"``.

    Returns
    -------
    ndarray (K,)
        The amplitude bound per joint (rad), worst over the stack; inf if a loop is unstable.
    """
    M = np.asarray(input_matrices, dtype=float)
    K = params.n_joints
    ts = None if sample_time is None else positive_scalar(sample_time, "sample_time")
    real = realisation(params)
    modes = _modes(real, M)
    if modes is not None and np.linalg.cond(modes[1]).max() < 1e8:
        return modal_tracking(real.take([0]), modes, components, ts, hold)[0]
    loop = compose(real, M, sample_time=ts, hold=hold)
    ev = loop.eigenvalues()
    if (np.max(ev.real) >= 0) if ts is None else (np.max(np.abs(ev)) >= 1):
        return np.full(K, np.inf)
    n = real.n_states
    total = np.zeros(M.shape[:-2] + (K,))
    for w, P, ref in _reference_vectors(components, K):
        N = loop.A.shape[-1]
        X = np.linalg.solve(_point(w, ts) * np.eye(N) - loop.A, (loop.B @ ref.reshape(-1))[..., None])[..., 0]
        total = total + np.abs(X[..., 0::n] - P)
    return total.reshape(-1, K).max(axis=0)
