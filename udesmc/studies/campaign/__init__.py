"""Monte Carlo robustness campaigns: dispersed plants and scenarios, chunks of runs as Dask tasks.

A campaign is a :class:`CampaignSpec` (the dispersion file and the files it names, as text, the
designs, the seed K, the number of runs and the code version). Run i draws its plant and scenario
from ``SeedSequence(K, spawn_key=(i, ...))`` (:mod:`udesmc.config.dispersions`), so a row depends on
(spec, i, design) alone. :func:`run_campaign` splits the runs not yet in the store into chunks,
evaluates each chunk as one pure Dask task (:func:`evaluate_chunk`) on a ``distributed`` cluster
(a local one by default) and writes each finished chunk as one Parquet file, atomically, as it
arrives. :func:`rerun` reproduces one run with its trajectory; :func:`summary` computes success
rates, metric distributions, the worst runs and the rank correlation of each dispersed input with
the worst metric.

Store layout (the folder is a Parquet dataset: ``pandas.read_parquet(STORE)`` reads its rows, since
pyarrow's and Dask's dataset discovery skip names that begin with ``_`` or ``.`` and files that do not
end in ``.parquet``)::

    STORE/_campaign.json                      the spec (JSON), written once; a resume must match it
    STORE/chunks/runs-000000000-000000050.parquet   rows of runs [0, 50), every design, one file per chunk
    STORE/_writer.lock                        the one writer's lock (flock), naming its pid, host and start
    STORE/_quarantine/                        chunk files that failed their check, moved aside (never deleted)

One writer at a time (:meth:`CampaignStore.open` takes an exclusive ``flock`` on ``_writer.lock``;
the kernel releases it when its process ends, however it ends, so a killed writer leaves no stale
lock); readers take no lock. A store that another user can write is refused
(:func:`udesmc.util.others_can_write`). A chunk file is complete or absent (temporary file + ``os.replace``,
with Parquet page checksums); a chunk counts only once its rows are read in full and checked: the
runs and designs its name says, each once, in the campaign's schema, marked with its spec's key.
A file that fails is skipped with one warning by readers and moved into ``_quarantine/`` by the
writer, which computes its runs again. A store of the earlier layout (``campaign.json``) is read as
it is, and a writer renames its spec to ``_campaign.json``. One row per (run, design): ``run``,
``design``, ``seed``, the run's inputs (:func:`udesmc.config.dispersions.input_columns`), per joint
j ``ratio_percent_j`` (Table 5, %), ``rms_j`` (rad), ``saturation_fraction_j``, then
``base_attitude_max`` (rad), ``diverged``, ``diverged_at`` (s, NaN if not), ``t_end`` (s),
``message`` (the divergence message or ""), and the one verdict rule's measures
(:data:`udesmc.sim.verdict.ROW_MEASURES`) with its ``stable`` and ``smooth``.

The package holds one module per concept: :mod:`~udesmc.studies.campaign.spec` (the spec and its files
parsed), :mod:`~udesmc.studies.campaign.evaluation` (runs drawn, prepared and batched into rows),
:mod:`~udesmc.studies.campaign.store` (the Parquet store), :mod:`~udesmc.studies.campaign.packed` (a finished
store in one file), :mod:`~udesmc.studies.campaign.run` (chunks as Dask tasks), :mod:`~udesmc.studies.campaign.recheck`
(one run again, stored rows checked) and :mod:`~udesmc.studies.campaign.outcome`; every name is
importable from the package itself.
"""

from __future__ import annotations

from .spec import CampaignSpec, DESIGN_NAMES, FORMAT, METRICS, _config, campaign_config, code_version
from .evaluation import _context, build_designs, evaluate_chunk, run_row
from .store import (CHUNK_DIR, CampaignStore, CampaignStoreWarning, LOCK_FILE, OLD_SPEC_FILE, QUARANTINE_DIR,
                    SPEC_FILE, read_rows)
from .packed import CampaignPack, PACK_SUFFIX, open_campaign, pack
from .run import CampaignRun, dask_client, dask_setup, local_cluster, run_campaign
from .recheck import CampaignCheck, VERIFY_TOLERANCE, rerun, verify
from .outcome import CampaignSummary, DesignSummary, summary

__all__ = ["CampaignSpec", "CampaignStore", "CampaignStoreWarning", "CampaignPack", "open_campaign", "pack", "verify",
           "CampaignCheck", "campaign_config", "CampaignRun", "CampaignSummary", "DesignSummary", "run_campaign",
           "evaluate_chunk", "build_designs", "local_cluster", "dask_client", "rerun", "summary", "read_rows",
           "run_row", "code_version", "dask_setup", "DESIGN_NAMES", "METRICS"]
