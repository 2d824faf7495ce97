"""The closed loop on the full nonlinear free-floating plant.

Two modes:

* :func:`run` - the sampled loop of the paper's study. At each sample t_k the
  joint angles theta are measured, every controller computes its commanded
  torque tau_cmd (from its estimator state, Eq. 29 and Eq. 14-18), the torque is
  saturated to ``|tau| <= saturation``, the scenario's load torque is added and
  the sum is held over [t_k, t_k + T_s) (zero-order hold) while the plant is
  integrated with fixed-step RK4 (``substeps`` steps per sample). Then each
  estimator advances one sample with the commanded or the saturated torque (the
  scenario's ``controller.estimator_torque``). Several controllers run together
  as a batch of independent plants. The loop has one definition,
  :mod:`udesmc.sim.loop`: with the C kernel it runs as ONE compiled call (the definition
  printed to C, the laws printed from :func:`udesmc.control.smc.feedback_law`, the
  estimators' discrete matrices passed as data); otherwise (``compiled=False``, no C
  compiler, duck-typed controllers) the same definition runs in Python
  (:mod:`udesmc.sim.pyloop`) around the robot's stepper.
* :func:`run_continuous` - the loop in continuous time: the control law is evaluated
  inside every stage, so the loop is a plain ODE, integrated with a fixed step h or by
  scipy (``solve_ivp`` methods, ``odeint``). For a controller without states (the SMC
  baseline with true joint rates) with one compiled call (RK4) or one compiled evaluation
  per call; for a controller with an observer and UDE, their continuous-time estimator's
  states join the plant's (:class:`~udesmc.sim.continuous.EstimatorLoop`, the loop of
  :func:`udesmc.blocks.closed_loop`), numpy around the compiled model.

Divergence (a non-finite state, or a state beyond ``scenario.bounds``) raises
:class:`~udesmc.errors.SimulationDiverged` naming the time and the state; the
run up to that instant is kept in ``.partial``.

Momentum. Joint torques and the load torque act between bodies of the robot, so
with the term of Eq. (40) switched off the free-floating robot's total linear
and angular momentum stay at their initial values (zero from rest) whatever the
controllers do. Eq. (40) is added directly to the joint ACCELERATIONS; it is not
the effect of any force pair inside the robot, so it does change the momentum.

Anti-windup (``anti_windup=True``, off in the paper's runs) makes the
estimators take the saturated torque whatever ``estimator_torque`` says: the
UDE's integral action (the ``(1/t_f) int v dt`` of Eq. 18) then sees what the
plant really received and does not wind up. With the default
``estimator_torque = "saturated"`` it changes nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..control.bank import ControllerBank, vectorisable
from ..config.design import KINDS, estimator_feed
from ..config.scenario import MAX_SAMPLES
from ..errors import ConfigError, SimulationDiverged
from . import compiled as _c
from ..config.reference import shaped_reference
from .continuous import EstimatorLoop
from .pyloop import PythonLibrary, PythonLoop
from .results import Study, TrackingResult
from .scenario import ScenarioSetup

__all__ = ["run", "run_continuous", "paper_controllers", "CONTROLLER_NAMES", "closed_loop_rhs", "scalar_reference"]

#: The paper's controllers by name (:data:`udesmc.config.design.KINDS`).
CONTROLLER_NAMES = KINDS


def paper_controllers(gains, b, sample_time: float, names=CONTROLLER_NAMES, hold: str = "zoh") -> list:
    """The paper's controllers 1-3 built from a gains file (Tables 2-4) and the nominal b.

    The gains file's designs (:func:`udesmc.config.design.designs_from_gains`) made controllers by the one
    factory, :func:`udesmc.control.controllers.from_design`, each named by its kind.

    Parameters
    ----------
    gains : Gains
        The three controllers' gains (:func:`udesmc.config.load_gains`).
    b : array_like, shape (K,) or (K, K)
        Nominal input gains (Eq. 10) (1/(kg m^2)), or a nominal input matrix H0^-1 (a coupled
        nominal model).
    sample_time : float
        T_s (s).
    names : sequence of {"smc", "pd-ude", "smc-ude"}
        The controllers to build, in this order (default all three).
    hold : {"zoh", "foh"}
        The estimators' treatment of the angle between samples ("zoh" in the paper's runs); the
        SMC baseline has no estimator.

    Returns
    -------
    list
        One controller per name, in the order of `names`: :class:`~udesmc.control.SMC` (Table 3),
        :class:`~udesmc.control.PDUDE` (Table 4), :class:`~udesmc.control.SMCUDE` (Table 2), none
        with torque allocation.

    Raises
    ------
    ConfigError
        If a name is not one of :data:`CONTROLLER_NAMES`.
    """
    from ..config.design import Structure, designs_from_gains
    from ..control.controllers import from_design

    bad = [n for n in names if n not in KINDS]
    if bad:
        raise ConfigError("", "controller", bad[0], f"must be one of {', '.join(KINDS)}")
    designs = {d.kind: dataclasses.replace(d, name=d.kind) for d in designs_from_gains(gains, Structure(hold=hold))}
    return [from_design(designs[n], b, sample_time) for n in names]


def _use_compiled(bank, robot, compiled) -> bool:
    """Whether the sampled loop runs compiled (see :func:`run`)."""
    if compiled is False:
        return False
    if bank.slow or bank.n_controllers > _c.MAX_PLANTS or not _c.available(robot):
        if compiled:
            raise ConfigError("", "compiled", compiled,
                              f"the compiled sampled loop needs the C kernel, library controllers and at most "
                              f"{_c.MAX_PLANTS} of them")
        return False
    return True


def _reference_shapes(shapes, names) -> list[tuple[float, float]]:
    """Each controller's (reference_window, reference_start) (s), checked; None: (0, 0) for all, the
    references as they are (the paper)."""
    if shapes is None:
        return [(0.0, 0.0)] * len(names)
    shapes = list(shapes)
    if len(shapes) != len(names):
        raise ConfigError("", "reference_shapes", len(shapes), f"give one (window, start) per controller ({len(names)})")
    out = []
    for name, shape in zip(names, shapes):
        w, s = (float(v) for v in shape)
        for key, v in (("reference_window", w), ("reference_start", s)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError("", f"structure.{key}", v, f"controller {name!r}: must be finite and >= 0")
        out.append((w, s))
    return out


def _sensor_arrays(sensors, n: int, K: int) -> dict:
    """The measurement of each plant as arrays: ``noise`` (B, n, K) or None, ``quant`` (B,) (rad, 0: none),
    ``delay`` (B,) (samples), from each plant's :class:`~udesmc.config.scenario.SensorSpec` (None: exact)."""
    seqs = [None if m is None else m.noise_sequence(n) for m in sensors]
    noise = None if all(q is None for q in seqs) else np.ascontiguousarray(
        [np.zeros((n, K)) if q is None else q for q in seqs])
    return {"noise": noise, "quant": np.array([0.0 if m is None else m.quantum for m in sensors]),
            "delay": np.array([0 if m is None else m.delay for m in sensors], dtype=np.dtype("l"))}


