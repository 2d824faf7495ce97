"""Sphinx extension of the udesmc documentation: the pages that are generated from the code.

- The API reference (``api/generated/``): one page per public module (no part of its name starts
  with ``_``), written from :mod:`udesmc_api` before Sphinx reads the sources, so a new name in an
  ``__all__`` or a new subpackage appears without editing the docs. Each public function and class
  is documented once, at the shallowest module whose ``__all__`` exports it.
- References: a reference to a public object by another of its paths, or by a short name, resolves
  to its entry; a reference to an object of the package without an entry (a private helper, a
  dataclass field) is shown as code; a name that exists nowhere fails the build (``-W``).
- Docstrings: ``|x|`` (an absolute value) is not a substitution; a public function or method whose
  Parameters section misses a parameter or names one it does not have is a warning (PR01, PR02).
- ``.. udesmc-cli::``: the command-line reference, from the argument parsers of ``udesmc.cli``.
- ``.. udesmc-format:: KIND``: the keys of a TOML file (robot, scenario, design, gains,
  dispersions), recorded while the package's own reader validates the shipped files, with each
  key's type, default and range; the meaning and unit come from the dataclass docstrings.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import inspect
import re
import tomllib
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

from udesmc_api import PACKAGE, _is_documentable, write_api

_ABSENT = object()


def _generate_api(app, config):
    app.udesmc_api_plan = write_api(Path(app.srcdir) / "api" / "generated")


_LITERAL = re.compile(r"(``.+?``|:math:`[^`]*`)")


def _escape_text(line: str) -> str:
    """`line` with its bars escaped outside literals and maths."""
    parts = _LITERAL.split(line)
    return "".join(p if j % 2 else p.replace("|", r"\|") for j, p in enumerate(parts))


def _escape_bars(app, what, name, obj, options, lines):
    """``|x|`` in a docstring means an absolute value, not a substitution: escape the bars (not in literals)."""
    for i, line in enumerate(lines):
        stripped = line.strip()
        if "|" not in line or stripped.startswith(("+-", "+=")) or (stripped.startswith("|") and stripped.endswith("|")):
            continue   # a table's border or row
        lines[i] = _escape_text(line)


_CHECKS = ("PR01", "PR02")


def _drop_type_doc(app, what, name, obj, options, lines):
    """A constant without a ``#:`` comment shows nothing rather than its type's docstring (``tuple``'s)."""
    if what in ("data", "attribute") and lines and type(obj).__doc__ and \
            " ".join(lines).split() == inspect.cleandoc(type(obj).__doc__).split():
        lines[:] = []


def _validate(app, what, name, obj, options, lines):
    """A public function or method whose Parameters section misses a parameter or names one it does not have
    is a warning (an error under ``-W``): numpydoc's checks PR01 and PR02. Classes are not checked: the
    package documents its result dataclasses' fields under Attributes."""
    if what not in ("function", "method") or name.rpartition(".")[2].startswith("_"):
        return
    from numpydoc.validate import validate
    from sphinx.util import logging

    target = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
    try:
        result = validate(target)
    except Exception:   # an object numpydoc cannot import by that path (e.g. a bound method): unchecked
        return
    for code, message in result["errors"]:
        if code in _CHECKS:
            logging.getLogger(__name__).warning(f"{name}: {code}: {message}", type="udesmc", subtype="docstring")


def _documented_path(app, target: str) -> str | None:
    """The documented dotted name of the object `target` names by another of its paths, if any."""
    homes = getattr(app, "udesmc_homes", None)
    if homes is None:   # id of each documented function and class -> its documented path
        homes = app.udesmc_homes = {}
        for module, entry in (getattr(app, "udesmc_api_plan", None) or {}).items():
            mod = importlib.import_module(module)
            for n in entry["own"]:
                obj = getattr(mod, n)
                if _is_documentable(obj):
                    homes[id(obj)] = f"{module}.{n}"
    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):   # the longest importable module, then attributes
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        chain = parts[i:]
        for j, attr in enumerate(chain):
            obj = getattr(obj, attr, None)
            if obj is None:
                return None
            if id(obj) in homes:
                return ".".join([homes[id(obj)], *chain[j + 1:]])
        return None
    return None


