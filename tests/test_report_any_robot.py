"""``udesmc report`` for robots other than the paper's, end to end through the command line: only --params and a
short scenario; the paper's Table 5 values are "not comparable"; a design file of the derived designs gives the
same report byte for byte; the report's sound designs, as the design files it writes, are reproduced exactly by
``udesmc simulate --design``."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import robot_toml

#: one arm of one link; two arms of one and two links; three arms of one link
STRUCTURES = {"one_link": (1,), "arms_of_one_and_two": (1, 2), "three_arms_one_link": (1, 1, 1)}
DURATION, STOP = 1.0, 0.5   # s: a short scenario


def _env():
    return dict(os.environ, MPLBACKEND="Agg")


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "udesmc", *args], capture_output=True, text=True, timeout=timeout,
                          env=_env())


def _all(commands: dict, timeout=900) -> dict:
    """Run the udesmc commands {key: argv} side by side (the machine's cores); {key: (returncode, stderr)}."""
    procs = {k: subprocess.Popen([sys.executable, "-m", "udesmc", *argv], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True, env=_env()) for k, argv in commands.items()}
    return {k: (p.wait(timeout=timeout), p.stderr.read()) for k, p in procs.items()}


def _shorten(path: Path) -> Path:
    """The scenario `udesmc init` wrote, with a shorter run and an earlier stop of the references."""
    text = path.read_text(encoding="utf-8")
    text, n1 = re.subn(r"^duration = [0-9.]+", f"duration = {DURATION}", text, flags=re.M)
    text, n2 = re.subn(r"^stop_time = [0-9.]+", f"stop_time = {STOP}", text, flags=re.M)
    assert n1 == n2 == 1, text
    out = path.with_name("short.toml")
    out.write_text(text, encoding="utf-8")
    return out


#: The robot whose report is also made from a design file of its derived designs.
TWICE = "arms_of_one_and_two"


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> dict:
    """{name: (robot file, short scenario, report folder)}: `udesmc init`, shortened, then `udesmc report`;
    and under "design file" the report of TWICE from `--design` D, D the designs derived for its short scenario
    (written by the library as `udesmc init` writes them: init derives for the full scenario it writes)."""
    from udesmc.config.design import design_to_toml
    from udesmc.studies.defaults import configuration

    root = Path(tmp_path_factory.mktemp("report_any_robot"))
    robots = {}
    for name, structure in STRUCTURES.items():
        (root / name).mkdir()
        robots[name] = root / name / "robot.toml"
        robots[name].write_text(robot_toml(structure))
    done = _all({name: ["init", "--params", str(r), str(root / name / "init")] for name, r in robots.items()})
    assert all(rc == 0 for rc, _ in done.values()), done
    scenarios = {name: _shorten(root / name / "init" / "scenario.toml") for name in robots}
    cfg = configuration(str(robots[TWICE]), str(scenarios[TWICE]))
    assert cfg.derived == ("designs",)
    design = root / TWICE / "derived_design.toml"
    design.write_text(design_to_toml(cfg.designs, "the designs derived for the short scenario"), encoding="utf-8")
    commands = {name: ["report", "--params", str(robots[name]), "--scenario", str(scenarios[name]),
                       "--out", str(root / name / "report"), "--quiet"] for name in robots}
    commands["design file"] = ["report", "--params", str(robots[TWICE]), "--scenario", str(scenarios[TWICE]),
                               "--design", str(design), "--out", str(root / TWICE / "report_from_design"), "--quiet"]
    done = _all(commands)
    for k, (rc, err) in done.items():
        assert rc == 0 and "Traceback" not in err, (k, err)
    out = {name: (robots[name], scenarios[name], root / name / "report") for name in robots}
    out["design file"] = (robots[TWICE], scenarios[TWICE], root / TWICE / "report_from_design")
    return out


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_report_for_any_robot_says_table5_values_are_not_comparable(name, reports):
    robot, scenario, folder = reports[name]
    K = sum(STRUCTURES[name])
    index = (folder / "index.md").read_text(encoding="utf-8")
    row = next(line for line in index.splitlines() if line.startswith("| Table 5 values |"))
    assert "not comparable" in row and "the robot" in row and "not the paper's" in row
    assert "`derived-smc`, `derived-pd-ude`, `derived-smc-ude`" in index
    tracking = json.loads((folder / "tracking.json").read_text(encoding="utf-8"))["findings"]
    assert tracking["n_joints"] == K and tracking["paper_configuration"] is False
    assert tracking["paper_table5_percent"] is None and tracking["values_reproduced"] is None
    assert tracking["roles"] == {"smc": "derived-smc", "pd-ude": "derived-pd-ude", "smc-ude": "derived-smc-ude"}
    for o in tracking["outcomes"].values():
        assert len(o["table5_percent"]) == K
    stability = json.loads((folder / "stability.json").read_text(encoding="utf-8"))["findings"]
    assert stability["n_joints"] == K
    md = (folder / "tracking.md").read_text(encoding="utf-8")
    assert "(paper) |" not in md and "The paper's rows are not shown" in md


def test_design_file_of_the_derived_designs_gives_the_same_report(reports):
    """`report --params R --scenario S --design D` with D the designs derived for S = `report --params R --scenario S`."""
    folder, again = reports[TWICE][2], reports["design file"][2]
    a = sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())
    b = sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    assert a == b and Path("designs/sound-diagonal-b.toml") in a and Path("index.md") in a
    for rel in a:
        # the commands the report suggests carry its own --design; everything else is byte for byte the same
        # (and index.md says which files were given and which derived)
        given = f" --design {reports['design file'][2].parent / 'derived_design.toml'}".encode()
        a_bytes, b_bytes = (folder / rel).read_bytes(), (again / rel).read_bytes().replace(given, b"")
        if rel == Path("index.md"):
            a_bytes, b_bytes = (re.sub(rb"(?m)^The robot is not the paper's.*$", b"",
                                       re.sub(rb"(?m)^The derived designs are bounded.*\n\n", b"", x))
                                for x in (a_bytes, b_bytes))
        assert a_bytes == b_bytes, rel
    assert "the report's designs are the ones" in (folder / "index.md").read_text(encoding="utf-8")
    assert "its scenario and designs are the files given" in (again / "index.md").read_text(encoding="utf-8")


