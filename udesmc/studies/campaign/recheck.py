"""One run again with its trajectory (:func:`rerun`), and stored rows computed again and compared (:func:`verify`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError
from ...util import ToDict
from .evaluation import _context, _run_one, evaluate_chunk
from .packed import open_campaign
from .spec import METRICS, _config, code_version

__all__ = ["verify", "CampaignCheck", "rerun"]


def rerun(store, run: int, design: str):
    """Reproduce run `run` of `design` from a store or pack, with its full trajectory.

    Parameters
    ----------
    store : str, Path, CampaignStore or CampaignPack
        The campaign folder, or a pack (:func:`open_campaign`).
    run : int
        The run i, in [0, runs).
    design : str
        One of the campaign's designs.

    Returns
    -------
    Study
        One :class:`~udesmc.sim.results.TrackingResult` (the same arithmetic as the campaign's row:
        :func:`run_row` of it equals the stored row).

    Raises
    ------
    ConfigError
        If the run or design is not in the campaign, or the code differs from the store's.
    """
    st = open_campaign(store)
    spec = st.spec()
    if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or not 0 <= run < spec.runs:
        raise ConfigError(str(st.spec_path), "run", run, f"must be an integer in [0, {spec.runs - 1}]")
    if design not in spec.designs:
        raise ConfigError(str(st.spec_path), "design", design, f"the campaign ran {', '.join(spec.designs)}")
    _, _, studies = _run_one(_context(spec), int(run), design)
    return studies[design]


#: Largest relative difference between a stored row and the same run computed again that :func:`verify` accepts.
VERIFY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CampaignCheck(ToDict):
    """What :func:`verify` found: stored rows against the same runs computed again by this code.

    Attributes
    ----------
    runs : tuple of int
        The runs computed again (every design of each).
    computed_by : str
        The code version that computed the stored rows.
    same_code : bool
        Whether that is this code's version (:func:`code_version`).
    max_relative_difference : float
        Largest relative difference over the metric columns of those rows (0: bitwise equal).
    worst : dict
        Where it is: ``run``, ``design``, ``column``.
    tolerance : float
        :data:`VERIFY_TOLERANCE`.
    agrees : bool
        Same divergence verdicts, and ``max_relative_difference <= tolerance``.
    """

    runs: tuple
    computed_by: str
    same_code: bool
    max_relative_difference: float
    worst: dict
    tolerance: float
    agrees: bool

def verify(store, runs) -> CampaignCheck:
    """Compute runs of a campaign again with this code and compare their rows with the stored ones.

    The runs are drawn from the stored spec as the campaign drew them and evaluated through the
    same batched loop (:func:`evaluate_chunk`), every design; where the stored rows came from other
    code (another :func:`code_version`), they are computed by this code all the same, which is what
    the comparison tells: whether the stored outcome is still this code's.

    Parameters
    ----------
    store : str, Path, CampaignStore or CampaignPack
        The campaign (:func:`open_campaign`).
    runs : iterable of int
        The runs to compute again, each held by the campaign.

    Returns
    -------
    CampaignCheck

    Raises
    ------
    ConfigError
        If a run is not held by the campaign.
    """
    st = open_campaign(store)
    spec = st.spec()
    runs = tuple(sorted({int(i) for i in runs}))
    held = st.done(spec)
    for i in runs:
        if not (0 <= i < spec.runs and held[i]):
            raise ConfigError(str(st.spec_path), "run", i, "is not held by the campaign")
    cols = st.columns()
    mine = code_version()
    now = evaluate_chunk(dataclasses.replace(spec, version=mine), runs)
    index = {(int(r), str(d)): k for k, (r, d) in enumerate(zip(cols["run"], cols["design"]))}
    K = sum(_config(spec).robot_params.structure)
    metric = [f"{stem}_{j + 1}" for stem in METRICS for j in range(K)] + ["base_attitude_max", "diverged_at", "t_end"]
    worst, where, same_verdicts = 0.0, {}, True
    for row in now:
        k = index[(row["run"], row["design"])]
        same_verdicts &= bool(cols["diverged"][k]) == bool(row["diverged"])
        for c in metric:
            a, b = float(cols[c][k]), float(row[c])
            if math.isnan(a) and math.isnan(b):
                continue
            d = abs(a - b) / max(abs(a), abs(b)) if a != b else 0.0
            if not d <= worst:
                worst, where = (math.inf if math.isnan(d) else d), {"run": row["run"], "design": row["design"], "column": c}
    return CampaignCheck(runs=runs, computed_by=spec.version, same_code=spec.version == mine,
                         max_relative_difference=worst, worst=where, tolerance=VERIFY_TOLERANCE,
                         agrees=same_verdicts and worst <= VERIFY_TOLERANCE)