def _resolve_alias(app, env, node, contnode):
    """A reference left unresolved by the Python domain, tried once more.

    - a public object named by another of its paths (``udesmc.linear.filter.ude_filter`` for the
      documented ``udesmc.linear.ude_filter``; a method of a class by its module path) goes to the
      page it has;
    - a short name (``:func:`zoh```, ``:attr:`Dispersions.text```) goes to the documented object whose
      name ends with it, the one closest to the referring module when several do.
    """
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    domain = env.get_domain("py")
    new = None
    if target.startswith(PACKAGE + "."):
        new = _documented_path(app, target)
    else:
        here = node.get("py:module") or ""
        matches = [name for name in domain.objects if name.endswith("." + target)]
        if matches:
            def closeness(name):
                common = 0
                for a, b in zip(name.split("."), here.split(".")):
                    if a != b:
                        break
                    common += 1
                return (-common, name.count("."), name)
            new = min(matches, key=closeness)
            if not new.startswith(PACKAGE + "."):
                new = None
    if new and new != target:
        found = _xref(app, env, node, new, contnode)
        if found is not None:
            return found
    return _existing(app, env, node, target, contnode)


def _xref(app, env, node, target, contnode):
    node2 = node.deepcopy()
    node2["reftarget"] = target
    found = env.get_domain("py").resolve_any_xref(env, node["refdoc"], app.builder, target, node2, contnode)
    return found[0][1] if found else None


def _instance_attributes(obj) -> set[str]:
    """The attributes instances of class `obj` have that the class itself may not: dataclass fields and
    ``self.NAME = ...`` in its methods."""
    if not inspect.isclass(obj):
        return set()
    names = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
    try:
        names |= set(re.findall(r"self\.(\w+)\s*=", inspect.getsource(obj)))
    except (OSError, TypeError):
        pass
    return names


