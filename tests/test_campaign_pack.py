"""Campaign packs: a finished campaign in one .npz file, read as its store is read (and with numpy alone),
its rows checked against this code by computing runs again; the package's pack in the report."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="install udesmc[campaign]")

from udesmc.errors import ConfigError  # noqa: E402
from udesmc.studies.campaign import (CampaignPack, CampaignSpec, CampaignStore, open_campaign, pack, rerun,  # noqa: E402
                                     run_campaign, run_row, summary, verify)

from test_campaign import DISPERSIONS  # noqa: E402


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    d = tmp_path_factory.mktemp("pack")
    disp = d / "d.toml"
    disp.write_text(DISPERSIONS.format(duration=0.4), encoding="utf-8")
    spec = CampaignSpec.create(disp, ("smc", "smc-ude"), seed=3, runs=5)
    store = d / "store"
    run_campaign(spec, store, in_process=True, chunk_size=2)
    return spec, store, pack(store, d / "camp.npz")


def _without_store(doc: dict) -> dict:
    doc = dict(doc)
    doc.pop("store")
    return doc


def test_a_pack_holds_the_store_and_reads_as_it(camp):
    spec, store, path = camp
    pk = open_campaign(path)
    assert isinstance(pk, CampaignPack) and isinstance(open_campaign(store), CampaignStore)
    assert pk.spec() == spec
    a, b = CampaignStore(store).columns(), pk.columns()
    assert list(a) == list(b) and len(b["run"]) == 5 * 2
    for name in a:
        if a[name].dtype == object:
            assert [str(x) for x in a[name]] == b[name].tolist(), name
        else:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert pk.done(spec).all()
    assert json.dumps(_without_store(summary(pk).to_dict())) == json.dumps(_without_store(summary(store).to_dict()))
    # a run of the pack computed again is its row
    study = rerun(path, 2, "smc-ude")
    r = next(iter(study.results.values()))
    row = run_row(r, r.setup)
    k = [i for i, (run, d) in enumerate(zip(b["run"], b["design"])) if run == 2 and d == "smc-ude"][0]
    assert row["ratio_percent_1"] == b["ratio_percent_1"][k] and row["rms_3"] == b["rms_3"][k]


def test_verify_computes_runs_again_and_finds_a_changed_row(camp, tmp_path):
    _, _, path = camp
    c = verify(path, [4, 1, 1])
    assert c.runs == (1, 4) and c.same_code and c.agrees and c.max_relative_difference == 0.0
    # the same pack with one number changed by 1e-3: the check names the run, design and column
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    i = int(np.flatnonzero((arrays["run"] == 4) & (arrays["design"] == "smc"))[0])
    arrays["rms_2"] = arrays["rms_2"].copy()
    arrays["rms_2"][i] *= 1.001
    bad = tmp_path / "changed.npz"
    np.savez(bad, **arrays)
    c = verify(bad, [4])
    assert not c.agrees and c.worst == {"run": 4, "design": "smc", "column": "rms_2"}
    assert c.max_relative_difference == pytest.approx(1e-3, rel=1e-2)
    with pytest.raises(ConfigError, match="run"):
        verify(path, [5])


def test_bad_packs_and_unfinished_stores_are_refused_naming_the_file(camp, tmp_path):
    spec, store, path = camp
    with pytest.raises(ConfigError, match=r"\.npz"):
        pack(store, tmp_path / "camp.parquet")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(ConfigError, match="junk.npz.*not a campaign pack"):
        CampaignPack(junk).spec()
    plain = tmp_path / "plain.npz"
    np.savez(plain, x=np.zeros(3))
    with pytest.raises(ConfigError, match="plain.npz.*not a campaign pack"):
        summary(plain)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "rms_1"}
    short = tmp_path / "short.npz"
    np.savez(short, **arrays)
    with pytest.raises(ConfigError, match="rms_1"):
        summary(short)
    # a store with a chunk missing cannot be packed, and nothing is written
    part = tmp_path / "part"
    run_campaign(spec, part, in_process=True, chunk_size=2)
    sorted((part / "chunks").iterdir())[0].unlink()
    with pytest.raises(ConfigError, match="3 of its 5 runs"):
        pack(part, tmp_path / "part.npz")
    assert not (tmp_path / "part.npz").exists()
    assert zipfile.is_zipfile(path)


def test_a_pack_is_read_without_pyarrow(camp):
    """summary and the report's campaign section read a pack with numpy alone (the core install)."""
    _, _, path = camp
    code = ("import sys; sys.modules['pyarrow'] = None; sys.modules['pyarrow.parquet'] = None\n"
            "from udesmc.studies.campaign import summary\n"
            f"s = summary({str(path)!r})\n"
            "print(s.runs_present, sorted(s.designs))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["5", "['smc',", "'smc-ude']"]


def test_cli_packs_and_reads_the_pack(camp, tmp_path):
    _, store, _ = camp
    out = tmp_path / "cli.npz"
    r = subprocess.run([sys.executable, "-m", "udesmc", "campaign", "pack", "--store", str(store), "--out", str(out),
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["runs"] == 5 and doc["designs"] == ["smc", "smc-ude"] and out.is_file()
    r = subprocess.run([sys.executable, "-m", "udesmc", "campaign", "summary", "--store", str(out), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["runs_present"] == 5
    r = subprocess.run([sys.executable, "-m", "udesmc", "campaign", "rerun", "--store", str(out), "--run", "3",
                        "--design", "smc", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["identical_to_store"] is True
    r = subprocess.run([sys.executable, "-m", "udesmc", "campaign", "pack", "--store", str(tmp_path / "none"), "--out",
                        str(tmp_path / "x.npz")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "campaign" in r.stderr
