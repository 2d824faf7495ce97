"""``udesmc verify-eq39``: Eq. (39) checked numerically for every joint of every SMC + UDE design.

Exits 0 when the eigenvalue identity holds for every joint's printed block matrix (Eq. 38) of
every design, 3 when it does not; the stability verdict and the comparison with the loop as
implemented are printed beside it whatever they say. The spectra do not depend on b (it cancels
in B K), so the designs are checked with unit nominal gains; the robot file only decides which
designs are the default ones.
"""

from __future__ import annotations

import sys

from ._common import add_common, add_parser, print_json, resolve
from ..errors import EXIT_VERIFICATION_FAILED

__all__ = ["register", "run"]


def register(sub) -> None:
    p = add_parser(sub, "verify-eq39", "check Eq. (39) numerically for every joint (exit 3 if not confirmed)",
                   __doc__.split("\n\n", 1)[1])
    add_common(p, params=True, gains=True, scenario=True, designs=True)
    p.set_defaults(func=run)


def _fmt(z) -> str:
    z = complex(z)
    return f"{z.real:.6g}" if z.imag == 0 else f"{z.real:.6g}{z.imag:+.6g}j"


def run(args) -> int:
    from ..errors import ConfigError
    from ..linear.error_system import verify_eq39
    from ..linear.joint import LoopParameters
    from ..sim.design import analysis_controller

    cfg = resolve(args)
    checked = [d for d in cfg.designs if d.kind == "smc-ude"]
    if not checked:
        raise ConfigError("", "--design", [d.name for d in cfg.designs],
                          "Eq. (39) is about SMC + UDE: give at least one design of kind \"smc-ude\"")
    results = [(d, verify_eq39(LoopParameters.from_controller(analysis_controller(d)))) for d in checked]
    ok = all(r.ok for _, r in results)
    if args.json:
        print_json({"ok": ok, "designs": [{"design": d.name, "source": d.source, **r.to_dict()} for d, r in results]})
    else:
        for d, result in results:
            print(f"Eq. (39) for the SMC + UDE design {d.name} ({d.source})")
            for jv in result.joints:
                print(f"\njoint {jv.joint}: {jv.verdict}")
                print(f"  {'predicted':>22}  {'computed':>22}  {'error':>9}  {'tol':>9}  {'mult':>4}  "
                      f"{'as implemented':>22}")
                for p, c, e, t, m, im in zip(jv.predicted, jv.computed, jv.errors, jv.tolerance, jv.multiplicity,
                                             jv.implemented):
                    print(f"  {_fmt(p):>22}  {_fmt(c):>22}  {e:9.2e}  {t:9.2e}  {m:4d}  {_fmt(im):>22}")
                print(f"  charpoly error {jv.charpoly_error:.2e} (tolerance {jv.charpoly_tolerance:.1e})")
            bad = [str(j.joint) for j in result.joints if not j.ok]
            print(f"\n{d.name}: Eq. (39) " + ("confirmed for every joint's printed matrix\n" if not bad
                                             else "NOT confirmed for joints " + ", ".join(bad) + "\n"))
    if not ok:
        for d, r in results:
            if not r.ok:
                print(f"udesmc: {d.name}: Eq. (39) not confirmed numerically for joints "
                      + ", ".join(str(j.joint) for j in r.joints if not j.ok), file=sys.stderr)
        return EXIT_VERIFICATION_FAILED
    return 0