def _lookup(path: str):
    """(found, parent) for the dotted `path`: whether it names an object of the package (a dataclass field
    counts), and the object holding it."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        parent = None
        for attr in parts[i:]:
            fields = _instance_attributes(obj)
            parent, obj = obj, getattr(obj, attr, _ABSENT)
            if obj is _ABSENT:
                return (attr in fields and attr == parts[-1]), parent
        return True, parent
    return False, None


def _existing(app, env, node, target, contnode):
    """A reference to an object of the package that has no page of its own (a private helper, a dataclass
    field): to its class's entry when the class has one, else shown as code without a link. A name that
    exists nowhere stays unresolved, and the build fails under ``-W``."""
    module, cls = node.get("py:module") or "", node.get("py:class") or ""
    paths = [target, f"{module}.{target}", f"{module}.{cls}.{target}" if cls else ""]
    head, dot, rest = target.partition(".")
    if dot:   # ``Dispersions.text``: a documented class by its short name
        paths += [f"{name}.{rest}" for name in env.get_domain("py").objects if name.endswith("." + head)]
    for path in filter(None, paths):
        if not path.startswith(PACKAGE + "."):
            continue
        found, parent = _lookup(path)
        if not found:
            continue
        if inspect.isclass(parent):
            owner = _xref(app, env, node, path.rpartition(".")[0], contnode)
            if owner is not None:
                return owner
        return contnode
    return None


# ---------------------------------------------------------------- the command line
def _escape(text: str) -> str:
    return re.sub(r"([*`|_\\])", r"\\\1", text)


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, sub, helps.get(name, "")


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    lines = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            metavar = action.metavar or (action.dest.upper() if action.nargs != 0 else None)
            names = ", ".join(f"{o} {metavar}" if metavar else o for o in action.option_strings)
        else:
            names = action.metavar or action.dest
        text = _escape(action.help or "") if action.help != argparse.SUPPRESS else ""
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            text += " (one of: " + ", ".join(f"``{c}``" for c in action.choices) + ")"
        default = action.default
        if (action.option_strings and default not in (None, False, argparse.SUPPRESS, [])
                and action.nargs != 0):
            text += f" Default: ``{default}``."
        lines += [f"``{names}``", f"   {text.strip() or '(no help text)'}", ""]
    return lines


def cli_lines(parser: argparse.ArgumentParser, path: str, level: int = 0, help_text: str = "") -> list[str]:
    """reStructuredText of `parser` and every subcommand below it, one section each."""
    marks = "=-~^\""
    title = f"``{path}``"
    lines = [title, marks[min(level, len(marks) - 1)] * len(title), ""]
    description = parser.description or help_text
    if description:
        lines += [_escape(line) for line in description.splitlines()] + [""]
    usage = parser.format_usage().strip()
    lines += [".. code-block:: text", ""] + ["   " + line for line in usage.splitlines()] + [""]
    rows = _option_rows(parser)
    if rows:
        lines += rows
    for name, sub, sub_help in _subcommands(parser):
        lines += cli_lines(sub, f"{path} {name}", level + 1, sub_help)
    return lines


class CliDirective(SphinxDirective):
    """``.. udesmc-cli::``: every command of ``udesmc`` from its argument parser."""

    def run(self):
        from udesmc.cli import build_parser

        parser = build_parser()
        parser.prog = "udesmc"
        lines = cli_lines(parser, "udesmc", level=1)
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, StringList(lines, "<udesmc-cli>"), node)
        return node.children


# ---------------------------------------------------------------- the file formats
_ACCESSORS = ("number", "integer", "string", "boolean", "numbers", "per_joint", "table", "tables")
_TYPE = {"number": "number", "integer": "integer", "string": "string", "boolean": "boolean",
         "numbers": "array of numbers", "per_joint": "number or array (one per joint)", "table": "table",
         "tables": "array of tables", "rows": "array of arrays (one per joint or row)"}


#: Defaults the reader computes from other keys, and tables that are optional (absent: the stated meaning).
_OPTIONAL = {
    "robot": {"name": "the file's stem"},
    "scenario": {"name": "the file's stem", "reference.stop_time": "``duration``",
                 "payload": "absent: none", "sensors": "absent: exact angles", "controller": "absent: the paper's"},
    "design": {"designs.NAME.gains.observer_poles": "one of the two", "designs.NAME.gains.observer_gain":
               "one of the two", "designs.NAME.structure.b": "from ``nominal``",
               "designs.NAME.structure.H0": "from ``nominal``",
               "designs.NAME.structure.nominal": "``'paper'``"},
    "gains": {},
    "sensors": {},
    "dispersions": {"name": "the file's stem", "duration": "the scenario's", "scenario": "the embedded one",
                    "robot": "the embedded one", "gains": "the embedded one",
                    "QUANTITY.per": "``'shared'`` (a scalar quantity), ``'link'``"},
}
#: Keys the reader takes from the table directly (no typed accessor records them).
_DIRECT = {
    "scenario": {"reference.shape": ("string or array (one per joint)", "required",
                                     "one of ``sin``, ``one_minus_cos``, ``zero``")},
    "design": {"designs.NAME.gains.observer_poles": ("a pair, or one pair per joint", "one of the two",
                                                     "real part < 0 (1/s)")},
    "gains": {},
    "dispersions": {".scenario": ("string (path, from the file's folder)", "the embedded one", ""),
                    ".robot": ("string (path, from the file's folder)", "the embedded one", ""),
                    ".gains": ("string (path, from the file's folder)", "the embedded one", "")},
}


@contextlib.contextmanager
def recording():
    """Record every key the package's TOML reader asks for: ``{key: (accessor, default, bounds)}``."""
    from udesmc.config import _reader

    rows: dict[str, tuple] = {}
    originals = {m: getattr(_reader.Table, m) for m in _ACCESSORS}

    def wrap(method):
        original = originals[method]

        def recorder(self, name, *args, **kwargs):
            pos = args[1:] if method == "per_joint" else args
            default = pos[0] if pos else kwargs.get("default", _reader._MISSING)
            bounds = {k: v for k, v in kwargs.items() if k != "default"}
            key = re.sub(r"\[\d+\]", "[]", self.key(name))
            rows.setdefault(key, (method, default, bounds))
            return original(self, name, *args, **kwargs)

        return recorder

    for m in _ACCESSORS:
        setattr(_reader.Table, m, wrap(m))
    try:
        yield rows
    finally:
        for m, f in originals.items():
            setattr(_reader.Table, m, f)


def _field_docs(*classes) -> dict[str, str]:
    """{field: description} from the Parameters sections of the given classes' docstrings."""
    from numpydoc.docscrape import NumpyDocString

    out: dict[str, str] = {}
    for cls in classes:
        doc = NumpyDocString(inspect.getdoc(cls) or "")
        for p in [*doc["Parameters"], *doc["Attributes"]]:
            text = " ".join(p.desc).strip()
            for n in p.name.split(","):
                out.setdefault(n.strip(), text)
    return out


def _fmt_default(default, missing) -> str:
    if default is missing:
        return "required"
    if isinstance(default, dict):
        return "{}" if not default else "(table)"
    if isinstance(default, float):
        return f"``{default:g}``"
    return f"``{default!r}``" if default is not None else "none"


