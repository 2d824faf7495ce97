"""Generated numeric kernels and their on-disk cache.

A kernel is derived (sympy), generated (C and Python, one CSE pass) and
compiled once per robot *structure* (arms x links) and code version: the
physical parameters are run-time arguments, so the nominal robot and the
+20 % true plant share one kernel.

Cache layout (folder: ``$UDESMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/udesmc``,
else ``~/.cache/udesmc``)::

    <key>.json               manifest, written last: file names and SHA-256 of each file
    <key>-<sha12>.py         generated numpy module
    <key>-<sha12>.so         compiled C kernel (absent without a C compiler)

Every file is written atomically and named by its own hash. A load checks the
manifest and every hash; a missing, truncated, corrupted or half-written entry
(or one from a concurrent writer) is re-derived, never trusted and never a
crash. Set ``UDESMC_BACKEND=numpy`` to skip the C kernel.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from ..util import atomic_write_bytes

__all__ = ["Kernel", "Stepper", "ClosedLoopField", "load_kernel", "cache_dir", "cache_key", "code_version", "clear_memory"]

log = logging.getLogger(__name__)
FORMAT = 1
_CODE_FILES = (("udesmc.model", "symbolic.py"), ("udesmc.model", "codegen.py"), ("udesmc.model", "kernel.c"),
               ("udesmc.model", "numeric.py"), ("udesmc.control", "smc.py"))   # smc.py: the law printed into C
_MEMO: dict = {}


def code_version() -> str:
    """Hash of the code that derives and generates the kernel (any change re-derives)."""
    h = hashlib.sha256()
    for package, name in _CODE_FILES:
        h.update((resources.files(package) / name).read_bytes())
    h.update(metadata.version("sympy").encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """The cache folder (``UDESMC_CACHE_DIR`` overrides)."""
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


def _want_c() -> bool:
    return os.environ.get("UDESMC_BACKEND", "").lower() not in ("numpy", "python")


def cache_key(structure: tuple[int, ...], compiler: str | None) -> str:
    """Cache key: structure, code version, compiler and Python version (not the parameter values)."""
    blob = json.dumps({"format": FORMAT, "structure": list(structure), "code": code_version(),
                       "compiler": compiler, "python": list(sys.version_info[:2])}, sort_keys=True)
    return "k" + hashlib.sha256(blob.encode()).hexdigest()[:20]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _ptr(a: np.ndarray) -> int:
    """Address of a C-contiguous float64 array's data."""
    return a.__array_interface__["data"][0]


