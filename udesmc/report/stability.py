"""Report section "stability": Eq. (37)-(39) checked numerically, the loop as implemented, robustness to the
input-gain mismatch, sampling and the coupled robot, and the designs beyond the paper.

Computed by :func:`udesmc.studies.stability.stability_study` and
:func:`udesmc.studies.report_data.stability_findings`; the templates below only format their fields.
"""

from __future__ import annotations

import numpy as np

from .format import joints_list, num, per_joint, table, zs
from .writer import Section, figure_ref

__all__ = ["build", "compute", "render"]

NAME = "stability"


def compute(ctx, progress=None):
    """(StabilityStudy, StabilityFindings) of the context's configuration.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    study : udesmc.studies.stability.StabilityStudy
    findings : udesmc.studies.report_data.StabilityFindings
        The verdicts the section states.

    Raises
    ------
    DesignError
        If no design has a UDE.
    """
    from ..studies.report_data import stability_findings
    from ..studies.stability import stability_study

    if progress:
        progress("linear study (Eq. 39, robustness, design search)", 0, 1)
    study = stability_study(ctx.robot, ctx.true_robot, ctx.designs, ctx.scenario, ctx.nominal)
    if progress:
        progress("linear study done", 1, 1)
    return study, stability_findings(study, ctx.scenario)


def _eq39(f, study) -> list[str]:
    # each check against its tolerance, not the error itself (rounding, which differs between machines)
    rows = [[jv.joint, zs(jv.predicted),
             f"within {float(np.max(jv.tolerance)):.1e}" if jv.ok else f"**{jv.max_error:.2e}**",
             f"within {jv.charpoly_tolerance:.1e}" if jv.charpoly_error <= jv.charpoly_tolerance
             else f"**{jv.charpoly_error:.1e}**", max(jv.multiplicity),
             "confirmed" if jv.ok else "**not confirmed**", jv.stability] for jv in study.eq39.joints]
    md = ["## Eq. (39) checked numerically", "",
          "The printed block matrix of Eq. (38) against the roots of the three factors of Eq. (39), per joint: "
          "characteristic-polynomial coefficients (Faddeev-LeVerrier, no eigenvalue routine) and eigenvalues with "
          "tolerances that grow with multiplicity, for the matrix and after the similarity transform to the "
          "implementation's states.", "",
          table(["joint", "predicted eigenvalues (1/s)", "eigenvalue error (1/s)", "charpoly error", "multiplicity",
                 "Eq. (39)", "printed system"], rows)]
    md.append(("Eq. (39) is **confirmed** for every joint's printed matrix" if f.eq39_confirmed else
               "Eq. (39) is **not confirmed** for every joint's printed matrix")
              + (f" (every eigenvalue within its tolerance, at most {f.eq39_tolerance_1_s:.1e} 1/s)."
                 if f.eq39_confirmed else f" (largest eigenvalue error {f.eq39_max_error_1_s:.1e} 1/s)."))
    if f.defective_joints:
        md[-1] += (f" {joints_list(f.defective_joints).capitalize()} have a defective double eigenvalue (an observer "
                   f"pole equals -1/t_f = {f.defective_pole_1_s:g} 1/s): their eigenvalues are good to about sqrt(eps) "
                   + (f"(within their tolerance of {f.defective_tolerance_1_s:.1e} 1/s)"
                      if f.defective_max_error_1_s is None else f"(largest error {f.defective_max_error_1_s:.1e} 1/s)")
                   + " while the polynomial coefficients stay exact.")
    md += ["", f"![Pole maps per joint]({figure_ref(NAME, 'pole_maps')})", ""]
    return md


