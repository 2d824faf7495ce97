"""Print functions written in the loop subset of Python as C (the compiled backend of :mod:`udesmc.sim.loop`).

The sampled closed loop has one definition, :mod:`udesmc.sim.loop`, written in a small subset of
Python that runs as it stands (the Python backend, :mod:`udesmc.sim.pyloop`) and that this module
prints, statement for statement, as C (the compiled backend, :func:`udesmc.sim.compiled.closed_loop_source`).
Nothing of the loop is written twice.

The subset:

* a function's parameters and return carry their C type as a string annotation
  (``x: "double *"``, ``-> "long"``); a local is declared by its first, annotated, assignment
  (``t: float = 0.0`` gives ``double``, ``i: int = 0`` gives ``long``), or as an array of a
  constant length by ``a = vector(NJOINT)`` (doubles) or ``f = ivector(NJOINT)`` (longs);
* statements: assignment (one target: a name or ``array[index]``), augmented assignment,
  ``for v in range(...)`` (one to three arguments, a constant step), ``while``, ``if``/``elif``/
  ``else``, ``break``, ``continue``, ``return``, ``pass``, a call;
* expressions: numbers, names, ``array[index]`` (flat indices, arrays never sliced), the
  arithmetic operators (``//`` only between integers), comparisons (not chained),
  ``and``/``or``/``not``, ``a if c else b``, ``x is None`` / ``x is not None`` (a NULL pointer),
  and calls; ``abs``, ``sqrt``, ``nearbyint`` and ``inf`` are C's ``fabs``, ``sqrt``,
  ``nearbyint`` and ``INFINITY``;
* ``if python_hook(...):`` guards what only the Python backend runs (controllers written in
  Python, which the compiled loop never has): its body is not printed, its ``else`` is.

Anything else is refused with the line it is on (:class:`LoopSyntaxError`), so the definition
cannot drift into what the C does not mean.
"""

from __future__ import annotations

import ast
import inspect
import textwrap

__all__ = ["LoopSyntaxError", "function_source"]

_TYPES = {"float": "double", "int": "long"}
_CALLS = {"abs": "fabs"}
_NAMES = {"True": "1", "False": "0", "None": "0", "inf": "INFINITY"}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Mod: "%", ast.FloorDiv: "/"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_ARRAYS = {"vector": "double", "ivector": "long"}
HOOK = "python_hook"


class LoopSyntaxError(SyntaxError):
    """A construct of the loop definition that the C printer does not take (names the line)."""


