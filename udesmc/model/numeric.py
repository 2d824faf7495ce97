"""Generated numeric kernels and their on-disk cache.

A kernel is derived (sympy), generated (C and Python, one CSE pass) and
compiled once per robot *structure* (arms x links) and code version: the
physical parameters are run-time arguments, so the nominal robot and the
+20 % true plant share one kernel.

Cache layout (folder: ``$UDESMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/udesmc``,
else ``~/.cache/udesmc``)::

    <key>.json               manifest, written last: file names and SHA-256 of each file
    <key>-<sha12>.py         generated numpy module
    <key>-<sha12>.c          generated C source of the model kernel (the base of extensions)
    <key>-<sha12>.so         compiled C kernel (absent without a working C compiler)
    x<...>.json, x<...>.so   extensions: the kernel's C source with extra source appended
                             (:func:`load_extension`, e.g. the closed loops of ``udesmc.sim.compiled``)

Every file is written atomically and named by its own hash. A load checks the
manifest and every hash; a missing, truncated, corrupted or half-written entry
(or one from a concurrent writer) is re-derived, never trusted and never a
crash.

The key covers the structure, the code that generates the kernel, the compiler's
path and version (``--version``, first line), the machine architecture and the
Python version. ``UDESMC_BACKEND`` chooses the backend: unset or ``auto`` (the C
kernel when a compiler builds it, else numpy with ONE warning), ``c`` (the C kernel
or a :class:`~udesmc.errors.ConfigError`), ``numpy`` (no compiler used). The exported
C functions are described once, in :data:`MODEL_FUNCTIONS` (see :mod:`udesmc.model.cabi`).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import warnings
from functools import lru_cache
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import atomic_write_bytes
from .abi import MODEL_FUNCTIONS
from .cabi import Arg, CFunction

__all__ = ["Kernel", "Stepper", "MODEL_FUNCTIONS", "Arg", "CFunction", "CompilerWarning", "load_kernel", "load_extension", "backend",
           "cache_dir", "cache_key", "code_version", "compiler_identity", "clear_memory", "BACKENDS"]

log = logging.getLogger(__name__)
FORMAT = 2
_CODE_FILES = (("udesmc.model", "symbolic.py"), ("udesmc.model", "codegen.py"), ("udesmc.model", "kernel.c"),
               ("udesmc.model", "numeric.py"), ("udesmc.model", "cabi.py"),
               ("udesmc.model", "abi.py"))
_MEMO: dict = {}
#: held while a kernel or an extension is loaded or built (threads of one process share them)
_BUILD_LOCK = threading.RLock()
_WARNED: set = set()
#: the values of UDESMC_BACKEND ("" = unset = "auto")
BACKENDS = ("auto", "c", "numpy")


class CompilerWarning(UserWarning):
    """The C compiler is missing or failed: the numpy backend is used instead."""


def code_version() -> str:
    """Hash of the code that derives and generates the kernel (any change re-derives).

    Returns
    -------
    str
        16 hex digits of the SHA-256 of the deriving and generating source files and the sympy version.
    """
    h = hashlib.sha256()
    for package, name in _CODE_FILES:
        h.update((resources.files(package) / name).read_bytes())
    h.update(metadata.version("sympy").encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """The cache folder (``UDESMC_CACHE_DIR`` overrides).

    Returns
    -------
    Path
        ``$UDESMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/udesmc``, else ``~/.cache/udesmc`` (not created here).
    """
    env = os.environ.get("UDESMC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "udesmc"


def find_compiler() -> str | None:
    """The C compiler to use: $CC, Python's configured compiler, cc, gcc or clang; None if there is none."""
    candidates = [os.environ.get("CC"), (sysconfig.get_config_var("CC") or "").split(" ")[0], "cc", "gcc", "clang"]
    for c in candidates:
        if c and shutil.which(c):
            return shutil.which(c)
    return None


@lru_cache(maxsize=None)
def _compiler_identity(path: str) -> str:
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"unknown ({type(exc).__name__})"
    lines = (proc.stdout or proc.stderr).strip().splitlines()
    return (lines[0].strip() if lines else "") + ("" if proc.returncode == 0 else f" (exit {proc.returncode})")


