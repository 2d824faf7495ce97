"""The achievable side of the torque limit: direct optimal control on the full free-floating plant.

The best Table 5 row over a window that ANY controller with |tau_i| <= limit can reach, found as the
solution of an optimal control problem (the controller knows the plant exactly, so this is an upper
bound on the limit's cost, beside the lower bound of :func:`udesmc.studies.bound.lower_bound`):

    minimise  s   subject to   |theta_i(t_k) - theta_d,i(t_k)| <= s A_i  at every node t_k of the window,
                               x' = f(x, tau + load) (Eq. 1-6 and Eq. 40, the scenario's true plant),
                               |tau_i| <= limit, tau piecewise constant over `control_step` (s).

Transcription: multiple shooting, one RK4 integration of `substeps` steps per control interval. The
model's equations are the sympy derivation (:mod:`udesmc.model.symbolic`, ``robot.symbolic``) turned
into casadi expressions by ``sympy.lambdify`` (casadi's sin and cos), the parameters the plant's
values; IPOPT solves. The optimal torque sequence is then RE-SIMULATED on the engine's plant (the
compiled model's RK4 at the scenario's sample time, the same load torque and Eq. 40) and the
re-simulated row is the number reported (``Achievable.row_percent``); the transcription's own claim
is kept beside it (``optimiser_row_percent``).

Windows: "start" from rest at q = 0 at t = 0 over [0, START_WINDOW_S); "stop" from the reference
state at stop_time - STOP_LEAD_S (joints on the reference's angle and rate, base at the origin with
the base velocity of zero momentum; the joint motion of a planar free-floating robot does not depend
on the base pose) over [stop_time - STOP_LEAD_S, duration]; "whole" per joint the larger of the two,
which is what a controller reaches that applies the "start" solution, tracks the reference in
between and applies the "stop" solution -- it assumes the run in between tracks (the lower bound of
that stretch, window "tracking" from the reference, is zero) and that the start's end state is the
reference's (the "start" problem requires it: joint angles and rates on the reference at its end).

Results are cached (folder of :func:`udesmc.model.numeric.cache_dir`) keyed by the robot structure and
parameters, the scenario, the transcription's options and the hash of this code, written atomically,
so :func:`udesmc.studies.bound.limit_brackets` with ``achievable="cached"`` reads them at once.
Needs the optional extra ``udesmc[bound]`` (casadi) to solve; reading the cache does not.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import atomic_write_bytes, to_jsonable

#: window names: "whole" the run, "start" [0, START_WINDOW_S), "stop" [stop_time - STOP_LEAD_S, duration]
#: (the approach to the stop and after it), "tracking" [0, stop_time) (the run before the references stop)
WINDOWS = ("whole", "start", "stop", "tracking")
#: the initial state each window is taken from by default: the scenario's start for the windows that
#: contain it, on the reference for the stop (a run that tracked until then)
DEFAULT_INITIAL_STATE = {"whole": "rest", "start": "rest", "stop": "on_reference", "tracking": "rest"}
#: "rest": at rest at q = 0 at t = 0 (the scenario's start); "on_reference": on the reference (angle and
#: rate) at the window's start
INITIAL_STATES = ("rest", "on_reference")
START_WINDOW_S = 3.0
#: the stop window opens this long before the references stop (s): a controller that tracked until then
#: may start braking before the stop, so a window opening AT the stop, on the reference's rate, would
#: force the whole braking distance into the count
STOP_LEAD_S = 1.0

def window_span(scenario, window: str) -> tuple[float, float]:
    """The time span (s) of a named window of `scenario` (see :data:`WINDOWS`).

    Parameters
    ----------
    scenario : udesmc.config.Scenario
        The scenario whose references and duration set the windows.
    window : str
        One of :data:`WINDOWS`.

    Returns
    -------
    tuple of float
        (start, end) of the window (s).

    Raises
    ------
    ConfigError
        For an unknown window name.
    """
    stop, T = float(scenario.reference.stop_time), float(scenario.duration)
    spans = {"whole": (0.0, T), "start": (0.0, min(START_WINDOW_S, stop, T)), "stop": (max(min(stop, T) - STOP_LEAD_S, 0.0), T),
             "tracking": (0.0, min(stop, T))}
    if window not in spans:
        raise ConfigError("", "window", window, f"must be one of {', '.join(WINDOWS)}")
    return spans[window]


@dataclass(frozen=True)
class Achievable:
    """What a controller with |tau_i| <= limit can achieve: direct optimal control re-simulated on the plant.

    Attributes
    ----------
    window : str
    row_percent : float
        Re-simulated largest Table 5 entry over the window (%): the honest number.
    per_joint_percent : ndarray (K,)
        Re-simulated entries (%).
    optimiser_row_percent : float
        What the transcription itself claimed (%).
    wall_s : float
        Wall time of the solve (s); for "whole" built from "start" and "stop", their sum.
    solver : str
    window_s : (float, float)
    initial_state : str
        "rest" or "on_reference" (as :class:`LowerBound`).
    control_step_s : float
        The torque is piecewise constant over this step (s).
    integration_step_s : float
        The transcription's RK4 step (s).
    status : str
        The solver's return status.
    note : str
        How the value was obtained when it is not one solve (e.g. "whole" from "start" and "stop").
    """

    window: str
    row_percent: float
    per_joint_percent: np.ndarray
    optimiser_row_percent: float
    wall_s: float
    solver: str
    window_s: tuple = (float("nan"), float("nan"))
    initial_state: str = ""
    control_step_s: float = float("nan")
    integration_step_s: float = float("nan")
    status: str = ""
    note: str = ""

    def to_dict(self) -> dict:
        """Plain JSON data; keys as the field names."""
        return to_jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})



__all__ = ["OCPOptions", "achievable", "solve_window", "have_casadi", "INSTALL_HINT", "cache_path", "shipped_path",
           "casadi_dynamics", "resimulate", "store", "DEFAULT_OPTIONS"]

INSTALL_HINT = ("The achievable side (direct optimal control) needs casadi: pip install 'udesmc[bound]', "
                "then run `udesmc bound --solve` once to cache it.")
FORMAT = 1


@dataclass(frozen=True)
class OCPOptions:
    """The transcription's options.

    Attributes
    ----------
    control_step : float
        The torque is constant over this step (s); a whole multiple of the sample time. 20 ms: the
        error peaks the optimum shapes last 0.1-0.3 s (the braking times v / a of the heavy directions).
    substeps : int
        RK4 steps per control interval in the transcription. One 20 ms RK4 step: the fastest free
        motion is Eq. (40)'s (sqrt(amplitude wavenumber) < 1.4 rad/s, h omega < 0.03), the torque is
        constant over the step; the re-simulation at the sample time measures what is left.
    max_iter : int
        IPOPT's iteration limit (the objective settles to 4 digits within about 30 iterations from the
        PD guess; a solve that stops there is still honest, as its torque is re-simulated).
    tol : float
        IPOPT's tolerance.
    hessian : {"limited-memory", "exact"}
        IPOPT's Hessian: a quasi-Newton approximation (the exact Hessian of the RK4 map of the 9-DOF
        model costs minutes an iteration here) or the exact one.
    guess_bandwidth : float
        The initial guess is the run of a saturated PD law on the plant with this bandwidth (rad/s).
    """

    control_step: float = 0.02
    substeps: int = 1
    max_iter: int = 35
    tol: float = 1e-5
    hessian: str = "limited-memory"
    guess_bandwidth: float = 20.0


#: the transcription per window: the start's peaks are short (set in the first 0.15 s), so its torque
#: steps are 10 ms; the stop's braking lasts longer, 20 ms steps
DEFAULT_OPTIONS = {"start": OCPOptions(control_step=0.01, max_iter=33), "stop": OCPOptions()}


def have_casadi() -> bool:
    """True when casadi can be imported (the ``udesmc[bound]`` extra).

    Returns
    -------
    bool
    """
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


def _code_text(source: bytes) -> str:
    """The code of a module without its docstrings, comments and ``__all__`` (the AST), so a documentation edit
    or a change of what the module exports keeps the key (neither changes what it computes)."""
    import ast

    tree = ast.parse(source)
    tree.body = [n for n in tree.body if not (isinstance(n, ast.Assign) and any(
        isinstance(t, ast.Name) and t.id == "__all__" for t in n.targets))]
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):
            body[0] = ast.Pass()
    return ast.dump(tree, include_attributes=False)


def _code_hash() -> str:
    """Hash of the code an optimal-control result depends on: this module and the model's derivation."""
    h = hashlib.sha256()
    for package, name in (("udesmc.studies", "optimal.py"), ("udesmc.model", "symbolic.py")):
        h.update(_code_text((resources.files(package) / name).read_bytes()).encode())
    return h.hexdigest()[:16]


