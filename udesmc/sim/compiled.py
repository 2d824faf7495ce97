"""The compiled closed loops: the control law printed to C, the sampled loop, the continuous loop.

The model's kernel (:mod:`udesmc.model.runtime`) knows H, c and the forward dynamics,
nothing of controllers. This module adds the closed loops (and the one RK4,
:func:`udesmc.model.rk4.rk4`, printed) to it as an
*extension* (:func:`udesmc.model.build.load_extension`): the kernel's generated C
source, then

- ``law``: :func:`udesmc.control.smc.feedback_law` evaluated on sympy symbols and printed
  to C (:func:`law_source`), so the numpy and the compiled laws are one definition;
- ``#define MAX_PLANTS`` from :data:`MAX_PLANTS` (the C buffers and the Python check read
  the same number) and the prototypes of :data:`CLOSED_LOOP_FUNCTIONS`;
- the plants' step (``udesmc_step_plants``, RK4 with the force held), the closed loops: the sampled
  loop of several controllers and its torque allocation, and the
  continuous loop of a law without states (derivative and fixed-step RK4), from their one
  definition, :mod:`udesmc.sim.loop`, printed to C by :mod:`udesmc.sim.to_c` (the Python backend,
  :mod:`udesmc.sim.pyloop`, runs the same text).

The extension's cache key covers the kernel's key and the source of the law
(``control/smc.py``), of this module, of the loops' definition (``sim/loop.py``,
``control/allocation.py``) and of its printer (``sim/to_c.py``). Every call takes its
arguments by name through the table (dtype, shape and contiguity checked).
"""

from __future__ import annotations

import dataclasses
import hashlib
import weakref
from dataclasses import dataclass
from importlib import metadata, resources

import numpy as np

from ..config.scenario import MAX_PLANTS
from ..control.bank import PackedBank
from ..model.cabi import Arg, CFunction, define, prototypes
from ..model.numeric import load_extension

__all__ = ["LAW_ARGS", "MAX_PLANTS", "CLOSED_LOOP_FUNCTIONS", "law_source", "closed_loop_source", "code_version",
           "loop_source",
           "ClosedLoopLibrary", "library", "available", "parameters", "closed_loop_rk4", "estimator_loop_rk4",
           "LoopField", "ClosedLoopField", "SampledLoop"]

#: the arguments of the printed law, in order
LAW_ARGS = ("theta", "rate", "rp", "rv", "ra", "kp", "kv", "lam", "D", "eta0")

