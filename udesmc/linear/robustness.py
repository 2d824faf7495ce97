"""Robustness of the loop as implemented: input-gain mismatch, sampling, and the coupled robot.

The UDE absorbs a mismatch r = b_true / b_nominal into d, which then depends on tau;
the linear loop of joint i is :func:`udesmc.linear.error_system.implemented_matrix` with
the plant's gain r b. Its characteristic polynomial is affine in r (r scales one row):
p(s; r) = p0(s) + r p1(s), so the r at which a root crosses the imaginary axis are found
exactly (:func:`stable_r_range`): s = 0 gives p0(0) + r p1(0) = 0, s = j w needs
Re/Im parts that vanish together, a polynomial in w^2 whose real roots give the candidates.

The analysis uses the switching term linearised about the sliding surface
(k sgn(s) ~ eta0 s, ``LoopParameters(..., linearise_switching=True)``); with the printed
K = [0, lam/b] the loop has an eigenvalue at 0 for every r (marginal at best).

Sampling: the controller runs at T_s with the estimator discretised exactly (ZOH, the
same matrices the simulation uses, :meth:`udesmc.control.Estimator.discretise`) and the
torque held over the sample; the plant is discretised exactly with ZOH. With
``hold="foh"`` (beyond the paper) the estimator takes theta linear between samples: its
update to k + 1 uses theta_{k+1} = the plant's angle at k + 1 (a current estimator).

Coupled nominal model (beyond the paper): with tau = H0 a and unit per-joint gains the
loops see the input matrix H*(q)^-1 H0 (:func:`effective_input_matrices`); every function
below that takes an input matrix takes that product, with ``LoopParameters.b`` = 1.

Coupled check: the six joints' loops with the true free-floating input matrix
H*(q)^-1 in place of diag(r b), frozen at configurations along the reference (the
velocity-dependent terms, small at the paper's 0.08 rad/s, are left out).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control._checks import positive_scalar
from ..control._spectra import charpoly
from ..control.estimator import Estimator, estimator_matrices, zoh
from ..control.observer import plant_matrices
from ..errors import DesignError
from .error_system import implemented_matrix
from .joint import LoopParameters

__all__ = ["stable_r_range", "MismatchSweep", "mismatch_sweep", "sampled_loop_matrix", "sampled_r_range",
           "max_stable_sample_time", "InputGainSpread", "input_gain_spread", "CoupledLoop", "coupled_loop",
           "coupled_matrix", "coupled_sampled_matrix", "coupled_margins", "feedback_row", "reference_phasors", "tracking_error_amplitude",
           "effective_input_matrices", "effective_gain_range"]


def _poly_r(kp, kv, beta1, beta2, tf):
    """p0, p1 (..., 6): det(sI - A(r)) = p0 + r p1 for the loop as implemented."""
    c0 = charpoly(implemented_matrix(kp, kv, beta1, beta2, tf, 0.0))
    c1 = charpoly(implemented_matrix(kp, kv, beta1, beta2, tf, 1.0))
    return c0, c1 - c0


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


def stable_r_range(kp, kv, beta1, beta2, tf):
    """Exact continuous-time range (r_min, r_max) of r = b_true / b_nominal around r = 1 with a stable loop.

    Vectorised: arguments broadcast, results have their shape. NaN when the loop is not
    asymptotically stable at r = 1; r_min may be 0 and r_max inf.

    Examples
    --------
    >>> from udesmc.linear.robustness import stable_r_range
    >>> lo, hi = stable_r_range(0.7, 7.1, 135.0, 4050.0, 0.05)
    >>> round(float(lo), 6), round(float(hi), 4)
    (0.005257, 5.5174)
    """
    kp, kv, beta1, beta2, tf = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (kp, kv, beta1, beta2, tf)))
    p0, p1 = _poly_r(kp, kv, beta1, beta2, tf)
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
    eig1 = np.linalg.eigvals(implemented_matrix(kp, kv, beta1, beta2, tf, 1.0))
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
class MismatchSweep:
    """Closed-loop eigenvalues of each joint against r = b_true / b_nominal.

    Attributes
    ----------
    r : ndarray (n_r,)
    eigenvalues : ndarray (K, n_r, 5) complex, continuous time
    max_real : ndarray (K, n_r) (1/s)
    r_range : ndarray (K, 2), exact continuous-time stable range (:func:`stable_r_range`)
    sample_time : float or None
    spectral_radius : ndarray (K, n_r) of the sampled loop (when sample_time is given)
    r_range_sampled : ndarray (K, 2) (when sample_time is given)
    marks : dict label -> (K, 2) r intervals to show (e.g. the spread along the trajectory)
    """

    r: np.ndarray
    eigenvalues: np.ndarray
    max_real: np.ndarray
    r_range: np.ndarray
    sample_time: float | None = None
    spectral_radius: np.ndarray | None = None
    r_range_sampled: np.ndarray | None = None
    marks: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"r_range": self.r_range, "sample_time": self.sample_time}
        if self.r_range_sampled is not None:
            d["r_range_sampled"] = self.r_range_sampled
        d["marks"] = self.marks
        return d

    def plot(self):
        """Largest real part of the eigenvalues (and sampled spectral radius) against r; a Figure."""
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
        return fig


def feedback_row(params: LoopParameters) -> np.ndarray:
    """f (K, 5): tau = f . (theta, theta_dot, x_hat1, x_hat2, z) for each joint (references zero), N m per unit."""
    f = np.zeros((params.n_joints, 5))
    f[:, 0] = -params.kp
    f[:, 3] = -(params.kv + 1.0 / params.tf)
    f[:, 4] = 1.0 / params.tf
    return f / params.b[:, None]


def _discrete_estimator(params: LoopParameters, ts: float, hold: str = "zoh", joints=slice(None)):
    """The estimators of `joints` discretised as the simulation runs them."""
    return Estimator(params.b[joints], params.observer_gain()[joints], params.tf[joints]).discretise(ts, hold)


def _sampled_parts(params: LoopParameters, j: int, ts: float, hold: str = "zoh"):
    b = params.b[j]
    Ap, Bp, _, _ = plant_matrices(b)
    apd, bpd = zoh(Ap, Bp, ts)                       # plant with gain b; r scales bpd
    est = _discrete_estimator(params, ts, hold, slice(j, j + 1))
    gb = None if est.theta_next is None else est.theta_next[0]
    return apd, bpd, est.Ad[0], est.Bd[0], feedback_row(params)[j], gb


def _assemble_sampled(parts, r) -> np.ndarray:
    apd, bpd, ad, bd, f, gb = parts
    r = np.asarray(r, dtype=float)
    M = np.zeros(r.shape + (5, 5))
    M[..., :2, :2] = apd
    M[..., :2, :] += r[..., None, None] * (bpd @ f[None, :])
    M[..., 2:, 2:] = ad
    M[..., 2:, 0] += bd[:, 0]                         # theta_k into the estimator
    M[..., 2:, :] += bd[:, 1:2] @ f[None, :]          # tau_k into the estimator
    if gb is not None:                                # first-order hold: theta_{k+1} = row 0 of the update
        M[..., 2:, :] += gb[:, None] * M[..., 0:1, :]
    return M


def sampled_loop_matrix(params: LoopParameters, j: int, r, sample_time: float, hold: str = "zoh") -> np.ndarray:
    """Discrete closed loop of joint `j` at T_s (s), states (theta, theta_dot, x_hat1, x_hat2, z); r batched.

    The plant (gain r b) is discretised with ZOH, the estimator is the one the simulation runs
    (:meth:`udesmc.control.Estimator.discretise` with `hold`), tau_k = f x_k is held over the sample.
    """
    ts = positive_scalar(sample_time, "sample_time")
    return _assemble_sampled(_sampled_parts(params, j, ts, hold), r)


def _bisect(fun, lo, hi, iters=48, log=True):
    """Boundary between fun(lo) True and fun(hi) False."""
    for _ in range(iters):
        mid = np.sqrt(lo * hi) if log else 0.5 * (lo + hi)
        if fun(mid):
            lo = mid
        else:
            hi = mid
    return lo


def sampled_r_range(params: LoopParameters, j: int, sample_time: float, r_grid=None) -> tuple[float, float]:
    """Range of r around 1 with a stable sampled loop (spectral radius < 1), grid then bisection.

    Returns (nan, nan) if the sampled loop is unstable at r = 1.
    """
    grid = np.logspace(-3, 3, 1201) if r_grid is None else np.asarray(r_grid, dtype=float)
    parts = _sampled_parts(params, j, positive_scalar(sample_time, "sample_time"))
    stable = lambda r: bool(np.max(np.abs(np.linalg.eigvals(_assemble_sampled(parts, r)))) < 1)
    if not stable(1.0):
        return float("nan"), float("nan")
    rho = np.max(np.abs(np.linalg.eigvals(_assemble_sampled(parts, grid))), axis=-1)
    ok = rho < 1
    below = np.flatnonzero(~ok & (grid < 1))
    above = np.flatnonzero(~ok & (grid > 1))
    # between the last unstable grid point below 1 (first above 1) and r = 1 every grid point is stable
    lo = 0.0 if below.size == 0 else _bisect(lambda r: not stable(r), grid[below[-1]], grid[below[-1] + 1])
    hi = float("inf") if above.size == 0 else _bisect(stable, grid[above[0] - 1], grid[above[0]])
    return float(lo), float(hi)


def max_stable_sample_time(params: LoopParameters, j: int, r: float = 1.0, t_max: float = 1.0) -> float:
    """Largest T_s (s) below which the sampled loop of joint `j` is stable for every smaller T_s on a log grid.

    The first unstable T_s of a log grid from 1e-5 s is refined by bisection.
    """
    stable = lambda ts: bool(np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(params, j, r, ts)))) < 1)
    grid = np.logspace(-5, np.log10(t_max), 121)
    if not stable(grid[0]):
        raise DesignError(f"joint {j + 1}: the sampled loop is unstable even at T_s = {grid[0]:g} s")
    for k in range(1, grid.size):
        if not stable(grid[k]):
            return float(_bisect(stable, grid[k - 1], grid[k]))
    return float(grid[-1])


def mismatch_sweep(params: LoopParameters, r=None, sample_time: float | None = None, marks=None) -> MismatchSweep:
    """Eigenvalues of every joint's loop against r (continuous, and sampled when `sample_time` is given)."""
    r = np.logspace(-2, 1.5, 241) if r is None else np.asarray(r, dtype=float)
    K = params.n_joints
    eig = np.empty((K, r.size, 5), dtype=complex)
    rng = np.empty((K, 2))
    for j in range(K):
        eig[j] = np.linalg.eigvals(implemented_matrix(params.kp[j], params.kv[j], params.beta1[j], params.beta2[j],
                                                      params.tf[j], r))
    lo, hi = stable_r_range(params.kp, params.kv, params.beta1, params.beta2, params.tf)
    rng[:, 0], rng[:, 1] = lo, hi
    out = MismatchSweep(r=r, eigenvalues=eig, max_real=eig.real.max(axis=-1), r_range=rng,
                        marks=dict(marks or {}))
    if sample_time is not None:
        out.sample_time = positive_scalar(sample_time, "sample_time")
        out.spectral_radius = np.stack([np.max(np.abs(np.linalg.eigvals(
            sampled_loop_matrix(params, j, r, sample_time))), axis=-1) for j in range(K)])
        out.r_range_sampled = np.array([sampled_r_range(params, j, sample_time) for j in range(K)])
    return out


