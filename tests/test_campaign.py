"""Campaigns: determinism over workers and chunking, a row equal to a single engine run, resume,
a killed worker and SIGINT with real Dask processes on 127.0.0.1."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed", reason="install udesmc[campaign]")
pytest.importorskip("pyarrow", reason="install udesmc[campaign]")

from udesmc.config import load_gains, load_scenario  # noqa: E402
from udesmc.config.robot import parse_robot  # noqa: E402
from udesmc.errors import ConfigError  # noqa: E402
from udesmc.studies.campaign import (CampaignSpec, CampaignStore, read_rows, rerun, run_campaign,  # noqa: E402
                                     run_row, summary)

DISPERSIONS = """
name = "short test"
duration = {duration}
[link_mass]
distribution = "uniform"
low = 0.7
high = 1.3
[link_inertia]
distribution = "truncated_normal"
mean = 1.0
sigma = 0.2
low = 0.6
high = 1.4
per = "arm"
[base_mass]
distribution = "log_uniform"
low = 0.5
high = 2.0
[load_torque]
distribution = "normal"
relative = false
mean = 0.5
sigma = 0.5
per = "joint"
[perturbation_amplitude]
distribution = "uniform"
low = 0.0
high = 3.0
per = "shared"
[torque_limit]
distribution = "uniform"
relative = false
low = 4.0
high = 10.0
"""

DESIGNS = ("smc", "smc-ude")


def _spec(tmp_path_factory, duration, seed, runs):
    d = tmp_path_factory.mktemp("disp")
    path = d / "short.toml"
    path.write_text(DISPERSIONS.format(duration=duration), encoding="utf-8")
    return CampaignSpec.create(path, DESIGNS, seed=seed, runs=runs), path


def _rows(store) -> str:
    """The rows as text (exact float reprs; NaN compares equal to NaN)."""
    return json.dumps(read_rows(store).to_pylist())


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    spec, path = _spec(tmp_path_factory, 0.5, 7, 6)
    store = tmp_path_factory.mktemp("ref") / "store"
    res = run_campaign(spec, store, in_process=True, chunk_size=4)
    assert res.computed_runs == 6 and res.chunks == 2 and res.workers == 0
    return spec, path, store


def test_rows_are_one_per_run_and_design(short):
    spec, _, store = short
    t = read_rows(store)
    assert t.num_rows == 6 * 2
    assert list(zip(t.column("run").to_pylist(), t.column("design").to_pylist())) == \
        [(i, d) for i in range(6) for d in DESIGNS]
    assert set(t.column("seed").to_pylist()) == {7}
    assert len(set(t.column("torque_limit").to_pylist())) == 6          # a fresh draw per run ...
    tl = np.array(t.column("torque_limit").to_pylist()).reshape(6, 2)
    assert np.all(tl[:, 0] == tl[:, 1])                                  # ... shared by the designs


def test_same_rows_with_one_and_two_workers_and_other_chunk_sizes(short, tmp_path):
    """Two local worker processes (chunks of 1), then one (chunks of 3): the in-process rows, bit for bit."""
    import pyarrow.parquet as pq
    from distributed import Client

    from udesmc.studies.campaign import local_cluster

    spec, _, ref = short
    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        two = run_campaign(spec, tmp_path / "two", client, chunk_size=1)
        assert two.workers == 2 and two.chunks == 6
        pids = {pq.read_metadata(p).metadata[b"udesmc.pid"] for p in (tmp_path / "two" / "chunks").iterdir()}
        assert len(pids) == 2                                             # both workers computed chunks
        cluster.scale(1)
        deadline = time.monotonic() + 30
        while len(client.scheduler_info()["workers"]) != 1:
            assert time.monotonic() < deadline, "the cluster did not scale down"
            time.sleep(0.1)
        one = run_campaign(spec, tmp_path / "one", client, chunk_size=3)
        assert one.workers == 1 and one.chunks == 2
    finally:
        client.close()
        cluster.close()
    assert _rows(tmp_path / "two") == _rows(ref)
    assert _rows(tmp_path / "one") == _rows(ref)


def _robot_toml(row, structure=(3, 3)) -> str:
    """The drawn true plant as a robot file, from the row's columns alone."""
    out = ['name = "drawn"', "[base]", f"mass = {row['base_mass']!r}", f"inertia = {row['base_inertia']!r}"]
    j = 0
    for a, n in enumerate(structure):
        out += ["[[arms]]", f"mount = [{0.5 if a == 0 else -0.5}, 0.0]", f"mount_angle = {0.0 if a == 0 else np.pi!r}"]
        for _ in range(n):
            j += 1
            out += ["[[arms.links]]"] + [f"{k} = {row[f'link_{k}_{j}']!r}" for k in ("mass", "length", "com", "inertia")]
    return "\n".join(out) + "\n"


