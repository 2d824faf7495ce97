"""Mutation check: does the test suite catch a wrong answer? Prints a table on stderr and ONE JSON line on stdout.

Each mutation is one deliberate bug, applied to a throw-away copy of the project (the package, its tests and
its data; not the git history or the reports); the copy's tests chosen for that part of the code run with an
empty cache of their own (``UDESMC_CACHE_DIR``) and the backend variable unset, as the README runs the suite.
The bug is caught when at least one selected test fails; the table names the tests that failed. Before the
mutations, the same selections run on an unmutated copy and must all pass (a failure there would be no
evidence of anything).

The bugs:

- ``law-sign``: the switching term of Eq. (22) with the wrong sign (``- k sgn(s)`` -> ``+ k sgn(s)``);
- ``law-no-D``: the bound D dropped from the switching gain of Eq. (24);
- ``estimator-hold``: the estimator's zero- and first-order holds swapped;
- ``allocation-tolerance``: the torque allocation's tolerance for releasing a bound 1e-12 -> 1e-1 (relative);
- ``table5-metric``: Table 5's measure takes max e instead of max |e|;
- ``lp-direction``: the LP bound's acceleration limit one-sided (``|u^T g|`` -> ``u^T g``);
- ``c-syntax``: a missing ``;`` in the C printed from the loops' definition (every declaration).

    python analysis/mutation_check.py [--only NAME ...] [--keep]

The whole check takes under a minute (38 to 55 s on two shared cores; each copy derives and compiles its kernel
again); ``--only law-sign`` takes seconds (the test suite runs it to keep the script working).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: what is copied: the package, its tests and the scripts (the tests run some of them), the project file
COPIED = ("udesmc", "tests", "analysis", "pyproject.toml", "README.md")


@dataclass(frozen=True)
class Mutation:
    """One deliberate bug: replace `old` (found exactly once) by `new` in `path`; `tests` are run."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple
    what: str


MUTATIONS = (
    Mutation("law-sign", "udesmc/control/smc.py",
             "return ref_acc - kv * e_rate - kp * e_pos - k * fn.sign(s), s",
             "return ref_acc - kv * e_rate - kp * e_pos + k * fn.sign(s), s",
             ("tests/test_control_smc_law.py",), "Eq. (22): the switching term's sign flipped"),
    Mutation("law-no-D", "udesmc/control/smc.py",
             "k = D + eta0 * (1.0 - fn.exp(-fn.abs(s)))",
             "k = eta0 * (1.0 - fn.exp(-fn.abs(s)))",
             ("tests/test_control_smc_law.py",), "Eq. (24): the bound D dropped from the switching gain"),
    Mutation("estimator-hold", "udesmc/control/estimator.py",
             '    if hold == "zoh":\n        return ad, bd, None',
             '    if hold == "foh":\n        return ad, bd, None',
             ("tests/test_control_coupled.py",), "the estimator's zero- and first-order holds swapped"),
    Mutation("allocation-tolerance", "udesmc/control/allocation.py",
             "tol: float = 1e-12 * (1.0 + amax) * bmax",
             "tol: float = 1e-1 * (1.0 + amax) * bmax",
             ("tests/test_control_coupled.py",), "the allocation releases a bound only when it gains 1e-1 (not 1e-12)"),
    Mutation("table5-metric", "udesmc/sim/metrics.py",
             "return 100.0 * np.max(np.abs(e), axis=0) / A",
             "return 100.0 * np.max(e, axis=0) / A",
             ("tests/test_sim_metrics.py",), "Table 5: max e instead of max |e|"),
    Mutation("lp-direction", "udesmc/studies/bound.py",
             "+ np.abs(self.g[sel] @ u))",
             "+ self.g[sel] @ u)",
             ("tests/test_bound_independent.py::test_accel_limit_is_the_brute_force_maximum_over_the_torque_box",),
             "the LP bound's acceleration limit one-sided: u^T g instead of |u^T g|"),
    Mutation("c-syntax", "udesmc/sim/to_c.py",
             'return [f"{pad}{_TYPES[kind]} {s.target.id} = {self.expr(s.value)};"]',
             'return [f"{pad}{_TYPES[kind]} {s.target.id} = {self.expr(s.value)}"]',
             ("tests/test_sim_compiled.py::test_compiled_law_equals_the_numpy_law",),
             "a missing ';' in the generated C of the closed loops"),
)


