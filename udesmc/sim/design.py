"""Design files turned into controllers and runs on a prepared scenario.

:func:`build_controller` makes the controller object of :mod:`udesmc.control.controllers` that a
:class:`~udesmc.config.design.Design` describes, for a :class:`~udesmc.sim.scenario.ScenarioSetup`:
the nominal model from the NOMINAL robot along the scenario's references
(:func:`udesmc.model.nominal.nominal_model`) or the design's explicit b / H0, torque allocation
under the scenario's limit when the design asks for it. :func:`run_designs` runs each design on
its own (its own nominal model, estimator feed and wall time) and gathers the results in one
:class:`~udesmc.sim.results.Study` keyed by design name; :func:`udesmc.sim.verdict.judge` says of
each run whether it passes (the one verdict rule).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config.design import Design, check_joint_count
from .results import Study
from .scenario import ScenarioSetup

__all__ = ["design_nominal", "design_setup", "build_controller", "analysis_controller", "run_designs"]


def design_nominal(design: Design, setup: ScenarioSetup):
    """The nominal model (:class:`udesmc.model.nominal.NominalModel`) `design` takes on `setup`'s robot.

    "paper", "free_floating", "coupled": Eq. (9)-(10) along the scenario's references, from the
    nominal robot (the setup's own model when it was computed the same way); "explicit": the design's b
    (b_ii, 1/(kg m^2)) or H0 (kg m^2).

    Parameters
    ----------
    design : Design
    setup : ScenarioSetup

    Returns
    -------
    NominalModel
    """
    from ..model.nominal import NominalModel, nominal_model

    st = design.structure
    if st.nominal == "explicit":
        if st.b is not None:
            b = np.asarray(st.b, dtype=float)
            return NominalModel(method="explicit", H0=1.0 / b, b=b, n_samples=0)
        H0 = np.asarray(st.H0, dtype=float)
        return NominalModel(method="explicit", H0=np.diag(H0).copy(), b=np.diag(np.linalg.inv(H0)).copy(),
                            n_samples=0, matrix=H0)
    if getattr(setup.nominal, "method", None) == st.nominal:
        return setup.nominal
    return nominal_model(setup.robot, setup.scenario.reference, method=st.nominal)


def design_setup(design: Design, setup: ScenarioSetup) -> ScenarioSetup:
    """`setup` with the nominal model of `design` (what its run's estimates and b ratios refer to).

    Parameters
    ----------
    design : Design
    setup : ScenarioSetup

    Returns
    -------
    ScenarioSetup
    """
    nm = design_nominal(design, setup)
    return setup if nm is setup.nominal else dataclasses.replace(setup, nominal=nm)


def _make(design: Design, b, sample_time, torque_limit):
    from ..control.controllers import PDUDE, SMC, SMCUDE

    hold = design.structure.hold
    if design.kind == "smc":
        c = SMC(design.lam, design.eta0, design.D, b, sample_time, torque_limit=torque_limit)
    elif design.kind == "pd-ude":
        c = PDUDE(design.kp, design.kd, design.tf, design.observer_poles, b, sample_time, hold, torque_limit,
                  observer_gain=design.observer_gain)
    else:
        c = SMCUDE(design.lam, design.eta0, design.D, design.tf, design.observer_poles, b, sample_time, hold,
                   torque_limit, observer_gain=design.observer_gain)
    c.name = design.name
    c.reference_window = float(design.structure.reference_window)
    c.reference_start = float(design.structure.reference_start)
    return c


def build_controller(design: Design, setup: ScenarioSetup, continuous: bool = False):
    """The controller `design` describes, sampled at the scenario's T_s, for `setup`'s robot.

    Parameters
    ----------
    design : Design
    setup : ScenarioSetup
        From :func:`udesmc.sim.scenario.prepare`.
    continuous : bool
        True: without a sample time, the continuous-time description the linear analysis reads
        (:mod:`udesmc.linear`), with the design's own nominal b.

    Returns
    -------
    SMC, PDUDE or SMCUDE
        Named after the design (``.name``); with ``torque = "allocate"`` it allocates under the
        scenario's saturation limit (N m).

    Raises
    ------
    ConfigError
        If the design's joint count differs from the robot's (naming the design's file).
    """
    check_joint_count(design, setup.n_joints, getattr(getattr(setup.robot, "params", None), "source", "of the set-up"))
    nm = design_nominal(design, setup)
    b = np.asarray(nm.controller_input, dtype=float)
    limit = setup.saturation if design.structure.torque == "allocate" else None
    return _make(design, b, None if continuous else setup.sample_time, limit)


def analysis_controller(design: Design):
    """The continuous-time description of `design` with unit nominal gains (b cancels in Eq. 38-39).

    What the linear analysis (:mod:`udesmc.linear`) reads for checks that do not depend on b.

    Parameters
    ----------
    design : Design

    Returns
    -------
    SMC, PDUDE or SMCUDE
        Without a sample time.
    """
    return _make(design, np.ones(design.n_joints), None, None)


def run_designs(setup: ScenarioSetup, designs, *, duration: float | None = None, keep_going: bool = True,
                **options) -> Study:
    """Run every design on `setup`'s plant, each on its own, and return one Study keyed by design name.

    Each run uses its design's nominal model, estimator feed, anti-windup and hold; its
    ``wall_s`` is its own. The Study's setup is the first design's.

    Parameters
    ----------
    setup : ScenarioSetup
    designs : sequence of Design
        Names must be distinct.
    duration : float, optional
        Shorter run (s); default the scenario's.
    keep_going : bool
        Mark a diverged run instead of raising (default True).
    **options
        Passed to :func:`udesmc.sim.engine.run` (substeps, compiled).

    Returns
    -------
    Study
        ``study[design.name]`` for each design.

    Raises
    ------
    ConfigError
        For a design whose joint count is not the robot's, or repeated names.
    SimulationDiverged
        With ``keep_going=False``, at the first run that leaves its bounds.
    """
    import time

    from ..errors import ConfigError
    from .engine import run

    designs = list(designs)
    names = [d.name for d in designs]
    if not designs or len(set(names)) != len(names):
        raise ConfigError("", "designs", names, "give at least one design, with distinct names")
    results, setups, wall = {}, [], 0.0
    for d in designs:
        ctrl = build_controller(d, setup)
        s = design_setup(d, setup)
        st = d.structure
        t0 = time.perf_counter()
        study = run(s, [ctrl], estimator_torque=st.estimator_torque, anti_windup=st.anti_windup,
                    duration=duration, keep_going=keep_going, **options)
        wall += time.perf_counter() - t0
        results[d.name] = study[d.name]
        setups.append(s)
    return Study(results, setups[0], wall_s=wall)
