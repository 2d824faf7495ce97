"""The report that ``udesmc report`` writes: one Markdown file per topic, with figures and data.

Sections (``SECTIONS``) are modules ``udesmc.report.<name>`` with ``build(ctx) -> Section``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from .writer import ChildFailed, Section, detach_figures, fork_call, render_figures, replace_folder

__all__ = ["SECTIONS", "ReportContext", "build_report", "write_report", "Section"]

SECTIONS = ("model", "stability", "tracking", "design", "sensors", "blocks", "campaign")


@dataclass
class ReportContext:
    """What every section reads: the configuration files and the objects built from them (built once).

    The scenario and the designs are resolved by :func:`udesmc.studies.defaults.configuration`: the
    given files, else the paper's for the paper's robot, else the scenario and designs derived for the
    robot (:attr:`notice` says so in one line, :attr:`derived` names what was derived); :attr:`is_paper`
    tells whether the paper's Table 5 values are comparable.

    Parameters
    ----------
    params_path : str, optional
        The robot file; default the packaged dual arm.
    gains_path : str, optional
        A gains file (Tables 2-4 layout); default the paper's.
    scenario_path : str, optional
        A scenario file; default the paper's for the paper's robot, else one derived for the robot.
    sections : tuple of str
        The sections to build, of :data:`SECTIONS`.
    cache : dict
        Objects computed once and shared between sections.
    design_paths : tuple of str
        Design files; default the configuration's designs.
    gains_required : bool
        The sections read :attr:`gains` (the Tables 2-4 layout), so its joint count is checked.
        False: every section reads :attr:`designs` (a gains file given with ``--gains`` is still checked).
    campaign_store : str, optional
        A campaign store (``udesmc campaign run --store``) the campaign section summarises; without it
        that section says how to make one.
    campaign_accuracy : float
        The campaign section's accuracy threshold (%): a run succeeds when its worst joint's Table 5 ratio
        is at most this (besides staying stable and within the limits); default 10.
    tuned_paths : tuple of str
        Tuned design files (``udesmc tune --out``, each with its record beside it) the design section shows;
        without them the package's tuned designs where they belong to the robot and scenario
        (:data:`udesmc.report.design.SHIPPED`), else that section says how to make one.
    sensors : str, optional
        The hardware sensor profile (a name of ``udesmc/data/sensors.toml`` or a profile file) a design is
        recommended under; default :data:`udesmc.config.sensors.HARDWARE_PROFILE`.
    """

    params_path: str | None = None
    gains_path: str | None = None
    scenario_path: str | None = None
    sections: tuple[str, ...] = SECTIONS
    cache: dict = field(default_factory=dict)
    design_paths: tuple[str, ...] = ()
    #: The sections read :attr:`gains` (the Tables 2-4 layout), so its joint count is checked. False: every
    #: section reads :attr:`designs` (a gains file given with ``--gains`` is still checked).
    gains_required: bool = False
    campaign_store: str | None = None
    #: The campaign section's accuracy threshold on a run's worst joint's Table 5 ratio (%).
    campaign_accuracy: float = 10.0
    tuned_paths: tuple[str, ...] = ()
    sensors: str | None = None

    @cached_property
    def robot(self):
        from ..model import load
        return load(self.params_path)

    @property
    def params(self):
        return self.robot.params

    @cached_property
    def gains(self):
        from ..config import load_gains
        return load_gains(self.gains_path)

    @cached_property
    def config(self):
        """The resolved :class:`udesmc.studies.defaults.Configuration` (robot, scenario, designs)."""
        from ..studies.defaults import configuration
        return configuration(self.params_path, self.scenario_path, self.design_paths, self.gains_path,
                             robot=self.robot, need_designs=bool(set(self.sections) - {"model"}))

    @property
    def scenario(self):
        return self.config.scenario

    @property
    def designs(self) -> list:
        """The designs (:class:`udesmc.config.design.Design`) the report runs, in order, names distinct."""
        return self.config.designs

    @property
    def is_paper(self) -> bool:
        """Robot, scenario and designs are the embedded defaults (the paper's Table 5 is comparable)."""
        return self.config.is_paper

    @property
    def derived(self) -> tuple:
        """Which parts come from the rule of :mod:`udesmc.studies.defaults` ("scenario", "designs")."""
        return self.config.derived

    @property
    def command_options(self) -> str:
        """The options a command the report suggests needs to run on this report's robot and scenario.

        ``" --params FILE --scenario FILE"`` as given (each only when given), "" for the embedded ones.
        """
        from .format import command_options

        return command_options(self.params_path, self.scenario_path)

    @property
    def notice(self) -> str | None:
        """One line saying what was derived for a robot other than the paper's, or None."""
        return self.config.notice

    @cached_property
    def nominal(self) -> dict:
        from ..model.nominal import nominal_model
        return {m: nominal_model(self.robot, self.scenario.reference, method=m) for m in ("paper", "free_floating")}

    @cached_property
    def tuned(self) -> tuple:
        """The tuned designs of :attr:`tuned_paths` and their records (:class:`udesmc.studies.tune.TunedDesign`)."""
        from ..studies.tune import load_tuned
        return tuple(load_tuned(p) for p in self.tuned_paths)

    def hardware_runs(self) -> tuple:
        """(hardware profile name, {design name: run under it}) of the sensors section's study
        (:func:`udesmc.report.sensors.hardware_runs`), computed once per context.

        Returns
        -------
        (str, dict)
        """
        from .sensors import hardware_runs
        return hardware_runs(self)

    @cached_property
    def true_robot(self):
        from ..sim.scenario import true_plant
        return true_plant(self.robot, self.scenario)


def _section_module(name: str):
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name == f"{__name__}.{name}":
            return None
        raise


def check_consistent(ctx: ReportContext) -> None:
    """The robot, the scenario, the designs and (when read) the gains must agree on the number of joints.

    The scenario and the designs are checked when the configuration is resolved; the gains file (the
    embedded Tables 2-4 unless one is given) when the sections read it (``ctx.gains_required``); a tuned
    design (``ctx.tuned_paths``) when the design section is built (its file and record read first).

    Raises
    ------
    ConfigError
        Naming the file whose joint count differs from the robot's, or a tuned design file or record that
        cannot be read.
    """
    from ..errors import ConfigError
    from ..config.design import check_joint_count

    k = ctx.robot.n_joints
    robot = ctx.params.source
    if ctx.scenario.n_joints != k:
        raise ConfigError(ctx.scenario.source, "n_joints", ctx.scenario.n_joints, f"the robot {robot} has {k} joints")
    if set(ctx.sections) - {"model"}:
        for d in ctx.designs:
            check_joint_count(d, k, robot)
        if (ctx.gains_required or ctx.gains_path is not None) and ctx.gains.n_joints != k:
            raise ConfigError(ctx.gains.source, "n_joints", ctx.gains.n_joints, f"the robot {robot} has {k} joints")
    if "design" in ctx.sections:
        for t in ctx.tuned:
            check_joint_count(t.design, k, robot)


#: the section built in a forked child beside the others (:func:`build_report`)
PARALLEL_SECTION = "stability"


def build_report(ctx: ReportContext, progress=None, parallel: bool = True) -> list[Section]:
    """Build every available section in memory (nothing is written).

    Parameters
    ----------
    ctx : ReportContext
        The configuration.
    progress : callable(section, step, done, total), optional
        Called as the sections run (the library never prints); see :func:`write_report`.
    parallel : bool
        On two or more cores with ``os.fork``, build :data:`PARALLEL_SECTION` in a forked child (its
        figures rendered there, :attr:`Section.rendered`) while this process builds the others; the
        result is the same Section either way.

    Returns
    -------
    list of Section
        The sections of ``ctx.sections`` that exist, in that order, computed and rendered as text.

    Raises
    ------
    ConfigError
        If the robot, scenario, designs or gains disagree on the joint count (:func:`check_consistent`).
    """
    check_consistent(ctx)
    mods = {name: mod for name in ctx.sections if (mod := _section_module(name)) is not None}
    # on two cores the stability section is built (and its figures drawn) in a forked child while this
    # process builds the others; the shared configuration is resolved first so the child inherits it
    child = None
    if parallel and PARALLEL_SECTION in mods and len(mods) > 1:
        _ = (ctx.config, ctx.nominal, ctx.true_robot)
        child = fork_call(lambda: detach_figures(mods[PARALLEL_SECTION].build(ctx, None)))
    out = {}
    try:
        for name, mod in mods.items():
            if child is not None and name == PARALLEL_SECTION:
                continue
            step = None if progress is None else (lambda label, done, total, _n=name: progress(_n, label, done, total))
            if step:
                step("start", 0, 1)
            out[name] = mod.build(ctx, step)
    except BaseException:                     # interrupted or failed: the child ends with this process's work
        if child is not None:
            child.cancel()
        raise
    if child is not None:
        try:
            out[PARALLEL_SECTION] = child.result()
            if progress:
                progress(PARALLEL_SECTION, "built beside the other sections", 1, 1)
        except ChildFailed:                   # build it here: a real error is raised here, with its message
            step = None if progress is None else (lambda label, done, total: progress(PARALLEL_SECTION, label,
                                                                                      done, total))
            out[PARALLEL_SECTION] = mods[PARALLEL_SECTION].build(ctx, step)
    return [out[name] for name in mods]


def write_report(ctx: ReportContext, out_dir: str | Path = "reports", progress=None) -> dict:
    """Build the report and write it under `out_dir`; returns {section: [files]}.

    All sections are computed and rendered before the first file is written; the folder is then replaced
    whole (:func:`udesmc.report.writer.replace_folder`): an interrupted run leaves the old report or the new
    one, never a mix. The files of sections not built this time (``--section``) are kept.

    Parameters
    ----------
    ctx : ReportContext
        The configuration.
    out_dir : str or Path
        The report folder (created if needed).
    progress : callable(section: str, step: str, done: int, total: int), optional
        Progress callback (e.g. a progress bar on stderr); nothing is printed by the library.

    Returns
    -------
    dict
        ``{section name: sorted list of the files written, relative to out_dir}``, ``"index"`` last.

    Raises
    ------
    ConfigError
        If the configuration is inconsistent, or `out_dir` holds files no report writes (nothing is written
        then).
    OSError
        If a file cannot be written (the old report is left as it was).
    """
    from ..linear._threads import single_blas_thread
    from .index import render_index

    # the report's matrices are small: one BLAS thread per process (two processes share the cores)
    with single_blas_thread():
        sections = build_report(ctx, progress)
        if progress:
            progress("figures", "all sections", 0, 1)
        pngs = render_figures([f for s in sections for f in s.figures.values()])
    rendered, at = {}, 0
    for s in sections:
        rendered[s.name] = s.render(pngs[at:at + len(s.figures)])
        at += len(s.figures)
    if progress:
        progress("figures", "done", 1, 1)
    out_dir = Path(out_dir)
    written, files = {}, {}
    for s in sections:
        files.update(rendered[s.name])
        written[s.name] = sorted(rendered[s.name])
    titles = {s.name: s.title for s in sections}
    for name in SECTIONS:  # sections written by an earlier run (e.g. with --section) stay listed
        md = out_dir / f"{name}.md"
        if name not in titles and md.exists():
            first = md.read_text(encoding="utf-8").splitlines()[:1]
            titles[name] = first[0].lstrip("# ").strip() if first else name
    files["index.md"] = render_index(ctx, sections, titles, SECTIONS).encode("utf-8")
    # the folder is replaced whole: the old report or the new one, never a mix
    replace_folder(out_dir, files, own=tuple(f"{n}.{e}" for n in SECTIONS for e in ("md", "json")))
    written["index"] = ["index.md"]
    return written