def _check_plants(setup, plants, B: int):
    """`plants` as a list of B set-ups that can share one run with `setup`, or None without plants.

    Raises
    ------
    ConfigError
        For another count, robot structure, sample time, substeps, duration, references or bounds.
    """
    if plants is None:
        return None
    own = list(plants)
    if len(own) != B:
        raise ConfigError("", "plants", len(own), f"give one set-up per controller ({B})")
    sc = setup.scenario
    structure = setup.true_robot.params.structure
    for j, s in enumerate(own):
        o = s.scenario
        same = (s.true_robot.params.structure == structure and o.sample_time == sc.sample_time
                and o.substeps == sc.substeps and o.duration == sc.duration and o.reference == sc.reference
                and np.array_equal(s.bound_vector(), setup.bound_vector()))
        if not same:
            raise ConfigError("", f"plants[{j}]", s.scenario.source or j, "must share the run's robot structure, "
                              "sample time, substeps, duration, references and bounds")
    return own


def _describe(x, bounds, t: float, names, N: int, K: int) -> tuple[int, str]:
    """Index of the first plant (row of `x`) out of bounds and a message naming its state."""
    bad = ~(np.abs(x) <= bounds)
    j = int(np.argmax(bad.any(axis=1)))
    i = int(np.argmax(bad[j]))
    labels = (["x0 (m)", "y0 (m)"][:N - K - 1] + ["theta_0 (rad)"] + [f"theta_{m + 1} (rad)" for m in range(K)])
    labels += [f"d/dt {s.split(' ')[0]} ({'m/s' if s.startswith(('x0', 'y0')) else 'rad/s'})" for s in labels]
    v = x[j, i]
    what = "non-finite" if not np.isfinite(v) else f"beyond the bound {bounds[i]:g}"
    return j, (f"controller {names[j]!r}: state {labels[i]} = {v:.6g} is {what} at t = {t:.6g} s "
               f"(q = {np.array2string(x[j, :N], precision=4, max_line_width=10**6)})")     # one line


