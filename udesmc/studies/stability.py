"""The whole linear study of a configuration, computed once: what ``udesmc report`` and the
analysis scripts show about stability and pole placement.

:func:`stability_study` runs, for the gains of a file, the robot and a scenario:
Eq. (39) verification (printed matrix), the loop as implemented, the filter responses,
the input-gain mismatch sweep (continuous and sampled), the largest stable sample time,
the spread of r along the references for both choices of b, the coupled loop with the
true robot's H*(q)^-1, and a proposed sound design (:func:`udesmc.linear.search.propose_design`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..linear.error_system import Eq39Verification, verify_eq39
from ..linear.filter import FilterResponse, filter_response
from ..linear.search import ProposedDesign, propose_design
from ..util import PlotResult, ToDict
from .report_data import design_dict, design_name, filter_joint_rule
from ..linear.robustness import (CoupledLoop, InputGainSpread, MismatchSweep, coupled_loop, effective_gain_range,
                                 effective_input_matrices, input_gain_spread, max_stable_sample_time, mismatch_sweep,
                                 reference_phasors, tracking_error_amplitude)

__all__ = ["StabilityStudy", "stability_study"]


@dataclass
class StabilityStudy(ToDict):
    """Results of :func:`stability_study` (each a data object with ``.plot()``/``.to_dict()`` where it applies).

    Attributes
    ----------
    eq39 : Eq39Verification
        Eq. (39) checked for the shown design's gains (printed K).
    filters : FilterResponse
        G_f, 1 - G_f and the implemented filter of `filter_joint`.
    filter_joint : int
        0-based joint whose filters are shown.
    sweep : MismatchSweep
        Against r, switching term linearised, sampled at the scenario's T_s.
    max_sample_time : ndarray (K,)
        Largest stable T_s (s) per joint at r = 1.
    sample_time : float
        The scenario's T_s (s).
    spread : dict
        ``{method: InputGainSpread}`` (the paper's b and the free-floating b).
    gain_ratio_eigs : dict
        ``{method: (2,) min and max eigenvalue of H*^-1 diag(1/b)}`` along the references.
    coupled : dict
        ``{label: CoupledLoop}`` (SMC + UDE and PD + UDE with both choices of b).
    proposed : ProposedDesign or None
        The design proposed with a diagonal b (None when the search failed).
    proposed_coupled : CoupledLoop or None
        Its coupled loop along the references.
    proposal_error : str
        Why the search failed (empty otherwise).
    predicted_percent : dict
        ``{label: (K,)}`` predicted steady-state 100 max |e| / A (%) of the loop sampled at the
        scenario's T_s (inf when unstable); ``"proposed, continuous"`` without sampling;
        ``"<design>, ZOH"`` and ``"<design>, FOH"`` the same gains with each estimator hold.
    proposed_full : ProposedDesign or None
        The design proposed with the coupled nominal model (full H0, beyond the paper).
    proposed_full_coupled : CoupledLoop or None
        Its coupled loop.
    proposal_full_error : str
        Why that search failed (empty otherwise).
    filter_joint_rule : str
        The rule that chose `filter_joint`.
    design : str
        The design whose Eq. (39), filters and robustness are shown (SMC + UDE, else PD + UDE).
    design_loop_label : str
        The key of `coupled` of that design with its own b (the robustness claim).
    """

    eq39: Eq39Verification
    filters: FilterResponse
    filter_joint: int
    sweep: MismatchSweep
    max_sample_time: np.ndarray
    sample_time: float
    spread: dict
    gain_ratio_eigs: dict
    coupled: dict
    proposed: ProposedDesign | None
    proposed_coupled: CoupledLoop | None
    proposal_error: str = ""
    predicted_percent: dict = field(default_factory=dict)
    proposed_full: ProposedDesign | None = None
    proposed_full_coupled: CoupledLoop | None = None
    proposal_full_error: str = ""
    filter_joint_rule: str = ""
    design: str = ""
    design_loop_label: str = ""

    def plot(self, figure: str = "coupled"):
        """One figure of the study: "coupled" (the largest real part of the coupled loop's eigenvalues along the
        references, every design), "mismatch" (:meth:`MismatchSweep.plot`), "filters"
        (:meth:`FilterResponse.plot`) or "eq39" (:meth:`Eq39Verification.plot`).

        Parameters
        ----------
        figure : {"coupled", "mismatch", "filters", "eq39"}

        Returns
        -------
        udesmc.util.PlotResult
            For "coupled" one axis: one line per coupled loop (the proposed designs included), largest real
            part (1/s, symlog) against time along the reference (s); the others as their parts draw them.

        Raises
        ------
        ValueError
            If `figure` is none of the four.
        """
        parts = {"mismatch": self.sweep, "filters": self.filters, "eq39": self.eq39}
        if figure in parts:
            return parts[figure].plot()
        if figure != "coupled":
            raise ValueError(f"figure = {figure!r}: must be one of 'coupled', 'mismatch', 'filters', 'eq39'")
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.5, 4.2), layout="constrained")
        ax = fig.subplots()
        loops = dict(self.coupled)
        if self.proposed_coupled is not None:
            loops[design_name(self.proposed)] = self.proposed_coupled
        if self.proposed_full_coupled is not None:
            loops[design_name(self.proposed_full)] = self.proposed_full_coupled
        for label, c in loops.items():
            ax.plot(c.time, c.max_real, label=f"{label} (worst {c.worst:.3g} 1/s)")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_yscale("symlog", linthresh=0.1)
        ax.set_xlabel("time along the reference (s)")
        ax.set_ylabel("largest real part (1/s)")
        ax.set_title(f"{self.eq39.params.n_joints}-joint loop linearised with H*(q)^-1 of the true robot")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return PlotResult(fig)

    def plot_coupled(self):
        """Deprecated: ``plot("coupled")``.

        Returns
        -------
        udesmc.util.PlotResult
        """
        import warnings

        warnings.warn('StabilityStudy.plot_coupled() is deprecated; use plot("coupled")', DeprecationWarning,
                      stacklevel=2)
        return self.plot("coupled")

    def _dict_fields(self) -> dict:
        """Plain-data form (each part's ``to_dict``; the filter joint 1-based).

        Returns
        -------
        dict
        """
        return {
            "eq39": self.eq39.to_dict(),
            "filters": self.filters.to_dict(), "filter_joint": self.filter_joint + 1,
            "filter_joint_rule": self.filter_joint_rule,
            "mismatch": self.sweep.to_dict(), "max_sample_time_s": self.max_sample_time,
            "sample_time_s": self.sample_time,
            "spread": {k: v.to_dict() for k, v in self.spread.items()},
            "gain_ratio_eigs": self.gain_ratio_eigs,
            "coupled": {k: v.to_dict() for k, v in self.coupled.items()},
            "proposed": None if self.proposed is None else design_dict(self.proposed),
            "proposed_coupled": None if self.proposed_coupled is None else self.proposed_coupled.to_dict(),
            "proposal_error": self.proposal_error,
            "proposed_full": None if self.proposed_full is None else design_dict(self.proposed_full),
            "proposed_full_coupled": None if self.proposed_full_coupled is None else self.proposed_full_coupled.to_dict(),
            "proposal_full_error": self.proposal_full_error,
            "predicted_percent": self.predicted_percent,
        }



def _inv_inertia(robot, angles):
    from ..model.nominal import joint_trajectory_configurations

    return np.linalg.inv(robot.generalized_inertia(joint_trajectory_configurations(robot, angles)))


def _design_b(design, robot, scenario, nominal: dict) -> np.ndarray:
    """The nominal input gains b_ii (1/(kg m^2)) `design` takes (Eq. 9-10, or its explicit b / H0)."""
    st = design.structure
    if st.nominal == "explicit":
        if st.b is not None:
            return np.asarray(st.b, dtype=float)
        return np.diag(np.linalg.inv(np.asarray(st.H0, dtype=float))).copy()
    if st.nominal in nominal:
        return np.asarray(nominal[st.nominal].b, dtype=float)
    from ..model.nominal import nominal_model

    return np.asarray(nominal_model(robot, scenario.reference, method=st.nominal).b, dtype=float)


def stability_study(robot, true_robot, designs, scenario, nominal: dict, n_times: int = 61,
                    margin: float = 0.5, grid: dict | None = None, filter_joint: int | None = None) -> StabilityStudy:
    """Run the linear study of the configuration's designs.

    Eq. (39), the filters, the mismatch sweep and the largest sample time are those of the SMC + UDE
    design (the first of its kind; without one the first PD + UDE design), with its own b; the coupled
    loops those of the SMC + UDE and PD + UDE designs with the paper's and the free-floating b (and the
    design's own b when it is neither), labelled ``"<design>, b <method>"``.

    Parameters
    ----------
    robot, true_robot : SpaceRobot
        The nominal robot (what the controllers know) and the scenario's true plant.
    designs : sequence of Design
        The configuration's designs (:func:`udesmc.studies.report_data.roles` picks the rows).
    scenario : udesmc.config.Scenario
        The scenario (references, sample time).
    nominal : dict
        ``{method: NominalModel}`` for ``"paper"`` and ``"free_floating"``.
    n_times : int
        Configurations along the references for the spread and the coupled loop.
    margin : float
        Margin (1/s) the proposed design must reach on the coupled loop (continuous and sampled).
    grid : dict, optional
        Candidate grid of :func:`udesmc.linear.search.propose_design`.
    filter_joint : int, optional
        0-based joint whose filters are shown; by default chosen by
        :func:`udesmc.studies.report_data.filter_joint_rule` (the first joint with a defective double
        eigenvalue, else the last joint).

    Returns
    -------
    StabilityStudy

    Raises
    ------
    DesignError
        If no design has a UDE (the error system of Eq. 37-39 needs one).
    """
    from ..errors import DesignError
    from ..config.reference import reference
    from .report_data import design_loop, roles

    designs = list(designs)
    role = roles(designs)
    by_name = {d.name: d for d in designs}
    ude = [by_name[role[k]] for k in ("smc-ude", "pd-ude") if k in role]
    if not ude:
        raise DesignError("the stability section needs a design with a UDE (kind \"smc-ude\" or \"pd-ude\"), got "
                          + ", ".join(f"{d.name} ({d.kind})" for d in designs))
    main = ude[0]
    ts = scenario.sample_time
    b_main = _design_b(main, robot, scenario, nominal)
    printed = design_loop(main, b_main)
    lin = design_loop(main, b_main, linearise_switching=True)
    eq39 = verify_eq39(printed)
    if filter_joint is None:
        filter_joint, rule = filter_joint_rule(eq39)
    else:
        rule = "chosen by the caller"
    filters = filter_response(main.tf[filter_joint], lin.observer_gain()[filter_joint],
                              ref_frequency=scenario.reference.frequency,
                              title=f"Joint {filter_joint + 1}: UDE filter and the filter as implemented")
    t = np.linspace(0.0, scenario.reference.stop_time, n_times)
    angles = reference(scenario.reference, t)[0]
    spread = {m: input_gain_spread(true_robot, nominal[m].b, angles, t, m) for m in ("paper", "free_floating")}
    Minv = _inv_inertia(true_robot, angles)
    ratio_eigs = {}
    for m in ("paper", "free_floating"):
        s = np.sqrt(1.0 / nominal[m].b)
        e = np.linalg.eigvalsh(s[:, None] * Minv * s[None, :])
        ratio_eigs[m] = np.array([e.min(), e.max()])
    marks = {f"r spread, b {m}": np.stack([spread[m].r_min, spread[m].r_max], axis=1) for m in spread}
    sweep = mismatch_sweep(lin, sample_time=ts, marks=marks)
    max_ts = np.array([max_stable_sample_time(lin, j) for j in range(lin.n_joints)])
    coupled = {}
    comps = reference_phasors(scenario.reference)
    amp = np.asarray(scenario.reference.amplitude, dtype=float)
    predicted_pct = {}
    gains_b = [(m, nominal[m].b) for m in ("paper", "free_floating")]
    own = [(d.structure.nominal, _design_b(d, robot, scenario, nominal)) for d in ude
           if d.structure.nominal not in ("paper", "free_floating")]
    for m, b in gains_b + own[:1]:
        for d in ude:
            if m not in ("paper", "free_floating") and m != d.structure.nominal:
                continue
            p = design_loop(d, b if m in ("paper", "free_floating") else _design_b(d, robot, scenario, nominal),
                            linearise_switching=True)
            label = f"{d.name}, b {m}"
            coupled[label] = coupled_loop(p, true_robot, angles, t, label)
            predicted_pct[label] = 100.0 * (tracking_error_amplitude(p, Minv, comps, ts) / amp)
    from ..model.nominal import nominal_model

    H0 = (nominal["coupled"] if "coupled" in nominal else nominal_model(robot, scenario.reference, "coupled")).matrix
    ratio_eigs["coupled"] = effective_gain_range(effective_input_matrices(true_robot, angles, H0))

    def propose(key, label, **kw):
        """The design with both holds, its coupled loop and its predictions (ZOH, FOH, continuous, best ZOH)."""
        try:
            d = propose_design(robot, angles, plants=(true_robot,), sample_time=ts, margin=margin,
                               reference_spec=scenario.reference, holds=("zoh", "foh"), **kw)
            H = kw.get("nominal_matrix")
            loop = coupled_loop(d.loop_parameters(), true_robot, angles, t, label, nominal_matrix=H)
            M = effective_input_matrices(true_robot, angles, H)
            p = d.loop_parameters()
            predicted_pct[key] = 100.0 * np.asarray(d.predicted_ratio)
            predicted_pct[f"{key}, continuous"] = 100.0 * (tracking_error_amplitude(p, M, comps) / amp)
            for h in ("zoh", "foh"):
                predicted_pct[f"{key}, {h.upper()}"] = 100.0 * (tracking_error_amplitude(p, M, comps, ts, h) / amp)
            predicted_pct[f"{key}, best with ZOH"] = 100.0 * propose_design(
                robot, angles, plants=(true_robot,), sample_time=ts, margin=margin,
                reference_spec=scenario.reference, holds=("zoh",), **kw).predicted_ratio
            return d, loop, ""
        except DesignError as exc:
            return None, None, str(exc)

    proposed, proposed_coupled, err = propose("proposed", "proposed design", grid=grid)
    full, full_coupled, err_full = propose("coupled", "proposed design, coupled H0", nominal="coupled",
                                           nominal_matrix=H0)
    return StabilityStudy(eq39, filters, filter_joint, sweep, max_ts, ts, spread, ratio_eigs, coupled, proposed,
                          proposed_coupled, err, predicted_pct, full, full_coupled, err_full, rule, main.name,
                          f"{main.name}, b {main.structure.nominal}")
