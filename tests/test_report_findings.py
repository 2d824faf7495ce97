"""The report's findings: verdict fields computed before rendering, on the paper's robot and on another robot,
and rendered text that follows the fields."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from udesmc.config import load_gains, load_scenario
from udesmc.studies.report_data import (PHASES, claims, is_paper_configuration, paper_configuration_reason,
                                        phase_windows, start_stop_peaks)


def _short_scenario(n_joints: int | None = None) -> str:
    src = open(load_scenario().source, encoding="utf-8").read()
    src = src.replace("duration = 16.0", "duration = 1.5").replace("stop_time = 12.0", "stop_time = 0.5")
    if n_joints is not None:
        src = src.replace("n_joints = 6", f"n_joints = {n_joints}")
        shapes = ", ".join(('"sin"', '"one_minus_cos"')[j % 2] for j in range(n_joints))
        src = src.replace('shape = ["sin", "sin", "sin", "one_minus_cos", "one_minus_cos", "one_minus_cos"]',
                          f"shape = [{shapes}]")
        src = src.replace("amplitude = [0.03, 0.01, 0.003, 0.03, 0.01, 0.003]",
                          "amplitude = [" + ", ".join("0.01" for _ in range(n_joints)) + "]")
    return src


def _gains(n_joints: int) -> str:
    lst = lambda v: "[" + ", ".join(str(v) for _ in range(n_joints)) + "]"  # noqa: E731
    poles = "[" + ", ".join("[-20.0, -55.0]" for _ in range(n_joints)) + "]"
    return (f"[smc_ude]\nlam = {lst(7.0)}\neta0 = 0.1\nD = 0.005\ntf = 0.05\nobserver_poles = {poles}\n"
            f"[smc]\nlam = {lst(25.0)}\neta0 = 1.5\nD = 0.0\n"
            f"[pd_ude]\nkp = {lst(12.0)}\nkd = 15.0\ntf = 0.05\nobserver_poles = {poles}\n")


# --- pure computations -----------------------------------------------------------------------------------
def test_start_peak_per_joint_from_its_own_reference():
    """A (1 - cos) joint starts at rest: start peak 0 (the old report applied the sine joints' rate to it);
    its transient is at the stop. Both checked against an ODE solution of (s + lam)(s + eta0) e = 0."""
    from scipy.integrate import solve_ivp

    from udesmc.config.reference import reference

    sc = load_scenario()
    g = load_gains().smc_ude
    p = start_stop_peaks(lambda t: reference(sc.reference, t), sc.reference.amplitude, g.lam, g.eta0,
                         sc.reference.stop_time)
    shapes = sc.reference.shape
    for j, shape in enumerate(shapes):
        if shape == "one_minus_cos":
            assert p.start_peak_percent[j] == 0.0 and p.initial_rate_rad_s[j] == 0.0
            assert p.stop_peak_percent[j] > 1.0
        else:
            assert p.start_peak_percent[j] > 10.0
    eta0, A = g.eta0[0], 0.2
    for lam_j, edot0, got in ((g.lam[0], -p.initial_rate_rad_s[0], p.start_peak_percent[0]),
                              (g.lam[3], p.stop_rate_jump_rad_s[3], p.stop_peak_percent[3])):
        sol = solve_ivp(lambda t, x: [x[1], -lam_j * eta0 * x[0] - (lam_j + eta0) * x[1]], (0, 60), [0.0, edot0],
                        rtol=1e-10, atol=1e-13, dense_output=True)
        tt = np.linspace(0, 60, 200001)
        np.testing.assert_allclose(100 * np.max(np.abs(sol.sol(tt)[0])) / A, got, rtol=1e-6)
    # the audit's corrected figures for joints 4-6 at the stop (8.7, 9.9, 9.9 %)
    np.testing.assert_allclose(p.stop_peak_percent[3:], [8.73, 9.92, 9.92], atol=0.01)


@pytest.mark.parametrize("e0, edot0", [(0.0, -0.25), (0.0, 0.2), (-0.1, 0.3)])
def test_start_stop_peak_with_a_double_root(e0, edot0):
    """lam == eta0 (the derived designs give it): the peak of (s + lam)^2 e = 0, against an ODE solution."""
    from scipy.integrate import solve_ivp

    lam = 2.0
    p = start_stop_peaks(lambda t: (np.full((1, 1), -e0), np.full((1, 1), -edot0), np.zeros((1, 1))), [1.0],
                         [lam], [lam], 1.0)
    sol = solve_ivp(lambda t, x: [x[1], -lam * lam * x[0] - 2 * lam * x[1]], (0, 40), [e0, edot0], rtol=1e-10,
                    atol=1e-13, dense_output=True)
    want = 100 * np.max(np.abs(sol.sol(np.linspace(0, 40, 400001))[0]))
    np.testing.assert_allclose(p.start_peak_percent[0], want, rtol=1e-6)


def test_phase_windows_cover_the_run_once():
    sc = load_scenario()
    w = phase_windows(sc.reference, sc.duration)
    assert tuple(w) == PHASES
    assert w["start"] == (0.0, 3.0) and w["tracking"] == (3.0, 12.0) and w["stop"] == (12.0, 16.0)


def test_paper_configuration_is_decided_in_one_place(tmp_path):
    """One rule (udesmc.studies.defaults.is_paper_configuration): the report's and the Configuration's answers agree."""
    from udesmc.config import load_robot
    from udesmc.config.design import load_designs
    from udesmc.studies.defaults import configuration

    params, designs, sc = load_robot(), load_designs(), load_scenario()
    assert is_paper_configuration(params, sc, designs) and configuration().is_paper
    short = tmp_path / "short.toml"
    short.write_text(_short_scenario())
    reason = paper_configuration_reason(params, load_scenario(short), designs)
    assert reason.startswith("the scenario is not the paper's")
    assert configuration(None, str(short)).is_paper is False
    other = [dataclasses.replace(d, eta0=(0.2,) * 6) if d.kind == "smc-ude" else d for d in designs]
    assert not is_paper_configuration(params, sc, other)
    assert paper_configuration_reason(params, sc, other).startswith("the designs are not the paper's")
    # names aside, the paper's gains file gives the paper's designs
    gains = tmp_path / "gains.toml"
    gains.write_text(open(load_gains().source, encoding="utf-8").read())
    assert configuration(None, None, (), str(gains)).is_paper


def test_per_joint_formatting_collapses_equal_values():
    from udesmc.report.format import per_joint

    assert per_joint([-0.1] * 6, "{:g}", "1/s") == "-0.1 1/s on every joint"
    assert per_joint([1.0, 2.0], "{:g}", "s") == "1, 2 s (joints 1-2)"


# --- sections on another robot (one arm, two links; short scenario) ------------------------------------
@pytest.fixture(scope="module")
def two_joint(robot_files, tmp_path_factory):
    import matplotlib
    matplotlib.use("Agg")
    from udesmc.report import ReportContext
    from udesmc.report import stability, tracking

    d = tmp_path_factory.mktemp("two")
    (d / "gains.toml").write_text(_gains(2))
    (d / "scenario.toml").write_text(_short_scenario(2))
    ctx = ReportContext(params_path=str(robot_files["one_arm_two_links"]), gains_path=str(d / "gains.toml"),
                        scenario_path=str(d / "scenario.toml"))
    s_study, s_find = stability.compute(ctx)
    runs = tracking.compute(ctx)
    return ctx, s_study, s_find, runs


def test_stability_verdicts_on_a_two_joint_robot(two_joint):
    ctx, study, f, _ = two_joint
    assert f.n_joints == 2 and f.eq39_confirmed and not f.asymptotic and f.eq39_rightmost_real_1_s == 0.0
    # the filter joint by its rule, not a fixed index
    assert 1 <= f.filter_joint <= 2 and f.filter_joint_rule
    assert study.design == "gains-smc-ude" and study.design_loop_label == "gains-smc-ude, b paper"
    paper = next(v for v in f.loops if v.name == "gains-smc-ude, b paper")
    assert paper.stable == f.paper_loop_robust == (paper.deciding_real_part_1_s < 0)
    sec = __import__("udesmc.report.stability", fromlist=["render"]).render(ctx, study, f)
    md = sec.markdown
    assert f"Shown for joint {f.filter_joint} ({f.filter_joint_rule})" in md
    assert ("**confirmed** for every joint" in md) == f.eq39_confirmed
    assert ("marginal, not asymptotic" in md) == (not f.asymptotic)
    assert ("unstable coupled loop" in md) == (not f.paper_loop_robust)


def test_tracking_verdicts_on_a_two_joint_robot(two_joint):
    from udesmc.report.tracking import render

    ctx, _, _, runs = two_joint
    f = runs.findings
    assert f.n_joints == 2 and not f.paper_configuration and f.paper_table5_percent is None
    assert "the robot, the scenario and the designs are not the paper's" in f.not_comparable_reason
    assert f.roles == {"smc": "gains-smc", "pd-ude": "gains-pd-ude", "smc-ude": "gains-smc-ude"}
    for name, o in f.outcomes.items():
        assert o.largest_phase in PHASES and len(o.table5_percent) == 2
        assert o.largest_percent == max(o.table5_percent)
        assert o.largest_phase == max(PHASES, key=lambda p: o.phase_percent[p][o.largest_joint - 1])
        assert 0.0 <= o.at_limit_fraction_percent <= 100.0
    rows = np.array([f.outcomes[k].table5_percent for k in f.outcomes])
    assert list(f.winner_per_joint) == [list(f.outcomes)[i] for i in rows.argmin(axis=0)]
    assert f.ranking_claim_holds == (f.smc_ude_joints_won == 2)
    assert {v.estimator_torque for v in f.estimator_variants} == {"commanded", "saturated"}
    # the joint whose reference is A (1 - cos w t) starts at rest
    assert f.peaks.start_peak_percent[1] == 0.0
    md = render(ctx, runs).markdown
    assert "(paper)" not in md and "The paper's rows are not shown" in md
    assert ("Yes: SMC + UDE has the smallest entry on every joint" in md) == f.ranking_claim_holds
    assert f"no controller with abs(tau_i) <= 10 N m can do better than {f.bound.row_percent:.2f} %" in md
    assert "worst error at" not in md and "each joint alone could be held" not in md
    cl = {c.claim: c for c in claims(None, f)}
    assert cl["Table 5 values"].holds is None and cl["Table 5 values"].verdict == "not comparable"


def test_every_row_stands_beside_the_torque_limit_bracket(two_joint):
    """Each row's entries over the bracket's windows (computed here from the run's own errors) stand beside the
    bracket [lower bound, achievable]; without a cached optimal-control result the achievable side says so."""
    from udesmc.report.tracking import _against_limit, _table5
    from udesmc.studies.bound import tracking_torque
    from udesmc.studies.report_data import LIMIT_WINDOWS, limit_span

    ctx, _, _, runs = two_joint
    f = runs.findings
    assert set(f.brackets) == set(LIMIT_WINDOWS)
    sc = runs.setup.scenario
    amp = np.asarray(sc.reference.amplitude, dtype=float)
    for name, o in f.outcomes.items():
        r = runs.study[name]
        for w in LIMIT_WINDOWS:
            t0, t1 = limit_span(sc, w)
            # half-open [t0, t1) but for the window that ends the run, as the bound counts its samples
            keep = (r.t >= t0) & ((r.t < t1) if t1 < sc.duration - 1e-9 else (r.t <= t1))
            want = 100.0 * np.abs(r.error[keep]).max(axis=0) / amp
            np.testing.assert_allclose(o.limit_window_percent[w], want, rtol=1e-12, err_msg=f"{name} {w}")
    for w, b in f.brackets.items():
        assert b.window == w and 0.0 <= b.lower_row_percent and len(b.lower_per_joint_percent) == 2
        # no controller does better on a row than on its hardest joint alone
        assert b.lower_row_percent >= max(b.lower_per_joint_percent) - 1e-9
    # the tracking phase (3/4 of the references' active time, from the reference): [0, 0] where the torque that
    # holds the joints on the references stays within the limit
    tr = f.brackets["tracking"]
    assert tr.window_s == (0.25 * sc.reference.stop_time, sc.reference.stop_time)
    need = tracking_torque(runs.setup, tr.window_s)
    assert tr.reference_torque_Nm == pytest.approx(need, rel=1e-12)
    assert (tr.achievable_row_percent == 0.0) is (need <= runs.setup.saturation)
    assert tr.lower_row_percent == 0.0
    text = "\n".join(_table5(runs))
    assert ("torque limit: no controller does better, each joint alone (whole run; a first-order linear programme "
            "along the references, from rest at t = 0 s)") in text
    for name, o in f.outcomes.items():
        whole = max(o.limit_window_percent["whole"])
        assert f"{whole:.3g} % ({whole / f.brackets['whole'].lower_row_percent:.3g}x" in text, name
    if f.brackets["whole"].achievable_row_percent is None:
        assert "not computed] %" in text and "The achievable side:" in text
    # a bracket with an achievable side gives both ratios
    b = dataclasses.replace(f.brackets["stop"], achievable_row_percent=2.0 * f.brackets["stop"].lower_row_percent)
    g = dataclasses.replace(f, brackets={"stop": b})
    o = next(iter(f.outcomes.values()))
    v = max(o.limit_window_percent["stop"])
    line = next(x for x in _against_limit(g, [("row", o)]) if x.startswith("| run"))
    assert f"{v:.3g} % ({v / b.lower_row_percent:.3g}x / {v / b.achievable_row_percent:.3g}x)" in line


def test_rendered_sentences_follow_a_flipped_verdict(two_joint):
    """Flip verdicts in the findings: the rendered sentences and the summary follow the fields, not the default."""
    from udesmc.report.index import _claims_table
    from udesmc.report.tracking import _designs, _ranking

    _, _, _, runs = two_joint
    f = runs.findings
    won = dataclasses.replace(f, ranking_claim_holds=True, smc_ude_joints_won=2, winner_per_joint=(f.roles["smc-ude"],) * 2)
    lost = dataclasses.replace(f, ranking_claim_holds=False, smc_ude_joints_won=1)
    text_won = "\n".join(_ranking(dataclasses.replace(runs, findings=won)))
    text_lost = "\n".join(_ranking(dataclasses.replace(runs, findings=lost)))
    assert "Yes: SMC + UDE has the smallest entry on every joint" in text_won and "No:" not in text_won
    assert "No: SMC + UDE has the smallest entry on 1 of 2 joints" in text_lost
    assert "| Table 5 ranking: SMC + UDE best on every joint | yes (holds)" in _claims_table(claims(None, won))
    assert "| Table 5 ranking: SMC + UDE best on every joint | **no** (fails)" in _claims_table(claims(None, lost))
    if f.designs:
        d = f.designs[0]
        gone = dataclasses.replace(d, run=dataclasses.replace(d.run, diverged=True, diverged_at_s=0.7))
        flipped = dataclasses.replace(f, designs=(gone,) + f.designs[1:], best_design=d.name)
        text = "\n".join(_designs(dataclasses.replace(runs, findings=flipped)))
        assert f"**{d.name}** left the bounds" in text and "yes, at t = 0.7 s" in text


# --- reproducible output and progress --------------------------------------------------------------------
def test_report_is_byte_identical_when_regenerated(tmp_path):
    from udesmc.report import ReportContext, write_report

    a, b = tmp_path / "a", tmp_path / "b"
    write_report(ReportContext(sections=("model",)), a)
    write_report(ReportContext(sections=("model",)), b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files and files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_progress_goes_through_a_callback_and_json_silences_it(tmp_path):
    from udesmc.report import ReportContext, write_report

    seen = []
    write_report(ReportContext(sections=("model",)), tmp_path / "r", progress=lambda *a: seen.append(a))
    # compute, then render (all sections' figures together), then done
    assert seen[0] == ("model", "start", 0, 1) and seen.index(("figures", "all sections", 0, 1)) > 0
    assert seen[-1] == ("figures", "done", 1, 1)
    assert all(s[0] in ("model", "figures") for s in seen)
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--section", "model", "--json", "--out",
                        str(tmp_path / "j")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--section", "model", "--out", str(tmp_path / "p")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "model" in r.stderr and "model" in r.stdout