class _Printer:
    def __init__(self, fn_name: str, first_line: int):
        self.fn_name, self.first_line = fn_name, first_line
        self.scopes: list[set[str]] = [set()]

    def fail(self, node, what: str):
        line = self.first_line + getattr(node, "lineno", 1) - 1
        raise LoopSyntaxError(f"{self.fn_name} (line {line}): {what}")

    # -- names ------------------------------------------------------------------------------
    def declared(self, name: str) -> bool:
        return any(name in s for s in self.scopes)

    def declare(self, name: str, node):
        if self.declared(name):
            self.fail(node, f"{name!r} is declared twice")
        self.scopes[-1].add(name)

    # -- expressions ------------------------------------------------------------------------
    def expr(self, e) -> str:
        if isinstance(e, ast.Constant):
            if isinstance(e.value, bool):
                return "1" if e.value else "0"
            if isinstance(e.value, int):
                return str(e.value)
            if isinstance(e.value, float):
                r = repr(e.value)
                return r if any(c in r for c in ".en") else r + ".0"
            if e.value is None:
                return "0"
            self.fail(e, f"constant {e.value!r}")
        if isinstance(e, ast.Name):
            return _NAMES.get(e.id, e.id)
        if isinstance(e, ast.BinOp) and type(e.op) in _BINOPS:
            return f"({self.expr(e.left)} {_BINOPS[type(e.op)]} {self.expr(e.right)})"
        if isinstance(e, ast.UnaryOp):
            op = {ast.USub: "-", ast.UAdd: "+", ast.Not: "!"}.get(type(e.op))
            if op is None:
                self.fail(e, "unary operator")
            return f"({op}{self.expr(e.operand)})"
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in e.values) + ")"
        if isinstance(e, ast.Compare):
            if len(e.ops) != 1:
                self.fail(e, "chained comparison")
            op, right = e.ops[0], e.comparators[0]
            if isinstance(op, (ast.Is, ast.IsNot)):
                if not (isinstance(right, ast.Constant) and right.value is None):
                    self.fail(e, "'is' other than 'is None'")
                return f"(!{self.expr(e.left)})" if isinstance(op, ast.Is) else f"(!!{self.expr(e.left)})"
            if type(op) not in _CMPOPS:
                self.fail(e, "comparison operator")
            return f"({self.expr(e.left)} {_CMPOPS[type(op)]} {self.expr(right)})"
        if isinstance(e, ast.IfExp):
            return f"({self.expr(e.test)} ? {self.expr(e.body)} : {self.expr(e.orelse)})"
        if isinstance(e, ast.Subscript):
            if not isinstance(e.value, ast.Name) or isinstance(e.slice, (ast.Slice, ast.Tuple)):
                self.fail(e, "only flat indexing of a named array")
            return f"{e.value.id}[{self.expr(e.slice)}]"
        if isinstance(e, ast.Call):
            if not isinstance(e.func, ast.Name) or e.keywords:
                self.fail(e, "only calls of a named function with positional arguments")
            name = _CALLS.get(e.func.id, e.func.id)
            return f"{name}(" + ", ".join(self.expr(a) for a in e.args) + ")"
        self.fail(e, f"expression {type(e).__name__}")

    # -- statements -------------------------------------------------------------------------
    def block(self, body, indent: int, scoped: bool = True) -> list[str]:
        if scoped:
            self.scopes.append(set())
        out = []
        for s in body:
            out += self.stmt(s, indent)
        if scoped:
            self.scopes.pop()
        return out

    def stmt(self, s, ind: int) -> list[str]:
        pad = "    " * ind
        if isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
                return []                                       # a docstring
            if not isinstance(s.value, ast.Call):
                self.fail(s, "an expression statement that is not a call")
            return [pad + self.expr(s.value) + ";"]
        if isinstance(s, ast.Pass):
            return []
        if isinstance(s, ast.AnnAssign):
            if not isinstance(s.target, ast.Name) or s.value is None:
                self.fail(s, "a declaration is 'name: float|int = value'")
            kind = s.annotation.id if isinstance(s.annotation, ast.Name) else None
            if kind not in _TYPES:
                self.fail(s, "a local is 'float' or 'int'")
            self.declare(s.target.id, s)
            return [f"{pad}{_TYPES[kind]} {s.target.id} = {self.expr(s.value)};"]
        if isinstance(s, ast.Assign):
            if len(s.targets) != 1:
                self.fail(s, "one target per assignment")
            t, v = s.targets[0], s.value
            if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id in _ARRAYS:
                if not isinstance(t, ast.Name) or len(v.args) != 1:
                    self.fail(s, "an array is 'name = vector(length)'")
                self.declare(t.id, s)
                return [f"{pad}{_ARRAYS[v.func.id]} {t.id}[{self.expr(v.args[0])}];"]
            if isinstance(t, ast.Name) and not self.declared(t.id):
                self.fail(s, f"{t.id!r} is assigned before it is declared ('{t.id}: float = ...')")
            if not isinstance(t, (ast.Name, ast.Subscript)):
                self.fail(s, "the target is a name or array[index]")
            return [f"{pad}{self.expr(t)} = {self.expr(v)};"]
        if isinstance(s, ast.AugAssign):
            if type(s.op) not in _BINOPS or isinstance(s.op, ast.FloorDiv):
                self.fail(s, "augmented operator")
            return [f"{pad}{self.expr(s.target)} {_BINOPS[type(s.op)]}= {self.expr(s.value)};"]
        if isinstance(s, ast.For):
            return self.for_(s, ind)
        if isinstance(s, ast.While):
            if s.orelse:
                self.fail(s, "while ... else")
            return [f"{pad}while ({self.expr(s.test)}) {{"] + self.block(s.body, ind + 1) + [pad + "}"]
        if isinstance(s, ast.If):
            return self.if_(s, ind)
        if isinstance(s, ast.Break):
            return [pad + "break;"]
        if isinstance(s, ast.Continue):
            return [pad + "continue;"]
        if isinstance(s, ast.Return):
            return [pad + ("return;" if s.value is None else f"return {self.expr(s.value)};")]
        self.fail(s, f"statement {type(s).__name__}")

    def if_(self, s, ind: int, prefix: str = "if") -> list[str]:
        pad = "    " * ind
        test = s.test
        if isinstance(test, ast.Call) and isinstance(test.func, ast.Name) and test.func.id == HOOK:
            return self.block(s.orelse, ind, scoped=True) if s.orelse else []
        out = [f"{pad}{prefix} ({self.expr(test)}) {{"] + self.block(s.body, ind + 1)
        if len(s.orelse) == 1 and isinstance(s.orelse[0], ast.If):
            first = self.if_(s.orelse[0], ind, "} else if")
            return out + first
        if s.orelse:
            out += [pad + "} else {"] + self.block(s.orelse, ind + 1)
        return out + [pad + "}"]

    def for_(self, s, ind: int) -> list[str]:
        pad = "    " * ind
        it = s.iter
        if (not isinstance(s.target, ast.Name) or s.orelse or not isinstance(it, ast.Call)
                or not isinstance(it.func, ast.Name) or it.func.id != "range" or not 1 <= len(it.args) <= 3):
            self.fail(s, "only 'for name in range(...)'")
        v = s.target.id
        args = [self.expr(a) for a in it.args]
        lo, hi = ("0", args[0]) if len(args) == 1 else (args[0], args[1])
        step = 1
        if len(args) == 3:
            st = it.args[2]
            neg = isinstance(st, ast.UnaryOp) and isinstance(st.op, ast.USub)
            c = st.operand if neg else st
            if not (isinstance(c, ast.Constant) and isinstance(c.value, int) and c.value > 0):
                self.fail(s, "a range step is a nonzero integer constant")
            step = -c.value if neg else c.value
        cmp = "<" if step > 0 else ">"
        inc = f"{v} += {step}" if step != 1 else f"++{v}"
        self.scopes.append({v})
        body = self.block(s.body, ind + 1)
        self.scopes.pop()
        return [f"{pad}for (long {v} = {lo}; {v} {cmp} {hi}; {inc}) {{"] + body + [pad + "}"]