class Kernel:
    """Numeric evaluation of one robot structure (all functions take the parameter vector `p`).

    Attributes
    ----------
    structure : tuple of int
    n_dof : int
    backend : {"c", "numpy"}
        "c" when the compiled kernel is loaded (H, c, forward dynamics and RK4 in C);
        the numpy module is always there and serves batches of momenta.
    """

    def __init__(self, structure, py_module, lib=None, files=()):
        self.structure = tuple(structure)
        self.n_dof = 3 + sum(self.structure)
        self.py = py_module
        self.lib = lib
        self.files = tuple(files)
        self.backend = "c" if lib is not None else "numpy"
        self._scratch: dict = {}
        self._last_p, self._last_pptr = None, 0
        if lib is not None:
            L, vp, d = ctypes.c_long, ctypes.c_void_p, ctypes.c_double
            lib.udesmc_hc.argtypes = [L, vp, vp, vp, vp, vp]
            lib.udesmc_hc.restype = None
            lib.udesmc_fd.argtypes = [L, vp, vp, vp, vp, vp, d, vp]
            lib.udesmc_fd.restype = L
            lib.udesmc_step.argtypes = [L, vp, vp, vp, d, L, vp, d]
            lib.udesmc_step.restype = L
            lib.udesmc_cl_rk4.argtypes = [L, vp, vp, d, vp, vp, vp, d, vp, vp, d, vp, L, vp]
            lib.udesmc_cl_rk4.restype = L
            lib.udesmc_cl_rhs.argtypes = [L, vp, vp, vp, vp, vp, d, vp, vp, d, vp]
            lib.udesmc_cl_rhs.restype = L
            lib.udesmc_sampled.argtypes = [L, L, L, vp, vp, d, L, vp, d, vp, vp, vp, vp, vp, vp, vp, vp, vp, vp,
                                           vp, d, vp, L, vp, vp, vp, vp, vp, vp]
            lib.udesmc_sampled.restype = L

    # --- helpers -----------------------------------------------------------
    def _need_c(self, what: str) -> None:
        if self.lib is None:
            raise RuntimeError(f"{what} needs the C kernel (backend 'c'), this kernel is {self.backend!r}")

    def _buf(self, tag: str, shape: tuple) -> tuple[np.ndarray, int]:
        """A scratch array owned by the kernel and its address (computed once: taking it costs microseconds)."""
        key = (tag, shape)
        hit = self._scratch.get(key)
        if hit is None:
            a = np.empty(shape)
            hit = self._scratch[key] = (a, _ptr(a))
        return hit

    def _pptr(self, p: np.ndarray) -> int:
        if p is not self._last_p:
            self._last_p, self._last_pptr = p, _ptr(p)
        return self._last_pptr

    def _batch(self, *arrays):
        """Broadcast (..., N) arrays to one C-contiguous float64 block (n, N); returns (blocks, batch shape)."""
        arrs = [np.asarray(a, dtype=float) for a in arrays]
        shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
        out = [np.ascontiguousarray(np.broadcast_to(a, shape + a.shape[-1:])).reshape(-1, a.shape[-1]) for a in arrs]
        return out, shape

    # --- evaluations -------------------------------------------------------
    def hc(self, p, q, qd):
        """Mass matrix H (..., N, N) and velocity terms c (..., N), Eq. (1)-(4)."""
        n = self.n_dof
        if self.lib is None:
            return self.py.hc(p, np.asarray(q, float), np.asarray(qd, float))
        if np.ndim(q) == 1 and np.ndim(qd) == 1:  # one configuration: scratch buffers, no broadcasting
            qb, qp = self._buf("q", (n,))
            qdb, qdp = self._buf("qd", (n,))
            Hb, Hp = self._buf("H", (n, n))
            cb, cp = self._buf("c", (n,))
            qb[:] = q
            qdb[:] = qd
            self.lib.udesmc_hc(1, self._pptr(p), qp, qdp, Hp, cp)
            return Hb.copy(), cb.copy()
        (qb, qdb), shape = self._batch(q, qd)
        m = qb.shape[0]
        H = np.empty((m, n, n))
        c = np.empty((m, n))
        self.lib.udesmc_hc(m, self._pptr(p), _ptr(qb), _ptr(qdb), _ptr(H), _ptr(c))
        return H.reshape(shape + (n, n)), c.reshape(shape + (n,))

    def forward_dynamics(self, p, q, qd, Q, amp=None, wn=0.0):
        """qdd = H^-1 (Q - c) (+ amp_j sin(wn theta_j) on the joints); raises LinAlgError where H is not positive definite."""
        n = self.n_dof
        if self.lib is None:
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
            if self.lib.udesmc_fd(1, self._pptr(p), qp, qdp, Qp, ap, float(wn), op):
                raise np.linalg.LinAlgError("mass matrix is not positive definite")
            return ob.copy()
        (qb, qdb, Qb), shape = self._batch(q, qd, Q)
        out = np.empty_like(qb)
        bad = self.lib.udesmc_fd(qb.shape[0], self._pptr(p), _ptr(qb), _ptr(qdb), _ptr(Qb), ap, float(wn), _ptr(out))
        if bad:
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return out.reshape(shape + (n,))

    def step(self, p, x, Q, dt, n_sub=1, amp=None, wn=0.0):
        """Fixed-step RK4 of x = (q, qd) over dt in n_sub substeps with Q held; returns the new state."""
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
        bad = self.lib.udesmc_step(xb.size // (2 * n), self._pptr(p), xp, Qp, float(dt), int(n_sub), ap, float(wn))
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
        xb, Qb, out = np.zeros(2 * n), np.zeros(n), np.zeros(n)
        fd = self.lib.udesmc_fd
        args = (1, _ptr(p), _ptr(xb), _ptr(xb) + 8 * n, _ptr(Qb), None if amp_arr is None else _ptr(amp_arr),
                float(wn), _ptr(out))

        def c_accel(x, Q):
            xb[:] = x
            Qb[:] = Q
            if fd(*args):
                raise np.linalg.LinAlgError("mass matrix is not positive definite")
            return out.copy()
        c_accel._keep = (p, amp_arr, xb, Qb, out)  # the buffers live as long as the function
        return c_accel

    def closed_loop_rk4(self, p, x0, h, ref, gains, M, saturation, load, bounds, every=1, amp=None, wn=0.0):
        """Compiled RK4 of the continuous closed loop of a law without states (C kernel only).

        At every stage tau = clip(M v, -saturation, saturation) + load with v the feedback of
        :func:`udesmc.control.smc.feedback_law` at the joint angles and TRUE joint rates.

        Parameters
        ----------
        x0 : (2N,) initial state.  h : step (s).
        ref : (n, 3, 3, K) references (pos, vel, acc) at t_k, t_k + h/2 and t_{k+1} from the left.
        gains : (5, K) rows kp, kv, lam, D, eta0.  M : (K, K) with tau = M v.
        saturation : float (N m).  load : (K,) (N m).  bounds : (2N,) of |x|.
        every : record the state after every `every` steps.

        Returns
        -------
        status : int
            0; k + 1 if the state after step k (0-based) is non-finite or beyond the bounds.
        x : (2N,) final state (the offending one if status > 0).
        rec : (rows, 2N) the initial state and every recorded state up to the end (or the failure).

        Raises
        ------
        numpy.linalg.LinAlgError
            If the mass matrix is not positive definite.
        """
        self._need_c("the compiled closed loop")
        n, k = self.n_dof, self.n_dof - 3
        ref = np.ascontiguousarray(ref, dtype=float)
        steps = ref.shape[0]
        if ref.shape != (steps, 3, 3, k):
            raise ValueError(f"ref must have shape (n, 3, 3, {k}), got {ref.shape}")
        x = np.array(x0, dtype=float).reshape(2 * n)
        g = np.ascontiguousarray(gains, dtype=float).reshape(5, k)
        Mc = np.ascontiguousarray(M, dtype=float).reshape(k, k)
        ld = np.ascontiguousarray(np.broadcast_to(np.asarray(load, dtype=float), (k,)))
        bd = np.ascontiguousarray(bounds, dtype=float).reshape(2 * n)
        pc = np.array(p, dtype=float)
        every = int(every)
        rec = np.empty((1 + steps // every, 2 * n))
        amp_arr = None if amp is None else np.ascontiguousarray(amp, dtype=float)
        status = self.lib.udesmc_cl_rk4(steps, _ptr(pc), _ptr(x), float(h), _ptr(ref), _ptr(g), _ptr(Mc),
                                        float(saturation), _ptr(ld), None if amp_arr is None else _ptr(amp_arr),
                                        float(wn), _ptr(bd), every, _ptr(rec))
        if status < 0:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (step {-status - 1})")
        done = steps if status == 0 else status
        return int(status), x, rec[:1 + done // every]

    MAX_SAMPLED_PLANTS = 64

    def sampled_loop(self, p, k0, x, Ts, n_sub, ref, packed, active, saturation, load, use_sat, bounds, logs,
                     amp=None, wn=0.0) -> int:
        """Compiled sampled closed loop of B controllers on B plants from sample k0 (C kernel only).

        Runs ``udesmc_sampled`` of ``kernel.c``: per sample the laws
        (:func:`udesmc.control.smc.feedback_law` printed to C), Eq. (11), saturation, load,
        RK4 of every active plant over Ts and the estimators' update, with the arrays of
        :meth:`udesmc.control.bank.ControllerBank.packed` (its ``xe`` advanced in place).

        Parameters
        ----------
        x : (B, 2N) C-contiguous, advanced in place.  ref : (n, 3K) references per sample.
        active : (B,) int64, 0 for a stopped plant.  logs : (X (n + 1, B, 2N), tau_cmd, tau,
        rate_hat, d_hat (B, n, K)), written in place.

        Returns
        -------
        int
            n when done; k < n if an active plant's state at sample k is non-finite or beyond
            `bounds` (X[k] recorded, nothing of sample k done). A mass matrix that is not
            positive definite raises ``numpy.linalg.LinAlgError``.
        """
        self._need_c("the compiled sampled loop")
        B = x.shape[0]
        if B > self.MAX_SAMPLED_PLANTS:
            raise ValueError(f"the compiled sampled loop takes at most {self.MAX_SAMPLED_PLANTS} plants, got {B}")
        Xl, tc, ts, rh, dh = logs
        n = tc.shape[1]
        arrs = [x, ref, packed["gains"], packed["M"], packed["E"], packed["true_rate"], active, packed["Ad"],
                packed["Bd"], packed["Cd"], packed["xe"], load, bounds, Xl, tc, ts, rh, dh]
        if packed["G1"] is not None:
            arrs.append(packed["G1"])
        for a in arrs:
            if not a.flags.c_contiguous:
                raise ValueError("sampled_loop: every array must be C-contiguous")
        pc = np.array(p, dtype=float)
        amp_arr = None if amp is None else np.ascontiguousarray(amp, dtype=float)
        G1 = packed["G1"]
        status = self.lib.udesmc_sampled(
            int(k0), n, B, _ptr(pc), _ptr(x), float(Ts), int(n_sub), None if amp_arr is None else _ptr(amp_arr),
            float(wn), _ptr(ref), _ptr(packed["gains"]), _ptr(packed["M"]), _ptr(packed["E"]),
            _ptr(packed["true_rate"]), _ptr(active), _ptr(packed["Ad"]), _ptr(packed["Bd"]),
            None if G1 is None else _ptr(G1), _ptr(packed["Cd"]), _ptr(packed["xe"]), float(saturation), _ptr(load),
            int(bool(use_sat)), _ptr(bounds), _ptr(Xl), _ptr(tc), _ptr(ts), _ptr(rh), _ptr(dh))
        if status < 0:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (sample {-status - 1})")
        return int(status)

    def closed_loop_field(self, p, gains, M, saturation, load, batch, amp=None, wn=0.0) -> "ClosedLoopField":
        """The derivative of the same closed loop as :meth:`closed_loop_rk4` for an ODE solver
        (see :class:`ClosedLoopField`; the C backend only)."""
        self._need_c("the compiled closed loop")
        return ClosedLoopField(self, p, gains, M, saturation, load, batch, amp, wn)

    def stepper(self, p, batch: int, dt: float, n_sub: int = 1, amp=None, wn: float = 0.0) -> "Stepper":
        """An in-place RK4 stepper for `batch` plants (see :class:`Stepper`)."""
        return Stepper(self, p, batch, dt, n_sub, amp, wn)

    def momentum(self, p, q, qd):
        """(px, py, L about the inertial origin), shape (..., 3)."""
        return self.py.momentum(p, np.asarray(q, float), np.asarray(qd, float))


class ClosedLoopField:
    """xdot = f(x) of the continuous closed loop of a law without states, in C.

    Write the references (pos, vel, acc; 3K) into ``ref``, then call ``field(x)`` for one
    state (2N,) or ``field.batch(X)`` for `batch` states (batch, 2N) at those references
    (a forward-difference Jacobian in one call). The law, torque map and saturation are
    those of :meth:`Kernel.closed_loop_rk4`; addresses are taken once.
    """

    def __init__(self, kernel: Kernel, p, gains, M, saturation, load, batch, amp=None, wn=0.0):
        n, k = kernel.n_dof, kernel.n_dof - 3
        self.p = np.array(p, dtype=float)
        self.gains = np.ascontiguousarray(gains, dtype=float).reshape(5, k).copy()
        self.M = np.ascontiguousarray(M, dtype=float).reshape(k, k).copy()
        self.load = np.ascontiguousarray(np.broadcast_to(np.asarray(load, dtype=float), (k,))).copy()
        self.amp = None if amp is None else np.array(amp, dtype=float)
        self.ref = np.zeros(3 * k)
        self.x, self.out = np.zeros(2 * n), np.zeros(2 * n)
        self.X, self.F = np.zeros((int(batch), 2 * n)), np.zeros((int(batch), 2 * n))
        tail = (_ptr(self.ref), _ptr(self.gains), _ptr(self.M), float(saturation), _ptr(self.load),
                None if self.amp is None else _ptr(self.amp), float(wn))
        self._fn = kernel.lib.udesmc_cl_rhs
        self._one = (1, _ptr(self.p), _ptr(self.x)) + tail + (_ptr(self.out),)
        self._many = (int(batch), _ptr(self.p), _ptr(self.X)) + tail + (_ptr(self.F),)

    def __call__(self, x) -> np.ndarray:
        self.x[:] = x
        if self._fn(*self._one):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return self.out.copy()

    def batch(self, X) -> np.ndarray:
        self.X[:] = X
        if self._fn(*self._many):
            raise np.linalg.LinAlgError("mass matrix is not positive definite")
        return self.F.copy()


class Stepper:
    """Fixed-step RK4 of `batch` plants over dt with the force held, advancing its own arrays in place.

    Write the generalised forces into ``Q`` (batch, N), call the stepper, read the
    new states from ``x`` (batch, 2N). The addresses of ``x`` and ``Q`` are taken once,
    which is what makes a sampled loop cheap (the same arithmetic as :meth:`Kernel.step`).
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
            self._args = (int(batch), _ptr(self.p), _ptr(self.x), _ptr(self.Q), self.dt, self.n_sub,
                          None if self.amp is None else _ptr(self.amp), self.wn)
            self._fn = kernel.lib.udesmc_step

    def __call__(self) -> None:
        if self.kernel.lib is None:
            self.x[...] = self.kernel._step_numpy(self.p, self.x, self.Q, self.dt, self.n_sub, self.amp, self.wn)
            return
        bad = self._fn(*self._args)
        if bad:
            raise np.linalg.LinAlgError(f"mass matrix is not positive definite (plant {bad - 1})")


def _import_py(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _load_entry(folder: Path, key: str, structure) -> Kernel:
    """Load and verify a cache entry; raises on anything missing, malformed or corrupted."""
    man = json.loads((folder / f"{key}.json").read_text())
    if man.get("format") != FORMAT or man.get("key") != key or tuple(man.get("structure", ())) != tuple(structure):
        raise ValueError("manifest does not match")
    files = []
    py_entry = man["python"]
    py_path = folder / py_entry["file"]
    if _sha(py_path.read_bytes()) != py_entry["sha256"]:
        raise ValueError(f"hash mismatch: {py_path.name}")
    files.append(py_path)
    py = _import_py(py_path, f"udesmc_generated_{key}_{py_entry['sha256'][:12]}")
    if tuple(py.STRUCTURE) != tuple(structure):
        raise ValueError("generated module structure does not match")
    lib = None
    c_entry = man.get("c")
    if c_entry and _want_c():
        so_path = folder / c_entry["file"]
        if _sha(so_path.read_bytes()) != c_entry["sha256"]:
            raise ValueError(f"hash mismatch: {so_path.name}")
        lib = ctypes.CDLL(str(so_path))
        files.append(so_path)
    return Kernel(structure, py, lib, files)


def _build_entry(folder: Path, key: str, structure, compiler: str | None) -> None:
    """Derive, generate, compile and write a cache entry (manifest last)."""
    from .codegen import c_source, compile_c, eliminate, python_source
    from .symbolic import derive

    model = derive(structure)
    elim = eliminate(model)
    py_bytes = python_source(model, elim).encode()
    py_sha = _sha(py_bytes)
    py_name = f"{key}-{py_sha[:12]}.py"
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(folder / py_name, py_bytes)
    manifest = {"format": FORMAT, "key": key, "structure": list(structure), "code": code_version(),
                "python": {"file": py_name, "sha256": py_sha}, "c": None}
    if compiler is not None:
        with tempfile.TemporaryDirectory(prefix="udesmc-cc-") as tmp:
            so_tmp = Path(tmp) / "kernel.so"
            try:
                compile_c(c_source(model, elim), so_tmp, compiler)
            except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
                log.warning("udesmc: C kernel not built, using numpy: %s", exc)
            else:
                so_bytes = so_tmp.read_bytes()
                so_sha = _sha(so_bytes)
                so_name = f"{key}-{so_sha[:12]}.so"
                atomic_write_bytes(folder / so_name, so_bytes)
                manifest["c"] = {"file": so_name, "sha256": so_sha}
    atomic_write_bytes(folder / f"{key}.json", json.dumps(manifest, indent=1).encode())


def clear_memory() -> None:
    """Forget the kernels loaded in this process (the next load reads the disk cache again)."""
    _MEMO.clear()


def load_kernel(structure: tuple[int, ...], folder: str | Path | None = None) -> Kernel:
    """The kernel of a robot structure: from memory, else from the cache, else derived and cached.

    A cache folder that cannot be written falls back to a private temporary one.
    """
    structure = tuple(int(n) for n in structure)
    folder = Path(folder) if folder is not None else cache_dir()
    compiler = find_compiler() if _want_c() else None
    key = cache_key(structure, compiler)
    memo_key = (str(folder), key)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    try:
        kernel = _load_entry(folder, key, structure)
    except Exception as exc:  # missing, partial, corrupted or foreign entry: re-derive
        if not isinstance(exc, FileNotFoundError):
            log.info("udesmc: cache entry %s unusable (%s); re-deriving", key, exc)
        try:
            _build_entry(folder, key, structure, compiler)
        except OSError as exc2:
            log.warning("udesmc: cache folder %s not writable (%s); using a temporary one", folder, exc2)
            folder = Path(tempfile.mkdtemp(prefix="udesmc-cache-"))
            _build_entry(folder, key, structure, compiler)
        kernel = _load_entry(folder, key, structure)
    _MEMO[memo_key] = kernel
    return kernel
