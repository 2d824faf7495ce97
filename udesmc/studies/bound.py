"""The torque limit bracketed from both sides: what no controller with |tau| <= limit can do better than
(a linear programme, :func:`lower_bound`) and what one can achieve (direct optimal control, re-simulated:
:mod:`udesmc.studies.optimal`), per window of the run and per joint.

A lower bound is only as absolute as its assumptions, so :class:`LowerBound` carries them as data: the
window over which max |e| is taken, the state the plant starts from, the time at which the bound is set
(the FIRST time the optimum is reached) and the grid, with a flag where a per-joint value is below what
that grid can resolve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..util import to_jsonable
from .optimal import (DEFAULT_INITIAL_STATE, INITIAL_STATES, START_WINDOW_S, STOP_LEAD_S, WINDOWS, Achievable,
                      window_span)

__all__ = ["LowerBound", "Achievable", "Bracket", "lower_bound", "limit_brackets", "window_span", "shipped_lower_path",
           "WINDOWS", "INITIAL_STATES", "DEFAULT_INITIAL_STATE", "START_WINDOW_S", "STOP_LEAD_S", "TorqueLimitBound", "torque_limit_bound",
           "min_max_tracking_error", "tracking_torque"]

@dataclass(frozen=True)
class LowerBound:
    """No controller with |tau_i| <= limit makes a Table 5 entry smaller, under the stated assumptions.

    Attributes
    ----------
    window : str
        "whole", "start", "stop" or "tracking" (:func:`window_span`).
    window_s : (float, float)
        The span over which max |e| is taken (s).
    initial_state : str
        "rest" (at rest at q = 0 at t = 0, as the scenario starts) or "on_reference" (on the reference's
        angle and rate at the window's start).
    row_percent : float
        No controller makes every entry of a Table 5 row (max_t |e_i| / A_i over the window) smaller (%).
    per_joint_percent : ndarray (K,)
        No controller makes joint i's entry smaller (%).
    per_joint_resolved : ndarray (K,) of bool
        False where the value is at or below the grid's resolution (a_i h^2, see :func:`lower_bound`):
        there the grid cannot tell a small positive bound from zero.
    set_time_s : float
        The first time the row's optimum is reached (s): max |e| counted only up to this time already
        gives `row_percent`.
    grid_step_s : float
        The row's grid step h (s).
    direction : ndarray (K,)
        The joint-space direction u (unit vector) that gives `row_percent`.
    accel_limit : float
        The bound a on |d^2/dt^2 u^T theta| (rad/s^2) over the programme's horizon.
    per_joint_grid_step_s : float
        The per-joint grid step (s).
    per_joint_accel_limit : ndarray (K,)
        a_i for the joint's own direction (rad/s^2).
    """

    window: str
    window_s: tuple
    initial_state: str
    row_percent: float
    per_joint_percent: np.ndarray
    per_joint_resolved: np.ndarray
    set_time_s: float
    grid_step_s: float
    direction: np.ndarray
    accel_limit: float
    per_joint_grid_step_s: float = float("nan")
    per_joint_accel_limit: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_dict(self) -> dict:
        """Plain JSON data; keys as the field names (units in the names: _percent, _s; accel in rad/s^2).

        Returns
        -------
        dict
            Every field, made JSON-ready by :func:`udesmc.util.to_jsonable`.
        """
        return to_jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})


@dataclass(frozen=True)
class Bracket:
    """The torque limit bracketed: [lower.row_percent, achievable.row_percent] for one window.

    Attributes
    ----------
    window : str
        ``"whole"``, ``"start"``, ``"stop"`` or ``"tracking"``.
    lower : LowerBound
        What no controller under the limit can beat.
    achievable : udesmc.studies.optimal.Achievable or None
        What an optimal-control torque programme achieves, re-simulated; None when not computed.
    missing_reason : str
        Why `achievable` is None (empty otherwise).
    """

    window: str
    lower: LowerBound
    achievable: Achievable | None
    missing_reason: str

    def to_dict(self) -> dict:
        """Plain JSON data: window, lower (dict), achievable (dict or None), missing_reason.

        Returns
        -------
        dict
        """
        return {"window": self.window, "lower": self.lower.to_dict(),
                "achievable": None if self.achievable is None else self.achievable.to_dict(),
                "missing_reason": self.missing_reason}


def min_max_tracking_error(zd, accel_limit: float, dt, *, z0: float = 0.0, v0: float = 0.0, count=None):
    """Smallest max_k |z_k - zd_k| over trajectories with |z''| <= accel_limit (linear programme).

    The grid starts at z_0 = `z0` with rate `v0`; its steps are `dt` (s; a scalar, or (n - 1,) steps
    h_k for a non-uniform grid). |z''| <= a implies, for the mean rates over adjacent intervals,
    |(z_{k+1} - z_k) / h_k - (z_k - z_{k-1}) / h_{k-1}| <= a (h_{k-1} + h_k) / 2 (their difference is
    the integral of z'' against a hat of that area; for a uniform grid: second differences <= a h^2),
    and |z_1 - z_0 - v0 h_0| <= a h_0^2 / 2, so the optimum is a lower bound for the continuous
    problem. The maximum is taken over the nodes where `count` (bool mask) is True (default all).

    Parameters
    ----------
    zd : array_like (n,)
        The target on the grid's nodes (rad, or any unit of z).
    accel_limit : float
        The bound a on |z''| (unit of z per s^2).
    dt : float or array_like (n - 1,)
        The grid's step(s) (s).
    z0 : float
        z at the first node.
    v0 : float
        z' at the first node (unit of z per s).
    count : array_like (n,) of bool, optional
        The nodes where |z - zd| counts; default all.

    Returns
    -------
    tuple or None
        (optimum, z (n,)): the smallest max |z_k - zd_k| and a trajectory reaching it; None if the
        solver fails.

    Examples
    --------
    A ramp of slope v from rest: the lag cannot drop below v^2 / (2 a).

    >>> import numpy as np
    >>> from udesmc.studies.bound import min_max_tracking_error
    >>> t = np.arange(0.0, 3.0, 0.001)
    >>> e, _ = min_max_tracking_error(0.5 * t, 2.0, 0.001)
    >>> abs(e - 0.5 ** 2 / (2 * 2.0)) < 1e-3
    True
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    zd = np.asarray(zd, dtype=float)
    n, a = zd.size, float(accel_limit)
    h = np.broadcast_to(np.asarray(dt, dtype=float), (max(n - 1, 0),))
    cnt = np.ones(n, dtype=bool) if count is None else np.asarray(count, dtype=bool)
    if n < 2 or not cnt.any():
        return (0.0, np.full(n, float(z0)))
    idx = np.flatnonzero(cnt)
    m = idx.size
    rows, bounds = [], []
    if n > 2:
        h0, h1 = h[:-1], h[1:]
        s = 2.0 * h0 * h1 / (h0 + h1)           # row scale: uniform grids give 1, -2, 1 and a h^2
        D2 = sp.diags([s / h0, -(s / h0 + s / h1), s / h1], [0, 1, 2], shape=(n - 2, n))
        pad2 = sp.csr_matrix((n - 2, 1))
        rows += [sp.hstack([D2, pad2]), sp.hstack([-D2, pad2])]
        bounds += [a * h0 * h1] * 2
    S = sp.csr_matrix((np.ones(m), (np.arange(m), idx)), shape=(m, n))
    col = sp.csr_matrix(np.ones((m, 1)))
    d1 = sp.csr_matrix(([-1.0, 1.0], ([0, 0], [0, 1])), shape=(1, n))
    pad1 = sp.csr_matrix((1, 1))
    rows += [sp.hstack([S, -col]), sp.hstack([-S, -col]), sp.hstack([d1, pad1]), sp.hstack([-d1, pad1])]
    A_ub = sp.vstack(rows).tocsr()
    half = 0.5 * a * h[0] ** 2
    b_ub = np.concatenate(bounds + [zd[idx], -zd[idx], [half + v0 * h[0], half - v0 * h[0]]])
    A_eq = sp.csr_matrix(([1.0], ([0], [0])), shape=(1, n + 1))
    c = np.zeros(n + 1)
    c[-1] = 1.0
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[float(z0)], bounds=[(None, None)] * n + [(0, None)],
                  method="highs")
    return (float(res.x[-1]), res.x[:n]) if res.success else None