def _scenario_blob(setup) -> dict:
    sc = setup.scenario
    return to_jsonable({"duration": sc.duration, "sample_time": sc.sample_time, "substeps": sc.substeps,
                        "plant": sc.plant, "saturation": setup.saturation, "load": setup.load_torque,
                        "perturbation": setup.perturbation, "reference": sc.reference})


def cache_path(setup, window: str, options: OCPOptions = OCPOptions()) -> Path:
    """The cache file of a window's result: keyed by the robot structure and the plant's parameters, the
    scenario, the options and the code hash (like the model cache).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    window : str
        ``"whole"``, ``"start"``, ``"stop"`` or ``"tracking"``.
    options : OCPOptions
        The transcription's options.

    Returns
    -------
    Path
        ``<cache dir>/optimal/o<20 hex digits>.json`` (not created here).
    """
    from ..model.numeric import cache_dir

    robot = setup.true_robot
    blob = json.dumps({"format": FORMAT, "structure": list(robot.params.structure),
                       "params": [float(v) for v in robot.params.vector()], "scenario": _scenario_blob(setup),
                       "window": window, "span": window_span(setup.scenario, window), "options": to_jsonable(options), "code": _code_hash()},
                      sort_keys=True, default=str)
    return cache_dir() / "optimal" / ("o" + hashlib.sha256(blob.encode()).hexdigest()[:20] + ".json")


