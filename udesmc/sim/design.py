"""Design files turned into runs on a prepared scenario: one carrier from a design to the closed loop.

:func:`prepared` makes of a :class:`~udesmc.config.design.Design` and a
:class:`~udesmc.sim.scenario.ScenarioSetup` a :class:`DesignRun`: the controller object of
:mod:`udesmc.control.controllers` (:func:`udesmc.control.controllers.from_design`) with the nominal
model from the NOMINAL robot along the scenario's references (:func:`udesmc.model.nominal.nominal_model`)
or the design's explicit b / H0, torque allocation under the scenario's limit when the design asks for it;
the set-up with that nominal model; and the run options of the design's structure (estimator feed,
anti-windup, the references it tracks). :meth:`DesignRun.run` runs it, :func:`run_together` runs several
in one batched loop. :func:`run_designs` runs each design on its own (its own nominal model, estimator
feed and wall time) and gathers the results in one :class:`~udesmc.sim.results.Study` keyed by design
name; :func:`udesmc.sim.verdict.judge` says of each run whether it passes (the one verdict rule).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config.design import Design, check_joint_count
from ..model import dense
from .results import Study
from .scenario import ScenarioSetup

__all__ = ["DesignRun", "prepared", "run_together", "design_nominal", "design_setup", "build_controller",
           "analysis_controller", "run_designs"]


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
        return NominalModel(method="explicit", H0=np.diag(H0).copy(), b=np.diag(dense.inv(H0)).copy(),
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


@dataclasses.dataclass(frozen=True)
class DesignRun:
    """One design made ready to run on one set-up: what :func:`prepared` returns.

    The one carrier of a design from its file to the closed loop: the controller, the set-up with the
    design's nominal model, and the run options of its structure (estimator feed, anti-windup, the
    references it tracks), so that no caller takes them apart by hand.

    Attributes
    ----------
    design : Design
        The design (its ``structure`` gives the options below).
    setup : ScenarioSetup
        The scenario's set-up with the design's nominal model (what its estimates and b ratios refer to).
    controller : SMC, PDUDE or SMCUDE
        Named after the design; sampled at the scenario's T_s (None with ``continuous=True``).
    """

    design: Design
    setup: ScenarioSetup
    controller: object

    @property
    def name(self) -> str:
        """The design's name (the key of its result in a Study)."""
        return self.design.name

    @property
    def estimator_torque(self) -> str:
        """What the estimators take: ``"commanded"`` or ``"saturated"`` (``structure.estimator_torque``)."""
        return self.design.structure.estimator_torque

    @property
    def anti_windup(self) -> bool:
        """Whether the estimators take the saturated torque whatever the feed says (``structure.anti_windup``)."""
        return bool(self.design.structure.anti_windup)

    @property
    def reference_shape(self) -> tuple[float, float]:
        """(reference_window, reference_start) (s) of the references the design tracks; (0, 0): as they are."""
        st = self.design.structure
        return float(st.reference_window), float(st.reference_start)

    @property
    def run_options(self) -> dict:
        """The keyword arguments of :func:`udesmc.sim.engine.run` this design's run takes from its structure."""
        return {"estimator_torque": self.estimator_torque, "anti_windup": self.anti_windup,
                "reference_shapes": [self.reference_shape]}

    def run(self, **options) -> Study:
        """Run the design alone on its set-up's true plant (:func:`udesmc.sim.engine.run`).

        Parameters
        ----------
        **options
            Passed to :func:`udesmc.sim.engine.run` (duration, keep_going, substeps, compiled, plants).

        Returns
        -------
        Study
            ``study[self.name]``.
        """
        from .engine import run

        return run(self.setup, [self.controller], **self.run_options, **options)

    def run_continuous(self, step: float, **options):
        """Run the design in the continuous-time loop (:func:`udesmc.sim.engine.run_continuous`).

        Parameters
        ----------
        step : float
            Integration step h (s).
        **options
            Passed to :func:`udesmc.sim.engine.run_continuous` (duration, method, rtol, atol, compiled).

        Returns
        -------
        TrackingResult

        Raises
        ------
        ConfigError
            For a design on shaped references (they run in the sampled loop only).
        """
        from ..errors import ConfigError
        from .engine import run_continuous

        if self.reference_shape != (0.0, 0.0):
            raise ConfigError(self.design.source, "structure.reference_window", self.reference_shape,
                              f"design {self.name!r}: shaped references (reference_window, reference_start) run "
                              "in the sampled loop only (udesmc.sim.engine.run)")
        return run_continuous(self.setup, self.controller, step, estimator_torque=self.estimator_torque,
                              anti_windup=self.anti_windup, **options)