def _set_index(zd, a, h, z0, v0, count, optimum, rtol=1e-5):
    """The smallest node index k such that the programme on nodes 0..k alone reaches `optimum` (bisection)."""
    tol = rtol * optimum + 1e-12
    idx = np.flatnonzero(count)
    h = np.broadcast_to(np.asarray(h, dtype=float), (zd.size - 1,))
    lo, hi = 0, idx.size - 1          # the answer is idx[j] for the smallest j that reaches the optimum
    while lo < hi:
        mid = (lo + hi) // 2
        k = idx[mid]
        r = min_max_tracking_error(zd[:k + 1], a, h[:k], z0=z0, v0=v0, count=count[:k + 1])
        if r is not None and r[0] >= optimum - tol:
            hi = mid
        else:
            lo = mid + 1
    return int(idx[lo])


class _AlongReference:
    """The model along the reference on a fine grid: H*^-1, the zero-torque joint acceleration g (velocity
    terms and load torque), the references, and the Eq. (40) worst case."""

    def __init__(self, setup, h: float):
        from ..model.nominal import joint_trajectory_configurations

        sc = setup.scenario
        robot = setup.true_robot
        N, K = robot.n_dof, robot.n_joints
        n = int(round(sc.duration / h))
        if n < 2 or abs(n * h - sc.duration) > 1e-9 * sc.duration:
            raise ConfigError("", "dt", h, f"the duration {sc.duration} s must be a whole number of steps")
        self.h = sc.duration / n
        t = np.arange(n + 1) * self.h
        self.t = t
        self.setup = setup
        # the references from the left at the stop: a node at the stop still moves (its right limit is held)
        self.pos, self.vel, _ = setup.reference(np.minimum(t, np.nextafter(sc.duration, 0.0)))
        q = joint_trajectory_configurations(robot, self.pos)
        H = robot.mass_matrix(q)
        vb = -np.linalg.solve(H[:, :N - K, :N - K], (H[:, :N - K, N - K:] @ self.vel[..., None]))[..., 0]
        x = np.concatenate([q, np.concatenate([vb, self.vel], axis=1)], axis=1)
        Q = np.zeros((len(t), N))
        Q[:, N - K:] = setup.load_torque
        self.g = robot.rhs(x, Q, perturbation=None)[:, 2 * N - K:]
        self.pert = np.zeros(K) if setup.perturbation is None else np.abs(np.asarray(setup.perturbation[0], float))
        self.Minv = np.linalg.inv(robot.generalized_inertia(q))
        self.lim = float(setup.saturation)
        self.amp = np.asarray(sc.reference.amplitude, dtype=float)
        self.stop = float(sc.reference.stop_time)

    def rate_before(self, t0: float) -> np.ndarray:
        """The reference rate arriving at t0 (its limit from the left; rad/s): a plant on the reference
        at t0 moves with it, also at the stop."""
        tt = np.nextafter(t0, -np.inf) if t0 > 0 else 0.0
        return self.setup.reference(tt)[1]

    def accel(self, u, sel=slice(None)) -> float:
        """a(u) = max_t (limit ||H*^-1 u||_1 + |u^T g|) + sum_i |u_i| amplitude_i over the nodes `sel` (rad/s^2)."""
        return float(np.max(self.lim * np.abs(self.Minv[sel] @ u).sum(axis=1) + np.abs(self.g[sel] @ u))
                     + self.pert @ np.abs(u))