def _spectrum(f, g) -> list[str]:
    md = ["## What the spectrum means: an eigenvalue at 0", ""]
    if f.asymptotic:
        md.append(f"Every eigenvalue of Eq. (39) is in the open left half-plane (rightmost real part "
                  f"{f.eq39_rightmost_real_1_s:.3g} 1/s): asymptotic stability as printed.")
    else:
        md.append("With K = [0, lam/b] (Eq. 31) the tracking-error block has the eigenvalues 0 and -lam: Eq. (39) as "
                  "printed gives **marginal, not asymptotic** stability (rightmost real part "
                  f"{f.eq39_rightmost_real_1_s:.3g} 1/s). The switching term closes the gap: near s = 0, "
                  "eta0 |1 - exp(-|s|)| sgn(s) = eta0 s + O(s^2), which turns the block into (s + lam)(s + eta0).")
    md += ["", table(["quantity", "value"], [
        ["slowest eigenvalue, switching term linearised", per_joint(f.linearised_slowest_1_s, unit="1/s")],
        ["its time constant", f"{f.linearised_time_constant_s:.3g} s"],
        ["the references' period", f"{f.reference_period_s:.3g} s"],
        ["D of the D sgn(s) term (reaches s = 0 in finite time while abs(d_tilde) < D)", per_joint(g.D, "{:g}") if g.D is not None else "-"]])]
    return md


def _implemented(f, study, g) -> list[str]:
    L = study.eq39.params
    rows = [[jv.joint, zs(np.roots([1.0, L.beta1[j], L.beta2[j]])), f"[{L.beta1[j]:g}, {L.beta2[j]:g}]",
             zs(jv.implemented),
             f"{jv.implemented_max_error:.3g}"] for j, jv in enumerate(study.eq39.joints)]
    return ["## The loop as implemented differs from Eq. (38)", "",
            "Only positions are measured, so the UDE takes the observer's rate x_hat2, not the true rate of Eq. (35): "
            "the (e_o, d_tilde) block has the characteristic polynomial s^3 + beta1 s^2 + beta2 s + beta2/t_f instead "
            "of (s^2 + beta1 s + beta2)(s + 1/t_f). Two constructions (the printed matrix, and `control.interconnect` "
            "of the blocks) agree; `udesmc design --estimator-poles=P1,P2,P3` places the three poles directly.", "",
            table(["joint", "observer poles (1/s)", "L = [beta1, beta2]", "as implemented (1/s)",
                   "distance to Eq. (39) (1/s)"], rows), _pair_text(f.implemented_pair_real_1_s), ""]


def _pair_text(pair) -> str:
    """The implemented estimator's complex pair, on the joints that have one (all real: said so)."""
    have = [(j + 1, v) for j, v in enumerate(pair) if v is not None and np.isfinite(v)]
    if not have:
        return "The implemented estimator's poles are real on every joint (no complex pair)."
    if len(have) == len(pair):
        return ("Real part of the implemented estimator's complex pair: " + per_joint([v for _, v in have], unit="1/s")
                + ".")
    return ("Real part of the implemented estimator's complex pair, on the joints that have one: "
            + ", ".join(f"joint {j}: {v:.3g} 1/s" for j, v in have) + "; the other joints' poles are real.")


def _filters(f) -> list[str]:
    return ["## The UDE filter", "",
            f"Shown for joint {f.filter_joint} ({f.filter_joint_rule}).", "",
            table(["quantity", "G_f = 1/(1 + t_f s)", "as implemented"], [
                ["-3 dB point (rad/s)", f"{f.filter_bandwidth_rad_s:.4g}", f"{f.implemented_bandwidth_rad_s:.4g}"],
                ["resonance peak (dB)", "0", f"{f.implemented_peak_dB:.2g}"],
                ["abs(1 - G) at the reference frequency", f"{f.attenuation_at_reference:.4g}",
                 f"{f.implemented_attenuation_at_reference:.4g}"]]),
            f"![Bode plots of G_f, 1 - G_f and the implemented filter]({figure_ref(NAME, 'bode')})", ""]


