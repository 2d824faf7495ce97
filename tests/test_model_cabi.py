"""The C interface described once: the table, the hand-written definitions, the generated prototypes, the checks."""

from __future__ import annotations

import ctypes
import dataclasses
import re
import subprocess
from importlib import resources

import numpy as np
import pytest

from udesmc.config import load_gains, load_scenario
from udesmc.control.bank import ControllerBank, PackedBank
from udesmc.model import cabi
from udesmc.model.numeric import MODEL_FUNCTIONS, find_compiler
from udesmc.sim import compiled, engine, prepare

def _definitions(package, name) -> dict:
    """The exported C definitions of a source: the hand-written kernel file, or the closed loops printed from
    their Python definition (:func:`udesmc.sim.compiled.loop_source`)."""
    if package == "udesmc.sim":
        return cabi.definition_signatures(compiled.loop_source())
    return cabi.definition_signatures((resources.files(package) / name).read_text())


SOURCES = ((MODEL_FUNCTIONS, "udesmc.model", "kernel.c"), (compiled.CLOSED_LOOP_FUNCTIONS, "udesmc.sim", "loop.py"))


@pytest.mark.parametrize("table, package, name", SOURCES)
def test_exported_definitions_are_the_table(table, package, name):
    """Every exported definition in the kernel's C file, and in the closed loops printed from their Python
    definition, has the table's return type, argument types AND names, in order."""
    defs = _definitions(package, name)
    assert sorted(defs) == sorted(f.name for f in table)
    for f in table:
        assert defs[f.name] == (f.restype, tuple((a.ctype, a.name) for a in f.args)), f.name


def test_prototypes_and_argtypes_come_from_the_table():
    sampled = next(f for f in compiled.CLOSED_LOOP_FUNCTIONS if f.name == "udesmc_sampled")
    assert len(sampled.args) == 36
    proto = sampled.prototype()
    assert proto.startswith("long udesmc_sampled(long k0, long n, long B, const double *p, double *x, double Ts,")
    assert proto.endswith("double *tau_sat, double *rate_hat, double *d_hat);")
    types = {"long": ctypes.c_long, "double": ctypes.c_double}
    assert sampled.argtypes == [types.get(a.ctype, ctypes.c_void_p) for a in sampled.args]
    src = compiled.closed_loop_source()
    for f in compiled.CLOSED_LOOP_FUNCTIONS:
        assert f.prototype() in src
    assert f"#define MAX_PLANTS {compiled.MAX_PLANTS}" in src
    # the buffer size is written once: the loop uses the constant, never a literal
    body = compiled.loop_source()
    assert not re.search(r"\b64\b", body)
    assert "MAX_PLANTS" in body


@pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")
def test_a_definition_that_disagrees_with_the_prototype_does_not_compile(tmp_path):
    """The mechanism that keeps C and the table together: the prototype from the table, a drifted definition."""
    fd = next(f for f in MODEL_FUNCTIONS if f.name == "udesmc_fd")
    good = "long udesmc_fd(long n, const double *p, const double *q, const double *qd, const double *Q, " \
           "const double *amp, double wn, double *qdd) { return 0; }"
    drifted = good.replace("double wn, double *qdd", "long wn, double *qdd")
    for body, ok in ((good, True), (drifted, False)):
        src = tmp_path / "t.c"
        src.write_text(fd.prototype() + "\n" + body + "\n")
        proc = subprocess.run([find_compiler(), "-c", str(src), "-o", str(tmp_path / "t.o")], capture_output=True,
                              text=True)
        assert (proc.returncode == 0) == ok, proc.stderr


def test_arguments_are_checked_by_name_dtype_shape_and_contiguity():
    f = cabi.CFunction("f", "long", (cabi.Arg("n", "long"), cabi.Arg("x", "double *", ("n", "2 * N")),
                                     cabi.Arg("a", "const long *", ("n",)),
                                     cabi.Arg("g", "const double *", (3,), optional=True)))
    x, a = np.zeros((4, 6)), np.zeros(4, dtype=np.dtype("l"))
    args = f.arguments({"N": 3}, n=4, x=x, a=a, g=None)
    assert args == (4, x.ctypes.data, a.ctypes.data, None)
    bad = [(dict(x=np.zeros((4, 5))), r"'x' must have shape \(4, 6\)"),
           (dict(x=np.zeros((4, 6), dtype=np.float32)), "'x' must have dtype float64"),
           (dict(x=np.zeros((6, 4)).T), "'x' must be C-contiguous"),
           (dict(x=np.zeros((4, 12))[:, ::2]), "'x' must be C-contiguous"),
           (dict(a=np.zeros(4)), "'a' must have dtype int64"),
           (dict(x=np.zeros((4, 6)).view()), "'x' is written by C and must be writeable")]
    bad[-1][0]["x"].flags.writeable = False
    for change, msg in bad:
        kw = dict(n=4, x=x, a=a, g=None) | change
        with pytest.raises(ValueError, match=msg):
            f.arguments({"N": 3}, **kw)
    with pytest.raises(ValueError, match="'a' must be an array"):
        f.arguments({"N": 3}, n=4, x=x, a=None, g=None)
    with pytest.raises(TypeError, match="missing arguments \\['g'\\]"):
        f.arguments({"N": 3}, n=4, x=x, a=a)
    with pytest.raises(TypeError, match="unknown arguments \\['y'\\]"):
        f.arguments({"N": 3}, n=4, x=x, a=a, g=None, y=1)


