"""Tune the gains of an SMC + UDE design on the full nonlinear model, robust to the scenario's uncertainty.

The package by concept: :mod:`.options` (what a tune optimises), :mod:`.vector` (the search's coordinates),
:mod:`.results` (a candidate, the result), :mod:`.robust` (the robust set, the validation), :mod:`.evaluate`
(a generation evaluated), :mod:`.search` (CMA-ES, checkpoints, Dask) and :mod:`.record` (the record beside the
design file); the goals themselves are :mod:`udesmc.studies.goals`.

:func:`tune` optimises, per joint, the sliding-surface slope lambda (1/s), the reaching gain eta_0
(rad/s^2) and the three poles of the observer + UDE as implemented (-a, -a rho, -a rho^2, 1/s; they
give the observer gain L = [beta_1, beta_2] of Eq. (29) and the filter time constant t_f of Eq. (15)),
with CMA-ES (the ``cma`` package). The structure of the start design (nominal model, estimator hold,
what the estimators are fed, clipping or torque allocation, shaped references) is kept; D is kept.

The objective of a candidate is its worst value over the robust set: the scenario's true plant and
`robust` plants drawn from a dispersion file (:mod:`udesmc.config.dispersions`, a seed of its own),
each simulated on the full free-floating model through the engine, all candidates of a generation
batched in one run per plant:

* ``"goals"`` (default): the requirements of a goal set (:mod:`udesmc.config.goals`, measured by
  :mod:`udesmc.studies.goals`), as MATLAB's ``systune`` takes them: every goal normalised so that < 1
  is met; the worst soft goal is minimised subject to every hard goal <= 1, every run measuring the joint
  angles with the goal set's sensor profile (default the 17-bit encoder; plant i its own noise stream).
  The constraint is handled by feasibility ranking, which suits CMA-ES (it only ranks candidates): a
  candidate whose linear hard goals (margin, estimator speed, noise: known before a run) are not all met
  is refused unsimulated (``INFEASIBLE`` plus its worst violation, capped); one whose runs miss a hard
  goal is ``VIOLATED`` plus its worst hard goal; one that meets every hard goal is its worst soft goal
  (< ``VIOLATED``). So every feasible candidate ranks before every infeasible one, and infeasible ones
  rank by how far they miss. If no candidate meets every hard goal, the least infeasible is returned and
  the goals it misses are named (:attr:`TuneResult.unmet`). With shaped references (the start design's
  ``reference_window``) and ``search_shaping``, the window and the blend time are searched too;
* ``"table5"``: the largest Table 5 entry, 100 max_t |e_i| / A_i (%);
* ``"rms"``: the largest per-joint RMS error relative to the amplitude (%);
* ``"table5+tv"``: the largest Table 5 entry plus ``tv_weight`` times the largest total variation of
  the applied torque (N m), which penalises chattering.

Hard constraint of the three legacy objectives (exact angles unless the scenario has sensors): the coupled
loop linearised along the references (:mod:`udesmc.linear`, switching term linearised) must have every
eigenvalue left of ``-margin`` (1/s), continuous and sampled at
T_s with the design's hold, for every plant of the robust set. A candidate that violates it is
refused before it is simulated (its value is ``INFEASIBLE`` plus the shortfall, so the search
still sees which way is feasible); a run that leaves the scenario's bounds is ``DIVERGED`` minus the
time it lasted.

Deterministic for a given seed: the search draws its samples from its own generator, the robust set
from the dispersion file's seeded draws, and the engine is deterministic. After each generation the
whole state is written atomically to a checkpoint; :func:`tune` given the same checkpoint resumes
and ends where an uninterrupted run ends.
"""


from __future__ import annotations

from ..goals import (GoalValues, _margin, _sigma, constraint_angles, evaluate_goals, goal_values,  # noqa: F401
                     linear_measures, plant_margins, run_measures, runs_on_plants, with_sensors)
from .options import (OBJECTIVES, INFEASIBLE, DIVERGED, VIOLATED, _PER_JOINT, _SHAPING, SHAPING_RANGE,
                      TuneOptions, resolved_options)  # noqa: F401
from .vector import (estimator_from_poles, _poles_of, design_vector, vector_design)  # noqa: F401
from .results import (Candidate, TuneResult, plot_history)  # noqa: F401
from .robust import (robust_plants, Validation, run_on_plants, VALIDATION_SEED_OFFSET, validation_seed,
                     validate, _robust_set)  # noqa: F401
from .evaluate import (_objective, _LINEAR_ORDER, _evaluate_goals, _evaluate)  # noqa: F401
from .search import (_Randn, _problem_doc, _digest, _fingerprint, fingerprints, _evaluate_task,
                     _parallel_evaluate, _CHECKPOINT_KEYS, CHECKPOINT_LIMIT, _read_checkpoint, _replay, tune)  # noqa: F401
from .record import (RECORD_KIND, _RECORD_VERSION, record_path, _finite_or_none, _record, write_tuned,
                     TunedDesign, _field, _numbers, _goals_from_record, load_tuned)  # noqa: F401

__all__ = ["TuneOptions", "TuneResult", "Candidate", "tune", "robust_plants", "validate", "Validation",
           "validation_seed", "VALIDATION_SEED_OFFSET",
           "OBJECTIVES", "INFEASIBLE",
           "DIVERGED", "design_vector", "vector_design", "estimator_from_poles", "constraint_angles",
           "plant_margins", "run_on_plants", "fingerprints", "record_path", "write_tuned", "load_tuned",
           "TunedDesign", "RECORD_KIND", "plot_history", "VIOLATED", "SHAPING_RANGE", "resolved_options"]