def _mismatch(f, study, paper: bool = True) -> list[str]:
    sp, sf = study.spread["paper"], study.spread["free_floating"]
    rows = [[j + 1, f"{lo:.3g} to {hi:.4g}", f"{f.stable_r_sampled[j][0]:.3g} to {f.stable_r_sampled[j][1]:.4g}",
             f"{f.max_sample_time_per_joint_ms[j]:.3g}", f"{sp.r_min[j]:.3g} to {sp.r_max[j]:.3g}",
             f"{sf.r_min[j]:.3g} to {sf.r_max[j]:.3g}"] for j, (lo, hi) in enumerate(f.stable_r_continuous)]
    md = ["## Input-gain mismatch and sampling", "",
          "The UDE absorbs a mismatch r = b_true / b_nominal into d. With the switching term linearised, each joint's "
          f"loop as implemented is stable for (continuous, and sampled at T_s = {f.sample_time_ms:g} ms with exact ZOH); "
          "r_i = (H*(q)^-1)_ii / b_i of the +20 % robot along the references:", "",
          table(["joint", "stable r (continuous)", "stable r (sampled)", "largest stable T_s at r = 1 (ms)",
                 "r along the reference, b paper", "r, b free-floating"], rows)]
    whose = "the paper's" if paper else f"`{study.design}`'s"
    if f.joints_leaving_range:
        md.append(f"With the paper's b, {joints_list(f.joints_leaving_range)} leave their stable range already in "
                  "this per-joint view.")
    else:
        md.append("With the paper's b every joint stays within its stable range in this per-joint view.")
    md[-1] += (f" The largest stable sample time of {whose} gains is {f.max_sample_time_ms:.3g} ms "
               f"(joint {f.max_sample_time_joint}).")
    md += ["", f"![Largest real part against r]({figure_ref(NAME, 'mismatch')})", ""]
    return md


def _coupled(f, study, paper: bool = True) -> list[str]:
    re = study.gain_ratio_eigs
    rows = [[v.name, f"{v.deciding_real_part_1_s:.4g}", "yes" if v.stable else "**no**"] for v in f.loops]
    md = ["## The coupled robot", "",
          "The per-joint view cannot see the coupling through the true input matrix H*(q)^-1: the joints' effective "
          "gains (eigenvalues of H*^-1 diag(1/b), or H*^-1 H0 for the coupled nominal model) along the references are",
          "", table(["nominal model", "effective gains r"],
                    [[k, f"{v[0]:.3g} to {v[1]:.3g}"] for k, v in re.items()]),
          f"All {f.n_joints} loops linearised together about configurations along the reference (velocity terms left "
          "out, switching term linearised), on the +20 % robot:", "",
          table(["design", "deciding eigenvalue: largest real part (1/s)", "stable"], rows)]
    md.append((f"The design `{study.design}` with its b gives a **stable** coupled loop on the +20 % robot."
               if f.paper_loop_robust else
               f"**The design `{study.design}` with its b gives an unstable coupled loop** on the +20 % robot: "
               f"the nonlinear runs with {'the printed' if paper else 'its'} gains cannot be expected "
               "to track (tracking section)."))
    md += ["", f"![Coupled loop along the reference]({figure_ref(NAME, 'coupled')})", ""]
    return md


def _designs(study, f) -> list[str]:
    from ..studies.report_data import design_name

    md = ["## Designs beyond the paper", ""]
    if study.proposal_error:
        md += [f"Diagonal b: no design of the default grid reached the requested margin: {study.proposal_error}", ""]
    if study.proposal_full_error:
        md += [f"Coupled H0: no design reached the requested margin: {study.proposal_full_error}", ""]
    found = [(k, d) for k, d in (("proposed", study.proposed), ("coupled", study.proposed_full)) if d is not None]
    if not found:
        return md
    pr = study.predicted_percent
    md += ["`udesmc.linear.propose_design` searched a diagonal b (b_scale x mean diag H*(q)^-1 of the nominal robot) "
           "and the coupled model (H0 the full mean of H*(q), tau = H0 (u_d + v)), with the estimator's zero-order "
           "hold (the paper's) or a first-order hold on theta. A candidate must keep every eigenvalue of the coupled "
           f"loop, nominal and +20 % robot, continuous and sampled at {f.sample_time_ms:g} ms, left of -{found[0][1].required_margin:g}"
           " 1/s; the one with the smallest predicted steady-state error of the sampled loop is kept. Predicted errors "
           "leave out the transients (start, stop), saturation and the nonlinear terms: the tracking section runs "
           "the designs on the full model. Which design to use is chosen apart from these candidates: on the full "
           "model, under the hardware sensor profile, by the one verdict rule (index.md's first section); a "
           "candidate here can fail there (the linear view sees neither the torque limit nor the encoder).", ""]
    rows = [
        ["candidates / passed"] + [f"{d.candidates} / {d.passed}" for _, d in found],
        ["nominal model"] + [per_joint(d.b, "{:.4g}") if d.H0 is None else "H0 = mean H* (full matrix)" for _, d in found],
        ["lam (1/s), eta0 (rad/s^2), D"] + [f"{d.lam[0]:g}, {d.eta0[0]:g}, {d.D[0]:g}" for _, d in found],
        ["estimator poles as implemented (1/s)"] + [zs(d.estimator_poles) for _, d in found],
        ["t_f (s)"] + [f"{d.tf[0]:.4g}" for _, d in found],
        ["coupled margin, continuous / sampled (1/s)"] + [f"{d.margin:.3g} / {d.sampled_margin:.3g}" for _, d in found],
        ["effective gains r"] + [f"{d.gain_ratio_range[0]:.3g} to {d.gain_ratio_range[1]:.3g}" for _, d in found]]
    for label, suffix in (("predicted steady-state 100 max abs(e) / A (%), sampled", ""),
                          ("the same, continuous", ", continuous"),
                          ("best design with the ZOH estimator only (%)", ", best with ZOH")):
        rows.append([label] + [per_joint(pr[k + suffix], "{:.2g}") if k + suffix in pr else "-" for k, _ in found])
    md += [table(["quantity"] + [design_name(d) for _, d in found], rows)]
    return md


