"""The design section: a tuned design (``udesmc tune --out`` and its record) beside the other designs, computed first,
then rendered.

* On a one-arm, two-link robot with a short derived scenario, tuned through the command line: the section's Table 5
  row, robust-set rows and margins equal independent runs of ``udesmc.sim`` and the linear analysis (stated
  tolerances); the bracket ratios are the row over the tracking section's brackets.
* Verdicts follow the numbers: fabricated records and brackets flip each sentence.
* Without a tuned design for the robot, or with one tuned for another scenario, the section says so in one
  paragraph and how to make one.
* The shipped tuned design belongs to the embedded configuration and its re-run reproduces its record.
* Bad input on the command line (a missing or malformed record, a design of another robot) is one line naming the
  file and the key, without a traceback (the record's own checks: tests/test_tune_record.py).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("cma", reason="tune needs the cma package (pip install -e '.[test]')")

from udesmc.report import ReportContext  # noqa: E402
from udesmc.report.design import compute, render  # noqa: E402

#: an engine run batched with other plants equals the same run alone to this relative tolerance
RTOL = 1e-9


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "udesmc", *args], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, MPLBACKEND="Agg"))


@pytest.fixture(scope="module")
def two_joint(robot_files, tmp_path_factory):
    """(robot file, short scenario file, tuned design file, ReportContext, DesignResult): the one-arm two-link robot,
    its derived scenario shortened to 2 s, tuned by ``udesmc tune`` (4 evaluations, one drawn plant)."""
    import matplotlib
    matplotlib.use("Agg")
    from udesmc.config.scenario import scenario_to_toml
    from udesmc.model import load
    from udesmc.studies.defaults import derived_scenario

    d = tmp_path_factory.mktemp("design")
    robot = robot_files["one_arm_two_links"]
    sc = dataclasses.replace(derived_scenario(load(robot).params), duration=2.0)
    sc = dataclasses.replace(sc, reference=dataclasses.replace(sc.reference, stop_time=1.0))
    scen = d / "short.toml"
    scen.write_text(scenario_to_toml(sc), encoding="utf-8")
    out = d / "tuned.toml"
    r = _cli("tune", "--params", str(robot), "--scenario", str(scen), "--out", str(out), "--budget", "4",
             "--popsize", "4", "--robust", "1", "--seed", "3", "--quiet")
    assert r.returncode == 0, r.stderr
    assert f"wrote {out.with_suffix('.json')}" in r.stdout
    ctx = ReportContext(params_path=str(robot), scenario_path=str(scen), tuned_paths=(str(out),),
                        sections=("tracking", "design"))
    return robot, scen, out, ctx, compute(ctx)


def test_the_sections_numbers_are_independent_runs_of_the_tuned_design(two_joint):
    from udesmc.report import tracking
    from udesmc.sim.design import design_setup, prepared
    from udesmc.sim.engine import run
    from udesmc.sim.scenario import prepare
    from udesmc.studies.tune import _margin, _robust_set, constraint_angles, load_tuned

    _, _, out, ctx, res = two_joint
    f = res.findings[0]
    assert f.status == "shown" and f.origin == "given" and f.roles["tuned"] == "tuned-smc-ude"
    t = load_tuned(out)
    setup = prepare(ctx.scenario, ctx.robot)
    d = t.design

    def alone(s, duration=None):
        ss, st = design_setup(d, s), d.structure
        study = run(ss, [prepared(d, ss).controller], duration=duration, keep_going=True,
                    estimator_torque=st.estimator_torque, anti_windup=st.anti_windup,
                    reference_shapes=[(st.reference_window, st.reference_start)])
        return np.asarray(study[d.name].metrics.ratio_percent, dtype=float)

    row = alone(setup)
    o = f.outcomes[d.name]
    np.testing.assert_allclose(o.table5_percent, row, rtol=RTOL)
    assert o.largest_percent == pytest.approx(float(np.max(row)), rel=RTOL)
    plants = _robust_set(setup, t.options, t.dispersions)          # as the tune ran it: under the goals' sensors
    assert f.plants == tuple(p for p, _ in plants) and len(f.plants) == 2
    assert all(s.scenario.sensors is not None for _, s in plants) == (t.options.objective == "goals")
    want = [float(np.max(alone(s, t.options.duration))) for _, s in plants]
    np.testing.assert_allclose(f.robust_largest_percent, want, rtol=RTOL)
    np.testing.assert_allclose(f.record_largest_percent, t.largest_percent, rtol=0)
    assert f.reproduces_record and f.robust_within_bounds
    assert f.robust_worst_percent == pytest.approx(max(want), rel=RTOL)
    assert f.worst_margin_1_s == pytest.approx(_margin(d, plants, constraint_angles(ctx.scenario)), rel=1e-12)
    assert f.meets_margin == (f.worst_margin_1_s >= t.options.margin)
    # the other rows and the brackets are the tracking section's
    tf = tracking.runs(ctx).findings
    assert f.brackets == tf.brackets and f.roles["configured"] == tf.roles["smc-ude"]
    assert f.outcomes[tf.roles["smc-ude"]] == tf.outcomes[tf.roles["smc-ude"]]
    for w, b in f.brackets.items():
        r = f.ratios[d.name][w]
        assert r.entry_percent == pytest.approx(float(np.max(o.limit_window_percent[w])), rel=1e-12)
        if b.lower_row_percent > 0:
            assert r.over_lower == pytest.approx(r.entry_percent / b.lower_row_percent, rel=1e-12)
        else:                                             # the tracking phase: no ratio to a zero bound
            assert w == "tracking" and r.over_lower is None
    assert f.whole_over_lower == f.ratios[d.name]["whole"].over_lower
    assert f.within_bound_factor == (f.whole_over_lower <= f.bound_factor)
    sec = render(ctx, res)
    assert f"| {d.name} (tuned) | " + " | ".join(f"{v:.2f}" for v in row) + " |" in sec.markdown
    for w, b in f.brackets.items():                      # per joint, over each window, beside the bounds
        mine = " | ".join(f"{v:.3g}" for v in o.limit_window_percent[w])
        assert f"{b.window_s[1]:g} s" in sec.markdown and f": {d.name} | {mine} |" in sec.markdown
    assert set(sec.files) == {"designs/tuned.toml", "designs/tuned.json"}
    assert sec.files["designs/tuned.toml"] == out.read_bytes() and "](designs/tuned.toml)" in sec.markdown
    runs = res.goals[0]
    assert set(sec.figures) == ({"convergence"} | {f"goals_{j + 1}" for j in range(len(runs.traces))}
                                | ({"front"} if "front" in sec.data["goals"][0] else set()))
    assert sec.data["findings"][0]["status"] == "shown"
    # the goals table: the tuned design's row is its in-sample values, its verdict the one GoalValues gives
    gv = runs.goals[0][1]
    cells = [("n/a" if v != v else f"{v:.3g}") for v in (gv.normalised[g.name] for g in gv.goals.goals)]
    cells = [f"**{c}**" if g.hard and gv.normalised[g.name] > 1 else c for c, g in zip(cells, gv.goals.goals)]
    verdict = "met" if gv.met else "missed: " + ", ".join(gv.unmet)
    assert f"| `{d.name}` | tuned (in sample) | " + " | ".join(cells) + f" | {verdict} |" in sec.markdown
    assert runs.goals[1][1] is runs.validation.goals and runs.validation.goals.plants[0].startswith("drawn plant")
    import matplotlib.pyplot as plt
    plt.close("all")


def _sentences(ctx, res, **changes) -> str:
    return _shown(ctx, res, dataclasses.replace(res.findings[0], **changes))


def _shown(ctx, res, findings) -> str:
    return render(ctx, dataclasses.replace(res, findings=[findings])).markdown


def test_verdicts_follow_the_numbers(two_joint):
    """tuned_findings on fabricated inputs: each verdict flips with its number, and the text with the verdict."""
    from udesmc.studies.report_data import tuned_findings

    _, _, _, ctx, res = two_joint
    f, t = res.findings[0], res.tuned[0]
    name = f.roles["tuned"]
    o = f.outcomes[name]
    whole = float(np.max(o.limit_window_percent["whole"]))
    base = dict(tuned=t, origin="given", file="tuned.toml", design_file="designs/tuned.toml", tuned_run=o,
                configured=None, grid={}, margins=np.array(f.margins_1_s), robust_rows=np.array([[v] * 2 for v in
                                                                                                    f.robust_largest_percent]))
    for lower, within in ((whole / 1.5, True), (whole / 2.5, False)):
        b = {"whole": dataclasses.replace(f.brackets["whole"], lower_row_percent=lower, achievable_row_percent=None)}
        g = tuned_findings(**base, brackets=b)
        assert g.within_bound_factor is within and g.whole_over_lower == pytest.approx(whole / lower)
        md = _shown(ctx, res, g)
        assert (f"{g.whole_over_lower:.3g} times the torque limit's lower bound" in md)
        assert ("**not** within 2 times it" in md) is (not within)
    # a grid design that does better, a robust run that leaves the bounds, a record that disagrees, a margin missed
    better = dataclasses.replace(o, name="grid", largest_percent=0.5 * o.largest_percent)
    rows = np.array([[v] * 2 for v in f.robust_largest_percent])
    rows[1] = np.inf
    g = tuned_findings(**{**base, "grid": {"grid": better}, "robust_rows": rows}, brackets=f.brackets)
    assert g.beats_grid is False and g.over_grid == pytest.approx(2.0) and g.best_grid == "grid"
    assert g.robust_within_bounds is False and g.reproduces_record is False
    md = _shown(ctx, res, g)
    assert "2 times the best grid design's (grid" in md and "**not better**" in md
    assert "**some run left the bounds**" in md and "**does not reproduce**" in md
    strict = dataclasses.replace(t, options=dataclasses.replace(t.options, margin=f.worst_margin_1_s + 1.0))
    g = tuned_findings(**{**base, "tuned": strict}, brackets=f.brackets)
    assert g.meets_margin is False
    md = _shown(ctx, res, g)
    assert f"**Not** every plant keeps the margin {g.required_margin_1_s:g} 1/s" in md and "| **no** |" in md
    unsettled = _sentences(ctx, res, improvement_last_half_percent=5.0, settled=False)
    assert "fell by 5 %: **not settled**" in unsettled


def test_without_a_tuned_design_for_the_robot_the_section_says_how_to_make_one(two_joint):
    robot, scen, _, ctx, _ = two_joint
    bare = ReportContext(params_path=str(robot), scenario_path=str(scen), sections=("design",))
    res = compute(bare)
    assert [x.status for x in res.findings] == ["none"] and res.tuned == []
    sec = render(bare, res)
    md = sec.markdown
    assert md.count("\n\n") == 0 and "No tuned design was given" in md
    assert f"udesmc tune --params {robot} --scenario {scen} --design START --out tuned.toml" in md
    assert f"udesmc report --params {robot} --scenario {scen} --tuned tuned.toml" in md
    assert not sec.figures and not sec.files


def test_a_design_tuned_for_another_scenario_is_not_shown(two_joint, tmp_path):
    robot, scen, out, _, _ = two_joint
    other = tmp_path / "other.toml"
    other.write_text(scen.read_text(encoding="utf-8").replace("duration = 2.0", "duration = 1.8"), encoding="utf-8")
    ctx = ReportContext(params_path=str(robot), scenario_path=str(other), tuned_paths=(str(out),), sections=("design",))
    res = compute(ctx)
    f = res.findings[0]
    assert f.status == "mismatch" and f.mismatch == ("scenario",)
    md = render(ctx, res).markdown
    assert md.count("\n\n") == 0
    assert f"The tuned design `{out}` is not shown: it was tuned for another scenario" in md
    assert "--out tuned.toml" in md and "--tuned tuned.toml" in md


def test_the_shipped_design_belongs_to_the_embedded_configuration_and_reproduces_its_record(tmp_path):
    """The package's tuned design: its record's fingerprint is the embedded robot's and scenario's; re-run (not
    from the shared cache), its scenario run is an independent engine run's and its robust set and margin the
    record's."""
    from udesmc.config import data_path, load_scenario
    from udesmc.model import load
    from udesmc.report.design import SHIPPED, tuned_runs
    from udesmc.sim.design import design_setup, prepared
    from udesmc.sim.engine import run
    from udesmc.sim.scenario import prepare
    from udesmc.studies.report_data import REPRODUCED_RTOL
    from udesmc.studies.tune import load_tuned

    setup = prepare(load_scenario(), load())
    shaped = []
    for rel in SHIPPED:
        t = load_tuned(data_path(rel))
        assert t.mismatch(setup) == ()
        runs, hit = tuned_runs(setup, t, folder=tmp_path)
        assert not hit and tuned_runs(setup, t, folder=tmp_path)[1]
        d = t.design
        ss, st = design_setup(d, setup), d.structure
        study = run(ss, [prepared(d, ss).controller], keep_going=True, estimator_torque=st.estimator_torque,
                    anti_windup=st.anti_windup, reference_shapes=[(st.reference_window, st.reference_start)])
        np.testing.assert_allclose(runs.outcome.table5_percent, study[d.name].metrics.ratio_percent, rtol=RTOL)
        np.testing.assert_allclose(runs.robust_rows.max(axis=1), t.largest_percent, rtol=REPRODUCED_RTOL)
        assert float(runs.margins.min()) == pytest.approx(t.margin, rel=REPRODUCED_RTOL)
        assert t.options.robust == 3 and t.history.shape == (t.record["generations"], 2)
        shaped.append(d.structure.reference_window > 0.0)
    assert shaped == [False, True]                  # the paper's architecture, then the labelled extension


