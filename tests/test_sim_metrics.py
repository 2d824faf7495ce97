"""Table 5 and the other measures against hand computations."""

import numpy as np
import pytest

from udesmc.sim import metrics


def test_ratio_and_rms_by_hand():
    t = np.linspace(0.0, 1.0, 1001)
    e = np.stack([0.002 * np.sin(2 * np.pi * t), -0.01 * t], axis=1)
    np.testing.assert_allclose(metrics.ratio_percent(e, [0.2, 0.5]), [1.0, 2.0], rtol=1e-12)
    # RMS of a full sine period is amplitude / sqrt(2) (trapezoid-free: the samples cover whole periods)
    np.testing.assert_allclose(metrics.rms(e[:-1, :1]), [0.002 / np.sqrt(2)], rtol=1e-12)
    np.testing.assert_allclose(metrics.rms(e[:, 1:]), [0.01 * np.sqrt(np.mean(t ** 2))], rtol=1e-12)


def test_total_variation_and_saturation():
    u = np.array([[0.0, 10.0], [2.0, 12.0], [-1.0, 12.0], [3.0, -11.0]])
    np.testing.assert_allclose(metrics.total_variation(u), [2 + 3 + 4, 2 + 0 + 23])
    np.testing.assert_allclose(metrics.saturation_fraction(u, 10.0), [0.0, 0.75])


@pytest.mark.parametrize("sigma", [-0.1, -1.5, -7.0])
def test_decay_rate_ignores_a_constant_offset_through_the_rate(sigma):
    t = np.linspace(13.0, 16.0, 3001)
    e = 0.03 + 0.01 * np.exp(sigma * (t - 12.0))
    rate = np.gradient(e, t)
    s, res = metrics.decay_rate(t[5:-5], rate[5:-5, None])
    assert s[0] == pytest.approx(sigma, rel=1e-4)
    assert res[0] < 1e-4


def test_decay_rate_flags_oscillation():
    t = np.linspace(0.0, 5.0, 2001)
    s, res = metrics.decay_rate(t, (np.exp(-t) * np.cos(6 * t))[:, None])
    assert res[0] > 0.5
