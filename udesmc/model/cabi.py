"""The interface to compiled code, described once.

Every exported C function is one :class:`CFunction` row: its name, return type and
named, typed arguments, and for every array argument its shape in terms of named
dimensions (``"n"``, ``"B"``, ``"N"``, ``"K"``, ...). From that one row come

- the C prototype placed in front of the hand-written C source
  (:meth:`CFunction.prototype`): a definition that disagrees with the table in type
  or number of arguments stops the compiler ("conflicting types"), and a test
  compares the argument names of the definitions with the table;
- the ctypes ``argtypes``/``restype`` (:meth:`CFunction.bind`);
- the checked argument tuple (:meth:`CFunction.arguments`): the arguments are
  passed by NAME, every array is checked for dtype, shape, C-contiguity and (for
  an output) writeability before its address is taken, so a wrong array raises
  ``ValueError`` naming the function and the argument instead of corrupting memory.

Constants that size C buffers are emitted into the source from Python
(:func:`define`), so C and Python read the same number.
"""

from __future__ import annotations

import ctypes
import re
from dataclasses import dataclass

import numpy as np

__all__ = ["Arg", "CFunction", "define", "prototypes", "definition_signatures"]

# C type -> (ctypes type for argtypes, numpy dtype of the pointed-to data or None for a scalar)
_TYPES = {
    "long": (ctypes.c_long, None),
    "double": (ctypes.c_double, None),
    "const double *": (ctypes.c_void_p, np.dtype(np.float64)),
    "double *": (ctypes.c_void_p, np.dtype(np.float64)),
    "const long *": (ctypes.c_void_p, np.dtype("l")),
    "long *": (ctypes.c_void_p, np.dtype("l")),
}
_RESTYPES = {"long": ctypes.c_long, "void": None}


@dataclass(frozen=True)
class Arg:
    """One argument of an exported C function.

    Parameters
    ----------
    name : str
        The C parameter name (also the keyword of :meth:`CFunction.arguments`).
    ctype : str
        One of ``long``, ``double``, ``const double *``, ``double *``, ``const long *``, ``long *``.
    shape : tuple of (int or str), optional
        For a pointer: the array's shape; a str is an expression in the call's named
        dimensions (``"n + 1"``, ``"2 * N"``). None for a scalar.
    optional : bool
        A pointer that may be NULL (``None``).
    """

    name: str
    ctype: str
    shape: tuple | None = None
    optional: bool = False

    def __post_init__(self):
        if self.ctype not in _TYPES:
            raise ValueError(f"argument {self.name!r}: unknown C type {self.ctype!r}")
        if self.pointer != (self.shape is not None):
            raise ValueError(f"argument {self.name!r}: a pointer needs a shape, a scalar none")

    @property
    def pointer(self) -> bool:
        """True for an array argument."""
        return self.ctype.endswith("*")

    @property
    def output(self) -> bool:
        """True for an array the C function writes."""
        return self.pointer and not self.ctype.startswith("const")

    def declaration(self) -> str:
        """The C parameter declaration, e.g. ``const double *p``.

        Returns
        -------
        str
        """
        return f"{self.ctype}{self.name}" if self.pointer else f"{self.ctype} {self.name}"


def _dim(expr, dims: dict) -> int:
    if isinstance(expr, int):
        return expr
    return int(eval(expr, {"__builtins__": {}}, dims))   # the table's own constant expressions only


