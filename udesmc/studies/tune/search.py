"""The CMA-ES search: fingerprints, Dask tasks, the checkpoint and :func:`tune` itself."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
import time
from pathlib import Path

import numpy as np

from ...config.design import Design
from ...errors import ConfigError, DesignError
from ...util import atomic_write_bytes, dump_data, load_data, UntrustedData
from ..goals import constraint_angles, evaluate_goals, _margin, runs_on_plants, table5_rows
from .evaluate import _evaluate
from .options import DIVERGED, INFEASIBLE, resolved_options, TuneOptions
from .results import Candidate, TuneResult
from .robust import _robust_set
from .vector import design_vector, vector_design

__all__ = ["fingerprints", "CHECKPOINT_LIMIT", "tune"]

class _Randn:
    """CMA-ES's normal draws from a generator of our own (so a resumed search replays the same draws)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(7,)))

    def __call__(self, *shape):
        return self.rng.standard_normal(shape)


# --- the search -------------------------------------------------------------------------------

def _problem_doc(setup, start: Design, options: TuneOptions, dispersions_text: str) -> dict:
    """What a tune's result depends on, as plain data without the files' names."""
    opts = dataclasses.asdict(options)
    for key, default in (("goals", None), ("search_shaping", False)):   # a record of a tune before them: the same
        if opts[key] == default:
            del opts[key]
    if "goals" in opts:
        opts["goals"].pop("source", None)
    doc = {"robot": dataclasses.asdict(setup.robot.params), "scenario": dataclasses.asdict(setup.scenario),
           "start": start.to_dict(), "options": opts, "dispersions": dispersions_text}
    doc["robot"].pop("source", None)
    doc["scenario"].pop("source", None)
    doc["start"].pop("source", None)
    return doc


def _digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _fingerprint(setup, start: Design, options: TuneOptions, dispersions_text: str) -> str:
    return _digest(_problem_doc(setup, start, options, dispersions_text))


def fingerprints(setup, start: Design, options: TuneOptions, dispersions_text: str) -> dict:
    """The tune's problem fingerprint and those of its robot and scenario (SHA-256 hex, files' names left out).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot.
    start : Design
    options : TuneOptions
    dispersions_text : str
        The dispersion file's text (:attr:`Dispersions.text`).

    Returns
    -------
    dict
        ``problem`` (what a checkpoint is checked against: robot, scenario, start design, options and
        dispersions), ``robot`` (the robot's parameters) and ``scenario``.
    """
    doc = _problem_doc(setup, start, options, dispersions_text)
    return {"problem": _digest(doc), "robot": _digest(doc["robot"]), "scenario": _digest(doc["scenario"])}


_WORKER_PROBLEMS: dict = {}


def _evaluate_task(problem: bytes, designs) -> list[Candidate]:
    """One Dask task: :func:`_evaluate` of `designs` on the problem's plants, rebuilt once per worker process
    from the pickled (robot parameters, scenario, nominal model, options, dispersions text) it is given."""
    import hashlib

    key = hashlib.sha256(problem).hexdigest()
    if key not in _WORKER_PROBLEMS:
        from ...config.dispersions import dispersions_from_text
        from ...model.robot import SpaceRobot
        from ...sim.scenario import prepare

        params, scenario, nominal, options, (text, source) = pickle.loads(problem)
        setup = prepare(scenario, SpaceRobot(params), nominal=nominal)
        plants = _robust_set(setup, options, dispersions_from_text(text, source))
        _WORKER_PROBLEMS.clear()
        _WORKER_PROBLEMS[key] = (plants, constraint_angles(scenario), options)
    plants, angles, options = _WORKER_PROBLEMS[key]
    return _evaluate(list(designs), plants, angles, options)


