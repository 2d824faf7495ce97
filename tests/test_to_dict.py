"""Every result of udesmc has ``to_dict()`` from one mixin (:class:`udesmc.util.ToDict`), and it is plain JSON.

- every dataclass of the package is a :class:`~udesmc.util.ToDict` (those listed in :data:`NOT_RESULTS` aside,
  each with why), and none writes its own ``to_dict`` (a special shape goes in ``_dict_fields``);
- the results a command prints or a study returns (a short run, the simulate command's result, the linear
  analysis, the stability study, small synthetic ones where the real study takes minutes) give documents that
  survive ``json.dumps(allow_nan=False)`` and a round trip unchanged;
- ``udesmc simulate --json`` prints its result's ``to_dict()`` and nothing else;
- every name of every subpackage's ``__all__`` exists (the lazily imported ones of :mod:`udesmc.studies` too).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import pkgutil

import numpy as np
import pytest

from conftest import assert_plain_json, synthetic_limit_cycle_study

import udesmc
from udesmc.util import ToDict, to_jsonable

#: The package's dataclasses that are not results, with why they have no ``to_dict``.
NOT_RESULTS = {
    "udesmc.config.dispersions._Quantity": "private: one dispersed quantity's parsed table",
    "udesmc.studies.campaign.spec._Config": "private: a campaign's parsed files",
    "udesmc.sim.design.DesignRun": "not a result: a design made ready to run (it holds a controller)",
    "udesmc.model.cabi.Arg": "one argument of the printed C interface's table",
    "udesmc.model.cabi.CFunction": "one function of the printed C interface's table",
    "udesmc.model.symbolic.Body": "a body of the sympy derivation (symbols, not numbers)",
    "udesmc.model.symbolic.SymbolicModel": "the sympy derivation (symbols, not numbers)",
    "udesmc.studies.optimal.Achievable": "its own to_dict: the shipped solutions (udesmc/data/optimal) are keyed by "
                                         "the code of udesmc/studies/optimal.py",
    "udesmc.studies.optimal.OCPOptions": "the same module (options of the direct transcription)",
    "udesmc.studies.bound.LowerBound": "its own to_dict: the shipped bounds (udesmc/data/bound) are keyed by the code "
                                       "of udesmc/studies/bound.py",
    "udesmc.studies.bound.Bracket": "the same module (its own to_dict)",
    "udesmc.studies.bound.TorqueLimitBound": "the same module (its own to_dict)",
    "udesmc.control.bank.PackedBank": "a controller bank's arrays packed for the compiled loop",
    "udesmc.sim.compiled.SampledLoop": "a compiled kernel's handle",
    "udesmc.report.ReportContext": "the report's configuration and its cache of objects",
    "udesmc.report.writer.Section": "a rendered section: its data is the section's JSON, its figures matplotlib's",
}


def every_dataclass() -> dict:
    """{dotted name: class} of every dataclass defined in a module of the package."""
    out = {}
    names = ["udesmc"] + [i.name for i in pkgutil.walk_packages(udesmc.__path__, "udesmc.")
                          if not i.name.endswith("__main__")]
    for name in names:
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and obj.__module__ == name:
                out[f"{name}.{attr}"] = obj
    return out


def test_every_dataclass_but_the_listed_ones_gets_to_dict_from_the_mixin():
    classes = every_dataclass()
    assert len(classes) > 90                                  # the walk found the package's dataclasses
    assert not sorted(set(NOT_RESULTS) - set(classes)), "NOT_RESULTS names a class that is gone"
    missing = sorted(n for n, c in classes.items() if n not in NOT_RESULTS and not issubclass(c, ToDict))
    assert not missing, f"dataclasses without the ToDict mixin: {missing}"
    own = sorted(n for n, c in classes.items() if issubclass(c, ToDict) and c.to_dict is not ToDict.to_dict)
    assert not own, f"a to_dict of its own (put the shape in _dict_fields): {own}"


def test_the_mixin_converts_arrays_non_finite_numbers_and_nested_results():
    @dataclasses.dataclass
    class Inner(ToDict):
        x: float

        def _dict_fields(self):
            return {"x_percent": 100 * self.x}

    @dataclasses.dataclass
    class Outer(ToDict):
        a: np.ndarray
        inner: Inner
        rows: tuple

    d = assert_plain_json(Outer(np.array([1.0, np.nan, -np.inf]), Inner(0.25), (np.int64(2), 1j)).to_dict())
    assert d == {"a": [1.0, None, "-inf"], "inner": {"x_percent": 25.0}, "rows": [2, [0.0, 1.0]]}
    assert to_jsonable({"k": Inner(0.5)}) == {"k": {"x_percent": 50.0}}      # the project's one conversion

    @dataclasses.dataclass
    class Own:                                       # a dataclass with a to_dict of its own (bound.py's, optimal.py's)
        x: float

        def to_dict(self):
            return {"x_s": self.x}

    assert to_jsonable([Own(np.float64(2.0))]) == [{"x_s": 2.0}]


@pytest.fixture(scope="module")
def simulation():
    from udesmc.config.sensors import load_sensor_profile
    from udesmc.studies import configuration, simulate

    cfg = configuration()
    return simulate(cfg, profiles=[None, load_sensor_profile("encoder-17bit")], duration=0.1)


def results(sim) -> dict:
    """{label: a result} of the cheap kinds: configuration, short runs, the linear analysis."""
    from udesmc.config import load_gains
    from udesmc.linear import LoopParameters, design_joint, filter_response, mismatch_sweep, verify_eq39
    from udesmc.model import nominal_model, summarize

    cfg = sim.config
    study = sim.study
    first = study[study.names[0]]
    lin = LoopParameters.from_gains(load_gains().smc_ude, np.full(6, 0.1))
    return {"SimulationResult": sim, "Study": study, "TrackingResult": first, "ScenarioSetup": study.setup,
            "TrackingMetrics": first.metrics, "Verdict": sim.verdicts[1][study.names[0]],
            "Configuration": cfg, "Design": cfg.designs[0], "Scenario": cfg.scenario, "RobotParams": cfg.robot.params,
            "Gains": load_gains(), "SensorProfile": sim.profiles[1],
            "ModelSummary": summarize(cfg.robot, cfg.scenario.reference),
            "NominalModel": nominal_model(cfg.robot, cfg.scenario.reference),
            "Eq39Verification": verify_eq39(lin), "FilterResponse": filter_response(0.05, (75.0, 1100.0)),
            "JointDesign": design_joint([-20.0, -55.0], lam=6.5, tf=0.05),
            "MismatchSweep": mismatch_sweep(lin, r=np.geomspace(0.5, 8, 8), sample_time=1e-3)}


def test_results_give_plain_json(simulation):
    for label, r in results(simulation).items():
        d = r.to_dict()
        assert isinstance(d, dict), label
        assert_plain_json(d)
    run = simulation.study[simulation.study.names[0]]
    d = run.to_dict()
    assert len(d["t"]) == len(run.t) and d["metrics"]["ratio_percent"] == run.metrics.ratio_percent.tolist()
    assert d["setup"]["robot"]["name"] == run.setup.robot.params.name      # a robot as its parameters


def test_stability_and_limit_cycle_studies_give_plain_json():
    from udesmc.config import load_gains
    from udesmc.linear import LoopParameters
    from udesmc.report import ReportContext
    from udesmc.report.stability import compute

    study, _ = compute(ReportContext(sections=("stability",)))
    assert_plain_json(study.to_dict())
    lin = LoopParameters.from_gains(load_gains().smc_ude, np.full(6, 0.1), linearise_switching=True)
    d = assert_plain_json(synthetic_limit_cycle_study(lin).to_dict())
    assert d["rows"][0]["frequency_ratio"] is None                    # NaN as the report writes it


def test_tune_and_campaign_results_give_plain_json():
    from udesmc.config import load_designs
    from udesmc.studies.campaign import CampaignSummary
    from udesmc.studies.tune import TuneOptions, TuneResult

    r = TuneResult(design=load_designs()[0], value=1.0, start_value=3.0, rows=np.ones((1, 2)), plants=["nominal"],
                   history=np.array([[4.0, 2.0], [8.0, 1.0]]), evaluations=8, generations=2, refused=0, diverged=0,
                   margin=0.6, wall_s=1.0, options=TuneOptions())
    assert_plain_json(r.to_dict())
    curves = {"smc": np.array([[1.0, 2.0, 3.0], [2.0, np.inf, 1.0]])}
    assert_plain_json(CampaignSummary("store", 2, 2, 7, {"accuracy_percent": 5.0}, {}, curves).to_dict())


def test_simulate_json_is_the_results_to_dict(simulation, monkeypatch, capsys):
    """The command prints its result's to_dict() (the object the library returned to it), nothing else."""
    from udesmc.cli import main
    from udesmc.studies import paper

    got = []
    real = paper.simulate

    def spy(*args, **kwargs):
        got.append(real(*args, **kwargs))
        return got[-1]

    monkeypatch.setattr(paper, "simulate", spy)
    assert main(["simulate", "--json", "--duration", "0.1", "--sensors", "encoder-17bit", "--controller",
                 "smc-ude"]) == 0
    out = capsys.readouterr().out
    assert len(got) == 1
    assert json.loads(out) == assert_plain_json(got[0].to_dict())
    doc = json.loads(out)
    assert list(doc["designs"]) == ["paper-smc-ude"] and doc["duration"] == 0.1
    assert doc["paper_table5"] is None and doc["paper_table5_not_shown"] == "the joint angles are not measured exactly"


