"""The closed loop on the full nonlinear free-floating plant: the paper's controllers and the two time domains.

* :func:`run` (:mod:`udesmc.sim.sampled`) - the sampled loop of the paper's study: every controller's torque
  computed at the samples and held over each sample period while the plants are integrated (RK4); several
  controllers, each on its own plant if asked, as one batch.
* :func:`run_continuous` (:mod:`udesmc.sim.continuous_run`) - the loop in continuous time: the control law
  evaluated inside every stage, integrated with a fixed step h or by scipy.

Both run the loops' one definition, :mod:`udesmc.sim.loop` (compiled, or the same text in Python). This module
holds :func:`paper_controllers` and re-exports both runs and their references, so that ``udesmc.sim.engine.run``
and the other names keep their paths.
"""

from __future__ import annotations

import dataclasses

from ..config.design import KINDS
from ..errors import ConfigError
from .continuous_run import closed_loop_rhs, run_continuous, scalar_reference, scalar_reference_rows
from .sampled import _describe, run  # noqa: F401  (_describe, scalar_reference_rows: their old paths)

__all__ = ["run", "run_continuous", "paper_controllers", "CONTROLLER_NAMES", "closed_loop_rhs", "scalar_reference"]

#: The paper's controllers by name (:data:`udesmc.config.design.KINDS`).
CONTROLLER_NAMES = KINDS


def paper_controllers(gains, b, sample_time: float, names=CONTROLLER_NAMES, hold: str = "zoh") -> list:
    """The paper's controllers 1-3 built from a gains file (Tables 2-4) and the nominal b.

    The gains file's designs (:func:`udesmc.config.design.designs_from_gains`) made controllers by the one
    factory, :func:`udesmc.control.controllers.from_design`, each named by its kind.

    Parameters
    ----------
    gains : Gains
        The three controllers' gains (:func:`udesmc.config.load_gains`).
    b : array_like, shape (K,) or (K, K)
        Nominal input gains (Eq. 10) (1/(kg m^2)), or a nominal input matrix H0^-1 (a coupled
        nominal model).
    sample_time : float
        T_s (s).
    names : sequence of {"smc", "pd-ude", "smc-ude"}
        The controllers to build, in this order (default all three).
    hold : {"zoh", "foh"}
        The estimators' treatment of the angle between samples ("zoh" in the paper's runs); the
        SMC baseline has no estimator.

    Returns
    -------
    list
        One controller per name, in the order of `names`: :class:`~udesmc.control.SMC` (Table 3),
        :class:`~udesmc.control.PDUDE` (Table 4), :class:`~udesmc.control.SMCUDE` (Table 2), none
        with torque allocation.

    Raises
    ------
    ConfigError
        If a name is not one of :data:`CONTROLLER_NAMES`.
    """
    from ..config.design import Structure, designs_from_gains
    from ..control.controllers import from_design

    bad = [n for n in names if n not in KINDS]
    if bad:
        raise ConfigError("", "controller", bad[0], f"must be one of {', '.join(KINDS)}")
    designs = {d.kind: dataclasses.replace(d, name=d.kind) for d in designs_from_gains(gains, Structure(hold=hold))}
    return [from_design(designs[n], b, sample_time) for n in names]
