"""The configuration's designs as the report reads them: whether the paper's values apply, the rows by kind, their
variants and runs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...control.controllers import PDUDE, SMCUDE
from ...linear.joint import LoopParameters
from ...sim.design import prepared, run_together
from ...sim.results import Study
from .. import defaults

__all__ = ["is_paper_configuration", "paper_configuration_reason", "KIND_TEXT", "roles", "main_design", "design_loop",
           "with_nominal", "other_nominal", "flipped_estimator_torque", "run_report_designs", "sound_design_file",
           "design_name", "design_dict", "structure_text"]


def is_paper_configuration(params, scenario, designs=None) -> bool:
    """True when robot, scenario and designs are the paper's: :func:`udesmc.studies.defaults.is_paper_configuration`.

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None
        None: the designs are not part of the question.

    Returns
    -------
    bool
    """
    return defaults.is_paper_configuration(params, scenario, designs)


def paper_configuration_reason(params, scenario, designs=None) -> str:
    """Why the configuration is not the paper's ("" when it is): :func:`udesmc.studies.defaults.paper_configuration_reason`.

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None

    Returns
    -------
    str
    """
    return defaults.paper_configuration_reason(params, scenario, designs)


#: How a design's kind reads in the report.
KIND_TEXT = {"smc": "SMC", "pd-ude": "PD + UDE", "smc-ude": "SMC + UDE"}


def roles(designs) -> dict:
    """{kind: name} of the first design of each kind: the rows the paper's claims compare.

    The SMC + UDE row is the first ``smc-ude`` design, the baselines the first ``smc`` and ``pd-ude``
    designs, whatever their names.

    Parameters
    ----------
    designs : sequence of Design

    Returns
    -------
    dict
        Only the kinds that are given.
    """
    out = {}
    for d in designs:
        out.setdefault(d.kind, d.name)
    return out


def main_design(designs):
    """The design whose structure the report's set-up takes: the first SMC + UDE design, else the first.

    Parameters
    ----------
    designs : sequence of Design

    Returns
    -------
    Design
    """
    designs = list(designs)
    return next((d for d in designs if d.kind == "smc-ude"), designs[0])


def design_loop(design, b, linearise_switching: bool = False):
    """The linear loop parameters (:class:`udesmc.linear.LoopParameters`) of a UDE `design` with nominal gains `b`.

    Parameters
    ----------
    design : Design
        Of kind "pd-ude" or "smc-ude".
    b : array_like, shape (K,)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10).
    linearise_switching : bool
        k sgn(s) ~ eta0 s near s = 0.

    Returns
    -------
    LoopParameters
        Its ``law`` is the design's kind (what :func:`udesmc.linear.verify_eq39` reads).
    """
    b = np.asarray(b, dtype=float)
    if design.kind == "smc-ude":
        c = SMCUDE(design.lam, design.eta0, design.D, design.tf, design.observer_poles, b, None,
                   design.structure.hold, observer_gain=design.observer_gain)
    else:
        c = PDUDE(design.kp, design.kd, design.tf, design.observer_poles, b, None, design.structure.hold,
                  observer_gain=design.observer_gain)
    return LoopParameters.from_controller(c, linearise_switching)   # law = the kind ("smc-ude" or "pd-ude")


def with_nominal(design, nominal: str):
    """`design` with its nominal model replaced by the method `nominal` of Eq. (9)-(10).

    Parameters
    ----------
    design : Design
    nominal : {"paper", "free_floating", "coupled"}

    Returns
    -------
    Design
    """
    st = dataclasses.replace(design.structure, nominal=nominal, b=None, H0=None)
    return dataclasses.replace(design, structure=st)


def other_nominal(design) -> str:
    """The other b of Eq. (9)-(10) the report compares with: "free_floating" for a design on the paper's b,
    else "paper".

    Parameters
    ----------
    design : Design

    Returns
    -------
    str
    """
    return "free_floating" if design.structure.nominal == "paper" else "paper"


def flipped_estimator_torque(design):
    """`design` with its estimators fed the other torque ("commanded" <-> "saturated").

    Parameters
    ----------
    design : Design

    Returns
    -------
    Design
    """
    st = design.structure
    flip = "commanded" if st.estimator_torque == "saturated" else "saturated"
    return dataclasses.replace(design, structure=dataclasses.replace(st, estimator_torque=flip))


def run_report_designs(setup, designs, **options):
    """Run `designs` on `setup`, each with its own structure, as one Study keyed by design name.

    Designs that share the set-up's nominal model and their estimator feed and anti-windup run
    batched in one :func:`udesmc.sim.engine.run` (as the report always ran the paper's three,
    :func:`udesmc.sim.design.run_together`), every other design on its own
    (:meth:`udesmc.sim.design.DesignRun.run`); each design is what :func:`udesmc.sim.design.prepared` makes of it.

    Parameters
    ----------
    setup : ScenarioSetup
    designs : sequence of Design
        Distinct names.
    **options
        Passed to :func:`udesmc.sim.engine.run` (duration, substeps).

    Returns
    -------
    Study
        ``study[design.name]`` in the order of `designs`; its setup the first design's.
    """
    runs = [prepared(d, setup) for d in designs]
    groups = []
    for r in runs:
        key = (r.estimator_torque, r.anti_windup)
        if r.setup is setup and groups and groups[-1][0] == key:
            groups[-1][1].append(r)
        else:
            groups.append((key if r.setup is setup else None, [r]))
    results, wall = {}, 0.0
    for key, rs in groups:
        for part in ([run_together(rs, keep_going=True, **options)] if key is not None
                     else [r.run(keep_going=True, **options) for r in rs]):
            results.update(part.results)
            wall += part.wall_s
    return Study({r.name: results[r.name] for r in runs}, runs[0].setup, wall_s=wall)


def sound_design_file(sound, name: str, scenario):
    """A sound design (:class:`~udesmc.studies.sound.SoundDesign`) as the design file that reproduces its run.

    Built by :func:`udesmc.studies.defaults.design_from_proposal`, with the torque handling and the
    estimator feed the report's run used (the scenario's options).

    Parameters
    ----------
    sound : SoundDesign
    name : str
        The design's name in the file.
    scenario : Scenario
        The scenario the design ran in.

    Returns
    -------
    Design
    """
    c = scenario.structure
    return defaults.design_from_proposal(sound.design, name,
                                         torque="allocate" if sound.torque_limit is not None else "clip",
                                         estimator_torque=c.estimator_torque, anti_windup=bool(c.anti_windup))


def design_name(design) -> str:
    """A design's distinct name: nominal model, lam, eta0, estimator hold (e.g. "coupled H0, lam 10, eta0 3, FOH").

    Parameters
    ----------
    design : ProposedDesign

    Returns
    -------
    str
    """
    nominal = "coupled H0" if design.nominal == "coupled" else f"diagonal b ({design.b_scale:g} x mean diag H*^-1)"
    return f"{nominal}, lam {design.lam[0]:g}, eta0 {design.eta0[0]:g}, {design.hold.upper()}"


def design_dict(design) -> dict:
    """A ProposedDesign's fields for JSON, its predicted error in percent (``predicted_percent``, %).

    Parameters
    ----------
    design : ProposedDesign

    Returns
    -------
    dict
    """
    d = dict(design.to_dict())
    d["predicted_percent"] = 100.0 * np.asarray(d.pop("predicted_ratio"), dtype=float)
    return d


#: How each nominal model reads in :func:`structure_text`.
_NOMINAL_TEXT = {"paper": "the paper's b (Eq. 9)", "free_floating": "free-floating b (Eq. 10)",
                 "coupled": "coupled H0"}


def structure_text(design) -> str:
    """What a design is built of, read from its structure: nominal model, estimator hold, torque handling,
    anti-windup (e.g. "coupled H0 (full matrix), first-order-hold estimator, torque allocation").

    Parameters
    ----------
    design : Design

    Returns
    -------
    str
    """
    st = design.structure
    if st.H0 is not None:
        nominal = "coupled H0 (full matrix)"
    elif st.b is not None:
        nominal = "diagonal b (given)"
    else:
        nominal = _NOMINAL_TEXT.get(st.nominal, st.nominal)
    hold = {"zoh": "zero-order-hold", "foh": "first-order-hold"}.get(st.hold, st.hold) + " estimator"
    torque = "torque allocation" if st.torque == "allocate" else "torque clipping"
    parts = [nominal, hold, torque] + (["anti-windup"] if st.anti_windup else [])
    return ", ".join(parts)


def _shaped(design) -> tuple | None:
    st = design.structure
    w, s = float(st.reference_window), float(st.reference_start)
    return None if w == s == 0.0 else (w, s)