def prepared(design: Design, setup: ScenarioSetup, continuous: bool = False) -> DesignRun:
    """`design` made ready to run on `setup`: its controller, its set-up and its run options.

    The controller is :func:`udesmc.control.controllers.from_design` with the design's nominal model
    (:func:`design_nominal`: Eq. (9)-(10) on the nominal robot, or the design's explicit b / H0),
    sampled at the scenario's T_s, allocating torque under the scenario's limit (N m) when the design's
    ``torque = "allocate"``.

    Parameters
    ----------
    design : Design
    setup : ScenarioSetup
        From :func:`udesmc.sim.scenario.prepare`.
    continuous : bool
        True: the controller without a sample time, the continuous-time description the linear
        analysis reads (:mod:`udesmc.linear`), with the design's own nominal b.

    Returns
    -------
    DesignRun

    Raises
    ------
    ConfigError
        If the design's joint count differs from the robot's (naming the design's file).
    """
    from ..control.controllers import from_design

    check_joint_count(design, setup.n_joints, getattr(getattr(setup.robot, "params", None), "source", "of the set-up"))
    nm = design_nominal(design, setup)
    own = setup if nm is setup.nominal else dataclasses.replace(setup, nominal=nm)
    limit = setup.saturation if design.structure.torque == "allocate" else None
    ctrl = from_design(design, np.asarray(nm.controller_input, dtype=float), None if continuous else setup.sample_time,
                       limit)
    return DesignRun(design, own, ctrl)


def build_controller(design: Design, setup: ScenarioSetup, continuous: bool = False):
    """The controller of :func:`prepared` alone (for the linear analysis, or a design on its references as they are).

    Parameters
    ----------
    design : Design
    setup : ScenarioSetup
    continuous : bool
        See :func:`prepared`.

    Returns
    -------
    SMC, PDUDE or SMCUDE

    Raises
    ------
    ConfigError
        As :func:`prepared`; and for a sampled design on shaped references, whose run needs the
        reference shape that :class:`DesignRun` carries (run it with :meth:`DesignRun.run`).
    """
    run = prepared(design, setup, continuous)
    if not continuous and run.reference_shape != (0.0, 0.0):
        from ..errors import ConfigError

        raise ConfigError(design.source, "structure.reference_window", run.reference_shape,
                          f"design {design.name!r} tracks shaped references: run it through "
                          "udesmc.sim.design.prepared (its DesignRun carries them)")
    return run.controller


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
    from ..control.controllers import from_design

    return from_design(design, np.ones(design.n_joints))


def run_together(runs, *, setup: ScenarioSetup | None = None, **options) -> Study:
    """Run prepared designs together in ONE :func:`udesmc.sim.engine.run`, each with its own references.

    Parameters
    ----------
    runs : sequence of DesignRun
        Designs with one estimator feed and anti-windup (what one batched loop takes); distinct names.
    setup : ScenarioSetup, optional
        The run's set-up; default the first design's.
    **options
        Passed to :func:`udesmc.sim.engine.run` (duration, keep_going, substeps, compiled, plants).

    Returns
    -------
    Study
        Keyed by design name.

    Raises
    ------
    ConfigError
        For no run, or runs whose estimator feed or anti-windup differ.
    """
    from ..errors import ConfigError
    from .engine import run

    runs = list(runs)
    feeds = {(r.estimator_torque, r.anti_windup) for r in runs}
    if len(feeds) != 1:
        raise ConfigError("", "designs", [r.name for r in runs],
                          "give at least one design, all with one estimator_torque and anti_windup")
    est, aw = feeds.pop()
    return run(runs[0].setup if setup is None else setup, [r.controller for r in runs], estimator_torque=est,
               anti_windup=aw, reference_shapes=[r.reference_shape for r in runs], **options)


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

    designs = list(designs)
    names = [d.name for d in designs]
    if not designs or len(set(names)) != len(names):
        raise ConfigError("", "designs", names, "give at least one design, with distinct names")
    results, setups, wall = {}, [], 0.0
    for d in designs:
        r = prepared(d, setup)
        t0 = time.perf_counter()
        study = r.run(duration=duration, keep_going=keep_going, **options)
        wall += time.perf_counter() - t0
        results[d.name] = study[d.name]
        setups.append(r.setup)
    return Study(results, setups[0], wall_s=wall)