_D, _W = "const double *", "double *"
_P, _K, _KK, _S = ("P",), ("K",), ("K", "K"), ("2 * N",)
_YW = "2 * N + 3 * K"                   # the plant's and the estimators' states of the continuous estimator loop
#: The exported functions of the closed loops (printed from :mod:`udesmc.sim.loop`): ctypes argtypes
#: and the C prototypes both come from here.
CLOSED_LOOP_FUNCTIONS = (
    CFunction("udesmc_cl_rhs", "long", (
        Arg("n", "long"), Arg("p", _D, _P), Arg("y", _D, ("n", "2 * N")), Arg("r", _D, ("3 * K",)),
        Arg("g", _D, (5, "K")), Arg("M", _D, _KK), Arg("sat", "double"), Arg("load", _D, _K),
        Arg("amp", _D, _K, optional=True), Arg("wn", "double"), Arg("ydot", _W, ("n", "2 * N"))),
        "derivative of the continuous closed loop of a law without states for n states; 0 or 1 + failing row"),
    CFunction("udesmc_cl_rk4", "long", (
        Arg("n", "long"), Arg("p", _D, _P), Arg("y", _W, _S), Arg("h", "double"), Arg("ref", _D, ("n", 3, 3, "K")),
        Arg("g", _D, (5, "K")), Arg("M", _D, _KK), Arg("sat", "double"), Arg("load", _D, _K),
        Arg("amp", _D, _K, optional=True), Arg("wn", "double"), Arg("bounds", _D, _S), Arg("every", "long"),
        Arg("rec", _W, ("1 + n // every", "2 * N"))),
        "fixed-step RK4 of the continuous closed loop over n steps; 0, k + 1 (out of bounds) or -(k + 1)"),
    CFunction("udesmc_cle_rhs", "long", (
        Arg("n", "long"), Arg("p", _D, _P), Arg("y", _D, ("n", _YW)), Arg("r", _D, ("3 * K",)), Arg("g", _D, (5, "K")),
        Arg("M", _D, _KK), Arg("B0", _D, _KK), Arg("limit", "double"), Arg("E", _D, _KK), Arg("Ac", _D, ("K", 3, 3)),
        Arg("Bc", _D, ("K", 3, 2)), Arg("Cc", _D, ("K", 2, 3)), Arg("sat", "double"), Arg("load", _D, _K),
        Arg("use_sat", "long"), Arg("amp", _D, _K, optional=True), Arg("wn", "double"),
        Arg("ydot", _W, ("n", _YW))),
        "derivative of the continuous closed loop with estimator states for n states; 0 or 1 + failing row"),
    CFunction("udesmc_cle_rk4", "long", (
        Arg("n", "long"), Arg("p", _D, _P), Arg("y", _W, (_YW,)), Arg("h", "double"), Arg("ref", _D, ("n", 3, 3, "K")),
        Arg("g", _D, (5, "K")), Arg("M", _D, _KK), Arg("B0", _D, _KK), Arg("limit", "double"), Arg("E", _D, _KK),
        Arg("Ac", _D, ("K", 3, 3)), Arg("Bc", _D, ("K", 3, 2)), Arg("Cc", _D, ("K", 2, 3)), Arg("sat", "double"),
        Arg("load", _D, _K), Arg("use_sat", "long"), Arg("amp", _D, _K, optional=True), Arg("wn", "double"),
        Arg("bounds", _D, _S), Arg("every", "long"), Arg("rec", _W, ("1 + n // every", _YW))),
        "fixed-step RK4 of the continuous closed loop with estimator states over n steps; 0, k + 1 (out of "
        "bounds) or -(k + 1)"),
    CFunction("udesmc_step_plants", "long", (
        Arg("B", "long"), Arg("active", "const long *", ("B",)), Arg("p", _D, ("B", "P")),
        Arg("x", _W, ("B", "2 * N")), Arg("Q", _D, ("B", "N")), Arg("Ts", "double"), Arg("nsub", "long"),
        Arg("amp", _D, ("B", "K"), optional=True), Arg("wn", _D, ("B",))),
        "RK4 of B plants over Ts in nsub steps, each its own parameters, the force held; 0, or -1 if B > MAX_PLANTS"),
    CFunction("udesmc_sampled", "long", (
        Arg("k0", "long"), Arg("n", "long"), Arg("B", "long"), Arg("p", _D, ("B", "P")), Arg("x", _W, ("B", "2 * N")),
        Arg("Ts", "double"), Arg("nsub", "long"), Arg("amp", _D, ("B", "K"), optional=True), Arg("wn", _D, ("B",)),
        Arg("R", "long"), Arg("ref", _D, ("R", "n", "3 * K")), Arg("ref_of", "const long *", ("B",)), Arg("gains", _D, ("B", 5, "K")), Arg("M", _D, ("B", "K", "K")),
        Arg("E", _D, ("B", "K", "K")), Arg("B0", _D, ("B", "K", "K")), Arg("limit", _D, ("B",)),
        Arg("true_rate", "const long *", ("B",)),
        Arg("active", "const long *", ("B",)), Arg("noise", _D, ("B", "n", "K"), optional=True),
        Arg("quant", _D, ("B",)), Arg("delay", "const long *", ("B",)),
        Arg("Ad", _D, ("B", "K", 3, 3)), Arg("Bd", _D, ("B", "K", 3, 2)),
        Arg("G1", _D, ("B", "K", 3), optional=True), Arg("Cd", _D, ("B", "K", 2, 3)),
        Arg("xe", _W, ("B", "K", 3)), Arg("sat", _D, ("B",)), Arg("load", _D, ("B", "K")), Arg("use_sat", "long"),
        Arg("bounds", _D, _S), Arg("X", _W, ("n + 1", "B", "2 * N")), Arg("tau_cmd", _W, ("B", "n", "K")),
        Arg("tau_sat", _W, ("B", "n", "K")), Arg("rate_hat", _W, ("B", "n", "K")),
        Arg("d_hat", _W, ("B", "n", "K"))),
        "the sampled closed loop of B controllers on B plants (each its own parameters p, Eq. 40 amplitude and "
        "wavenumber, torque limit sat, load, and angle measurement: noise, encoder quantum, delay in samples) "
        "from sample k0; n, k (out of bounds) or -(1 + k)"),
)
_BY_NAME = {f.name: f for f in CLOSED_LOOP_FUNCTIONS}
_CODE_FILES = (("udesmc.control", "smc.py"), ("udesmc.control", "allocation.py"), ("udesmc.sim", "compiled.py"),
               ("udesmc.sim", "loop.py"), ("udesmc.model", "rk4.py"), ("udesmc.sim", "to_c.py"))


