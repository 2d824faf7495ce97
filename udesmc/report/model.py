"""Report section "model": parameters, H and H*, and the nominal input gains b_ii (Eq. 1-10)."""

from __future__ import annotations

import numpy as np

from .writer import Section, figure_ref

__all__ = ["build"]


def _matrix_md(M: np.ndarray) -> str:
    n = M.shape[1]
    head = "| | " + " | ".join(str(j + 1) for j in range(n)) + " |\n|---|" + "---|" * n + "\n"
    rows = "".join(f"| {i + 1} | " + " | ".join(f"{v:.4g}" for v in row) + " |\n" for i, row in enumerate(M))
    return head + rows


def _diagonals_figure(ctx):
    import matplotlib.pyplot as plt
    from ..model.nominal import joint_trajectory_configurations
    from ..config.reference import reference

    ref = ctx.scenario.reference
    t = np.linspace(0.0, ref.stop_time, 601)
    q = joint_trajectory_configurations(ctx.robot, reference(ref, t)[0])
    dH = np.diagonal(ctx.robot.mass_matrix(q)[:, 3:, 3:], axis1=1, axis2=2)
    dS = np.diagonal(ctx.robot.generalized_inertia(q), axis1=1, axis2=2)
    from ..sim.results import joint_colors

    colors = joint_colors(ctx.robot.n_joints)
    fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
    for i in range(ctx.robot.n_joints):
        ax.plot(t, dH[:, i], color=colors[i], label=f"joint {i + 1}: diag H")
        ax.plot(t, dS[:, i], "--", color=colors[i], label=f"joint {i + 1}: diag H*")
    ax.set_xlabel("time along the reference (s)")
    ax.set_ylabel("joint inertia (kg m$^2$)")
    ax.set_yscale("log")
    ax.set_title("Diagonal of the joint block of H (solid) and of H* (dashed)")
    ax.legend(fontsize=7, ncol=1 if ctx.robot.n_joints <= 8 else 2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def build(ctx, progress=None) -> Section:
    """The model section: the robot, its numeric backend and the nominal models (Eq. 9-10).

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    Section
        Markdown, the figure of diag H and diag H* along the reference, and the data of
        :func:`udesmc.model.summary.summarize`.
    """
    from ..model.summary import summarize

    s = summarize(ctx.robot, ctx.scenario.reference, nominal=ctx.nominal)
    p = s.params
    lines = [
        f"Robot: **{p.name}** (`{p.source.split('/')[-1]}`), N = {s.n_dof} generalised coordinates "
        f"(base x0, y0, th0 and {s.n_joints} joint angles), numeric backend `{s.backend}`.",
        "",
        "The model is derived with sympy from the kinetic energy (Lagrange, Eq. 1-6; zero potential energy in orbit): "
        "H = sum over bodies of m J^T J + I S^T S (Eq. 2) and c = C1 qd + C2 (Eq. 3-4), so that H qdd + c = Q with "
        "Q = (base wrench, joint torques) (Eq. 5, J_Q = identity in these coordinates). The parameters stay symbolic, "
        "so one generated kernel serves the nominal robot and the perturbed plant of the scenario.",
        "",
        "| body | mass (kg) | length (m) | CoM (m) | inertia (kg m^2) | mount (m) | mount angle (rad) |",
        "|---|---|---|---|---|---|---|",
        f"| base | {p.base.mass:g} | | | {p.base.inertia:g} | | |",
    ]
    for a, arm in enumerate(p.arms, start=1):
        for k, l in enumerate(arm.links, start=1):
            mount = f"({arm.mount[0]:g}, {arm.mount[1]:g})" if k == 1 else ""
            ang = f"{arm.mount_angle:.6g}" if k == 1 else ""
            lines.append(f"| arm {a} link {k} | {l.mass:g} | {l.length:g} | {l.com:g} | {l.inertia:g} | {mount} | {ang} |")
    lines += ["", "## H at the zero pose (Eq. 2)", "", _matrix_md(s.H_zero),
              "## Free-floating joint-space inertia H* = H_jj - H_jb H_bb^-1 H_bj at the zero pose", "",
              _matrix_md(s.Hstar_zero),
              "## Nominal input gains b_ii = 1/H0_ii (Eq. 9-10)", "",
              "H0 is the average along the scenario's joint references (0 to "
              f"{ctx.scenario.reference.stop_time:g} s) of the diagonal of the joint block of H (the paper's choice) "
              "or of the diagonal of H* (the inertia a joint of the free-floating robot actually meets, "
              "the base recoiling).", "",
              "| joint | H0 paper (kg m^2) | b paper | H0 free-floating (kg m^2) | b free-floating | b ratio |",
              "|---|---|---|---|---|---|"]
    npap, nff = s.nominal["paper"], s.nominal["free_floating"]
    for i in range(s.n_joints):
        lines.append(f"| {i + 1} | {npap.H0[i]:.5g} | {npap.b[i]:.5g} | {nff.H0[i]:.5g} | {nff.b[i]:.5g} | "
                     f"{s.b_ratio[i]:.4f} |")
    lines += ["", f"The two choices differ by a factor {s.b_ratio.min():.3f} to {s.b_ratio.max():.3f}: "
              "the paper's b underestimates the gain from torque to joint acceleration of the free-floating robot, "
              "most for the joints nearest the base. Whatever the UDE does not see through b it must estimate as part "
              "of the composite uncertainty d (Eq. 8).", "",
              f"![diag H and diag H* along the reference]({figure_ref('model', 'diagonals')})"]
    return Section(name="model", title="Model: the planar free-floating multi-arm manipulator",
                   markdown="\n".join(lines), figures={"diagonals": _diagonals_figure(ctx)}, data=s.to_dict())
