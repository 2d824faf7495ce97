"""A campaign store trusts nothing it reads and has one writer: the writer's lock (a second writer in
another process refused naming the holder, simultaneous starts, a killed holder), chunks checked in full
(garbled, copied over another name, truncated, overlapping, every single flipped bit), the store read
as a Parquet dataset by pandas and Dask, the earlier layout, and bad options refused before anything
is created."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="install udesmc[campaign]")

import pyarrow.parquet as pq  # noqa: E402

from udesmc.errors import ConfigError  # noqa: E402
from udesmc.studies.campaign import (QUARANTINE_DIR, CampaignSpec, CampaignStore,  # noqa: E402
                                     CampaignStoreWarning, read_rows, rerun, run_campaign, summary)

DISPERSIONS = """duration = 0.3
[link_inertia]
distribution = "uniform"
low = 0.8
high = 1.2
[load_torque]
distribution = "normal"
relative = false
mean = 0.5
sigma = 0.4
"""
DESIGNS = ("smc", "smc-ude")
RUNS = 6


def _env():
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    """(spec, dispersion file, reference store of 3 chunks of 2 runs, its rows as text)."""
    d = tmp_path_factory.mktemp("camp")
    disp = d / "d.toml"
    disp.write_text(DISPERSIONS, encoding="utf-8")
    spec = CampaignSpec.create(disp, DESIGNS, seed=5, runs=RUNS)
    ref = d / "ref"
    run_campaign(spec, ref, in_process=True, chunk_size=2)
    return spec, disp, ref, _text(read_rows(ref))


def _text(table) -> str:
    return json.dumps(table.to_pylist())


def _copy(ref: Path, to: Path) -> Path:
    shutil.copytree(ref, to)
    return to


def _chunk(store: Path, lo: int, hi: int) -> Path:
    return store / "chunks" / f"runs-{lo:09d}-{hi:09d}.parquet"


def _raw_pairs(store: Path) -> list:
    """(run, design) of every row a plain Parquet read of the folder gives."""
    t = pq.read_table(store)
    return sorted(zip(t.column("run").to_pylist(), t.column("design").to_pylist()))


ALL_PAIRS = sorted((i, d) for i in range(RUNS) for d in DESIGNS)


def _bad_chunk_is_skipped_then_moved_aside_and_recomputed(camp, store: Path, lo: int, hi: int, reason: str, capsys):
    """Readers (summary, rerun, the CLI) skip the file with one warning and never fail; the writer moves it into
    _quarantine/ (with one warning) and computes its two runs again, to the reference rows."""
    from udesmc.cli import main

    spec, _, _, ref_rows = camp
    name = _chunk(store, lo, hi).name
    with pytest.warns(CampaignStoreWarning, match=re.escape(f"{name} ignored: {reason}")) as rec:
        s = summary(store)
    assert len(rec) == 1
    assert s.runs_present == RUNS - 2 and all(d.runs == RUNS - 2 for d in s.designs.values())
    with pytest.warns(CampaignStoreWarning):
        got = read_rows(store)
    assert list(zip(got.column("run").to_pylist(), got.column("design").to_pylist())) == \
        [(i, d) for i in range(RUNS) if not lo <= i < hi for d in DESIGNS]          # the others, each once
    capsys.readouterr()
    assert main(["campaign", "rerun", "--store", str(store), "--run", "0", "--design", "smc", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["identical_to_store"] is True
    # the command line gives the warning as one line of its own
    said = [line for line in cap.err.splitlines() if name in line]
    assert len(said) == 1 and said[0].startswith("udesmc: warning: ") and reason in said[0], cap.err
    with pytest.warns(CampaignStoreWarning, match=re.escape(f"{name} moved to {QUARANTINE_DIR}/{name}.bad: {reason}")):
        res = run_campaign(spec, store, in_process=True, chunk_size=2)
    assert res.resumed_runs == RUNS - 2 and res.computed_runs == 2
    assert (store / QUARANTINE_DIR / f"{name}.bad").is_file()          # kept, under a name no reader takes
    assert _text(read_rows(store)) == ref_rows
    assert _raw_pairs(store) == ALL_PAIRS                             # the folder read raw: every row once
    with warnings.catch_warnings():
        warnings.simplefilter("error", CampaignStoreWarning)            # nothing left to warn about
        assert summary(store).runs_present == RUNS


def test_a_garbled_chunk_is_skipped_by_readers_and_moved_aside_by_the_writer(camp, tmp_path, capsys):
    """Bytes in the data pages overwritten (the chunk's footer intact): what crashed summary, run, rerun and
    the report with "Deserializing page header failed" is one warning, and the report's section is computed."""
    from udesmc.report import ReportContext
    from udesmc.report.campaign import compute

    store = _copy(camp[2], tmp_path / "s")
    p = _chunk(store, 2, 4)
    data = bytearray(p.read_bytes())
    footer = int.from_bytes(data[-8:-4], "little")
    assert len(data) - 8 - footer > 200                                 # the garbled bytes are page bytes
    data[40:140] = bytes(100)
    p.write_bytes(bytes(data))
    with pytest.warns(CampaignStoreWarning, match="not readable Parquet"):
        res = compute(ReportContext(sections=("campaign",), campaign_store=str(store)))
    assert res.summary.runs_present == RUNS - 2
    _bad_chunk_is_skipped_then_moved_aside_and_recomputed(camp, store, 2, 4, "not readable Parquet", capsys)


def test_a_chunk_copied_over_another_name_is_not_counted_twice(camp, tmp_path, capsys):
    """runs-0-2 copied over runs-2-4: its rows are runs 0-1, not what its name says (today's "6 present" with
    runs 0-1 counted twice and 2-3 missing)."""
    store = _copy(camp[2], tmp_path / "s")
    shutil.copyfile(_chunk(store, 0, 2), _chunk(store, 2, 4))
    _bad_chunk_is_skipped_then_moved_aside_and_recomputed(camp, store, 2, 4, "row 0 is run 0 of 'smc', not run 2 of "
                                                          "'smc'", capsys)


def test_a_truncated_chunk_is_moved_aside_not_left_in_place(camp, tmp_path, capsys):
    store = _copy(camp[2], tmp_path / "s")
    p = _chunk(store, 4, 6)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    _bad_chunk_is_skipped_then_moved_aside_and_recomputed(camp, store, 4, 6, "not readable Parquet", capsys)


def test_a_valid_chunk_that_overlaps_another_is_not_read_twice(camp, tmp_path):
    """A chunk of the same campaign chunked otherwise (runs 0-3, from a store of chunks of 4) put beside runs-0-2
    and runs-2-4: it is the campaign's, but its runs are held already; readers skip it, the writer moves it aside."""
    spec, _, ref, ref_rows = camp
    other = tmp_path / "other"
    run_campaign(spec, other, in_process=True, chunk_size=4)
    store = _copy(ref, tmp_path / "s")
    shutil.copyfile(_chunk(other, 0, 4), _chunk(store, 0, 4))
    with pytest.warns(CampaignStoreWarning, match="runs-000000000-000000004.parquet ignored: holds runs another"):
        assert _text(read_rows(store)) == ref_rows
    with pytest.warns(CampaignStoreWarning, match="moved to"):
        assert run_campaign(spec, store, in_process=True).computed_runs == 0
    assert _raw_pairs(store) == ALL_PAIRS


def test_a_chunk_of_another_campaign_or_schema_is_refused(camp, tmp_path):
    """A chunk of another seed's campaign under a valid name, and a file that is not a chunk in the chunk folder."""
    spec, disp, ref, ref_rows = camp
    other = tmp_path / "other"
    run_campaign(CampaignSpec.create(disp, DESIGNS, seed=6, runs=RUNS), other, in_process=True, chunk_size=2)
    store = _copy(ref, tmp_path / "s")
    shutil.copyfile(_chunk(other, 2, 4), _chunk(store, 2, 4))
    (store / "chunks" / "notes.txt").write_text("not a chunk", encoding="utf-8")
    with pytest.warns(CampaignStoreWarning) as rec:
        assert summary(store).runs_present == RUNS - 2
    said = sorted(str(w.message) for w in rec)
    assert len(said) == 2 and "notes.txt ignored: not a chunk file's name" in said[0]
    assert "not marked with this campaign's spec key" in said[1]
    with pytest.warns(CampaignStoreWarning):
        run_campaign(spec, store, in_process=True)
    assert sorted(p.name for p in (store / QUARANTINE_DIR).iterdir()) == ["notes.txt.bad",
                                                                         _chunk(store, 2, 4).name + ".bad"]
    assert _text(read_rows(store)) == ref_rows and _raw_pairs(store) == ALL_PAIRS


def test_every_flipped_bit_is_caught_or_harmless(camp):
    """One bit flipped at each of 600 places spread over a chunk file (pages, page headers, footer, metadata):
    the chunk either fails its check or reads exactly as written; never other rows."""
    spec, _, ref, _ = camp
    good = _chunk(ref, 2, 4).read_bytes()
    want = pq.read_table(_chunk(ref, 2, 4))
    rows = _text(want)                                  # exact reprs, NaN equal to NaN
    work = ref.parent / "flip"
    (work / "chunks").mkdir(parents=True, exist_ok=True)
    target = work / "chunks" / _chunk(ref, 2, 4).name
    caught = harmless = 0
    for k, pos in enumerate(np.linspace(0, len(good) - 1, 600).astype(int)):
        data = bytearray(good)
        data[pos] ^= 1 << (k % 8)
        target.write_bytes(bytes(data))
        res = CampaignStore(work)._check(target, spec, want.schema)
        if isinstance(res, str):
            caught += 1
        else:
            assert _text(res[2]) == rows, f"byte {pos}: a flipped bit changed the rows and passed"
            harmless += 1
    assert caught + harmless == 600 and caught > 300          # most of the file is checked content
    print(f"flipped bits: {caught} caught, {harmless} harmless (statistics, timings)")


# -- one writer --------------------------------------------------------------------------------
HOLDER = """
import sys, time
from udesmc.studies.campaign import CampaignSpec, CampaignStore
import json
spec = CampaignSpec.from_dict(json.load(open(sys.argv[1])))
with CampaignStore(sys.argv[2]).open(spec):
    print("locked", flush=True)
    time.sleep(600)
"""


def _spec_file(spec, where: Path) -> Path:
    p = where / "spec.json"
    p.write_text(json.dumps(spec.to_dict()), encoding="utf-8")
    return p


def test_a_second_writer_is_refused_in_one_line_naming_the_holder_and_kill_9_leaves_no_stale_lock(camp, tmp_path):
    """A process holds the store; `udesmc campaign run` into it exits 2 with one line naming the holder's pid,
    host and start time, and changes nothing; after the holder is killed with SIGKILL the store opens (the lock is
    never waited for)."""
    spec, disp, ref, _ = camp
    store = _copy(ref, tmp_path / "s")
    before = sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*") if p.name != "_writer.lock")
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(_spec_file(spec, tmp_path)), str(store)],
                              env=_env(), stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        cli = subprocess.run([sys.executable, "-m", "udesmc", "campaign", "run", "--dispersions", str(disp),
                              "--design", *DESIGNS, "--runs", str(RUNS), "--seed", "5", "--store", str(store),
                              "--no-progress"], env=_env(), capture_output=True, text=True, timeout=120)
        assert cli.returncode == 2 and cli.stdout == ""
        assert cli.stderr.count("\n") == 1 and "Traceback" not in cli.stderr
        assert f"another campaign run writes this store (pid {holder.pid} on host {socket.gethostname()} since 20" \
               in cli.stderr
        with pytest.raises(ConfigError, match=f"pid {holder.pid} "):        # in this process too
            CampaignStore(store).open(spec)
        assert summary(store).runs_present == RUNS                     # readers take no lock
    finally:
        os.killpg(holder.pid, signal.SIGKILL)
        holder.wait(timeout=30)
    # the lock is taken without waiting (LOCK_NB): opening at all shows the killed holder's lock is gone
    with CampaignStore(store).open(spec) as st:
        assert st.done(spec).all()
    after = sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*") if p.name != "_writer.lock")
    assert after == before


