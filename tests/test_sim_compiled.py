"""The compiled loops against the Python ones: the law printed to C, the sampled loop, the continuous modes."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from udesmc.config import load_gains, load_scenario
from udesmc.control import PDUDE, SMC, SMCUDE
from udesmc.control.bank import ControllerBank
from udesmc.errors import ConfigError, SimulationDiverged
from udesmc.sim import compiled, engine, prepare

from conftest import reference_law
from test_sim_standin import TruePD


@pytest.fixture(scope="module")
def gains():
    return load_gains()


def _assert_same_study(a, b, atol_x, atol_tau):
    assert list(a) == list(b)
    for name in a:
        ra, rb = a[name], b[name]
        assert ra.diverged == rb.diverged, name
        np.testing.assert_array_equal(ra.t, rb.t)
        np.testing.assert_allclose(ra.x, rb.x, rtol=0, atol=atol_x, err_msg=name)
        for field in ("tau_cmd", "tau", "tau_est", "rate_hat", "d_hat"):
            np.testing.assert_allclose(getattr(ra, field), getattr(rb, field), rtol=0, atol=atol_tau,
                                       err_msg=f"{name}.{field}")


@pytest.mark.requires_c_kernel
def test_compiled_law_equals_the_numpy_law(setup, gains):
    """ClosedLoopField (law printed to C from feedback_law) against the law written out from the paper (D > 0 in
    SMC + UDE) + torque map + model in numpy."""
    robot, K = setup.true_robot, setup.n_joints
    rng = np.random.default_rng(3)
    coupled = np.linalg.inv(robot.generalized_inertia(np.zeros(robot.n_dof)))
    ctrls = [SMC.from_gains(gains.smc, setup.b), SMC.from_gains(gains.smc, coupled),
             PDUDE.from_gains(gains.pd_ude, setup.b, 0.001), SMCUDE.from_gains(gains.smc_ude, setup.b, 0.001)]
    for c in ctrls:
        g, M = np.array(c.law_gains()), c.torque_matrix()
        field = compiled.ClosedLoopField(robot, g, M, setup.saturation, setup.load_torque, batch=4,
                                        perturbation=setup.perturbation)
        for trial in range(6):
            x = rng.normal(scale=0.3, size=2 * robot.n_dof)
            ref = rng.normal(scale=0.2, size=3 * K)
            if trial == 0:                                  # s = 0 exactly: sgn(0) = 0 in both
                ref[:K], ref[K:2 * K] = x[3:9], x[12:18]
            field.ref[:] = ref
            v, _ = reference_law(x[3:9], x[12:18], ref[:K], ref[K:2 * K], ref[2 * K:], *c.law_gains())
            Q = np.zeros(robot.n_dof)
            Q[3:] = np.clip(M @ v, -setup.saturation, setup.saturation) + setup.load_torque
            want = robot.rhs(x, Q, perturbation=setup.perturbation)
            np.testing.assert_allclose(field(x), want, rtol=1e-12, atol=1e-12, err_msg=c.name)
            X = x + rng.normal(scale=0.05, size=(4, 2 * robot.n_dof))
            F = field.batch(X)
            for i in range(4):
                np.testing.assert_allclose(F[i], field(X[i]), rtol=0, atol=1e-14)


@pytest.mark.requires_c_kernel
@pytest.mark.parametrize("case", ["paper", "commanded", "foh-free-floating", "coupled"])
def test_compiled_sampled_loop_equals_the_python_loop(robot, gains, case):
    sc = load_scenario()
    kw = {}
    if case == "commanded":
        kw = {"estimator_torque": "commanded"}
    if case == "foh-free-floating":
        sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, estimator_hold="foh",
                                                                    nominal_b="free_floating"))
    if case == "coupled":
        sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, nominal_b="coupled"))
    st = prepare(sc, robot)
    ctrls = engine.paper_controllers(gains, st.nominal_input, sc.sample_time, hold=sc.controller.estimator_hold)
    a = engine.run(st, ctrls, duration=1.5, compiled=True, keep_going=True, **kw)
    b = engine.run(st, ctrls, duration=1.5, compiled=False, keep_going=True, **kw)
    _assert_same_study(a, b, atol_x=1e-9, atol_tau=1e-6)


@pytest.mark.requires_c_kernel
def test_compiled_torque_allocation_equals_the_python_loop(robot, gains):
    """Torque allocation under the limit (bounded least squares, coupled H0 and diagonal b) in C and in Python."""
    sc = load_scenario()
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, nominal_b="coupled"))
    st = prepare(sc, robot)
    g = gains.smc_ude
    lim = 0.6 * st.saturation
    make = lambda b, cls=SMCUDE: SMCUDE(g.lam, g.eta0, g.D, g.tf, g.observer_poles, b, sc.sample_time,
                                       torque_limit=lim)
    ctrls = [make(st.nominal_input), make(st.b), make(np.linalg.inv(np.linalg.inv(st.nominal_input) * 1.3))]
    for j, c in enumerate(ctrls):
        c.name = f"alloc-{j}"
    a = engine.run(st, ctrls, duration=1.5, compiled=True, keep_going=True)
    b = engine.run(st, ctrls, duration=1.5, compiled=False, keep_going=True)
    _assert_same_study(a, b, atol_x=1e-9, atol_tau=1e-6)
    for name in a:
        tau = np.abs(a[name].tau_cmd)
        # the allocation was active (some torques held at the limit, others strictly inside it)
        at = np.isclose(tau, lim, rtol=0, atol=1e-12)
        assert tau.max() <= lim + 1e-12 and at.any(axis=1).sum() >= 5, name
        assert (at.any(axis=1) & (tau < lim - 1e-6).any(axis=1)).any(), name


@pytest.mark.requires_c_kernel
def test_compiled_keep_going_stops_the_same_plants_at_the_same_samples(robot, gains):
    """Tight bounds: the plants leave them at different samples; the compiled loop resumes after each stop."""
    sc = load_scenario()
    sc = dataclasses.replace(sc, bounds=dataclasses.replace(sc.bounds, joint_angle=0.12))
    st = prepare(sc, robot)
    ctrls = engine.paper_controllers(gains, st.b, sc.sample_time)
    a = engine.run(st, ctrls, duration=3.0, compiled=True, keep_going=True)
    b = engine.run(st, ctrls, duration=3.0, compiled=False, keep_going=True)
    stopped = [name for name in a if a[name].diverged]
    assert len(stopped) >= 2 and len({len(a[n].t) for n in stopped}) >= 2, "the case must stop plants at two samples"
    _assert_same_study(a, b, atol_x=1e-9, atol_tau=1e-6)
    with pytest.raises(SimulationDiverged) as info:
        engine.run(st, ctrls, duration=3.0, compiled=True)
    err = info.value
    first = min(len(a[n].t) for n in stopped) - 1
    assert err.time == pytest.approx(first * sc.sample_time)
    assert "beyond the bound 0.12" in str(err)


class OwnMethods:
    """A library controller seen as a duck-typed one: the loop then calls its own output and advance."""

    def __init__(self, c):
        self.c, self.name, self.uses_true_rate = c, c.name + "-own", c.uses_true_rate

    def reset(self):
        self.c.reset()

    def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate=None):
        return self.c.output(theta, ref_pos, ref_vel, ref_acc, true_rate=true_rate)

    def advance(self, theta, tau_used):
        self.c.advance(theta, tau_used)

    @property
    def rate_hat(self):
        return self.c.rate_hat

    @property
    def d_hat(self):
        return self.c.d_hat


@pytest.mark.parametrize("estimator_torque", ["commanded", "saturated"])
def test_the_loop_equals_the_controllers_own_output_and_advance(setup, gains, estimator_torque):
    """The loop's definition (law, estimators, Eq. 11, allocation) against each controller's own methods.

    The same controllers run once as library controllers (the loop's arithmetic, both backends) and once
    wrapped so that the loop calls their own ``output``/``advance``; with a duck-typed law in the batch.
    """
    ts = setup.sample_time
    make = lambda: [SMC.from_gains(gains.smc, setup.b, ts), PDUDE.from_gains(gains.pd_ude, setup.b, ts, "foh"),
                    SMCUDE.from_gains(gains.smc_ude, setup.b, ts),
                    SMCUDE(gains.smc_ude.lam, gains.smc_ude.eta0, gains.smc_ude.D, gains.smc_ude.tf,
                           gains.smc_ude.observer_poles, setup.b, ts, torque_limit=2.0)]
    opts = dict(duration=0.4, keep_going=True, estimator_torque=estimator_torque)
    lib = engine.run(setup, make() + [TruePD(4.0, 3.0, setup.b)], **opts)
    own = engine.run(setup, [OwnMethods(c) for c in make()] + [TruePD(4.0, 3.0, setup.b)], **opts)
    runs = [lib]
    if compiled.available(setup.true_robot):
        runs.append(engine.run(setup, make(), compiled=True, **opts))
    for r in runs:
        for a, b in zip(r.results.values(), own.results.values()):
            assert a.diverged is None and b.diverged is None
            np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=0, atol=1e-9, err_msg=a.controller)
            np.testing.assert_allclose(a.d_hat, b.d_hat, rtol=0, atol=1e-9, err_msg=a.controller)
            np.testing.assert_allclose(a.rate_hat, b.rate_hat, rtol=0, atol=1e-9, err_msg=a.controller)
            np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-11, err_msg=a.controller)
    limited = lib.results[list(lib.results)[3]]
    assert np.abs(limited.tau_cmd).max() == pytest.approx(2.0), "the allocation must have acted"
    assert np.abs(limited.d_hat).max() > 1e-3, "the estimators must have moved for the check to mean anything"


def test_compiled_mode_is_refused_where_it_cannot_run(setup, gains):
    law = TruePD(4.0, 3.0, setup.b)
    with pytest.raises(ConfigError, match="compiled"):
        engine.run(setup, [law], duration=0.01, compiled=True)
    with pytest.raises(ConfigError, match="compiled"):
        engine.run_continuous(setup, law, 0.001, duration=0.01, compiled=True)
    # without compiled=True the same runs take the Python paths
    assert engine.run(setup, [law], duration=0.01)["true-pd"].diverged is None

    class Bolder(SMC):                                      # a subclass with its own law is not vectorised
        def _feedback(self, theta, rate, ref_pos, ref_vel, ref_acc):
            return 2.0 * super()._feedback(theta, rate, ref_pos, ref_vel, ref_acc)

    bold, plain = Bolder.from_gains(gains.smc, setup.b, 0.001), SMC.from_gains(gains.smc, setup.b, 0.001)
    bank = ControllerBank([bold, plain], setup.n_joints)
    assert bank.slow == [0] and bank.fast == [1]
    with pytest.raises(ConfigError, match="compiled"):
        engine.run(setup, [bold], duration=0.01, compiled=True)
    with pytest.raises(ConfigError, match="compiled"):
        engine.run_continuous(setup, bold, 0.001, duration=0.01, compiled=True)
    first = engine.run(setup, [bold, plain], duration=setup.sample_time)   # one sample from rest
    tau = [r.tau_cmd[0] for r in first.results.values()]
    assert np.abs(tau[1]).max() > 0.0
    np.testing.assert_allclose(tau[0], 2.0 * tau[1], rtol=1e-12)


@pytest.mark.requires_c_kernel
def test_compiled_continuous_equals_the_python_rk4_and_scipy_paths(setup, gains):
    smc = engine.paper_controllers(gains, setup.b, setup.sample_time, ["smc"])[0]
    a = engine.run_continuous(setup, smc, 0.001, duration=1.0, compiled=True)
    b = engine.run_continuous(setup, smc, 0.001, duration=1.0, compiled=False)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=0, atol=1e-9)
    for method in ("LSODA", "odeint"):
        c = engine.run_continuous(setup, smc, 0.01, duration=1.0, method=method, rtol=1e-8, compiled=True)
        d = engine.run_continuous(setup, smc, 0.01, duration=1.0, method=method, rtol=1e-8, compiled=False)
        np.testing.assert_array_equal(c.t, a.t[::10])
        # two integrations at rtol 1e-8 of the same field: both within 1e-6 rad of the RK4 run
        for r in (c, d):
            np.testing.assert_allclose(r.x[:, 3:9], a.x[::10, 3:9], rtol=0, atol=1e-6, err_msg=method)


def test_odeint_matches_dop853_across_the_reference_stop(robot, gains):
    """The adaptive paths split at the stop and take the references from the left before it."""
    sc = dataclasses.replace(load_scenario(), duration=2.0)
    sc = dataclasses.replace(sc, reference=dataclasses.replace(sc.reference, stop_time=1.0))
    st = prepare(sc, robot)
    smc = engine.paper_controllers(gains, st.b, sc.sample_time, ["smc"])[0]
    f = engine.closed_loop_rhs(st, smc)
    x, rows = np.zeros(18), []
    t_rec = np.round(np.arange(0.0, 2.0 + 1e-9, 0.01), 10)
    for lo, hi, cap in ((0.0, 1.0, np.nextafter(1.0, 0.0)), (1.0, 2.0, np.inf)):
        pts = t_rec[(t_rec > lo) & (t_rec <= hi)]
        sol = solve_ivp(lambda t, y: f(min(t, cap), y), (lo, hi), x, method="DOP853", rtol=1e-11, atol=1e-13,
                        t_eval=pts)
        rows.append(sol.y.T)
        x = sol.y[:, -1]
    ref = np.vstack([np.zeros((1, 18))] + rows)
    r = engine.run_continuous(st, smc, 0.01, method="odeint", rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(r.x, ref, rtol=0, atol=1e-6)
    assert np.max(np.abs(r.x[:, 12:18])) > 0.1


def test_scipy_paths_stop_at_the_bounds_with_a_partial_result(robot, gains):
    sc = load_scenario()
    sc = dataclasses.replace(sc, duration=2.0, bounds=dataclasses.replace(sc.bounds, joint_angle=0.05))
    st = prepare(sc, robot)
    smc = engine.paper_controllers(gains, st.b, sc.sample_time, ["smc"])[0]
    for method in ("rk4", "odeint"):
        h = 0.001 if method == "rk4" else 0.01
        with pytest.raises(SimulationDiverged, match="beyond the bound 0.05") as info:
            engine.run_continuous(st, smc, h, method=method, rtol=1e-7)
        err = info.value
        assert 0 < err.time < 2.0 and np.max(np.abs(err.state[3:9])) > 0.05
        assert err.partial.t[-1] == pytest.approx(err.time)


@pytest.mark.requires_c_kernel
def test_plants_with_their_own_parameters_run_in_one_call_as_each_alone(robot, gains):
    """engine.run(plants=...): five plants with their own masses, torque limit, load and Eq. 40 amplitude (and
    one without Eq. 40) in ONE compiled call give, bitwise, what each gives alone; the Python path (each plant
    on its own through the bank) agrees to 1e-9 rad; a plant of another timing is refused, naming it."""
    sc = dataclasses.replace(load_scenario(), duration=1.0)
    base = prepare(sc, robot)
    rng = np.random.default_rng(11)
    plants = []
    for j in range(5):
        K = robot.n_joints
        s = prepare(dataclasses.replace(
            sc, plant=dataclasses.replace(sc.plant, link_mass_scale=float(rng.uniform(1.0, 1.4))),
            actuator=dataclasses.replace(sc.actuator, saturation=float(rng.uniform(8.0, 12.0)),
                                         load_torque=tuple(rng.uniform(0.0, 1.0, K))),
            perturbation=dataclasses.replace(sc.perturbation, amplitude=tuple(
                np.zeros(K) if j == 3 else rng.uniform(0.0, 0.05, K)))), robot, nominal=base.nominal)
        plants.append(s)
    assert len({tuple(p.true_robot.parameter_vector) for p in plants}) == 5
    g = gains.smc_ude
    ctrls = [SMCUDE(g.lam, g.eta0, g.D, g.tf, g.observer_poles, base.b * 2.0, sc.sample_time) for _ in plants]
    for j, c in enumerate(ctrls):
        c.name = f"plant-{j}"
    together = engine.run(base, ctrls, plants=plants, keep_going=True)
    for j, (c, s) in enumerate(zip(ctrls, plants)):
        alone = engine.run(s, [c], keep_going=True)[c.name]
        r = together[c.name]
        assert r.setup is s and r.diverged == alone.diverged
        for field in ("x", "tau_cmd", "tau", "rate_hat", "d_hat"):
            np.testing.assert_array_equal(getattr(r, field), getattr(alone, field), err_msg=f"{j} {field}")
    slow = engine.run(base, ctrls, plants=plants, keep_going=True, compiled=False)
    _assert_same_study(together, slow, atol_x=1e-9, atol_tau=1e-6)
    # the plants differ: their runs do
    assert np.abs(together["plant-0"].x - together["plant-1"].x).max() > 1e-4
    other = prepare(dataclasses.replace(sc, sample_time=0.002), robot, nominal=base.nominal)
    with pytest.raises(ConfigError, match=r"plants\[1\]"):
        engine.run(base, ctrls[:2], plants=[plants[0], other])
    with pytest.raises(ConfigError, match="one set-up per controller"):
        engine.run(base, ctrls, plants=plants[:2])


def test_continuous_definition_in_python_equals_it_driven_by_the_controllers_output(setup, gains):
    """The continuous loop's one definition run in Python: its law (feedback_law on floats, tau = M v) against the
    same definition taking the torque from the controller's own numpy ``output`` (the hook of a controller written
    in Python), and its derivative against engine.closed_loop_rhs (the controller's output, np.clip, robot.rhs)."""
    from udesmc.sim.pyloop import PythonLibrary

    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    smc = engine.paper_controllers(gains, setup.b, setup.sample_time, ["smc"])[0]
    g, M = np.array(smc.law_gains(), dtype=float), smc.torque_matrix()
    h, n = 0.002, 250
    tk = np.arange(n) * h
    ref = np.stack(setup.reference(np.stack([tk, tk + 0.5 * h, np.nextafter(tk + h, -np.inf)], 1)), axis=2)
    runs = [compiled.closed_loop_rk4(robot, np.zeros(2 * N), h, ref, g, M, setup.saturation, setup.load_torque,
                                     setup.bound_vector(), every=5, perturbation=setup.perturbation, lib=lib)
            for lib in (PythonLibrary(robot), PythonLibrary(robot, controller=smc))]
    (s1, x1, r1), (s2, x2, r2) = runs
    assert s1 == s2 == 0 and r1.shape == (1 + n // 5, 2 * N)
    assert np.abs(r1[-1, 3:N]).max() > 1e-3                      # the joints moved
    np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-12)
    # the derivative of a batch of states against the controller's own closed loop
    field = compiled.ClosedLoopField(robot, g, M, setup.saturation, setup.load_torque, batch=3,
                                     perturbation=setup.perturbation, lib=PythonLibrary(robot))
    f = engine.closed_loop_rhs(setup, smc)
    rng = np.random.default_rng(3)
    X = rng.normal(scale=0.2, size=(3, 2 * N))
    t = 0.7
    field.ref[:] = np.concatenate(setup.reference(t))
    np.testing.assert_allclose(field.batch(X), np.array([f(t, x) for x in X]), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="'rec' must have shape|'y' must have shape"):
        PythonLibrary(robot).call("udesmc_cl_rk4", n=n, p=robot.parameter_vector, y=np.zeros(2 * N + 1), h=h, ref=ref,
                                  g=g, M=M, sat=setup.saturation, load=np.asarray(setup.load_torque, float),
                                  amp=None, wn=0.0, bounds=setup.bound_vector(), every=1,
                                  rec=np.zeros((n + 1, 2 * N)))
