"""The optimal-control results shipped for the embedded default configuration (udesmc/data/optimal/).

They let the default report show both sides of the torque-limit bracket on any machine without a
25-minute solve. They must belong to the code as it is (their file names are the cache keys of the
default configuration, so a change to the optimal-control code or the model's derivation that would
change the result makes this test fail until they are solved again with `udesmc bound --solve`),
and their re-simulated rows must be what the engine's plant gives under their torque sequences.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import transcription_rollout
from udesmc.sim.scenario import prepare
from udesmc.studies import optimal


@pytest.fixture(scope="module")
def setup():
    return prepare()


def test_the_default_report_finds_both_sides_of_every_window(setup):
    from udesmc.studies.bound import limit_brackets

    for window, b in limit_brackets(setup).items():
        assert b.achievable is not None, (window, b.missing_reason)
        assert b.lower.row_percent <= b.achievable.row_percent


@pytest.mark.parametrize("window", ["start", "stop"])
def test_shipped_result_is_keyed_to_the_code_as_it_is(setup, window):
    path = optimal.shipped_path(setup, window, optimal.DEFAULT_OPTIONS[window])
    assert path.exists(), f"no shipped result {path.name} for the {window} window: run `udesmc bound --solve` " \
                          "and copy the cache entries into udesmc/data/optimal/"
    d = json.loads(path.read_text())
    assert d["window"] == window and tuple(d["window_s"]) == optimal.window_span(setup.scenario, window)
    # the transcription's fields are those of the options the name is the key of (`udesmc bound` prints them)
    opts = optimal.DEFAULT_OPTIONS[window]
    assert d["control_step_s"] == opts.control_step and d["t0"] == d["window_s"][0]
    assert d["integration_step_s"] == pytest.approx(opts.control_step / opts.substeps, rel=1e-12)
    assert d["initial_state"] == optimal.DEFAULT_INITIAL_STATE[window]
    assert len(d["tau"]) == round((d["window_s"][1] - d["window_s"][0]) / setup.scenario.sample_time)


def test_bound_text_does_not_print_the_solver_status(setup, capsys, tmp_path, monkeypatch):
    """The status cannot be re-derived without the solve (see below), so the text of ``udesmc bound`` leaves it out."""
    from udesmc.cli import main

    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))
    assert main(["bound"]) == 0
    out = capsys.readouterr().out
    assert "optimal control:" in out
    for window in ("start", "stop"):
        status = json.loads(optimal.shipped_path(setup, window, optimal.DEFAULT_OPTIONS[window]).read_text())["status"]
        assert status and status not in out, status


@pytest.mark.parametrize("window", ["start", "stop"])
def test_shipped_torque_resimulated_on_the_engine_gives_the_shipped_row(setup, window):
    d = json.loads(optimal.shipped_path(setup, window, optimal.DEFAULT_OPTIONS[window]).read_text())
    tau = np.asarray(d["tau"], dtype=float)
    t0, t1 = d["window_s"]
    sc = setup.scenario
    assert np.max(np.abs(tau)) <= setup.saturation * (1 + 1e-12)
    th = optimal.resimulate(setup, optimal._initial_state(setup, window, t0), tau, t0)
    ts = t0 + np.arange(len(tau) + 1) * sc.sample_time
    keep = ts < t1 - 1e-9 if t1 < sc.duration - 1e-9 else np.ones(ts.size, dtype=bool)
    amp = np.asarray(sc.reference.amplitude, dtype=float)
    per = 100.0 * np.max(np.abs(th[keep] - setup.reference(ts[keep])[0]), axis=0) / amp
    np.testing.assert_allclose(per, d["per_joint_percent"], rtol=1e-9)
    assert d["row_percent"] == pytest.approx(float(per.max()), rel=1e-9)


@pytest.mark.parametrize("window", ["start", "stop"])
def test_shipped_optimiser_claim_is_the_transcriptions_own_rollout_of_its_torque(setup, window):
    """The optimiser's fields (``optimiser_per_joint_percent``, ``optimiser_row_percent``) re-derived without a
    solve: the stored torque, held over each control step, integrated by the transcription's own RK4 (its
    integration step) from the window's initial state, max |e_i| / A_i at the transcription's counted nodes. The
    solver's feasibility tolerance leaves 1e-5 relative (7.6e-6 seen for the stop, 2.3e-7 for the start).
    (``status`` cannot be re-derived without the 25-minute solve, so ``udesmc bound`` does not print it.)"""
    d = json.loads(optimal.shipped_path(setup, window, optimal.DEFAULT_OPTIONS[window]).read_text())
    per = transcription_rollout(setup, window, d)
    np.testing.assert_allclose(d["optimiser_per_joint_percent"], per, rtol=1e-5)
    assert d["optimiser_row_percent"] == pytest.approx(float(per.max()), rel=1e-5)
    assert isinstance(d["solver"], str) and "IPOPT" in d["solver"]


def test_docstring_edits_keep_the_key():
    src = b'def f(x):\n    """One text."""\n    return x + 1  # a comment\n'
    other = b'def f(x):\n    """Another text, longer."""\n    return x + 1\n'
    changed = b'def f(x):\n    """One text."""\n    return x + 2\n'
    assert optimal._code_text(src) == optimal._code_text(other)
    assert optimal._code_text(src) != optimal._code_text(changed)


def test_shipped_lower_bounds_are_keyed_to_the_code_and_equal_a_new_solve(setup, tmp_path, monkeypatch):
    """The lower bounds shipped in udesmc/data/bound/ (the default configuration's three windows): their names
    are the cache keys of the code as it is, and the linear programmes solved again, with the shipped files
    and the cache out of sight, give the same bounds, field by field (1e-12 relative; the strings equal)."""
    from udesmc.studies import bound

    shipped = {w: bound.shipped_lower_path(setup, w) for w in bound.WINDOWS if w != "tracking"}
    for w, path in shipped.items():
        assert path.exists(), f"no shipped lower bound {path.name} for the {w} window: run udesmc report with an " \
                              "empty cache and copy its bound/ entries into udesmc/data/bound/"
    got = {w: bound._read_lower(p) for w, p in shipped.items()}
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(bound, "shipped_lower_path", lambda *a, **k: tmp_path / "none.json")
    fresh = bound.limit_brackets(setup, tuple(shipped), achievable="none")
    for w, lo in got.items():
        new = fresh[w].lower
        assert lo is not None, f"{shipped[w].name}: unreadable"
        shipped_doc, fresh_doc = json.loads(shipped[w].read_text()), new.to_dict()
        assert set(shipped_doc) == set(fresh_doc) == set(lo.__dataclass_fields__), w
        for key, value in fresh_doc.items():          # every field, re-derived
            if isinstance(value, str):
                assert shipped_doc[key] == value, (w, key)
            else:
                np.testing.assert_allclose(np.asarray(shipped_doc[key], dtype=float), np.asarray(value, dtype=float),
                                           rtol=1e-12, atol=1e-15, err_msg=f"{w}: {key}")