def _as_report_writes(key: str, value):
    """`value` under `key` as the report's JSON holds it (:func:`udesmc.report.writer.report_json`)."""
    from udesmc.report.writer import report_json

    return json.loads(report_json({key: value}))[key]


@pytest.mark.parametrize("kind", ["coupled", "diagonal"])
def test_simulate_with_the_reports_design_file_reproduces_its_run(kind, reports):
    """The design file the report writes for a sound design: `udesmc simulate --design` gives its Table 5 row and
    measures exactly as the report writes them (no tolerance: the same values, at the report's JSON digits)."""
    robot, scenario, folder = reports[TWICE]
    doc = json.loads((folder / "tracking.json").read_text(encoding="utf-8"))
    rel = doc["findings"]["design_files"][kind]
    r = _cli("simulate", "--params", str(robot), "--scenario", str(scenario), "--design", str(folder / rel), "--json")
    assert r.returncode == 0, r.stderr
    sim = json.loads(r.stdout)
    (name, got), = sim["controllers"].items()
    want = doc["designs"][kind]["summary"]["smc-ude"]
    for key in ("ratio_percent", "rms", "max_error", "saturation_fraction", "tv_tau", "base_attitude_max", "t_end"):
        assert _as_report_writes(key, got[key]) == want[key], key
    row = next(d for d in doc["findings"]["designs"] if d["nominal"] == kind)
    assert _as_report_writes("table5_percent", got["ratio_percent"]) == row["run"]["table5_percent"]
    index = (folder / "index.md").read_text(encoding="utf-8")
    tracking = (folder / "tracking.md").read_text(encoding="utf-8")
    assert f"({rel})" in tracking
    if doc["findings"]["best_design"] == row["name"]:
        assert f"({rel})" in index


#: Commands a report mentions as names of what made it, not as something to run.
_MENTIONS = ("`udesmc report`", "`udesmc init`", "`udesmc tune`", "`udesmc simulate`", "`udesmc simulate --design`",
             "`udesmc campaign run`")


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_every_command_the_report_suggests_runs_this_robot(name, reports):
    """Copying a hint of the report runs the report's robot and scenario, not the paper's."""
    robot, scenario, folder = reports[name]
    found, seen = 0, []
    for md in sorted(folder.glob("*.md")):
        for cmd in re.findall(r"`udesmc [^`]*`", md.read_text(encoding="utf-8")):
            if cmd in _MENTIONS or cmd.startswith(("`udesmc campaign pack", "`udesmc campaign run --dispersions",
                                                   "`udesmc design ")):        # one joint's gains: no robot
                continue
            found += 1
            seen.append(cmd)
            assert f"--params {robot}" in cmd, (md.name, cmd)
            if not cmd.startswith("`udesmc init"):
                assert f"--scenario {scenario}" in cmd, (md.name, cmd)
    assert found >= 2, seen


