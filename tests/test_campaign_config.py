"""Dispersion files: one clear error per bad file; draws that depend on (seed, run) alone; distributions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from udesmc.cli import main
from udesmc.config import load_robot, load_scenario
from udesmc.config.dispersions import (QUANTITIES, Distribution, dispersions_from_text, input_columns,
                                       load_dispersions)
from udesmc.errors import ConfigError


def _plant_and_scenario():
    sc = load_scenario()
    return load_robot().scaled(sc.plant.link_mass_scale, sc.plant.link_inertia_scale), sc


BAD = [
    ('[link_mass]\ndistribution = "gaussian"\nmean = 1.0\nsigma = 0.1\n', "link_mass.distribution", "must be one of"),
    ('[link_mass]\ndistribution = "uniform"\nlow = 1.1\nhigh = 1.1\n', "link_mass.high", "must be > low"),
    ('[load_torque]\ndistribution = "normal"\nmean = 0.5\nsigma = -0.1\n', "load_torque.sigma", "must be > 0"),
    ('[link_mass]\ndistribution = "uniform"\nlow = -0.1\nhigh = 1.1\n', "link_mass.low", "non-positive link mass"),
    ('[base_mass]\ndistribution = "normal"\nmean = 1.0\nsigma = 0.01\n', "base_mass.distribution",
     "non-positive base mass"),
    ('[link_com]\ndistribution = "truncated_normal"\nmean = 1.0\nsigma = 0.1\nlow = -0.5\nhigh = 1.2\n',
     "link_com.low", "negative"),
    ('[sample_time]\ndistribution = "log_uniform"\nlow = 0.0\nhigh = 0.002\nrelative = false\n',
     "sample_time.low", "needs low > 0"),
    ('[torque_limit]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\nper = "arm"\n', "torque_limit.per",
     "must be one of 'shared'"),
    ('[link_mass]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\nscale = 2\n', "link_mass.scale", "unknown key"),
    ('[link_masses]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n', "link_masses", "unknown key"),
    ('[sensor_noise]\ndistribution = "uniform"\nlow = -1e-4\nhigh = 1e-4\nrelative = false\n',
     "sensor_noise.low", "negative"),
    ('[payload_mass]\ndistribution = "uniform"\nlow = -1.0\nhigh = 5.0\n', "payload_mass.low",
     "negative payload mass"),
    ('[link_mass]\ndistribution = "uniform"\nlow = 0.9\n', "link_mass.high", "missing key"),
    ('duration = -1.0\n', "duration", "must be > 0"),
    ('[link_mass\n', "", "not valid TOML"),
]


@pytest.mark.parametrize("text, key, reason", BAD)
def test_bad_file_gives_one_error_naming_file_key_and_reason(tmp_path, text, key, reason):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_dispersions(path)
    e = info.value
    assert e.source == str(path) and e.key == key and reason in e.reason, str(e)


def test_cli_reports_a_bad_file_in_one_line_with_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BAD[1][0], encoding="utf-8")
    code = main(["campaign", "run", "--dispersions", str(path), "--design", "smc", "--runs", "2", "--seed", "1",
                 "--store", str(tmp_path / "store"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "bad.toml: link_mass.high = 1.1: must be > low" in err
    assert not (tmp_path / "store").exists()


def test_a_draw_that_breaks_a_relation_is_refused_naming_the_run(tmp_path):
    from udesmc.studies.campaign import CampaignSpec

    path = tmp_path / "d.toml"
    path.write_text('[load_torque]\ndistribution = "uniform"\nrelative = false\nlow = 0.0\nhigh = 20.0\n')
    with pytest.raises(ConfigError) as info:
        CampaignSpec.create(path, ("smc",), seed=0, runs=50)
    assert info.value.key == "load_torque" and "reaches the torque limit" in info.value.reason
    assert info.value.reason.startswith("run ")


def test_default_file_disperses_around_the_paper_plant():
    d = load_dispersions()
    plant, sc = _plant_and_scenario()
    draws = [d.draw(i, 11, plant, sc) for i in range(200)]
    m = np.array([[dr.inputs[f"link_mass_{j + 1}"] for j in range(6)] for dr in draws])
    # uniform factors in [0.9, 1.1] on the paper's +20 % plant (2 kg links): masses in [2.16, 2.64] kg
    assert m.min() >= 2.4 * 0.9 - 1e-12 and m.max() <= 2.4 * 1.1 + 1e-12
    assert abs(m.mean() - 2.4) < 0.02
    lengths = np.array([[dr.inputs[f"link_length_{j + 1}"] for j in range(6)] for dr in draws])
    assert np.all(lengths[:, :3] == lengths[:, :1]) and np.all(lengths[:, 3:] == lengths[:, 3:4])   # per arm
    assert not np.all(lengths[:, 0] == lengths[:, 3])
    for dr in draws[:5]:
        d.check(dr)
        assert dr.scenario.sample_time == sc.sample_time and dr.scenario.duration == sc.duration
        assert sorted(dr.inputs) == sorted(input_columns(plant.structure))


def test_draws_depend_on_seed_and_run_only():
    """Run i's draws do not depend on which runs were drawn before it, nor on other dispersed quantities."""
    d = load_dispersions()
    plant, sc = _plant_and_scenario()
    a = [d.draw(i, 5, plant, sc).inputs for i in (0, 1, 2, 3)]
    b = [d.draw(i, 5, plant, sc).inputs for i in (3, 2, 1, 0)][::-1]
    assert a == b
    assert d.draw(1, 5, plant, sc).inputs != d.draw(1, 6, plant, sc).inputs
    only = dispersions_from_text(d.text.split("[link_inertia]")[0], "<only link_mass>")   # link_mass alone
    for i in range(4):
        x, y = only.draw(i, 5, plant, sc).inputs, a[i]
        assert all(x[f"link_mass_{j}"] == y[f"link_mass_{j}"] for j in range(1, 7))
    # the stream of quantity q of run i is SeedSequence(K).spawn(...)[i].spawn(...)[q]
    q = list(QUANTITIES).index("link_mass")
    child = np.random.SeedSequence(5).spawn(3)[2].spawn(q + 1)[q]
    u = np.random.default_rng(child).uniform(0.9, 1.1, 6)
    np.testing.assert_allclose([a[2][f"link_mass_{j}"] for j in range(1, 7)],
                               2.4 * u, rtol=1e-15)