@dataclass
class InputGainSpread:
    """r_i(t) = (H*(q(t))^-1)_ii / b_i along the reference for one choice of nominal b.

    Attributes
    ----------
    method : str ("paper" or "free_floating": where b came from)
    time : ndarray (T,) (s);  r : ndarray (T, K);  r_min, r_max : ndarray (K,)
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

    def to_dict(self) -> dict:
        return {"method": self.method, "b": self.b, "r_min": self.r_min, "r_max": self.r_max}


def input_gain_spread(true_robot, b, joint_angles, time=None, method: str = "") -> InputGainSpread:
    """The true input gain of each joint, (H*^-1)_ii of `true_robot`, over the nominal b (K,), along `joint_angles` (T, K)."""
    from ..model.nominal import joint_trajectory_configurations

    q = joint_trajectory_configurations(true_robot, joint_angles)
    Minv = np.linalg.inv(true_robot.generalized_inertia(q))
    r = np.diagonal(Minv, axis1=-2, axis2=-1) / np.asarray(b)[None, :]
    t = np.arange(r.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return InputGainSpread(method, t, r, np.asarray(b, dtype=float))


def coupled_matrix(params: LoopParameters, input_matrix) -> np.ndarray:
    """The K joints' loops coupled through the true input matrix M (..., K, K): theta'' = M tau.

    States ordered joint by joint, (theta, theta_dot, x_hat1, x_hat2, z) each: (..., 5K, 5K).
    With M = diag(r b) it is block diagonal with :func:`implemented_matrix` blocks.
    """
    M = np.asarray(input_matrix, dtype=float)
    K = params.n_joints
    base = implemented_matrix(params.kp, params.kv, params.beta1, params.beta2, params.tf, 0.0)   # (K, 5, 5)
    A = np.zeros(M.shape[:-2] + (5 * K, 5 * K))
    for i in range(K):
        A[..., 5 * i:5 * i + 5, 5 * i:5 * i + 5] = base[i]
    f = feedback_row(params)                                  # (K, 5)
    for i in range(K):
        for k in range(K):
            A[..., 5 * i + 1, 5 * k:5 * k + 5] += M[..., i, k, None] * f[k]
    return A


@dataclass
class CoupledLoop:
    """Eigenvalues of the coupled K-joint loop at configurations along the reference.

    Attributes
    ----------
    time : ndarray (T,) (s); max_real : ndarray (T,) (1/s); eigenvalues : ndarray (T, 5K)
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

    def to_dict(self) -> dict:
        return {"label": self.label, "max_real_part": self.worst, "stable": self.stable}

    def plot(self):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 3.8))
        ax = fig.subplots()
        ax.plot(self.time, self.max_real)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("time along the reference (s)")
        ax.set_ylabel("largest real part (1/s)")
        ax.set_title(f"Coupled loop with H*(q)^-1 of the true robot{': ' + self.label if self.label else ''}")
        fig.tight_layout()
        return fig