def test_a_row_equals_a_single_engine_run_of_its_drawn_configuration(short):
    """Rebuild run 4 from its row (a robot file and a scenario file written from the columns), run it with
    the paper study's route through the engine and compare the Table 5 metrics (relative 1e-13)."""
    import tomllib

    from udesmc.config.scenario import parse_scenario
    from udesmc.model import load
    from udesmc.sim.scenario import prepare
    from udesmc.studies.paper import paper_study

    spec, _, store = short
    rows = [r for r in read_rows(store).to_pylist() if r["run"] == 4]
    nominal = load()
    drawn = nominal.with_params(parse_robot(tomllib.loads(_robot_toml(rows[0])), "<drawn>"))
    text = Path(load_scenario().source).read_text(encoding="utf-8")
    K = 6
    text = text.replace("duration = 16.0", "duration = 0.5")
    text = text.replace("saturation = 10.0", f"saturation = {rows[0]['torque_limit']!r}")
    text = text.replace("load_torque = 0.5", "load_torque = [" + ", ".join(repr(rows[0][f"load_torque_{j + 1}"])
                                                                          for j in range(K)) + "]")
    text = text.replace("amplitude = [0.03, 0.01, 0.003, 0.03, 0.01, 0.003]", "amplitude = [" + ", ".join(
        repr(rows[0][f"perturbation_amplitude_{j + 1}"]) for j in range(K)) + "]")
    scenario = parse_scenario(tomllib.loads(text), "<drawn scenario>")
    assert scenario.actuator.saturation == rows[0]["torque_limit"]
    setup = dataclasses.replace(prepare(scenario, nominal), true_robot=drawn)
    study = paper_study(setup, load_gains(), DESIGNS)
    s = study.summary()
    for row in rows:
        m = s[row["design"]]
        for stem in ("ratio_percent", "rms", "saturation_fraction"):
            np.testing.assert_allclose([row[f"{stem}_{j + 1}"] for j in range(K)], m[stem], rtol=1e-13, atol=0)
        np.testing.assert_allclose(row["base_attitude_max"], m["base_attitude_max"], rtol=1e-13)
        assert row["diverged"] == (m["diverged"] is not None)


def test_rerun_reproduces_the_row_exactly_and_returns_the_trajectory(short):
    spec, _, store = short
    study = rerun(store, 2, "smc-ude")
    r = study["smc-ude"]
    assert r.x.shape == (501, 18) and r.d_hat.shape == (500, 6)
    stored = [x for x in read_rows(store).to_pylist() if x["run"] == 2 and x["design"] == "smc-ude"][0]
    assert all(stored[k] == v or (v != v and stored[k] != stored[k]) for k, v in run_row(r, r.setup).items())
    with pytest.raises(ConfigError, match="must be an integer in"):
        rerun(store, 6, "smc")
    with pytest.raises(ConfigError, match="the campaign ran smc, smc-ude"):
        rerun(store, 0, "pd-ude")


def test_resume_computes_nothing_twice_and_moves_partial_files_aside(short, tmp_path):
    from udesmc.studies.campaign import CampaignStoreWarning

    spec, _, ref = short
    store = tmp_path / "s"
    run_campaign(spec, store, in_process=True, chunk_size=2)
    chunks = sorted((store / "chunks").iterdir())
    chunks[1].unlink()                                                       # runs 2-3 lost
    chunks[2].write_bytes(chunks[2].read_bytes()[:100])                      # runs 4-5 half written
    (store / "chunks" / ".runs-000000000-000000002.parquet.x.tmp").write_bytes(b"partial")
    seen = []
    with pytest.warns(CampaignStoreWarning, match="runs-000000004-000000006.parquet moved to _quarantine/"):
        res = run_campaign(spec, store, in_process=True, chunk_size=5, progress=lambda d, n: seen.append((d, n)))
    assert res.resumed_runs == 2 and res.computed_runs == 4
    assert [p.name for p in (store / "_quarantine").iterdir()] == ["runs-000000004-000000006.parquet.bad"]
    assert not list((store / "chunks").glob(".*"))                           # the killed writer's file removed
    assert seen == [(2, 6), (6, 6)]                                          # runs 2-5: one new chunk
    assert sorted(CampaignStore(store).chunks(spec)) == [(0, 2), (2, 6)]
    assert _rows(store) == _rows(ref)
    again = run_campaign(spec, store, in_process=True)
    assert again.computed_runs == 0 and again.resumed_runs == 6


