"""What the report found, computed before anything is written: typed results with their verdicts.

Each report section is computed here into a frozen dataclass (numbers AND verdicts as fields,
``to_dict()`` for the section's JSON); :mod:`udesmc.report` only formats those fields.

* :func:`is_paper_configuration` - whether the paper's Table 5 values apply (the one rule,
  :func:`udesmc.studies.defaults.is_paper_configuration`, which :class:`~udesmc.studies.defaults.Configuration` uses too).
* :func:`roles`, :func:`main_design`, :func:`run_report_designs` - the configuration's designs: the SMC + UDE,
  PD + UDE and SMC rows by kind, and their runs, each with its own structure.
* :func:`sound_design_file` - a sound design as the design file that reproduces its run.
* :func:`phase_windows` - the start / tracking / stop windows of a run (defined once).
* :func:`outcome` - one controller's run as a :class:`ControllerOutcome`.
* :func:`stability_findings`, :func:`tracking_findings` - the sections' results.
* :func:`claims` - the summary table of the paper's claims, each with its verdict.

One module per topic: :mod:`~udesmc.studies.report_data.base` (plain-data records, phases, tolerances),
:mod:`~udesmc.studies.report_data.designs` (the designs and their variants and runs),
:mod:`~udesmc.studies.report_data.windows` (a run's windows, its outcome, the transients' peaks),
:mod:`~udesmc.studies.report_data.stability`, :mod:`~udesmc.studies.report_data.brackets` (the torque-limit
brackets), :mod:`~udesmc.studies.report_data.tracking`, :mod:`~udesmc.studies.report_data.paper_claims`, and the
blocks', campaign's and design sections' findings (:mod:`~udesmc.studies.report_data.blocks`,
:mod:`~udesmc.studies.report_data.campaign`, :mod:`~udesmc.studies.report_data.tuned`); every name is
importable from the package itself.
"""

from __future__ import annotations

from .base import MOMENTUM_TOLERANCE, OBSERVER_TOLERANCE_PERCENT, PHASES, Progress, VALUES_TOLERANCE, beyond_tolerance
from .designs import (KIND_TEXT, design_dict, design_loop, design_name, flipped_estimator_torque,
                      is_paper_configuration, main_design, other_nominal, paper_configuration_reason, roles,
                      run_report_designs, sound_design_file, structure_text, with_nominal)
from .windows import (BOUND_WINDOWS, ControllerOutcome, LIMIT_WINDOWS, StartStopPeaks, limit_span, outcome,
                      phase_percent, phase_windows, start_stop_peaks)
from .stability import LoopVerdict, StabilityFindings, filter_joint_rule, stability_findings
from .brackets import LimitBound, LimitRatio, LimitWindow, limit_bound, limit_ratios, limit_windows
from .tracking import DesignOutcome, EstimatorVariant, TrackingFindings, design_outcome, tracking_findings
from .paper_claims import Claim, claims
from .blocks import LimitCycleFindings, limit_cycle_findings
from .campaign import CampaignFindings, campaign_findings
from .tuned import BOUND_FACTOR, REPRODUCED_RTOL, SETTLED_PERCENT, TunedFindings, tuned_findings

__all__ = ["PHASES", "Progress", "is_paper_configuration", "paper_configuration_reason", "phase_windows",
           "phase_percent", "ControllerOutcome", "outcome", "StartStopPeaks", "start_stop_peaks", "LoopVerdict",
           "StabilityFindings", "stability_findings", "EstimatorVariant", "LimitBound", "limit_bound",
           "LIMIT_WINDOWS", "BOUND_WINDOWS", "limit_span", "LimitWindow", "limit_windows", "LimitRatio",
           "limit_ratios", "DesignOutcome", "design_outcome", "TrackingFindings", "tracking_findings", "Claim",
           "claims", "filter_joint_rule", "KIND_TEXT", "roles", "main_design", "design_loop", "with_nominal",
           "other_nominal", "flipped_estimator_torque", "run_report_designs", "sound_design_file", "design_name",
           "design_dict", "OBSERVER_TOLERANCE_PERCENT", "VALUES_TOLERANCE", "LimitCycleFindings",
           "limit_cycle_findings", "CampaignFindings", "campaign_findings", "TunedFindings", "tuned_findings",
           "BOUND_FACTOR", "SETTLED_PERCENT", "REPRODUCED_RTOL", "structure_text", "MOMENTUM_TOLERANCE",
           "beyond_tolerance"]