def _directions(ref: _AlongReference, step: int) -> list:
    """Candidate directions: the heaviest eigenvector of H* at the start and the stop, and the maximisers
    of the ramp formulas (u^T v)^2 / (2 a ||u||_1) (from rest) and (u^T v)^2 / (8 a ||u||_1) (the stop),
    evaluated on the row's grid (every `step`-th node)."""
    from scipy.optimize import minimize

    K = ref.amp.size
    sub = slice(None, None, 10 * step)                     # every 10th configuration of the row's grid
    Msub, gsub = ref.Minv[sub], ref.g[sub]
    tc = ref.t[::step]
    k_stop = max(int(np.searchsorted(tc, ref.stop)) - 1, 0) * step   # the row's last node before the stop

    def ramp(u, k, div):
        u = u / np.linalg.norm(u)
        a = np.max(ref.lim * np.abs(Msub @ u).sum(axis=1) + np.abs(gsub @ u)) + ref.pert @ np.abs(u)
        return -(u @ ref.vel[k]) ** 2 / (div * a * np.abs(u).sum())

    cands = [np.linalg.eigh(np.linalg.inv(ref.Minv[k]))[1][:, -1] for k in (0, k_stop)]
    for k, div in ((0, 2.0), (k_stop, 8.0)):
        best = min((minimize(ramp, np.random.default_rng(s).normal(size=K), args=(k, div), method="Nelder-Mead",
                             options={"maxiter": 3000, "xatol": 1e-7, "fatol": 1e-12}) for s in range(6)),
                   key=lambda r: r.fun)
        cands.append(best.x / np.linalg.norm(best.x))
    return cands