def copy_project(dest: Path) -> Path:
    """Copy the project's parts (:data:`COPIED`) into `dest`, without caches."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in COPIED:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        elif src.exists():
            shutil.copy2(src, dest / name)
    return dest


def apply(m: Mutation, root: Path) -> None:
    """Apply `m` to the copy at `root`; the text to replace must occur exactly once."""
    path = root / m.path
    text = path.read_text(encoding="utf-8")
    if text.count(m.old) != 1:
        raise RuntimeError(f"{m.name}: {m.path} holds {text.count(m.old)} copies of the text to mutate, not one")
    path.write_text(text.replace(m.old, m.new), encoding="utf-8")


def _env(root: Path, cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "UDESMC_BACKEND"}
    env.update(UDESMC_CACHE_DIR=str(cache), MPLBACKEND="Agg", PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    return env


def run_tests(root: Path, tests, timeout: float = 1800) -> dict:
    """Run `tests` in the copy at `root` with an empty cache of its own: {"passed", "failed" (ids), "wall_s"}."""
    cache = Path(tempfile.mkdtemp(prefix="cache-", dir=root.parent))
    xml = root.parent / f"junit-{time.monotonic_ns()}.xml"
    env = _env(root, cache)
    where = subprocess.run([sys.executable, "-c", "import udesmc; print(udesmc.__file__)"], cwd=root, env=env,
                           capture_output=True, text=True, timeout=300)
    if where.returncode != 0 or not Path(where.stdout.strip()).resolve().is_relative_to(root.resolve()):
        raise RuntimeError(f"the copy at {root} does not import its own package: {where.stdout}{where.stderr}")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider",
                           f"--junitxml={xml}", *tests], cwd=root, env=env, capture_output=True, text=True,
                          timeout=timeout)
    wall = time.perf_counter() - t0
    failed, passed = [], 0
    if xml.exists():
        for case in ET.parse(xml).getroot().iter("testcase"):
            tid = f"{case.get('classname')}::{case.get('name')}"
            if case.find("failure") is not None or case.find("error") is not None:
                failed.append(tid)
            elif case.find("skipped") is None:
                passed += 1
    if proc.returncode not in (0, 1) and not failed:          # a crash, an import error, an interrupted run
        failed.append(f"pytest exit {proc.returncode}: {proc.stdout.strip().splitlines()[-1:] or proc.stderr[-300:]}")
    return {"passed": passed, "failed": failed, "wall_s": wall, "exit": proc.returncode}


def grouped(ids) -> dict:
    """{"tests/file.py::test_name": count} of junit test ids ("tests.file::test_name[case]")."""
    out: dict = {}
    for tid in ids:
        cls, _, name = tid.partition("::")
        key = f"{cls.replace('.', '/')}.py::{name.split('[')[0]}" if name else tid
        out[key] = out.get(key, 0) + 1
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", choices=[m.name for m in MUTATIONS],
                    help="run only this mutation (repeatable; default all)")
    ap.add_argument("--keep", action="store_true", help="keep the copies (their folder is printed on stderr)")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    work = Path(tempfile.mkdtemp(prefix="udesmc-mutation-"))
    t_all = time.perf_counter()
    try:
        selections = list(dict.fromkeys(t for m in chosen for t in m.tests))
        base = run_tests(copy_project(work / "baseline"), selections)
        rows = []
        for m in chosen:
            root = copy_project(work / m.name)
            apply(m, root)
            r = run_tests(root, m.tests)
            rows.append({"mutation": m.name, "file": m.path, "what": m.what, "tests": list(m.tests),
                         "caught": bool(r["failed"]), "caught_by": r["failed"], "passed": r["passed"],
                         "wall_s": round(r["wall_s"], 1)})
            if not args.keep:
                shutil.rmtree(root, ignore_errors=True)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"copies kept in {work}", file=sys.stderr)
    width = max(len(r["mutation"]) for r in rows)
    print(f"{'mutation':<{width}}  caught  by (failing tests, their parametrised cases counted)", file=sys.stderr)
    for r in rows:
        by = ", ".join(f"{k} ({n})" if n > 1 else k for k, n in grouped(r["caught_by"]).items())
        print(f"{r['mutation']:<{width}}  {'yes' if r['caught'] else 'NO ':<6}  {by or '-'}", file=sys.stderr)
    print(f"baseline (unmutated copy, the same selections): {base['passed']} passed, {len(base['failed'])} failed",
          file=sys.stderr)
    doc = {"benchmark": "mutation_check", "baseline": {"passed": base["passed"], "failed": base["failed"],
                                                       "wall_s": round(base["wall_s"], 1)},
           "mutations": rows, "all_caught": all(r["caught"] for r in rows) and not base["failed"],
           "wall_s": round(time.perf_counter() - t_all, 1)}
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    sys.exit(0 if main()["all_caught"] else 1)
