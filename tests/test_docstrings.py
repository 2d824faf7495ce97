"""Every public callable of udesmc documents its parameters and what it returns (numpydoc).

A public callable is a function or class named in its module's ``__all__`` and defined in that
module, in every module of ``udesmc`` except the command line (``udesmc.cli``). The rules:

1. it has a docstring;
2. every parameter of its signature is listed under ``Parameters`` (for a class: the parameters
   of its ``__init__``, in the class or the ``__init__`` docstring; for a dataclass: its fields,
   under ``Parameters`` or ``Attributes``); ``*args`` may be written ``*args`` or ``args``;
3. ``Parameters`` lists no name the signature does not have (stale documentation);
4. a function that returns a value has a ``Returns`` section (a generator: ``Yields``). It returns
   a value when its return annotation says so, or, without an annotation, when its own body (not a
   nested function or class) has a ``return <value>`` other than ``return None``;
5. rules 2-4 hold for every public method (a name without a leading underscore, defined in the
   class itself; properties are left out) of a public class, ``self``/``cls`` not counted.

Modules in :data:`NOT_YET` are exempt while they are being reworked; a module in it that passes
makes the suite fail, so the list is kept to what still needs doing.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
import textwrap
from collections.abc import Iterator

import pytest

import udesmc

#: Modules whose docstrings are still to be completed: none, every module is checked. The set stays
#: (empty) so the rules below keep their form; it may only shrink, so never add a module to it: a new
#: module is documented when it is merged.
NOT_YET: set[str] = set()
#: How many modules NOT_YET held when the last modules were merged into it (it may only shrink).
NOT_YET_AT_START = 0

EXCLUDED_PACKAGES = ("udesmc.cli",)

_SECTION_NAMES = ("Parameters", "Other Parameters", "Attributes", "Returns", "Yields", "Receives", "Raises",
                  "Warns", "Warnings", "See Also", "Notes", "References", "Examples", "Methods")


# -- a small numpydoc reader ---------------------------------------------------------------------

def sections(doc: str) -> dict[str, str]:
    """{section title: body} of a cleaned docstring (``inspect.cleandoc``), numpydoc headers only.

    A header is a known section title on its own line, underlined by dashes on the next line.
    """
    lines = doc.splitlines()
    starts = []
    for i in range(len(lines) - 1):
        title, rule = lines[i].strip(), lines[i + 1].strip()
        if title in _SECTION_NAMES and len(rule) >= 3 and set(rule) == {"-"}:
            starts.append((i, title))
    out = {}
    for n, (i, title) in enumerate(starts):
        end = starts[n + 1][0] if n + 1 < len(starts) else len(lines)
        out[title] = "\n".join(lines[i + 2:end])
    return out


def entry_names(body: str) -> set[str]:
    """Names listed in a Parameters-like section: each unindented line ``name[, name] [: type]``."""
    names = set()
    for line in body.splitlines():
        if not line.strip() or line[:1].isspace():
            continue
        head = line.split(" : ", 1)[0].rstrip(":").strip()
        for part in head.split(","):
            name = part.strip()
            if re.fullmatch(r"\*{0,2}[A-Za-z_]\w*", name):
                names.add(name)
    return names


# -- what a callable must document ---------------------------------------------------------------

def _own_returns(func) -> tuple[bool, bool]:
    """(returns a value, yields) read from the function's own body by AST."""
    try:
        source = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False, False
    tree = ast.parse(source)
    top = next((n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))), None)
    if top is None:
        return False, False
    returns = yields = False
    todo = list(top.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            returns = True
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            yields = True
        todo.extend(ast.iter_child_nodes(node))
    return returns, yields


def returns_value(func) -> bool:
    """Whether `func` returns a value: its return annotation, else a ``return <value>`` in its body."""
    ann = inspect.signature(func).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, type(None), "None")
    return _own_returns(func)[0]


def _signature_names(func, *, bound: bool) -> list[str]:
    params = list(inspect.signature(func).parameters.values())
    if bound and params:
        params = params[1:]                       # self
    out = []
    for p in params:
        prefix = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(p.kind, "")
        out.append(prefix + p.name)
    return out


def _python_init(cls):
    """The ``__init__`` written in Python that constructs `cls` (own or inherited), or None."""
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is not None:
            return init if inspect.isfunction(init) else None
    return None


