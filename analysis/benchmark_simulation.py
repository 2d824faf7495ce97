"""Benchmark of the simulation engine; prints ONE JSON line.

1. The same ODE - the full true plant with the SMC baseline (true rates, saturation, load
   torque, Eq. 40) in continuous time over the scenario - through python-control
   (the block diagram of :func:`udesmc.blocks.closed_loop`: plant, actuator, Eq. 11, law and
   reference as ``ct.nlsys``/``ct.ss`` blocks joined by ``ct.interconnect``;
   ``ct.input_output_response``) with each of several solver settings, and through
   udesmc's continuous mode at several settings. Every candidate's joint angles are
   compared with a DOP853 reference (rtol 1e-10, integrated in two pieces split at the
   reference stop, the references taken from the left before it); for each side the
   FASTEST candidate within 1e-5 rad is kept and the ratio of their wall times reported.
   udesmc's candidates are its compiled fixed-step RK4 (one C call for the whole run), its
   scipy path (``solve_ivp`` with the law and model in one C call per evaluation: the same
   solver settings as python-control's, so the ratio at the same solver isolates the
   per-evaluation overhead of the two frameworks) and ``odeint`` (LSODA stepped in Fortran).
2. The whole sampled study (three controllers batched, the scenario's duration) warm, in
   the loop's compiled backend and in its Python backend (udesmc.sim.loop run as it stands),
   beside the floating-point cost of the model evaluations it needs (the same number of RK4
   stage evaluations done in batched compiled calls of MAX_PLANTS states) and the per-sample cost of the
   controllers' own output() + advance().

    python analysis/benchmark_simulation.py [--quick]

``--quick`` runs 1 s of the scenario with fewer candidates (used by the test suite).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import timeit

import numpy as np

TOL = 1e-5  # rad: the accuracy both sides must meet against DOP853


def reference_solution(f, T, stop, t_eval):
    """DOP853 (rtol 1e-10) at `t_eval`, in pieces split where the references stop (their rate jumps)."""
    from scipy.integrate import solve_ivp

    edges = [0.0, stop, T] if 0.0 < stop < T else [0.0, T]
    x = np.zeros(18)
    out, nfev = [], 0
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        sel = t_eval[(t_eval >= a) & (t_eval <= b)] if i == 0 else t_eval[(t_eval > a) & (t_eval <= b)]
        pts = np.union1d(sel, [b])
        cap = np.nextafter(b, -np.inf) if b == stop else np.inf     # the references from the left before the stop
        sol = solve_ivp(lambda t, y, cap=cap: f(min(t, cap), y), (a, b), x, method="DOP853", rtol=1e-10,
                        atol=1e-12, t_eval=pts)
        nfev += sol.nfev
        out.append(sol.y.T[np.isin(pts, sel)])
        x = sol.y[:, -1]
    return np.concatenate(out), nfev


def python_control_system(setup, ctrl):
    """The closed loop as python-control blocks (:func:`udesmc.blocks.closed_loop`: plant, actuator, Eq. 11,
    law and reference blocks joined by ``ct.interconnect``)."""
    from udesmc.blocks import closed_loop

    return closed_loop(setup=setup, design=ctrl)


def timed(fn, repeat=1):
    best, val = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        val = fn()
        best = min(best, time.perf_counter() - t0)
    return best, val


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 s of the scenario, fewer candidates")
    args = ap.parse_args(argv)

    import control as ct

    from udesmc.config import load_gains, load_scenario
    from udesmc.model import load
    from udesmc.sim.integrate import step
    from udesmc.sim import engine, prepare
    from udesmc.studies.paper import paper_study

    robot = load()
    gains = load_gains()
    sc = load_scenario()
    if args.quick:
        sc = dataclasses.replace(sc, duration=1.0)
    setup = prepare(sc, robot)
    T, stop, K = sc.duration, sc.reference.stop_time, setup.n_joints
    jq = slice(setup.true_robot.n_dof - K, setup.true_robot.n_dof)
    smc = engine.paper_controllers(gains, setup.b, sc.sample_time, ["smc"])[0]
    t_eval = np.round(np.arange(0.0, T + 1e-9, 0.01), 10)

    f = engine.closed_loop_rhs(setup, smc)
    t_ref, (x_ref, nfev_ref) = timed(lambda: reference_solution(f, T, stop, t_eval))

    # -- python-control ----------------------------------------------------------------
    sys_ = python_control_system(setup, smc)
    cands = [("BDF", 1e-4), ("BDF", 1e-5), ("LSODA", 1e-4), ("LSODA", 1e-5), ("LSODA", 1e-6), ("RK45", 1e-5)]
    if args.quick:
        cands = [("BDF", 1e-5), ("LSODA", 1e-5)]
    pc = []
    for method, rtol in cands:
        def go(method=method, rtol=rtol):
            return ct.input_output_response(sys_, t_eval, 0.0, X0=np.zeros(18), solve_ivp_method=method,
                                            solve_ivp_kwargs={"rtol": rtol, "atol": rtol * 1e-2})
        wall, res = timed(go)
        err = float(np.max(np.abs(res.states[jq].T - x_ref[:, jq])))
        pc.append({"method": method, "rtol": rtol, "wall_s": wall, "max_error_rad": err, "ok": err <= TOL})

    # -- udesmc continuous mode ----------------------------------------------------------
    ud = []
    # RK4 steps divide the output grid; the scipy settings are exactly python-control's candidates
    ud_cands = ([("rk4", 0.005), ("rk4", 0.0025), ("rk4", 0.002), ("rk4", 0.001)] + [c for c in cands]
                + [("odeint", 1e-4), ("odeint", 1e-5), ("odeint", 1e-6)])
    if args.quick:
        ud_cands = [("rk4", 0.002)] + [c for c in cands] + [("odeint", 1e-5)]
    for method, val in ud_cands:
        h = val if method == "rk4" else 0.01
        kw = {} if method == "rk4" else {"method": method, "rtol": val}
        wall, res = timed(lambda h=h, kw=kw: engine.run_continuous(setup, smc, h, record_every=int(round(0.01 / h)),
                                                                   **kw), repeat=1 if args.quick else 3)
        err = float(np.max(np.abs(res.x[:, jq] - x_ref[:, jq])))
        ud.append({"method": method, ("step_s" if method == "rk4" else "rtol"): val, "wall_s": wall,
                   "max_error_rad": err, "ok": err <= TOL})

    best_pc = min((c for c in pc if c["ok"]), key=lambda c: c["wall_s"], default=None)
    best_ud = min((c for c in ud if c["ok"]), key=lambda c: c["wall_s"], default=None)
    ratio = best_pc["wall_s"] / best_ud["wall_s"] if best_pc and best_ud else None
    same = {f"{c['method']} rtol {c['rtol']:g}": c["wall_s"] / u["wall_s"] for c in pc for u in ud
            if u["method"] == c["method"] and u.get("rtol") == c["rtol"]}

    # -- the sampled study, warm -----------------------------------------------------------
    paper_study(setup, gains, duration=min(T, 0.5))                     # warm-up
    walls = []
    for _ in range(1 if args.quick else 3):
        st = paper_study(setup, gains)
        walls.append(st.wall_s)
    study_wall = float(min(walls))
    python_loop_wall = paper_study(setup, gains, compiled=False).wall_s
    n = sc.n_samples
    n_eval = n * 3 * 4 * sc.substeps                                      # samples x plants x RK4 stages x substeps
    rng = np.random.default_rng(0)
    # the floor: the same RK4 stage evaluations (H, c, Cholesky, Eq. 40) in batched compiled calls
    # (udesmc.sim.integrate.step, MAX_PLANTS states a call)
    X = rng.normal(scale=0.3, size=(20_000, 18))
    Q = rng.normal(size=(X.shape[0], 9))
    per_eval = min(timeit.repeat(lambda: step(setup.true_robot, X, Q, sc.sample_time, 1, setup.perturbation),
                                 number=1, repeat=5)) / (4 * X.shape[0])
    fp_floor = per_eval * n_eval
    step_call = min(timeit.repeat(lambda: step(setup.true_robot, np.zeros((3, 18)), np.zeros((3, 9)), sc.sample_time,
                                                 sc.substeps, setup.perturbation),
                                  number=2000, repeat=3)) / 2000
    ctl_cost = {}
    th, z = np.full(K, 0.01), np.zeros(K)
    for c in engine.paper_controllers(gains, setup.b, sc.sample_time):
        tr = z if c.uses_true_rate else None
        ctl_cost[c.name] = min(timeit.repeat(lambda c=c, tr=tr: (c.output(th, z, z, z, true_rate=tr), c.advance(th, z)),
                                             number=5000, repeat=3)) / 5000 * 1e6
    doc = {
        "benchmark": "simulation", "quick": bool(args.quick), "duration_s": T,
        "continuous_smc": {
            "dop853_reference": {"wall_s": t_ref, "nfev": nfev_ref},
            "python_control": pc, "udesmc": ud,
            "python_control_best": best_pc, "udesmc_best": best_ud,
            "speedup_udesmc_over_python_control": ratio, "speedup_same_solver": same, "target_speedup": 20.0,
            "target_met": bool(ratio is not None and ratio >= 20.0),
        },
        "sampled_study": {
            "controllers": 3, "samples": n, "wall_s_warm": study_wall, "target_s": 1.0,
            "target_met": bool(study_wall <= 1.0 * T / 16.0), "python_loop_wall_s": python_loop_wall,
            "compiled_speedup_over_python_loop": python_loop_wall / study_wall,
            "model_evaluations": n_eval, "model_eval_us_batched": per_eval * 1e6,
            "floating_point_floor_s": fp_floor, "wall_over_floor": study_wall / fp_floor,
            "per_sample_us": study_wall / n * 1e6, "step_call_3_plants_us": step_call * 1e6,
            "controller_output_plus_advance_us": ctl_cost,
        },
    }
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    main()
