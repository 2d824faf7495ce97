"""Reports that read the same on every machine: the JSON's fixed digits, the BLAS thread count the report allows,
the converged limit-cycle intersections, and the report regenerated under other numerics (other BLAS kernels and
threads, no AVX-512 loops, every kept result computed again) compared byte for byte."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

ROOT = Path(__file__).resolve().parents[1]


def test_report_json_writes_six_significant_digits_and_percentages_to_six_decimals():
    from udesmc.report.writer import JSON_DIGITS, PERCENT_DECIMALS, report_json

    values = [math.pi * 10.0 ** k for k in range(-8, 9)] + [-2.0 / 3.0, 1028.3608025128974, 5e-324]
    doc = json.loads(report_json({"x": values, "row_percent": [0.00043075264949399283, 25.461863004964965],
                                  "n": 7, "flag": True, "none": None, "inf": float("inf")}))
    for got, v in zip(doc["x"], values):                     # an independent rounding: Decimal's
        want = float(Decimal(repr(v)).quantize(Decimal(1).scaleb(Decimal(repr(v)).adjusted() - JSON_DIGITS + 1)))
        assert got == want, v
    assert PERCENT_DECIMALS == 6 and doc["row_percent"] == [0.000431, 25.4619]
    assert doc["n"] == 7 and doc["flag"] is True and doc["none"] is None and doc["inf"] == "inf"


def test_report_json_hides_differences_at_the_machines_level():
    """Values perturbed by 4e-10 relative (the largest difference between machines the simulated results show) and
    by 2.4e-9 percentage points (a run's small entries) write the same text, away from a rounding boundary."""
    from udesmc.report.writer import report_json

    rng = np.random.default_rng(3)
    x = rng.uniform(0.1, 1000.0, 2000)
    x = x[np.abs(x / 10.0 ** np.floor(np.log10(x)) * 1e5 % 1.0 - 0.5) < 0.45]     # not within 5 % of a boundary
    assert report_json({"v": x}) == report_json({"v": x * (1.0 + 4e-10)})
    small = np.array([4.3075e-4, 7.4854e-4, 1.1563e-3])
    assert report_json({"p_percent": small}) == report_json({"p_percent": small + 2.4e-9})


def test_blas_threads_are_read_from_the_environment(monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from udesmc.errors import ConfigError
    from udesmc.linear._threads import blas_threads, single_blas_thread

    def counts():
        return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

    monkeypatch.delenv("UDESMC_BLAS_THREADS", raising=False)
    assert blas_threads() == 1
    before = counts()
    if before:
        with single_blas_thread():
            assert counts() == [1] * len(before)
    monkeypatch.setenv("UDESMC_BLAS_THREADS", "2")
    assert blas_threads() == 2
    if before:
        with single_blas_thread():
            assert counts() == [2] * len(before)
        assert counts() == before
    for bad in ("0", "-1", "two"):
        monkeypatch.setenv("UDESMC_BLAS_THREADS", bad)
        with pytest.raises(ConfigError, match="UDESMC_BLAS_THREADS"):
            blas_threads()


def test_limit_cycle_intersections_are_converged_to_machine_precision():
    """The describing function's predicted cycles solve Im L(jw) = 0 and N(a) Re L(jw) = -1 to rounding, and agree
    with the independent harmonic balance (scipy brentq on the same loop) within 1e-12 relative."""
    from udesmc.config import load_gains
    from udesmc.linear import LoopParameters
    from udesmc.linear.describing import (_response, describing_function, harmonic_balance, saturation_gain,
                                          saturation_loop)

    p = LoopParameters.from_gains(load_gains().pd_ude, np.ones(6), linearise_switching=True)
    dfa = describing_function(p, 0, 10.0, r=15.0)
    assert dfa.predictions
    L, _ = saturation_loop(p, 0, 15.0, "saturated")
    hb = harmonic_balance(L, 10.0)
    for c in dfa.predictions:
        g = complex(_response(L, c.frequency)[0])
        assert abs(g.imag) <= 1e-12 * abs(g)
        assert_allclose(float(saturation_gain(c.amplitude, 10.0)) * g.real, -1.0, rtol=1e-12)
        a, w = min(hb, key=lambda s: abs(s[1] - c.frequency))
        assert_allclose([c.amplitude, c.frequency], [a, w], rtol=1e-12)


def test_shaping_offset_is_the_moving_averages_amplitude_offset():
    """The shaped references' distance from the references through the motion, computed from the scenario's
    references, is 1 - sinc(w W / 2) (2.35 % at W = 0.6 s), checked against a moving average integrated here by the
    trapezoidal rule (not the closed form the package uses)."""
    from udesmc.config import load_scenario
    from udesmc.config.reference import reference
    from udesmc.studies.report_data import LIMIT_WINDOWS, limit_span
    from udesmc.studies.shaping import OFFSET_RTOL, shaping_offset, sinc_offset

    sc = load_scenario()
    W, S = 0.6, 0.3
    off = shaping_offset(sc, W, S, {w: limit_span(sc, w) for w in LIMIT_WINDOWS})
    x = 0.5 * sc.reference.frequency * W
    assert_allclose(off.sinc_percent, 100.0 * (1.0 - np.sin(x) / x), rtol=1e-14)
    assert f"{off.sinc_percent:.3g}" == "2.35" and off.agrees is True
    assert_allclose(off.motion_percent, off.sinc_percent, rtol=OFFSET_RTOL)
    # a moving average by quadrature, at instants through the motion
    t = np.linspace(off.motion_span_s[0], off.motion_span_s[1], 400)
    u = np.linspace(-0.5 * W, 0.5 * W, 4001)
    pos = np.array([np.trapezoid(reference(sc.reference, ti + u)[0], u, axis=0) / W for ti in t])
    r, _, _ = reference(sc.reference, t)
    dist = 100.0 * np.max(np.abs(pos - r), axis=0) / np.asarray(sc.reference.amplitude)
    assert_allclose(dist, off.sinc_percent, rtol=2e-3)        # 400 instants: within (w dt)^2 / 8 of the peak
    # where the window straddles the stop the distance is larger, and it sets the tracking and stop windows
    assert max(off.window_percent["stop"]) > 2.5 * off.sinc_percent
    assert max(off.window_percent["tracking"]) > 2.5 * off.sinc_percent
    assert sinc_offset(2.0, 1.0) == pytest.approx(1.0 - np.sin(1.0), rel=1e-15) and sinc_offset(2.0, 0.0) == 0.0


def test_structure_text_names_what_a_design_is_built_of():
    from udesmc.config import data_path
    from udesmc.studies.report_data import structure_text
    from udesmc.studies.tune import load_tuned

    t = load_tuned(data_path("tuned/tuned-smc-ude.toml"))
    assert structure_text(t.design) == "coupled H0 (full matrix), first-order-hold estimator, torque allocation"
    from udesmc.config.design import load_designs

    paper = {d.name: d for d in load_designs()}["paper-smc-ude"]
    assert structure_text(paper) == "the paper's b (Eq. 9), zero-order-hold estimator, torque clipping"


@pytest.mark.requires_c_kernel
def test_report_sections_regenerate_byte_for_byte_under_other_numerics(tmp_path):
    """The model, stability, blocks and sensors sections (the Eq. (39) check of a defective double eigenvalue, the
    limit-cycle study and its figures, every design under encoders, whose quantised loops turn a last-bit difference
    of their matrices into another trajectory) and the index, written twice: once as `udesmc report` runs, once
    with two BLAS threads, the OpenBLAS kernels of another CPU than this one, numpy's AVX-512 loops off and every
    kept result computed again: every file the same bytes. (The tracking, design and campaign sections take the
    simulations of several minutes of machine time; ``python analysis/report_reproducible.py`` compares the whole
    report.)"""
    cmd = [sys.executable, str(ROOT / "analysis" / "report_reproducible.py"), "--keep", str(tmp_path)]
    for s in ("model", "stability", "blocks", "sensors"):
        cmd += ["--section", s]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, env=dict(os.environ, MPLBACKEND="Agg"))
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    assert doc["files"] >= 10, doc
    assert doc["second_env"]["OPENBLAS_CORETYPE"] != doc.get("native_coretype"), doc
    assert doc["differ"] == [], doc
    assert r.returncode == 0
