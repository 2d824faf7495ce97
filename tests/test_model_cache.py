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

from udesmc.model import build, numeric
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


@pytest.mark.parametrize("damage", ["truncate_py", pytest.param("truncate_so", marks=pytest.mark.requires_c_kernel),
                                    "garbage_manifest", "empty_manifest", "missing_py", "wrong_hash"])
def test_damaged_entry_is_rederived(fresh, damage):
    good = reference_values(load_kernel(STRUCT))
    man, data = entry_files(fresh)
    py = fresh / data["python"]["file"]
    if damage == "truncate_py":
        replace_file(py, py.read_bytes()[:100])
    elif damage == "truncate_so":
        assert data["c"], f"no shared library in the entry: {data.get('c_error')}"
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


def test_key_covers_the_compiler_version_and_the_machine(monkeypatch):
    base = numeric.cache_key(STRUCT, "/usr/bin/cc")
    numeric._compiler_identity.cache_clear()
    monkeypatch.setattr(build, "_compiler_identity", lambda path: "cc (Other) 99.1")
    assert numeric.cache_key(STRUCT, "/usr/bin/cc") != base
    monkeypatch.undo()
    assert numeric.cache_key(STRUCT, "/usr/bin/cc") == base
    monkeypatch.setattr(numeric.platform, "machine", lambda: "riscv64")
    assert numeric.cache_key(STRUCT, "/usr/bin/cc") != base


@pytest.mark.skipif(numeric.find_compiler() is None, reason="needs a C compiler")
def test_compiler_identity_is_its_version_line_read_once():
    cc = numeric.find_compiler()
    numeric._compiler_identity.cache_clear()
    first = numeric.compiler_identity(cc)
    want = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0].strip()
    assert first == want and first
    numeric.compiler_identity(cc)
    assert numeric._compiler_identity.cache_info().hits >= 1


@pytest.fixture
def failing_cc(tmp_path):
    """A compiler that rejects the kernel's flags (answers --version like the real one)."""
    real = numeric.find_compiler()
    if real is None:
        pytest.skip("needs a C compiler to wrap")
    path = tmp_path / "bin" / "picky-cc"
    path.parent.mkdir()
    path.write_text(f'#!/bin/sh\nfor a in "$@"; do case "$a" in -O2|-fPIC) echo "picky-cc: unsupported option $a" >&2; '
                    f'exit 1;; esac; done\nexec {real} "$@"\n')
    path.chmod(0o755)
    return path


def test_a_compiler_that_rejects_the_flags_falls_back_to_numpy_with_one_warning(fresh, failing_cc, monkeypatch):
    monkeypatch.setenv("CC", str(failing_cc))
    monkeypatch.delenv("UDESMC_BACKEND", raising=False)
    with pytest.warns(numeric.CompilerWarning) as rec:
        k = load_kernel(STRUCT)
        numeric._MEMO.clear()                              # a second load reads the recorded failure
        k2 = load_kernel(STRUCT)
    assert k.backend == "numpy" and k2.backend == "numpy"
    assert len(rec) == 1, [str(w.message) for w in rec]
    assert "picky-cc" in str(rec[0].message) and "unsupported option" in str(rec[0].message)
    assert "UDESMC_BACKEND=numpy" in str(rec[0].message)
    # the numbers are those of the generated numpy module
    monkeypatch.setenv("UDESMC_BACKEND", "numpy")
    numeric.clear_memory()
    H, c = reference_values(load_kernel(STRUCT))
    assert_allclose(reference_values(k)[0], H, rtol=0, atol=0)
    # UDESMC_BACKEND=c asks for the C kernel: the failure is an error naming the variable
    monkeypatch.setenv("UDESMC_BACKEND", "c")
    numeric.clear_memory()
    with pytest.raises(numeric.ConfigError, match="UDESMC_BACKEND = 'c': the C kernel cannot be built.*unsupported"):
        load_kernel(STRUCT)


def test_the_numpy_backend_chosen_warns_nothing(fresh, monkeypatch, recwarn):
    monkeypatch.setenv("UDESMC_BACKEND", "numpy")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert load_kernel(STRUCT).backend == "numpy"
    assert not [w for w in recwarn if issubclass(w.category, numeric.CompilerWarning)]


