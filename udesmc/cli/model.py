"""``udesmc model``: the robot's parameters, H and H* at the zero pose, and b_ii both ways."""

from __future__ import annotations

import numpy as np

from ._common import add_common, add_parser, print_json, resolve

__all__ = ["register", "run"]


def register(sub) -> None:
    p = add_parser(sub, "model", "print the model: parameters, H and H* at the zero pose, b_ii (Eq. 9-10)",
                   "Print the robot's parameters, H and H* at the zero pose, and the nominal input gains b_ii\n"
                   "(Eq. 9-10) averaged along the scenario's references.")
    add_common(p, params=True, scenario=True)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..model.summary import summarize

    cfg = resolve(args, need_designs=False)
    robot, scenario = cfg.robot, cfg.scenario
    s = summarize(robot, scenario.reference)
    if args.json:
        print_json(s.to_dict())
        return 0
    p = s.params
    print(f"{p.name}  ({p.source})")
    print(f"  base: mass {p.base.mass:g} kg, inertia {p.base.inertia:g} kg m^2")
    for a, arm in enumerate(p.arms, start=1):
        print(f"  arm {a}: mount ({arm.mount[0]:g}, {arm.mount[1]:g}) m, mount angle {arm.mount_angle:g} rad")
        for k, l in enumerate(arm.links, start=1):
            print(f"    link {k}: mass {l.mass:g} kg, length {l.length:g} m, com {l.com:g} m, inertia {l.inertia:g} kg m^2")
    print(f"  N = {s.n_dof} generalised coordinates, K = {s.n_joints} joints, backend {s.backend}")
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        print("\nH at the zero pose (Eq. 2):")
        print(s.H_zero)
        print("\nH* = H_jj - H_jb H_bb^-1 H_bj at the zero pose:")
        print(s.Hstar_zero)
    print(f"\nNominal input gain b_ii = 1/H0_ii (Eq. 9-10), H0 averaged along the references of {scenario.source}:")
    print(f"  {'joint':>5}  {'b paper':>12}  {'b free-floating':>16}  {'ratio':>8}")
    for i in range(s.n_joints):
        print(f"  {i + 1:>5}  {s.nominal['paper'].b[i]:>12.6g}  {s.nominal['free_floating'].b[i]:>16.6g}  {s.b_ratio[i]:>8.4f}")
    return 0