@pytest.mark.parametrize("dist, ref", [
    (Distribution("uniform", low=2.0, high=3.0), stats.uniform(2.0, 1.0)),
    (Distribution("normal", mean=1.0, sigma=0.5), stats.norm(1.0, 0.5)),
    (Distribution("truncated_normal", low=0.8, high=1.5, mean=1.0, sigma=0.3), stats.truncnorm(-2 / 3, 5 / 3, 1.0, 0.3)),
    (Distribution("log_uniform", low=0.1, high=10.0), stats.loguniform(0.1, 10.0)),
])
def test_distributions_match_scipy(dist, ref):
    """Kolmogorov-Smirnov against scipy.stats' own distribution (20000 draws, p > 1e-3)."""
    x = dist.sample(np.random.default_rng(1), 20000)
    lo, hi = dist.support
    assert x.min() >= lo and x.max() <= hi
    assert stats.kstest(x, ref.cdf).pvalue > 1e-3


def test_truncated_normal_in_the_upper_tail_matches_scipy():
    """Bounds 3 and 5 sigma above the mean (the mirrored branch of the inverse CDF)."""
    dist = Distribution("truncated_normal", low=4.0, high=6.0, mean=1.0, sigma=1.0)
    x = dist.sample(np.random.default_rng(2), 20000)
    assert x.min() >= 4.0 and x.max() <= 6.0
    assert stats.kstest(x, stats.truncnorm(3.0, 5.0, 1.0, 1.0).cdf).pvalue > 1e-3
