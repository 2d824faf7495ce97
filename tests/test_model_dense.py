"""udesmc.model.dense against LAPACK and scipy, and its bits under other CPUs' BLAS kernels.

The matrices a sampled run is built from are computed by :mod:`udesmc.model.dense` so that a run's result does
not depend on the CPU's BLAS kernels (with an encoder, a last-bit difference in them changed a published
Table 5 entry from 141 % to 148 %). Checked here: the values against numpy.linalg and scipy.linalg.expm (an
independent implementation: LAPACK's LU, Al-Mohy and Higham's Pade 13), closed forms, and, in subprocesses
with OpenBLAS told to use another CPU's kernels, the same bits of a design's loop matrices.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from udesmc.model import dense


def test_matmul_solve_inv_agree_with_numpy():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 6, 6)) + 6.0 * np.eye(6)
    b = rng.normal(size=(7, 6, 4))
    assert_allclose(dense.matmul(a, b), a @ b, rtol=1e-14, atol=1e-14)
    assert_allclose(dense.solve(a, b), np.linalg.solve(a, b), rtol=1e-12, atol=1e-13)
    assert_allclose(dense.inv(a), np.linalg.inv(a), rtol=1e-12, atol=1e-13)
    v = rng.normal(size=6)
    assert_allclose(dense.solve(a[0], v), np.linalg.solve(a[0], v), rtol=1e-12)
    # partial pivoting: a zero leading entry is no obstacle
    p = np.array([[0.0, 1.0, 2.0], [3.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    assert_allclose(dense.matmul(p, dense.inv(p)), np.eye(3), atol=1e-15)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        dense.inv(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(np.linalg.LinAlgError, match="not finite"):
        dense.solve(np.array([[np.nan, 0.0], [0.0, 1.0]]), np.ones(2))
    with pytest.raises(ValueError, match="do not multiply"):
        dense.matmul(np.ones((2, 3)), np.ones((2, 3)))


@pytest.mark.parametrize("scale", [1e-3, 0.3, 1.0, 7.0, 60.0])
def test_expm_agrees_with_scipy_and_closed_forms(scale):
    rng = np.random.default_rng(int(scale * 1000))
    a = rng.normal(size=(5, 5, 5)) * scale / 3.0
    want = scipy.linalg.expm(a)
    got = dense.expm(a)
    assert_allclose(got, want, rtol=1e-11 * max(1.0, scale), atol=1e-13 * np.abs(want).max())
    # rotation generator: e^(w t J) = [[cos, sin], [-sin, cos]]
    j = np.array([[0.0, scale], [-scale, 0.0]])
    assert_allclose(dense.expm(j), [[np.cos(scale), np.sin(scale)], [-np.sin(scale), np.cos(scale)]],
                    rtol=0, atol=1e-13 * max(1.0, scale))
    # a diagonal matrix: the elementwise exponential
    d = np.diag([-scale, 0.5 * scale, 0.0])
    assert_allclose(np.diag(dense.expm(d)), np.exp(np.diag(d)), rtol=1e-13 * max(1.0, scale))


def test_the_estimators_discretisation_agrees_with_scipy():
    """The estimator's augmented exponential as udesmc.control.estimator computes it, against scipy's expm."""
    from udesmc.config import load_gains
    from udesmc.control.estimator import estimator_matrices, foh
    from udesmc.control.observer import observer_gain

    g = load_gains().smc_ude
    A, B, _, _ = estimator_matrices(np.array([1.2, 5.0, 9.0, 1.1, 4.8, 8.8]), observer_gain(g.observer_poles),
                                    np.asarray(g.tf))
    Ad, G0, G1 = foh(A, B, 1e-3)
    n, m = 3, 2
    aug = np.zeros((6, n + 2 * m, n + 2 * m))
    aug[:, :n, :n], aug[:, :n, n:n + m], aug[:, n:n + m, n + m:] = A, B, np.eye(m) / 1e-3
    e = scipy.linalg.expm(aug * 1e-3)
    assert_allclose(Ad, e[:, :n, :n], rtol=1e-12, atol=1e-15)
    assert_allclose(G1, e[:, :n, n + m:], rtol=1e-10, atol=1e-16)
    assert_allclose(G0, e[:, :n, n:n + m] - e[:, :n, n + m:], rtol=1e-10, atol=1e-16)


_PROBE = r"""
import dataclasses, hashlib, json, sys
import numpy as np
from udesmc.config.design import load_designs
from udesmc.config.sensors import load_sensor_profile
from udesmc.sim.design import prepared
from udesmc.sim.scenario import prepare

setup = prepare()
setup = dataclasses.replace(setup, scenario=load_sensor_profile("encoder-17bit").apply(setup.scenario))
out = {}
for path in sys.argv[1:]:
    for d in load_designs(path):
        run = prepared(d, setup)
        c = run.controller
        arrays = [c.b, run.setup.nominal.b]
        arrays += [a for a in (c.input_matrix, getattr(c, "_H0", None)) if a is not None]
        disc = getattr(c, "_disc", None)
        if disc is not None:
            arrays += [np.asarray(getattr(disc, k)) for k in ("Ad", "Bd", "_big") if getattr(disc, k, None) is not None]
        out[d.name] = hashlib.sha256(b"".join(np.ascontiguousarray(a, dtype=float).tobytes() for a in arrays)).hexdigest()
print(json.dumps(out))
"""


def _openblas_kernels() -> bool:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return False
    return any(i.get("internal_api") == "openblas" for i in threadpool_info())


@pytest.mark.skipif(not _openblas_kernels(), reason="needs numpy and scipy on OpenBLAS (their kernels are switched)")
def test_loop_matrices_have_the_same_bits_under_other_cpus_blas_kernels():
    """The loop matrices of the paper's, the grid and the tuned designs, built in processes whose OpenBLAS takes the
    kernels of other CPUs (with and without FMA, AVX2, AVX-512): one hash each, the same in every process."""
    from udesmc.config import data_path

    files = [str(data_path("paper_designs.toml")), str(data_path("tuned/tuned-smc-ude.toml")),
             str(data_path("tuned/tuned-shaped-smc-ude.toml"))]
    seen = {}
    for core in ("Prescott", "Sandybridge", "Haswell", "SkylakeX"):
        env = dict(os.environ, OPENBLAS_CORETYPE=core)
        r = subprocess.run([sys.executable, "-c", _PROBE, *files], capture_output=True, text=True, env=env,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        seen[core] = json.loads(r.stdout.strip().splitlines()[-1])
    first = seen["Prescott"]
    assert len(first) >= 5
    for core, hashes in seen.items():
        assert hashes == first, f"{core}: {hashes} against Prescott's {first}"