def casadi_dynamics(robot, perturbation=None):
    """The plant's forward dynamics as a casadi Function ``qdd = f(x, Q)`` from the sympy model.

    ``H(q) qdd + c(q, qd) = Q`` (Eq. 1-5) with H and c from ``robot.symbolic`` (lambdified to casadi
    expressions, the parameters `robot`'s values), solved by casadi; `perturbation` = (amplitude (K,)
    rad/s^2, wavenumber 1/rad) adds ``amplitude_i sin(wavenumber theta_i)`` to the joint accelerations
    (Eq. 40), as the engine does. x = (q, qd) (2N,), Q (N,) the generalised force.

    Parameters
    ----------
    robot : SpaceRobot
        The plant (its symbolic model and parameter values).
    perturbation : tuple, optional
        (amplitude (K,) in rad/s^2, wavenumber in 1/rad); None: none.

    Returns
    -------
    casadi.Function
        ``qdd = f(x, Q)`` (m/s^2, rad/s^2).
    """
    import casadi as ca
    import sympy

    sym = robot.symbolic
    N, K = robot.n_dof, robot.n_joints
    fmap = {"sin": ca.sin, "cos": ca.cos, "sqrt": ca.sqrt}
    names = list(sym.q) + list(sym.qd) + list(sym.params)
    fH = sympy.lambdify(names, sym.mass_matrix.tolist(), modules=[fmap], cse=True)
    fc = sympy.lambdify(names, list(sym.bias), modules=[fmap], cse=True)
    x = ca.SX.sym("x", 2 * N)
    Q = ca.SX.sym("Q", N)
    args = [x[i] for i in range(2 * N)] + [float(v) for v in robot.params.vector()]
    qdd = ca.solve(ca.blockcat(fH(*args)), Q - ca.vertcat(*fc(*args)))
    if perturbation is not None:
        amp, wn = np.asarray(perturbation[0], dtype=float), float(perturbation[1])
        extra = ca.vertcat(ca.SX.zeros(N - K), *[amp[j] * ca.sin(wn * x[N - K + j]) for j in range(K)])
        qdd = qdd + extra
    return ca.Function("qdd", [x, Q], [qdd])


