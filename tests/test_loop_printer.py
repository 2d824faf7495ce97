"""The printer of the loop subset (udesmc.sim.to_c): what it refuses, and C that computes what Python computes."""

from __future__ import annotations

import ctypes
import subprocess
import types

import numpy as np
import pytest

from udesmc.control import allocation
from udesmc.model.numeric import find_compiler
from udesmc.sim import loop, pyloop
from udesmc.sim.to_c import LoopSyntaxError, function_source

NJOINT = 4
vector = ivector = None


def sample(n: "long", a: "const double *", out: "double *", flags: "long *") -> "double":
    """Every construct of the subset once (the printer's own test)."""
    acc = vector(NJOINT)
    cnt = ivector(NJOINT)
    total: float = 0.0
    m: int = n // 3
    for i in range(NJOINT):
        acc[i] = 0.0
        cnt[i] = 0
    for i in range(n - 1, -1, -2):
        if a[i] > 1.0:
            total += a[i] * 2.0
        elif a[i] < -1.0 and not (a[i] < -5.0):
            total -= abs(a[i])
        else:
            total = total / 2.0 + a[i]
        acc[i % NJOINT] += a[i] if a[i] > 0.0 else -a[i]
        cnt[i % NJOINT] += 1
    k: int = 0
    while k < m:
        k += 1
        if k == 2:
            continue
        if k > 5:
            break
        total += sqrt(k)
    for i in range(NJOINT):
        out[i] = acc[i] - cnt[i]
        flags[i] = 1 if out[i] > 0.0 or cnt[i] == 0 else 0
    out[NJOINT] = -inf if n < 0 else total * m
    return total


def _py(fn, **glob):
    g = {"NJOINT": NJOINT, "vector": lambda m: [0.0] * m, "ivector": lambda m: [0] * m, "sqrt": np.sqrt,
         "inf": np.inf}
    g.update(glob)
    return types.FunctionType(fn.__code__, g)


@pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")
def test_printed_c_computes_what_the_python_computes(tmp_path):
    src = "#include <math.h>\n#define NJOINT 4\n" + function_source(sample)
    (tmp_path / "s.c").write_text(src)
    lib = tmp_path / "s.so"
    subprocess.run([find_compiler(), "-O2", "-shared", "-fPIC", "-o", str(lib), str(tmp_path / "s.c"), "-lm"],
                   check=True)
    fn = ctypes.CDLL(str(lib)).sample
    fn.restype = ctypes.c_double
    rng = np.random.default_rng(3)
    for n in (0, 1, 7, 20, 31):
        a = rng.normal(scale=3.0, size=max(n, 1))
        out_c, flags_c = np.zeros(NJOINT + 1), np.zeros(NJOINT, dtype=np.dtype("l"))
        r_c = fn(ctypes.c_long(n), a.ctypes.data_as(ctypes.c_void_p), out_c.ctypes.data_as(ctypes.c_void_p),
                 flags_c.ctypes.data_as(ctypes.c_void_p))
        out_p, flags_p = np.zeros(NJOINT + 1), np.zeros(NJOINT, dtype=np.dtype("l"))
        r_p = _py(sample)(n, a, out_p, flags_p)
        assert r_c == pytest.approx(r_p, rel=1e-14, abs=1e-14)
        np.testing.assert_allclose(out_c, out_p, rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(flags_c, flags_p)


def _refused(tmp_path, body: str, match: str):
    import importlib.util

    path = tmp_path / "subset_case.py"
    path.write_text("def f(x: \"double *\") -> \"void\":\n" + "".join("    " + ln + "\n" for ln in body.splitlines()))
    spec = importlib.util.spec_from_file_location("subset_case", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(LoopSyntaxError, match=match):
        function_source(mod.f)


@pytest.mark.parametrize("body, match", [
    ("y = 1.0", r"f \(line 2\): 'y' is assigned before it is declared"),
    ("y: float = 0.0\ny: float = 1.0", "declared twice"),
    ("x[0:2] = 1.0", "flat indexing"),
    ("y: float = 0.0 < x[0] < 1.0", "chained comparison"),
    ("y: float = sum([x[i] for i in range(3)])", "ListComp"),
    ("for i in [1, 2]:\n    pass", "range"),
    ("y: str = 'a'", "'float' or 'int'"),
    ("for i in range(0, 4, x[0]):\n    pass", "constant"),
])
def test_constructs_outside_the_subset_are_refused_with_their_line(tmp_path, body, match):
    _refused(tmp_path, body, match)


def test_parameters_need_their_c_types():
    def g(x) -> "void":
        pass

    with pytest.raises(LoopSyntaxError, match="parameter 'x' needs its C type"):
        function_source(g)


def test_the_definition_prints_and_binds_whole():
    """Every function of the definition prints (the compiled backend) and binds (the Python backend)."""
    for fn, static in loop.FUNCTIONS:
        src = function_source(fn, static=static)
        assert src.startswith("/* udesmc.") and ("static " in src) == static
    assert callable(pyloop.bind(loop.udesmc_sampled, 6, 9))
    # the allocation run by the Python backend is the same code as the numpy interface's
    bound = pyloop.bind(allocation.allocate, 2, 5)
    tau = [3.0, -0.5]
    bound([1.0, 0.0, 0.0, 1.0], 0, [3.0, -0.5], 1.0, tau)
    assert tau == allocation.allocate_torque(np.eye(2), np.array([3.0, -0.5]), 1.0).tolist() == [1.0, -0.5]