def run(setup: ScenarioSetup, controllers, *, estimator_torque: str | None = None, anti_windup: bool | None = None,
        substeps: int | None = None, duration: float | None = None, keep_going: bool = False,
        compiled: bool | None = None, plants=None, reference_shapes=None) -> Study:
    """Run the sampled closed loop of every controller on the scenario's true plant.

    Parameters
    ----------
    setup : ScenarioSetup
        From :func:`udesmc.sim.scenario.prepare`.
    controllers : sequence
        Controller objects (``udesmc.control.controllers``: ``name``, ``uses_true_rate``,
        ``reset()``, ``output(theta, ref_pos, ref_vel, ref_acc, true_rate=None)``,
        ``advance(theta, tau_used)``, ``rate_hat``, ``d_hat``). They are reset first.
    estimator_torque : {"commanded", "saturated"}, optional
        What the estimators take; default the scenario's option.
    anti_windup : bool, optional
        Default the scenario's option (off in the paper). See the module notes.
    substeps : int, optional
        RK4 steps per sample period; default the scenario's.
    duration : float, optional
        Shorter run (s), a whole number of samples; default the scenario's duration.
    keep_going : bool
        If True, a diverged plant is stopped and marked (``result.diverged``) while the
        others run on; no error is raised. If False (default) the first divergence raises.
    compiled : bool, optional
        True: the loop's definition (:mod:`udesmc.sim.loop`) printed to C and compiled with the
        model's kernel (``udesmc_sampled``). False: the same definition run in Python
        (:mod:`udesmc.sim.pyloop`) around the robot's stepper; duck-typed controllers are called
        through their own ``output``/``advance`` there. The same arithmetic either way (the tests
        compare them). Default: compiled when the C kernel is loaded and every controller is a
        library controller (torque allocation included).
    plants : sequence of ScenarioSetup, optional
        One set-up per controller: controller j runs on the true plant of ``plants[j]`` (its physical
        parameters, torque limit, load torque and Eq. 40 term; a Monte Carlo campaign's drawn runs),
        all in ONE compiled call. They must share `setup`'s robot structure, timing, references and
        bounds. Without the compiled loop each plant runs on its own (the same arithmetic). Each
        result's ``setup`` is its plant's. Default: every controller on `setup`'s plant.
    reference_shapes : sequence of (float, float), optional
        Beyond the paper: one (reference_window, reference_start) (s) per controller; controller j tracks
        the scenario's references smoothed over the window and blended in from rest over the start
        (:func:`udesmc.config.reference.shaped_reference`; a design's ``structure``, carried by
        :class:`udesmc.sim.design.DesignRun`); its error is still to the scenario's references. Default:
        (0, 0) for every controller, the references as they are.

    Returns
    -------
    Study

    Raises
    ------
    SimulationDiverged
        With ``.partial`` (a Study up to the failure), ``.time`` (s) and ``.state``.
    """
    sc = setup.scenario
    est = estimator_torque or sc.structure.estimator_torque
    if est not in ("commanded", "saturated"):
        raise ConfigError("", "estimator_torque", est, "must be 'commanded' or 'saturated'")
    aw = sc.structure.anti_windup if anti_windup is None else bool(anti_windup)
    use_sat = estimator_feed(est, aw) == "saturated"
    n_sub = sc.substeps if substeps is None else int(substeps)
    if n_sub < 1:
        raise ConfigError("", "substeps", n_sub, "must be >= 1")
    Ts = sc.sample_time
    n = sc.n_samples if duration is None else int(round(duration / Ts))
    if n < 1 or n > sc.n_samples:
        raise ConfigError("", "duration", duration, f"must be between {Ts} and {sc.duration} s")
    if n > MAX_SAMPLES:          # a scenario built in code (a file's is checked when it is read)
        raise ConfigError(sc.source, "duration", sc.duration, f"with sample_time = {Ts} is {n:,} samples; at most "
                                                              f"{MAX_SAMPLES:,} are allowed")
    ctrls = list(controllers)
    if not ctrls:
        raise ConfigError("", "controllers", ctrls, "give at least one controller")
    names = [c.name for c in ctrls]
    if len(set(names)) != len(names):
        names = [f"{nm}#{j + 1}" for j, nm in enumerate(names)]
    windows = _reference_shapes(reference_shapes, names)
    robot = setup.true_robot
    N, K, B = robot.n_dof, robot.n_joints, len(ctrls)
    own = _check_plants(setup, plants, B)
    bank = ControllerBank(ctrls, K)      # the laws and estimators of all controllers, vectorised
    bank.reset()
    use_c = _use_compiled(bank, robot, compiled)
    if own is not None and not use_c:
        # no compiled loop: each plant on its own, through the same loop
        parts = [run(own[j], [c], estimator_torque=estimator_torque, anti_windup=anti_windup, substeps=substeps,
                     duration=duration, keep_going=keep_going, compiled=compiled, reference_shapes=[windows[j]])
                 for j, c in enumerate(ctrls)]
        return Study(results={nm: next(iter(p.results.values())) for nm, p in zip(names, parts)}, setup=setup,
                     wall_s=sum(p.wall_s for p in parts))
    t = np.arange(n + 1) * Ts
    rp, rv, ra = setup.reference(t)
    X = np.zeros((n + 1, B, 2 * N))
    tau_cmd = np.zeros((B, n, K))        # per plant contiguous rows
    tau_sat = np.zeros((B, n, K))
    rate_hat = np.zeros((B, n, K))
    d_hat = np.zeros((B, n, K))
    tau_est = tau_sat if use_sat else tau_cmd
    load = setup.load_torque
    sat = setup.saturation
    bounds = setup.bound_vector()
    active = np.ones(B, dtype=bool)
    end = np.full(B, n)                  # last valid sample index of each plant
    msgs: list[str | None] = [None] * B
    err = None
    x = None                             # the plants' states, (B, 2N), set below

    def out_of_bounds(k: int) -> bool:
        """Mark the plants that left their bounds at sample k; True if the run must stop."""
        nonlocal err
        bad = active & ~(np.abs(x) <= bounds).all(axis=1)
        for j in np.flatnonzero(bad):
            _, msg = _describe(x[j:j + 1], bounds, t[k], [names[j]], N, K)
            end[j], msgs[j] = k, msg
            if not keep_going:
                err = (msg, t[k], x[j].copy())
                end[:] = np.minimum(end, k)
                return True
            active[j] = False
            x[j] = 0.0                   # a stopped plant is carried along at rest, unrecorded
        return not active.any()

    per = own or [setup] * B
    if use_c:
        x = np.zeros((B, 2 * N))         # the plant starts at rest at q = 0
    else:
        stepper = robot.stepper(B, Ts, n_sub, setup.perturbation)  # advances stepper.x in place
        x = stepper.x                    # the plants share `setup`'s true plant (own plants ran one by one)
    act = np.ones(B, dtype=np.dtype("l"))
    pert = [s.perturbation for s in per]
    amp = None if all(q is None for q in pert) else np.ascontiguousarray(
        [np.zeros(K) if q is None else np.broadcast_to(np.asarray(q[0], dtype=float), (K,)) for q in pert])
    # the references each controller tracks: the scenario's, or smoothed (a design option beyond the paper)
    distinct = sorted(set(windows))
    refs = [np.concatenate([rp, rv, ra] if w == (0.0, 0.0) else shaped_reference(sc.reference, t, *w), axis=1)[:n]
            for w in distinct]
    loop = _c.SampledLoop(x=x, ref=np.ascontiguousarray(refs),
                          ref_of=np.array([distinct.index(w) for w in windows], dtype=np.dtype("l")), bank=bank.packed(),
                          active=act, Ts=Ts, nsub=n_sub,
                          p=np.ascontiguousarray([s.true_robot.parameter_vector for s in per] if use_c
                                                 else np.zeros((B, 1)), dtype=float),  # the stepper has its own
                          sat=np.array([s.saturation for s in per], dtype=float),
                          load=np.ascontiguousarray([np.broadcast_to(np.asarray(s.load_torque, dtype=float), (K,))
                                                     for s in per]),
                          use_sat=use_sat, bounds=np.ascontiguousarray(bounds, dtype=float), X=X,
                          tau_cmd=tau_cmd, tau_sat=tau_sat, rate_hat=rate_hat, d_hat=d_hat, amp=amp,
                          wn=np.array([0.0 if q is None else float(q[1]) for q in pert]),
                          **_sensor_arrays([s.scenario.sensors for s in per], n, K))
    # the one loop (udesmc.sim.loop): compiled, or the same definition run in Python
    step = (lambda k0: loop.run(robot, k0)) if use_c else PythonLoop(loop, stepper, N, ctrls, bank.slow).run
    t0 = time.perf_counter()
    k = 0
    while True:
        k = step(k)
        if k >= n:
            if not (np.abs(x) <= bounds).all():
                out_of_bounds(n)
            break
        if out_of_bounds(k):
            break
        act[:] = active
    wall = time.perf_counter() - t0
    results = {}
    for j, c in enumerate(ctrls):
        m = int(end[j])
        # a plant that diverged at sample m keeps its state there (the offending state) but no torque after it
        results[names[j]] = TrackingResult(
            controller=names[j], t=t[:m + 1], x=X[:m + 1, j].copy(), tau_cmd=tau_cmd[j, :m].copy(),
            tau=tau_sat[j, :m].copy(), tau_est=tau_est[j, :m].copy(), rate_hat=rate_hat[j, :m].copy(),
            d_hat=d_hat[j, :m].copy(), ref=(rp[:m + 1], rv[:m + 1], ra[:m + 1]), setup=own[j] if own else setup,
            wall_s=wall / B,
            diverged=msgs[j], options={"estimator_torque": est, "anti_windup": aw, "substeps": n_sub,
                                       "mode": "sampled", "sample_time": Ts})
    study = Study(results, setup, wall_s=wall)
    if err is not None:
        raise SimulationDiverged(err[0], time=float(err[1]), state=err[2], partial=study)
    return study


def closed_loop_rhs(setup: ScenarioSetup, controller):
    """The continuous-time closed loop ``xdot = f(t, x)`` of a controller without states.

    tau = sat(controller law at (theta, true rate, reference(t))) + load torque, then the
    true plant's forward dynamics with Eq. (40). Used by :func:`run_continuous` and by
    independent integrators (scipy) in the checks.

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
