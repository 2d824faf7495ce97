"""The API reference's plan: every public name of the package, from the ``__all__`` of every public module.

Plain Python (no Sphinx), so the test suite can check the reference covers every public name
(``tests/test_docs_api.py``) without building the site. ``udesmc_docs`` writes the pages from it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

PACKAGE = "udesmc"

#: Names an ``__all__`` lists that its module does not define, known and left for now: {dotted name: why}.
#: Any other such name fails the build. ``tests/test_docs_api.py`` checks the same.
KNOWN_MISSING: dict = {}


# ---------------------------------------------------------------- the public names
def public_modules(package: str = PACKAGE) -> list[str]:
    """Every public module of `package` (itself first), in import order of depth then name.

    A module is public when no part of its dotted name starts with ``_``.
    """
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return sorted(names, key=lambda n: (n.count("."), n))


def _is_documentable(obj) -> bool:
    return inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj)


def api_plan(package: str = PACKAGE) -> dict[str, dict]:
    """What each module page shows: ``{module: {"own": [...], "elsewhere": [...], "submodules": [...]}}``.

    ``own`` are the names of the module's ``__all__`` documented on its page (each public
    function and class once, at the shallowest module that exports it; data everywhere it is
    exported); ``elsewhere`` maps the other names to the path they are documented at;
    ``submodules`` the public modules directly below a package.
    """
    modules = public_modules(package)
    seen: dict[int, str] = {}
    plan: dict[str, dict] = {}
    for name in modules:
        mod = importlib.import_module(name)
        own, elsewhere = [], []
        for attr in getattr(mod, "__all__", ()):
            if not hasattr(mod, attr):
                if f"{name}.{attr}" in KNOWN_MISSING:
                    continue
                raise RuntimeError(f"{name}.__all__ lists {attr!r}, which {name} does not define")
            obj = getattr(mod, attr)
            if inspect.ismodule(obj):
                continue
            if _is_documentable(obj):
                if id(obj) in seen:
                    elsewhere.append((attr, seen[id(obj)]))
                    continue
                seen[id(obj)] = f"{name}.{attr}"
            own.append(attr)
        subs = [m for m in modules if m.rpartition(".")[0] == name]
        plan[name] = {"own": own, "elsewhere": elsewhere, "submodules": subs,
                      "has_all": hasattr(mod, "__all__")}
    return plan


def documented_paths(plan: dict[str, dict]) -> set[str]:
    """Every dotted name the API reference gives a page or an entry (own names and modules)."""
    out = set(plan)
    for module, entry in plan.items():
        out.update(f"{module}.{n}" for n in entry["own"])
    return out


def write_api(outdir: Path, package: str = PACKAGE) -> dict[str, dict]:
    """Write one reStructuredText page per public module into `outdir`; returns the plan.

    A page holds the module's docstring, a summary table of its public names, then each name in
    full: a class with its public methods and properties, a function, a constant.
    """
    plan = api_plan(package)
    outdir.mkdir(parents=True, exist_ok=True)
    for module, entry in plan.items():
        mod = importlib.import_module(module)
        title = f"``{module}``"
        lines = [title, "=" * len(title), "", f".. automodule:: {module}", "", f".. currentmodule:: {module}", ""]
        if entry["submodules"]:
            lines += [".. rubric:: Modules", "", ".. autosummary::", ""]
            lines += [f"   {m.rpartition('.')[2]}" for m in entry["submodules"]]
            lines += ["", ".. toctree::", "   :hidden:", ""]
            lines += [f"   {m}" for m in entry["submodules"]]
            lines.append("")
        if entry["own"]:
            lines += [f".. rubric:: Public names ({module}.__all__)", "", ".. autosummary::", ""]
            lines += [f"   {n}" for n in entry["own"]]
            lines.append("")
        if entry["elsewhere"]:
            lines += [".. rubric:: Also exported here", "",
                      "Documented at the package above that exports them:", ""]
            lines += [f"- ``{n}``: :obj:`{path}`" for n, path in entry["elsewhere"]]
            lines.append("")
        for n in entry["own"]:
            obj = getattr(mod, n)
            if inspect.isclass(obj):
                lines += [f".. autoclass:: {n}", "   :members:", "   :show-inheritance:", ""]
            elif _is_documentable(obj):
                lines += [f".. autofunction:: {n}", ""]
            else:
                lines += [f".. autodata:: {n}"] + (["   :no-value:"] if len(repr(obj)) > 70 else []) + [""]
        text = "\n".join(lines)
        path = outdir / f"{module}.rst"
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    keep = {f"{m}.rst" for m in plan}
    for path in outdir.glob("*.rst"):   # pages of modules no longer public
        if path.name not in keep:
            path.unlink()
    return plan