def test_packed_bank_fields_are_the_c_argument_names():
    sampled = next(f for f in compiled.CLOSED_LOOP_FUNCTIONS if f.name == "udesmc_sampled")
    names = {a.name for a in sampled.args}
    assert {f.name for f in dataclasses.fields(PackedBank)} <= names
    assert {f.name for f in dataclasses.fields(compiled.SampledLoop)} - {"bank"} <= names


@pytest.fixture(scope="module")
def loop_parts(robot):
    """A compiled sampled loop of the paper's three controllers over 20 samples, its parts by name."""
    sc = load_scenario()
    st = prepare(sc, robot)
    ctrls = engine.paper_controllers(load_gains(), st.b, sc.sample_time)
    B, N, K, n = 3, robot.n_dof, robot.n_joints, 20
    bank = ControllerBank(ctrls, K)
    bank.reset()

    def make(**change):
        rp, rv, ra = st.reference(np.arange(n + 1) * sc.sample_time)
        kw = dict(x=np.zeros((B, 2 * N)), ref=np.ascontiguousarray(np.concatenate([rp, rv, ra], axis=1)[None, :n]),
                  ref_of=np.zeros(B, dtype=np.dtype("l")),
                  bank=bank.packed(), active=np.ones(B, dtype=np.dtype("l")), Ts=sc.sample_time, nsub=1,
                  p=np.ascontiguousarray([robot.parameter_vector] * B), sat=np.full(B, st.saturation),
                  load=np.ascontiguousarray([st.load_torque] * B, dtype=float), wn=np.zeros(B), use_sat=True,
                  quant=np.zeros(B), delay=np.zeros(B, dtype=np.dtype("l")),
                  bounds=st.bound_vector(), X=np.zeros((n + 1, B, 2 * N)), tau_cmd=np.zeros((B, n, K)),
                  tau_sat=np.zeros((B, n, K)), rate_hat=np.zeros((B, n, K)), d_hat=np.zeros((B, n, K)))
        return compiled.SampledLoop(**(kw | change))

    return st, make, (B, N, K, n)


@pytest.mark.requires_c_kernel
def test_a_wrong_array_for_the_sampled_loop_raises_before_the_call(loop_parts):
    st, make, (B, N, K, n) = loop_parts
    robot = st.true_robot
    assert make().run(robot, 0) == n                       # the right arrays run
    cases = [(dict(X=np.zeros((n, B, 2 * N))), "'X' must have shape"),
             (dict(tau_cmd=np.zeros((B, n, K + 1))), "'tau_cmd' must have shape"),
             (dict(active=np.ones(B)), "'active' must have dtype"),
             (dict(x=np.zeros((2 * N, B)).T), "'x' must be C-contiguous"),
             (dict(ref=np.zeros((1, n, 3 * K), dtype=np.float32)), "'ref' must have dtype float64"),
             (dict(ref_of=np.ones(B, dtype=np.dtype("l"))), "'ref_of' names reference 1 of 1"),
             (dict(p=np.zeros((B + 1, robot.parameter_vector.size))), "'p' must have shape"),
             (dict(sat=np.full(B - 1, 10.0)), "'sat' must have shape")]
    packed = make().bank
    cases.append((dict(bank=dataclasses.replace(packed, gains=packed.gains[:, :, :K - 1].copy())),
                  "'gains' must have shape"))
    cases.append((dict(bank=dataclasses.replace(packed, xe=packed.xe[:2].copy())), "'xe' must have shape"))
    for change, msg in cases:
        loop = make(**change)
        before = [a.copy() for a in (loop.x, loop.X, loop.tau_cmd)]
        with pytest.raises(ValueError, match=f"udesmc_sampled: argument {msg}"):
            loop.run(robot, 0)
        for a, b in zip(before, (loop.x, loop.X, loop.tau_cmd)):
            np.testing.assert_array_equal(a, b)            # nothing was written


@pytest.mark.requires_c_kernel
def test_more_plants_than_the_c_buffers_hold_are_refused(loop_parts):
    st, make, (B, N, K, n) = loop_parts
    M = compiled.MAX_PLANTS + 1
    loop = make(x=np.zeros((M, 2 * N)))
    with pytest.raises(ValueError, match=f"at most {compiled.MAX_PLANTS} plants, got {M}"):
        loop.run(st.true_robot, 0)


def test_a_wrong_parameter_vector_is_refused(robot):
    k = robot.kernel
    q = np.zeros((2, robot.n_dof))
    with pytest.raises(ValueError, match=r"p must be a C-contiguous float64 array of shape \(%d,\)" % k.n_params):
        k.hc(np.zeros(k.n_params - 1), q, q)
    H, c = k.hc(robot.parameter_vector, q, q)
    np.testing.assert_allclose(H[0], robot.mass_matrix(q[0]), rtol=0, atol=0)