def _methods(cls) -> list[tuple[str, object, bool]]:
    """(name, function, bound) of each public method defined in `cls` itself (not properties)."""
    out = []
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, staticmethod):
            out.append((name, attr.__func__, False))
        elif isinstance(attr, classmethod):
            out.append((name, attr.__func__, True))
        elif inspect.isfunction(attr):
            out.append((name, attr, True))
    return out


def problems(obj, *, bound: bool = False) -> list[str]:
    """What is missing from the docstring of the public function or class `obj` (empty: compliant).

    `bound` marks a method whose first parameter (self, cls) is not documented.
    """
    doc = inspect.cleandoc(obj.__doc__ or "")     # a class's own docstring, never a base class's
    if not doc.strip():
        return ["no docstring"]
    found = sections(doc)
    out = []
    if inspect.isclass(obj):
        if dataclasses.is_dataclass(obj):
            wanted = [f.name for f in dataclasses.fields(obj) if f.init]
            have = entry_names(found.get("Parameters", "")) | entry_names(found.get("Attributes", ""))
            listed = set()                        # Attributes may document properties as well
        else:
            init = _python_init(obj)
            wanted = [] if init is None else _signature_names(init, bound=True)
            init_doc = sections(inspect.getdoc(init) or "") if init is not None and init.__doc__ else {}
            listed = entry_names(found.get("Parameters", "")) | entry_names(init_doc.get("Parameters", ""))
            have = listed | entry_names(found.get("Other Parameters", ""))
    else:
        wanted = _signature_names(obj, bound=bound)
        listed = entry_names(found.get("Parameters", ""))
        have = listed | entry_names(found.get("Other Parameters", ""))
    missing = [n for n in wanted if n not in have and n.lstrip("*") not in have]
    if missing:
        out.append(f"parameters not documented: {', '.join(missing)}")
    plain = {n.lstrip("*") for n in wanted}
    extra = sorted(n for n in listed if n.lstrip("*") not in plain)
    if extra:
        out.append(f"documented but not parameters: {', '.join(extra)}")
    if inspect.isfunction(obj):
        if inspect.isgeneratorfunction(obj):
            if "Yields" not in found:
                out.append("generator without a Yields section")
        elif returns_value(obj) and "Returns" not in found:
            out.append("returns a value but has no Returns section")
    else:
        for name, func, is_bound in _methods(obj):
            out += [f"method {name}: {p}" for p in problems(func, bound=is_bound)]
    return out


def public_callables(module) -> list[tuple[str, object]]:
    """(name, object) of each function or class in ``module.__all__`` defined in `module`."""
    out = []
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            out.append((name, obj))
    return out


def package_modules() -> Iterator[str]:
    """Every module name of udesmc (the package itself included) outside :data:`EXCLUDED_PACKAGES`."""
    yield udesmc.__name__
    for info in pkgutil.walk_packages(udesmc.__path__, udesmc.__name__ + "."):
        if not any(info.name == p or info.name.startswith(p + ".") for p in EXCLUDED_PACKAGES):
            yield info.name


MODULES = sorted(package_modules())
CHECKED = [(m, n) for m in MODULES if m not in NOT_YET
           for n, _ in public_callables(importlib.import_module(m))]


# -- the rules, on the package -------------------------------------------------------------------

@pytest.mark.parametrize("module, name", CHECKED, ids=[f"{m}.{n}" for m, n in CHECKED])
def test_public_callable_is_documented(module, name):
    found = problems(getattr(importlib.import_module(module), name))
    assert not found, f"{module}.{name}: " + "; ".join(found)


def test_not_yet_lists_only_modules_that_still_fail():
    unknown = sorted(NOT_YET - set(MODULES))
    assert not unknown, f"NOT_YET names modules that do not exist: {unknown}"
    done = sorted(m for m in NOT_YET
                  if not any(problems(obj) for _, obj in public_callables(importlib.import_module(m))))
    assert not done, f"these modules pass now: remove them from NOT_YET: {done}"


def test_not_yet_only_shrinks():
    """NOT_YET may lose modules, never gain one."""
    assert len(NOT_YET) <= NOT_YET_AT_START


def test_every_other_module_is_checked():
    """Each module with public callables is either checked or listed in NOT_YET, and most are checked."""
    with_callables = {m for m in MODULES if public_callables(importlib.import_module(m))}
    assert with_callables - NOT_YET == {m for m, _ in CHECKED}
    assert len(with_callables - NOT_YET) >= 17


# -- the checker itself, on small synthetic callables --------------------------------------------

