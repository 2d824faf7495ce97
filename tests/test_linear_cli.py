"""``udesmc design`` and ``udesmc verify-eq39``: JSON keys, values from the library, exit codes, refusals."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from udesmc.cli import main
from udesmc.errors import EXIT_USER_ERROR, EXIT_VERIFICATION_FAILED


def _c(pair):
    return complex(pair[0], pair[1]) if isinstance(pair, list) else complex(pair)


def test_design_observer_form_json(capsys):
    assert main(["design", "--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "0.05", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"K", "L", "poles", "implemented"} <= set(doc)
    assert_allclose(doc["L"], [75.0, 1100.0])
    assert_allclose(doc["K"], [0.0, 6.5])
    poles = sorted(_c(z).real for z in doc["poles"])
    assert_allclose(poles, [-55.0, -20.0, -20.0, -6.5, 0.0], atol=1e-6)
    impl = np.array([_c(z) for z in doc["implemented"]])
    assert_allclose(np.sort_complex(impl), np.sort_complex(np.r_[0, -6.5, np.roots([1, 75, 1100, 22000])]), atol=1e-8)


def test_design_estimator_form_round_trip(capsys):
    assert main(["design", "--estimator-poles=-20,-30,-40", "--lambda", "6.5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"L", "tf", "implemented"} <= set(doc)
    impl = sorted(_c(z).real for z in doc["implemented"])
    assert_allclose(impl, [-40.0, -30.0, -20.0, -6.5, 0.0], atol=1e-7)
    assert_allclose(doc["tf"], 2600.0 / 24000.0)


def test_design_text_output(capsys):
    assert main(["design", "--observer-poles=-20,-20", "--lambda", "6.5", "--tf", "0.05", "--b", "0.19"]) == 0
    out = capsys.readouterr().out
    assert "L = [beta1 40, beta2 400]" in out and "eigenvalue at 0" in out


@pytest.mark.parametrize("argv, message", [
    (["--observer-poles=-20,5", "--lambda", "6.5", "--tf", "0.05"], "pole 5 is not in the open left half-plane"),
    (["--observer-poles=-20,-55", "--lambda", "nan", "--tf", "0.05"], "lam = nan: must be finite and > 0"),
    (["--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "0"], "tf = 0.0: must be finite and > 0"),
    (["--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "-0.05"], "tf = -0.05: must be finite and > 0"),
    (["--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "0.05", "--b", "inf"], "b = inf: must be finite"),
    (["--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "0.05", "--eta0", "-1"], "eta0"),
    (["--observer-poles=-20,-55", "--lambda", "six", "--tf", "0.05"], "--lambda = 'six': not a number"),
    (["--observer-poles=-20", "--lambda", "6.5", "--tf", "0.05"], "expected 2 comma-separated poles"),
    (["--observer-poles=-20,abc", "--lambda", "6.5", "--tf", "0.05"], "'abc' is not a number"),
    (["--observer-poles=-20,-55", "--lambda", "6.5"], "--tf is required"),
    (["--estimator-poles=1,2,3", "--lambda", "6.5"], "pole 1 is not in the open left half-plane"),
    (["--estimator-poles=-20,-55,60", "--lambda", "6.5"], "pole 60 is not in the open left half-plane"),
    (["--observer-poles=-20,-55", "--tf", "0.05", "--lambda", "6.5", "--margin", "-1"], "--margin = -1: must be"),
    (["--estimator-poles=-1,-2,-3", "--lambda", "6.5", "--tf", "0.05"], "--tf is computed"),
])
def test_design_refuses_bad_inputs(capsys, argv, message):
    assert main(["design", *argv, "--json"]) == EXIT_USER_ERROR
    cap = capsys.readouterr()
    assert cap.out == "" and message in cap.err and cap.err.startswith("udesmc: error:")


def test_verify_eq39_json(capsys):
    assert main(["verify-eq39", "--json"]) == 0
    top = json.loads(capsys.readouterr().out)
    assert top["ok"] is True and [d["design"] for d in top["designs"]] == ["paper-smc-ude"]
    doc = top["designs"][0]
    assert doc["ok"] is True and len(doc["joints"]) == 6
    for jv in doc["joints"]:
        assert {"joint", "predicted", "computed", "max_error", "charpoly_error", "zero_eigenvalue", "implemented",
                "verdict"} <= set(jv)
        assert jv["zero_eigenvalue"] is True and jv["max_error"] < 1e-5 and jv["charpoly_error"] < 1e-12
        assert len(jv["implemented"]) == 5 and "Eq. (39) confirmed" in jv["verdict"]
    assert [max(jv["multiplicity"]) for jv in doc["joints"]] == [1, 1, 2, 1, 2, 2]


def test_verify_eq39_exit_code_when_not_confirmed(capsys, monkeypatch):
    """A broken predicted spectrum (a factor's root moved) must give exit 3, with the JSON still printed."""
    import udesmc.linear.error_system as es

    real = es.predicted_spectrum
    monkeypatch.setattr(es, "predicted_spectrum", lambda p, j: real(p, j) + np.r_[0, 0, 0, 0, 1e-3 * (j == 1)])
    assert main(["verify-eq39", "--json"]) == EXIT_VERIFICATION_FAILED
    cap = capsys.readouterr()
    top = json.loads(cap.out)
    doc = top["designs"][0]
    assert top["ok"] is False and [j["joint"] for j in doc["joints"] if not j["ok"]] == [2]
    assert "not confirmed numerically for joints 2" in cap.err


def test_verify_eq39_bad_gains_file(tmp_path, capsys):
    bad = tmp_path / "g.toml"
    bad.write_text((__import__("udesmc.config", fromlist=["data_path"]).data_path("gains.toml")).read_text()
                   .replace("tf = 0.05                                   # UDE", "tf = -0.05  # UDE", 1))
    assert main(["verify-eq39", "--gains", str(bad)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert "smc_ude.tf" in err and "-0.05" in err


def test_verify_eq39_subprocess_text_and_json():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(__import__("pathlib").Path(__file__)
                                                                            .resolve().parents[1]),
                                                                    os.environ.get("PYTHONPATH")])))
    out = subprocess.run([sys.executable, "-m", "udesmc", "verify-eq39", "--json"], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 0 and out.stderr == ""
    assert json.loads(out.stdout)["ok"] is True
    txt = subprocess.run([sys.executable, "-m", "udesmc", "verify-eq39"], capture_output=True, text=True,
                         timeout=120, env=env)
    assert txt.returncode == 0 and "joint 3: Eq. (39) confirmed" in txt.stdout
    bad = subprocess.run([sys.executable, "-m", "udesmc", "design", "--observer-poles=-20,5", "--lambda", "6.5",
                          "--tf", "0.05"], capture_output=True, text=True, timeout=120, env=env)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "open left half-plane" in bad.stderr
