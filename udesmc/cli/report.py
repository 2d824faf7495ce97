"""``udesmc report``: write the report for a configuration into a folder."""

from __future__ import annotations

import math

from ._common import add_common, add_parser, check_output_dir, on_terminal, print_json

__all__ = ["register", "run"]


def register(sub) -> None:
    from ..report import SECTIONS

    p = add_parser(sub, "report", "write the model, stability, tracking, design, sensors, blocks and campaign report "
                                  "(Markdown + figures)",
                   "Write the model, stability, tracking, design, sensors, blocks and campaign report (Markdown, JSON\n"
                   "and "
                   "figures) for a robot, a scenario and designs into a folder. The folder is checked before anything\n"
                   "is computed. The design section shows a tuned design given with --tuned (udesmc tune --out, its\n"
                   "record beside it); the campaign section summarises a campaign store or pack given with --campaign,\n"
                   "else the package's campaign pack where it belongs to the configuration.")
    add_common(p, params=True, gains=True, scenario=True, designs=True,
               sensors="encoder-17bit, the hardware profile every design is judged under before the report "
                       "recommends it (the sensors section runs every design under exact, 20-, 17- and 14-bit "
                       "encoders too)")
    p.add_argument("--out", default="reports", metavar="DIR", help="output folder (default: reports)")
    p.add_argument("--section", action="append", default=None, metavar="NAME",
                   help=f"only this section (repeatable): {', '.join(SECTIONS)}")
    p.add_argument("--campaign", metavar="STORE|PACK", default=None,
                   help="a campaign store (udesmc campaign run --store) or pack (udesmc campaign pack) for the "
                        "campaign section (default: the package's pack where it belongs to the configuration)")
    p.add_argument("--campaign-accuracy", metavar="PCT", type=float, default=10.0,
                   help="the campaign section's accuracy threshold on each run's worst joint's Table 5 ratio "
                        "(%%, default 10)")
    p.add_argument("--tuned", metavar="FILE", action="append", default=None,
                   help="a tuned design file (udesmc tune --out FILE, with FILE's .json record beside it) for the "
                        "design section (repeatable); default the package's ones for the embedded configuration")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (--json implies it)")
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
    if args.sensors:
        from ..config.sensors import load_sensor_profile

        load_sensor_profile(args.sensors)       # a bad name or file is refused before anything is computed
    if not (math.isfinite(args.campaign_accuracy) and args.campaign_accuracy > 0):
        raise ConfigError("", "--campaign-accuracy", args.campaign_accuracy, "must be a finite percentage > 0")
    if args.campaign is not None:
        from pathlib import Path

        from ..studies.campaign import SPEC_FILE, CampaignStore

        c = Path(args.campaign)
        if not (CampaignStore(c).spec_path.is_file() or (c.suffix == ".npz" and c.is_file())):
            raise ConfigError("", "--campaign", args.campaign,
                              f"is not a campaign store (no {SPEC_FILE} in it) nor a campaign pack (.npz)")
    import matplotlib
    matplotlib.use("Agg")
    ctx = ReportContext(params_path=args.params, gains_path=args.gains, scenario_path=args.scenario,
                        design_paths=tuple(args.design or ()), sections=sections, campaign_store=args.campaign,
                        campaign_accuracy=args.campaign_accuracy,
                        tuned_paths=tuple(args.tuned or ()), sensors=args.sensors)
    if args.tuned and "design" in sections:
        _ = ctx.tuned                          # read and checked before anything is computed
    if ctx.notice:
        print(ctx.notice, file=sys.stderr)
    bar = None if (args.quiet or args.json) else _Progress()
    try:
        written = write_report(ctx, args.out, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        print_json({"out": args.out, "files": written})
    else:
        for name, files in written.items():
            print(f"{name}: {len(files)} file(s) in {args.out}/")
    return 0


class _Progress:
    """Progress on stderr: the section being computed, a bar over its steps (tqdm), its wall time when done."""

    def __init__(self):
        self.bar = None
        self.section = None
        self.t0 = 0.0

    def __call__(self, section: str, step: str, done: int, total: int) -> None:
        import sys
        import time

        from tqdm import tqdm

        if section != self.section:
            self.close()
            self.section, self.t0 = section, time.perf_counter()
            # a bar only on a terminal; in a log file the section's line at its end is the progress
            self.bar = tqdm(total=total, desc=section, file=sys.stderr, leave=False, dynamic_ncols=True,
                            disable=not on_terminal())
        if self.bar.total != total:
            self.bar.reset(total=total)
        self.bar.n = done
        self.bar.set_postfix_str(step)
        self.bar.refresh()

    def close(self) -> None:
        import sys
        import time

        if self.section is not None and self.bar is not None:
            self.bar.close()
            print(f"{self.section}: {time.perf_counter() - self.t0:.1f} s", file=sys.stderr)
            self.bar = None
