"""The sensors study and the index's recommendation under the hardware profile (udesmc.studies.sensors,
udesmc.report.index): the design named passes the verdict rule under the hardware profile, or the index says
that none does, with every design's numbers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study():
    from udesmc.config.design import load_designs
    from udesmc.model import load
    from udesmc.sim.scenario import prepare
    from udesmc.studies.defaults import configuration
    from udesmc.studies.sensors import sensor_study

    cfg = configuration()
    designs = [cfg.designs[0], load_designs(ROOT / "reports" / "designs" / "sound-coupled-h0.toml")[0]]
    return sensor_study(prepare(cfg.scenario, load()), designs, roles={"sound-coupled-h0": "grid"}, duration=4.0)


def test_study_runs_every_design_under_every_profile(study):
    assert [p.name for p in study.profiles] == ["exact", "encoder-20bit", "encoder-17bit", "encoder-14bit"]
    assert study.hardware == "encoder-17bit"
    grid = next(d for d in study.designs if d.name == "sound-coupled-h0")
    # exact angles: the grid design passes; a 17-bit encoder drives it into a saturated limit cycle
    assert grid.runs["exact"].verdict.passes
    hw = grid.runs["encoder-17bit"]
    assert not hw.verdict.stable and hw.at_limit_share > 0.5 and hw.flagged and grid.noise.flagged
    assert np.all(grid.runs["exact"].tracking_noise_rms == 0)
    smc = next(d for d in study.designs if d.name == "paper-smc")
    assert smc.passes("encoder-17bit") and not smc.runs["encoder-17bit"].flagged
    assert study.recommended().name == "paper-smc"
    doc = study.to_dict()
    assert doc["recommended"] == "paper-smc" and doc["hardware"] == "encoder-17bit"


def test_index_names_the_design_that_passes_or_says_none_does(study):
    from udesmc.report.index import _recommendation

    text = "\n".join(_recommendation(study))
    assert "Use **paper-smc** (configuration): under `encoder-17bit`" in text
    assert "| sound-coupled-h0 | grid |" in text and "saturated limit cycle" in text
    # without the design that passes, the index says no design passes, with each design's numbers
    none = dataclasses.replace(study, designs=tuple(d for d in study.designs if d.name != "paper-smc"))
    text = "\n".join(_recommendation(none))
    assert "**No design passes the verdict rule under `encoder-17bit`.**" in text and "Use **" not in text
    r = none.designs[0].runs["encoder-17bit"]
    assert f"{r.largest_percent:.3g} %" in text
