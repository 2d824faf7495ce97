"""``udesmc init``: write a scenario, a design, a dispersion and a goals file for a robot, derived by the documented rule.

For the paper's robot the files are the paper's study and its Tables 2-4; for any other robot the
scenario and designs of udesmc.studies.defaults.derived_configuration (references by arm, the
Eq. (40) amplitudes by position along each arm, the paper's load torque and saturation, and gains
and nominal model from the design tools for that robot). Afterwards
`udesmc simulate --params ROBOT --scenario DIR/scenario.toml --design DIR/design.toml`
runs what `udesmc simulate --params ROBOT` runs, and
`udesmc campaign run --dispersions DIR/dispersions.toml --design DIR/design.toml ...` runs a campaign
of those designs around that scenario (the embedded dispersions' draws, naming the robot and the
scenario), and `udesmc tune --goals DIR/goals.toml ...` tunes a design against the requirements of
the packaged default goal set (robot-independent: every goal is normalised; edit the limits there).
Existing files are kept unless --force is given.
"""

from __future__ import annotations

from pathlib import Path

from ._common import add_parser, check_output_dir, print_json

__all__ = ["register", "run", "FILES"]

FILES = ("scenario.toml", "design.toml", "dispersions.toml", "goals.toml")


def register(sub) -> None:
    p = add_parser(sub, "init", "write DIR/scenario.toml, design.toml, dispersions.toml and goals.toml for a robot",
                   __doc__.split("\n\n", 1)[1])
    p.add_argument("--params", metavar="FILE", default=None,
                   help="robot parameter TOML file (default: the embedded dual arm)")
    p.add_argument("dir", metavar="DIR", help="output folder (created if needed)")
    p.add_argument("--force", action="store_true", help="replace existing files in DIR")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..config.design import design_to_toml
    from ..config.dispersions import dispersions_around
    from ..config.goals import goals_to_toml, load_goals
    from ..config.scenario import scenario_to_toml
    from ..errors import ConfigError
    from ..studies.defaults import configuration
    from ..util import atomic_write_text

    out = check_output_dir(args.dir, "DIR")
    if not args.force:
        for name in FILES:
            if (out / name).exists():
                raise ConfigError("", "DIR", str(out / name), "exists already (give --force to replace it)")
    cfg = configuration(args.params)
    robot = cfg.robot.params.source
    how = ("the paper's study and Tables 2-4 (the paper's robot)" if not cfg.derived else
           "udesmc.studies.defaults.derived_configuration (the rule is in its docstring)")
    texts = {"scenario.toml": scenario_to_toml(cfg.scenario, f"Scenario for the robot {robot}\nfrom {how}."),
             "design.toml": design_to_toml(cfg.designs, f"Designs for the robot {robot}\nfrom {how}."),
             "dispersions.toml": dispersions_around(None if cfg.paper_robot else str(Path(robot).resolve()),
                                                    "scenario.toml", f"around scenario.toml for the robot {robot}"),
             "goals.toml": goals_to_toml(load_goals(), f"Tuning goals for the robot {robot}: the packaged default "
                                                      "set\n(udesmc/data/goals.toml), for `udesmc tune --goals`.")}
    for name, text in texts.items():
        atomic_write_text(out / name, text)
    files = [str(out / name) for name in FILES]
    if args.json:
        print_json({"robot": robot, "derived": list(cfg.derived), "files": files,
                    "designs": [d.name for d in cfg.designs]})
    else:
        for f in files:
            print(f"wrote {f}")
    return 0