def test_cli_refuses_bad_tuned_input_without_a_traceback(two_joint, tmp_path):
    """A missing record, a malformed one, and a design of another robot (the paper's six joints): exit code 2, the
    file and the key named, no traceback, nothing written."""
    _, _, out, _, _ = two_joint
    lone = tmp_path / "lone.toml"
    lone.write_bytes(out.read_bytes())
    broken = tmp_path / "broken.toml"
    broken.write_bytes(out.read_bytes())
    (tmp_path / "broken.json").write_text("[1, 2", encoding="utf-8")
    cases = {"lone": ([str(lone)], [str(lone), "record"]), "broken": ([str(broken)], ["broken.json", "<json>"]),
             "robot": ([str(out)], [str(out), "gains.lam", "expected 6 numbers"])}
    procs = {k: subprocess.Popen([sys.executable, "-m", "udesmc", "report", "--section", "design", "--tuned", *argv,
                                  "--out", str(tmp_path / f"out_{k}"), "--quiet"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
             for k, (argv, _) in cases.items()}
    for k, p in procs.items():
        _, err = p.communicate(timeout=300)
        assert p.returncode == 2, (k, err)
        assert "Traceback" not in err and all(s in err for s in cases[k][1]), (k, err)
        assert not (tmp_path / f"out_{k}").exists()


def test_several_tuned_designs_each_get_their_part_and_a_summary_and_the_extension_is_labelled(two_joint):
    robot, scen, out, _, first = two_joint
    second = out.parent / "shaped.toml"
    r = _cli("tune", "--params", str(robot), "--scenario", str(scen), "--out", str(second), "--budget", "4",
             "--popsize", "4", "--robust", "1", "--seed", "3", "--quiet", "--keep-shaping", "--reference-window", "0.2",
             "--reference-start", "0.1", "--name", "shaped")
    assert r.returncode == 0, r.stderr
    ctx = ReportContext(params_path=str(robot), scenario_path=str(scen), tuned_paths=(str(out), str(second)),
                        sections=("tracking", "design"))
    res = compute(ctx)
    assert [f.name for f in res.findings] == ["tuned-smc-ude", "shaped"]
    assert [f.shaped for f in res.findings] == [None, (0.2, 0.1)]
    assert res.findings[0] == first.findings[0]           # the first design's numbers do not depend on the second
    sec = render(ctx, res)
    md = sec.markdown
    assert "## tuned-smc-ude" in md and "## shaped" in md and "### On the scenario" in md
    assert md.count("**Beyond the paper.**") == 1 and md.index("**Beyond the paper.**") > md.index("## shaped")
    for f in res.findings:
        o = f.outcomes[f.roles["tuned"]]
        assert f"| {f.name} | " in md and f"{o.largest_percent:.3g} %" in md
    assert ("beyond the paper: tracks shaped references (a centred moving average of 0.2 s over the whole trajectory, "
            "blended in from rest over 0.1 s)") in md
    # what the shaping gives and what the tuning gives: only for the shaped design, the offset from its references
    from udesmc.studies.shaping import sinc_offset

    plain, shaped = res.findings
    assert plain.shaping is None and plain.start_shaped is None and plain.own_error_percent is None
    w = ctx.scenario.reference.frequency
    assert shaped.shaping["sinc_percent"] == pytest.approx(100.0 * sinc_offset(w, 0.2), rel=1e-12)
    assert shaped.start_shaped is not None and shaped.start_plain is not None
    assert shaped.start_shaped.name.endswith(", shaped") and shaped.start_plain.name.endswith(", references")
    assert set(shaped.own_error_percent) == set(shaped.shaping["window_percent"])
    assert md.count("### What the shaping gives and what the tuning gives") == 1
    assert md.index("### What the shaping gives and what the tuning gives") > md.index("## shaped")
    # in-sample beside out-of-sample: the validation on plants drawn with a seed the tune did not use
    for f in res.findings:
        assert f.validation["plants"] == 50 and f.validation["seed"] == f.seed + 1000
        assert f.structure and f.structure in md
    assert "(in-sample" in md and "## Plants the tune never saw (out of sample)" in md
    assert "an open-loop optimal torque on the exactly known plant" in md
    assert {k for k in sec.figures if k.startswith("convergence")} == {"convergence", "convergence_2"}
    assert "convergence_2" in md
    for i, suffix in enumerate(("", "_2")):             # each tuned design its own goals figures
        n = len(res.goals[i].traces)
        assert {k for k in sec.figures if k.startswith(f"goals{suffix}_") and k.count("_") == 1 + bool(suffix)} == \
            {f"goals{suffix}_{j + 1}" for j in range(n)}
    assert set(sec.files) == {"designs/tuned.toml", "designs/tuned.json", "designs/shaped.toml", "designs/shaped.json"}
    import matplotlib.pyplot as plt
    plt.close("all")


def test_the_result_is_plain_json_with_the_copied_files_as_text(two_joint):
    from conftest import assert_plain_json

    res = two_joint[-1]
    d = assert_plain_json(res.to_dict())
    assert d["files"] == {k: v.decode("utf-8") for k, v in res.files.items()} and d["files"]
    assert [t["design"]["name"] for t in d["tuned"]] == [t.design.name for t in res.tuned]