#: the per-joint grid is fine (the scenario's sample time) within this long of the start of the
#: programme and of the stop, coarse (the row's step) in between (s)
FINE_ZONE_S = 1.0


def _joint_nodes(ref: _AlongReference, step: int, t_first: float, t_last: float) -> np.ndarray:
    """Node indices of the per-joint grid: fine in [t_first, t_first + START_WINDOW_S] and within
    FINE_ZONE_S of the stop, every `step`-th node elsewhere."""
    t = ref.t
    fine = (t <= t_first + START_WINDOW_S) | (np.abs(t - ref.stop) <= FINE_ZONE_S)
    k = np.arange(t.size)
    keep = fine | (k % step == 0)
    keep &= (t >= t_first - 1e-12) & (t <= t_last + 1e-12)
    return np.flatnonzero(keep)


def _programme(ref: _AlongReference, u, nodes, span, initial_state: str):
    """The LP for direction u on the nodes `nodes` (indices into `ref`'s grid): (error bound in rad along
    u per ||u||_1, a, z, LP arguments, node times) or None."""
    t_all = ref.t[nodes]
    t0, t1 = span
    eps = 1e-9 * max(1.0, t1)
    last = t1 >= ref.t[-1] - eps
    inside = (t_all >= t0 - eps) & ((t_all <= t1 + eps) if last else (t_all < t1 - eps))
    zd_all = ref.pos[nodes] @ u
    if initial_state == "rest":
        horizon = np.flatnonzero(t_all <= (t1 + eps if last else t1 - eps))
        z0, v0 = 0.0, 0.0
    else:
        horizon = np.flatnonzero(inside)
        z0, v0 = float(zd_all[horizon[0]]), float(ref.rate_before(float(t_all[horizon[0]])) @ u)
    sl = slice(horizon[0], horizon[-1] + 1)
    a = ref.accel(u, slice(nodes[horizon[0]], nodes[horizon[-1]] + 1))
    zd, count, times = zd_all[sl], inside[sl], t_all[sl]
    h = np.diff(times)
    opt = min_max_tracking_error(zd, a, h, z0=z0, v0=v0, count=count)
    if opt is None:
        return None
    return opt[0] / np.abs(u).sum(), a, opt[1], (zd, a, h, z0, v0, count, opt[0]), times


def _local_step(r) -> float:
    """The grid step (s) where programme result `r` first reaches its optimum (the larger adjacent step)."""
    zd, _, h, _, _, count, opt = r[3]
    err = np.where(count, np.abs(r[2] - zd), 0.0)
    k = int(np.argmax(err >= opt * (1 - 1e-6)))
    return float(max(h[max(k - 1, 0)], h[min(k, h.size - 1)]))


def _check_options(window, initial_state):
    if window not in WINDOWS:
        raise ConfigError("", "window", window, f"must be one of {', '.join(WINDOWS)}")
    if initial_state not in INITIAL_STATES:
        raise ConfigError("", "initial_state", initial_state, f"must be one of {', '.join(INITIAL_STATES)}")