def _initial_state(setup, window: str, t0: float) -> np.ndarray:
    """At rest at q = 0 (t0 = 0, "rest"), or on the reference at t0 with the base velocity of zero momentum."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    x = np.zeros(2 * N)
    if DEFAULT_INITIAL_STATE[window] == "rest":
        return x
    tt = np.nextafter(t0, -np.inf) if t0 > 0 else 0.0       # the rate arriving at t0
    pos, vel, _ = setup.reference(tt)
    x[N - K:N] = pos
    H = robot.mass_matrix(x[:N])
    x[N:N + N - K] = -np.linalg.solve(H[:N - K, :N - K], H[:N - K, N - K:] @ vel)
    x[2 * N - K:] = vel
    return x


def resimulate(setup, x0, tau, t0: float) -> np.ndarray:
    """The joint angles (n + 1, K) at the sample instants t0 + k T_s under the torque samples `tau` (n, K)
    (N m, saturated to the limit), the load torque added, on the engine's plant (its compiled RK4 with
    the scenario's substeps and Eq. 40).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    x0 : array_like (2N,)
        The state at `t0`.
    tau : array_like (n, K)
        Torque samples held over each T_s (N m).
    t0 : float
        Start time (s); the plant is autonomous, so it only fixes what the samples mean.

    Returns
    -------
    ndarray (n + 1, K)
        Joint angles (rad).
    """
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    sc = setup.scenario
    step = robot.stepper(1, sc.sample_time, sc.substeps, setup.perturbation)
    step.x[0] = x0
    out = np.empty((len(tau) + 1, K))
    out[0] = x0[N - K:N]
    lim = setup.saturation
    for k, u in enumerate(tau):
        step.Q[0, :N - K] = 0.0
        step.Q[0, N - K:] = np.clip(u, -lim, lim) + setup.load_torque
        step()
        out[k + 1] = step.x[0, N - K:N]
    return out


def _pd_guess(setup, x0, t0: float, n: int, bandwidth: float):
    """States (n + 1, 2N) and torques (n, K) at the sample instants of a saturated PD law with the nominal
    gains b on the plant: a dynamically consistent initial guess for the transcription."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    sc = setup.scenario
    step = robot.stepper(1, sc.sample_time, sc.substeps, setup.perturbation)
    step.x[0] = x0
    X = np.empty((n + 1, 2 * N))
    T = np.empty((n, K))
    X[0] = x0
    ts = t0 + np.arange(n) * sc.sample_time
    rp, rv, ra = setup.reference(ts)
    w = float(bandwidth)
    lim = setup.saturation
    for k in range(n):
        th, om = step.x[0, N - K:N], step.x[0, 2 * N - K:]
        T[k] = np.clip((ra[k] + w * w * (rp[k] - th) + 2 * w * (rv[k] - om)) / setup.b - setup.load_torque,
                       -lim, lim)
        step.Q[0, :N - K] = 0.0
        step.Q[0, N - K:] = T[k] + setup.load_torque
        step()
        X[k + 1] = step.x[0]
    return X, T