def compiler_identity(compiler: str | None) -> str | None:
    """The first line of ``<compiler> --version`` (cached per process), None without a compiler.

    Parameters
    ----------
    compiler : str or None
        Path of the compiler.

    Returns
    -------
    str or None
    """
    return None if compiler is None else _compiler_identity(str(compiler))


def backend() -> str:
    """The backend asked for by ``UDESMC_BACKEND``: "auto" (unset), "c" or "numpy".

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If the variable holds another value (naming UDESMC_BACKEND and the allowed values).
    """
    value = os.environ.get("UDESMC_BACKEND", "").strip().lower() or "auto"
    if value not in BACKENDS:
        raise ConfigError("<environment>", "UDESMC_BACKEND", os.environ.get("UDESMC_BACKEND"),
                          f"must be one of {', '.join(BACKENDS)} (or unset)")
    return value


def _want_c() -> bool:
    return backend() != "numpy"


def cache_key(structure: tuple[int, ...], compiler: str | None) -> str:
    """Cache key of a kernel (not the parameter values).

    Covers the structure, the code version, the compiler's path and identity
    (:func:`compiler_identity`), the machine architecture and the Python version.

    Parameters
    ----------
    structure : tuple of int
        Links per arm.
    compiler : str or None
        Path of the C compiler (None: the numpy backend).

    Returns
    -------
    str
    """
    blob = json.dumps({"format": FORMAT, "structure": list(structure), "code": code_version(),
                       "compiler": compiler, "compiler_version": compiler_identity(compiler),
                       "machine": platform.machine(), "python": list(sys.version_info[:2])}, sort_keys=True)
    return "k" + hashlib.sha256(blob.encode()).hexdigest()[:20]


def _no_c(message: str) -> None:
    """The C kernel cannot be had: a ConfigError if UDESMC_BACKEND=c, else ONE warning per message and process."""
    if backend() == "c":
        raise ConfigError("<environment>", "UDESMC_BACKEND", "c", f"the C kernel cannot be built: {message}")
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(f"udesmc: {message}; using the numpy backend (set UDESMC_BACKEND=numpy to choose it)",
                      CompilerWarning, stacklevel=3)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _ptr(a: np.ndarray) -> int:
    """Address of a C-contiguous float64 array's data."""
    return a.__array_interface__["data"][0]


