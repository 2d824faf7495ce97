"""The torque-limit lower bound (udesmc.studies.bound) against computations that share nothing with its programme.

* The acceleration limit a(u) of each window's direction and of every joint's unit vector against a brute-force
  maximum of |u^T theta''| over the 2^K vertices of the torque box, from the plant's forward dynamics
  (``robot.rhs``) at every node of the programme's horizon along the reference, plus the Eq. (40) worst case
  sum_i |u_i| amplitude_i: 1e-9 relative (the bound's own formula is limit ||H*^-1 u||_1 + |u^T g|).
* From rest, |z(t)| <= a t^2 / 2 for every trajectory, so max |z - z_d| >= max_t (|z_d(t)| - a t^2 / 2); the
  trajectory at full acceleration up to that time, then on z_d with a constant offset (|z_d''| <= a, checked),
  attains it, so it is the continuous optimum. For a ramp z_d = v t it is the closed form v^2 / (2 a). The
  programme on its grid is a relaxation of the continuous problem: its value lies in [optimum - a h^2, optimum]
  (h the grid step), for the row in the chosen direction and for every resolved joint.
* The bound holds for what is achieved: for every window and every design the report runs on the scenario's plant
  (the configuration's designs, also with the other b and with the estimator's torque feed flipped, the grid designs
  and their ZOH counterparts, the package's tuned designs), each joint's largest error over the window is
  at least that joint's bound and the row's largest at least the row's bound.

The golden numbers of tests/test_bound.py stay beside these as a regression guard.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from udesmc.config import load_scenario
from udesmc.model import load
from udesmc.sim import prepare
from udesmc.studies import bound as B

WINDOWS = ("whole", "start", "stop")


@pytest.fixture(scope="module")
def setup():
    return prepare(load_scenario(), load())


@pytest.fixture(scope="module")
def bounds(setup):
    """The report's lower bounds (from the cache or the shipped files, as the report reads them)."""
    return {w: b.lower for w, b in B.limit_brackets(setup, WINDOWS, achievable="none").items()}


def _reference_states(setup, t):
    """The plant's state along the reference at times t: joints on the reference, base from zero momentum."""
    from udesmc.model.nominal import joint_trajectory_configurations

    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    pos, vel, _ = setup.reference(np.minimum(t, np.nextafter(setup.scenario.duration, 0.0)))
    q = joint_trajectory_configurations(robot, pos)
    H = robot.mass_matrix(q)
    vb = -np.linalg.solve(H[:, :N - K, :N - K], H[:, :N - K, N - K:] @ vel[..., None])[..., 0]
    return np.concatenate([q, vb, vel], axis=1)