def _section_text(md: str, anchor: str) -> str | None:
    """The text under the heading whose GitHub-style anchor is `anchor` (to the next heading of any level)."""
    out, cur = {}, None
    for line in md.splitlines():
        m = re.match(r"^#+ (.*)", line)
        if m:
            cur = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            out[cur] = []
        elif cur is not None:
            out[cur].append(line)
    return "\n".join(out[anchor]) if anchor in out else None


def _claims_land(folder: Path) -> int:
    index = (folder / "index.md").read_text(encoding="utf-8")
    rows = [line for line in index.splitlines() if line.startswith("| ") and "[evidence](" in line]
    checked = 0
    for row in rows:
        claim, _, what, evidence = (c.strip() for c in row.strip("|").split("|"))
        link = re.search(r"\(([^)]*)\)", evidence).group(1)
        page, _, anchor = link.partition("#")
        md = (folder / page).read_text(encoding="utf-8")
        body = _section_text(md, anchor) if anchor else md
        assert body is not None, (claim, link)                     # the link lands on a heading
        value = re.search(r": (-?[0-9][0-9.e+-]*) [^:]*$", what)
        if value is None:                                          # not decided: nothing to find
            continue
        assert value.group(1) in body, (claim, value.group(1), link)
        checked += 1
    return checked


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_every_claims_number_stands_in_the_section_it_links_to(name, reports):
    assert _claims_land(reports[name][2]) >= 3


def test_the_committed_reports_claims_land_on_their_numbers():
    assert _claims_land(Path(__file__).resolve().parents[1] / "reports") >= 6


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_the_report_opens_with_the_design_to_use(name, reports):
    """index.md's first section names the design that passes the one verdict rule under the hardware profile (or
    says none does), and gives every other design with why it fails, as sensors.json judged them."""
    folder = reports[name][2]
    index = (folder / "index.md").read_text(encoding="utf-8")
    heads = [line for line in index.splitlines() if line.startswith("## ")]
    assert heads[0].startswith("## The design that works"), heads
    doc = json.loads((folder / "sensors.json").read_text(encoding="utf-8"))
    hw = doc["hardware"]
    passing = [d["name"] for d in doc["designs"] if d["runs"][hw]["verdict"]["passes"]]
    first = index.split("## ", 2)[1]
    if passing:
        chosen = re.search(r"Use \*\*([^*]+)\*\*", first).group(1)
        assert chosen in passing, (chosen, passing)
    else:
        assert "No design passes the verdict rule" in first
    assert doc["recommended"] == (re.search(r"Use \*\*([^*]+)\*\*", first).group(1) if passing else None)
    for d in doc["designs"]:
        row = next(line for line in first.splitlines() if line.startswith(f"| {d['name']} |"))
        why = row.split("|")[4].strip()
        assert (why == "-") == d["runs"][hw]["verdict"]["passes"], row


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_the_derived_design_holds_under_the_hardware_profile(name, reports):
    """The designs derived under the hardware profile's torque budget (udesmc.studies.defaults) pass the verdict rule
    under that profile on the robot's own scenario, and index.md states the assumption they were derived under."""
    from udesmc.sim.verdict import AT_LIMIT_SHARE, TV_RATIO

    folder = reports[name][2]
    index = (folder / "index.md").read_text(encoding="utf-8")
    doc = json.loads((folder / "sensors.json").read_text(encoding="utf-8"))
    hw = doc["hardware"]
    first = index.split("## ", 2)[1]
    line = next(x for x in first.splitlines() if x.startswith("The derived designs are bounded for"))
    assert f"`{hw}`" in line and "pi/T" in line and "No candidate fits" not in line, line
    run = next(d for d in doc["designs"] if d["name"] == "derived-smc-ude")["runs"][hw]["verdict"]
    assert run["passes"], run["reasons"]
    assert run["measures"]["tv_ratio"] <= TV_RATIO and run["measures"]["at_limit_share"] <= AT_LIMIT_SHARE
    chosen = re.search(r"Use \*\*([^*]+)\*\*", first).group(1)
    assert chosen == doc["recommended"] and doc["recommended"] is not None
