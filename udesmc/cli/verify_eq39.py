"""``udesmc verify-eq39``: Eq. (39) checked numerically for every joint of a gains file.

Exits 0 when the eigenvalue identity holds for every joint's printed block matrix
(Eq. 38), 3 when it does not; the stability verdict and the comparison with the loop
as implemented are printed beside it whatever they say. The spectra do not depend
on b (it cancels in B K), so no robot file is needed.
"""

from __future__ import annotations

import sys

from ._common import add_common, print_json
from ..errors import EXIT_VERIFICATION_FAILED

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("verify-eq39", help="check Eq. (39) numerically for every joint (exit 3 if not confirmed)",
                       description=__doc__.split("\n\n", 1)[1])
    add_common(p, params=False, gains=True)
    p.set_defaults(func=run)


def _fmt(z) -> str:
    z = complex(z)
    return f"{z.real:.6g}" if z.imag == 0 else f"{z.real:.6g}{z.imag:+.6g}j"


def run(args) -> int:
    import numpy as np

    from ..config import load_gains
    from ..linear.error_system import verify_eq39
    from ..linear.joint import LoopParameters

    gains = load_gains(args.gains)
    params = LoopParameters.from_gains(gains.smc_ude, np.ones(gains.n_joints))
    result = verify_eq39(params)
    if args.json:
        doc = result.to_dict()
        doc["gains"] = gains.source
        print_json(doc)
    else:
        print(f"Eq. (39) for the SMC + UDE gains of {gains.source}")
        for jv in result.joints:
            print(f"\njoint {jv.joint}: {jv.verdict}")
            print(f"  {'predicted':>22}  {'computed':>22}  {'error':>9}  {'tol':>9}  {'mult':>4}  "
                  f"{'as implemented':>22}")
            for p, c, e, t, m, im in zip(jv.predicted, jv.computed, jv.errors, jv.tolerance, jv.multiplicity,
                                         jv.implemented):
                print(f"  {_fmt(p):>22}  {_fmt(c):>22}  {e:9.2e}  {t:9.2e}  {m:4d}  {_fmt(im):>22}")
            print(f"  charpoly error {jv.charpoly_error:.2e} (tolerance {jv.charpoly_tolerance:.1e})")
        print(f"\nEq. (39) {'confirmed' if result.ok else 'NOT confirmed'} for every joint's printed matrix"
              if result.ok else "\nEq. (39) NOT confirmed for joints "
              + ", ".join(str(j.joint) for j in result.joints if not j.ok))
    if not result.ok:
        print("udesmc: Eq. (39) not confirmed numerically for joints "
              + ", ".join(str(j.joint) for j in result.joints if not j.ok), file=sys.stderr)
        return EXIT_VERIFICATION_FAILED
    return 0
