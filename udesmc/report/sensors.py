"""``reports/sensors.md``: every design judged with real joint sensors, and its noise amplification.

The designs are the configuration's (the paper's Tables 2-4 on the paper's robot), the tracking section's
grid designs (their design files) and the tuned designs the design section shows; each runs under every
profile of :data:`udesmc.config.sensors.STUDY_PROFILES` (:func:`udesmc.studies.sensors.sensor_study`,
kept in the report's cache). :func:`study` computes it once per report context: the tracking and design
sections and the index read it too. Formatting only: the verdicts come from the study.
"""

from __future__ import annotations

import math

import numpy as np

from .format import num, run_cell, table
from .writer import Section

__all__ = ["build", "study", "designs_of", "NAME", "hardware_runs"]

NAME = "sensors"
#: the code the cached study depends on (beside the simulation's)
_CODE = (("udesmc.linear", ("noise.py", "loop.py")), ("udesmc.studies", ("sensors.py",)),
         ("udesmc.studies.report_data", "*"),
         ("udesmc.sim", ("verdict.py",)), ("udesmc.config", ("sensors.py", "scenario.py")))


def designs_of(ctx) -> tuple[list, dict]:
    """(designs, {name: role}) the study runs: the configuration's, the grid designs, the tuned ones shown.

    Parameters
    ----------
    ctx : ReportContext

    Returns
    -------
    (list of Design, dict)
    """
    from ..studies.report_data import sound_design_file
    from . import design, tracking

    designs, roles = list(ctx.designs), {d.name: "configuration" for d in ctx.designs}
    if set(ctx.sections) & {"tracking", "design", NAME}:
        runs = tracking.runs(ctx)
        for kind, s in runs.sounds.items():
            d = sound_design_file(s, tracking.SOUND_DESIGN_NAMES[kind], runs.setup.scenario)
            if d.name not in roles:
                designs.append(d)
                roles[d.name] = "grid"
        found, _ = design._find(ctx)
        for t, _, status, _ in found:
            if status == "shown" and t.design.name not in roles:
                designs.append(t.design)
                roles[t.design.name] = "tuned"
    return designs, roles


def study(ctx):
    """The sensor study of the report's configuration, computed once per context (and kept in the report's cache).

    Parameters
    ----------
    ctx : ReportContext

    Returns
    -------
    udesmc.studies.sensors.SensorStudy
    """
    import dataclasses

    if NAME in ctx.cache:
        return ctx.cache[NAME]
    from ..config.sensors import HARDWARE_PROFILE, STUDY_PROFILES, load_sensor_profile
    from ..model.numeric import code_version
    from ..sim.scenario import prepare
    from ..studies.sensors import sensor_study
    from .cache import SIMULATION_CODE, cached, code_hash

    designs, roles = designs_of(ctx)
    sc = ctx.scenario
    setup = prepare(sc, ctx.robot, nominal=ctx.nominal.get(sc.structure.nominal))
    profiles = [load_sensor_profile(p) for p in STUDY_PROFILES]
    hw = load_sensor_profile(ctx.sensors or HARDWARE_PROFILE)
    if hw.name not in [p.name for p in profiles]:
        profiles.append(hw)
    key = repr(([dataclasses.replace(d, source="") for d in designs], roles, ctx.robot.params, sc,
                np.asarray(setup.nominal_input).tolist(), [dataclasses.replace(p, source="") for p in profiles],
                hw.name, code_version(), code_hash(SIMULATION_CODE + _CODE)))
    result, _ = cached("sensor_study", key, lambda: sensor_study(setup, designs, profiles, hw.name, roles))
    ctx.cache[NAME] = result
    return result


def hardware_runs(ctx) -> tuple[str, dict]:
    """(hardware profile name, {design name: ProfileRun under it}) of the report's sensor study.

    The grid designs appear under their design file's name and under the tracking section's descriptive
    name (e.g. ``coupled H0, lam 10, eta0 3, FOH``), so any section's table finds them.

    Parameters
    ----------
    ctx : ReportContext

    Returns
    -------
    (str, dict)
    """
    from pathlib import Path

    from . import tracking

    s = study(ctx)
    out = {d.name: d.runs[s.hardware] for d in s.designs}
    f = tracking.runs(ctx).findings
    for d in f.designs:
        path = f.design_files.get(d.nominal)
        if path and Path(path).stem in out:
            out[d.name] = out[Path(path).stem]
    return s.hardware, out


def _profile_rows(s) -> list:
    rows = []
    for p in s.profiles:
        rows.append([f"`{p.name}`" + (" (hardware)" if p.name == s.hardware else ""), p.description or p.label(),
                     str(p.counts_per_rev) if p.counts_per_rev else "-", num(p.quantum if p.quantum else None, "{:.3g}"),
                     str(p.delay)])
    return rows


def _noise_rows(s) -> list:
    rows = []
    for d in s.designs:
        n = d.noise
        hw = d.runs[s.hardware]
        pole = f"{n.fastest_pole:.4g} ({n.fastest_pole / n.nyquist:.2g} x pi/T)" if n.fastest_pole else "no estimator"
        if not n.loop_stable:
            rows.append([d.name, pole, "loop unstable", "-", "-", "-", "**flagged** (unstable loop)"])
            continue
        rows.append([d.name, pole, f"{np.max(n.peak_gain):.3g}", f"{np.max(n.per_count):.3g}",
                     f"{np.max(hw.predicted_rms):.3g}", f"{np.max(hw.tracking_noise_rms):.3g}",
                     "**flagged**" if hw.flagged else "no"])
    return rows


