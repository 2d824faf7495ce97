"""The sampled closed loop on the full nonlinear free-floating plant (:func:`run`).

The sampled loop of the paper's study. At each sample t_k the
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
(:mod:`udesmc.sim.pyloop`) around the model's forward dynamics, the plants batched with their own
parameters as in the compiled call.

More controllers than one call takes (:data:`udesmc.sim.compiled.MAX_PLANTS`) run in calls of that many, with
the results of one call. The continuous loop is :mod:`udesmc.sim.continuous_run`.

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

from ..config.design import estimator_feed
from ..config.reference import shaped_reference
from ..config.scenario import MAX_SAMPLES
from ..control.bank import ControllerBank
from ..errors import ConfigError, SimulationDiverged
from . import compiled as _c
from .pyloop import PythonLoop
from .results import Study, TrackingResult
from .scenario import ScenarioSetup

__all__ = ["run"]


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
        Any number: more than :data:`udesmc.sim.compiled.MAX_PLANTS` run in calls of that many, with the
        results of one call (a divergence without `keep_going` stops every plant at its sample).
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
        (:mod:`udesmc.sim.pyloop`) around the model's forward dynamics; duck-typed controllers are called
        through their own ``output``/``advance`` there. The same arithmetic either way (the tests
        compare them). Default: compiled when the C kernel is loaded and every controller is a
        library controller (torque allocation included).
    plants : sequence of ScenarioSetup, optional
        One set-up per controller: controller j runs on the true plant of ``plants[j]`` (its physical
        parameters, torque limit, load torque and Eq. 40 term; a Monte Carlo campaign's drawn runs),
        all in ONE call of the loop (compiled, or the same definition in Python, each plant with its own
        parameters either way). They must share `setup`'s robot structure, timing, references and
        bounds. Each result's ``setup`` is its plant's. Default: every controller on `setup`'s plant.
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
    B = len(ctrls)
    own = _check_plants(setup, plants, B)
    batch = dict(est=est, aw=aw, use_sat=use_sat, n_sub=n_sub, n=n, compiled=compiled)
    if B <= _c.MAX_PLANTS:
        return _run_batch(setup, ctrls, names, own, keep_going, windows=windows, **batch)
    return _run_chunks(setup, ctrls, names, own, keep_going, batch, windows)


def _cut(r: TrackingResult, m: int, diverged) -> TrackingResult:
    """`r` up to sample m (the state at m kept, no torque after it), with the divergence message `diverged`."""
    return dataclasses.replace(r, t=r.t[:m + 1], x=r.x[:m + 1], tau_cmd=r.tau_cmd[:m], tau=r.tau[:m],
                               tau_est=r.tau_est[:m], rate_hat=r.rate_hat[:m], d_hat=r.d_hat[:m],
                               ref=tuple(a[:m + 1] for a in r.ref), diverged=diverged)


def _run_chunks(setup, ctrls, names, own, keep_going: bool, batch: dict, windows) -> Study:
    """More controllers than one call of the loop takes (:data:`udesmc.sim.compiled.MAX_PLANTS`): the run in calls of
    at most that many, the same results as one call (the plants are independent): without `keep_going` the first
    divergence stops every plant at its sample and raises, naming the first plant (in order) that left there."""
    M = _c.MAX_PLANTS
    results, wall = {}, 0.0
    for lo in range(0, len(ctrls), M):
        part = _run_batch(setup, ctrls[lo:lo + M], names[lo:lo + M], None if own is None else own[lo:lo + M], True,
                          windows=windows[lo:lo + M], **batch)
        results.update(part.results)
        wall += part.wall_s
    stops = [(len(r.t) - 1, j) for j, r in enumerate(results.values()) if r.diverged]
    if keep_going or not stops:
        return Study(results, setup, wall_s=wall)
    m, first = min(stops)
    results = {nm: _cut(r, min(m, len(r.t) - 1), r.diverged if j == first else None)
               for j, (nm, r) in enumerate(results.items())}
    r = results[names[first]]
    raise SimulationDiverged(r.diverged, time=float(r.t[m]), state=r.x[m].copy(),
                             partial=Study(results, setup, wall_s=wall))


def _run_batch(setup, ctrls, names, own, keep_going: bool, *, windows, est: str, aw: bool, use_sat: bool, n_sub: int,
               n: int,
               compiled) -> Study:
    """One call of the sampled loop (compiled or in Python) for at most MAX_PLANTS controllers (:func:`run`)."""
    sc = setup.scenario
    Ts = sc.sample_time
    robot = setup.true_robot
    N, K, B = robot.n_dof, robot.n_joints, len(ctrls)
    bank = ControllerBank(ctrls, K)      # the laws and estimators of all controllers, vectorised
    bank.reset()
    use_c = _use_compiled(bank, robot, compiled)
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
            _, msg = _describe(x[j:j + 1], bounds, t[k], [ctrls[j].name], N, K)   # as it says alone (not 'name#j')
            end[j], msgs[j] = k, msg
            if not keep_going:
                err = (msg, t[k], x[j].copy())
                end[:] = np.minimum(end, k)
                return True
            active[j] = False
            x[j] = 0.0                   # a stopped plant is carried along at rest, unrecorded
        return not active.any()

    per = own or [setup] * B
    x = np.zeros((B, 2 * N))             # the plants start at rest at q = 0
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
                          p=np.ascontiguousarray([_c.parameters(s.true_robot) for s in per], dtype=float),
                          sat=np.array([s.saturation for s in per], dtype=float),
                          load=np.ascontiguousarray([np.broadcast_to(np.asarray(s.load_torque, dtype=float), (K,))
                                                     for s in per]),
                          use_sat=use_sat, bounds=np.ascontiguousarray(bounds, dtype=float), X=X,
                          tau_cmd=tau_cmd, tau_sat=tau_sat, rate_hat=rate_hat, d_hat=d_hat, amp=amp,
                          wn=np.array([0.0 if q is None else float(q[1]) for q in pert]),
                          **_sensor_arrays([s.scenario.sensors for s in per], n, K))
    # the one loop (udesmc.sim.loop): compiled, or the same definition run in Python
    step = (lambda k0: loop.run(robot, k0)) if use_c else PythonLoop(loop, robot, N, ctrls, bank.slow).run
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
