"""``udesmc tune``: optimise an SMC + UDE design's gains on the full nonlinear model, robust to the uncertainty.

CMA-ES over lambda, eta0 and the estimator's three poles of every joint (udesmc.studies.tune), against the
requirements of a goal set (--goals; udesmc/data/goals.toml: "default" for the paper's architecture,
"shaped" for a start design with shaped references, or a file), as systune takes them: each goal
normalised so that < 1 is met, the worst soft goal minimised subject to every hard goal, over the
scenario's plant and --robust plants drawn from the dispersion file, every run measuring the joint angles
with the goal set's sensor profile (default encoder-17bit; --sensors replaces it). Candidates that miss a
linear hard goal (coupled-loop margin, estimator speed against pi/T_s, predicted torque noise) are refused
before they are simulated. If no candidate meets every hard goal, the least infeasible is written and the
goals it misses are named. The legacy objectives (--objective table5, rms, table5+tv) minimise one number
under the --margin constraint instead. The
design is --design (an smc-ude design; with several, the first smc-ude one) or, without it, the one
the design tools give for the robot (udesmc.studies.defaults.derived_designs). The result is written
to --out as a design file that `udesmc simulate --design` reproduces exactly, and beside it (the same
name with .json) the tune's record that `udesmc report --tuned` reads: options, start design, history,
the robust set's results and the problem's fingerprint. With --checkpoint an interrupted tune resumes
where it stopped. The tuned design is then validated on --validate plants it never saw (default 50; the
goals measured out of sample, kept in the record beside the in-sample ones) and judged by the one verdict
rule (udesmc.sim.verdict) with the joint angles measured by the sensor profile, named beside the verdict.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._common import add_common, add_parser, check_output_dir, print_json

__all__ = ["register", "run"]


def register(sub) -> None:
    p = add_parser(sub, "tune", "optimise an SMC + UDE design's gains (CMA-ES, robust set, linear margin)",
                   __doc__.split("\n\n", 1)[1])
    add_common(p, params=True, scenario=True, designs=True,
               sensors="the goal set's profile for the tune's runs (with a legacy --objective: the scenario's own "
                       "[sensors] table, exact angles without one); the tuned design is then judged by the verdict "
                       "rule under this profile, or under encoder-17bit without the option")
    p.add_argument("--out", metavar="FILE", required=True,
                   help="design file to write (TOML); its record is written beside it as FILE with .json")
    p.add_argument("--goals", metavar="NAME|FILE", default=None,
                   help="goal set: default, shaped (udesmc/data/goals.toml) or a TOML file with one set's keys "
                        "(default: shaped for a start design with shaped references, else default)")
    p.add_argument("--objective", default="goals", choices=("goals", "table5", "rms", "table5+tv"),
                   help="the goal set's (default), or a legacy single number: largest Table 5 entry, largest "
                        "relative RMS error, or Table 5 plus torque variation")
    p.add_argument("--keep-shaping", action="store_true",
                   help="keep a shaped-reference design's window and blend time as given (default: a start design "
                        "with shaped references, or --reference-window and --reference-start, has them searched too)")
    p.add_argument("--budget", type=int, default=400, help="candidate evaluations: no generation starts once they reach it, so the last generation may "
                        "take the count past it by up to --popsize - 1 (default 400)")
    p.add_argument("--robust", type=int, default=3, help="plants drawn from the dispersions besides the scenario's (default 3)")
    p.add_argument("--dispersions", metavar="FILE", default=None, help="dispersion file (default: the embedded one)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search and of the drawn plants (default 0)")
    p.add_argument("--margin", type=float, default=None,
                   help="required margin of the coupled loop, 1/s: the goal set's margin goal replaced (default: the "
                        "goal set's; 0.5 with a legacy --objective)")
    p.add_argument("--popsize", type=int, default=None, help="candidates per generation (default: CMA-ES's)")
    p.add_argument("--duration", type=float, default=None, help="shorter runs than the scenario's (s)")
    p.add_argument("--checkpoint", metavar="FILE", default=None,
                   help="state written after every generation; an existing one for the same problem is resumed")
    p.add_argument("--validate", type=int, default=50, metavar="N",
                   help="then run the tuned design on N plants drawn with --validate-seed, which the tuning never "
                        "saw: it holds when every run passes the one verdict rule (stable and smooth), the worst "
                        "entry stays within 1.5 times the scenario plant's and, with goals, every hard goal is met "
                        "(default 50; 0: no validation)")
    p.add_argument("--validate-seed", type=int, default=None,
                   help="seed of the validation plants (default --seed + 1000)")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="evaluate each generation's candidates on this Dask cluster (tcp://HOST:PORT); needs "
                        "udesmc[campaign]")
    p.add_argument("--workers", type=int, default=None,
                   help="evaluate them on a local Dask cluster of this many single-threaded workers (default: none, "
                        "in this process)")
    p.add_argument("--reference-window", type=float, default=None, metavar="S",
                   help="beyond the paper: the design tracks the references' centred moving average of S seconds "
                        "over the whole trajectory "
                        "(structure.reference_window; default: the start design's)")
    p.add_argument("--reference-start", type=float, default=None, metavar="S",
                   help="beyond the paper: and blended in from rest over S seconds (structure.reference_start; "
                        "default: the start design's)")
    p.add_argument("--name", default=None, help="name of the tuned design (default tuned-smc-ude, or "
                   "tuned-shaped-smc-ude with shaped references)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _out_file(path: str, option: str = "--out") -> Path:
    from ..errors import ConfigError

    p = Path(path)
    if p.is_dir():
        raise ConfigError("", option, path, "is a folder, not a file")
    check_output_dir(p.parent if str(p.parent) else ".", option)
    return p


def _shaped(start, args):
    """The start design with the shaped-reference options of the command line (each checked)."""
    import dataclasses
    import math

    from ..errors import ConfigError

    change = {}
    for key in ("reference_window", "reference_start"):
        v = getattr(args, key)
        if v is None:
            continue
        if not (math.isfinite(v) and v >= 0.0):
            raise ConfigError("", "--" + key.replace("_", "-"), v, "must be finite and >= 0 (s)")
        change[key] = float(v)
    if not change:
        return start
    return dataclasses.replace(start, structure=dataclasses.replace(start.structure, **change))


def run(args) -> int:
    import dataclasses

    from ..config.dispersions import load_dispersions
    from ..errors import ConfigError
    from ..sim.scenario import prepare
    from ..studies.defaults import derived_designs
    from ..studies.tune import TuneOptions, record_path, resolved_options, tune, validate, validation_seed, write_tuned
    from ..studies.tune.options import MAX_VALIDATE
    from ..config.sensors import HARDWARE_PROFILE
    from ._common import resolve, sensor_profile

    out = _out_file(args.out)
    if out.suffix == ".json":
        raise ConfigError("", "--out", args.out, "the tune's record is written to the same name with .json; "
                                                 "give the design file a .toml name")
    _out_file(str(record_path(out)))
    if args.checkpoint:
        _out_file(args.checkpoint, "--checkpoint")
    goals = None
    if args.objective == "goals":
        goals = _goals(args)
    elif args.goals:
        raise ConfigError("", "--goals", args.goals, f"is for --objective goals, not {args.objective}")
    options = TuneOptions(objective=args.objective, budget=args.budget, robust=args.robust, seed=args.seed,
                          margin=0.5 if args.margin is None else args.margin, popsize=args.popsize,
                          duration=args.duration, goals=goals)
    disp = load_dispersions(args.dispersions)
    cfg = resolve(args, need_designs=bool(args.design))
    chosen = sensor_profile(args)
    hardware = chosen or sensor_profile(args, HARDWARE_PROFILE)
    setup = prepare(cfg.scenario if chosen is None or goals is not None else chosen.apply(cfg.scenario), cfg.robot)
    if args.design:
        starts = [d for d in cfg.designs if d.kind == "smc-ude"]
        if not starts:
            raise ConfigError(", ".join(args.design), "kind", [d.kind for d in cfg.designs],
                              "tune needs an smc-ude design to start from")
        start = starts[0]
    else:
        start = derived_designs(cfg.robot, cfg.scenario)[-1]
    start = _shaped(start, args)
    st = start.structure
    if st.reference_window > 0 and st.reference_start > 0 and not args.keep_shaping:
        options = dataclasses.replace(options, search_shaping=True)
    options = resolved_options(options, start)
    if goals is None and options.goals is not None:      # the packaged set the start design calls for
        options = dataclasses.replace(options, goals=_goals(args, options.goals))
    if options.goals is not None and chosen is None:
        hardware = options.goals.profile()
    name = args.name or ("tuned-shaped-smc-ude" if (start.structure.reference_window or start.structure.reference_start)
                         else "tuned-smc-ude")

    def progress(gen, evals, best, rate):
        if not args.quiet and not args.json:
            print(f"udesmc tune: generation {gen}, {evals} evaluations, best {best:.4g}, {rate:.3g} evaluations/s",
                  file=sys.stderr, flush=True)

    if not 0 <= args.validate <= MAX_VALIDATE:
        raise ConfigError("", "--validate", args.validate, f"must be in [0, {MAX_VALIDATE:,}] (each a whole run of the "
                          "scenario; for more, run a campaign of the tuned design)")
    if args.workers is not None and args.workers < 1:
        raise ConfigError("", "--workers", args.workers, "must be >= 1")
    if args.scheduler or args.workers:
        try:
            import distributed  # noqa: F401

            from ..studies.campaign import dask_client
        except ModuleNotFoundError as exc:
            raise ConfigError("", "--scheduler" if args.scheduler else "--workers", args.scheduler or args.workers,
                              f"needs {exc.name}: pip install 'udesmc[campaign]'") from None
        with dask_client(args.scheduler, args.workers, "--scheduler") as client:
            result = tune(setup, start, options, checkpoint=args.checkpoint, dispersions=disp, progress=progress,
                          client=client, name=name)
    else:
        result = tune(setup, start, options, checkpoint=args.checkpoint, dispersions=disp, progress=progress, name=name)
    check = None
    if args.validate:
        seed = validation_seed(args.seed) if args.validate_seed is None else args.validate_seed
        check = validate(setup, result.design, args.validate, seed, disp, duration=args.duration, goals=options.goals)
    rec = write_tuned(out, result, setup, start, disp, validation=check)
    verdict = _judged(setup, result.design, hardware, args.duration)
    if args.json:
        doc = result.to_dict()
        doc["out"] = str(out)
        doc["record"] = str(rec)
        doc["start"] = start.name
        doc["validation"] = None if check is None else check.to_dict()
        doc["verdict"] = {"sensors": hardware.to_dict(), **verdict.to_dict()}
        print_json(doc)
    else:
        what = (f"goal set {options.goals.name!r} under {options.goals.sensors}, worst normalised goal"
                if options.goals is not None else options.objective)
        print(f"start design {start.name}: {result.start_value:.4g}; tuned: {result.value:.4g} "
              f"({what}, worst over {len(result.plants)} plants); {result.evaluations} evaluations in "
              f"{result.generations} generations ({result.refused} refused unsimulated, {result.diverged} diverged)")
        if result.goals is not None:
            print(f"goals on the robust set (normalised, < 1 met): {result.goals.line()}")
        print(f"wrote {out}")
        print(f"wrote {rec} (the tune's record: udesmc report --tuned {out})")
        if check is not None:
            print(f"validation on {args.validate} plants drawn with seed {check.seed}: worst entry "
                  f"{check.worst_percent:.4g} % = {check.worst_over_nominal:.3g} x the scenario plant's "
                  f"{check.nominal_percent:.4g} %, {check.diverged} left the bounds, {check.failed} fail the verdict "
                  "rule: " + ("holds" if check.holds else f"does not hold (limit {check.ratio_limit:g} x, every run "
                                                          "passing the verdict rule" +
                                                          (", every hard goal met)" if check.goals is not None
                                                           else ")")))
            if check.goals is not None:
                print(f"goals on those {args.validate} plants (normalised, < 1 met): {check.goals.line()}")
        print(f"with the joint angles measured by {hardware.label()}: {verdict.line()}")
    return 0


def _goals(args, goals=None):
    """The goal set of the command line: --goals (or `goals`), its sensor profile replaced by --sensors and its
    margin goal's limit by --margin."""
    import dataclasses

    from ..config.goals import load_goals

    g = goals if goals is not None else load_goals(args.goals) if args.goals else None
    if g is None:
        return None
    if getattr(args, "sensors", None):
        s = args.sensors[-1] if isinstance(args.sensors, list) else args.sensors
        g = dataclasses.replace(g, sensors=str(s))
        g.profile()                                   # checked: names the profile or file
    if args.margin is not None:
        from ..errors import ConfigError

        if not any(x.measure == "margin" for x in g.goals):
            raise ConfigError("", "--margin", args.margin, f"the goal set {g.name!r} has no margin goal")
        g = dataclasses.replace(g, goals=tuple(dataclasses.replace(x, limit=float(args.margin)) if x.measure == "margin"
                                               else x for x in g.goals))
    return g


def _judged(setup, design, profile, duration):
    """The verdict of `design`'s run on `setup`'s scenario with the joint angles measured by `profile`."""
    import dataclasses

    from ..sim.design import run_designs
    from ..sim.verdict import judge

    s = dataclasses.replace(setup, scenario=profile.apply(setup.scenario))
    return judge(run_designs(s, [design], duration=duration)[design.name])