def test_a_campaign_grows_with_more_runs_and_does_not_shrink(short, tmp_path_factory, tmp_path):
    """Resumed with more runs, only the new runs are computed and the rows equal a campaign run at that size
    from the start; fewer runs than the store holds are refused, naming both counts."""
    spec, path, ref = short
    store = tmp_path / "grow"
    small = CampaignSpec.create(path, DESIGNS, seed=7, runs=4)
    run_campaign(small, store, in_process=True, chunk_size=3)
    res = run_campaign(spec, store, in_process=True, chunk_size=3)
    assert res.resumed_runs == 4 and res.computed_runs == 2 and res.runs == 6
    assert _rows(store) == _rows(ref)
    assert CampaignStore(store).spec().runs == 6
    with pytest.raises(ConfigError, match=r"runs = 4 \(the store has 6; a campaign can grow, not shrink\)"):
        run_campaign(small, store, in_process=True)


def test_a_different_spec_is_refused_naming_what_differs(short, tmp_path_factory):
    spec, path, store = short
    other = CampaignSpec.create(path, ("smc",), seed=8, runs=6)
    with pytest.raises(ConfigError) as info:
        run_campaign(other, store, in_process=True)
    msg = str(info.value)
    assert "designs = smc (the store has smc,smc-ude)" in msg and "seed = 8 (the store has 7)" in msg
    text = path.read_text().replace("high = 10.0", "high = 9.0")
    p2 = tmp_path_factory.mktemp("d2") / "other.toml"
    p2.write_text(text)
    with pytest.raises(ConfigError, match="the dispersions file's content"):
        run_campaign(CampaignSpec.create(p2, DESIGNS, seed=7, runs=6), store, in_process=True)


def test_summary_rates_quantiles_worst_runs_and_drivers(short):
    """Rates recounted from the rows; the drivers are Spearman's rho recomputed by hand (ranks, Pearson)."""
    from scipy.stats import rankdata

    spec, _, store = short
    rows = read_rows(store).to_pylist()
    s = summary(store, accuracy_percent=60.0, base_attitude_limit=0.2, saturation_limit=0.9)
    assert s.runs_present == 6 and set(s.designs) == set(DESIGNS)
    for name in DESIGNS:
        mine = [r for r in rows if r["design"] == name]
        worst = np.array([np.inf if r["diverged"] else max(r[f"ratio_percent_{j}"] for j in range(1, 7)) for r in mine])
        ok = np.array([r["stable"] and r["base_attitude_max"] <= 0.2
                       and all(r[f"saturation_fraction_{j}"] <= 0.9 for j in range(1, 7)) for r in mine])
        smooth = np.array([r["smooth"] for r in mine])
        d = s.designs[name]
        assert d.verdict_rule and d.stable == pytest.approx(np.mean([r["stable"] for r in mine]))
        assert d.inside_bounds == pytest.approx(np.mean([not r["diverged"] for r in mine]))
        assert d.within_bounds == pytest.approx(ok.mean())
        assert d.success == pytest.approx((ok & smooth & (worst <= 60)).mean())
        assert d.worst[0]["worst_ratio_percent"] == worst.max()
        q = d.quantiles["ratio_percent"]
        np.testing.assert_allclose(q["joint_3"][3], np.median([r["ratio_percent_3"] for r in mine if not r["diverged"]]))
        top = d.drivers[0]
        x = np.array([r[top["input"]] for r in mine])
        rx, ry = rankdata(x), rankdata(worst)
        np.testing.assert_allclose(top["rho"], np.corrcoef(rx, ry)[0, 1], rtol=1e-12)
        assert abs(top["rho"]) >= max(abs(v["rho"]) for v in d.drivers)
        assert "torque_limit" in {v["input"] for v in d.drivers} and "sample_time" not in {v["input"] for v in d.drivers}
    out = s.plot()
    assert len([a for a in out.axes if a.get_visible()]) == 6 and out.axes[0].get_xlabel().startswith("joint 1")
    json.dumps(s.to_dict())


# -- real processes on 127.0.0.1 -----------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")


def _kill(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=10)


