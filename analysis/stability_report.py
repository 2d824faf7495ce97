"""The stability tables through the library: Eq. (39) joint by joint, the loop as implemented,
the stable ranges of r and T_s, the coupled loop and the proposed design.

    python analysis/stability_report.py [--gains FILE] [--scenario FILE] [--out DIR] [--quick]

With ``--out`` the figures (pole maps, Bode, eigenvalues against r, coupled loop) are written
there as PNG files. ``--quick`` searches a one-point design grid (for the test suite).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _z(z) -> str:
    z = complex(z)
    return f"{z.real:.4g}" if abs(z.imag) < 1e-12 * max(1, abs(z)) else f"{z.real:.4g}{z.imag:+.4g}j"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", default=None)
    ap.add_argument("--gains", default=None)
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--out", default=None, help="folder for the PNG figures")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)

    from udesmc.studies.stability import stability_study
    from udesmc.report import ReportContext

    ctx = ReportContext(params_path=args.params, gains_path=args.gains, scenario_path=args.scenario)
    grid = ({"b_scale": (0.5,), "lam": (15.0,), "eta0": (1.0,), "slowest_pole": (120.0,), "spacing": (2.0,)}
            if args.quick else None)
    s = stability_study(ctx.robot, ctx.true_robot, ctx.designs, ctx.scenario, ctx.nominal, grid=grid)

    print("Eq. (39), printed matrix of Eq. (38), Table 2 gains")
    print(f"{'joint':>5}  {'max error':>10}  {'charpoly':>9}  {'mult':>4}  {'verdict':<13}  {'stability':<10}  "
          "implemented spectrum")
    for jv in s.eq39.joints:
        print(f"{jv.joint:>5}  {jv.max_error:10.2e}  {jv.charpoly_error:9.1e}  {max(jv.multiplicity):>4}  "
              f"{'confirmed' if jv.ok else 'NOT confirmed':<13}  {jv.stability:<10}  "
              + ", ".join(_z(z) for z in jv.implemented))
    print(f"Eq. (39) {'confirmed' if s.eq39.ok else 'NOT confirmed'}; with eta0 s linearised the slowest eigenvalue is "
          + ", ".join(f"{np.max(jv.linearised.real):.3g}" for jv in s.eq39.joints) + " 1/s")

    print(f"\nInput-gain mismatch (eta0 s linearised), T_s = {s.sample_time * 1e3:g} ms")
    print(f"{'joint':>5}  {'r continuous':>18}  {'r sampled':>18}  {'max T_s (ms)':>12}  {'r, b paper':>14}  "
          f"{'r, b free-fl.':>14}")
    for j in range(len(s.eq39.joints)):
        sp, sf = s.spread["paper"], s.spread["free_floating"]
        print(f"{j + 1:>5}  {s.sweep.r_range[j, 0]:8.3g} - {s.sweep.r_range[j, 1]:7.4g}  "
              f"{s.sweep.r_range_sampled[j, 0]:8.3g} - {s.sweep.r_range_sampled[j, 1]:7.4g}  "
              f"{s.max_sample_time[j] * 1e3:12.4g}  {sp.r_min[j]:6.3g} - {sp.r_max[j]:5.3g}  "
              f"{sf.r_min[j]:6.3g} - {sf.r_max[j]:5.3g}")

    print("\nCoupled six-joint loop with H*(q)^-1 of the true robot (largest real part, 1/s)")
    for label, c in s.coupled.items():
        print(f"  {label:<26} {c.worst:10.4g}  {'stable' if c.stable else 'UNSTABLE'}")
    if s.proposed is None:
        print(f"\nno proposed design: {s.proposal_error}")
    else:
        p = s.proposed
        print(f"  {'proposed design':<26} {s.proposed_coupled.worst:10.4g}  "
              f"{'stable' if s.proposed_coupled.stable else 'UNSTABLE'}")
        print(f"\nProposed design ({p.passed} of {p.candidates} candidates met the margin {p.required_margin:g} 1/s)")
        print("  b       = " + ", ".join(f"{v:.4g}" for v in p.b) + f"  (b_scale {p.b_scale:g} x mean diag H*^-1)")
        print(f"  lam = {p.lam[0]:g} 1/s, eta0 = {p.eta0[0]:g}, D = {p.D[0]:g}, t_f = {p.tf[0]:.4g} s, "
              f"L = [{p.observer_gain[0, 0]:g}, {p.observer_gain[0, 1]:g}]")
        print("  estimator poles as implemented: " + ", ".join(_z(z) for z in p.estimator_poles))
        print(f"  coupled margin {p.margin:.3g} 1/s (sampled {p.sampled_margin:.3g}); predicted steady-state "
              "max|e|/A (%): " + ", ".join(f"{100 * v:.2g}" for v in p.predicted_ratio))

    if args.out:
        from udesmc.report.writer import atomic_write_bytes, figure_png_bytes

        out = Path(args.out)
        figs = {"pole_maps": s.eq39.plot().figure, "bode": s.filters.plot().figure,
                "mismatch": s.sweep.plot().figure, "coupled": s.plot("coupled").figure}
        rendered = {f"stability_{k}.png": figure_png_bytes(f) for k, f in figs.items()}
        for name, data in rendered.items():
            atomic_write_bytes(out / name, data)
        print(f"\nfigures: {', '.join(sorted(rendered))} in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