def lower_bound(setup, window: str = "whole", initial_state: str | None = None, *, dt: float = 0.02,
                joint_dt: float | None = None, _ref=None, _cands=None) -> LowerBound:
    """Lower bound on Table 5 that ANY controller with |tau_i| <= limit obeys, over a window of the run.

    For a direction u in joint space, z = u^T theta obeys z'' = (H*^-1 u)^T tau + u^T g with g the
    joint acceleration at zero controller torque (velocity terms, load torque). Evaluated along the
    reference (q = q_d, the base velocity from zero momentum), |z''| <= a with
    a = max_t (limit ||H*^-1 u||_1 + |u^T g|) + sum_i |u_i| amplitude_i (Eq. 40 as its worst case: it
    changes sign every 0.05 rad of error). The smallest possible max_t |z - u^T theta_d| over the
    window under |z''| <= a is a linear programme on a grid of step h (second differences <= a h^2, a
    relaxation, so its optimum is a valid lower bound). As |u^T e| <= ||u||_1 max_i |e_i|,
    max_i max_t |e_i| >= optimum / ||u||_1. The row's directions: the heaviest eigenvectors of H* at
    the start and the stop and the maximisers of the ramp formulas; each joint's unit vector gives its
    own bound, on the finer grid `joint_dt`.

    What is not exact: the inertia and velocity terms are taken along the reference, so the bound is a
    first-order statement (it holds for errors small enough that q stays close to q_d).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant (reference, torque limit, load, Eq. 40 term).
    window : {"whole", "start", "stop", "tracking"}
        Where max |e| is taken (:func:`window_span`).
    initial_state : {"rest", "on_reference"}, optional
        "rest": the plant at rest at q = 0 at t = 0, as the scenario starts (the programme runs from t = 0
        and counts the window only). "on_reference": on the reference's angle and rate at the window's
        start (the programme runs over the window). Default :data:`DEFAULT_INITIAL_STATE` of the window.
    dt : float
        The row's grid step (s).
    joint_dt : float, optional
        The per-joint grid step (s); default the scenario's sample time.
    _ref, _cands : optional
        Internal: the precomputed quantities along the reference and the candidate directions,
        passed by :func:`limit_brackets` so several windows share them; leave unset.

    Returns
    -------
    LowerBound
        With ``set_time_s`` the first time the optimum is reached (bisection on the programme restricted
        to [start, T]) and ``per_joint_resolved`` False where a joint's bound (rad) is at or below
        a_i h^2, the scale of the grid's own relaxation (a ramp from rest lags v^2 / (2 a); the grid
        sees nothing of it when v <= a h / 2).

    Raises
    ------
    ConfigError
        For an unknown window or initial state, or a step that does not divide the duration.
    """
    initial_state = DEFAULT_INITIAL_STATE.get(window, "rest") if initial_state is None else initial_state
    _check_options(window, initial_state)
    sc = setup.scenario
    jdt = float(sc.sample_time if joint_dt is None else joint_dt)
    ratio = float(dt) / jdt
    step = int(round(ratio))
    if step < 1 or abs(step - ratio) > 1e-9 * ratio:
        raise ConfigError("", "dt", dt, f"must be a whole multiple of the per-joint step {jdt} s")
    ref = _ref if _ref is not None else _AlongReference(setup, jdt)
    span = window_span(sc, window)
    cands = _cands if _cands is not None else _directions(ref, step)
    K = ref.amp.size
    t_first = 0.0 if initial_state == "rest" else span[0]
    row_nodes = np.arange(0, ref.t.size, step)
    joint_nodes = _joint_nodes(ref, step, t_first, span[1])
    best = None
    for u in cands:
        r = _programme(ref, u, row_nodes, span, initial_state)
        if r is not None and (best is None or r[0] > best[0][0]):
            best = (r, u)
    per, per_ok, per_a = np.full(K, np.nan), np.zeros(K, dtype=bool), np.full(K, np.nan)
    for i, u in enumerate(np.eye(K)):
        r = _programme(ref, u, joint_nodes, span, initial_state)
        if r is not None:
            per[i], per_a[i] = 100.0 * r[0] / ref.amp[i], r[1]
            per_ok[i] = r[0] > r[1] * _local_step(r) ** 2
            if best is None or r[0] > best[0][0]:    # a joint alone may give a larger row bound
                best = (r, u)
    if best is None:
        raise RuntimeError("the linear programme failed for every direction")
    (e, a, _, args, times), u = best
    k_set = _set_index(*args)
    return LowerBound(window=window, window_s=span, initial_state=initial_state,
                      row_percent=100.0 * e / float(np.max(ref.amp)), per_joint_percent=per,
                      per_joint_resolved=per_ok, set_time_s=float(times[k_set]),
                      grid_step_s=float(times[1] - times[0]), direction=np.asarray(u, dtype=float),
                      accel_limit=float(a), per_joint_grid_step_s=ref.h, per_joint_accel_limit=per_a)


