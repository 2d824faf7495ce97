"""The one verdict rule of a run: stable, inside the bounds, smooth.

Every place that judges a run (``udesmc simulate``'s verdict line and JSON, a campaign's success
rates, ``udesmc tune`` and the report) calls :func:`judge` on a
:class:`~udesmc.sim.results.TrackingResult`, or :func:`judge_measures` on the measures a campaign
keeps of it (:func:`verdict_measures`), so "stable" means the same everywhere. The rule, with its
thresholds (module constants, stated in the report):

* **inside the bounds**: the run never left the scenario's state bounds (and stayed finite).
* **stable**: inside the bounds, and, judged on the whole run, (a) over its last tenth every joint's
  |e_i| stays below its reference amplitude A_i and has not grown beyond :data:`GROWTH_LIMIT` times
  its largest before, and (b) the run is not in a saturated limit cycle: some joint's applied torque
  at the limit in more than :data:`CYCLE_SHARE` of the samples of the last tenth, or of at least
  :data:`CYCLE_TENTHS` of the run's ten tenths, is one, however quiet its error (a start or a stop
  that saturates for part of one tenth is not).
* **smooth**: the share of samples with some joint's applied torque at the limit is at most
  :data:`AT_LIMIT_SHARE`, and every joint's total variation of the applied torque is at most
  :data:`TV_RATIO` times that of the reference torque (:func:`reference_torque`: the torque that
  holds the plant exactly on the references; a joint's own reference TV is floored at
  :data:`TV_FLOOR` of the largest joint's, so a joint the references barely load is not judged
  against almost nothing).

A run **passes** when it is stable (hence inside the bounds) and smooth.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..util import ToDict

__all__ = ["Verdict", "judge", "judge_measures", "verdict_measures", "reference_torque", "reference_states",
           "at_limit", "reference_at", "reference_tv", "reference_samples", "REFERENCE_STRIDE", "ROW_MEASURES", "GROWTH_LIMIT", "CYCLE_SHARE", "CYCLE_TENTHS", "AT_LIMIT_SHARE", "TV_RATIO", "TV_FLOOR", "THRESHOLDS",
           "rule_text"]

#: Stable: the last tenth's largest |e_i| at most this many times its largest before.
GROWTH_LIMIT = 2.0
#: A tenth of the run is "at the limit" when some joint's torque is at the limit in more than this share of its samples.
CYCLE_SHARE = 0.5
#: Stable: fewer tenths than this at the limit (and not the last one).
CYCLE_TENTHS = 3
#: Smooth: at most this share of the samples with some joint's torque at the limit.
AT_LIMIT_SHARE = 0.25
#: Smooth: each joint's torque total variation at most this many times the reference torque's.
TV_RATIO = 20.0
#: A joint's reference torque TV is taken at least this fraction of the largest joint's.
TV_FLOOR = 0.1
#: The reference torque's total variation is summed over every this-many samples (it is smooth between them).
REFERENCE_STRIDE = 5
#: The thresholds by name (what the report and the JSON state).
THRESHOLDS = {"growth_limit": GROWTH_LIMIT, "cycle_share": CYCLE_SHARE, "cycle_tenths": CYCLE_TENTHS,
              "at_limit_share": AT_LIMIT_SHARE, "tv_ratio": TV_RATIO, "tv_floor": TV_FLOOR}


def rule_text() -> str:
    """The verdict rule in one paragraph, with its thresholds (what the report and the CLI help print).

    Returns
    -------
    str
    """
    return (f"stable: inside the bounds, the error over the last tenth below the reference amplitude and at most "
            f"{GROWTH_LIMIT:g} x its largest before, and no saturated limit cycle (some torque at the limit in more "
            f"than {100 * CYCLE_SHARE:g} % of the samples of the last tenth of the run, or of {CYCLE_TENTHS} of its "
            f"tenths); smooth: some torque at the limit in at most {100 * AT_LIMIT_SHARE:g} % of the "
            f"samples, and every joint's torque total variation at most {TV_RATIO:g} x the reference torque's "
            f"(the torque that holds the plant exactly on the references; a joint's floored at "
            f"{100 * TV_FLOOR:g} % of the largest joint's)")


def at_limit(tau, limit: float) -> np.ndarray:
    """Per sample: whether some joint's applied torque is at the limit, ``|tau_i| >= limit (1 - 1e-9)``.

    Parameters
    ----------
    tau : array_like (m, K)
        Applied (saturated) torques (N m).
    limit : float
        The actuator limit (N m).

    Returns
    -------
    ndarray (m, K) of bool
        Per sample and joint.

    Examples
    --------
    >>> from udesmc.sim.verdict import at_limit
    >>> at_limit([[10.0, 0.0], [-3.0, -10.0]], 10.0).any(axis=1).tolist()
    [True, True]
    """
    return np.abs(np.asarray(tau, dtype=float)) >= float(limit) * (1.0 - 1e-9)


def reference_states(robot, pos, vel) -> np.ndarray:
    """The plant's states (q, qd) (T, 2N) on the joint references, base at rest and momentum zero.

    The base pose is left at the origin (the joint block of H* does not depend on it) and the base
    rates are those of zero momentum from rest: ``v_b = -H_bb^-1 H_bj theta_dot``.

    Parameters
    ----------
    robot : SpaceRobot
    pos, vel : array_like (T, K)
        Reference joint angles (rad) and rates (rad/s).

    Returns
    -------
    ndarray (T, 2N)
    """
    from ..model.nominal import joint_trajectory_configurations

    N, K = robot.n_dof, robot.n_joints
    q = joint_trajectory_configurations(robot, pos)
    H = robot.mass_matrix(q)
    vel = np.asarray(vel, dtype=float)
    vb = -np.linalg.solve(H[:, :N - K, :N - K], (H[:, :N - K, N - K:] @ vel[..., None]))[..., 0]
    return np.concatenate([q, np.concatenate([vb, vel], axis=1)], axis=1)


def reference_torque(setup, t) -> np.ndarray:
    """The torque that holds the true plant exactly on the references: ``H*(theta_d) (theta_d'' - g)`` (N m).

    g is the joints' acceleration at zero controller torque on the reference (velocity terms, the
    scenario's load torque and its Eq. (40) term at the reference angles).

    Parameters
    ----------
    setup : ScenarioSetup
        The run's setup (its true plant, load, perturbation and references).
    t : array_like (m,)
        Times (s).

    Returns
    -------
    ndarray (m, K)
    """
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    t = np.asarray(t, dtype=float)
    pos, vel, acc = setup.reference(t)
    x = reference_states(robot, pos, vel)
    Q = np.zeros((len(t), N))
    Q[:, N - K:] = setup.load_torque
    g = robot.rhs(x, Q, perturbation=setup.perturbation)[:, 2 * N - K:]
    return np.einsum("nij,nj->ni", robot.generalized_inertia(x[:, :N]), acc - g)


def reference_at(result) -> np.ndarray:
    """:func:`reference_torque` of a run at the samples :func:`verdict_measures` takes it at: every
    :data:`REFERENCE_STRIDE`-th of the run's torque samples, and the last (N m).

    Runs of one plant and scenario that reached as many samples share it (a campaign's designs of one
    run), so a caller may compute it once for them and give it to :func:`verdict_measures`.

    Parameters
    ----------
    result : TrackingResult
        Its torque samples, times (s) and setup.

    Returns
    -------
    ndarray (s, K)
    """
    m = len(result.tau)
    if not m:
        return np.zeros((0, result.error.shape[1]))
    return reference_torque(result.setup, np.asarray(result.t, dtype=float)[reference_samples(m)])


def reference_tv(reference, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference torque's total variation per joint, and what a run's is divided by (floored at
    :data:`TV_FLOOR` of the largest joint's; ones when the reference torque is constant).

    Parameters
    ----------
    reference : array_like (s, K)
        The reference torque at the samples its total variation is taken over (N m; :func:`reference_at`).
    n_joints : int
        K.

    Returns
    -------
    tv_reference, floored : ndarray (K,)
        (N m).

    Examples
    --------
    >>> from udesmc.sim.verdict import reference_tv
    >>> [x.tolist() for x in reference_tv([[0.0, 0.0], [2.0, 0.1], [0.0, 0.1]], 2)]
    [[4.0, 0.1], [4.0, 0.4]]
    """
    ref = np.asarray(reference, dtype=float)
    tv_ref = np.sum(np.abs(np.diff(ref, axis=0)), axis=0) if len(ref) > 1 else np.zeros(n_joints)
    floor = (np.maximum(tv_ref, TV_FLOOR * tv_ref.max()) if tv_ref.size and tv_ref.max() > 0
             else np.ones(n_joints))
    return tv_ref, floor