def _fmt_bounds(bounds: dict) -> str:
    sym = {"gt": ">", "ge": ">=", "lt": "<", "le": "<=", "length": "length", "min_length": "at least"}
    parts = []
    for k, v in bounds.items():
        if v is None:
            continue
        if k == "choices":
            parts.append("one of " + ", ".join(f"``{c}``" for c in v))
        else:
            parts.append(f"{sym.get(k, k)} {v:g}" if isinstance(v, float) else f"{sym.get(k, k)} {v}")
    return "; ".join(parts)


def format_rows(kind: str) -> list[tuple[str, str, str, str, str]]:
    """(key, type, default, range, meaning) of every key of a file of `kind`, read from the package's reader."""
    from udesmc import config
    from udesmc.config import _reader, design, dispersions, gains, robot, scenario, sensors

    def read(name):
        return tomllib.loads(config.data_path(name).read_text(encoding="utf-8"))

    with recording() as rows:
        if kind == "robot":
            robot.parse_robot(read(robot.DEFAULT_ROBOT_FILE), "robot.toml")
            classes = {"": [robot.RobotParams], "base": [robot.Base], "arms[]": [robot.Arm],
                       "arms[].links[]": [robot.Link]}
        elif kind == "scenario":
            data = read(scenario.DEFAULT_SCENARIO_FILE)
            data.setdefault("controller", {})
            data.setdefault("payload", {"arm": 1, "mass": 0.0})
            data.setdefault("sensors", {})
            scenario.parse_scenario(data, "scenario.toml")
            classes = {"": [scenario.Scenario], "plant": [scenario.PlantSpec], "actuator": [scenario.ActuatorSpec],
                       "perturbation": [scenario.PerturbationSpec], "reference": [scenario.ReferenceSpec],
                       "controller": [scenario.ControllerOptions], "bounds": [scenario.Bounds],
                       "payload": [scenario.PayloadSpec], "sensors": [scenario.SensorSpec]}
        elif kind == "design":
            data = read("paper_designs.toml")
            design.parse_designs(data, "design.toml")
            one = next(d for d in data["designs"].values() if d["kind"] == "smc-ude")
            alt = {"designs": {"NAME": {**one, "gains": {**one["gains"]}}}}
            alt["designs"]["NAME"]["gains"].pop("observer_poles", None)
            alt["designs"]["NAME"]["gains"]["observer_gain"] = [[100.0, 2000.0]] * len(one["gains"]["lam"])
            alt["designs"]["NAME"]["structure"] = {"b": [1.0] * len(one["gains"]["lam"])}
            design.parse_designs(alt, "design.toml")
            alt["designs"]["NAME"]["structure"] = {"H0": [[1.0 if i == j else 0.0 for j in range(6)]
                                                         for i in range(6)]}
            design.parse_designs(alt, "design.toml")
            classes = {"designs.NAME": [design.Design], "designs.NAME.structure": [design.Structure],
                       "designs.NAME.gains": [gains.SMCUDEGains, gains.SMCGains, gains.PDUDEGains]}
        elif kind == "gains":
            gains.parse_gains(read(gains.DEFAULT_GAINS_FILE), "gains.toml")
            classes = {"smc_ude": [gains.SMCUDEGains], "smc": [gains.SMCGains], "pd_ude": [gains.PDUDEGains]}
        elif kind == "dispersions":
            data = read(dispersions.DEFAULT_DISPERSIONS_FILE)
            kinds = {"uniform": {"low": 0.9, "high": 1.1}, "normal": {"mean": 1.0, "sigma": 0.1},
                     "truncated_normal": {"low": 0.9, "high": 1.1, "mean": 1.0, "sigma": 0.1},
                     "log_uniform": {"low": 0.9, "high": 1.1}}
            for dist, keys in kinds.items():
                doc = {"name": "x", "duration": 1.0, "load_torque": {"distribution": dist, **keys}}
                dispersions.parse_dispersions(doc, "dispersions.toml")
            dispersions.parse_dispersions(data, "dispersions.toml")
            classes = {"": [dispersions.Dispersions], "QUANTITY": [dispersions.Dispersion, dispersions.Distribution]}
        elif kind == "sensors":
            data = read(sensors.PROFILES_FILE)[sensors.HARDWARE_PROFILE]
            sensors._parse(_reader.Table(data, "profile.toml"), "profile", "profile.toml")
            classes = {"": [sensors.SensorProfile]}
        else:
            raise ValueError(f"unknown file kind {kind!r}")
    out = []
    optional = _OPTIONAL.get(kind, {})
    docs = {prefix: _field_docs(*cls) for prefix, cls in classes.items()}
    names = {}
    if kind == "design":
        names = {re.sub(r"^designs\.[^.]+", "designs.NAME", k): v for k, v in rows.items()}
    elif kind == "dispersions":
        for k, v in rows.items():
            head, dot, rest = k.partition(".")
            names[f"QUANTITY.{rest}" if dot and head in dispersions.QUANTITIES else k] = v
        names = {k: v for k, v in names.items() if k.split(".")[0] not in dispersions.QUANTITIES}
    else:
        names = dict(rows)
    for k in list(names):   # a row the reader checks through a one-key wrapper table: the array itself
        parent = re.sub(r"\[\]\.\w+$", "", k)
        if parent != k and parent not in names:
            m, d, b = names.pop(k)
            names[parent] = ("rows", d, b)
    leaves = {k for k, (m, _, _) in names.items() if m not in ("table", "tables")}
    for key, (method, default, bounds) in names.items():
        if any(key.startswith(leaf + "[") or key.startswith(leaf + ".") for leaf in leaves if leaf != key):
            continue   # the reader's internals below a leaf (e.g. the rows of a matrix)
        prefix, _, field = key.rpartition(".")
        meaning = docs.get(prefix, {}).get(field, "")
        if not meaning and key == "designs":
            meaning = "One sub-table per design, ``[designs.NAME]``."
        shown = optional.get(key) or _fmt_default(default, _reader._MISSING)
        out.append((key, _TYPE[method], shown, _fmt_bounds(bounds), meaning))
        for extra, (typ, dflt, rng) in _DIRECT.get(kind, {}).items():   # keys the reader takes without an accessor
            if extra.rpartition(".")[0] == key:
                text = docs.get(key, {}).get(extra.rpartition(".")[2], "")
                out.append((extra, typ, dflt, rng, text))
    for extra, (typ, dflt, rng) in _DIRECT.get(kind, {}).items():     # top-level keys read without an accessor
        if extra.startswith("."):
            field = extra[1:]
            out.append((field, typ, dflt, rng, docs.get("", {}).get(field, "")))
    if kind == "dispersions":
        out = [(k, t, d, "one of ``shared``, ``link``, ``joint``, ``arm`` (a scalar quantity: ``shared``)"
                if k == "QUANTITY.per" else r, m) for k, t, d, r, m in out]
    return out


