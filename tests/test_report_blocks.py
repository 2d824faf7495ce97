"""The blocks section on any robot: computed from the report's designs, verdicts first, then rendered.

* A one-arm, two-link robot with its derived designs and a short derived scenario: the diagram is the
  derived SMC + UDE's loop; every count in the findings equals the count taken here from the study's rows;
  the text states those counts; the section's data holds no wall times.
* Flipped findings change the rendered sentence (the text follows the fields, not the default outcome).
* Designs without blocks (torque allocation) or without a window after the stop: the section says so.
"""

from __future__ import annotations

import dataclasses

import pytest

pytest.importorskip("control")

from udesmc.report import ReportContext  # noqa: E402
from udesmc.report.blocks import compute, render  # noqa: E402


@pytest.fixture(scope="module")
def two_joint_blocks(robot_files, tmp_path_factory):
    import re

    from udesmc.config.scenario import scenario_to_toml
    from udesmc.studies.defaults import derived_scenario
    from udesmc.model import load

    robot = load(robot_files["one_arm_two_links"])
    sc = dataclasses.replace(derived_scenario(robot.params), duration=2.0)
    sc = dataclasses.replace(sc, reference=dataclasses.replace(sc.reference, stop_time=1.0))
    path = tmp_path_factory.mktemp("blocks") / "short.toml"
    path.write_text(scenario_to_toml(sc), encoding="utf-8")
    ctx = ReportContext(params_path=str(robot_files["one_arm_two_links"]), scenario_path=str(path),
                        sections=("blocks",))
    assert re.match("derived", ctx.designs[0].name)
    return ctx, compute(ctx)


def test_blocks_section_on_a_two_joint_robot(two_joint_blocks):
    ctx, res = two_joint_blocks
    f, study = res.findings, res.study
    assert f.loop_kind == "smc-ude" and f.loop_design.startswith("derived") and res.loop.nstates == 2 * 5 + 3 * 2
    for m in ("decoupled", "full"):
        rows = [r for r in study.rows if r.model == m]
        assert f.rows_count[m] == len(rows) == 2 * 2                 # two designs with a UDE, two joints
        assert f.holds_count[m] == sum(r.holds for r in rows)
        assert f.cycles_present[m] == sum(r.measured.present for r in rows)
    assert set(f.skipped) == {d.name for d in ctx.designs if d.kind == "smc"}
    sec = render(ctx, res)
    for m in ("decoupled", "full"):
        assert f"{m} model {f.holds_count[m]} of {f.rows_count[m]}" in sec.markdown
    assert set(sec.figures) == {"diagram", "describing_function"}

    def keys(o):
        if isinstance(o, dict):
            for k, v in o.items():
                yield k
                yield from keys(v)
        elif isinstance(o, list):
            for v in o:
                yield from keys(v)

    assert not [k for k in keys(sec.data) if "wall" in k or k.startswith("compute")]
    for fig in sec.figures.values():
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_rendered_counts_follow_the_findings(two_joint_blocks):
    ctx, res = two_joint_blocks
    f = res.findings
    flipped = dataclasses.replace(f, holds_count={m: f.rows_count[m] - v for m, v in f.holds_count.items()})
    md = render(ctx, dataclasses.replace(res, findings=flipped)).markdown
    for m in f.rows_count:
        assert f"{m} model {f.rows_count[m] - f.holds_count[m]} of {f.rows_count[m]}" in md


def test_no_blocks_and_no_window_are_said(two_joint_blocks, tmp_path):
    from udesmc.config.design import design_to_toml
    from udesmc.config.scenario import scenario_to_toml

    ctx, _ = two_joint_blocks
    alloc = [dataclasses.replace(d, structure=dataclasses.replace(d.structure, torque="allocate"))
             for d in ctx.designs]
    dfile = tmp_path / "alloc.toml"
    dfile.write_text(design_to_toml(alloc), encoding="utf-8")
    sc = dataclasses.replace(ctx.scenario, reference=dataclasses.replace(ctx.scenario.reference,
                                                                         stop_time=ctx.scenario.duration))
    sfile = tmp_path / "nostop.toml"
    sfile.write_text(scenario_to_toml(sc), encoding="utf-8")
    other = ReportContext(params_path=ctx.params_path, scenario_path=str(sfile), design_paths=(str(dfile),),
                          sections=("blocks",))
    res = compute(other)
    assert res.loop is None and "torque allocation" in res.findings.no_loop_reason
    sec = render(other, res)
    assert "No block diagram" in sec.markdown and "torque allocation" in sec.markdown
    assert "do not stop before the end of the run" in sec.markdown and not sec.figures


def test_the_result_is_plain_json_with_the_loop_as_its_blocks(two_joint_blocks):
    from conftest import assert_plain_json
    from udesmc.report.blocks import block_rows

    _, res = two_joint_blocks
    d = assert_plain_json(res.to_dict())
    assert d["loop"] == res.loop.name and d["blocks"] == block_rows(res.loop)
    assert len(d["blocks"]) == len(res.loop.syslist)
    assert [r["signal"] for r in d["rows"]] == [r.signal for r in res.rows]
    assert d["study"] == res.study.to_dict() and d["findings"] == res.findings.to_dict()