@pytest.fixture(scope="module")
def vertex_accelerations(setup):
    """(t (n,), qdd (n, 2^K, K)): the joint accelerations at every node of the 1 ms grid and every torque vertex."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    sc = setup.scenario
    n = int(round(sc.duration / sc.sample_time))
    t = np.arange(n + 1) * (sc.duration / n)
    x = _reference_states(setup, t)
    out = np.empty((t.size, 2 ** K, K))
    for j, signs in enumerate(itertools.product((-1.0, 1.0), repeat=K)):
        Q = np.zeros((t.size, N))
        Q[:, N - K:] = setup.saturation * np.asarray(signs) + setup.load_torque
        out[:, j] = robot.rhs(x, Q, perturbation=None)[:, 2 * N - K:]
    return t, out


def _horizon(setup, lb, t):
    """The nodes of the programme's horizon: from 0 (rest) or the window's start (on the reference) to its end
    (included for the last window of the run)."""
    t0, t1 = lb.window_s
    eps = 1e-9 * max(1.0, t1)
    last = t1 >= setup.scenario.duration - eps
    start = 0.0 if lb.initial_state == "rest" else t0
    return (t >= start - eps) & ((t <= t1 + eps) if last else (t < t1 - eps))


def _brute_accel(setup, qdd, sel, u):
    pert = np.abs(np.asarray(setup.perturbation[0], dtype=float))
    return float(np.max(np.abs(qdd[sel] @ u)) + pert @ np.abs(u))


@pytest.mark.parametrize("window", WINDOWS)
def test_accel_limit_is_the_brute_force_maximum_over_the_torque_box(setup, bounds, vertex_accelerations, window):
    lb = bounds[window]
    t, qdd = vertex_accelerations
    sel = _horizon(setup, lb, t)
    assert lb.accel_limit == pytest.approx(_brute_accel(setup, qdd, sel, lb.direction), rel=1e-9)
    K = setup.n_joints
    for i in range(K):
        assert lb.per_joint_accel_limit[i] == pytest.approx(_brute_accel(setup, qdd, sel, np.eye(K)[i]), rel=1e-9), i


def _continuous_optimum_from_rest(setup, u, a, t1):
    """max_t (|z_d(t)| - a t^2 / 2) over [0, t1] on a 5 us grid, with z_d = u^T theta_d, and max |z_d''|."""
    t = np.linspace(0.0, t1, int(round(t1 / 5e-6)) + 1)
    pos, _, acc = setup.reference(t)
    return float(np.max(np.abs(pos @ u) - 0.5 * a * t * t)), float(np.max(np.abs(acc @ u)))


@pytest.mark.parametrize("window", ["whole", "start"])
def test_from_rest_the_bound_is_the_continuous_optimum_to_the_grids_resolution(setup, bounds, window):
    lb = bounds[window]
    amp = np.asarray(setup.scenario.reference.amplitude, dtype=float)
    u, a, h = lb.direction, lb.accel_limit, lb.grid_step_s
    t1 = B.window_span(setup.scenario, "start")[1]        # the start: where a bound from rest is set
    opt, curvature = _continuous_optimum_from_rest(setup, u, a, t1)
    assert curvature < a                                  # the construction attaining the optimum exists
    norm = np.abs(u).sum() * amp.max() / 100.0            # rad along u per % of the row
    assert opt / norm - a * h * h / norm <= lb.row_percent <= opt / norm + 1e-9
    # the tangent ramp alone (z_d = v t): v^2 / (2 a), the optimum without the reference's curvature
    v = float(setup.reference(0.0)[1] @ u)
    ramp = v * v / (2.0 * a)
    t_ramp = np.linspace(0.0, 2.0 * abs(v) / a, 20001)
    assert np.max(np.abs(v) * t_ramp - 0.5 * a * t_ramp ** 2) == pytest.approx(ramp, rel=1e-6)
    assert abs(lb.row_percent - ramp / norm) <= (a * h * h + _tangent_deviation(setup, u, abs(v) / a)) / norm
    # every joint alone: its own a_i, on the per-joint grid; resolved values are the continuous optimum
    hj = lb.per_joint_grid_step_s
    for i in np.flatnonzero(lb.per_joint_resolved):
        e = np.eye(amp.size)[i]
        opt_i, curv_i = _continuous_optimum_from_rest(setup, e, lb.per_joint_accel_limit[i], t1)
        ai = lb.per_joint_accel_limit[i]
        assert curv_i < ai
        assert 100.0 * (opt_i - ai * hj * hj) / amp[i] <= lb.per_joint_percent[i] <= 100.0 * opt_i / amp[i] + 1e-9, i
    assert lb.per_joint_resolved[:3].all()                  # the sin joints start with a rate: resolved


def _tangent_deviation(setup, u, t1):
    """max over [0, t1] of |z_d(t) - v t| (rad): how far the reference along u is from its tangent ramp."""
    t = np.linspace(0.0, t1, 20001)
    pos, vel, _ = setup.reference(t)
    return float(np.max(np.abs(pos @ u - (vel[0] @ u) * t)))


@pytest.fixture(scope="module")
def report_runs(setup):
    """{name: TrackingResult}: every run of the report on the scenario's plant over the whole run: the
    configuration's designs on the report's set-up, with the other b of Eq. (9)-(10) and with the estimator's torque
    feed flipped, the grid designs (coupled and diagonal) and their ZOH counterparts (the tracking section), and the
    package's tuned designs as the design section runs them. (Not the decoupled model's runs, another plant, nor
    the 2 s momentum check without Eq. 40, shorter than the windows.)"""
    from udesmc.config import data_path
    from udesmc.config.design import load_designs
    from udesmc.model.nominal import nominal_model
    from udesmc.report.design import SHIPPED
    from udesmc.sim.design import design_setup, run_designs
    from udesmc.studies.defaults import configuration
    from udesmc.studies.report_data import (flipped_estimator_torque, main_design, other_nominal,
                                             run_report_designs, with_nominal)
    from udesmc.studies.sound import sound_design_study, zoh_counterpart

    conf = configuration()
    sc, robot = conf.scenario, conf.robot
    base = prepare(sc, robot, nominal=nominal_model(robot, sc.reference, method="paper"))
    main = design_setup(main_design(conf.designs), base)
    study = run_report_designs(main, conf.designs)
    out = {name: study[name] for name in study}
    ude = [d for d in conf.designs if d.has_estimator]
    assert ude
    flipped = run_report_designs(main, [flipped_estimator_torque(d) for d in ude])
    out.update({f"{d.name} (estimator torque flipped)": flipped[d.name] for d in ude})
    other = other_nominal(main_design(conf.designs))
    study_other = run_report_designs(prepare(sc, robot, nominal=nominal_model(robot, sc.reference, method=other)),
                                     [with_nominal(d, other) for d in conf.designs])
    out.update({f"{d.name} (nominal {other})": study_other[d.name] for d in conf.designs})
    for nominal in ("coupled", "diagonal"):
        sound = sound_design_study(main, nominal=nominal)
        out[f"grid design ({nominal})"] = sound.result
        zoh = zoh_counterpart(main, sound)
        if zoh is not None:
            out[f"grid design ({nominal}), ZOH counterpart"] = zoh.result
    tuned = [d for rel in SHIPPED for d in load_designs(data_path(rel))]
    assert tuned
    tuned_study = run_designs(base, tuned)
    out.update({d.name: tuned_study[d.name] for d in tuned})
    return out


def test_no_run_of_the_report_beats_the_bound_in_any_window(setup, bounds, report_runs):
    amp = np.asarray(setup.scenario.reference.amplitude, dtype=float)
    K = setup.n_joints
    assert sum(r.diverged is None for r in report_runs.values()) >= 7
    checked = 0
    for name, r in report_runs.items():
        theta = r.x[:, r.x.shape[1] // 2 - K:r.x.shape[1] // 2]
        err = np.abs(theta - r.setup.reference(r.t)[0]) / amp * 100.0
        for w, lb in bounds.items():
            t0, t1 = lb.window_s
            last = t1 >= setup.scenario.duration - 1e-9
            if r.diverged is not None and r.t[-1] < (t1 if last else t1 - setup.sample_time) - 1e-9:
                continue            # left the bounds within the window: its entry is inf (table5_rows)
            checked += 1
            sel = (r.t >= t0 - 1e-9) & ((r.t <= t1 + 1e-9) if last else (r.t < t1 - 1e-9))
            entry = err[sel].max(axis=0)
            assert entry.max() >= lb.row_percent, (name, w, entry.max(), lb.row_percent)
            assert np.all(entry >= lb.per_joint_percent), (name, w, entry, lb.per_joint_percent)
    assert checked >= 7 * len(bounds)