def reference_samples(n_samples: int) -> np.ndarray:
    """The sample indices the reference torque's total variation is taken at in a run of `n_samples` torque
    samples: every :data:`REFERENCE_STRIDE`-th, and the last.

    Parameters
    ----------
    n_samples : int

    Returns
    -------
    ndarray of int
    """
    return np.unique(np.r_[np.arange(0, n_samples, REFERENCE_STRIDE), n_samples - 1])


#: The measures a campaign row keeps of a run (:func:`verdict_measures`), scalar each.
ROW_MEASURES = ("end_error", "growth", "limit_tenths", "last_tenth_share", "at_limit_share", "tv_ratio")


def verdict_measures(result, reference=None) -> dict:
    """The measures :func:`judge_measures` reads, of one run (what a campaign row keeps of it).

    Parameters
    ----------
    result : TrackingResult
        Its applied torques ``tau`` (m, K) (N m), errors (rad), times (s), divergence message and setup
        (torque limit, reference amplitudes, plant).
    reference : array_like (s, K), optional
        The reference torque at the samples its total variation is taken over (N m; at most the run's
        torque samples are used); default :func:`reference_at`.

    Returns
    -------
    dict
        ``end_error`` (largest |e_i| / A_i over the last tenth), ``growth`` (largest ratio of the last
        tenth's |e_i| to its largest before), ``limit_tenths`` (tenths of the run with some torque at the
        limit in more than :data:`CYCLE_SHARE` of their samples), ``last_tenth_share`` (the share of the
        last tenth's samples with some torque at the limit), ``at_limit_share`` (share of samples with some torque at the
        limit), ``tv_ratio`` (largest per-joint torque TV over the reference torque's, floored as the
        module says), ``tv_tau`` and ``tv_reference`` (per joint, N m), ``diverged`` (bool),
        ``diverged_at`` (s or None); NaN for what a diverged run does not define.
    """
    nan = float("nan")
    tau = np.asarray(result.tau, dtype=float)
    limit = float(result.setup.saturation)
    hit = at_limit(tau, limit) if len(tau) else np.zeros((0, result.error.shape[1]), dtype=bool)
    m = hit.shape[0]
    K = result.error.shape[1]
    out = {"diverged": result.diverged is not None, "diverged_at": float(result.t[-1]) if result.diverged else None,
           "at_limit_share": float(hit.any(axis=1).mean()) if m else 0.0}
    tv = np.sum(np.abs(np.diff(tau, axis=0)), axis=0) if m > 1 else np.zeros(K)
    ref = reference_at(result) if reference is None else np.asarray(reference, dtype=float)[:m]
    tv_ref, floor = reference_tv(ref, K)
    out.update(tv_tau=tv.tolist(), tv_reference=tv_ref.tolist(), tv_ratio=float(np.max(tv / floor)))
    n_s = m // 10
    shares = [float(hit[i * n_s:(i + 1) * n_s].any(axis=1).mean()) for i in range(10)] if n_s else [0.0]
    out.update(limit_tenths=int(sum(x > CYCLE_SHARE for x in shares)), last_tenth_share=shares[-1])
    if result.diverged:
        out.update(end_error=nan, growth=nan)
        return out
    e = np.abs(np.asarray(result.error, dtype=float))
    amp = np.abs(np.asarray(result.setup.scenario.reference.amplitude, dtype=float))
    amp = np.where(amp > 0, amp, amp.max() if amp.max() > 0 else 1.0)
    n = e.shape[0]
    cut = min(n - 1, max(1, (9 * n) // 10))
    late = e[cut:].max(axis=0)
    early = np.maximum(e[:cut].max(axis=0), 1e-3 * amp)
    out.update(end_error=float(np.max(late / amp)), growth=float(np.max(late / early)))
    return out


@dataclass(frozen=True)
class Verdict(ToDict):
    """What one run did, by the module's rule (its thresholds in :data:`THRESHOLDS`).

    Parameters
    ----------
    name : str
        The run's controller (design) name.
    inside_bounds : bool
        Never left the scenario's bounds.
    stable : bool
        Inside the bounds, error settled and not grown over the last tenth, no saturated limit cycle.
    smooth : bool
        Torque at the limit rarely, torque total variation near the reference torque's.
    reasons : tuple of str
        Each failed condition in a few words (empty when the run passes).
    measures : dict
        :func:`verdict_measures`.
    wall_s : float
        The run's own wall time (s).
    """

    name: str
    inside_bounds: bool
    stable: bool
    smooth: bool
    reasons: tuple
    measures: dict
    wall_s: float = 0.0

    @property
    def passes(self) -> bool:
        """Stable and smooth."""
        return self.stable and self.smooth

    @property
    def status(self) -> str:
        """``"diverged"`` (left the bounds), ``"unstable"`` (inside them, not stable) or ``"stable"``."""
        if not self.inside_bounds:
            return "diverged"
        return "stable" if self.stable else "unstable"

    def line(self) -> str:
        """One line for a terminal: the status, the measures it rests on, and the failed conditions.

        Returns
        -------
        str
        """
        m = self.measures
        if not self.inside_bounds:
            head = f"{self.name}: diverged at t = {m['diverged_at']:.6g} s"
        else:
            head = (f"{self.name}: {self.status}, {'smooth' if self.smooth else 'not smooth'}; error over the last tenth up to {m['end_error']:.3g} A, "
                    f"{m['growth']:.3g} x its largest before")
        if self.reasons:
            head += " - " + "; ".join(self.reasons)
        else:
            head += (f"; torque at the limit {100 * m['at_limit_share']:.3g} % of samples, torque TV "
                     f"{m['tv_ratio']:.3g} x the reference torque's")
        return head + f" (wall {self.wall_s:.3g} s)"

    def _dict_fields(self) -> dict:
        """Plain data (JSON-ready): the fields, ``status``, ``passes`` and the thresholds.

        Returns
        -------
        dict
        """
        d = dataclasses.asdict(self)
        d.update(status=self.status, passes=self.passes, thresholds=dict(THRESHOLDS), reasons=list(self.reasons))
        return d


def judge_measures(m: dict, name: str = "", wall_s: float = 0.0) -> Verdict:
    """The :class:`Verdict` of a run's measures (:func:`verdict_measures`): the module's rule.

    Parameters
    ----------
    m : dict
        ``diverged``, ``end_error``, ``growth``, ``limit_tenths``, ``last_tenth_share``, ``at_limit_share``,
        ``tv_ratio``
        (and optionally ``diverged_at``, ``tv_tau``, ``tv_reference``).
    name : str
        The run's name.
    wall_s : float
        Its wall time (s).

    Returns
    -------
    Verdict

    Examples
    --------
    >>> from udesmc.sim.verdict import judge_measures
    >>> v = judge_measures({"diverged": False, "end_error": 0.05, "growth": 0.1, "limit_tenths": 10,
    ...                     "last_tenth_share": 0.9, "at_limit_share": 0.9, "tv_ratio": 40.0})
    >>> v.stable, v.smooth, v.status
    (False, False, 'unstable')
    """
    reasons = []
    inside = not bool(m["diverged"])
    if not inside:
        reasons.append("left the bounds")
    settled = inside and m["end_error"] < 1.0 and m["growth"] <= GROWTH_LIMIT
    if inside and not settled:
        reasons.append("error over the last tenth not below A or grown" if m["end_error"] >= 1.0
                       else f"error grew {m['growth']:.3g} x over the last tenth")
    cycle = m["last_tenth_share"] > CYCLE_SHARE or m["limit_tenths"] >= CYCLE_TENTHS
    if cycle:
        reasons.append(f"saturated limit cycle ({m['limit_tenths']} tenths of the run at the torque limit)")
    stable = inside and settled and not cycle
    busy = m["at_limit_share"] > AT_LIMIT_SHARE
    if busy:
        reasons.append(f"torque at the limit {100 * m['at_limit_share']:.3g} % of samples")
    rough = not (m["tv_ratio"] <= TV_RATIO)
    if rough:
        reasons.append(f"torque TV {m['tv_ratio']:.3g} x the reference torque's")
    return Verdict(name=name, inside_bounds=inside, stable=stable, smooth=not busy and not rough,
                   reasons=tuple(reasons), measures=dict(m), wall_s=float(wall_s))


def judge(result, reference=None) -> Verdict:
    """The :class:`Verdict` of one :class:`~udesmc.sim.results.TrackingResult` (the module's rule).

    Parameters
    ----------
    result : TrackingResult
    reference : array_like (m, K), optional
        The reference torque (N m), as :func:`verdict_measures` takes it.

    Returns
    -------
    Verdict
    """
    return judge_measures(verdict_measures(result, reference), result.controller, float(result.wall_s))
