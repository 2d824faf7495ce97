"""A torque budget for a design before it is simulated: what the sampled linear loop predicts of the torque's
total variation and noise, against limits the caller derives from the verdict rule.

The verdict rule (:mod:`udesmc.sim.verdict`) calls a run smooth when each joint's torque total variation (TV)
is at most a multiple of the reference torque's and the torque is rarely at its limit. Both can be predicted
from the loop as implemented (:func:`udesmc.linear.loop.compose`, the controller's own matrices, sampled with
its hold) on one plant input matrix M (theta'' = M tau + d):

* **the run's own TV**: the loop driven along the scenario's references (from rest, through the stop) with
  the load torque as a constant disturbance d = M tau_load, its commanded torque tau_k = T (law x_k +
  feedforward r_k) summed sample to sample. The Eq. (40) term and the switching term's nonlinearity are
  not in it (the caller's share of the limit leaves room for them);
* **the noise's TV and RMS**: for white angle-measurement errors of RMS sigma per sample (an encoder's
  q / sqrt(12) plus its noise), the torque noise RMS sigma ||G_j||_2 and the mean one-sample change
  sqrt(2 / pi) sigma ||(1 - z^-1) G_j||_2 (Gaussian; :func:`udesmc.linear.noise.row_norms`), times the run's
  samples for its TV;
* **the estimator's fastest pole** against a limit (a fraction of pi / T_s).

:func:`predict_torque` returns a :class:`TorquePrediction` with each quantity's ratio to its limit;
:func:`udesmc.linear.search.propose_design` takes a :class:`TorqueBudget` and keeps only the candidates
that fit it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from ..util import ToDict

__all__ = ["TorqueBudget", "TorquePrediction", "predict_torque", "predict_torques", "QUANTITIES"]

#: The budgeted quantities, in the order :attr:`TorquePrediction.ratios` lists them.
QUANTITIES = ("torque total variation", "torque noise RMS", "estimator pole")


@dataclass(frozen=True)
class TorqueBudget(ToDict):
    """The limits a design's predicted torque must keep, and what the prediction needs of the scenario.

    Parameters
    ----------
    sigma : float
        RMS angle-measurement error per sample (rad), e.g. q / sqrt(12) of an encoder.
    tv_limit : tuple of float, (K,)
        Per joint, the largest predicted torque total variation over the run (N m).
    rms_limit : float
        The largest predicted torque noise RMS on any joint (N m).
    pole_limit : float
        The largest |pole| of the estimator (1/s).
    reference : udesmc.config.scenario.ReferenceSpec
        The references the loop is driven along.
    duration : float
        The run's length (s).
    load_torque : tuple of float, (K,)
        The constant load torque on each joint (N m).
    input_matrix : tuple of tuple of float, (K, K)
        The plant's M = H*^-1 the prediction uses (1/(kg m^2)).
    profile : str
        The sensor profile sigma comes from (for messages).
    """

    sigma: float
    tv_limit: tuple
    rms_limit: float
    pole_limit: float
    reference: object
    duration: float
    load_torque: tuple
    input_matrix: tuple
    profile: str = ""


@dataclass(frozen=True)
class TorquePrediction(ToDict):
    """A design's predicted torque against a :class:`TorqueBudget`.

    Attributes
    ----------
    tv_run : ndarray (K,)
        The loop's own torque TV along the references, without noise (N m).
    tv_noise : ndarray (K,)
        The measurement noise's expected torque TV over the run (N m).
    noise_rms : ndarray (K,)
        The torque noise RMS (N m).
    fastest_pole : float
        The estimator's largest |pole| (1/s; 0 without an estimator).
    ratios : dict
        {quantity of :data:`QUANTITIES`: its worst ratio to its limit}: the TV (run + noise) over
        ``tv_limit``, the RMS over ``rms_limit``, the pole over ``pole_limit``; inf for an unstable loop.
    """

    tv_run: np.ndarray
    tv_noise: np.ndarray
    noise_rms: np.ndarray
    fastest_pole: float
    ratios: dict

    @property
    def fits(self) -> bool:
        """Every ratio at most 1."""
        return all(r <= 1.0 for r in self.ratios.values())

    @property
    def worst(self) -> float:
        """The largest ratio."""
        return max(self.ratios.values())

    @property
    def binding(self) -> str:
        """The quantity with the largest ratio."""
        return max(self.ratios, key=self.ratios.get)

    def _dict_fields(self) -> dict:
        """Units in the key names, the ratios and the verdict."""
        fin = lambda v: [None if not math.isfinite(x) else float(x) for x in np.ravel(v)]  # noqa: E731
        return {"tv_run_Nm": fin(self.tv_run), "tv_noise_Nm": fin(self.tv_noise), "noise_rms_Nm": fin(self.noise_rms),
                "fastest_pole": self.fastest_pole,
                "ratios": {k: (None if not math.isfinite(v) else float(v)) for k, v in self.ratios.items()},
                "fits": self.fits, "binding": self.binding}


def predict_torques(sources, budget: TorqueBudget, sample_time: float, hold: str = "zoh",
                    run: bool = True) -> list:
    """The torque each design's sampled loop predicts against `budget` (module notes), the runs batched.

    Parameters
    ----------
    sources : sequence of LoopParameters or udesmc.control.Controller
        The designs (their linear parts, the switching term linearised), all with the same joints and states.
    budget : TorqueBudget
    sample_time : float
        T_s (s).
    hold : {"zoh", "foh"}
        The estimators' hold.
    run : bool
        False: the loop is not driven along the references (``tv_run`` is 0), so the TV ratio is the noise's
        alone, a lower bound of the full one (a cheap first screen).

    Returns
    -------
    list of TorquePrediction
        In the order of `sources`; a loop unstable on M has infinite TV and RMS.

    Raises
    ------
    DesignError
        For a budget that does not fit the designs' joints, or designs of different sizes.
    """
    from ..config.reference import reference
    from .loop import compose, realisation
    from .noise import noise_system, row_norms

    M = np.asarray(budget.input_matrix, dtype=float)
    sigma = float(budget.sigma)
    tv_lim = np.asarray(budget.tv_limit, dtype=float)
    load = M @ np.asarray(budget.load_torque, dtype=float)
    steps = int(round(budget.duration / sample_time))
    out, live = [], []
    for src in sources:
        real = realisation(src, True)
        K, n = real.n_joints, real.n_states
        if M.shape != (K, K) or tv_lim.shape != (K,) or load.shape != (K,):
            raise DesignError(f"torque budget: input matrix {M.shape}, {tv_lim.size} TV limits and {load.size} load "
                              f"torques for a design of {K} joints")
        poles = np.concatenate([np.linalg.eigvals(a) for a in real.A_e]) if real.A_e.shape[-1] else np.zeros(0)
        pole = float(np.max(np.abs(poles))) if poles.size else 0.0
        loop = compose(real, M, sample_time=sample_time, hold=hold)
        if np.max(np.abs(np.linalg.eigvals(loop.A))) >= 1.0:
            inf = np.full(K, np.inf)
            out.append(TorquePrediction(inf, inf, inf, pole, {QUANTITIES[0]: np.inf, QUANTITIES[1]: np.inf,
                                                              QUANTITIES[2]: pole / budget.pole_limit}))
            continue
        var, dvar = row_norms(*noise_system(real, M, sample_time, hold)[:4])
        noise_rms = sigma * np.sqrt(var)
        tv_noise = (steps - 1) * math.sqrt(2.0 / math.pi) * sigma * np.sqrt(dvar)
        L = np.zeros((K, K * n))
        for j in range(K):
            L[j, j * n:(j + 1) * n] = real.law[j]
        out.append(TorquePrediction(np.zeros(K), tv_noise, noise_rms, pole, {}))
        live.append((len(out) - 1, loop, L, real.feedforward, real.torque_map()))
    if run and live:
        # x_{k+1} = A x_k + B r_k + E d, tau_k = T (law x_k + ff r_k), from rest, every design at once
        t = np.arange(steps) * sample_time
        pos, vel, acc = reference(budget.reference, t)
        r = np.stack([pos, vel, acc], axis=-1)                                 # (steps, K, 3): B's columns
        A = np.stack([x[1].A for x in live])
        BE = np.stack([np.concatenate([x[1].B, (x[1].E @ load)[:, None]], axis=1) for x in live])
        L = np.stack([x[2] for x in live])
        u = np.concatenate([r.reshape(steps, -1), np.ones((steps, 1))], axis=1)
        x = np.zeros(A.shape[:2])
        a = np.empty((steps,) + L.shape[:2])
        for k in range(steps):
            a[k] = np.einsum("cjm,cm->cj", L, x)
            x = np.einsum("cmn,cn->cm", A, x) + BE @ u[k]
        for c, (i, _, _, ff, T) in enumerate(live):
            tau = (a[:, c] + np.einsum("jq,kjq->kj", ff, r)) @ T.T
            out[i] = TorquePrediction(np.sum(np.abs(np.diff(tau, axis=0)), axis=0), out[i].tv_noise,
                                      out[i].noise_rms, out[i].fastest_pole, {})
    for i, p in enumerate(out):
        if not p.ratios:
            out[i] = TorquePrediction(p.tv_run, p.tv_noise, p.noise_rms, p.fastest_pole,
                                      {QUANTITIES[0]: float(np.max((p.tv_run + p.tv_noise) / tv_lim)),
                                       QUANTITIES[1]: float(np.max(p.noise_rms) / budget.rms_limit),
                                       QUANTITIES[2]: p.fastest_pole / budget.pole_limit})
    return out


def predict_torque(source, budget: TorqueBudget, sample_time: float, hold: str = "zoh") -> TorquePrediction:
    """The torque one design's sampled loop predicts against `budget` (:func:`predict_torques` of one).

    Parameters
    ----------
    source : LoopParameters or udesmc.control.Controller
    budget : TorqueBudget
    sample_time : float
        T_s (s).
    hold : {"zoh", "foh"}

    Returns
    -------
    TorquePrediction

    Raises
    ------
    DesignError
        For a budget that does not fit the design's joints.
    """
    return predict_torques([source], budget, sample_time, hold)[0]