RACER = """
import json, os, sys, time
from udesmc.errors import ConfigError
from udesmc.studies.campaign import CampaignSpec, run_campaign
spec = CampaignSpec.from_dict(json.load(open(sys.argv[1])))
go = sys.argv[3]
open(go + "." + str(os.getpid()), "w").close()
while not os.path.exists(go):
    time.sleep(0.001)
first = []
def hold(done, total):          # the one that gets the store keeps it for a moment: the others meet it
    if not first:
        first.append(1)
        time.sleep(2.0)
try:
    run_campaign(spec, sys.argv[2], in_process=True, chunk_size=2, progress=hold)
    print("ok")
except ConfigError as exc:
    print("refused: " + str(exc))
"""


def test_simultaneous_starts_one_writes_and_the_others_are_refused_for_the_lock(camp, tmp_path):
    """Eight processes start the same new campaign at one moment (a file they all wait for): one writes it, the
    others are refused because it holds the lock (not "folder exists, is not empty and holds no campaign",
    2 of 8 before), and the folder read raw holds every row once."""
    spec, _, _, ref_rows = camp
    store, go, n = tmp_path / "store", tmp_path / "go", 8
    specf = _spec_file(spec, tmp_path)
    procs = [subprocess.Popen([sys.executable, "-c", RACER, str(specf), str(store), str(go)], env=_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(n)]
    try:
        deadline = time.monotonic() + 300
        while len(list(tmp_path.glob("go.*"))) < n:
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs)
            time.sleep(0.05)
        go.touch()
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    said = [o.strip() for o, _ in outs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    ok = [s for s in said if s == "ok"]
    refused = [s for s in said if s.startswith("refused: ") and "another campaign run writes this store (pid " in s]
    assert len(ok) >= 1 and len(refused) >= 1 and len(ok) + len(refused) == n, said
    assert _text(read_rows(store)) == ref_rows and _raw_pairs(store) == ALL_PAIRS


def test_a_folder_that_holds_something_else_gets_nothing_written(camp, tmp_path):
    spec = camp[0]
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("x", encoding="utf-8")
    with pytest.raises(ConfigError, match="folder exists, is not empty and holds no campaign"):
        run_campaign(spec, other, in_process=True)
    assert [p.name for p in other.iterdir()] == ["thesis.tex"]        # not even a lock file


# -- the store as a dataset --------------------------------------------------------------------
def test_pandas_and_dask_read_the_store_as_it_is(camp):
    """The README's one-line reads: the same rows as udesmc's reader, in the same order."""
    pd = pytest.importorskip("pandas")
    spec, _, ref, _ = camp
    want = read_rows(ref).to_pandas()
    got = pd.read_parquet(ref)
    pd.testing.assert_frame_equal(got.reset_index(drop=True), want, check_dtype=False)
    assert len(got) == RUNS * len(DESIGNS) and list(got.columns) == list(want.columns)
    dd = pytest.importorskip("dask.dataframe")
    viadask = dd.read_parquet(ref).compute()
    pd.testing.assert_frame_equal(viadask.reset_index(drop=True), want, check_dtype=False)


def test_a_store_of_the_earlier_layout_reads_and_a_writer_converts_it(camp, tmp_path):
    """Spec in campaign.json (before the store was a dataset): summary and rerun read it as it is; running the
    campaign again renames the spec to _campaign.json, computes nothing, and the folder becomes a dataset."""
    spec, _, ref, ref_rows = camp
    store = _copy(ref, tmp_path / "old")
    (store / "_campaign.json").rename(store / "campaign.json")
    (store / "_writer.lock").unlink()
    with pytest.raises(Exception, match="campaign.json"):
        pq.read_table(store)                                # what a raw read of the earlier layout met
    assert summary(store).runs_present == RUNS and _text(read_rows(store)) == ref_rows
    res = run_campaign(spec, store, in_process=True)
    assert res.computed_runs == 0 and res.resumed_runs == RUNS
    assert (store / "_campaign.json").is_file() and not (store / "campaign.json").exists()
    assert _raw_pairs(store) == ALL_PAIRS


# -- options refused before anything is created ------------------------------------------------
@pytest.mark.parametrize("option,value", [("--workers", "0"), ("--workers", "-2"), ("--chunk-size", "0")])
def test_a_bad_worker_count_or_chunk_size_is_refused_before_the_store_is_created(camp, tmp_path, capsys,
                                                                                option, value):
    from udesmc.cli import main

    store = tmp_path / "new"
    code = main(["campaign", "run", "--dispersions", str(camp[1]), "--design", *DESIGNS, "--runs", "2", "--seed", "1",
                 "--store", str(store), "--no-progress", option, value])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and f"{option[2:].replace('-', '_')} = {int(value)}: must be" in err
    assert not store.exists()


# -- a store another user can write ------------------------------------------------------------
@pytest.mark.parametrize("where", [".", "chunks", "_campaign.json"])
def test_a_store_another_user_can_write_is_refused_naming_the_path_and_the_permission(camp, tmp_path, capsys, where):
    """Every user may write the folder, its chunk folder or its spec: readers and the writer refuse it in one line
    (such a user could plant rows that pass every check); taken back, the store reads again."""
    from udesmc.cli import main

    spec, _, ref, _ = camp
    store = _copy(ref, tmp_path / "s")
    target = store / where
    mode = target.stat().st_mode & 0o777
    target.chmod(mode | 0o002)
    try:
        with pytest.raises(ConfigError, match=re.escape(f"{target}: permissions: writable by every user (mode 0")):
            summary(store)
        with pytest.raises(ConfigError, match="another user could change the campaign's rows"):
            run_campaign(spec, store, in_process=True)
        assert main(["campaign", "summary", "--store", str(store)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "chmod go-w" in err
    finally:
        target.chmod(mode)
    assert summary(store).runs_present == RUNS


@pytest.mark.skipif(os.geteuid() != 0, reason="giving a folder to another user needs root")
def test_a_store_owned_by_another_user_is_refused(camp, tmp_path):
    spec, _, ref, _ = camp
    store = _copy(ref, tmp_path / "s")
    os.chown(store / "chunks", 65534, -1)
    with pytest.raises(ConfigError, match=re.escape(f"{store / 'chunks'}: permissions: owned by another user")):
        summary(store)


def test_others_can_write_judges_the_group_by_its_other_members(tmp_path):
    """g+w is another user's write access only when the group holds another user (a group of one is private)."""
    import grp
    import pwd

    from udesmc.util import others_can_write

    me = pwd.getpwuid(os.geteuid()).pw_name
    d = tmp_path / "d"
    d.mkdir()
    d.chmod(0o770)
    own = grp.getgrgid(d.stat().st_gid)
    members = set(own.gr_mem) | {p.pw_name for p in pwd.getpwall() if p.pw_gid == own.gr_gid}
    said = others_can_write(d)
    if members - {me}:
        assert said.startswith(f"writable by its group {own.gr_name}, which holds other users")
    else:
        assert said is None
    d.chmod(0o750)
    assert others_can_write(d) is None


# -- hostile values and a hostile umask --------------------------------------------------------
def test_runs_and_seeds_beyond_the_limits_are_refused_before_any_draw(camp, tmp_path):
    """10^12 runs were drawn and checked one by one before anything started (hours, no output); a seed beyond 64
    bits ended in an OverflowError traceback from the seed column after the store was created."""
    import time

    from udesmc.studies.campaign.spec import MAX_RUNS, MAX_SEED

    spec, disp, _, _ = camp
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=re.escape(f"runs = 1000000000000: must be an integer in [1, {MAX_RUNS:,}]")):
        CampaignSpec.create(disp, DESIGNS, seed=1, runs=10**12)
    assert time.perf_counter() - t0 < 5
    with pytest.raises(ConfigError, match=r"seed = 1180591620717411303424: must be an integer in \[0, 2\*\*63 - 1\]"):
        CampaignSpec.create(disp, DESIGNS, seed=2**70, runs=2)
    CampaignSpec.create(disp, DESIGNS, seed=MAX_SEED, runs=1)
    for key, value in (("runs", MAX_RUNS + 1), ("seed", MAX_SEED + 1)):
        with pytest.raises(ConfigError, match=f"{key} = {value}"):
            CampaignSpec.from_dict(dict(spec.to_dict(), **{key: value}), "s.json")


@pytest.mark.parametrize("address, why", [("not a url", "expected a scheduler address tcp://HOST:PORT"),
                                          ("tcp://127.0.0.1:1", "cannot connect: nothing answers at 127.0.0.1:1")])
def test_a_bad_scheduler_address_is_one_line_before_the_store_is_created(camp, tmp_path, capsys, address, why):
    """'not a url' was a ValueError traceback from Dask's client, and both left a new store behind."""
    from udesmc.cli import main

    store = tmp_path / "new"
    code = main(["campaign", "run", "--dispersions", str(camp[1]), "--design", *DESIGNS, "--runs", "2", "--seed", "1",
                 "--store", str(store), "--no-progress", "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and why in err and "Traceback" not in err
    assert not store.exists()


def test_a_store_made_under_umask_000_is_its_writers_alone_and_opens_again(camp, tmp_path):
    """Under umask 000 the writer made a store every user could write, and refused it at once (it said to take
    their write access away); now what it creates only its owner may write (every user may still read)."""
    import stat

    spec, _, _, ref_rows = camp
    store = tmp_path / "s"
    old = os.umask(0)
    try:
        run_campaign(spec, store, in_process=True, chunk_size=3)
        res = run_campaign(spec, store, in_process=True)
    finally:
        os.umask(old)
    assert res.resumed_runs == RUNS and _text(read_rows(store)) == ref_rows
    made = [store, store / "chunks", store / "_campaign.json", store / "_writer.lock", *(store / "chunks").iterdir()]
    assert len(made) == 6 and all(stat.S_IMODE(p.stat().st_mode) & 0o022 == 0 for p in made)
    assert all(stat.S_IMODE(p.stat().st_mode) & 0o044 == 0o044 for p in made)


# -- a numerically singular design in a campaign ----------------------------------------------
def test_a_singular_design_is_a_diverged_row_the_same_in_any_chunk(camp, tmp_path):
    """tf = 1e-300 (the mass matrix fails non-finite): every run of it is a diverged row, the campaign finishes,
    and each row is the one it gives alone. In a batch the loop stopped recording at the first plant that left the
    bounds, so the next ones kept a zero state at their last sample (finite Table 5 ratios instead of NaN), and
    their message named the batch's 'singular#2'; a campaign's rows depended on its chunk size."""
    _, disp, _, _ = camp
    text = (Path(__file__).resolve().parents[1] / "udesmc" / "data" / "paper_designs.toml").read_text()
    body = text[text.index("[designs.paper-smc-ude]"):].replace("paper-smc-ude", "singular")
    design = tmp_path / "singular.toml"
    design.write_text(body.replace("tf = 0.05", "tf = 1e-300"))
    spec = CampaignSpec.create(disp, ("smc", str(design)), seed=3, runs=4)
    texts = []
    for size in (1, 4):
        run_campaign(spec, tmp_path / f"s{size}", in_process=True, chunk_size=size)
        rows = read_rows(tmp_path / f"s{size}").to_pylist()
        texts.append(json.dumps(rows))
        bad = [r for r in rows if r["design"] == "singular"]
        assert len(bad) == 4 and all(r["diverged"] and np.isnan(r["ratio_percent_1"]) for r in bad)
        assert all(r["message"].startswith("controller 'singular': ") and "non-finite" in r["message"] for r in bad)
        assert not any(r["diverged"] for r in rows if r["design"] == "smc")
    assert texts[0] == texts[1]


def test_the_writer_removes_its_partial_files_when_it_ends_however_it_ends(camp, tmp_path):
    """A temporary chunk file left where an interrupt came between its creation and the write's own clean-up (once
    in some 50 Ctrl-C tests) is removed when the writer ends, normally or by an exception, before its lock goes;
    the store's chunks are untouched."""
    spec, _, ref, text = camp
    store = _copy(ref, tmp_path / "s")
    for ending in (None, KeyboardInterrupt):
        partial = store / "chunks" / ".runs-000000000-000000002.parquet.x1y2.tmp"
        partial.write_bytes(b"PAR1 half a chunk")
        with pytest.raises(KeyboardInterrupt) if ending else contextlib.nullcontext():
            with CampaignStore(store).open(spec):
                partial.write_bytes(b"PAR1 half a chunk")   # written while the writer runs (open removed the first)
                if ending:
                    raise ending
        assert not partial.exists()
        assert sorted(p.name for p in (store / "chunks").iterdir()) == sorted(p.name for p in (ref / "chunks").iterdir())
    assert _text(read_rows(store)) == text