@pytest.fixture(scope="module")
def dask_cluster():
    """A `dask scheduler` and two `dask worker` processes (no nanny) on 127.0.0.1; killed afterwards."""
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    procs = {}
    try:
        procs["scheduler"] = subprocess.Popen(
            [str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        for name in ("w1", "w2"):
            procs[name] = subprocess.Popen(
                [str(bindir / "dask"), "worker", addr, "--nthreads", "1", "--no-nanny", "--name", name,
                 "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60"],
                env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        client = Client(addr, timeout=60)
        try:
            client.wait_for_workers(2, timeout=60)
        finally:
            client.close()
        yield addr, procs
    finally:
        for p in procs.values():
            _kill(p)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("cluster", ["scheduler", "local"])
def test_sigint_leaves_a_store_that_resumes_to_the_uninterrupted_rows(cluster, request, tmp_path_factory, tmp_path):
    """Interrupted after its first chunk: with a scheduler, SIGINT to the command; with its own local cluster of two
    workers, SIGINT to the whole process group, as Ctrl-C in a terminal sends it (the workers get it too): one line
    on stderr, no worker traceback, no process of the group left, and the store resumes to the uninterrupted rows."""
    runs = 60          # enough one-run chunks that the interrupt lands mid-campaign on a fast, idle machine too
    spec, path = _spec(tmp_path_factory, 1.0, 21, runs)       # (10 runs were all done before SIGINT, once in ~20)
    ref = tmp_path / "ref"
    run_campaign(spec, ref, in_process=True)
    store = tmp_path / "s"
    where = ["--scheduler", request.getfixturevalue("dask_cluster")[0]] if cluster == "scheduler" else ["--workers", "2"]
    cmd = [sys.executable, "-m", "udesmc", "campaign", "run", "--dispersions", str(path), "--design", *DESIGNS,
           "--runs", str(runs), "--seed", "21", "--store", str(store), *where, "--chunk-size", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        while not (store / "chunks").is_dir() or not any(p.suffix == ".parquet" for p in (store / "chunks").iterdir()):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else "slow"
            time.sleep(0.02)
        if cluster == "local":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        deadline = time.monotonic() + 60
        while _group_alive(proc.pid) and time.monotonic() < deadline:      # the workers end with it
            time.sleep(0.1)
        left = _group_alive(proc.pid)
    finally:
        _kill(proc)
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and err == "udesmc: interrupted\n" and not left
    st = CampaignStore(store)
    files = list((store / "chunks").iterdir())
    assert all(p.suffix == ".parquet" for p in files) and len(st.chunks(spec)) == len(files), \
        sorted(p.name for p in files)                                                          # no partial file
    assert 1 <= len(files) < runs, "the campaign finished before the interrupt: nothing was tested"
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{runs - len(files)} computed, {len(files)} resumed" in done.stdout
    assert _rows(store) == _rows(ref)


def test_a_killed_worker_costs_no_row(dask_cluster, tmp_path_factory, tmp_path):
    """Kill the worker that holds tasks (SIGKILL) after the first chunk arrives: every row is present once and
    equals the in-process rows."""
    from distributed import Client

    addr, procs = dask_cluster
    spec, _ = _spec(tmp_path_factory, 1.0, 33, 12)
    client = Client(addr, timeout=30)
    killed = {}

    def progress(done, total):
        if done == 0 or killed:
            return
        busy = {a: len(k) for a, k in client.processing().items() if k}
        if not busy:
            return
        victim = max(busy, key=busy.get)
        name = client.scheduler_info()["workers"][victim]["name"]
        killed.update(name=name, tasks=busy[victim])
        os.killpg(procs[name].pid, signal.SIGKILL)

    try:
        res = run_campaign(spec, tmp_path / "s", client, chunk_size=1, progress=progress)
        alive = len(client.scheduler_info()["workers"])
    finally:
        client.close()
    assert killed and killed["tasks"] >= 1 and procs[killed["name"]].wait(timeout=10) == -signal.SIGKILL
    assert alive == 1 and res.computed_runs == 12 and res.chunks == 12
    t = read_rows(tmp_path / "s")
    pairs = list(zip(t.column("run").to_pylist(), t.column("design").to_pylist()))
    assert pairs == [(i, d) for i in range(12) for d in DESIGNS]                 # every row, once
    ref = tmp_path / "ref"
    run_campaign(spec, ref, in_process=True)
    assert _rows(tmp_path / "s") == _rows(ref)


def test_cli_summary_and_rerun_print_one_json_document(short, tmp_path, capsys):
    from udesmc.cli import main

    _, _, store = short
    assert main(["campaign", "summary", "--store", str(store), "--json", "--plot", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["runs_present"] == 6 and set(doc["designs"]) == set(DESIGNS)
    assert doc["figures"] == ["campaign_cdf.png"] and (tmp_path / "campaign_cdf.png").stat().st_size > 0
    assert main(["campaign", "rerun", "--store", str(store), "--run", "1", "--design", "smc", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["identical_to_store"] is True and doc["metrics"]["t_end"] == 0.5
    assert main(["campaign", "summary", "--store", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no campaign in this folder" in err


def test_design_files_run_in_a_campaign_as_simulate_runs_them(tmp_path):
    """A campaign over the paper's SMC + UDE and a design file with torque allocation (the report's sound
    design): the file's design runs with its own nominal model, estimator feed and the run's torque limit,
    and its row equals the engine's run of the drawn configuration built as udesmc simulate --design builds
    it; the store refuses the same campaign with another design file."""
    import dataclasses as dc
    from pathlib import Path

    from udesmc.config.design import design_to_toml, load_designs
    from udesmc.sim.design import build_controller, design_setup
    from udesmc.sim.engine import run
    from udesmc.studies.campaign import _context

    sound = Path(__file__).resolve().parents[1] / "reports" / "designs" / "sound-coupled-h0.toml"
    d = load_designs(sound)[0]
    assert d.structure.torque == "allocate"
    disp = tmp_path / "d.toml"
    disp.write_text('duration = 0.4\n[torque_limit]\ndistribution = "uniform"\nlow = 0.8\nhigh = 1.2\n',
                    encoding="utf-8")
    spec = CampaignSpec.create(disp, ("smc-ude", str(sound)), seed=2, runs=3)
    assert spec.designs == ("smc-ude", d.name) and spec.design_file
    run_campaign(spec, tmp_path / "store", in_process=True)
    rows = [r for r in read_rows(tmp_path / "store").to_pylist() if r["design"] == d.name]
    assert len(rows) == 3
    ctx = _context(spec)
    for i in (0, 2):
        draw = ctx.cfg.draw(i)
        setup = ctx.run_setup(draw)
        st = design_setup(d, setup)
        alone = run(st, [build_controller(d, st)], keep_going=True, estimator_torque=d.structure.estimator_torque,
                    anti_windup=d.structure.anti_windup)[d.name]
        assert alone.setup.saturation == draw.scenario.actuator.saturation
        np.testing.assert_allclose([rows[i][f"ratio_percent_{j + 1}"] for j in range(6)],
                                   alone.metrics.ratio_percent, rtol=1e-13)
    other = tmp_path / "other.toml"
    other.write_text(design_to_toml([dc.replace(d, lam=tuple(2.0 * x for x in d.lam))]), encoding="utf-8")
    with pytest.raises(ConfigError, match="the design files' content"):
        run_campaign(CampaignSpec.create(disp, ("smc-ude", str(other)), seed=2, runs=3), tmp_path / "store",
                     in_process=True)


def test_an_unreachable_scheduler_is_refused_at_once_naming_the_option(tmp_path, monkeypatch):
    """Nothing listens at the address: a ConfigError naming the option and the address, before a Dask client is
    made (Dask's client alone would retry for 30 s; analysis/benchmark_campaign.py times the refusal)."""
    import socket

    import distributed

    from udesmc.errors import ConfigError
    from udesmc.studies.campaign import dask_client

    def no_client(*args, **kwargs):
        raise AssertionError("a Dask client was made for an address nothing answers at")

    monkeypatch.setattr(distributed, "Client", no_client)
    with socket.socket() as s:                         # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ConfigError, match=rf"--scheduler.*tcp://127.0.0.1:{port}.*cannot connect"):
        with dask_client(f"tcp://127.0.0.1:{port}", option="--scheduler"):
            pass


def test_row_verdicts_are_the_one_rule_of_simulate(short):
    """Each row's stable / smooth is what udesmc.sim.verdict.judge (simulate's verdict) says of the run reproduced."""
    from udesmc.sim.verdict import judge
    from udesmc.studies.campaign import rerun

    _, _, store = short
    rows = read_rows(store).to_pylist()
    for r in rows[:4]:
        result = next(iter(rerun(store, r["run"], r["design"]).results.values()))
        v = judge(result)
        assert (v.stable, v.smooth) == (r["stable"], r["smooth"])
        assert v.measures["at_limit_share"] == pytest.approx(r["at_limit_share"], rel=1e-12, abs=1e-15)
