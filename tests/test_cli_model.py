"""The ``udesmc model`` command and the CLI's error handling."""

from __future__ import annotations

import doctest
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from udesmc.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "udesmc", *args], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, **(env or {})))


def test_model_json_keys_and_values(capsys):
    assert main(["model", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("n_dof", "n_joints", "H_zero", "Hstar_zero", "b"):
        assert key in doc
    assert doc["n_dof"] == 9 and doc["n_joints"] == 6
    H = np.array(doc["H_zero"])
    assert H.shape == (9, 9) and np.allclose(H, H.T)
    assert set(doc["b"]) >= {"paper", "free_floating"}
    b_paper, b_ff = np.array(doc["b"]["paper"]), np.array(doc["b"]["free_floating"])
    assert b_paper.shape == (6,) and np.all(b_paper > 0)
    # the free-floating joints see a smaller inertia than diag(H): a larger gain
    assert np.all(b_ff > b_paper)
    # H* at zero is the Schur complement of the base block in H at zero
    Hs = np.array(doc["Hstar_zero"])
    ref = H[3:, 3:] - H[:3, 3:].T @ np.linalg.solve(H[:3, :3], H[:3, 3:])
    np.testing.assert_allclose(Hs, ref, rtol=1e-10)


def test_model_text_output(capsys, robot_files):
    # three arms of two links: six joints, like the default scenario's references
    assert main(["model", "--params", str(robot_files["three_arms_two_links"])]) == 0
    out = capsys.readouterr().out
    assert "N = 9 generalised coordinates" in out and "arm 3" in out


def test_model_user_file_with_other_joint_count_needs_matching_scenario(robot_files, capsys):
    from udesmc.config import data_path

    paper = str(data_path("paper_scenario.toml"))
    code = main(["model", "--params", str(robot_files["one_arm_two_links"]), "--scenario", paper])
    err = capsys.readouterr().err
    assert code == 2 and "n_joints" in err and "2 joints" in err and paper in err
    # without a scenario file the derived scenario is used, said in one line on stderr
    assert main(["model", "--params", str(robot_files["one_arm_two_links"])]) == 0
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "derived" in err and "not the paper's robot" in err


@pytest.mark.parametrize("content, needle", [
    ("[base\n", "not valid TOML"),
    ('name = "x"\n[base]\nmass = -1.0\ninertia = 1.0\n[[arms]]\nmount = [0.0, 0.0]\nmount_angle = 0.0\n'
     '[[arms.links]]\nmass = 1.0\nlength = 1.0\ncom = 0.5\ninertia = 0.1\n', "base.mass = -1.0: must be > 0"),
])
def test_bad_file_gives_one_line_and_exit_2(tmp_path, content, needle):
    p = tmp_path / "bad.toml"
    p.write_text(content)
    r = run_cli("model", "--params", str(p), "--json")
    assert r.returncode == 2
    assert needle in r.stderr and str(p) in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_console_script_and_module_agree():
    """The installed ``udesmc`` console script (beside this interpreter, as pip installs it) and ``python -m udesmc``
    print the same version (the package's) and the same ``model --json`` document."""
    import shutil

    import udesmc

    script = shutil.which("udesmc", path=str(Path(sys.executable).parent)) or shutil.which("udesmc")
    assert script is not None, "no udesmc console script: install the package (pip install -e '.[test]')"
    outs = []
    for argv in ([script], [sys.executable, "-m", "udesmc"]):
        v = subprocess.run(argv + ["--version"], capture_output=True, text=True, timeout=300)
        m = subprocess.run(argv + ["model", "--json"], capture_output=True, text=True, timeout=300)
        assert v.returncode == 0 and m.returncode == 0, (argv, v.stderr, m.stderr)
        assert v.stdout.strip() == f"udesmc {udesmc.__version__}", argv
        outs.append((v.stdout, json.loads(m.stdout)))
    assert outs[0] == outs[1]


def test_guide_examples_run():
    """The Python examples of the guide's "how it works inside" page are doctests."""
    result = doctest.testfile(str(ROOT / "docs" / "guide" / "internals.rst"), module_relative=False,
                              optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 10 and result.failed == 0