class Kernel:
    """Numeric evaluation of one robot structure (all functions take the parameter vector `p`).

    Parameters
    ----------
    structure : sequence of int
        Links per arm.
    py_module : module
        The generated numpy module (``hc``, ``momentum``, ``NPARAM``), always present.
    lib : ctypes.CDLL, optional
        The compiled kernel; None: the numpy backend.
    files : sequence of Path
        The cache files the kernel was loaded from.
    key : str, optional
        Cache key of the kernel.
    folder : Path, optional
        Cache folder.
    compiler : str, optional
        The C compiler that built `lib`.
    c_source : Path, optional
        The generated C source file (the base of :func:`load_extension`).

    Attributes
    ----------
    structure : tuple of int
        Links per arm.
    n_dof : int
        N = 3 + number of joints.
    backend : {"c", "numpy"}
        "c" when the compiled kernel is loaded (H, c, forward dynamics and RK4 in C);
        the numpy module is always there and serves batches of momenta.
    fn : dict
        The bound C functions of :data:`MODEL_FUNCTIONS` (C backend only).
    key, folder, compiler, c_source
        Cache key and folder, the compiler and the generated C source (the base of
        :func:`load_extension`).
    """

    def __init__(self, structure, py_module, lib=None, files=(), *, key=None, folder=None, compiler=None,
                 c_source=None):
        self.structure = tuple(structure)
        self.n_dof = 3 + sum(self.structure)
        self.n_params = int(py_module.NPARAM)
        self.py = py_module
        self.lib = lib
        self.files = tuple(files)
        self.backend = "c" if lib is not None else "numpy"
        #: cache key and folder, the compiler and the generated C source file (the base of extensions)
        self.key, self.folder, self.compiler, self.c_source = key, folder, compiler, c_source
        # scratch arrays per thread (threads share a kernel: a Dask worker's threads, a thread pool),
        # and the last parameter vector with its address as ONE attribute (read and replaced whole)
        self._local = threading.local()
        self._last = (None, 0)
        if lib is not None:
            self.fn = {f.name: f.bind(lib) for f in MODEL_FUNCTIONS}
            self._hc, self._fd, self._step = (self.fn[n] for n in ("udesmc_hc", "udesmc_fd", "udesmc_step"))

    @property
    def dims(self) -> dict:
        """The named dimensions of the C interface's shapes: N (DOF), K (joints), P (parameters)."""
        return {"N": self.n_dof, "K": self.n_dof - 3, "P": self.n_params}

    def arguments(self, name: str, **values) -> tuple:
        """The checked positional arguments of the exported function `name` (see
        :meth:`udesmc.model.cabi.CFunction.arguments`).

        Parameters
        ----------
        name : str
            An exported function of :data:`MODEL_FUNCTIONS` (e.g. ``"udesmc_fd"``).
        **values
            Its arguments by name (arrays of the shapes the table gives, in :attr:`dims`).

        Returns
        -------
        tuple
            The ctypes arguments in C order.

        Raises
        ------
        ValueError
            If an argument is missing, unknown, or an array of the wrong dtype, shape or layout.
        """
        spec = {f.name: f for f in MODEL_FUNCTIONS}[name]
        return spec.arguments(self.dims, **values)

    # --- helpers -----------------------------------------------------------
    def _buf(self, tag: str, shape: tuple) -> tuple[np.ndarray, int]:
        """A scratch array owned by the kernel for this thread and its address (computed once: taking it
        costs microseconds). Per thread: two threads calling one kernel must not fill one array."""
        try:
            scratch = self._local.scratch
        except AttributeError:
            scratch = self._local.scratch = {}
        key = (tag, shape)
        hit = scratch.get(key)
        if hit is None:
            a = np.empty(shape)
            hit = scratch[key] = (a, _ptr(a))
        return hit

    def _pptr(self, p: np.ndarray) -> int:
        """Address of the parameter vector, checked (float64, C-contiguous, n_params long) when it changes."""
        last = self._last
        if p is not last[0]:
            if not (isinstance(p, np.ndarray) and p.dtype == np.float64 and p.shape == (self.n_params,)
                    and p.flags.c_contiguous):
                raise ValueError(f"p must be a C-contiguous float64 array of shape ({self.n_params},), got "
                                 f"{getattr(p, 'dtype', type(p).__name__)} {np.shape(p)}")
            last = self._last = (p, _ptr(p))
        return last[1]

    def _batch(self, *arrays):
        """Broadcast (..., N) arrays to one C-contiguous float64 block (n, N); returns (blocks, batch shape)."""
        arrs = [np.asarray(a, dtype=float) for a in arrays]
        shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
        out = [np.ascontiguousarray(np.broadcast_to(a, shape + a.shape[-1:])).reshape(-1, a.shape[-1]) for a in arrs]
        return out, shape

    # --- evaluations -------------------------------------------------------
    def hc(self, p, q, qd):
        """Mass matrix H (..., N, N) and velocity terms c (..., N), Eq. (1)-(4).

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        q, qd : array_like (..., N)
            Generalized coordinates (base x, y in m, base attitude and joint angles in rad) and
            their rates (m/s, rad/s).

        Returns
        -------
        H : ndarray (..., N, N)
            Mass matrix (kg, kg m, kg m^2 by entry).
        c : ndarray (..., N)
            Velocity terms C1 qd + C2 (N, N m).
        """
        n = self.n_dof
        if self.lib is None:
            self._pptr(p)
            return self.py.hc(p, np.asarray(q, float), np.asarray(qd, float))
        if np.ndim(q) == 1 and np.ndim(qd) == 1:  # one configuration: scratch buffers, no broadcasting
            qb, qp = self._buf("q", (n,))
            qdb, qdp = self._buf("qd", (n,))
            Hb, Hp = self._buf("H", (n, n))
            cb, cp = self._buf("c", (n,))
            qb[:] = q
            qdb[:] = qd
            self._hc(1, self._pptr(p), qp, qdp, Hp, cp)        # kernel-owned buffers of the right shapes
            return Hb.copy(), cb.copy()
        (qb, qdb), shape = self._batch(q, qd)
        m = qb.shape[0]
        H = np.empty((m, n, n))
        c = np.empty((m, n))
        self._pptr(p)
        self._hc(*self.arguments("udesmc_hc", n=m, p=p, q=qb, qd=qdb, H=H, c=c))
        return H.reshape(shape + (n, n)), c.reshape(shape + (n,))

    def forward_dynamics(self, p, q, qd, Q, amp=None, wn=0.0):
        """qdd = H^-1 (Q - c) (+ amp_j sin(wn theta_j) on the joints), Eq. (1) and (40).

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        q, qd : array_like (..., N)
            Generalized coordinates (base x, y in m, base attitude and joint angles in rad) and
            their rates (m/s, rad/s).
        Q : array_like (..., N)
            Generalized forces (N, N m).
        amp : array_like (K,), optional
            Amplitudes of the Eq. (40) perturbation on the joints (rad/s^2); None: none.
        wn : float
            Its wavenumber (1/rad).

        Returns
        -------
        ndarray (..., N)
            Generalized accelerations (m/s^2, rad/s^2).

        Raises
        ------
        numpy.linalg.LinAlgError
            Where H is not positive definite.
        """
        n = self.n_dof
        if self.lib is None:
            self._pptr(p)
            H, c = self.py.hc(p, np.asarray(q, float), np.asarray(qd, float))
            rhs = np.asarray(Q, float) - c
            qdd = np.linalg.solve(H, rhs[..., None])[..., 0]
            if amp is not None:
                qdd = qdd.copy()
                qdd[..., 3:] += np.asarray(amp) * np.sin(wn * np.asarray(q, float)[..., 3:])
            return qdd
        if amp is None:
            ap = None
        else:
            ab, ap = self._buf("amp", (n - 3,))
            ab[:] = amp
        if np.ndim(q) == 1 and np.ndim(qd) == 1 and np.ndim(Q) == 1:  # one configuration
            qb, qp = self._buf("q", (n,))
            qdb, qdp = self._buf("qd", (n,))
            Qb, Qp = self._buf("Qf", (n,))
            ob, op = self._buf("qdd", (n,))
            qb[:] = q
            qdb[:] = qd
            Qb[:] = Q
            if self._fd(1, self._pptr(p), qp, qdp, Qp, ap, float(wn), op):   # kernel-owned buffers
                raise np.linalg.LinAlgError("mass matrix is not positive definite")
            return ob.copy()
        (qb, qdb, Qb), shape = self._batch(q, qd, Q)
        out = np.empty_like(qb)
        self._pptr(p)
        bad = self._fd(*self.arguments("udesmc_fd", n=qb.shape[0], p=p, q=qb, qd=qdb, Q=Qb,
                                       amp=None if amp is None else ab, wn=wn, qdd=out))
        if bad:
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return out.reshape(shape + (n,))

    def step(self, p, x, Q, dt, n_sub=1, amp=None, wn=0.0):
        """Fixed-step RK4 of x = (q, qd) over dt in n_sub substeps with Q held.

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        x : array_like (..., 2N)
            States (q, qd).
        Q : array_like (..., N)
            Generalized forces held over the step (N, N m).
        dt : float
            Step (s).
        n_sub : int
            RK4 substeps in `dt`.
        amp : array_like (K,), optional
            Amplitudes of the Eq. (40) perturbation on the joints (rad/s^2); None: none.
        wn : float
            Its wavenumber (1/rad).

        Returns
        -------
        ndarray (..., 2N)
            The new states.

        Raises
        ------
        ValueError
            If `x` does not end in 2N.
        numpy.linalg.LinAlgError
            If H is not positive definite on the way (the C backend names the plant).
        """
        n = self.n_dof
        if self.lib is None:
            x = np.array(x, dtype=float, order="C", copy=True)
            return self._step_numpy(p, x, np.asarray(Q, float), dt, n_sub, amp, wn)
        shape = np.shape(x)
        if shape[-1:] != (2 * n,):
            raise ValueError(f"x must have shape (..., {2 * n}), got {shape}")
        xb, xp = self._buf("x", shape)
        Qb, Qp = self._buf("Q", shape[:-1] + (n,))
        xb[...] = x
        Qb[...] = Q
        if amp is None:
            ap = None
        else:
            ab, ap = self._buf("amp", (n - 3,))
            ab[:] = amp
        self._pptr(p)
        m = xb.size // (2 * n)
        bad = self._step(*self.arguments("udesmc_step", n=m, p=p, x=xb.reshape(m, 2 * n), Q=Qb.reshape(m, n), dt=dt,
                                         nsub=n_sub, amp=None if amp is None else ab, wn=wn))
        if bad:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (plant {bad - 1})")
        return xb.copy()

    def _step_numpy(self, p, x, Q, dt, n_sub, amp, wn):
        n = self.n_dof
        h = dt / n_sub

        def f(y):
            qdd = self.forward_dynamics(p, y[..., :n], y[..., n:], Q, amp, wn)
            return np.concatenate([y[..., n:], qdd], axis=-1)

        for _ in range(int(n_sub)):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def accelerator(self, p, amp=None, wn=0.0):
        """A callable ``f(x, Q) -> qdd`` for ONE state x = (q, qd) (2N,), its buffers allocated once.

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        amp : array_like (K,), optional
            Amplitudes of the Eq. (40) perturbation on the joints (rad/s^2); None: none.
        wn : float
            Its wavenumber (1/rad).

        Returns
        -------
        callable
            ``f(x (2N,), Q (N,)) -> qdd (N,)``; raises ``numpy.linalg.LinAlgError`` where H is not
            positive definite.

        The hot path of an ODE solver's right-hand side: with the compiled kernel it
        copies x and Q into fixed buffers and calls the C forward dynamics with
        addresses taken once (taking an array's address costs microseconds here).
        """
        n = self.n_dof
        p = np.array(p, dtype=float)
        amp_arr = None if amp is None else np.array(amp, dtype=float)
        if self.lib is None:
            def numpy_accel(x, Q):
                x = np.asarray(x, dtype=float)
                return self.forward_dynamics(p, x[:n], x[n:], Q, amp_arr, wn)
            return numpy_accel
        xb, Qb, out = np.zeros((1, 2 * n)), np.zeros((1, n)), np.zeros((1, n))
        fd = self._fd
        args = self.arguments("udesmc_fd", n=1, p=p, q=xb[:, :n], qd=xb[:, n:], Q=Qb, amp=amp_arr, wn=wn, qdd=out)

        def c_accel(x, Q):
            xb[0] = x
            Qb[0] = Q
            if fd(*args):
                raise np.linalg.LinAlgError("mass matrix is not positive definite")
            return out[0].copy()
        c_accel._keep = (p, amp_arr, xb, Qb, out)  # the buffers live as long as the function
        return c_accel

    def stepper(self, p, batch: int, dt: float, n_sub: int = 1, amp=None, wn: float = 0.0) -> "Stepper":
        """An in-place RK4 stepper for `batch` plants (see :class:`Stepper`).

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        batch : int
            Number of plants stepped together.
        dt : float
            Step (s), finite and > 0.
        n_sub : int
            RK4 substeps per step.
        amp : array_like (K,), optional
            Amplitudes of the Eq. (40) perturbation on the joints (rad/s^2); None: none.
        wn : float
            Its wavenumber (1/rad).

        Returns
        -------
        Stepper
        """
        return Stepper(self, p, batch, dt, n_sub, amp, wn)

    def momentum(self, p, q, qd):
        """Linear momentum (px, py) and angular momentum L about the inertial origin.

        Parameters
        ----------
        p : ndarray (P,)
            The robot's parameter vector (float64, C-contiguous; order of the generated ``PARAMS``).
        q, qd : array_like (..., N)
            Generalized coordinates (base x, y in m, base attitude and joint angles in rad) and
            their rates (m/s, rad/s).

        Returns
        -------
        ndarray (..., 3)
            (px, py) (kg m/s) and L (kg m^2/s).
        """
        return self.py.momentum(p, np.asarray(q, float), np.asarray(qd, float))


