"""``udesmc report``: write the report for a configuration into a folder."""

from __future__ import annotations

from ._common import add_common, add_parser, check_output_dir, print_json

__all__ = ["register", "run"]


def register(sub) -> None:
    p = add_parser(sub, "report", "write the model, stability and tracking report (Markdown + figures)",
                   "Write the model, stability and tracking report (Markdown, JSON and figures) for a robot,\n"
                   "a scenario and designs into a folder. The folder is checked before anything is computed.")
    add_common(p, params=True, gains=True, scenario=True, designs=True)
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default: reports)")
    p.add_argument("--section", action="append", default=None, metavar="NAME",
                   help="only this section (repeatable): model, stability, tracking")
    p.set_defaults(func=run)


def run(args) -> int:
    import sys

    from ..errors import ConfigError
    from ..report import SECTIONS, ReportContext, write_report

    sections = tuple(args.section) if args.section else SECTIONS
    for s in sections:
        if s not in SECTIONS:
            raise ConfigError("", "--section", s, f"must be one of {', '.join(SECTIONS)}")
    check_output_dir(args.out, "--out")
    import matplotlib
    matplotlib.use("Agg")
    ctx = ReportContext(params_path=args.params, gains_path=args.gains, scenario_path=args.scenario,
                        design_paths=tuple(args.design or ()), sections=sections)
    if ctx.notice:
        print(ctx.notice, file=sys.stderr)
    written = write_report(ctx, args.out)
    if args.json:
        print_json({"out": args.out, "files": written})
    else:
        for name, files in written.items():
            print(f"{name}: {len(files)} file(s) in {args.out}/")
    return 0
