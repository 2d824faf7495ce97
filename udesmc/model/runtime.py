"""The kernel at run time: a robot structure's generated code (numpy module and compiled library) evaluated.

:class:`Kernel` evaluates the mass matrix and velocity terms (Eq. 1-4) and the forward dynamics (Eq. 1, 40) of
one robot structure for any parameter vector, one configuration or a batch, with the compiled library when it
is loaded and the generated numpy module otherwise. Calls from several threads are safe: the scratch arrays
are per thread, and the last parameter vector and its address are one attribute. Building and caching the
kernel is :mod:`udesmc.model.build`.
"""

from __future__ import annotations

import threading

import numpy as np

from .abi import MODEL_FUNCTIONS

__all__ = ["Kernel"]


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
        The generated C source file (the base of :func:`~udesmc.model.build.load_extension`).

    Attributes
    ----------
    structure : tuple of int
        Links per arm.
    n_dof : int
        N = 3 + number of joints.
    backend : {"c", "numpy"}
        "c" when the compiled kernel is loaded (H, c and the forward dynamics in C);
        the numpy module is always there and serves batches of momenta.
    fn : dict
        The bound C functions of :data:`~udesmc.model.abi.MODEL_FUNCTIONS` (C backend only).
    key, folder, compiler, c_source
        Cache key and folder, the compiler and the generated C source (the base of
        :func:`~udesmc.model.build.load_extension`).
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
            self._hc, self._fd = self.fn["udesmc_hc"], self.fn["udesmc_fd"]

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
            An exported function of :data:`~udesmc.model.abi.MODEL_FUNCTIONS` (e.g. ``"udesmc_fd"``).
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

    def forward_dynamics_plants(self, P, q, qd, Q, amp=None, wn=None):
        """qdd of B plants of this structure, each with its own parameter vector, Eq. (1) and (40).

        The numpy backend evaluates the generated module once for all B plants (its ``p[k]`` then the k-th
        parameter of every plant); the C backend calls the compiled forward dynamics plant by plant.

        Parameters
        ----------
        P : array_like (B, P)
            Each plant's parameter vector (order of the generated ``PARAMS``).
        q, qd : array_like (B, N)
            Each plant's coordinates (m, rad) and rates (m/s, rad/s).
        Q : array_like (B, N)
            Generalized forces (N, N m).
        amp : array_like (B, K), optional
            Each plant's Eq. (40) amplitudes (rad/s^2); None: none.
        wn : array_like (B,), optional
            Each plant's Eq. (40) wavenumber (1/rad).

        Returns
        -------
        qdd : ndarray (B, N)
            Generalized accelerations (m/s^2, rad/s^2); not a number in the rows of a plant whose mass matrix
            could not be solved (not positive definite in C, singular in numpy).
        """
        P = np.asarray(P, dtype=float)
        q, qd, Q = (np.asarray(a, dtype=float) for a in (q, qd, Q))
        B, n = q.shape
        wn = np.zeros(B) if wn is None else np.asarray(wn, dtype=float)
        if self.lib is not None:
            out = np.empty((B, n))
            for b in range(B):
                try:
                    out[b] = self.forward_dynamics(np.ascontiguousarray(P[b]), q[b], qd[b], Q[b],
                                                   None if amp is None else amp[b], float(wn[b]))
                except np.linalg.LinAlgError:
                    out[b] = np.nan
            return out
        if P.shape != (B, self.n_params):
            raise ValueError(f"P must have shape ({B}, {self.n_params}), got {P.shape}")
        H, c = self.py.hc(P.T, q, qd)
        rhs = Q - c
        try:
            qdd = np.linalg.solve(H, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            qdd = np.full((B, n), np.nan)
            for b in range(B):
                try:
                    qdd[b] = np.linalg.solve(H[b], rhs[b])
                except np.linalg.LinAlgError:
                    pass
        if amp is not None:
            qdd[:, 3:] += np.asarray(amp, dtype=float) * np.sin(wn[:, None] * q[:, 3:])
        return qdd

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