def solve_window(setup, window: str, options: OCPOptions = OCPOptions(), *, span=None,
                 verbose: bool = False) -> dict:
    """Solve one window's optimal control problem and re-simulate its torque (see the module notes).

    Parameters
    ----------
    setup : ScenarioSetup
    window : {"start", "stop"}
    options : OCPOptions
    span : (float, float), optional
        Another time span (s) than the window's (a short check); the window still says the initial state.
    verbose : bool
        IPOPT's iteration log on stdout.

    Returns
    -------
    dict
        ``row_percent``, ``per_joint_percent`` (re-simulated, %), ``optimiser_row_percent``,
        ``optimiser_per_joint_percent`` (at the transcription's nodes, %), ``wall_s``, ``solver``,
        ``status``, ``window_s``, ``initial_state``, ``tau`` (the torque samples, N m), ``t0``.

    Raises
    ------
    ConfigError
        For a window other than "start" or "stop", or a control step that is not a whole number of samples.
    ImportError
        Without casadi.
    """
    import casadi as ca

    if window not in ("start", "stop"):
        raise ConfigError("", "window", window, "the optimal control solves 'start' or 'stop'")
    sc = setup.scenario
    Ts = sc.sample_time
    m = int(round(options.control_step / Ts))
    if m < 1 or abs(m * Ts - options.control_step) > 1e-9:
        raise ConfigError("", "control_step", options.control_step,
                          f"must be a whole multiple of the sample time {Ts} s")
    t0, t1 = window_span(sc, window) if span is None else (float(span[0]), float(span[1]))
    n_samples = int(round((t1 - t0) / Ts))
    M = int(np.ceil(n_samples / m))                     # control intervals
    hc = m * Ts
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    lim = setup.saturation
    amp = np.asarray(sc.reference.amplitude, dtype=float)
    x0 = _initial_state(setup, window, t0)
    t_wall = time.perf_counter()
    f = casadi_dynamics(robot, setup.perturbation)
    x = ca.SX.sym("x", 2 * N)
    u = ca.SX.sym("u", K)
    Qv = ca.vertcat(ca.SX.zeros(N - K), u + setup.load_torque)
    h = hc / options.substeps
    y = x
    for _ in range(options.substeps):
        k1 = ca.vertcat(y[N:], f(y, Qv))
        k2 = ca.vertcat(y[N:] + 0.5 * h * k1[N:], f(y + 0.5 * h * k1, Qv))
        k3 = ca.vertcat(y[N:] + 0.5 * h * k2[N:], f(y + 0.5 * h * k2, Qv))
        k4 = ca.vertcat(y[N:] + h * k3[N:], f(y + h * k3, Qv))
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    F = ca.Function("F", [x, u], [y]).expand()
    Fm = F.map(M, "serial")
    tn = t0 + np.arange(M + 1) * hc                     # nodes
    end = tn[-1]
    pos, vel, _ = setup.reference(tn)
    counted = tn < t1 - 1e-9 if t1 < sc.duration - 1e-9 else tn <= t1 + 1e-9
    opti = ca.Opti()
    X = opti.variable(2 * N, M + 1)
    U = opti.variable(K, M)
    s = opti.variable()
    opti.minimize(s)
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(X[:, 1:] == Fm(X[:, :-1], U))
    opti.subject_to(opti.bounded(-lim, ca.vec(U), lim))
    E = X[N - K:N, :] - pos.T
    Ac = ca.DM(np.tile(amp[:, None], (1, int(counted.sum()))))
    idx = [int(i) for i in np.flatnonzero(counted)]
    Ei = ca.vec(E[:, idx])
    opti.subject_to(Ei - s * ca.vec(Ac) <= 0)
    opti.subject_to(Ei + s * ca.vec(Ac) >= 0)
    if window == "start":        # end on the reference, so the run can track on from here
        tl = np.nextafter(end, -np.inf)
        pe, ve, _ = setup.reference(tl)
        opti.subject_to(X[N - K:N, -1] == pe)
        opti.subject_to(X[2 * N - K:, -1] == ve)
    # initial guess: a saturated PD law's run on the plant (dynamically consistent)
    Xg, Tg = _pd_guess(setup, x0, t0, M * m, options.guess_bandwidth)
    opti.set_initial(X, Xg[::m].T)
    opti.set_initial(U, Tg.reshape(M, m, K).mean(axis=1).T)
    opti.set_initial(s, float(np.max(np.abs(Xg[::m][counted][:, N - K:N] - pos[counted]) / amp)))
    opti.solver("ipopt", {"print_time": False}, {"max_iter": options.max_iter, "tol": options.tol,
                                                  "hessian_approximation": options.hessian,
                                                  "print_level": 5 if verbose else 0, "sb": "yes"})
    try:
        sol = opti.solve()
        status = sol.stats()["return_status"]
        get = sol.value
    except RuntimeError:
        status = opti.stats()["return_status"]
        get = opti.debug.value
    wall = time.perf_counter() - t_wall
    Uo = np.atleast_2d(np.asarray(get(U), dtype=float)).reshape(K, M)
    Xo = np.asarray(get(X), dtype=float).reshape(2 * N, M + 1)
    opt_per = 100.0 * np.max(np.abs(Xo[N - K:N, counted] - pos[counted].T), axis=1) / amp
    tau = np.repeat(Uo.T, m, axis=0)[:n_samples]
    th = resimulate(setup, x0, tau, t0)
    ts = t0 + np.arange(n_samples + 1) * Ts
    keep = ts < t1 - 1e-9 if t1 < sc.duration - 1e-9 else np.ones(ts.size, dtype=bool)
    e = th[keep] - setup.reference(ts[keep])[0]
    per = 100.0 * np.max(np.abs(e), axis=0) / amp
    return {"window": window, "window_s": (t0, t1), "initial_state": DEFAULT_INITIAL_STATE[window],
            "row_percent": float(per.max()), "per_joint_percent": per,
            "optimiser_row_percent": float(100.0 * float(get(s))), "optimiser_per_joint_percent": opt_per,
            "wall_s": wall, "solver": f"casadi {ca.__version__} / IPOPT", "status": status,
            "control_step_s": hc, "integration_step_s": h, "tau": tau, "t0": t0}


def _to_achievable(d: dict) -> Achievable:
    return Achievable(window=d["window"], row_percent=float(d["row_percent"]),
                      per_joint_percent=np.asarray(d["per_joint_percent"], dtype=float),
                      optimiser_row_percent=float(d["optimiser_row_percent"]), wall_s=float(d["wall_s"]),
                      solver=d["solver"], window_s=tuple(d["window_s"]), initial_state=d["initial_state"],
                      control_step_s=float(d["control_step_s"]), integration_step_s=float(d["integration_step_s"]),
                      status=d["status"], note=d.get("note", ""))


