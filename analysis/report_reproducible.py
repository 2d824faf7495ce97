"""Does ``udesmc report`` write the same bytes on another machine? Regenerate it under other numerics and compare.

Writes the report twice, each in a fresh Python process, and compares every file byte for byte (Markdown, JSON,
figures, design files):

- **first**: as ``udesmc report`` runs, with the cache folder as it is (results the sections keep between runs
  are read back);
- **second**: what differs from one machine to another, forced on this one: the BLAS pool the report allows at two
  threads instead of one (``UDESMC_BLAS_THREADS=2``), OpenBLAS's kernels for another CPU (``OPENBLAS_CORETYPE``,
  by default another kernel than this CPU's own: Prescott, SSE3 without FMA, on a CPU that takes Haswell's or
  SkylakeX's, Haswell on one that takes Prescott's), numpy's AVX-512 loops off (``NPY_DISABLE_CPU_FEATURES``, where this CPU
  has them), and a cache folder that holds only the compiled model, so that every section's kept result (the
  limit-cycle study, the tuned designs' runs, the decoupled study, the campaign's check) is computed again under
  these numerics.

Prints one JSON line: ``{"identical": bool, "files": N, "differ": [...], "json_max_relative_difference": {...},
"first_s": ..., "second_s": ..., "second_env": {...}}``; exit 0 when every file is identical, 1 otherwise.

Usage: ``python analysis/report_reproducible.py [--section NAME ...] [--keep DIR]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _numpy_avx512() -> str:
    """numpy's AVX-512 features this CPU has and numpy does not require (those NPY_DISABLE_CPU_FEATURES can turn
    off), as that variable takes them."""
    try:
        from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_features__
    except ImportError:                       # another numpy layout: leave its loops as they are
        return ""
    return " ".join(f for f, on in __cpu_features__.items() if on and (f.startswith("AVX512") or f == "X86_V4")
                    and f not in __cpu_baseline__)


def native_coretype() -> str:
    """The OpenBLAS kernel family this CPU takes (threadpoolctl's ``architecture``), "" if unknown."""
    try:
        import numpy  # noqa: F401  (loads its OpenBLAS, which threadpoolctl then sees)
        from threadpoolctl import threadpool_info
    except ImportError:
        return ""
    for info in threadpool_info():
        if info.get("internal_api") == "openblas" and info.get("architecture"):
            return str(info["architecture"])
    return ""


def other_coretype() -> str:
    """An OpenBLAS kernel other than this CPU's own that runs on every x86-64 CPU: Prescott (SSE3, no FMA), or
    Haswell where the CPU's own is Prescott."""
    return "Haswell" if native_coretype().lower() in ("prescott", "katmai") else "Prescott"


def second_env(cache: Path, coretype: str | None = None) -> dict:
    """The environment of the second report: other BLAS threads, kernels and SIMD loops, and `cache`.

    Parameters
    ----------
    cache : Path
        Its cache folder.
    coretype : str, optional
        OpenBLAS's ``OPENBLAS_CORETYPE``; default :func:`other_coretype`.

    Returns
    -------
    dict
        The variables set (beside the process's own).
    """
    env = {"UDESMC_BLAS_THREADS": "2", "OPENBLAS_NUM_THREADS": "2", "OPENBLAS_CORETYPE": coretype or other_coretype(),
           "UDESMC_CACHE_DIR": str(cache)}
    avx = _numpy_avx512()
    if avx:
        env["NPY_DISABLE_CPU_FEATURES"] = avx
    return env


def model_only_cache(src: Path, dst: Path) -> None:
    """`dst` holding the compiled model files of the cache folder `src` (its top-level files), not the sections'
    kept results (its sub-folders)."""
    dst.mkdir(parents=True, exist_ok=True)
    if src.is_dir():
        for p in src.iterdir():
            if p.is_file():
                shutil.copy2(p, dst / p.name)


def _report(out: Path, sections, env_extra: dict) -> float:
    env = dict(os.environ, MPLBACKEND="Agg", **env_extra)
    args = [sys.executable, "-m", "udesmc", "report", "--out", str(out), "--quiet"]
    for s in sections:
        args += ["--section", s]
    t = time.perf_counter()
    r = subprocess.run(args, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"udesmc report failed ({r.returncode}): {r.stderr.strip()}")
    return time.perf_counter() - t


def _floats(doc, path=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _floats(v, f"{path}/{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _floats(v, f"{path}[{i}]")
    elif isinstance(doc, float):
        yield path, doc


def json_difference(a: bytes, b: bytes) -> tuple[float, str]:
    """The largest relative difference between the floats of two JSON texts of the same layout, and where."""
    fa, fb = dict(_floats(json.loads(a))), dict(_floats(json.loads(b)))
    worst, where = 0.0, ""
    for k in fa.keys() & fb.keys():
        x, y = fa[k], fb[k]
        if x != y:
            d = abs(x - y) / max(abs(x), abs(y)) if math.isfinite(x) and math.isfinite(y) else math.inf
            if d > worst:
                worst, where = d, k
    if fa.keys() != fb.keys():
        worst, where = math.inf, "layout"
    return worst, where


def compare(first: Path, second: Path) -> dict:
    """Every file of two report folders compared byte for byte.

    Parameters
    ----------
    first, second : Path

    Returns
    -------
    dict
        ``files`` (count), ``differ`` (relative paths: different bytes, or in one folder only) and
        ``json_max_relative_difference`` ({path: [difference, where]} of the differing JSON files).
    """
    a = {p.relative_to(first).as_posix() for p in first.rglob("*") if p.is_file()}
    b = {p.relative_to(second).as_posix() for p in second.rglob("*") if p.is_file()}
    differ = sorted(a ^ b)
    js = {}
    for rel in sorted(a & b):
        x, y = (first / rel).read_bytes(), (second / rel).read_bytes()
        if x != y:
            differ.append(rel)
            if rel.endswith(".json"):
                js[rel] = list(json_difference(x, y))
    return {"files": len(a | b), "differ": sorted(differ), "json_max_relative_difference": js}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--section", action="append", default=None, help="only these sections (repeatable)")
    ap.add_argument("--coretype", default=None,
                    help="OPENBLAS_CORETYPE of the second report (default: another kernel than this CPU's own)")
    ap.add_argument("--keep", metavar="DIR", default=None, help="keep both reports under DIR")
    args = ap.parse_args(argv)
    from udesmc.model.numeric import cache_dir

    sections = args.section or []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        for sub in ("first", "second", "cache"):
            shutil.rmtree(root / sub, ignore_errors=True)
        first_s = _report(root / "first", sections, {})
        model_only_cache(cache_dir(), root / "cache")
        env = second_env(root / "cache", args.coretype)
        second_s = _report(root / "second", sections, env)
        doc = compare(root / "first", root / "second")
    env.pop("UDESMC_CACHE_DIR")
    doc.update({"identical": not doc["differ"], "sections": sections or "all", "first_s": round(first_s, 3),
                "second_s": round(second_s, 3), "second_env": env,
                "native_coretype": native_coretype()})
    print(json.dumps(doc))
    return 0 if doc["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