def tracking_torque(setup, span) -> float:
    """The largest |tau_i| (N m) that holds the joints exactly on the reference over `span` (s): H* (qdd_d - g)
    along the reference (g the acceleration at zero controller torque: velocity terms and load), plus
    Eq. (40)'s worst case |H*| amplitude. Below the limit, a controller that knows the plant can track there.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    span : (float, float)
        The time span [start, end) (s).

    Returns
    -------
    float
        The torque (N m); 0 for an empty span.
    """
    r = _AlongReference(setup, setup.scenario.sample_time * 10)
    acc = setup.reference(np.minimum(r.t, np.nextafter(setup.scenario.duration, 0.0)))[2]
    Hs = np.linalg.inv(r.Minv)
    need = np.abs(np.einsum("nij,nj->ni", Hs, acc - r.g)) + np.einsum("nij,j->ni", np.abs(Hs), r.pert)
    sel = (r.t >= span[0]) & (r.t < span[1])
    return float(need[sel].max()) if sel.any() else 0.0


def _lower_cache_path(setup, window: str, initial_state):
    """Cache file of :func:`limit_brackets`' lower bound for a window: keyed like the optimal-control cache
    (plant, scenario, window, initial state, the code of this module and of the model's derivation)."""
    import hashlib
    import json
    from importlib import resources

    from ..model.numeric import cache_dir
    from .optimal import _code_text, _scenario_blob

    robot = setup.true_robot
    code = hashlib.sha256(_code_text((resources.files("udesmc.studies") / "bound.py").read_bytes()).encode())
    blob = json.dumps({"structure": list(robot.params.structure), "params": [float(v) for v in robot.params.vector()],
                       "scenario": _scenario_blob(setup), "window": window, "initial_state": initial_state,
                       "code": code.hexdigest()[:16]}, sort_keys=True, default=str)
    return cache_dir() / "bound" / ("b" + hashlib.sha256(blob.encode()).hexdigest()[:20] + ".json")


def shipped_lower_path(setup, window: str, initial_state=None):
    """Where the package ships the lower bound of a window (``udesmc/data/bound/``): the embedded default
    configuration's, so its report need not solve the linear programmes (about 10 s) on a new machine.

    Parameters
    ----------
    setup : ScenarioSetup
    window : str
    initial_state : str, optional
        As in :func:`limit_brackets`.

    Returns
    -------
    Path
        The packaged file's path (it may not exist); its name is the cache key.
    """
    from pathlib import Path
    from importlib import resources

    return Path(str(resources.files("udesmc.data") / "bound" / _lower_cache_path(setup, window, initial_state).name))


def _read_lower(path) -> LowerBound | None:
    import json

    try:
        d = json.loads(path.read_text())
        arrays = ("per_joint_percent", "per_joint_resolved", "direction", "per_joint_accel_limit")
        d = {k: (np.asarray(v, dtype=bool if k == "per_joint_resolved" else float) if k in arrays else v)
             for k, v in d.items()}
        d["window_s"] = tuple(d["window_s"])
        return LowerBound(**d)
    except (OSError, ValueError, TypeError, KeyError):
        return None                               # missing, unreadable or of another format: computed again


def _cached_lower(setup, window: str, initial_state) -> LowerBound | None:
    """The cached lower bound, else the shipped one, else None."""
    got = _read_lower(_lower_cache_path(setup, window, initial_state))
    return got if got is not None else _read_lower(shipped_lower_path(setup, window, initial_state))


def _store_lower(setup, window: str, initial_state, lower: LowerBound) -> None:
    import json

    from ..util import atomic_write_text

    try:
        atomic_write_text(_lower_cache_path(setup, window, initial_state), json.dumps(lower.to_dict()))
    except OSError:
        pass                                      # an unwritable cache only costs the time