def render(ctx, study, findings) -> Section:
    """The section from the computed study and findings (formatting only).

    Parameters
    ----------
    ctx : ReportContext
        The configuration (its designs name the rows).
    study : udesmc.studies.stability.StabilityStudy
        From :func:`compute`.
    findings : udesmc.studies.report_data.StabilityFindings
        From :func:`compute`.

    Returns
    -------
    Section
    """
    f = findings
    g = next(d for d in ctx.designs if d.name == study.design)
    figs = {"pole_maps": study.eq39.plot().figure, "bode": study.filters.plot().figure,
            "mismatch": study.sweep.plot().figure, "coupled": study.plot("coupled").figure}
    md = [f"The design `{g.name}` ({g.kind}) on the decoupled model "
          "theta'' = b tau + d of Eq. (26)-(28), built from the same controller blocks the simulation runs.", ""]
    md += _eq39(f, study) + _spectrum(f, g) + _implemented(f, study, g) + _filters(f)
    md += _mismatch(f, study, ctx.is_paper) + _coupled(f, study, ctx.is_paper) + _designs(study, f)
    data = {"findings": f.to_dict(), "study": study.to_dict()}
    data["study"]["eq39"]["joints"] = [_eq39_data(jv) for jv in study.eq39.joints]
    return Section(NAME, "Stability and pole placement", "\n".join(md), figs, data, findings=f)


def _on_grid(z, tol):
    """Complex values rounded to the decade of their tolerance (1/s): what the check can tell of them."""
    q = 10.0 ** np.floor(np.log10(np.maximum(np.asarray(tol, dtype=float), 1e-300)))
    z = np.asarray(z, dtype=complex)
    return np.round(z.real / q) * q + 1j * (np.round(z.imag / q) * q)


def _eq39_data(jv) -> dict:
    """A joint's Eq. (39) check for the JSON: the computed eigenvalues on their tolerance's grid and each check as
    within / beyond its tolerance; the errors themselves (rounding, which differs between machines) only where a
    check fails."""
    d = jv.to_dict()
    d["computed"] = _on_grid(jv.computed, jv.tolerance)
    d["computed_transformed"] = _on_grid(jv.computed_transformed, jv.tolerance)
    d["within_tolerance"] = bool(jv.ok)
    d["charpoly_within_tolerance"] = bool(jv.charpoly_error <= jv.charpoly_tolerance)
    for k in ("errors", "max_error"):
        if jv.ok:
            d[k] = None
    if d["charpoly_within_tolerance"]:
        d["charpoly_error"] = None
    d.pop("verdict")
    return d


def build(ctx, progress=None) -> Section:
    """Compute the section, then render it.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    Section
    """
    study, findings = compute(ctx, progress)
    return render(ctx, study, findings)
