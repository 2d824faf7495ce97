"""
A small Monte Carlo campaign and its summary
============================================

A campaign draws plants and scenarios from a dispersion file, runs every design on each and
keeps one row per run and design. Here 12 runs of 4 s of the paper's SMC + UDE and PD + UDE, computed in this process (``udesmc campaign run`` spreads the same chunks over a Dask
cluster, see the user guide); then the summary every campaign gets.
"""
import tempfile
from pathlib import Path

from udesmc.config import data_path
from udesmc.studies.campaign import CampaignSpec, run_campaign, summary

folder = Path(tempfile.mkdtemp())
text = data_path("dispersions.toml").read_text()
dispersions = folder / "short.toml"
dispersions.write_text("duration = 4.0   # s: short runs for the gallery\n" + text)
spec = CampaignSpec.create(dispersions, ["smc-ude", "pd-ude"], seed=1, runs=12)
run = run_campaign(spec, folder / "store", in_process=True)
print(f"{run.runs} runs x {len(run.designs)} designs in {run.wall_s:.1f} s")
s = summary(folder / "store")
for name, d in s.designs.items():
    print(f"{name}: stable {100 * d.stable:.0f} %, success {100 * d.success:.0f} %")

# %%
# The summary's figure: the distribution of each design's worst Table 5 entry over the runs.
s.plot()
