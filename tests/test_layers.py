"""The package's layers: every import (module level or inside a function) points down, and no import closes a cycle.

Layers, bottom up: errors and util; config; model; control; linear and sim side by side; blocks;
studies; report; cli. A module may import from its own subpackage or from a lower layer only.
The package root ``udesmc/__init__.py`` (the public face) is exempt from the layer rule.
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "udesmc"

#: Rank of each top-level part of the package; an import must go to a strictly lower rank or stay inside its part.
LAYERS = {"_version": 0, "errors": 0, "util": 0, "config": 1, "model": 2, "control": 3, "linear": 4, "sim": 4,
          "blocks": 5, "studies": 6, "report": 7, "cli": 8, "__main__": 9}


def module_names(root: Path, package: str) -> dict[str, Path]:
    """{dotted module name: file} for every .py file below `root` (the package folder named `package`)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = [package, *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_package(name: str, modules: dict[str, Path]) -> bool:
    return name in modules and modules[name].name == "__init__.py"


def imports_of(name: str, path: Path, modules: dict[str, Path], package: str) -> list[tuple[str, int]]:
    """Modules of the package that `name` imports anywhere in its file, with the line of each import."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = name if _is_package(name, modules) else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == package or alias.name.startswith(package + "."):
                    target = alias.name
                    while target not in modules and "." in target:
                        target = target.rpartition(".")[0]
                    out.append((target, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[:len(base) - (node.level - 1)]
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if not (base == package or base.startswith(package + ".")):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.append((sub if sub in modules else base, node.lineno))
    return [(t, line) for t, line in out if t in modules and t != name]


def import_graph(root: Path = ROOT, package: str = "udesmc") -> dict[str, list[tuple[str, int]]]:
    """{module: [(imported module, line), ...]} over the whole package."""
    modules = module_names(root, package)
    return {name: imports_of(name, path, modules, package) for name, path in modules.items()}


def _part(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def layer_violations(graph: dict, package: str = "udesmc") -> list[str]:
    """Imports that run up a layer or sideways into another part of the same layer."""
    bad = []
    for name, targets in graph.items():
        if name == package:
            continue
        src = _part(name)
        if src not in LAYERS:
            bad.append(f"{name}: not in any layer (add {src!r} to LAYERS)")
            continue
        for target, line in targets:
            dst = _part(target)
            if target == package:
                bad.append(f"{name}:{line} imports the package root {package}")
            elif dst != src and (dst not in LAYERS or LAYERS[dst] >= LAYERS[src]):
                bad.append(f"{name}:{line} imports {target} ({src} is layer {LAYERS[src]}, {dst} is layer "
                           f"{LAYERS.get(dst, '?')})")
    return bad


def cycles(graph: dict) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w, _ in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_import_points_down():
    graph = import_graph()
    assert len(graph) > 40                              # the walk found the package
    assert layer_violations(graph) == []


def test_no_import_closes_a_cycle():
    assert cycles(import_graph()) == []


def _fake_package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "udesmc"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    return root


def test_the_checker_catches_an_upward_import_inside_a_function(tmp_path):
    root = _fake_package(tmp_path, {
        "__init__.py": "",
        "model/__init__.py": "from .robot import load\n",
        "model/robot.py": "def load():\n    from ..report.writer import write\n    return write\n",
        "report/__init__.py": "",
        "report/writer.py": "from ..model import load\ndef write():\n    pass\n",
    })
    graph = import_graph(root)
    bad = layer_violations(graph)
    assert len(bad) == 1 and bad[0].startswith("udesmc.model.robot:2 imports udesmc.report.writer")
    assert cycles(graph) == [["udesmc.model", "udesmc.model.robot", "udesmc.report.writer"]]


@pytest.mark.parametrize("text", ["import udesmc.sim.engine\n", "from udesmc.sim import engine\n",
                                  "from ..sim.engine import run\n"])
def test_the_checker_catches_a_sideways_import_in_every_spelling(tmp_path, text):
    root = _fake_package(tmp_path, {"__init__.py": "", "linear/__init__.py": "", "linear/joint.py": text,
                                    "sim/__init__.py": "", "sim/engine.py": "def run():\n    pass\n"})
    bad = layer_violations(import_graph(root))
    assert len(bad) == 1 and "udesmc.linear.joint:1 imports udesmc.sim" in bad[0]


def test_the_checker_catches_a_cycle_inside_one_layer(tmp_path):
    root = _fake_package(tmp_path, {"__init__.py": "", "linear/__init__.py": "",
                                    "linear/design.py": "from .robustness import f\n",
                                    "linear/robustness.py": "def f():\n    from .design import g\n"})
    graph = import_graph(root)
    assert layer_violations(graph) == []
    assert cycles(graph) == [["udesmc.linear.design", "udesmc.linear.robustness"]]