def function_source(fn, static: bool = False, name: str | None = None) -> str:
    """The C definition of `fn`, a function written in the loop subset (see the module notes).

    Parameters
    ----------
    fn : function
        Its parameters and return annotated with C types as strings.
    static : bool
        Print it ``static`` (a helper of the translation unit).
    name : str, optional
        The C name; default the function's own.

    Returns
    -------
    str
        The C function, with the first line of its docstring as a comment above it.

    Raises
    ------
    LoopSyntaxError
        For a construct outside the subset, naming the function and the line.
    """
    lines, first = inspect.getsourcelines(fn)
    tree = ast.parse(textwrap.dedent("".join(lines)))
    f = tree.body[0]
    pr = _Printer(fn.__name__, first)
    params = []
    for a in f.args.args:
        if not (isinstance(a.annotation, ast.Constant) and isinstance(a.annotation.value, str)):
            pr.fail(a, f"parameter {a.arg!r} needs its C type as a string annotation")
        ctype = a.annotation.value
        params.append(f"{ctype}{'' if ctype.endswith('*') else ' '}{a.arg}")
        pr.scopes[0].add(a.arg)
    if f.args.vararg or f.args.kwarg or f.args.kwonlyargs or f.args.defaults:
        pr.fail(f, "only plain positional parameters")
    ret = f.returns.value if isinstance(f.returns, ast.Constant) else None
    if not isinstance(ret, str):
        pr.fail(f, "the return needs its C type as a string annotation")
    doc = ast.get_docstring(f)
    head = f"/* {fn.__module__}.{fn.__name__}: {doc.splitlines()[0]} */\n" if doc else ""
    body = pr.block(f.body, 1, scoped=False)
    return (head + ("static " if static else "") + f"{ret} {name or fn.__name__}({', '.join(params)}) {{\n"
            + "\n".join(body) + "\n}\n")
