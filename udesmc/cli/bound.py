"""``udesmc bound``: the torque limit bracketed, per window: what no controller can do better than
(the linear programme) and what direct optimal control achieves (re-simulated on the plant)."""

from __future__ import annotations

import dataclasses

from ._common import add_common, print_json, print_table

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("bound", help="bracket the torque limit: the lower bound on Table 5 and the best "
                                     "achievable row (optimal control, re-simulated), per window")
    add_common(p, params=True, scenario=True)
    p.add_argument("--window", choices=("start", "stop", "whole"), action="append", default=None,
                   help="window(s) to bracket (repeatable; default: whole, start and stop)")
    p.add_argument("--solve", action="store_true",
                   help="solve the optimal control where it is not cached (needs the udesmc[bound] extra; minutes)")
    p.set_defaults(func=run)


def run(args) -> int:
    import sys

    from ..config import load_scenario
    from ..model import load
    from ..sim.scenario import prepare
    from ..studies.bound import limit_brackets
    from ..report.format import command_options, with_options
    from ..studies.optimal import INSTALL_HINT, have_casadi

    setup = prepare(load_scenario(args.scenario), load(args.params))
    windows = tuple(dict.fromkeys(args.window or ("whole", "start", "stop")))
    if args.solve and not have_casadi():
        print(f"udesmc: {INSTALL_HINT}", file=sys.stderr)
    brackets = limit_brackets(setup, windows, achievable="solve" if args.solve and have_casadi() else "cached")
    brackets = {w: dataclasses.replace(b, missing_reason=with_options(b.missing_reason,
                                                                     command_options(args.params, args.scenario)))
                for w, b in brackets.items()}
    if args.json:
        print_json({"scenario": setup.scenario.source, "robot": setup.robot.params.name,
                    "brackets": {w: b.to_dict() for w, b in brackets.items()}})
        return 0
    K = setup.n_joints
    print(f"scenario {setup.scenario.name} ({setup.scenario.source}), |tau| <= {setup.saturation:g} N m, "
          f"robot {setup.robot.params.name}")
    for w, b in brackets.items():
        lo = b.lower
        t0, t1 = lo.window_s
        print(f"\nwindow {w}: max |e| over [{t0:g}, {t1:g}] s, from {lo.initial_state.replace('_', ' ')}")
        rows = [["no controller below"] + [float(lo.row_percent)] + [float(v) for v in lo.per_joint_percent]]
        flags = ["" if ok else "*" for ok in lo.per_joint_resolved]
        if b.achievable is not None:
            a = b.achievable
            rows.append(["achievable (re-sim)", float(a.row_percent)] + [float(v) for v in a.per_joint_percent])
        print_table(["(%)", "row"] + [f"joint {i + 1}" for i in range(K)], rows, fmt="{:>12.3f}")
        print(f"lower bound set at t = {lo.set_time_s:g} s (first time the optimum is reached), "
              f"a = {lo.accel_limit:.4g} rad/s^2 along u, grid {lo.grid_step_s:g} s (per joint "
              f"{lo.per_joint_grid_step_s:g} s)")
        if any(flags):
            print("  below the grid's resolution (not resolved): joints "
                  + ", ".join(str(i + 1) for i, f in enumerate(flags) if f))
        if b.achievable is not None:
            a = b.achievable
            print(f"optimal control: {a.solver}, {a.wall_s:.1f} s wall, torque held {a.control_step_s:g} s, "
                  f"RK4 step {a.integration_step_s:g} s; the optimiser claimed {a.optimiser_row_percent:.3f} %, "
                  f"re-simulated {a.row_percent:.3f} %")
            if a.note:
                print(f"  {a.note}")
        else:
            print(b.missing_reason)
    return 0
