"""UDE filter G_f (Eq. 15), 1 - G_f, the equivalent controller (Eq. 17) and the filter as implemented."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from udesmc.errors import DesignError
from udesmc.linear import equivalent_ude, estimation_error_filter, filter_response, implemented_filter, ude_filter

ct = pytest.importorskip("control")
TF = 0.05


def test_gf_at_the_corner_frequency():
    resp = ct.frequency_response(ude_filter(TF), [1 / TF])
    assert_allclose(resp.magnitude.ravel(), 1 / np.sqrt(2), rtol=1e-12)
    assert_allclose(resp.phase.ravel(), -np.pi / 4, rtol=1e-12)
    resp = ct.frequency_response(estimation_error_filter(TF), [1 / TF])
    assert_allclose(resp.magnitude.ravel(), 1 / np.sqrt(2), rtol=1e-12)
    assert_allclose(resp.phase.ravel(), np.pi / 4, rtol=1e-12)


def test_filter_response_data_matches_python_control():
    w = np.array([0.1, 1.0, 0.4 * np.pi, 20.0, 300.0])
    r = filter_response(TF, observer_gain=(75.0, 1100.0), frequency=w)
    for name, sys in (("G_f", ude_filter(TF)), ("1 - G_f", estimation_error_filter(TF)),
                      ("G_impl", implemented_filter(75.0, 1100.0, TF))):
        resp = ct.frequency_response(sys, w)
        assert_allclose(r.magnitude[name], resp.magnitude.ravel(), rtol=1e-10)
    assert_allclose(r.magnitude["G_f"] + 0 * w, 1 / np.sqrt(1 + (w * TF) ** 2), rtol=1e-12)
    assert_allclose(r.bandwidth["G_f"], 1 / TF, rtol=1e-9)
    assert_allclose(r.attenuation["1 - G_f"], 0.4 * np.pi * TF / np.sqrt(1 + (0.4 * np.pi * TF) ** 2), rtol=1e-12)
    assert_allclose(ct.dcgain(implemented_filter(75.0, 1100.0, TF)), 1.0, rtol=1e-12)
    impl = ct.frequency_response(implemented_filter(75.0, 1100.0, TF), [r.bandwidth["G_impl"]])
    assert_allclose(impl.magnitude.ravel(), 1 / np.sqrt(2), rtol=1e-8)
    assert r.magnitude["G_impl"].max() > 1.0          # the lightly damped pair of the cubic peaks


def test_equivalent_controller_is_gf_over_one_minus_gf():
    """Eq. (17): G_f / (1 - G_f) = 1 / (t_f s); the equivalent controller is its negative."""
    w = np.logspace(-1, 3, 9)
    ratio = ct.frequency_response(ude_filter(TF) / estimation_error_filter(TF), w)
    eq = ct.frequency_response(-equivalent_ude(TF), w)
    assert_allclose(ratio.magnitude.ravel(), eq.magnitude.ravel(), rtol=1e-10)
    assert_allclose(eq.magnitude.ravel(), 1 / (TF * w), rtol=1e-12)


def test_bad_time_constant_and_plot():
    with pytest.raises(DesignError, match="tf = 0.0: must be finite and > 0"):
        ude_filter(0.0)
    with pytest.raises(DesignError, match="tf = nan"):
        filter_response(np.nan)
    out = filter_response(TF, (75.0, 1100.0)).plot()
    assert out.axes[1].get_xlabel() == "frequency (rad/s)" and out.axes[0].get_ylabel() == "magnitude (dB)"