@pytest.mark.parametrize("value", ["nmpy", "C++", "python"])
def test_an_unknown_backend_is_refused(fresh, monkeypatch, value):
    monkeypatch.setenv("UDESMC_BACKEND", value)
    with pytest.raises(numeric.ConfigError) as info:
        load_kernel(STRUCT)
    msg = str(info.value)
    assert "UDESMC_BACKEND" in msg and repr(value) in msg and "auto, c, numpy" in msg


@pytest.mark.skipif(numeric.find_compiler() is None, reason="needs a C compiler")
def test_an_extension_is_keyed_by_its_code_and_built_once(fresh, monkeypatch):
    """The model's build-and-cache machinery takes extra source it knows nothing about."""
    monkeypatch.delenv("UDESMC_BACKEND", raising=False)
    k = load_kernel(STRUCT)
    assert k.backend == "c", "the C kernel did not build with the compiler present"
    fn = numeric.CFunction("udesmc_twice_h00", "long", (numeric.Arg("p", "const double *", ("P",)),
                                                         numeric.Arg("out", "double *", (1,))))
    built = []

    def source(factor):
        def make():
            built.append(factor)
            return (fn.prototype() + "\nlong udesmc_twice_h00(const double *p, double *out) {\n"
                    "    double q[NDOF] = {0}, H[NDOF * NDOF], c[NDOF];\n    hc(p, q, q, H, c);\n"
                    f"    out[0] = {factor}.0 * H[0];\n    return 0;\n}}\n")
        return make

    p = np.array([40.0, 6.0, 0.5, 0.0, 0.0, 2.0, 1.0, 0.5, 0.2])
    results = []
    for code, factor in (("v1", 2), ("v1", 2), ("v2", 3)):
        numeric._MEMO.pop(next((m for m in numeric._MEMO if m[1].startswith("x")), None), None)
        lib = numeric.load_extension(k, "test", code, source(factor), (fn,))
        out = np.zeros(1)
        f = fn.bind(lib)
        f(*fn.arguments(k.dims, p=p, out=out))
        results.append(out[0])
    assert built == [2, 3]                                 # "v1" the second time came from the disk cache
    H = reference_values(k)[0]
    assert results == [2 * 42.0, 2 * 42.0, 3 * 42.0] and H[0, 0] == 42.0


def test_threads_sharing_a_kernel_get_their_own_results():
    """Two threads calling one kernel (a Dask worker's threads) must not fill one scratch array: each
    thread's right-hand sides (a batch and one state, each with its own Eq. (40) amplitudes, as a
    campaign's runs have) equal the same computed alone (bitwise)."""
    import threading

    from udesmc.model import load

    robot = load()
    rng = np.random.default_rng(3)
    N, K = robot.n_dof, robot.n_joints
    work_of = [(rng.normal(scale=0.3, size=(m, 2 * N)), rng.normal(size=(m, N)), (rng.normal(size=K), 1.0 + i))
               for i, m in enumerate((40, 40))]
    work_of += [(x[0], Q[0], pert) for x, Q, pert in work_of]
    alone = [robot.rhs(x, Q, perturbation=pert) for x, Q, pert in work_of]
    bad = []

    def work(i):
        for _ in range(2000):
            for j in (i, i + 2):
                x, Q, pert = work_of[j]
                if not np.array_equal(robot.rhs(x, Q, perturbation=pert), alone[j]):
                    bad.append(j)
                    return

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not bad, f"calls {sorted(set(bad))} read another thread's scratch"


def test_threads_building_one_extension_build_it_once(fresh, monkeypatch):
    """Threads that meet an extension missing from the cache wait for one build (generating its source
    may parse Python, which Python 3.11 does not allow in two threads at once) and share its library."""
    import threading

    monkeypatch.delenv("UDESMC_BACKEND", raising=False)
    k = load_kernel(STRUCT)
    assert k.backend == "c", "the C kernel did not build with the compiler present"
    fn = numeric.CFunction("udesmc_one", "long", (numeric.Arg("out", "double *", (1,)),))
    built, libs = [], []

    def source():
        built.append(threading.get_ident())
        return fn.prototype() + "\nlong udesmc_one(double *out) { out[0] = 1.0; return 0; }\n"

    def work():
        libs.append(numeric.load_extension(k, "threads", "v1", source, (fn,)))

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(built) == 1 and len(libs) == 4 and all(lib is libs[0] for lib in libs)
