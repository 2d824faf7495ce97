"""Noise amplification of the loop as implemented: from the joint-angle measurement error to the commanded torque.

The controllers see ``theta_m = theta + nu`` (an encoder's quantisation error, noise). In the sampled
loop of :func:`udesmc.linear.loop.compose` (the controller's own matrices: law, estimator, torque map,
hold; the plant theta'' = M tau + d) nu_k enters where the measured angle does: the law's angle
column (a_k = law x_k + law_theta nu_k) and the estimator's angle input (with a first-order hold also
nu_{k+1}, through G1). With x'_k = x_k - G nu_k this is the state-space system

    x'_{k+1} = A x'_k + (A G + B_nu) nu_k,    tau_k = T law x'_k + T (law G + law_theta) nu_k,

whose transfer function (N m per rad) :func:`noise_amplification` evaluates with python-control, per
joint j: the peak gain of nu_j -> tau_j and the H2 norm of the row (every joint's nu -> tau_j). For
white measurement errors of variance sigma^2 per sample (uniform quantisation: sigma^2 = q^2 / 12,
q = 2 pi / counts) the torque's RMS is sigma times that H2 norm; averaged over the configurations given
(the plant's M along the motion), :attr:`NoiseAmplification.predicted_rms`. The estimator's continuous
poles are set beside pi / T_s: one faster than the sampling's Nyquist frequency passes an encoder's
count straight to the torque. A design is **flagged** when its predicted torque noise RMS exceeds
:data:`FLAG_FRACTION` of the torque limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from ..util import ToDict
from .loop import _parts, realisation

__all__ = ["NoiseAmplification", "noise_amplification", "noise_system", "quantisation_sigma", "profile_sigma",
           "row_norms", "FLAG_FRACTION", "PEAK_GRID"]

#: A design is flagged when its predicted torque noise RMS exceeds this fraction of the torque limit.
FLAG_FRACTION = 0.1
#: Frequencies (log-spaced from 0.1 rad/s to pi / T_s) the peak gain is taken over.
PEAK_GRID = 400


def quantisation_sigma(counts_per_rev: int) -> float:
    """The RMS of a uniform quantisation error: q / sqrt(12), q = 2 pi / counts (rad); 0 for 0 counts.

    Parameters
    ----------
    counts_per_rev : int
        Encoder counts per revolution (0: none).

    Returns
    -------
    float

    Examples
    --------
    >>> from udesmc.linear.noise import quantisation_sigma
    >>> round(quantisation_sigma(131072) * 1e6, 3)
    13.838
    """
    return 2.0 * math.pi / counts_per_rev / math.sqrt(12.0) if counts_per_rev else 0.0


def profile_sigma(profile) -> float:
    """The RMS angle measurement error per sample of a profile: sqrt(q^2 / 12 + noise^2) (rad), q = 2 pi / counts.

    Parameters
    ----------
    profile : udesmc.config.sensors.SensorProfile
        Its ``counts_per_rev`` and ``noise`` (rad, one value or one per joint).

    Returns
    -------
    float
        The largest joint's, when the noise is given per joint.
    """
    noise = profile.noise if isinstance(profile.noise, tuple) else (profile.noise,)
    return math.sqrt(quantisation_sigma(profile.counts_per_rev) ** 2 + max(noise) ** 2)


def row_norms(A, B, C, D) -> tuple[np.ndarray, np.ndarray]:
    """Per output row j of a stable sampled system (A, B, C, D) driven by unit white noise: the variance of
    y_j and of its one-sample difference y_j,k - y_j,k-1 (the squared H2 norms of G and (1 - z^-1) G).

    With the controllability Gramian P = A P A' + B B' (python-control's ``dlyap``), the output's covariance
    at lag 0 is R0 = C P C' + D D' and at lag 1 R1 = C A P C' + C B D' (y_k = C x_k + D nu_k,
    x_k = A x_k-1 + B nu_k-1), so the difference's variance is 2 (R0 - R1) on the diagonal. Read from the
    Gramian directly: ``ct.system_norm`` refuses a Gramian whose uncontrollable modes come out a rounding error
    negative.

    Parameters
    ----------
    A, B, C, D : ndarray
        (n, n), (n, m), (p, n), (p, m); A stable (spectral radius < 1).

    Returns
    -------
    variance, difference_variance : ndarray (p,)
        Per unit input variance (output units squared).
    """
    import control as ct

    P = ct.dlyap(A, B @ B.T)
    r0 = np.einsum("js,st,jt->j", C, P, C) + np.einsum("ji,ji->j", D, D)
    r1 = np.einsum("js,st,jt->j", C @ A, P, C) + np.einsum("ji,ji->j", C @ B, D)
    return r0, np.maximum(2.0 * (r0 - r1), 0.0)


def noise_system(controller, input_matrix, sample_time: float, hold: str = "zoh",
                 linearise_switching: bool = True):
    """The sampled loop's (A, B, C, D) from the angle-measurement errors nu (K, rad) to the commanded torques (K, N m).

    Parameters
    ----------
    controller : udesmc.control.Controller, LoopParameters or Realisation
        The controller as the simulation runs it (its own matrices; :func:`udesmc.linear.loop.realisation`).
    input_matrix : array_like (..., K, K)
        The plant's M of theta'' = M tau + d (the true robot's H*^-1 at a configuration, 1/(kg m^2)); a
        stack of configurations is fine.
    sample_time : float
        T_s (s).
    hold : {"zoh", "foh"}
        The estimator's hold (the design's).
    linearise_switching : bool
        The SMC's k sgn(s) taken as eta0 s (its small-signal part; default True).

    Returns
    -------
    A, B, C, D : ndarray
        (..., K n, K n), (..., K n, K), (K, K n), (K, K): the system in x'_k = x_k - G nu_k (module notes),
        states joint by joint.
    G : ndarray (K n, K)
        The offset of the states (zero with a zero-order hold): a loop at rest with x_0 = 0 starts at
        x'_0 = -G nu_0.

    Raises
    ------
    DesignError
        For a bad input matrix, sample time or hold (as :func:`udesmc.linear.loop.compose`).
    """
    from .loop import compose

    real = realisation(controller, linearise_switching)
    K, n = real.n_joints, real.n_states
    M = np.asarray(input_matrix, dtype=float)
    if M.shape[-2:] != (K, K):
        raise DesignError(f"input_matrix: expected (..., {K}, {K}), got shape {M.shape}")
    loop = compose(real, M, sample_time=sample_time, hold=hold)
    own, inj_p, inj_e, _, c_theta, g1 = _parts(real, sample_time, hold)
    P = M @ real.torque_map()                                                # (..., K, K)
    Q = real.estimator_map()
    # a unit a_j moves joint i's plant through P[i, j] and its estimator through Q[i, j]: (..., K rows, n, K)
    inj = P[..., :, None, :] * inj_p[:, None] + (Q[:, None, :] * inj_e[:, :, None])
    law_theta = real.law[:, 0]
    Bn = inj * law_theta
    for j in range(K):
        Bn[..., j, 2:, j] += own[j, 2:, 0]                                  # the estimator's angle input
    if g1 is not None:                                                       # FOH: the true theta_{k+1}
        theta_next = np.einsum("p,...ipj->...ij", c_theta, Bn[..., :, :2, :])
        Bn[..., :, 2:, :] += g1[:, :, None] * theta_next[..., :, None, :]
    G = np.zeros((K, n, K))
    if g1 is not None:                                                       # FOH: the measured theta_{k+1}
        for j in range(K):
            G[j, 2:, j] = g1[j]
    A = loop.A
    Bn, G = Bn.reshape(Bn.shape[:-3] + (K * n, K)), G.reshape(K * n, K)
    T = real.torque_map()
    L = np.zeros((K, K * n))
    for j in range(K):
        L[j, j * n:(j + 1) * n] = real.law[j]
    C = T @ L
    D = T @ (L @ G + np.diag(law_theta))
    return A, A @ G + Bn, C, D, G


@dataclass(frozen=True)
class NoiseAmplification(ToDict):
    """How a design's loop passes joint-angle measurement errors to the commanded torque.

    Attributes
    ----------
    design : str
        The design's name.
    peak_gain : ndarray (K,)
        Per joint, the peak over frequency (:data:`PEAK_GRID` frequencies up to pi / T_s) of |nu_j -> tau_j|
        (N m per rad), largest over the configurations.
    h2_norm : ndarray (K,)
        Per joint, the H2 norm of the row nu -> tau_j (N m per rad per sqrt(sample)), RMS over the configurations.
    sigma : float
        The RMS measurement error per sample the prediction is for (rad).
    predicted_rms : ndarray (K,)
        sigma times `h2_norm`: the torque noise RMS it predicts (N m).
    estimator_poles : ndarray (K, m)
        The continuous estimator's poles per joint (1/s; empty without an estimator).
    nyquist : float
        pi / T_s (rad/s).
    torque_limit : float
        The actuator limit (N m).
    flag_fraction : float
        :data:`FLAG_FRACTION`.
    loop_stable : bool
        Whether the sampled loop is stable at every configuration (else the gains are inf).
    """

    design: str
    peak_gain: np.ndarray
    h2_norm: np.ndarray
    sigma: float
    predicted_rms: np.ndarray
    estimator_poles: np.ndarray
    nyquist: float
    torque_limit: float
    flag_fraction: float = FLAG_FRACTION
    loop_stable: bool = True

    @property
    def flagged(self) -> bool:
        """Whether some joint's predicted torque noise RMS exceeds `flag_fraction` of the torque limit (always, for
        an unstable loop)."""
        return bool(np.max(self.predicted_rms) > self.flag_fraction * self.torque_limit)

    @property
    def fastest_pole(self) -> float:
        """The largest |pole| of the estimators (1/s); 0 without an estimator."""
        return float(np.max(np.abs(self.estimator_poles))) if self.estimator_poles.size else 0.0

    @property
    def per_count(self) -> np.ndarray:
        """Per joint, the peak torque one encoder count commands: peak gain times q = sigma sqrt(12) (N m)."""
        return self.peak_gain * self.sigma * math.sqrt(12.0)

    def _dict_fields(self) -> dict:
        """Plain data (JSON-ready).

        Returns
        -------
        dict
            The fields (arrays as lists), ``flagged`` and ``fastest_pole``.
        """
        out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}
        if not self.loop_stable:
            out.update(peak_gain=None, h2_norm=None, predicted_rms=None)
        out["estimator_poles"] = [[[float(z.real), float(z.imag)] for z in row] for row in self.estimator_poles]
        out.update(flagged=self.flagged, fastest_pole=self.fastest_pole)
        return out


def noise_amplification(controller, input_matrices, sample_time: float, sigma: float, torque_limit: float,
                        hold: str = "zoh", name: str | None = None, with_peak: bool = True) -> NoiseAmplification:
    """The noise amplification of a design's loop as implemented, over plant configurations (python-control).

    Parameters
    ----------
    controller : udesmc.control.Controller
        The sampled controller as the simulation runs it.
    input_matrices : array_like (C, K, K)
        The plant's M = H*^-1 at C configurations (e.g. along the tracking phase).
    sample_time : float
        T_s (s).
    sigma : float
        RMS of the white measurement error per sample (rad), e.g. :func:`quantisation_sigma`.
    torque_limit : float
        The actuator limit (N m), for the flag.
    hold : {"zoh", "foh"}
        The design's estimator hold.
    name : str, optional
        The design's name (default the controller's).
    with_peak : bool
        Also the peak gains over frequency (False: only the H2 norms, a tenth of the time; the peak gains
        are then NaN).

    Returns
    -------
    NoiseAmplification

    Raises
    ------
    DesignError
        For bad inputs (as :func:`noise_system`).

    Notes
    -----
    A loop unstable at some configuration has no finite gain: its peak gain, H2 norm and predicted RMS are
    inf (:attr:`NoiseAmplification.loop_stable` False), and it is flagged.
    """
    import control as ct

    Ms = np.asarray(input_matrices, dtype=float)
    if Ms.ndim == 2:
        Ms = Ms[None]
    K = Ms.shape[-1]
    peak = np.zeros(K)
    h2sq = np.zeros(K)
    As, Bs, C, D, _ = noise_system(controller, Ms, sample_time, hold)
    stable = bool(np.all(np.max(np.abs(np.linalg.eigvals(As)), axis=-1) < 1.0))
    omega = np.logspace(-1.0, math.log10(math.pi / sample_time), PEAK_GRID)
    for A, B in zip(As, Bs) if stable else ():
        h2sq += row_norms(A, B, C, D)[0]
        if not with_peak:
            continue
        mag = ct.frequency_response(ct.ss(A, B, C, D, dt=sample_time), omega, squeeze=False).magnitude  # (K, K, w)
        peak = np.maximum(peak, np.max(np.asarray(mag)[np.arange(K), np.arange(K)], axis=-1))
    h2 = np.sqrt(h2sq / len(Ms))
    if not with_peak:
        peak = np.full(K, np.nan)
    if not stable:
        peak, h2 = np.full(K, np.inf), np.full(K, np.inf)
    est = controller.estimator
    if est is None:
        poles = np.zeros((K, 0), dtype=complex)
    else:
        from ..control.estimator import estimator_matrices

        A_e = estimator_matrices(est.b, est.observer_gain, est.tf)[0]
        poles = np.linalg.eigvals(A_e)
    return NoiseAmplification(design=name or controller.name, peak_gain=np.array(peak, dtype=float), h2_norm=h2, sigma=float(sigma),
                              predicted_rms=float(sigma) * h2, estimator_poles=poles,
                              nyquist=math.pi / float(sample_time), torque_limit=float(torque_limit),
                              loop_stable=stable)
