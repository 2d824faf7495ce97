"""The tune's record beside its design file: writing it, reading it back checked."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...config.design import Design, design_to_toml
from ...config.goals import Goals
from ...errors import ConfigError
from ...util import ToDict
from .options import TuneOptions
from .results import TuneResult
from .search import fingerprints

__all__ = ["RECORD_KIND", "record_path", "write_tuned", "TunedDesign", "load_tuned"]

# --- the tune's record beside its design file ---------------------------------------------------------

#: The ``kind`` of a tune record, the JSON file :func:`write_tuned` writes beside the design file.
RECORD_KIND = "udesmc tune record"
_RECORD_VERSION = 1


def _portable_options(options) -> dict:
    """The options as plain data, a packaged goal file named ``udesmc/data/...`` (the record reads the same
    wherever it was written)."""
    from ...model.summary import display_source

    d = dataclasses.asdict(options)
    if isinstance(d.get("goals"), dict) and "source" in d["goals"]:
        d["goals"]["source"] = display_source(str(d["goals"]["source"]))
    return d


def record_path(design_path: str | Path) -> Path:
    """The tune record of a design file: the same path with the suffix ``.json`` (``tuned.toml`` -> ``tuned.json``).

    Parameters
    ----------
    design_path : str or Path

    Returns
    -------
    Path
    """
    return Path(design_path).with_suffix(".json")


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _record(result: TuneResult, setup, start: Design, dispersions, design_text: str, design_file: str,
            validation=None) -> dict:
    from ...config.design import design_to_toml
    from ...model.summary import display_source

    text = getattr(dispersions, "text", "")
    fp = fingerprints(setup, start, result.options, text)
    rows = np.asarray(result.rows, dtype=float)
    return {
        "kind": RECORD_KIND, "version": _RECORD_VERSION,
        "design": {"file": design_file, "name": result.design.name,
                   "sha256": hashlib.sha256(design_text.encode("utf-8")).hexdigest()},
        "problem": {"fingerprint": fp["problem"],
                    "robot": {"name": setup.robot.params.name, "source": display_source(str(setup.robot.params.source)),
                              "fingerprint": fp["robot"]},
                    "scenario": {"name": setup.scenario.name, "source": display_source(str(setup.scenario.source)),
                                 "fingerprint": fp["scenario"]}},
        "options": _portable_options(result.options),
        "start": {"name": start.name, "source": display_source(str(start.source)),
                  "value_percent": _finite_or_none(result.start_value), "design_toml": design_to_toml(start)},
        "dispersions": {"source": display_source(str(getattr(dispersions, "source", ""))), "text": text},
        "value_percent": float(result.value), "margin_per_s": float(result.margin),
        "evaluations": int(result.evaluations), "generations": int(result.generations),
        "refused": int(result.refused), "diverged": int(result.diverged), "wall_s": round(float(result.wall_s), 1),
        "history": {"evaluations": [int(e) for e in result.history[:, 0]],
                    "best_percent": [_finite_or_none(v) for v in result.history[:, 1]]},
        "robust_set": {"plants": list(result.plants),
                       "largest_percent": [float(v) for v in rows.max(axis=1)],
                       "rows_percent": rows.tolist()},
        "goals": None if result.goals is None else result.goals.to_dict(),
        "validation": None if validation is None else validation.to_dict(),
        "evaluated": None if result.evaluated is None else {
            "goals": [g.name for g in result.options.goals.goals],
            "normalised": [[_finite_or_none(v) for v in row] for row in result.evaluated]},
    }


def write_tuned(path: str | Path, result: TuneResult, setup, start: Design, dispersions=None, validation=None) -> Path:
    """Write the tuned design file and, beside it, its record (:func:`record_path`): both replaced, or neither.

    The record holds what a report needs without tuning again: the options, the start design (as its
    design-file text) and its value, the dispersion file's text, the history (evaluations, best value),
    the robust set's plants with the best design's largest Table 5 entry on each, the best value and
    margin, the SHA-256 of the design file's text, and the fingerprints of the problem, the robot and
    the scenario (:func:`fingerprints`).

    Parameters
    ----------
    path : str or Path
        The design file (TOML) to write.
    result : TuneResult
    setup : ScenarioSetup
        The scenario the tune ran on (nominal robot).
    start : Design
        The start design.
    dispersions : Dispersions, optional
        The dispersion file the robust set was drawn from; default the embedded one.
    validation : Validation, optional
        The tuned design's out-of-sample validation (:func:`validate`), kept in the record (its seed, its
        plant count and, with goals, every goal's value out of sample beside the in-sample ones).

    Returns
    -------
    Path
        The record written.
    """
    from ...config.dispersions import load_dispersions
    from ...util import atomic_write_files, to_jsonable

    disp = load_dispersions() if dispersions is None else dispersions
    path = Path(path)
    text = result.design_text()
    rec = record_path(path)
    doc = _record(result, setup, start, disp, text, path.name, validation)
    atomic_write_files({path: text.encode(), rec: (json.dumps(to_jsonable(doc), indent=1, allow_nan=False) + "\n")
                        .encode()})           # both or neither (a full disk left a design without its record)
    return rec


@dataclass(frozen=True)
class TunedDesign(ToDict):
    """A tuned design file and its record (:func:`load_tuned`), checked against each other.

    Attributes
    ----------
    design : Design
        The design of the file.
    path : str
        The design file.
    record_path : str
        Its record.
    text : str
        The design file's text.
    record : dict
        The record as read.
    start : Design
        The start design (from the record).
    options : TuneOptions
    dispersions : Dispersions
        The dispersion file the robust set was drawn from (from the record's text).
    history : ndarray (E, 2)
        Evaluations and best value so far after each generation (NaN before a first feasible one).
    plants : tuple of str
        The robust set's plants (plant 0 the scenario's).
    largest_percent : ndarray (P,)
        The best design's largest Table 5 entry on each plant, as the tune measured it (%).
    value : float
        The tune's best objective.
    start_value : float
        The start design's objective on the robust set.
    margin : float
        The best design's worst coupled-loop margin, as the tune measured it (1/s).
    fingerprint : str
        The problem's fingerprint (:func:`fingerprints`).
    evaluated : ndarray (E, G) or None
        A tune against goals: every evaluated candidate's normalised goals (:attr:`TuneResult.evaluated`).
    """

    design: Design
    path: str
    record_path: str
    text: str
    record: dict
    start: Design
    options: TuneOptions
    dispersions: object
    history: np.ndarray
    plants: tuple
    largest_percent: np.ndarray
    value: float
    start_value: float
    margin: float
    fingerprint: str
    evaluated: np.ndarray | None = None

    def mismatch(self, setup) -> tuple:
        """What of the tune's problem differs from `setup`'s.

        Parameters
        ----------
        setup : ScenarioSetup
            The scenario on the nominal robot.

        Returns
        -------
        tuple of str
            Empty when the record's fingerprint is that of `setup` with the record's start design, options
            and dispersions; else ``"robot"`` and/or ``"scenario"``, or ``("record",)`` when both agree but
            the record's own start design, options or dispersions do not give its fingerprint.
        """
        fp = fingerprints(setup, self.start, self.options, getattr(self.dispersions, "text", ""))
        if fp["problem"] == self.fingerprint:
            return ()
        prob = self.record["problem"]
        return tuple(k for k in ("robot", "scenario") if fp[k] != prob[k]["fingerprint"]) or ("record",)


def _field(doc, key: str, source: str, kind, what: str):
    """``doc[key]`` along a dotted key, checked to be of `kind`; ConfigError naming the file and the key."""
    v = doc
    for part in key.split("."):
        if not isinstance(v, dict) or part not in v:
            raise ConfigError(source, key, None, f"missing from the tune record; write the design again with "
                                                 "`udesmc tune --out`")
        v = v[part]
    ok = isinstance(v, kind) and not isinstance(v, bool) if kind is not bool else isinstance(v, bool)
    if not ok:
        raise ConfigError(source, key, v, f"must be {what}")
    return v


def _numbers(doc, key: str, source: str, n: int | None = None, allow_none: bool = False) -> np.ndarray:
    v = _field(doc, key, source, list, "a list of numbers")
    good = all((x is None and allow_none) or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in v)
    if not good or (n is not None and len(v) != n):
        raise ConfigError(source, key, v if len(v) < 8 else f"<{len(v)} values>",
                          "must be a list of numbers" + (f" of length {n}" if n is not None else ""))
    return np.array([np.nan if x is None else float(x) for x in v], dtype=float)


def _goals_from_record(opts: dict) -> dict:
    """The record's options with their goal set (plain data in the record) as a :class:`Goals`."""
    g = opts.get("goals")
    if not isinstance(g, dict):
        return opts
    from ...config.goals import Goal

    goals = Goals(name=g["name"], goals=tuple(Goal(**x) for x in g["goals"]), sensors=g["sensors"],
                  description=g.get("description", ""), source=g.get("source", "<record>"))
    return {**opts, "goals": goals}