def _complete(theta, rate, *, lam=1.0):
    """Sliding surface.

    Parameters
    ----------
    theta, rate : float
        Angle (rad) and rate (rad/s).
    lam : float
        Slope (1/s).

    Returns
    -------
    float
        The surface (rad/s).
    """
    return rate + lam * theta


def _missing_parameter(theta, rate):
    """Sliding surface.

    Parameters
    ----------
    theta : float
        Angle (rad).

    Returns
    -------
    float
    """
    return rate + theta


def _missing_returns(theta):
    """Double it.

    Parameters
    ----------
    theta : float
        Angle (rad).
    """
    return 2 * theta


def _annotated_missing_returns(theta) -> float:
    """Double it, computed elsewhere.

    Parameters
    ----------
    theta : float
        Angle (rad).
    """
    out = []
    out.append(2 * theta)


def _nested_return_only(theta):
    """Builds a closure and keeps it; returns nothing itself.

    Parameters
    ----------
    theta : float
        Angle (rad).
    """
    def inner():
        return theta
    _ = inner
    return None


def _stale(theta):
    """One parameter documented twice over.

    Parameters
    ----------
    theta : float
        Angle (rad).
    rate : float
        No longer a parameter.
    """


def _star(*poles, **options):
    """Variadic.

    Parameters
    ----------
    *poles : complex
        Poles (1/s).
    options : dict
        Passed on.
    """


def _no_doc(x):
    return x


@dataclasses.dataclass(frozen=True)
class _Fields:
    """A result.

    Attributes
    ----------
    gain : float
        Gain (1/s).
    """

    gain: float
    tf: float


class _Init:
    """A block.

    Parameters
    ----------
    b : float
        Input gain (1/(kg m^2)).
    """

    def __init__(self, b, tf):
        self.b, self.tf = b, tf


class _Methods:
    """A block whose methods are checked (nothing to construct)."""

    def documented(self, rate):
        """The rate in degrees per second.

        Parameters
        ----------
        rate : float
            Rate (rad/s).

        Returns
        -------
        deg_per_s : float
        """
        return rate * 57.29577951308232

    @classmethod
    def build(cls, b):
        """Build one.

        Parameters
        ----------
        b : float
            Input gain (1/(kg m^2)).

        Returns
        -------
        _Methods
        """
        return cls()

    @staticmethod
    def helper(x):
        """Helps."""
        return x

    @property
    def gain(self):
        """A property: never checked for parameters or returns."""
        return 1.0

    def _private(self, y):
        return y


class _InitDocumentsItself:
    """A block (parameters in ``__init__``)."""

    def __init__(self, b):
        """Build it.

        Parameters
        ----------
        b : float
            Input gain (1/(kg m^2)).
        """
        self.b = b


class _Error(Exception):
    """An error with Exception's own constructor: nothing to document."""


def test_checker_passes_a_complete_docstring():
    assert problems(_complete) == []
    assert problems(_star) == []
    assert problems(_nested_return_only) == []
    assert problems(_InitDocumentsItself) == []
    assert problems(_Error) == []


def test_checker_catches_a_missing_parameter():
    assert problems(_missing_parameter) == ["parameters not documented: rate"]


def test_checker_catches_a_missing_returns_section():
    assert problems(_missing_returns) == ["returns a value but has no Returns section"]
    assert problems(_annotated_missing_returns) == ["returns a value but has no Returns section"]


def test_checker_catches_stale_and_absent_docstrings():
    assert problems(_stale) == ["documented but not parameters: rate"]
    assert problems(_no_doc) == ["no docstring"]


def test_checker_reads_classes_and_dataclasses():
    assert problems(_Fields) == ["parameters not documented: tf"]
    assert problems(_Init) == ["parameters not documented: tf"]


def test_checker_reads_public_methods():
    assert problems(_Methods) == ["method helper: parameters not documented: x",
                                  "method helper: returns a value but has no Returns section"]


def test_section_reader_needs_an_underlined_title():
    doc = inspect.cleandoc("""Summary mentioning Parameters in prose.

    Parameters
    ----------
    a, b : float
        Two.
    *c
        More.

    Returns
    -------
    out : float
    """)
    found = sections(doc)
    assert sorted(found) == ["Parameters", "Returns"]
    assert entry_names(found["Parameters"]) == {"a", "b", "*c"}
    assert entry_names(found["Returns"]) == {"out"}