def render(ctx, s) -> Section:
    """The section from the study (formatting only).

    Parameters
    ----------
    ctx : ReportContext
    s : udesmc.studies.sensors.SensorStudy

    Returns
    -------
    Section
    """
    from ..linear.noise import FLAG_FRACTION
    from ..sim.verdict import rule_text
    from ..studies.sensors import AGREEMENT_FACTOR, LINEAR_SHARE

    K = ctx.robot.n_joints
    hw = s.hardware
    names = [p.name for p in s.profiles]
    md = ["Every number of the other sections assumes **exact joint angles** (the paper's assumption), unless it "
          f"says otherwise. Here each design runs with the joint angles measured by each profile below "
          f"(`udesmc/data/sensors.toml`; the controllers see Q(theta(t - delay) + noise), Table 5 is measured on "
          f"the true angles). A design is recommended only if it passes under the hardware profile `{hw}`.", "",
          table(["profile", "what it stands for", "counts/rev", "one count (rad)", "delay (samples)"], _profile_rows(s)),
          "", "## The verdict rule", "",
          f"One rule judges every run of the report, `udesmc simulate` and the campaigns ({rule_text()}). A run "
          "passes when it is stable and smooth.", "",
          "## Each design under each profile", "",
          "Largest Table 5 entry / samples with some torque at the limit / largest per-joint total variation of "
          "the torque; the verdict:", "",
          table(["design", "from"] + [f"`{n}`" for n in names],
                [[d.name, d.role] + [run_cell(d.runs[n]) for n in names] for d in s.designs]), ""]
    rec = s.recommended()
    if rec is None:
        md.append(f"**No design passes under `{hw}`**: each fails for the reasons below.")
        md.append("")
        md += [f"- {d.name}: " + "; ".join(d.runs[hw].verdict.reasons) for d in s.designs]
        md.append("")
    else:
        r = rec.runs[hw]
        md.append(f"Under `{hw}` the design that passes with the smallest largest entry is **{rec.name}** "
                  f"({r.largest_percent:.3g} %, torque at the limit in {100 * r.at_limit_share:.1f} % of the samples, "
                  f"torque total variation {r.verdict.measures['tv_ratio']:.3g} x the reference torque's)."
                  + (" It takes the true joint rates (a rate sensor), not only the angles." if rec.kind == "smc" else ""))
        fails = [d for d in s.designs if not d.passes(hw)]
        if fails:
            md += ["", f"Failing under `{hw}`:", ""]
            md += [f"- {d.name}: " + "; ".join(d.runs[hw].verdict.reasons) for d in fails]
        md.append("")
    md += ["## Noise amplification of the loop as implemented", "",
           "The transfer function from the angle-measurement error to the commanded torque of each design's sampled "
           "loop (its estimator, law, torque map and hold, the true plant's H*^-1 at "
           "configurations along the tracking phase; `udesmc.linear.noise`, python-control). For uniform "
           f"quantisation the error's variance is q^2 / 12 (q = 2 pi / counts), so the torque noise RMS it "
           f"predicts is q / sqrt(12) times the H2 norm. A design is **flagged** when the prediction under `{hw}` "
           f"exceeds {100 * FLAG_FRACTION:g} % of the torque limit ({FLAG_FRACTION * s.torque_limit:.3g} N m). "
           f"The sampling's Nyquist frequency is pi / T = {math.pi / s.sample_time:.4g} rad/s.", "",
           table(["design", "fastest estimator pole (1/s)", "peak gain (N m/rad, largest joint)",
                  f"one count of `{hw}` commands up to (N m)", f"predicted torque noise RMS under `{hw}` (N m)",
                  "simulated, tracking phase (N m)", "flagged"], _noise_rows(s)), ""]
    agree = s.agreement()
    lin = [a for a in agree if a.linear]
    md += ["## Predicted against simulated torque noise", "",
           f"The simulated torque noise is the RMS over the tracking phase ({s.tracking_window_s[0]:.3g} to "
           f"{s.tracking_window_s[1]:.3g} s) of the commanded torque minus the exact-angle run's. The prediction is "
           "linear: where a run sits at the torque limit, the simulated noise is what the limit lets through, not what "
           f"the loop commands. Runs off the limit (at most {100 * LINEAR_SHARE:g} % of the tracking phase's samples "
           f"at it) agree when every joint's ratio simulated / predicted lies within 1/{AGREEMENT_FACTOR:g} to "
           f"{AGREEMENT_FACTOR:g}.", ""]
    if lin:
        ok = [a for a in lin if a.within]
        lo = min(float(np.nanmin(a.ratio)) for a in lin)
        hi = max(float(np.nanmax(a.ratio)) for a in lin)
        md += [f"{len(ok)} of the {len(lin)} runs off the limit agree (ratios {lo:.2f} to {hi:.2f}).", ""]
    else:
        md += ["No run stays off the limit, so no run checks the prediction.", ""]
    rows = []
    for a in agree:
        rows.append([a.design, f"`{a.profile}`", "yes" if a.linear else "no"]
                    + [f"{p:.3g} / {q:.3g}" for p, q in zip(a.predicted, a.simulated)]
                    + ["-" if not a.linear else ("yes" if a.within else "**no**")])
    md += [table(["design", "profile", "off the limit"] + [f"joint {j + 1}: predicted / simulated (N m)"
                                                            for j in range(K)] + ["agree"], rows), ""]
    data = s.to_dict()
    return Section(name=NAME, title="Designs judged with real joint sensors", markdown="\n".join(md), data=data,
                   findings=s)


def build(ctx, progress=None) -> Section:
    """Compute the section (:func:`study`), then render it.

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step: str, done: int, total: int), optional

    Returns
    -------
    Section
    """
    if progress:
        progress("every design under every sensor profile", 0, 1)
    s = study(ctx)
    if progress:
        progress("done", 1, 1)
    return render(ctx, s)
