"""The package's tuned design records (udesmc/data/tuned/*.json), every number the report prints re-derived.

* the robust set's rows (``rows_percent``, each plant's Table 5 row; ``largest_percent`` their largest entries) are
  the tuned design re-run on the robust set as the tune ran it (under its goal set's sensor profile), and every
  goal's normalised value (``goals.normalised``) is its re-measure; ``value_percent``, the tune's objective, is the
  worst soft goal when every hard goal is met (``VIOLATED`` plus the worst hard goal otherwise);
* ``start.value_percent`` is the start design (``start.design_toml``) evaluated again on the same robust set;
* the history: evaluations rising to ``evaluations`` in ``generations`` steps, the best value never rising and
  ending at ``value_percent``, never above the start's.

Re-runs agree within REPRODUCED_RTOL (1e-6 relative), the report's own criterion for "reproduces its record".
No optimiser is needed (nothing is tuned here).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from udesmc.config import data_path, load_scenario
from udesmc.model import load
from udesmc.report.design import SHIPPED
from udesmc.sim.scenario import prepare
from udesmc.studies.report_data import REPRODUCED_RTOL
from udesmc.studies.goals import constraint_angles, evaluate_goals
from udesmc.studies.tune import VIOLATED, _evaluate, _robust_set, load_tuned, run_on_plants


@pytest.fixture(scope="module")
def setup():
    return prepare(load_scenario(), load())


@pytest.fixture(scope="module", params=SHIPPED)
def shipped(request, setup):
    t = load_tuned(data_path(request.param))
    assert t.mismatch(setup) == ()
    plants = _robust_set(setup, t.options, t.dispersions)
    return t, json.loads(data_path(request.param).with_suffix(".json").read_text(encoding="utf-8")), plants


def test_value_is_the_largest_entry_over_the_robust_set_and_the_rows_rerun(shipped, setup):
    t, doc, plants = shipped
    rs = doc["robust_set"]
    rows = np.asarray(rs["rows_percent"], dtype=float)
    assert rows.shape == (len(plants), t.design.n_joints) and len(rs["plants"]) == len(plants)
    np.testing.assert_array_equal(np.asarray(rs["largest_percent"], dtype=float), rows.max(axis=1))
    assert t.options.objective == "goals" and all(p.scenario.sensors is not None for _, p in plants)
    got = run_on_plants(t.design, plants, duration=t.options.duration)
    np.testing.assert_allclose(got, rows, rtol=REPRODUCED_RTOL)
    gv = evaluate_goals(t.design, plants, t.options.goals, t.options.duration, constraint_angles(setup.scenario))
    for name, v in doc["goals"]["normalised"].items():
        assert gv.normalised[name] == pytest.approx(v, rel=REPRODUCED_RTOL), name
    assert gv.normalised["tracking"] == pytest.approx(rows.max() / t.options.goals.soft[0].limit, rel=REPRODUCED_RTOL)
    want = gv.worst_soft if gv.met else VIOLATED + gv.worst_hard
    assert doc["value_percent"] == pytest.approx(want, rel=REPRODUCED_RTOL)
    assert doc["goals"]["unmet"] == gv.unmet


def test_start_value_is_the_start_design_rerun_on_the_robust_set(shipped):
    t, doc, plants = shipped
    got = _evaluate([t.start], plants, constraint_angles(plants[0][1].scenario), t.options)[0]
    assert doc["start"]["value_percent"] == pytest.approx(got.value, rel=REPRODUCED_RTOL)
    assert doc["start"]["value_percent"] > doc["value_percent"]     # the tune improved on its start


def test_history_is_monotone_and_ends_at_the_stored_value(shipped):
    t, doc, _ = shipped
    ev = np.asarray(doc["history"]["evaluations"], dtype=int)
    best = np.asarray([math.nan if v is None else v for v in doc["history"]["best_percent"]], dtype=float)
    assert len(ev) == len(best) == doc["generations"]
    assert np.all(np.diff(ev) > 0) and ev[-1] == doc["evaluations"] <= t.options.budget + ev[0]
    seen = best[np.isfinite(best)]
    assert seen.size and np.all(np.diff(seen) <= 0.0)
    assert np.all(np.isfinite(best[np.argmax(np.isfinite(best)):]))  # once feasible, always a best
    assert best[-1] == doc["value_percent"] and seen[0] <= doc["start"]["value_percent"]