def test_simulate_compares_with_the_paper_only_for_the_paper_designs_as_run(simulation):
    """Whether Table 5 is shown is derived from the designs as run (another nominal model is not the paper's)."""
    from udesmc.studies import simulate

    cfg = simulation.config
    full = cfg.scenario.duration
    assert simulation.paper_reason == f"the run is 0.1 s, not the scenario's {full:g} s"
    other = [dataclasses.replace(d, structure=dataclasses.replace(d.structure, nominal="free_floating"))
             for d in cfg.designs[:1]]
    reason = simulate(cfg, other, duration=0.1).paper_reason
    assert reason == "the scenario or the designs are not the paper's", reason
    short = simulate(cfg, cfg.designs[:1], duration=0.1).paper_reason
    assert short == f"the run is 0.1 s, not the scenario's {full:g} s"
    from udesmc.config.sensors import load_sensor_profile

    coarse = [load_sensor_profile("encoder-14bit")]
    coarse_reason = simulate(cfg, cfg.designs[:1], coarse, duration=0.1).paper_reason
    assert coarse_reason == "the joint angles are not measured exactly"
    assert cfg.is_paper                                              # the configuration itself is left as it was


@pytest.mark.parametrize("package", [f"udesmc.{p}" for p in udesmc.SUBPACKAGES] + ["udesmc"])
def test_every_name_of_every_subpackages_all_exists(package):
    mod = importlib.import_module(package)
    names = list(getattr(mod, "__all__", ()))
    assert names, f"{package} exports nothing"
    missing = [n for n in names if getattr(mod, n, None) is None]
    assert not missing, f"{package}.__all__ lists names it does not have: {missing}"
    assert len(set(names)) == len(names), f"{package}.__all__ lists a name twice"
