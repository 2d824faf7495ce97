"""Studies that combine the layers below: the paper's study, the stability study, the sound designs
beyond the paper and the torque-limit bound.

Each study computes typed results from the model, the controller blocks, the linear analysis and
the simulation; the report renders them. Modules: :mod:`~udesmc.studies.paper` (Table 5, the
linear-against-nonlinear comparison, what ``udesmc simulate`` runs), :mod:`~udesmc.studies.stability` (Eq. 39,
the mismatch and sampling analysis, the coupled loop), :mod:`~udesmc.studies.sound` (designs from the linear
tools, run on the scenario), :mod:`~udesmc.studies.bound` (what no controller with |tau| <= limit can beat),
:mod:`~udesmc.studies.defaults` (the configuration a command runs on), :mod:`~udesmc.studies.limit_cycle`,
:mod:`~udesmc.studies.sensors`, :mod:`~udesmc.studies.campaign` (Monte Carlo over dispersed plants) and
:mod:`~udesmc.studies.tune`.

The names below are imported from their modules when first used (``udesmc.studies.stability_study``): a
campaign or a tuning run brings Dask and pyarrow, which a command that runs neither need not load.
"""

from __future__ import annotations

import importlib

#: {public name: the module of udesmc.studies that defines it}
_EXPORTS = {
    "paper_study": "paper", "PAPER_TABLE5": "paper", "simulate": "paper", "SimulationResult": "paper",
    "linear_comparison": "paper", "JointComparison": "paper",
    "stability_study": "stability", "StabilityStudy": "stability",
    "sound_design_study": "sound", "SoundDesign": "sound",
    "limit_brackets": "bound", "lower_bound": "bound", "torque_limit_bound": "bound", "Bracket": "bound",
    "LowerBound": "bound", "TorqueLimitBound": "bound",
    "configuration": "defaults", "Configuration": "defaults", "derived_configuration": "defaults",
    "is_paper_configuration": "defaults",
    "limit_cycle_study": "limit_cycle", "LimitCycleStudy": "limit_cycle",
    "sensor_study": "sensors", "SensorStudy": "sensors",
    "CampaignSpec": "campaign", "run_campaign": "campaign", "open_campaign": "campaign",
    "CampaignSummary": "campaign",
    "TuneOptions": "tune", "load_tuned": "tune",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