def load_tuned(path: str | Path, record: str | Path | None = None) -> TunedDesign:
    """Read a tuned design file and its record (written by ``udesmc tune --out``), checked against each other.

    Parameters
    ----------
    path : str or Path
        The design file (one SMC + UDE design).
    record : str or Path, optional
        Its record; default :func:`record_path` of `path`.

    Returns
    -------
    TunedDesign

    Raises
    ------
    ConfigError
        Naming the file and the key: a missing or unreadable design file or record, a record that is not
        JSON or lacks a key or has one of the wrong type, a record written for another design file (its
        SHA-256 differs), a design file that does not hold exactly one SMC + UDE design.
    """
    from ...config._reader import read_input
    from ...config.design import load_designs, parse_designs
    from ...config.dispersions import dispersions_from_text

    path = Path(path)
    rec = record_path(path) if record is None else Path(record)
    src = str(rec)
    if not path.is_file():
        raise ConfigError("", "--tuned", str(path), "no such design file")
    if not rec.is_file():
        raise ConfigError(str(path), "record", str(rec), "the tune record beside the design file is missing; "
                                                         "`udesmc tune --out FILE` writes both")
    text = read_input(path).decode("utf-8", errors="replace")
    try:
        doc = json.loads(read_input(rec).decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise ConfigError(src, "<json>", None, f"is not a JSON tune record ({exc})") from None
    if not isinstance(doc, dict) or doc.get("kind") != RECORD_KIND:
        raise ConfigError(src, "kind", doc.get("kind") if isinstance(doc, dict) else None,
                          f"must be {RECORD_KIND!r} (not a record written by `udesmc tune --out`)")
    if _field(doc, "version", src, int, "a whole number") != _RECORD_VERSION:
        raise ConfigError(src, "version", doc["version"], f"this udesmc reads version {_RECORD_VERSION}")
    sha = _field(doc, "design.sha256", src, str, "a SHA-256 hex digest")
    if sha != hashlib.sha256(text.encode("utf-8")).hexdigest():
        raise ConfigError(src, "design.sha256", sha, f"does not match {path}: the design file was changed after the "
                                                     "tune, or the record belongs to another design file")
    designs = load_designs(path)
    if len(designs) != 1 or designs[0].kind != "smc-ude":
        raise ConfigError(str(path), "kind", [d.kind for d in designs], "a tuned design file holds one smc-ude design")
    opts = _field(doc, "options", src, dict, "a table of the tune's options")
    try:
        options = TuneOptions(**_goals_from_record(opts))
    except (TypeError, ConfigError, KeyError) as exc:
        raise ConfigError(src, "options", opts, f"are not the options of a tune ({exc})") from None
    start_text = _field(doc, "start.design_toml", src, str, "the start design's design-file text")
    try:
        import tomllib

        start = parse_designs(tomllib.loads(start_text), f"{src}: start.design_toml")[0]
    except (tomllib.TOMLDecodeError, IndexError) as exc:
        raise ConfigError(src, "start.design_toml", None, f"is not a design file ({exc})") from None
    disp = dispersions_from_text(_field(doc, "dispersions.text", src, str, "the dispersion file's text"),
                                 _field(doc, "dispersions.source", src, str, "a file name"))
    for k in ("problem.robot.fingerprint", "problem.scenario.fingerprint", "problem.robot.name",
              "problem.scenario.name"):
        _field(doc, k, src, str, "a string")
    ev = _numbers(doc, "history.evaluations", src)
    best = _numbers(doc, "history.best_percent", src, len(ev), allow_none=True)
    plants = _field(doc, "robust_set.plants", src, list, "a list of plant labels")
    largest = _numbers(doc, "robust_set.largest_percent", src, len(plants))
    if len(plants) != options.robust + 1:
        raise ConfigError(src, "robust_set.plants", len(plants), f"must list options.robust + 1 = "
                                                                 f"{options.robust + 1} plants")
    start_value = doc.get("start", {}).get("value_percent")
    evaluated = None
    ev_doc = doc.get("evaluated")
    if ev_doc is not None:
        names = [g.name for g in options.goals.goals] if options.goals is not None else []
        rows = _field(doc, "evaluated.normalised", src, list, "a list of rows of normalised goals")
        if _field(doc, "evaluated.goals", src, list, "the goals' names") != names or not all(
                isinstance(r, list) and len(r) == len(names) for r in rows):
            raise ConfigError(src, "evaluated", None, "does not hold a row of the options' goals per candidate")
        evaluated = np.array([[np.nan if v is None else float(v) for v in r] for r in rows], dtype=float)
        evaluated = evaluated.reshape(-1, len(names))
    return TunedDesign(evaluated=evaluated,
        design=designs[0], path=str(path), record_path=src, text=text, record=doc, start=start, options=options,
        dispersions=disp, history=np.stack([ev, best], axis=1).reshape(-1, 2), plants=tuple(map(str, plants)),
        largest_percent=largest, value=float(_field(doc, "value_percent", src, (int, float), "a number")),
        start_value=float("nan") if start_value is None else float(start_value),
        margin=float(_field(doc, "margin_per_s", src, (int, float), "a number")),
        fingerprint=_field(doc, "problem.fingerprint", src, str, "a SHA-256 hex digest"))