def law_source() -> str:
    """C function ``static double law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)``: the
    feedback v (rad/s^2) of one joint, printed from :func:`udesmc.control.smc.feedback_law` (Eq. 22-25).

    Returns
    -------
    str
    """
    from types import SimpleNamespace

    import sympy as sp
    from sympy.printing.c import C99CodePrinter

    from ..control.smc import feedback_law

    syms = sp.symbols(LAW_ARGS, real=True)
    v, _ = feedback_law(*syms, fn=SimpleNamespace(exp=sp.exp, abs=sp.Abs, sign=sp.sign))
    args = ", ".join(f"double {a}" for a in LAW_ARGS)
    return f"static double law({args}) {{\n    return {C99CodePrinter().doprint(v)};\n}}\n"


def loop_source() -> str:
    """The closed loops and the torque allocation in C: :mod:`udesmc.sim.loop` printed by :mod:`udesmc.sim.to_c`.

    Returns
    -------
    str

    Raises
    ------
    RuntimeError
        If an exported function's parameters are not those of :data:`CLOSED_LOOP_FUNCTIONS` (the
        table the calls are checked against), in order.
    """
    import inspect

    from . import loop
    from .to_c import function_source

    out = []
    for fn, static in loop.FUNCTIONS:
        if not static:
            table = [a.name for a in _BY_NAME[fn.__name__].args]
            params = list(inspect.signature(fn).parameters)
            if params != table:
                raise RuntimeError(f"udesmc.sim.loop.{fn.__name__} takes {params}, the call table {table}")
        out.append(function_source(fn, static=static, name=loop.C_NAMES.get(fn)))
    return "\n".join(out)


def closed_loop_source() -> str:
    """The C source appended to the model kernel's: MAX_PLANTS, the prototypes, the law and the closed
    loops (:func:`loop_source`).

    Returns
    -------
    str
    """
    return ("/* Generated by udesmc.sim.compiled; do not edit. */\n#include <math.h>\n" + define("MAX_PLANTS", MAX_PLANTS)
            + "\n" + prototypes(CLOSED_LOOP_FUNCTIONS) + "\n" + law_source() + "\n" + loop_source())