class FormatDirective(SphinxDirective):
    """``.. udesmc-format:: KIND``: the table of a TOML file's keys."""

    required_arguments = 1

    def run(self):
        kind = self.arguments[0]
        rows = format_rows(kind)
        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 22 14 10 14 40", "",
                 "   * - key", "     - type", "     - default", "     - range", "     - meaning (unit)"]
        for row in rows:
            lines.append(f"   * - ``{row[0]}``")
            lines += [f"     - {_escape_text(cell)}" if cell else "     -" for cell in row[1:]]
        if kind == "dispersions":
            from udesmc.config.dispersions import QUANTITIES
            lines += ["", "The quantities (``QUANTITY`` above), in the order that numbers their random streams:", "",
                      ".. list-table::", "   :header-rows: 1", "", "   * - QUANTITY", "     - drawn per",
                      "     - unit", "     - what"]
            for name, q in QUANTITIES.items():
                lines += [f"   * - ``{name}``", f"     - {q.kind}", f"     - {q.unit}", f"     - {q.what}"]
        node = nodes.container()
        self.state.nested_parse(StringList(lines, f"<udesmc-format {kind}>"), self.content_offset, node)
        return node.children


def _summaries_keep_abbreviations():
    """autosummary's one-line summaries end at the first sentence: not at "Eq. (15)", "e.g. x" or "i.e. y"."""
    from sphinx.ext import autosummary

    autosummary.periods_re = re.compile(r"(?<!\bEq)(?<!\bEqs)(?<!e\.g)(?<!i\.e)(?<!\bvs)\.(?:\s+)")


def setup(app):
    _summaries_keep_abbreviations()
    app.connect("config-inited", _generate_api)   # before Sphinx lists the sources autosummary reads
    app.connect("autodoc-process-docstring", _escape_bars)
    app.connect("autodoc-process-docstring", _validate)
    app.connect("autodoc-process-docstring", _drop_type_doc, priority=400)
    app.connect("missing-reference", _resolve_alias)
    app.add_directive("udesmc-cli", CliDirective)
    app.add_directive("udesmc-format", FormatDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