def _parallel_evaluate(client, problem: bytes, designs, n_parts: int) -> list[Candidate]:
    """:func:`_evaluate` of `designs` split into `n_parts` contiguous Dask tasks, gathered in order (a
    candidate's value does not depend on the batch it runs in)."""
    bounds = np.linspace(0, len(designs), max(1, min(n_parts, len(designs))) + 1).round().astype(int)
    futures = [client.submit(_evaluate_task, problem, designs[a:b], pure=False)
               for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    return [c for part in client.gather(futures) for c in part]


#: what a checkpoint holds (:func:`udesmc.util.dump_data`: arrays and JSON, checksummed; no search object: the
#: search is rebuilt by replaying its generations, each checked to ask for the candidates it asked for before)
_INT, _FLOAT = (int, np.integer), (float, np.floating)
_CHECKPOINT_KEYS = {"fingerprint": str, "tells": list, "evaluations": _INT, "generations": _INT,
                    "best": (Candidate, type(None)), "history": list, "refused": _INT, "diverged": _INT,
                    "wall_s": _FLOAT, "start_value": _FLOAT, "start": Candidate, "evaluated": list}


#: the largest checkpoint read (bytes): a generation of 24 coordinates and 50 candidates takes about 10 kB
CHECKPOINT_LIMIT = 256 << 20


def _read_checkpoint(path: Path, fingerprint: str, size: int | None = None) -> dict:
    """The checked content of a checkpoint of this problem (`size`: the search's coordinates, which every vector it
    holds has); a ConfigError naming the file otherwise."""
    def refuse(why):
        return ConfigError(str(path), "checkpoint", None, f"{why}; remove it or choose another --checkpoint")

    from ...config._reader import read_input

    try:
        state = load_data(read_input(path, limit=CHECKPOINT_LIMIT))
    except UntrustedData as exc:
        raise refuse(f"is not a udesmc tune checkpoint or is damaged ({exc})") from None
    if not (isinstance(state, dict) and set(state) == set(_CHECKPOINT_KEYS)
            and all(isinstance(state[k], t) for k, t in _CHECKPOINT_KEYS.items())):
        raise refuse("does not hold what a tune checkpoint holds")
    if state["fingerprint"] != fingerprint:
        raise refuse("belongs to another robot, scenario, start design or options")
    tells = state["tells"]
    if not (len(tells) == state["generations"] == len(state["history"]) == len(state["evaluated"])
            and all(isinstance(t, tuple) and len(t) == 2 and all(isinstance(a, np.ndarray) for a in t)
                    for t in tells)
            and state["evaluations"] == sum(len(t[1]) for t in tells)):
        raise refuse("is not consistent (generations, evaluations and history disagree)")
    if size is not None:
        vectors = [t[0] for t in tells] + [c.x for c in (state["start"], state["best"]) if c is not None]
        if not all(np.ndim(x) >= 1 and np.shape(x)[-1] == size for x in vectors) or not all(
                isinstance(e, np.ndarray) and e.ndim == 2 and len(e) == len(t[1])
                for e, t in zip(state["evaluated"], tells)):
            raise refuse(f"holds vectors of another size than this search's {size} coordinates")
    state["history"] = [tuple(h) for h in state["history"]]
    return state


def _replay(es, tells, path: Path) -> None:
    """Bring a fresh search to the checkpoint's state: each generation asks again (the same draws) and is told the
    values it was told; a generation that asks for other candidates refuses the checkpoint."""
    for X, values in tells:
        again = np.array(es.ask(), dtype=float)
        if again.shape != X.shape or values.shape != (X.shape[0],) or not np.array_equal(again, X):
            raise ConfigError(str(path), "checkpoint", None, "its generations are not those of this search; remove "
                                                             "it or choose another --checkpoint")
        es.tell(list(X), values.tolist())


def tune(setup, start: Design, options: TuneOptions = TuneOptions(), *, checkpoint: str | Path | None = None,
         dispersions=None, progress=None, name: str = "tuned-smc-ude", client=None) -> TuneResult:
    """Optimise the gains of the SMC + UDE design `start` on `setup`'s scenario (see the module notes).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot; the design is built on it (:func:`udesmc.sim.design.prepared`).
    start : Design
        Kind "smc-ude"; its structure and D are kept, its gains are the search's start.
    options : TuneOptions
    checkpoint : path, optional
        Written atomically after every generation; when it exists and belongs to the same problem
        (robot, scenario, start design, options, dispersions) the search resumes from it.
    dispersions : Dispersions, optional
        Where the robust set is drawn from (default: the embedded file).
    progress : callable, optional
        Called after each generation with (generation, evaluations, best value, evaluations per second).
    name : str
        Name of the returned design.
    client : distributed.Client, optional
        A generation's candidates are evaluated as tasks on its workers (one contiguous share per worker),
        each worker building the plants once; the same result as without it.

    Returns
    -------
    TuneResult

    Raises
    ------
    DesignError
        If `start` is not an SMC + UDE design, or no candidate within the budget meets the margin
        and stays bounded on every plant.
    ConfigError
        If the checkpoint belongs to another problem (naming the file).
    """
    try:
        import cma
    except ModuleNotFoundError:
        raise ConfigError("", "tune", "cma", "needs the cma package: pip install 'udesmc[tune]'") from None

    from ...config.dispersions import load_dispersions

    disp = load_dispersions() if dispersions is None else dispersions
    options = resolved_options(options, start)
    goal_based = options.objective == "goals"
    x0 = design_vector(start, shaping=options.search_shaping)
    plants = _robust_set(setup, options, disp)
    sc = setup.scenario
    angles = constraint_angles(sc)
    fp = _fingerprint(setup, start, options, getattr(disp, "text", ""))
    ck = None if checkpoint is None else Path(checkpoint)
    opts = {"seed": np.nan, "randn": _Randn(options.seed), "verbose": -9, "verb_log": 0, "verb_disp": 0,
            "maxfevals": options.budget, "tolfun": 1e-6}
    if options.popsize is not None:
        opts["popsize"] = int(options.popsize)
    es = cma.CMAEvolutionStrategy(x0, options.sigma0, opts)
    state = None
    if ck is not None and ck.exists():
        state = _read_checkpoint(ck, fp, len(x0))
        _replay(es, state["tells"], ck)
    if state is None:
        start_c = _evaluate([dataclasses.replace(start, name="start")], plants, angles, options)[0]
        state = {"fingerprint": fp, "tells": [], "evaluations": 0, "generations": 0, "best": None, "history": [],
                 "evaluated": [],
                 "refused": 0, "diverged": 0, "wall_s": 0.0, "start_value": start_c.value,
                 "start": Candidate(x0, start_c.value, start_c.margin, start_c.rows, start_c.goals)}
        if (start_c.rows is not None and start_c.value < DIVERGED) or goal_based:
            state["best"] = state["start"]
    if client is not None:
        problem = pickle.dumps((setup.robot.params, sc, setup.nominal, options,
                                (getattr(disp, "text", ""), getattr(disp, "source", "<dispersions>"))))
        n_parts = max(1, len(client.scheduler_info().get("workers", {})))
    while not es.stop() and state["evaluations"] < options.budget:
        t0 = time.perf_counter()
        X = es.ask()
        cands = [vector_design(x, start, f"c{k}") for k, x in enumerate(X)]
        res = (_evaluate(cands, plants, angles, options) if client is None
               else _parallel_evaluate(client, problem, cands, n_parts))
        values = [c.value for c in res]
        es.tell(X, values)
        state["tells"].append((np.array(X, dtype=float), np.array(values, dtype=float)))
        for x, c in zip(X, res):
            state["refused"] += c.value >= INFEASIBLE
            state["diverged"] += DIVERGED / 2 <= c.value < INFEASIBLE
            usable = goal_based or (c.rows is not None and c.value < DIVERGED / 2)   # goals: the least infeasible too
            if usable and (state["best"] is None or c.value < state["best"].value):
                state["best"] = Candidate(np.asarray(x, dtype=float).copy(), c.value, c.margin, c.rows)
        state["evaluations"] += len(X)
        state["generations"] += 1
        state["wall_s"] += time.perf_counter() - t0
        best = state["best"].value if state["best"] is not None else float("nan")
        state["history"].append((state["evaluations"], best))
        # every candidate's goals (normalised; NaN where not measured): the tuner's trade-offs, kept for the report
        names = [g.name for g in options.goals.goals] if goal_based else []
        state["evaluated"].append(np.array([[(c.goals or {}).get(n, np.nan) for n in names] for c in res], dtype=float)
                                  .reshape(len(res), len(names)))
        if ck is not None:
            atomic_write_bytes(ck, dump_data(state))
        if progress is not None:
            progress(state["generations"], state["evaluations"], best, state["evaluations"] / max(state["wall_s"], 1e-9))
    b = state["best"]
    if b is None:
        what = (f"met the margin {options.margin:g} 1/s" if options.objective != "goals" else
                "met the goals' linear hard goals (" + ", ".join(g.text() for g in options.goals.hard if g.linear) + ")")
        raise DesignError(f"no candidate of {state['evaluations']} {what} and stayed inside the bounds on every plant "
                          "of the robust set; raise --budget, or ask less")
    design = vector_design(b.x, start, name)
    gv, rows = None, b.rows
    if goal_based:          # every goal of the best (measured whole: a refused one was never run)
        runs = runs_on_plants(design, plants, options.duration)
        gv = evaluate_goals(design, plants, options.goals, options.duration, angles, results=runs)
        rows = table5_rows(runs)
    return TuneResult(design=design, value=b.value, start_value=state["start_value"], rows=rows, goals=gv,
                      plants=[p[0] for p in plants], history=np.array(state["history"], dtype=float).reshape(-1, 2),
                      evaluations=state["evaluations"], generations=state["generations"], refused=state["refused"],
                      diverged=state["diverged"], margin=_margin(design, plants, angles) if goal_based else b.margin,
                      wall_s=state["wall_s"], options=options,
                      evaluated=np.concatenate(state["evaluated"]) if goal_based and state["evaluated"] else None)