def coupled_loop(params: LoopParameters, true_robot, joint_angles, time=None, label: str = "",
                 nominal_matrix=None) -> CoupledLoop:
    """The coupled loop with the true input matrix H*(q)^-1 of `true_robot` at each row of `joint_angles` (T, K).

    With a coupled nominal model pass its H0 as `nominal_matrix` (the loops see H*^-1 H0, see
    :func:`effective_input_matrices`).
    """
    Minv = effective_input_matrices(true_robot, joint_angles, nominal_matrix)
    eig = np.linalg.eigvals(coupled_matrix(params, Minv))
    t = np.arange(eig.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return CoupledLoop(t, eig, label)


def coupled_sampled_matrix(params: LoopParameters, input_matrix, sample_time: float, hold: str = "zoh") -> np.ndarray:
    """The coupled loop sampled at T_s (s): plant theta'' = M tau with tau held (exact ZOH for a frozen M),
    each joint's estimator discretised as the simulation runs it (`hold`). (..., 5K, 5K); states as
    :func:`coupled_matrix`.
    """
    ts = positive_scalar(sample_time, "sample_time")
    M = np.asarray(input_matrix, dtype=float)
    K = params.n_joints
    est = _discrete_estimator(params, ts, hold)
    f = feedback_row(params)
    A = np.zeros(M.shape[:-2] + (5 * K, 5 * K))
    for i in range(K):
        s = slice(5 * i, 5 * i + 5)
        blk = np.zeros((5, 5))
        blk[0, :2] = [1.0, ts]
        blk[1, 1] = 1.0
        blk[2:, 2:] = est.Ad[i]
        blk[2:, 0] += est.Bd[i][:, 0]
        blk[2:, :] += est.Bd[i][:, 1:2] @ f[i][None, :]
        A[..., s, s] = blk
    for i in range(K):
        for k in range(K):
            A[..., 5 * i, 5 * k:5 * k + 5] += 0.5 * ts * ts * M[..., i, k, None] * f[k]
            A[..., 5 * i + 1, 5 * k:5 * k + 5] += ts * M[..., i, k, None] * f[k]
    if est.theta_next is not None:                    # first-order hold: theta_{k+1} from the plant rows
        for i in range(K):
            A[..., 5 * i + 2:5 * i + 5, :] += est.theta_next[i][:, None] * A[..., 5 * i:5 * i + 1, :]
    return A


def _inverse_inertia(robot, joint_angles):
    from ..model.nominal import joint_trajectory_configurations

    q = joint_trajectory_configurations(robot, joint_angles)
    return np.linalg.inv(robot.generalized_inertia(q))


def coupled_margins(params: LoopParameters, input_matrices, sample_time: float | None = None,
                    hold: str = "zoh") -> tuple[float, float]:
    """(continuous margin, sampled margin) in 1/s over a stack of input matrices (..., K, K).

    The continuous margin is -max Re(eig); the sampled one -ln(spectral radius) / T_s (NaN without T_s).
    """
    cont = -float(np.max(np.linalg.eigvals(coupled_matrix(params, input_matrices)).real))
    if sample_time is None:
        return cont, float("nan")
    rho = float(np.max(np.abs(np.linalg.eigvals(coupled_sampled_matrix(params, input_matrices, sample_time, hold)))))
    return cont, float(-np.log(rho) / sample_time)


def effective_input_matrices(true_robot, joint_angles, nominal_matrix=None) -> np.ndarray:
    """The input matrix the per-joint loops see, (T, K, K), at each row of `joint_angles` (T, K).

    H*(q)^-1 of `true_robot` (per-joint b, the gains b_ii in the loop parameters), or
    H*(q)^-1 H0 with a coupled nominal model (`nominal_matrix` = H0 (K, K), kg m^2; loop b = 1).
    """
    M = _inverse_inertia(true_robot, joint_angles)
    return M if nominal_matrix is None else M @ np.asarray(nominal_matrix, dtype=float)


def effective_gain_range(input_matrices, b=None) -> np.ndarray:
    """(min, max) over the stack of the eigenvalues of M diag(1/b) (b None: of M itself).

    They are the joints' effective gains r of the coupled loop: real and positive when M is the
    product of two symmetric positive definite matrices (H*^-1 with diag(1/b) or with H0).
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
    """
    A = np.asarray(spec.amplitude, dtype=float)
    kind = np.asarray(spec.shape)
    at_w = np.where(kind == "sin", -1j * A, np.where(kind == "one_minus_cos", -A + 0j, 0j))
    dc = np.where(kind == "one_minus_cos", A + 0j, 0j)
    return [(0.0, dc), (float(spec.frequency), at_w)]


def tracking_error_amplitude(params: LoopParameters, input_matrices, components,
                             sample_time: float | None = None, hold: str = "zoh") -> np.ndarray:
    """Steady-state tracking-error amplitude per joint (rad) of the coupled linear loop, worst over the stack.

    For each (w, P) of `components` (see :func:`reference_phasors`) the loop of :func:`coupled_matrix`
    (or, with `sample_time`, the sampled loop of :func:`coupled_sampled_matrix`, evaluated at
    z = exp(j w T_s), references sampled and held like the controller does) is driven by ref_pos = P,
    ref_vel = j w P, ref_acc = -w^2 P through tau = (v_lin - d_hat) / b; the error phasors' magnitudes
    are summed over components (a bound on the largest |theta - ref_pos| once transients have died
    out). `hold` is the sampled estimator's (see :func:`coupled_sampled_matrix`). Returns (K,); inf
    if a loop is unstable.
    """
    M = np.asarray(input_matrices, dtype=float)
    K = params.n_joints
    g = np.stack([params.kp, params.kv, np.ones(K)], axis=1) / params.b[:, None]
    if sample_time is None:
        A = coupled_matrix(params, M)
        if np.max(np.linalg.eigvals(A).real) >= 0:
            return np.full(K, np.inf)
        be = np.stack([estimator_matrices(params.b[i], params.observer_gain()[i], params.tf[i])[1][:, 1]
                       for i in range(K)])             # (K, 3): how tau enters (x_hat1, x_hat2, z)
        plant_pos, plant_vel = 0.0, 1.0
    else:
        ts = positive_scalar(sample_time, "sample_time")
        A = coupled_sampled_matrix(params, M, ts, hold)
        if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
            return np.full(K, np.inf)
        disc = _discrete_estimator(params, ts, hold)
        be, gb = disc.Bd[:, :, 1], disc.theta_next
        plant_pos, plant_vel = 0.5 * ts * ts, ts        # exact ZOH of theta'' = M tau
    total = np.zeros(M.shape[:-2] + (K,))
    for w, P in components:
        if not np.any(P):
            continue
        u = g[:, 0] * P + g[:, 1] * 1j * w * P - g[:, 2] * w * w * P        # feed-forward part of tau (K,)
        rhs = np.zeros(M.shape[:-2] + (5 * K,), dtype=complex)
        Mu = np.einsum("...ik,k->...i", M, u)
        rhs[..., 0::5] = plant_pos * Mu
        rhs[..., 1::5] = plant_vel * Mu
        for i in range(K):
            rhs[..., 5 * i + 2:5 * i + 5] = be[i] * u[i]
            if sample_time is not None and gb is not None:      # FOH: the estimator sees theta_{k+1}
                rhs[..., 5 * i + 2:5 * i + 5] += gb[i] * rhs[..., 5 * i, None]
        s = 1j * w if sample_time is None else np.exp(1j * w * ts)
        X = np.linalg.solve(s * np.eye(5 * K) - A, rhs[..., None])[..., 0]
        total = total + np.abs(X[..., 0::5] - P)
    return total.reshape(-1, K).max(axis=0)