@dataclass(frozen=True)
class CFunction:
    """One exported C function: name, return type and named typed arguments.

    Parameters
    ----------
    name : str
    restype : {"long", "void"}
    args : tuple of Arg
    doc : str
        What it computes (goes into the generated source as a comment).
    """

    name: str
    restype: str
    args: tuple
    doc: str = ""

    def __post_init__(self):
        if self.restype not in _RESTYPES:
            raise ValueError(f"{self.name}: unknown return type {self.restype!r}")
        names = [a.name for a in self.args]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: repeated argument names {names}")

    def prototype(self) -> str:
        """The C declaration, e.g. ``long udesmc_fd(long n, const double *p, ...);``.

        Returns
        -------
        str
        """
        return f"{self.restype} {self.name}({', '.join(a.declaration() for a in self.args)});"

    @property
    def argtypes(self) -> list:
        """The ctypes argument types in C order."""
        return [_TYPES[a.ctype][0] for a in self.args]

    def bind(self, lib):
        """The ctypes function of `lib` with argtypes and restype set from this row.

        Parameters
        ----------
        lib : ctypes.CDLL

        Returns
        -------
        ctypes function pointer
        """
        fn = getattr(lib, self.name)
        fn.argtypes = self.argtypes
        fn.restype = _RESTYPES[self.restype]
        return fn

    def arguments(self, dims: dict | None = None, **values) -> tuple:
        """The positional argument tuple for a call, from the arguments by name, every array checked.

        Parameters
        ----------
        dims : dict, optional
            Named dimensions of the shapes besides the scalar arguments (which count as
            dimensions under their own names), e.g. ``{"N": 9, "K": 6}``.
        **values
            Every argument by its C name: scalars as numbers, arrays as numpy arrays
            (``None`` for an optional one).

        Returns
        -------
        tuple
            Scalars converted to int/float and arrays replaced by their data addresses, in C order.

        Raises
        ------
        TypeError
            If an argument is missing or unknown.
        ValueError
            If an array has the wrong dtype or shape, is not C-contiguous, or is read-only
            where the function writes it (the message names the function and the argument).
        """
        names = [a.name for a in self.args]
        missing = [n for n in names if n not in values]
        extra = [n for n in values if n not in names]
        if missing or extra:
            raise TypeError(f"{self.name}: missing arguments {missing}, unknown arguments {extra}")
        env = dict(dims or {})
        for a in self.args:                      # the scalars first: they are dimensions of the arrays
            if not a.pointer:
                env[a.name] = int(values[a.name]) if a.ctype == "long" else float(values[a.name])
        out = []
        for a in self.args:
            v = values[a.name]
            if not a.pointer:
                out.append(env[a.name])
                continue
            if v is None:
                if not a.optional:
                    raise ValueError(f"{self.name}: argument {a.name!r} must be an array, got None")
                out.append(None)
                continue
            want = tuple(_dim(d, env) for d in a.shape)
            dtype = _TYPES[a.ctype][1]
            if not isinstance(v, np.ndarray):
                raise ValueError(f"{self.name}: argument {a.name!r} must be a numpy array, got {type(v).__name__}")
            if v.dtype != dtype:
                raise ValueError(f"{self.name}: argument {a.name!r} must have dtype {dtype}, got {v.dtype}")
            if v.shape != want:
                raise ValueError(f"{self.name}: argument {a.name!r} must have shape {want}, got {v.shape}")
            if not v.flags.c_contiguous:
                raise ValueError(f"{self.name}: argument {a.name!r} must be C-contiguous")
            if a.output and not v.flags.writeable:
                raise ValueError(f"{self.name}: argument {a.name!r} is written by C and must be writeable")
            out.append(v.__array_interface__["data"][0])
        return tuple(out)


def prototypes(functions) -> str:
    """The C prototypes of `functions`, one per line, each after a comment with its doc.

    Parameters
    ----------
    functions : iterable of CFunction
        The table's rows.

    Returns
    -------
    str
        C declarations, ending in a newline.
    """
    lines = []
    for f in functions:
        if f.doc:
            lines.append(f"/* {f.doc} */")
        lines.append(f.prototype())
    return "\n".join(lines) + "\n"


def define(name: str, value: int) -> str:
    """``#define NAME value``: a constant sizing C buffers, emitted from its one Python definition.

    Parameters
    ----------
    name : str
        The macro's name.
    value : int
        Its value.

    Returns
    -------
    str
        One line of C (no newline).
    """
    return f"#define {name} {int(value)}"


_DEF = re.compile(r"^(long|void)\s+(udesmc_\w+)\s*\(([^)]*)\)\s*\{", re.M)
_PARAM = re.compile(r"^(const\s+)?(long|double)\s*(\*)?\s*(\w+)$")


def definition_signatures(source: str) -> dict:
    """{name: (restype, ((C type, name), ...))} of the exported definitions (``udesmc_*``) in C `source`.

    Used by the tests to compare the hand-written definitions with the table, names
    included (the compiler catches a type mismatch; two swapped arrays of one type it cannot).

    Parameters
    ----------
    source : str
        C source text.

    Returns
    -------
    dict
        ``{function name: (return type, ((parameter C type, parameter name), ...))}``.

    Raises
    ------
    ValueError
        If a parameter of an exported definition is not of the form ``[const] long|double [*] name``.
    """
    out = {}
    for m in _DEF.finditer(source):
        params = []
        for p in " ".join(m.group(3).split()).split(","):
            pm = _PARAM.match(p.strip())
            if pm is None:
                raise ValueError(f"{m.group(2)}: cannot read parameter {p.strip()!r}")
            const, base, star, name = pm.groups()
            params.append(((("const " if const else "") + base + (" *" if star else "")), name))
        out[m.group(2)] = (m.group(1), tuple(params))
    return out