def code_version() -> str:
    """Hash of the code that generates the closed-loop source (the law's module included).

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    for package, name in _CODE_FILES:
        h.update((resources.files(package) / name).read_bytes())
    h.update(metadata.version("sympy").encode())
    return h.hexdigest()[:16]


class ClosedLoopLibrary:
    """The compiled closed loops of one kernel: the bound functions of :data:`CLOSED_LOOP_FUNCTIONS`.

    Parameters
    ----------
    kernel : udesmc.model.numeric.Kernel
    lib : ctypes.CDLL
    """

    def __init__(self, kernel, lib):
        self.kernel, self.lib = kernel, lib
        self.fn = {f.name: f.bind(lib) for f in CLOSED_LOOP_FUNCTIONS}

    def arguments(self, name: str, **values) -> tuple:
        """The checked positional arguments of `name` (:meth:`udesmc.model.cabi.CFunction.arguments`).

        The shapes' named dimensions N, K and P are the kernel's (``kernel.dims``); the scalar
        arguments (n, B, ...) count as dimensions under their own names.

        Parameters
        ----------
        name : str
            A function of :data:`CLOSED_LOOP_FUNCTIONS` (``"udesmc_cl_rhs"``, ``"udesmc_cl_rk4"``
            or ``"udesmc_sampled"``).
        **values
            Every argument by its C name: scalars as numbers, arrays as numpy arrays (``None``
            for an optional one).

        Returns
        -------
        tuple
            The ctypes arguments in C order: scalars as int/float, arrays as their data addresses.

        Raises
        ------
        KeyError
            If `name` is not one of :data:`CLOSED_LOOP_FUNCTIONS`.
        TypeError
            If an argument is missing or unknown.
        ValueError
            If an array does not fit the table (dtype, shape, contiguity, writeability).
        """
        return _BY_NAME[name].arguments(self.kernel.dims, **values)

    def call(self, name: str, **values) -> int:
        """Call `name` with its arguments by name, every array checked first.

        Parameters
        ----------
        name : str
            A function of :data:`CLOSED_LOOP_FUNCTIONS`.
        **values
            Every argument by its C name, as for :meth:`arguments`; the output arrays are
            written in place.

        Returns
        -------
        int
            The function's status (its meaning per function: :data:`CLOSED_LOOP_FUNCTIONS`).

        Raises
        ------
        KeyError
            If `name` is not one of :data:`CLOSED_LOOP_FUNCTIONS`.
        TypeError
            If an argument is missing or unknown.
        ValueError
            If an array does not fit the table (dtype, shape, contiguity, writeability).
        """
        return int(self.fn[name](*self.arguments(name, **values)))


_LIBRARIES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def library(robot) -> ClosedLoopLibrary | None:
    """The compiled closed loops of a robot's kernel (built and cached once), None without the C kernel.

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot or a duck-typed plant
        A plant whose ``backend`` is not "c" (a stand-in) has none.

    Returns
    -------
    ClosedLoopLibrary or None
    """
    kernel = getattr(robot, "kernel", None)
    if getattr(robot, "backend", None) != "c" or kernel is None or kernel.lib is None:
        return None
    if kernel not in _LIBRARIES:
        lib = load_extension(kernel, "closed_loop", code_version(), closed_loop_source, CLOSED_LOOP_FUNCTIONS)
        _LIBRARIES[kernel] = None if lib is None else ClosedLoopLibrary(kernel, lib)
    return _LIBRARIES[kernel]


def available(robot) -> bool:
    """True if the compiled closed loops run for this robot (the C kernel and its extension built).

    The first call for a kernel builds (or loads from the cache) the extension, as :func:`library`.

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot or a duck-typed plant
        A plant whose ``backend`` is not "c" (a stand-in) has no compiled closed loops.

    Returns
    -------
    bool
        ``library(robot) is not None``.
    """
    return library(robot) is not None


def _need(robot) -> ClosedLoopLibrary:
    lib = library(robot)
    if lib is None:
        raise RuntimeError(f"the compiled closed loop needs the C kernel, this robot's backend is {robot.backend!r}")
    return lib


def parameters(robot) -> np.ndarray:
    """A plant's parameter vector for the loops' calls (``parameter_vector``; empty for a stand-in plant without one).

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot or compatible

    Returns
    -------
    ndarray (P,)
    """
    p = getattr(robot, "parameter_vector", None)
    return np.zeros(0) if p is None else p


def _perturbation(perturbation):
    if perturbation is None:
        return None, 0.0
    amp, wn = perturbation
    return np.ascontiguousarray(amp, dtype=float), float(wn)


def closed_loop_rk4(robot, x0, h, ref, gains, M, saturation, load, bounds, every=1, perturbation=None, lib=None):
    """RK4 of the continuous closed loop of a law without states (:func:`udesmc.sim.loop.udesmc_cl_rk4`).

    At every stage tau = clip(M v, -saturation, saturation) + load with v the feedback of
    :func:`udesmc.control.smc.feedback_law` at the joint angles and TRUE joint rates.

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot
        The plant (C backend).
    x0 : array_like, shape (2N,)
        Initial state.
    h : float
        Step (s).
    ref : array_like, shape (n, 3, 3, K)
        References (pos, vel, acc) at t_k, t_k + h/2 and t_{k+1} from the left.
    gains : array_like, shape (5, K)
        Rows kp, kv, lam, D, eta0.
    M : array_like, shape (K, K)
        tau = M v.
    saturation : float
        N m.
    load : array_like, shape (K,)
        N m.
    bounds : array_like, shape (2N,)
        Of |x|.
    every : int
        Record the state after every `every` steps.
    perturbation : (amplitude (K,), wavenumber), optional
        Eq. (40).
    lib : ClosedLoopLibrary or udesmc.sim.pyloop.PythonLibrary, optional
        The backend; default the robot's compiled library.

    Returns
    -------
    status : int
        0; k + 1 if the state after step k (0-based) is non-finite or beyond the bounds.
    x : ndarray, shape (2N,)
        Final state (the offending one if status > 0).
    rec : ndarray, shape (rows, 2N)
        The initial state and every recorded state up to the end (or the failure).

    Raises
    ------
    numpy.linalg.LinAlgError
        If the mass matrix is not positive definite.
    RuntimeError
        Without the C kernel and without `lib`.
    """
    k = robot.n_joints
    return _rk4(lib or _need(robot), "udesmc_cl_rk4", robot, x0, h, ref, bounds, every, perturbation,
                g=np.ascontiguousarray(gains, dtype=float), M=np.ascontiguousarray(M, dtype=float), sat=saturation,
                load=np.ascontiguousarray(np.broadcast_to(np.asarray(load, float), (k,))))


def estimator_loop_rk4(robot, y0, h, ref, arrays, bounds, every=1, perturbation=None, lib=None):
    """RK4 of the continuous closed loop with estimator states (:func:`udesmc.sim.loop.udesmc_cle_rk4`).

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot
        The plant.
    y0 : array_like, shape (2N + 3K,)
        Initial state (q, qd, e), e = (x_hat1, x_hat2, z) each over the joints.
    h : float
        Step (s).
    ref : array_like, shape (n, 3, 3, K)
        References (pos, vel, acc) at t_k, t_k + h/2 and t_{k+1} from the left.
    arrays : dict
        The law's and the estimator's arguments by their C names (``g``, ``M``, ``B0``, ``limit``, ``E``,
        ``Ac``, ``Bc``, ``Cc``, ``sat``, ``load``, ``use_sat``;
        :meth:`udesmc.sim.continuous.EstimatorLoop.arguments`).
    bounds : array_like, shape (2N,)
        Of the plant's |x|.
    every : int
        Record the state after every `every` steps.
    perturbation : (amplitude (K,), wavenumber), optional
        Eq. (40).
    lib : ClosedLoopLibrary or udesmc.sim.pyloop.PythonLibrary, optional
        The backend; default the robot's compiled library.

    Returns
    -------
    status : int
        0; k + 1 if the plant's state after step k (0-based) is non-finite or beyond the bounds.
    y : ndarray, shape (2N + 3K,)
        Final state (the offending one if status > 0).
    rec : ndarray, shape (rows, 2N + 3K)
        The initial state and every recorded state up to the end (or the failure).

    Raises
    ------
    numpy.linalg.LinAlgError
        If the mass matrix is not positive definite.
    RuntimeError
        Without the C kernel and without `lib`.
    """
    return _rk4(lib or _need(robot), "udesmc_cle_rk4", robot, y0, h, ref, bounds, every, perturbation, **arrays)


def _rk4(lib, name, robot, y0, h, ref, bounds, every, perturbation, **arrays):
    """One call of a continuous loop's RK4 (`name`): (status, final state, records)."""
    ref = np.ascontiguousarray(ref, dtype=float)
    steps = ref.shape[0]
    every = int(every)
    y = np.array(y0, dtype=float).reshape(-1)
    rec = np.empty((1 + steps // every, y.size))
    amp, wn = _perturbation(perturbation)
    status = lib.call(name, n=steps, p=parameters(robot), h=h, ref=ref, amp=amp, wn=wn,
                      bounds=np.ascontiguousarray(bounds, dtype=float), every=every, rec=rec, y=y, **arrays)
    if status < 0:
        raise np.linalg.LinAlgError(f"mass matrix is not positive definite (step {-status - 1})")
    done = steps if status == 0 else status
    return int(status), y, rec[:1 + done // every]


class LoopField:
    """y' = f(y) of a continuous loop of the definition (``udesmc_cl_rhs`` or ``udesmc_cle_rhs``), one state or a batch.

    Write the references (pos, vel, acc; 3K) into ``ref``, then call ``field(y)`` for one state or
    ``field.batch(Y)`` for `batch` states at those references (a forward-difference Jacobian in one
    call); the arguments are checked and their addresses taken once.

    Parameters
    ----------
    lib : ClosedLoopLibrary or udesmc.sim.pyloop.PythonLibrary
        The backend.
    name : {"udesmc_cl_rhs", "udesmc_cle_rhs"}
        The loop.
    robot : udesmc.model.SpaceRobot
        The plant.
    width : int
        The state's length (2N, or 2N + 3K with the estimators).
    batch : int
        Rows of :meth:`batch`.
    perturbation : (amplitude (K,), wavenumber), optional
        Eq. (40).
    **arrays
        The loop's other arguments by their C names (the law's gains, torque map, saturation, load, ...).
    """

    def __init__(self, lib, name, robot, width, batch=1, perturbation=None, **arrays):
        k = robot.n_joints
        self.p = parameters(robot)
        self.amp, wn = _perturbation(perturbation)
        self.ref = np.zeros(3 * k)
        self._arrays = arrays                        # kept alive: their addresses are taken once
        self.x, self.out = np.zeros((1, int(width))), np.zeros((1, int(width)))
        self.X, self.F = np.zeros((int(batch), int(width))), np.zeros((int(batch), int(width)))
        common = dict(p=self.p, r=self.ref, amp=self.amp, wn=wn, **arrays)
        self._fn = lib.fn[name]
        self._one = lib.arguments(name, n=1, y=self.x, ydot=self.out, **common)
        self._many = lib.arguments(name, n=int(batch), y=self.X, ydot=self.F, **common)

    def __call__(self, x) -> np.ndarray:
        """The derivative at one state x (the field's width)."""
        self.x[0] = x
        if self._fn(*self._one):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return self.out[0].copy()

    def batch(self, X) -> np.ndarray:
        """The derivatives at the states X (batch, width).

        Parameters
        ----------
        X : array_like (batch, width)
            States, as many rows as the `batch` the field was built with, all at the references in ``ref``.

        Returns
        -------
        ndarray (batch, width)
            The derivative of each state, a new array.

        Raises
        ------
        numpy.linalg.LinAlgError
            If a mass matrix is not positive definite.
        """
        self.X[:] = X
        if self._fn(*self._many):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return self.F.copy()


class ClosedLoopField(LoopField):
    """xdot = f(x) of the continuous closed loop of a law without states (:func:`udesmc.sim.loop.udesmc_cl_rhs`).

    A :class:`LoopField` of width 2N: write the references (pos, vel, acc; 3K) into ``ref``, then
    call ``field(x)`` for one state (2N,) or ``field.batch(X)`` for `batch` states (batch, 2N). The
    law, torque map and saturation are those of :func:`closed_loop_rk4`.

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot
        The plant.
    gains : array_like, shape (5, K)
    M : array_like, shape (K, K)
    saturation : float
        N m.
    load : array_like, shape (K,)
        N m.
    batch : int
        Rows of :meth:`batch`.
    perturbation : (amplitude (K,), wavenumber), optional
        Eq. (40).
    lib : ClosedLoopLibrary or udesmc.sim.pyloop.PythonLibrary, optional
        The backend; default the robot's compiled library.
    """

    def __init__(self, robot, gains, M, saturation, load, batch=1, perturbation=None, lib=None):
        k = robot.n_joints
        super().__init__(lib or _need(robot), "udesmc_cl_rhs", robot, 2 * robot.n_dof, batch, perturbation,
                         g=np.array(gains, dtype=float), M=np.array(M, dtype=float), sat=saturation,
                         load=np.array(np.broadcast_to(np.asarray(load, dtype=float), (k,))))


@dataclass(frozen=True)
class SampledLoop:
    """Everything the compiled sampled loop of B controllers on B plants reads and writes, by name.

    Per sample: the laws (:func:`udesmc.control.smc.feedback_law` printed to C), Eq. (11),
    saturation, load, RK4 of every active plant over Ts and the estimators' update with the
    bank's arrays (``bank.xe`` advanced in place). The field names are the C argument names of
    ``udesmc_sampled``; :meth:`run` checks every array against :data:`CLOSED_LOOP_FUNCTIONS`
    (dtype, shape, C-contiguity, writeability) before the call.

    Attributes
    ----------
    x : ndarray (B, 2N)
        Plant states, advanced in place.
    ref : ndarray (R, n, 3K)
        R references [pos, vel, acc] per sample.
    ref_of : ndarray (B,) of C long
        The reference each plant's controller tracks (row of `ref`).
    bank : PackedBank
        The controllers (:meth:`udesmc.control.bank.ControllerBank.packed`).
    active : ndarray (B,) of C long
        0 for a stopped plant.
    Ts, nsub : float, int
        Sample period (s) and RK4 steps per sample.
    p : ndarray (B, P)
        Each plant's parameter vector (``SpaceRobot.parameter_vector``; plants of one structure).
    sat : ndarray (B,)
        Each plant's saturation (N m).
    load : ndarray (B, K)
        Each plant's load torque (N m).
    use_sat : bool
        The estimators take the saturated (True) or the commanded torque.
    bounds : ndarray (2N,)
        Of |x|.
    X : ndarray (n + 1, B, 2N)
        States per sample, written.
    tau_cmd, tau_sat, rate_hat, d_hat : ndarray (B, n, K)
        Logs, written.
    amp, wn : ndarray (B, K) or None, ndarray (B,)
        Each plant's Eq. (40) amplitudes (rad/s^2; None: no plant has the term) and wavenumber (1/rad).
    noise : ndarray (B, n, K) or None
        Noise added to each measured angle per sample (rad); None: none.
    quant : ndarray (B,)
        Encoder quantum per plant (rad); 0: none.
    delay : ndarray (B,) of C long
        Measurement delay per plant (samples).
    """

    x: np.ndarray
    ref: np.ndarray
    ref_of: np.ndarray
    bank: PackedBank
    active: np.ndarray
    Ts: float
    nsub: int
    p: np.ndarray
    sat: np.ndarray
    load: np.ndarray
    use_sat: bool
    bounds: np.ndarray
    X: np.ndarray
    tau_cmd: np.ndarray
    tau_sat: np.ndarray
    rate_hat: np.ndarray
    d_hat: np.ndarray
    amp: np.ndarray | None = None
    wn: np.ndarray | None = None
    noise: np.ndarray | None = None
    quant: np.ndarray | None = None
    delay: np.ndarray | None = None

    def arguments(self) -> dict:
        """The arguments of :func:`udesmc.sim.loop.udesmc_sampled` but ``k0``, by name: n, B and R from the arrays,
        the fields and the bank's fields (what both backends call the definition with).

        Returns
        -------
        dict
        """
        named = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "bank"}
        named.update({f.name: getattr(self.bank, f.name) for f in dataclasses.fields(self.bank)})
        named.update(n=self.ref.shape[1], B=self.x.shape[0], R=self.ref.shape[0])
        return named

    def run(self, robot, k0: int) -> int:
        """Run from sample k0 (the arrays checked first).

        Parameters
        ----------
        robot : udesmc.model.SpaceRobot
            A plant of the structure (its compiled kernel runs every plant, each with its own `p`).
        k0 : int

        Returns
        -------
        int
            n when done; k < n if an active plant's state at sample k is non-finite or beyond
            `bounds` (X[k] recorded, nothing of sample k done).

        Raises
        ------
        ValueError
            If an array does not fit (more than :data:`MAX_PLANTS` plants included).
        numpy.linalg.LinAlgError
            If a mass matrix is not positive definite.
        """
        lib = _need(robot)
        B = self.x.shape[0]
        if B > MAX_PLANTS:
            raise ValueError(f"the compiled sampled loop takes at most {MAX_PLANTS} plants, got {B}")
        R = self.ref.shape[0]
        if self.ref_of.size and not (0 <= int(np.min(self.ref_of)) and int(np.max(self.ref_of)) < R):
            raise ValueError(f"udesmc_sampled: argument 'ref_of' names reference {int(np.max(self.ref_of))} of {R}")
        status = lib.call("udesmc_sampled", k0=k0, **self.arguments())
        if status < 0:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (sample {-status - 1})")
        return status
