"""The continuous-time closed loop on the full nonlinear free-floating plant (:func:`run_continuous`).

The loop in continuous time: the control law is evaluated
inside every stage, so the loop is a plain ODE, integrated with a fixed step h or by
scipy (``solve_ivp`` methods, ``odeint``). For a controller without states (the SMC
baseline with true joint rates) with one compiled call (RK4) or one compiled evaluation
per call; for a controller with an observer and UDE, their continuous-time estimator's
states join the plant's (:class:`~udesmc.sim.continuous.EstimatorLoop`, the loop of
:func:`udesmc.blocks.closed_loop`), in the same one call or evaluation.

The loop's derivative and its RK4 are the loops' one definition (:func:`udesmc.sim.loop.loop_rk4`,
:func:`~udesmc.sim.loop.udesmc_cl_rhs`, :func:`~udesmc.sim.loop.udesmc_cle_rhs`), compiled or in Python.
:func:`closed_loop_rhs` is the same loop without states written in numpy from the controller's own ``output``:
the independent reference the checks integrate (no run uses it). The sampled loop is :mod:`udesmc.sim.sampled`.

Divergence (a recorded state non-finite or beyond ``scenario.bounds``) raises
:class:`~udesmc.errors.SimulationDiverged` naming the time and the state; the run up to that instant is kept in
``.partial``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..control.bank import vectorisable
from ..errors import ConfigError, SimulationDiverged
from . import compiled as _c
from .continuous import EstimatorLoop
from .pyloop import PythonLibrary
from .results import TrackingResult
from .sampled import _describe
from .scenario import ScenarioSetup

__all__ = ["run_continuous", "closed_loop_rhs", "scalar_reference", "scalar_reference_rows"]


def closed_loop_rhs(setup: ScenarioSetup, controller):
    """The continuous-time closed loop ``xdot = f(t, x)`` of a controller without states.

    tau = sat(controller law at (theta, true rate, reference(t))) + load torque, then the
    true plant's forward dynamics with Eq. (40), written in numpy from the controller's own ``output``: the
    independent reference the checks integrate (scipy) against :func:`run_continuous`, which runs the loop's one
    definition instead (:func:`udesmc.sim.loop.cl_force`).

    Parameters
    ----------
    setup : ScenarioSetup
        The true plant, the references, the saturation (N m), the load torque (N m) and the
        perturbation of Eq. (40) (:func:`udesmc.sim.scenario.prepare`).
    controller : object
        ``uses_true_rate`` True and ``output(theta, ref_pos, ref_vel, ref_acc, true_rate=...)``
        depending only on its arguments (the SMC baseline).

    Returns
    -------
    callable
        ``f(t, x) -> xdot``: at time t (s) and state x = (q, qd) (2N,) of the true plant, the
        derivative (qd, qdd) (2N,), the references evaluated at t (:func:`udesmc.config.reference.reference`).

    Raises
    ------
    ConfigError
        If the controller has estimator states (``uses_true_rate`` false or missing).
    """
    _check_stateless(controller)
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    spec = setup.scenario.reference
    from ..config.reference import reference

    Q = np.zeros(N)
    load, sat, pert = setup.load_torque, setup.saturation, setup.perturbation
    rhs = robot.rhs
    out = controller.output

    def f(t, x):
        rp, rv, ra = reference(spec, t)
        tau = out(x[N - K:N], rp, rv, ra, true_rate=x[2 * N - K:])
        Q[N - K:] = np.clip(tau, -sat, sat) + load
        return rhs(x, Q, perturbation=pert)

    return f


def _check_stateless(controller):
    if not getattr(controller, "uses_true_rate", False):
        raise ConfigError("", "controller", getattr(controller, "name", controller),
                          "the continuous mode needs a controller without estimator states (true joint rates)")


def _compiled_law(controller):
    """(gains (5, K), M (K, K)) when the controller's law can run in the compiled closed loop, else None.

    The library's controllers without torque allocation qualify: their law is
    :func:`udesmc.control.smc.feedback_law` with :meth:`law_gains`, and tau = M a."""
    if not vectorisable(controller):
        return None
    if getattr(controller, "torque_limit", None) is not None:
        return None
    return np.array(controller.law_gains(), dtype=float), controller.torque_matrix()


def run_continuous(setup: ScenarioSetup, controller, step: float, *, duration: float | None = None,
                   record_every: int | None = None, method: str = "rk4", rtol: float = 1e-6,
                   atol: float | None = None, compiled: bool | None = None, estimator_torque: str | None = None,
                   anti_windup: bool | None = None) -> TrackingResult:
    """Integrate the continuous-time closed loop with fixed-step RK4 (step h in s) or scipy.

    The law is evaluated in every RK4 stage (no zero-order hold). References are
    evaluated at the stage times; the end stage of a step uses the limit from the
    left, so a step that ends when the references stop does not see the stop early.

    Parameters
    ----------
    setup : ScenarioSetup
    controller : object
        Either ``uses_true_rate`` True and ``output(...)`` depending only on its arguments
        (the SMC baseline), or a controller of :mod:`udesmc.control` with an observer and UDE:
        its continuous estimator (Eq. 14, 29) then runs with the plant, from zero, taking the
        torque the scenario says (:class:`~udesmc.sim.continuous.EstimatorLoop`).
    step : float
        h (s); the duration must be a whole number of steps.
    duration : float, optional
        Default the scenario's.
    record_every : int, optional
        Keep every m-th step in the result (default: the steps that fall on the
        scenario's sample instants, or every step if h is coarser).
    method : str
        "rk4" (default, fixed step h), a ``scipy.integrate.solve_ivp`` method ("LSODA",
        "BDF", "DOP853", ...) or "odeint" (``scipy.integrate.odeint``: LSODA stepped inside
        its Fortran driver, not from Python) with `rtol`/`atol`, integrated in pieces split
        where the references stop and reported at the instants k h (m k h with
        `record_every`). A recorded state beyond ``scenario.bounds`` raises as in "rk4".
    rtol : float
        Relative tolerance of the scipy methods; "rk4" ignores it.
    atol : float, optional
        Absolute tolerance of the scipy methods, in the units of the state (m, rad, m/s,
        rad/s); default ``rtol * 1e-2``. "rk4" ignores it.
    compiled : bool, optional
        Both loops run their one definition (:mod:`udesmc.sim.loop`: ``udesmc_cl_rk4``/``udesmc_cl_rhs``
        without states, ``udesmc_cle_rk4``/``udesmc_cle_rhs`` with the estimator states). True: printed
        to C with the law printed from :func:`udesmc.control.smc.feedback_law`; with "rk4" the whole
        integration is ONE call of the compiled kernel, with scipy each evaluation is one C call.
        False: the same definition in Python around the model's forward dynamics (a controller without
        states that is not a library law without torque allocation gives its torque by its own
        ``output``). Default: compiled when the C kernel is loaded and, without states, the
        controller's law qualifies (the library's controllers without torque allocation).
    estimator_torque : {"commanded", "saturated"}, optional
        What a controller's estimator takes (as in :func:`run`); default the scenario's option.
    anti_windup : bool, optional
        Default the scenario's option; as in :func:`run`. Both are ignored for a controller
        without estimator states.

    Returns
    -------
    TrackingResult
        Sampled at the recorded instants; ``tau``/``tau_cmd`` are the law at those
        instants (N m); ``rate_hat`` the true rates and ``d_hat`` zero for a stateless
        controller, the estimator's x_hat2 and d_hat otherwise. ``x`` holds the plant's states.

    Raises
    ------
    ConfigError
        For a step that does not divide the duration, ``compiled=True`` where the loop
        cannot be compiled (no C kernel; a controller without states but with torque allocation or
        written in Python).
    SimulationDiverged
        With ``.partial`` when a recorded state leaves ``scenario.bounds`` or the integrator fails.
    """
    stateless = bool(getattr(controller, "uses_true_rate", False))
    loop = None if stateless else EstimatorLoop(setup, controller, estimator_torque, anti_windup)
    sc = setup.scenario
    T = sc.duration if duration is None else float(duration)
    n = int(round(T / step)) if step > 0 else 0
    if n < 1 or abs(n * step - T) > 1e-9 * T:
        raise ConfigError("", "step", step, f"duration {T} s must be a whole number of steps")
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    h = T / n
    if loop is not None:
        if compiled and not _c.available(robot):
            raise ConfigError("", "compiled", compiled, "the compiled closed loop needs the C kernel")
        compiled = _c.available(robot) if compiled is None else bool(compiled)
    else:
        law = _compiled_law(controller)
        if compiled is None:
            compiled = law is not None and _c.available(robot)
        elif compiled and (law is None or not _c.available(robot)):
            raise ConfigError("", "compiled", compiled,
                              "the compiled closed loop needs the C kernel and a library controller without "
                              "torque allocation")
    if method != "rk4":
        return _continuous_scipy(setup, controller, T, h, record_every, method, rtol, atol, compiled, loop)
    m = record_every or max(1, int(round(sc.sample_time / h)))
    if n % m:
        m = 1                            # record every step so the final state is kept
    idx = np.arange(0, n + 1, m)
    bounds = setup.bound_vector()
    controller.reset()
    t0 = time.perf_counter()
    ref = _stage_references(setup, n, h)
    if loop is None:
        gains, M = law if law is not None else (np.zeros((5, K)), np.zeros((K, K)))
        lib = None if compiled else _python_library(robot, controller, law)
        status, y, Y = _c.closed_loop_rk4(robot, np.zeros(2 * N), h, ref, gains, M, setup.saturation,
                                          setup.load_torque, bounds, every=m, perturbation=setup.perturbation, lib=lib)
    else:
        lib = None if compiled else PythonLibrary(robot)
        status, y, Y = _c.estimator_loop_rk4(robot, np.zeros(loop.n_states), h, ref, loop.arguments(), bounds,
                                             every=m, perturbation=setup.perturbation, lib=lib)
    return _rk4_result(setup, controller, status, y, Y, idx, m, h, time.perf_counter() - t0, loop)


def _python_library(robot, controller, law):
    """The continuous loop's Python backend for `controller`: the definition's law with `law` = (gains, M) of
    :func:`_compiled_law`, else (a controller written in Python, or one with torque allocation) its own ``output``."""
    return PythonLibrary(robot, controller=None if law is not None else controller)


def _rk4_result(setup, controller, status, y, Y, idx, m, h, wall, loop=None) -> TrackingResult:
    """The result of a continuous loop's RK4 call (:func:`udesmc.sim.compiled.closed_loop_rk4` or
    :func:`~udesmc.sim.compiled.estimator_loop_rk4`): the records at the instants idx h, or, where the plant left the
    bounds after step status - 1, :class:`SimulationDiverged` with the records up to that state."""
    if not status:
        return _continuous_result(setup, controller, Y, idx * h, wall, None, h, loop)
    N, K = setup.true_robot.n_dof, setup.n_joints
    bounds = setup.bound_vector()
    _, msg = _describe(y[None, :2 * N], bounds, status * h, [controller.name], N, K)
    tr = idx[:len(Y)] * h
    if status % m:
        Y, tr = np.vstack([Y, y]), np.r_[tr, status * h]
    part = _continuous_result(setup, controller, Y, tr, wall, msg, h, loop)
    raise SimulationDiverged(msg, time=status * h, state=y[:2 * N].copy(), partial=part)


def scalar_reference_rows(spec):
    """The references of :func:`udesmc.config.reference.reference` specialised to one time t (s), as
    ONE row [pos, vel, acc] (3K,).

    The shapes "sin" (A sin(w t)), "one_minus_cos" (A (1 - cos(w t))) and "zero" are linear
    in (sin(w t_c), cos(w t_c), 1) with t_c = min(t, stop_time), so one small matrix product
    per call replaces the general broadcasting code (an adaptive solver calls it once per
    evaluation). The tests check it against :func:`~udesmc.config.reference.reference`.

    Parameters
    ----------
    spec : ReferenceSpec
        The scenario's references (``scenario.reference``).

    Returns
    -------
    callable
        ``rows(t) -> ndarray (3K,)`` for one time t (s): [angle (rad), rate (rad/s), acceleration (rad/s^2)].
    """
    A = np.asarray(spec.amplitude, dtype=float)
    kind = np.asarray(spec.shape)
    w, stop = float(spec.frequency), float(spec.stop_time)
    a_s, a_c = A * (kind == "sin"), A * (kind == "one_minus_cos")
    zero = np.zeros_like(A)
    # rows: pos, vel, acc; columns: sin(w tc), cos(w tc), 1
    moving = np.concatenate([np.stack([a_s, -a_c, a_c], 1), np.stack([a_c * w, a_s * w, zero], 1),
                             np.stack([-a_s * w * w, a_c * w * w, zero], 1)])
    held = moving.copy()
    held[A.size:] = 0.0
    sin, cos = math.sin, math.cos

    def rows(t):
        tc = t if t < stop else stop
        return (moving if t < stop else held) @ np.array([sin(w * tc), cos(w * tc), 1.0])

    return rows


def scalar_reference(spec):
    """``ref(t) -> (pos, vel, acc)``, each (K,): :func:`scalar_reference_rows` split.

    Parameters
    ----------
    spec : ReferenceSpec
        The scenario's references (``scenario.reference``): amplitudes (rad), shapes,
        frequency (rad/s) and stop time (s).

    Returns
    -------
    callable
        ``ref(t)`` for one time t (s, a float): the reference angle (rad), rate (rad/s) and
        acceleration (rad/s^2), each ndarray (K,), as :func:`udesmc.config.reference.reference`
        gives them at t.
    """
    rows = scalar_reference_rows(spec)
    K = len(spec.amplitude)

    def ref(t):
        out = rows(t)
        return out[:K], out[K:2 * K], out[2 * K:]

    return ref


def _closed_loop_field(setup, controller, compiled: bool):
    """(f(t, x), jac(t, x)) of the continuous closed loop for scipy's integrators.

    The loop's definition (:func:`udesmc.sim.loop.udesmc_cl_rhs` through :class:`udesmc.sim.compiled.ClosedLoopField`),
    compiled (the law, saturation and model in ONE C call per evaluation) or in Python
    (:class:`udesmc.sim.pyloop.PythonLibrary`; a controller that is not a library law without torque allocation
    gives its torque by its own ``output``). The Jacobian is by forward differences, the 2N perturbed states
    evaluated together in one batched call.
    """
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    load, sat, pert = setup.load_torque, setup.saturation, setup.perturbation
    law = _compiled_law(controller)
    gains, M = law if law is not None else (np.zeros((5, K)), np.zeros((K, K)))
    lib = None if compiled else _python_library(robot, controller, law)
    return _scipy_field(setup, _c.ClosedLoopField(robot, gains, M, sat, load, batch=2 * N + 1, perturbation=pert,
                                                  lib=lib))


def _scipy_field(setup, field):
    """(f(t, y), jac(t, y)) of a :class:`udesmc.sim.compiled.LoopField` for scipy's integrators: the references at t
    written into the field, the Jacobian by forward differences over one batched call."""
    rows = scalar_reference_rows(setup.scenario.reference)
    r = field.ref

    def f(t, y):
        r[:] = rows(t)
        return field(y)

    def many(t, Y):
        r[:] = rows(t)
        return field.batch(Y)

    return f, _fd_jacobian(many)


def _fd_jacobian(many):
    """jac(t, x) by forward differences, the 2N (or 2N + 3K) perturbed states in ONE batched call of
    ``many(t, X)`` (rows of X the states)."""

    def jac(t, x):
        eps = 1e-7 * np.maximum(1.0, np.abs(x))
        F = many(t, np.vstack([x, x + np.diag(eps)]))
        return ((F[1:] - F[0]) / eps[:, None]).T

    return jac


def _estimator_field(setup, loop, compiled: bool):
    """(f(t, y), jac(t, y)) of an :class:`~udesmc.sim.continuous.EstimatorLoop` for scipy's integrators: the loop's
    definition (:func:`udesmc.sim.loop.udesmc_cle_rhs`), compiled or in Python, the Jacobian by forward differences
    with the perturbed states in one batched evaluation."""
    robot = setup.true_robot
    lib = _c.library(robot) if compiled else PythonLibrary(robot)
    return _scipy_field(setup, _c.LoopField(lib, "udesmc_cle_rhs", robot, loop.n_states, batch=loop.n_states + 1,
                                            perturbation=setup.perturbation, **loop.arguments()))


def _stage_references(setup, n: int, h: float) -> np.ndarray:
    """The references at each RK4 step's stage times, t_k, t_k + h/2 and t_k + h from the left (a step that ends
    where the references stop does not see the stop early): (n, 3 stages, pos/vel/acc, K)."""
    tk = np.arange(n) * h
    stages = np.stack([tk, tk + 0.5 * h, np.nextafter(tk + h, -np.inf)], 1)
    return np.stack(setup.reference(stages), axis=2)


def _continuous_scipy(setup, controller, T, h, record_every, method, rtol, atol, compiled, loop=None) -> TrackingResult:
    """:func:`run_continuous` through ``scipy.integrate.solve_ivp`` or ``odeint`` (adaptive step).

    Integrated in pieces split where the references stop; inside the piece that ends there
    the references are taken from the left (the integrator's last stage does not see the stop
    early). LSODA, Radau and odeint get the batched forward-difference Jacobian. With `loop`
    (an :class:`~udesmc.sim.continuous.EstimatorLoop`) the state carries the estimator's too.
    """
    from scipy.integrate import odeint, solve_ivp

    N = setup.true_robot.n_dof
    f, jac = (_closed_loop_field(setup, controller, compiled) if loop is None
               else _estimator_field(setup, loop, compiled))
    implicit = method in ("LSODA", "Radau")      # BDF ran slower with it here (more Jacobian updates)
    atol = rtol * 1e-2 if atol is None else atol
    m = record_every or max(1, int(round(setup.scenario.sample_time / h)))
    t_rec = np.arange(0, int(round(T / h)) + 1, m) * h
    stop = setup.scenario.reference.stop_time
    edges = [0.0, stop, T] if 0.0 < stop < T else [0.0, T]
    controller.reset()
    x = np.zeros(2 * N if loop is None else loop.n_states)
    rows = []
    t0 = time.perf_counter()
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        sel = t_rec[(t_rec >= lo) & (t_rec <= hi)] if i == 0 else t_rec[(t_rec > lo) & (t_rec <= hi)]
        pts = np.union1d(sel, [hi])
        cap = np.nextafter(hi, -np.inf) if hi == stop else np.inf

        def fs(t, y, cap=cap):
            return f(t if t < cap else cap, y)

        def js(t, y, cap=cap):
            return jac(t if t < cap else cap, y)

        if method == "odeint":
            tt = pts if pts[0] == lo else np.r_[lo, pts]
            y, info = odeint(fs, x, tt, Dfun=js, tfirst=True, rtol=rtol, atol=atol, tcrit=[hi], full_output=True)
            ok = info["message"] == "Integration successful."
            y = y[len(tt) - len(pts):]
            t_end, why = (hi, "") if ok else (float(info["tcur"][-1]), info["message"])
        else:
            sol = solve_ivp(fs, (lo, hi), x, method=method, rtol=rtol, atol=atol, t_eval=pts,
                            **({"jac": js} if implicit else {}))
            ok, y, t_end, why = sol.success, sol.y.T, float(sol.t[-1]) if sol.t.size else lo, sol.message
        if not ok or not np.all(np.isfinite(y)):
            raise SimulationDiverged(f"controller {controller.name!r}: {method} failed at t = {t_end:.6g} s "
                                     f"({why or 'non-finite state'})", time=t_end,
                                     state=(y[-1] if len(y) else x)[:2 * N])
        rows.append(y[np.isin(pts, sel)])
        x = y[-1]
    wall = time.perf_counter() - t0
    X = np.concatenate(rows)
    bounds = setup.bound_vector()
    out = ~(np.abs(X[:, :2 * N]) <= bounds).all(axis=1)
    if out.any():
        j = int(np.argmax(out))
        _, msg = _describe(X[j:j + 1, :2 * N], bounds, t_rec[j], [controller.name], N, setup.n_joints)
        part = _continuous_result(setup, controller, X[:j + 1], t_rec[:j + 1], wall, msg, h, loop)
        raise SimulationDiverged(msg, time=float(t_rec[j]), state=X[j, :2 * N].copy(), partial=part)
    return _continuous_result(setup, controller, X, t_rec, wall, None, h, loop)


def _continuous_result(setup, controller, X, t, wall, msg, h, loop=None) -> TrackingResult:
    K = setup.n_joints
    rp, rv, ra = setup.reference(t)
    if loop is not None:
        s = loop.signals(X[:-1], rp[:-1], rv[:-1], ra[:-1])
        return TrackingResult(controller=controller.name, t=np.asarray(t, dtype=float), x=X[:, :loop.n_plant].copy(),
                              tau_cmd=s["tau_cmd"], tau=s["tau_sat"], tau_est=s["tau_est"], rate_hat=s["rate_hat"],
                              d_hat=s["d_hat"], ref=(rp, rv, ra), setup=setup, wall_s=wall, diverged=msg,
                              options={"mode": "continuous", "step": h, "estimator": "continuous"})
    N = X.shape[1] // 2
    th, rate = X[:-1, N - K:N], X[:-1, 2 * N - K:]
    if vectorisable(controller) and controller.torque_limit is None:   # the library's law broadcasts over rows
        tau_cmd = np.asarray(controller.output(th, rp[:-1], rv[:-1], ra[:-1], true_rate=rate), dtype=float)
    else:
        tau_cmd = np.array([controller.output(th[i], rp[i], rv[i], ra[i], true_rate=rate[i])
                            for i in range(len(th))])
    tau_cmd = tau_cmd.reshape(len(th), K)
    tau = np.clip(tau_cmd, -setup.saturation, setup.saturation)
    return TrackingResult(controller=controller.name, t=np.asarray(t, dtype=float), x=X, tau_cmd=tau_cmd, tau=tau,
                          tau_est=tau, rate_hat=rate.copy(), d_hat=np.zeros_like(tau), ref=(rp, rv, ra), setup=setup,
                          wall_s=wall, diverged=msg, options={"mode": "continuous", "step": h})