def _read(path: Path) -> dict | None:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return None                  # missing or unreadable: not cached
    return d if isinstance(d, dict) and d.get("format") == FORMAT else None


def store(setup, window: str, result: dict, options: OCPOptions = OCPOptions()) -> Path:
    """Write a :func:`solve_window` result to the cache (atomically).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario it was solved for.
    window : str
        The window.
    result : dict
        :func:`solve_window`'s result.
    options : OCPOptions
        The options it was solved with.

    Returns
    -------
    Path
        The file written (:func:`cache_path`).
    """
    path = cache_path(setup, window, options)
    atomic_write_bytes(path, json.dumps(to_jsonable({**result, "format": FORMAT}), indent=1).encode())
    return path


def shipped_path(setup, window: str, options: OCPOptions = OCPOptions()) -> Path:
    """Where the package ships a solved result for this key (``udesmc/data/optimal/``): the embedded
    default configuration's windows, so its report shows both sides of the bracket on any machine.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario.
    window : str
        The window.
    options : OCPOptions
        The transcription's options.

    Returns
    -------
    Path
        The packaged file's path (it may not exist).
    """
    return Path(str(resources.files("udesmc.data") / "optimal" / cache_path(setup, window, options).name))


def _window_result(setup, window, options, solve, verbose=False) -> dict | None:
    d = _read(cache_path(setup, window, options))
    if d is None:
        d = _read(shipped_path(setup, window, options))
    if d is None and solve:   # the key is taken again after the solve, from the code as it is then
        d = _read(store(setup, window, solve_window(setup, window, options, verbose=verbose), options))
    return d


def achievable(setup, window: str, *, solve: bool = False, options: OCPOptions | None = None,
               verbose: bool = False, between_torque: float | None = None):
    """The achievable row of a window: (Achievable, "") or (None, reason).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    window : {"whole", "start", "stop"}
        "whole" is built from "start" and "stop" (see the module notes).
    solve : bool
        Solve and cache what is not cached (needs casadi); False reads the cache only.
    options : OCPOptions, optional
        Default :data:`DEFAULT_OPTIONS` of each window.
    verbose : bool
        Let the solver print its iterations.
    between_torque : float, optional
        For "whole": the torque (N m) that holds the joints on the reference between the two
        windows (:func:`udesmc.studies.bound.tracking_torque`), quoted in the note.

    Returns
    -------
    (Achievable or None, str)
        The reason says how to get the result when it is None.
    """
    if window not in ("whole", "start", "stop"):
        return None, f"The optimal control covers the windows 'whole', 'start' and 'stop', not {window!r}."
    if solve and not have_casadi():
        return None, INSTALL_HINT
    parts = ("start", "stop") if window == "whole" else (window,)
    got = [_window_result(setup, w, options or DEFAULT_OPTIONS[w], solve, verbose) for w in parts]
    if any(d is None for d in got):
        return None, (INSTALL_HINT if not have_casadi() else
                      "Not cached yet: run `udesmc bound --solve` once (a few minutes) to compute it.")
    if window != "whole":
        return _to_achievable(got[0]), ""
    a, b = got
    gap = (float(a["window_s"][1]), float(b["window_s"][0]))
    need = float("nan") if between_torque is None else float(between_torque)
    per = np.maximum(np.asarray(a["per_joint_percent"]), np.asarray(b["per_joint_percent"]))
    return Achievable(window="whole", row_percent=float(per.max()), per_joint_percent=per,
                      optimiser_row_percent=max(a["optimiser_row_percent"], b["optimiser_row_percent"]),
                      wall_s=a["wall_s"] + b["wall_s"], solver=a["solver"],
                      window_s=(0.0, float(setup.scenario.duration)), initial_state="rest",
                      control_step_s=a["control_step_s"], integration_step_s=a["integration_step_s"],
                      status=f"start: {a['status']}; stop: {b['status']}",
                      note=("per joint the larger of 'start' (from rest, ending on the reference) and 'stop' "
                            f"(from the reference at {gap[1]:g} s); in between the joints stay on the reference "
                            f"with |tau| <= {need:.3g} N m (inverse dynamics along it"
                            + (", within the limit)" if need <= setup.saturation else
                               f", BEYOND the limit {setup.saturation:g} N m: the whole row is not shown "
                               "achievable)"))), ""