class Stepper:
    """Fixed-step RK4 of `batch` plants over dt with the force held, advancing its own arrays in place.

    Write the generalised forces into ``Q`` (batch, N), call the stepper, read the
    new states from ``x`` (batch, 2N). The addresses of ``x`` and ``Q`` are taken once,
    which is what makes a sampled loop cheap (the same arithmetic as :meth:`Kernel.step`).

    Parameters
    ----------
    kernel : Kernel
        The robot's kernel.
    p : array_like (P,)
        The parameter vector (copied).
    batch : int
        Number of plants.
    dt : float
        Step (s), finite and > 0.
    n_sub : int
        RK4 substeps per step.
    amp : array_like (K,), optional
        Eq. (40) amplitudes (rad/s^2).
    wn : float
        Eq. (40) wavenumber (1/rad).

    Raises
    ------
    ValueError
        If `dt` is not finite and > 0.
    """

    def __init__(self, kernel: Kernel, p, batch: int, dt: float, n_sub: int = 1, amp=None, wn: float = 0.0):
        n = kernel.n_dof
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.kernel, self.dt, self.n_sub = kernel, float(dt), int(n_sub)
        self.p = np.array(p, dtype=float)
        self.amp = None if amp is None else np.array(amp, dtype=float)
        self.wn = float(wn)
        self.x = np.zeros((int(batch), 2 * n))
        self.Q = np.zeros((int(batch), n))
        if kernel.lib is not None:
            self._args = kernel.arguments("udesmc_step", n=int(batch), p=self.p, x=self.x, Q=self.Q, dt=self.dt,
                                          nsub=self.n_sub, amp=self.amp, wn=self.wn)
            self._fn = kernel._step

    def __call__(self) -> None:
        if self.kernel.lib is None:
            self.x[...] = self.kernel._step_numpy(self.p, self.x, self.Q, self.dt, self.n_sub, self.amp, self.wn)
            return
        bad = self._fn(*self._args)
        if bad:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (plant {bad - 1})")


