"""The on-disk cache of generated kernels: keyed, verified, and self-repairing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from udesmc.model import numeric
from udesmc.model.numeric import cache_dir, load_kernel

STRUCT = (1,)  # a one-link arm: quick to derive


@pytest.fixture
def fresh(tmp_path, monkeypatch):
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path / "cache"))
    numeric.clear_memory()
    yield tmp_path / "cache"
    numeric.clear_memory()


def reference_values(kernel):
    p = np.array([40.0, 6.0, 0.5, 0.0, 0.0, 2.0, 1.0, 0.5, 0.2])
    q = np.array([0.1, -0.2, 0.3, 0.7])
    qd = np.array([0.5, 0.1, -0.4, 1.2])
    return kernel.hc(p, q, qd)


def replace_file(path: Path, data: bytes) -> None:
    """Damage a file through a new inode: the old one may still be mapped by this process (a loaded library)."""
    tmp = path.with_name(path.name + ".damaged")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def entry_files(folder: Path):
    man = next(folder.glob("k*.json"))
    return man, json.loads(man.read_text())


def test_env_var_sets_the_cache_folder(fresh):
    assert cache_dir() == fresh
    load_kernel(STRUCT)
    man, data = entry_files(fresh)
    assert (fresh / data["python"]["file"]).exists()
    assert data["structure"] == [1]


@pytest.mark.parametrize("damage", ["truncate_py", "truncate_so", "garbage_manifest", "empty_manifest",
                                    "missing_py", "wrong_hash"])
def test_damaged_entry_is_rederived(fresh, damage):
    good = reference_values(load_kernel(STRUCT))
    man, data = entry_files(fresh)
    py = fresh / data["python"]["file"]
    if damage == "truncate_py":
        replace_file(py, py.read_bytes()[:100])
    elif damage == "truncate_so":
        if not data["c"]:
            pytest.skip("no C compiler: no shared library in the entry")
        so = fresh / data["c"]["file"]
        replace_file(so, so.read_bytes()[:500])
    elif damage == "garbage_manifest":
        replace_file(man, b"{not json")
    elif damage == "empty_manifest":
        replace_file(man, b"")
    elif damage == "missing_py":
        py.unlink()
    elif damage == "wrong_hash":
        data["python"]["sha256"] = "0" * 64
        replace_file(man, json.dumps(data).encode())
    numeric.clear_memory()
    k = load_kernel(STRUCT)
    H, c = reference_values(k)
    assert_allclose(H, good[0], rtol=1e-14)
    assert_allclose(c, good[1], rtol=1e-14)
    # the repaired entry verifies again
    numeric.clear_memory()
    numeric._load_entry(fresh, entry_files(fresh)[1]["key"], STRUCT)


def test_unwritable_cache_folder_falls_back(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(blocker / "sub"))  # cannot create a folder under a file
    numeric.clear_memory()
    k = load_kernel(STRUCT)
    assert reference_values(k)[0].shape == (4, 4)
    numeric.clear_memory()


def test_concurrent_writers_leave_a_valid_entry(fresh):
    code = ("import sys; from udesmc.model.numeric import load_kernel; k = load_kernel((1, 1)); "
            "print(k.backend)")
    env = dict(os.environ, UDESMC_CACHE_DIR=str(fresh))
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(3)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    numeric.clear_memory()
    key = entry_files(fresh)[1]["key"]
    numeric._load_entry(fresh, key, (1, 1))  # verifies every hash


def test_warm_load_does_not_import_sympy(fresh):
    load_kernel(STRUCT)
    code = ("import sys; from udesmc.model.numeric import load_kernel; load_kernel((1,)); "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, UDESMC_CACHE_DIR=str(fresh)),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_numpy_backend_by_environment(fresh, monkeypatch):
    monkeypatch.setenv("UDESMC_BACKEND", "numpy")
    numeric.clear_memory()
    k = load_kernel(STRUCT)
    assert k.backend == "numpy"
    monkeypatch.delenv("UDESMC_BACKEND")
    numeric.clear_memory()
    k2 = load_kernel(STRUCT)
    H1, c1 = reference_values(k)
    H2, c2 = reference_values(k2)
    assert_allclose(H1, H2, rtol=1e-12)
    assert_allclose(c1, c2, rtol=1e-12)
