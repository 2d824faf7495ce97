"""``udesmc report``: write the report for a configuration into a folder."""

from __future__ import annotations

from ._common import add_common, print_json

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("report", help="write the model, stability and tracking report (Markdown + figures)")
    add_common(p, params=True, gains=True, scenario=True)
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default: reports)")
    p.add_argument("--section", action="append", default=None, metavar="NAME",
                   help="only this section (repeatable): model, stability, tracking")
    p.set_defaults(func=run)


def run(args) -> int:
    import matplotlib
    matplotlib.use("Agg")
    from ..errors import ConfigError
    from ..report import SECTIONS, ReportContext, write_report

    sections = tuple(args.section) if args.section else SECTIONS
    for s in sections:
        if s not in SECTIONS:
            raise ConfigError("<argument>", "--section", s, f"must be one of {', '.join(SECTIONS)}")
    ctx = ReportContext(params_path=args.params, gains_path=args.gains, scenario_path=args.scenario, sections=sections)
    written = write_report(ctx, args.out)
    if args.json:
        print_json({"out": args.out, "files": written})
    else:
        for name, files in written.items():
            print(f"{name}: {len(files)} file(s) in {args.out}/")
    return 0