def limit_brackets(setup, windows=("whole", "start", "stop"), *, achievable: str = "cached",
                   initial_state: str | None = None) -> dict:
    """The torque limit bracketed per window: the lower bound and the achievable row.

    Parameters
    ----------
    setup : ScenarioSetup
    windows : sequence of str
        Window names (:data:`WINDOWS`).
    achievable : {"cached", "solve", "none"}
        "cached": read the cached optimal-control result only (never solves, so a report stays fast);
        "solve": solve what is not cached and cache it (needs the ``udesmc[bound]`` extra); "none".
    initial_state : {"rest", "on_reference"}, optional
        The lower bound's assumption; default per window (:data:`DEFAULT_INITIAL_STATE`: from rest for
        "whole" and "start", on the reference for "stop"), the same as the achievable side's.

    Returns
    -------
    dict
        {window: Bracket}.

    Raises
    ------
    ConfigError
        For an unknown window, initial state or `achievable` mode.
    """
    if achievable not in ("cached", "solve", "none"):
        raise ConfigError("", "achievable", achievable, "must be 'cached', 'solve' or 'none'")
    windows = tuple(windows)
    for w in windows:
        _check_options(w, initial_state or DEFAULT_INITIAL_STATE.get(w, "rest"))
    lows = {w: _cached_lower(setup, w, initial_state) for w in windows}
    missing = [w for w in windows if lows[w] is None]
    if missing:
        ref = _AlongReference(setup, float(setup.scenario.sample_time))
        step = int(round(0.02 / ref.h)) if 0.02 / ref.h >= 1 else 1
        cands = _directions(ref, step)
        for w in missing:
            lows[w] = lower_bound(setup, w, initial_state, dt=step * ref.h, joint_dt=ref.h, _ref=ref, _cands=cands)
            _store_lower(setup, w, initial_state, lows[w])
    out = {}
    for w in windows:
        lo = lows[w]
        ach, why = None, ""
        if achievable == "none":
            why = "The achievable side was not requested."
        else:
            from . import optimal
            between = (window_span(setup.scenario, "start")[1], window_span(setup.scenario, "stop")[0])
            ach, why = optimal.achievable(setup, w, solve=achievable == "solve",
                                          between_torque=tracking_torque(setup, between) if w == "whole" else None)
        out[w] = Bracket(window=w, lower=lo, achievable=ach, missing_reason="" if ach is not None else why)
    return out


@dataclass
class TorqueLimitBound:
    """The whole-run bound from rest (see :func:`torque_limit_bound`); :class:`LowerBound` carries more.

    Attributes
    ----------
    bound_percent : float
        Lower bound on max_i 100 max_t |e_i(t)| / A_i (%), over all controllers with |tau| <= limit.
    direction : ndarray (K,)
        The joint-space direction u (unit vector) that gives it.
    accel_limit : float
        The bound a on |d^2/dt^2 u^T theta| (rad/s^2).
    worst_time : float
        The FIRST time the optimum is reached (s).
    candidates : list of float
        The bounds of the candidate directions tried (%).
    per_joint_percent : ndarray (K,)
        The same bound for each joint alone (u = the joint's unit vector): no controller brings
        joint i's Table 5 entry below it (%).
    per_joint_time : ndarray (K,)
        NaN (a per-joint optimum is tied over many nodes).
    per_joint_resolved : ndarray (K,) of bool
        False where the per-joint bound is below the grid's resolution.
    """

    bound_percent: float
    direction: np.ndarray
    accel_limit: float
    worst_time: float
    candidates: list
    per_joint_percent: np.ndarray = None
    per_joint_time: np.ndarray = None
    per_joint_resolved: np.ndarray = None

    def to_dict(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Every field by name (arrays as they are).
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def torque_limit_bound(setup, dt: float = 0.02, joint_steps: int = 20) -> TorqueLimitBound:
    """The whole run from rest (:func:`lower_bound` with window "whole", initial state "rest").

    The per-joint bounds use a grid `joint_steps` times finer than `dt` (default 1 ms, where the old
    5 ms grid gave zeros for joints 2-6). ``worst_time`` is the first time
    the optimum is reached; ``per_joint_time`` is NaN (a per-joint optimum is tied over many nodes).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    dt : float
        The row's grid step (s).
    joint_steps : int
        How many times finer the per-joint grid is.

    Returns
    -------
    TorqueLimitBound

    Raises
    ------
    ConfigError
        If a step does not divide the duration.
    """
    lb = lower_bound(setup, "whole", "rest", dt=dt, joint_dt=dt / joint_steps)
    return TorqueLimitBound(bound_percent=lb.row_percent, direction=lb.direction, accel_limit=lb.accel_limit,
                            worst_time=lb.set_time_s, candidates=[lb.row_percent],
                            per_joint_percent=lb.per_joint_percent,
                            per_joint_time=np.full(lb.per_joint_percent.shape, np.nan),
                            per_joint_resolved=lb.per_joint_resolved)
