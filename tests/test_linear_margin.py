"""A design whose eigenvalues all lie left of a margin the user chooses (`udesmc design --margin`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from udesmc.cli import main
from udesmc.errors import DesignError
from udesmc.linear.design import design_estimator, design_joint, require_margin


def test_margin_sets_eta0_and_every_eigenvalue_is_left_of_it(capsys):
    assert main(["design", "--observer-poles=-20,-55", "--lambda", "6.5", "--tf", "0.05", "--margin", "2",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["eta0"] == 2.0
    spec = np.array([complex(*z) if isinstance(z, list) else complex(z) for z in doc["implemented_linearised"]])
    assert spec.real.max() <= -2.0 * (1 - 1e-9)
    assert doc["margin"] == pytest.approx(2.0, rel=1e-9)


def test_margin_refused_names_the_eigenvalue_and_the_fix(capsys):
    code = main(["design", "--estimator-poles=-20,-55,-60", "--lambda", "6.5", "--eta0", "0.1", "--margin", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "-0.1" in err and "eta0 >= 2" in err
    code = main(["design", "--estimator-poles=-1,-55,-60", "--lambda", "6.5", "--margin", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "estimator poles" in err


def test_require_margin_against_the_spectrum():
    d = design_joint([-20.0, -55.0], lam=6.5, tf=0.05, eta0=0.1)
    with pytest.raises(DesignError, match="margin = 0.5"):
        require_margin(d, 0.5)
    assert require_margin(d, 0.05) is d          # -0.1 is left of -0.05
    e = design_estimator([-20.0, -55.0, -60.0], lam=6.5, eta0=3.0)
    assert require_margin(e.joint, 3.0) is e.joint
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(DesignError, match="must be finite and > 0"):
            require_margin(d, bad)