def _import_py(path: Path, name: str, data: bytes):
    """The generated module of the verified bytes `data` (read once: what was checked is what runs)."""
    import types

    mod = types.ModuleType(name)
    mod.__file__ = str(path)
    exec(compile(data, str(path), "exec"), mod.__dict__)
    return mod


def _verified(folder: Path, entry: dict) -> tuple[Path, bytes]:
    """The file of a manifest entry ({"file", "sha256"}) and its content, after checking its hash."""
    from ..config import check_private_folder

    path = folder / entry["file"]
    try:
        check_private_folder(path, "it")          # a file another user could write is not run (re-derived)
    except ConfigError as exc:
        raise ValueError(f"{path.name}: {exc.reason}") from None
    data = path.read_bytes()
    if _sha(data) != entry["sha256"]:
        raise ValueError(f"hash mismatch: {path.name}")
    return path, data


#: file descriptors of the libraries loaded from memory, kept open for the life of the process (a descriptor
#: closed and reused would make the dynamic loader see the same path again and return the first library)
_LIBRARY_FDS: list = []


def _load_library(path: Path, data: bytes):
    """ctypes.CDLL of the checked bytes `data` themselves, never of the file again (which could have changed
    since it was checked): an anonymous memory file where the system has one, else a private temporary copy."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create(f"udesmc-{path.name}", os.MFD_CLOEXEC)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        _LIBRARY_FDS.append(fd)
        return ctypes.CDLL(f"/proc/self/fd/{fd}")
    folder = Path(tempfile.mkdtemp(prefix="udesmc-lib-"))          # 0700: no other user can replace the copy
    copy = folder / path.name
    copy.write_bytes(data)
    try:
        return ctypes.CDLL(str(copy))
    finally:
        shutil.rmtree(folder, ignore_errors=True)                    # loaded: the mapping outlives the file


def _store(folder: Path, key: str, suffix: str, data: bytes) -> dict:
    """Write `data` as ``<key>-<sha12><suffix>`` atomically; its manifest entry."""
    sha = _sha(data)
    name = f"{key}-{sha[:12]}{suffix}"
    atomic_write_bytes(folder / name, data, mode=0o644)       # only its owner may write it, whatever the umask
    return {"file": name, "sha256": sha}


def _compile_entry(folder: Path, key: str, source: str, compiler: str) -> dict:
    """Compile `source` into a stored shared library: {"c": entry} or {"c": None, "c_error": message}."""
    from .codegen import compile_c

    with tempfile.TemporaryDirectory(prefix="udesmc-cc-") as tmp:
        so_tmp = Path(tmp) / "kernel.so"
        try:
            compile_c(source, so_tmp, compiler)
        except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
            return {"c": None, "c_error": str(exc)[:2000]}
        return {"c": _store(folder, key, ".so", so_tmp.read_bytes())}


def _open_library(folder: Path, man: dict, compiler: str | None):
    """The manifest's verified shared library (None for the numpy backend); a recorded build failure
    gives the one warning (or the ConfigError of UDESMC_BACKEND=c)."""
    if not _want_c() or compiler is None:
        return None, None
    if man.get("c"):
        path, data = _verified(folder, man["c"])
        return _load_library(path, data), path
    _no_c(f"the C compiler {compiler} failed: {man.get('c_error', 'no library recorded')}")
    return None, None


def _load_entry(folder: Path, key: str, structure, compiler: str | None = None) -> Kernel:
    """Load and verify a cache entry; raises on anything missing, malformed or corrupted."""
    man = json.loads((folder / f"{key}.json").read_text())
    if man.get("format") != FORMAT or man.get("key") != key or tuple(man.get("structure", ())) != tuple(structure):
        raise ValueError("manifest does not match")
    py_path, py_data = _verified(folder, man["python"])
    files = [py_path]
    py = _import_py(py_path, f"udesmc_generated_{key}_{man['python']['sha256'][:12]}", py_data)
    if tuple(py.STRUCTURE) != tuple(structure):
        raise ValueError("generated module structure does not match")
    c_src = _verified(folder, man["source"])[0]
    lib, so_path = _open_library(folder, man, compiler)
    if so_path is not None:
        files.append(so_path)
    return Kernel(structure, py, lib, files, key=key, folder=folder, compiler=compiler, c_source=c_src)


def _build_entry(folder: Path, key: str, structure, compiler: str | None) -> None:
    """Derive, generate, compile and write a cache entry (manifest last)."""
    from .codegen import c_source, eliminate, python_source
    from .symbolic import derive

    model = derive(structure)
    elim = eliminate(model)
    folder.mkdir(parents=True, exist_ok=True)
    source = c_source(model, elim)
    manifest = {"format": FORMAT, "key": key, "structure": list(structure), "code": code_version(),
                "python": _store(folder, key, ".py", python_source(model, elim).encode()),
                "source": _store(folder, key, ".c", source.encode()), "c": None}
    if compiler is not None:
        manifest.update(_compile_entry(folder, key, source, compiler))
    atomic_write_bytes(folder / f"{key}.json", json.dumps(manifest, indent=1).encode(), mode=0o644)


_TEMPORARY: list = []


def _temporary_cache() -> Path:
    """The private temporary cache folder of this process (one, created on first use, removed at its exit)."""
    if not _TEMPORARY:
        import atexit

        folder = Path(tempfile.mkdtemp(prefix="udesmc-cache-"))
        _TEMPORARY.append(folder)
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return _TEMPORARY[0]


def clear_memory() -> None:
    """Forget the kernels and extensions loaded in this process (the next load reads the disk cache again)."""
    _MEMO.clear()
    _WARNED.clear()


def load_kernel(structure: tuple[int, ...], folder: str | Path | None = None) -> Kernel:
    """The kernel of a robot structure: from memory, else from the cache, else derived and cached.

    A cache folder that cannot be written falls back to a private temporary one.
    Without a C compiler, or with one that fails, the kernel is the numpy one and ONE
    :class:`CompilerWarning` says why.

    Parameters
    ----------
    structure : tuple of int
        Links per arm.
    folder : str or Path, optional
        Cache folder (default :func:`cache_dir`).

    Returns
    -------
    Kernel

    Raises
    ------
    ConfigError
        If ``UDESMC_BACKEND`` has an unknown value, or is "c" and the C kernel cannot be built.
    """
    from ..config import check_private_folder
    from ..config.robot import check_structure

    structure = tuple(int(n) for n in structure)
    check_structure(structure)
    folder = Path(folder) if folder is not None else cache_dir()
    check_private_folder(folder, "the cache folder")
    compiler = find_compiler() if _want_c() else None
    if compiler is None and _want_c():
        _no_c("no C compiler found ($CC, cc, gcc, clang)")
    key = cache_key(structure, compiler)
    memo_key = (str(folder), key)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    with _BUILD_LOCK:             # one thread loads or builds; the others then find it in memory
        if memo_key in _MEMO:
            return _MEMO[memo_key]
        try:
            kernel = _load_entry(folder, key, structure, compiler)
        except ConfigError:
            raise
        except Exception as exc:  # missing, partial, corrupted or foreign entry: re-derive
            if not isinstance(exc, FileNotFoundError):
                log.info("udesmc: cache entry %s unusable (%s); re-deriving", key, exc)
            try:
                _build_entry(folder, key, structure, compiler)
            except OSError as exc2:
                log.warning("udesmc: cache folder %s not writable (%s); using a temporary one", folder, exc2)
                folder = _temporary_cache()
                _build_entry(folder, key, structure, compiler)
            kernel = _load_entry(folder, key, structure, compiler)
        _MEMO[memo_key] = kernel
    return kernel


def load_extension(kernel: Kernel, name: str, code: str, source, functions):
    """A shared library of the kernel's generated C source followed by `source()`, cached like the kernel.

    The model knows nothing of what an extension computes: the caller gives the extra
    C source (built lazily, on a cache miss only), a hash `code` of everything that
    determines it, and the table of the functions it exports.

    Parameters
    ----------
    kernel : Kernel
        A kernel from :func:`load_kernel`.
    name : str
        A name for the extension (part of its key).
    code : str
        Hash of the code that generates `source` (part of its key: a change rebuilds).
    source : callable
        ``source() -> str``, the C source appended to the kernel's.
    functions : sequence of udesmc.model.cabi.CFunction
        The exported functions (their prototypes are part of the key; the caller binds them).

    Returns
    -------
    ctypes.CDLL or None
        None for a numpy kernel, or if the compiler failed (ONE :class:`CompilerWarning`).

    Raises
    ------
    ConfigError
        If ``UDESMC_BACKEND=c`` and the extension cannot be built.
    """
    if kernel.lib is None or kernel.c_source is None:
        return None
    protos = "\n".join(f.prototype() for f in functions)
    key = "x" + hashlib.sha256(json.dumps([kernel.key, name, code, protos]).encode()).hexdigest()[:20]
    memo_key = (str(kernel.folder), key)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    folder = Path(kernel.folder)

    def load(folder):
        man = json.loads((folder / f"{key}.json").read_text())
        if man.get("format") != FORMAT or man.get("key") != key or man.get("base") != kernel.key:
            raise ValueError("manifest does not match")
        return _open_library(folder, man, kernel.compiler)[0]

    def build(folder):
        full = kernel.c_source.read_text() + "\n" + source()
        manifest = {"format": FORMAT, "key": key, "base": kernel.key, "name": name,
                    "source": _store(folder, key, ".c", full.encode())}
        manifest.update(_compile_entry(folder, key, full, kernel.compiler))
        atomic_write_bytes(folder / f"{key}.json", json.dumps(manifest, indent=1).encode(), mode=0o644)

    with _BUILD_LOCK:              # one thread loads or builds; the others then find it in memory
        if memo_key in _MEMO:
            return _MEMO[memo_key]
        try:
            lib = load(folder)
        except ConfigError:
            raise
        except Exception as exc:   # missing or damaged: rebuild
            if not isinstance(exc, FileNotFoundError):
                log.info("udesmc: extension %s unusable (%s); rebuilding", key, exc)
            try:
                build(folder)
            except OSError as exc2:  # a full disk or a folder no longer writable: the job goes on from a temporary one
                log.warning("udesmc: cache folder %s not writable (%s); using a temporary one", folder, exc2)
                folder = _temporary_cache()
                build(folder)
            lib = load(folder)
        _MEMO[memo_key] = lib
    return lib
