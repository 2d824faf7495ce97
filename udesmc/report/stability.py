"""Report section "stability": pole placement, Eq. (37)-(39) checked numerically, the loop as
implemented, robustness to the input-gain mismatch, sampling and the coupled robot, and a sound design.

Every number comes from :func:`udesmc.studies.stability.stability_study`.
"""

from __future__ import annotations

import numpy as np

from .writer import Section, figure_ref

__all__ = ["build"]

NAME = "stability"


def _z(z, digits: int = 4) -> str:
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.{digits}g}"
    return f"{z.real:.{digits}g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.{digits}g}j"


def _zs(zs) -> str:
    return ", ".join(_z(z) for z in sorted(np.asarray(zs), key=lambda v: (-v.real, v.imag)))


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def build(ctx) -> Section:
    from ..studies.stability import stability_study

    study = stability_study(ctx.robot, ctx.true_robot, ctx.gains, ctx.scenario, ctx.nominal)
    g = ctx.gains.smc_ude
    eq = study.eq39
    K = len(eq.joints)
    defective = [jv.joint for jv in eq.joints if jv.multiplicity.max() > 1]
    figs = {"pole_maps": eq.plot(), "bode": study.filters.plot(), "mismatch": study.sweep.plot(),
            "coupled": study.plot_coupled()}
    md = []
    md += ["All results are for the SMC + UDE gains of Table 2 (`" + ctx.gains.source.split("/")[-1] + "`), "
           "per joint, with the decoupled model theta'' = b tau + d of Eq. (26)-(28). The analysis is built from the "
           "same controller blocks the simulation runs (`udesmc.control`): the loop \"as implemented\" is the "
           "interconnection of the plant, the observer + UDE estimator and the controller's linear part.", ""]

    # --- Eq. 39 -----------------------------------------------------------------------------------
    md += ["## Eq. (39) checked numerically", "",
           "The printed block matrix of Eq. (38) is compared, joint by joint, with the roots of the three factors of "
           "Eq. (39): characteristic-polynomial coefficients (Faddeev-LeVerrier recursion, no eigenvalue routine, "
           "compared in the variable s / scale) and eigenvalues with tolerances that grow with multiplicity "
           "(scale (100 eps)^(1/m)), for the matrix itself and after the similarity transform to the states the "
           "implementation carries (theta, theta_dot, x_hat1, x_hat2, z).", "",
           _row(["joint", "predicted eigenvalues (1/s)", "max eigenvalue error", "charpoly error", "multiplicity",
                 "Eq. (39)", "printed system"]),
           _row(["---"] * 7)]
    for jv in eq.joints:
        md.append(_row([jv.joint, _zs(jv.predicted), f"{jv.max_error:.2e}", f"{jv.charpoly_error:.1e}",
                        max(jv.multiplicity), "confirmed" if jv.ok else "**not confirmed**", jv.stability]))
    md += ["", f"Eq. (39) is {'confirmed' if eq.ok else '**not** confirmed'} for every joint's printed matrix. "
           + (f"Joints {', '.join(map(str, defective))} have a defective double eigenvalue: an observer pole "
              f"equals -1/t_f = {-1 / g.tf[defective[0] - 1]:g} 1/s, so their eigenvalues, once the matrix is "
              "transformed, are only good to about sqrt(eps) (largest error "
              f"{max(eq.joints[j - 1].max_error for j in defective):.1e} 1/s), while the polynomial coefficients "
              "stay exact; the multiplicity-aware tolerance still gives the right verdict." if defective else ""), "",
           f"![Pole maps per joint]({figure_ref(NAME, 'pole_maps')})", ""]

    # --- zero eigenvalue --------------------------------------------------------------------------
    lin_slowest = [float(np.max(jv.linearised.real)) for jv in eq.joints]
    md += ["## What the spectrum means: an eigenvalue at 0", "",
           "With K = [0, lam/b] (Eq. 31) the tracking-error block A - B K = [[0, 1], [0, -lam]] has the eigenvalues "
           "0 and -lam: Eq. (39) as printed gives **marginal, not asymptotic** stability, and the position error is "
           "not driven to zero by the linear part. The switching term does it: near s = 0, "
           "eta0 |1 - exp(-|s|)| sgn(s) = eta0 s + O(s^2) with s = e_dot + lam e, which turns the block into "
           "(s + lam)(s + eta0). With Table 2's eta0 = " + f"{g.eta0[0]:g}" + " the slowest eigenvalue becomes "
           + ", ".join(f"{v:.3g}" for v in lin_slowest) + " 1/s (joints 1-6): a time constant of "
           f"{-1 / max(lin_slowest):.3g} s, slow beside the references' period of "
           f"{2 * np.pi / ctx.scenario.reference.frequency:.3g} s. The D sgn(s) part (D = {g.D[0]:g}) reaches s = 0 "
           "in finite time only while |d_tilde| < D; on the surface the error then decays at -lam.", ""]

    # --- as implemented ---------------------------------------------------------------------------
    md += ["## The loop as implemented differs from Eq. (38)", "",
           "Only joint positions are measured, so the UDE takes the observer's rate x_hat2, not the true rate that "
           "Eq. (35) assumes. From the estimator's equations (x_hat2 - z)' = beta2 (theta - x_hat1), hence "
           "d_hat' = (beta2/t_f) e_o1 and", "",
           "    e_o1' = -beta1 e_o1 + e_o2,   e_o2' = -beta2 e_o1 + d_tilde,   d_tilde' = -(beta2/t_f) e_o1 + d_dot,", "",
           "so the (e_o, d_tilde) block has the characteristic polynomial s^3 + beta1 s^2 + beta2 s + beta2/t_f "
           "instead of (s^2 + beta1 s + beta2)(s + 1/t_f). The two constructions of the 5-state error system "
           "(the printed matrix, and `control.interconnect` of the blocks taken to error coordinates) confirm it; "
           "the test suite also checks it against the hand-assembled matrix and a time response.", "",
           _row(["joint", "observer poles (Table 2)", "L = [beta1, beta2]", "as implemented (printed K)",
                 "distance to Eq. (39)"]), _row(["---"] * 5)]
    L = study.eq39.params
    for j, jv in enumerate(eq.joints):
        md.append(_row([jv.joint, _zs(np.asarray(g.observer_poles[j], dtype=complex)),
                        f"[{L.beta1[j]:g}, {L.beta2[j]:g}]", _zs(jv.implemented),
                        f"{jv.implemented_max_error:.3g} 1/s"]))
    md += ["", "The implemented estimator has a lightly damped complex pair (real part "
           + ", ".join(f"{min(abs(z.real) for z in jv.implemented if abs(z.imag) > 0):.3g}" for jv in eq.joints)
           + " 1/s), slower than both 1/t_f and the observer poles the paper places. `udesmc design "
           "--estimator-poles=P1,P2,P3` places these three poles directly (beta1 = c2, beta2 = c1, t_f = c1/c0 of "
           "the desired polynomial; every set in the open left half-plane gives t_f > 0).", ""]

    # --- filters ----------------------------------------------------------------------------------
    f = study.filters
    md += ["## The UDE filter", "",
           f"Joint {study.filter_joint + 1}: G_f = 1/(1 + t_f s) has its -3 dB point at {f.bandwidth['G_f']:.4g} rad/s "
           f"(= 1/t_f); the filter as implemented, (beta2/t_f)/(s^3 + beta1 s^2 + beta2 s + beta2/t_f), at "
           f"{f.bandwidth['G_impl']:.4g} rad/s, with a resonance peak of "
           f"{20 * np.log10(f.magnitude['G_impl'].max()):.2g} dB. At the reference frequency "
           f"{f.ref_frequency:.4g} rad/s the estimation error keeps |1 - G_f| = {f.attenuation['1 - G_f']:.4g} "
           f"(implemented: {f.attenuation['1 - G_impl']:.4g}) of a disturbance.", "",
           f"![Bode plots of G_f, 1 - G_f and the implemented filter]({figure_ref(NAME, 'bode')})", ""]

    # --- robustness -------------------------------------------------------------------------------
    sw = study.sweep
    md += ["## Input-gain mismatch and sampling", "",
           "The UDE absorbs a mismatch r = b_true / b_nominal into d, which then depends on tau. With the switching "
           "term linearised, the loop as implemented is stable for (exact crossings of the affine characteristic "
           f"polynomial p0 + r p1; sampled: T_s = {study.sample_time * 1e3:g} ms, exact ZOH of plant and estimator):", "",
           _row(["joint", "stable r (continuous)", f"stable r (T_s = {study.sample_time * 1e3:g} ms)",
                 "largest stable T_s at r = 1", "r along the reference, b paper", "r, b free-floating"]),
           _row(["---"] * 6)]
    for j in range(K):
        sp, sf = study.spread["paper"], study.spread["free_floating"]
        md.append(_row([j + 1, f"{sw.r_range[j, 0]:.3g} to {sw.r_range[j, 1]:.4g}",
                        f"{sw.r_range_sampled[j, 0]:.3g} to {sw.r_range_sampled[j, 1]:.4g}",
                        f"{study.max_sample_time[j] * 1e3:.3g} ms",
                        f"{sp.r_min[j]:.3g} to {sp.r_max[j]:.3g}", f"{sf.r_min[j]:.3g} to {sf.r_max[j]:.3g}"]))
    over = [j + 1 for j in range(K) if study.spread["paper"].r_max[j] > sw.r_range[j, 1]]
    md += ["", "Here r_i = (H*(q)^-1)_ii / b_i of the true (+20 %) robot along the references: the gain from "
           "joint i's torque to its acceleration when the other joints are free. "
           + (f"With the paper's b, joints {', '.join(map(str, over))} leave their stable range already in this "
              "per-joint view." if over else "With the paper's b every joint stays within its stable range."),
           f"The largest stable sample time of the paper's gains is {study.max_sample_time.min() * 1e3:.3g} ms "
           f"(joint {int(np.argmin(study.max_sample_time)) + 1}).", "",
           f"![Largest real part against r]({figure_ref(NAME, 'mismatch')})", ""]

    # --- coupled ----------------------------------------------------------------------------------
    re = study.gain_ratio_eigs
    md += ["## The coupled robot", "",
           "The per-joint view cannot see the coupling: the six loops are coupled through the true input matrix "
           "H*(q)^-1 (the joints' effective gains are the eigenvalues of H*^-1 diag(1/b), "
           f"{re['paper'][0]:.3g} to {re['paper'][1]:.3g} with the paper's b, {re['free_floating'][0]:.3g} to "
           f"{re['free_floating'][1]:.3g} with the free-floating b"
           + (f"; with a coupled nominal model, Eq. (9)'s H0 kept as the full mean of H* and tau = H0 (u_d + v), they "
              f"are the eigenvalues of H*^-1 H0, {re['coupled'][0]:.3g} to {re['coupled'][1]:.3g}" if "coupled" in re
              else "") + "). Linearised about configurations along the "
           "reference (velocity terms left out, switching term linearised):", "",
           _row(["design", "largest real part (1/s)", "stable"]), _row(["---"] * 3)]
    for label, c in study.coupled.items():
        md.append(_row([label, f"{c.worst:.4g}", "yes" if c.stable else "**no**"]))
    if study.proposed_coupled is not None:
        md.append(_row(["proposed design, diagonal b", f"{study.proposed_coupled.worst:.4g}",
                        "yes" if study.proposed_coupled.stable else "**no**"]))
    if study.proposed_full_coupled is not None:
        md.append(_row(["proposed design, coupled H0 (loops see H*^-1 H0)", f"{study.proposed_full_coupled.worst:.4g}",
                        "yes" if study.proposed_full_coupled.stable else "**no**"]))
    unstable = [k for k, c in study.coupled.items() if not c.stable]
    if unstable:
        md += ["", f"**The paper's gains with its b give an unstable coupled loop** ({', '.join(unstable)}): "
               "its largest effective gain is far above the range in which the UDE loop is stable, so the "
               "nonlinear runs with the printed gains cannot be expected to track (see the tracking section)."]
    md += ["", f"![Coupled loop along the reference]({figure_ref(NAME, 'coupled')})", ""]

    # --- proposal ---------------------------------------------------------------------------------
    ts = study.sample_time
    md += ["## Sound designs (beyond the paper)", ""]
    designs = {"diagonal b": study.proposed, "coupled H0": study.proposed_full}
    found = {k: d for k, d in designs.items() if d is not None}
    if study.proposal_error:
        md += [f"Diagonal b: no design of the default grid reached the requested margin: {study.proposal_error}", ""]
    if study.proposal_full_error:
        md += [f"Coupled H0: no design reached the requested margin: {study.proposal_full_error}", ""]
    if found:
        pr = study.predicted_ratio
        pct = lambda v: ", ".join(f"{100 * x:.2g}" for x in v)  # noqa: E731
        key = {"diagonal b": "proposed", "coupled H0": "coupled"}
        md += [f"`udesmc.linear.propose_design` searched two nominal models, each with the estimator's zero-order "
               "hold (the paper's) and a first-order hold on theta (the update to k + 1 completed when theta_{k+1} "
               "is measured): a diagonal b = b_scale x mean diag(H*(q)^-1) of the nominal robot, and the coupled "
               "model, Eq. (9)'s H0 kept as the full mean of H*(q) with tau = H0 (u_d + v) and the estimators fed "
               "a = H0^-1 tau (unit gains). Gains are the same for every joint, the estimator is placed as "
               "implemented; a candidate must keep every eigenvalue of the coupled loop, for the nominal and the "
               f"true robot, continuous and sampled at {ts * 1e3:g} ms, left of "
               f"-{next(iter(found.values())).required_margin:g} 1/s, and the one with the smallest predicted "
               "steady-state tracking error of the sampled loop is kept:", "",
               _row(["quantity"] + list(found)), _row(["---"] * (1 + len(found)))]

        def line(label, fn):
            md.append(_row([label] + [fn(d) for d in found.values()]))

        line("candidates / passed", lambda d: f"{d.candidates} / {d.passed}")
        line("nominal model", lambda d: ("b = " + ", ".join(f"{v:.4g}" for v in d.b) + f" (b_scale {d.b_scale:g})")
             if d.H0 is None else "H0 = mean H* (6 x 6), diag " + ", ".join(f"{v:.3g}" for v in np.diag(d.H0)))
        line("lam (1/s), eta0 (rad/s^2), D", lambda d: f"{d.lam[0]:g}, {d.eta0[0]:g}, {d.D[0]:g}")
        line("estimator hold", lambda d: d.hold.upper())
        line("estimator poles as implemented (1/s)", lambda d: _zs(d.estimator_poles))
        line("L = [beta1, beta2], t_f (s)", lambda d: f"[{d.observer_gain[0, 0]:g}, {d.observer_gain[0, 1]:g}], "
                                                      f"{d.tf[0]:.4g}")
        line("observer poles of A - L C (1/s)", lambda d: _zs(d.observer_poles[0]))
        line("coupled margin, continuous / sampled (1/s)", lambda d: f"{d.margin:.3g} / {d.sampled_margin:.3g}")
        line("effective gains r (eigenvalues of H*^-1 diag(1/b) or H*^-1 H0)",
             lambda d: f"{d.gain_ratio_range[0]:.3g} to {d.gain_ratio_range[1]:.3g}")
        line("per-joint stable r", lambda d: f"{d.r_range[0, 0]:.3g} to {d.r_range[0, 1]:.4g}")
        line("slowest pole of the position loop, -eta0 (1/s)", lambda d: f"-{d.eta0[0]:g}")
        rows = [("predicted steady-state max abs(e) / A (%), sampled", ""),
                ("the same without sampling", ", continuous"),
                ("the best design with the ZOH estimator only", ", best with ZOH")]
        for label, suffix in rows:
            md.append(_row([label] + [pct(pr[key[k] + suffix]) if key[k] + suffix in pr else "-" for k in found]))
        re_c = study.gain_ratio_eigs.get("coupled")
        md += ["",
               "The predicted ratio is the steady-state error amplitude of the linear loop sampled at "
               f"{ts * 1e3:g} ms (controller and estimator exactly as the simulation runs them), worst over the "
               "configurations; transients (the start from rest, the stop), saturation, the D sgn(s) term and the "
               "nonlinear terms are not in it. The zero-order hold lags theta by about half a sample, which the "
               "estimator's high gains turn into tracking error: the best design that keeps it predicts the third "
               "row, the first-order hold the first. With the switching term linearised the position loop's poles "
               "are -lam and -eta0, so eta0 is chosen with lam, not left at Table 2's 0.1."
               + (f" With the coupled H0 the joints' effective gains lie in {re_c[0]:.3g} - {re_c[1]:.3g} on the "
                  "true robot (the diagonal b spreads them over more than two decades), so much faster loops are "
                  "stable." if re_c is not None else "")
               + " How the designs do on the full model, torque limit included, is in the tracking section.", ""]
    data = study.to_dict()
    return Section(NAME, "Stability and pole placement", "\n".join(md), figs, data)
