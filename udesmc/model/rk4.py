"""The one RK4 of udesmc, written in the loop subset of Python (:mod:`udesmc.sim.to_c`), and the model's stepper.

:func:`rk4` is one classical RK4 step of a derivative chosen by ``kind`` (the global ``derivative`` its caller
binds): the closed loops' definition (:mod:`udesmc.sim.loop`) prints it to C with its own ``derivative`` (the
plants with their forces held, and the continuous loops with the law in every stage) and runs the same text in
Python (:mod:`udesmc.sim.pyloop`); :class:`Stepper` runs it in Python around the model kernel's forward dynamics
(Eq. 1-6, 40), the in-place stepper of :meth:`udesmc.model.SpaceRobot.stepper`. Nothing else in the package
integrates in time with RK4 (the optimal-control transcription of :mod:`udesmc.studies.optimal` writes its own
in CasADi's symbols).
"""

from __future__ import annotations

import types

import numpy as np

__all__ = ["rk4", "Stepper"]

# Names a caller binds (the robot's dimensions and the derivative); defined here only so that the module imports
# and reads as Python.
NDOF = NJOINT = 0
derivative = None


def rk4(kind: "long", B: "long", active: "const long *", p: "const double *", y: "double *", h: "double",
        Q: "const double *", amp: "const double *", wn: "const double *", r: "const double *", ro: "long",
        g: "const double *", M: "const double *", B0: "const double *", limit: "double", E: "const double *",
        Ac: "const double *", Bc: "const double *", Cc: "const double *", sat: "double", load: "const double *",
        use_sat: "long", k1: "double *", k2: "double *", k3: "double *", k4: "double *", z: "double *") -> "long":
    """One classical RK4 step of h (s): the one RK4 of udesmc, for the plants (force held) and the continuous loops.

    y <- y + h/6 (k1 + 2 k2 + 2 k3 + k4) with k1 = f(y), k2 = f(y + h/2 k1), k3 = f(y + h/2 k2), k4 = f(y + h k3),
    f the :func:`derivative` of `kind`; a loop's references at the stages are r[ro:], r[ro + 3K:] (twice) and
    r[ro + 6K:] (t_k, t_k + h/2, t_{k+1}).

    Parameters
    ----------
    kind, B, active, p, Q, amp, wn, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat
        As in :func:`derivative`.
    y : array
        The state(s), advanced in place: (B, 2N) for kind 2, else 2N (kind 0) or 2N + 3K (kind 1).
    h : float
        Step (s).
    k1, k2, k3, k4, z : arrays
        Scratch of y's length.

    Returns
    -------
    int
        0, or nonzero if a loop's mass matrix was not positive definite (y then not advanced).
    """
    W: int = B * (2 * NDOF + (3 * NJOINT if kind == 1 else 0))
    K3: int = 3 * NJOINT
    bad: int = derivative(kind, B, active, p, y, Q, amp, wn, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load,
                          use_sat, k1)
    for i in range(W):
        z[i] = y[i] + 0.5 * h * k1[i]
    bad += derivative(kind, B, active, p, z, Q, amp, wn, r, ro + K3, g, M, B0, limit, E, Ac, Bc, Cc, sat, load,
                      use_sat, k2)
    for i in range(W):
        z[i] = y[i] + 0.5 * h * k2[i]
    bad += derivative(kind, B, active, p, z, Q, amp, wn, r, ro + K3, g, M, B0, limit, E, Ac, Bc, Cc, sat, load,
                      use_sat, k3)
    for i in range(W):
        z[i] = y[i] + h * k3[i]
    bad += derivative(kind, B, active, p, z, Q, amp, wn, r, ro + 2 * K3, g, M, B0, limit, E, Ac, Bc, Cc, sat, load,
                      use_sat, k4)
    if bad:
        return bad
    for i in range(W):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return 0


class Stepper:
    """Fixed-step RK4 (:func:`rk4`) of `batch` plants of one robot over dt with the force held, in place.

    Write the generalised forces into ``Q`` (batch, N), call the stepper, read the new states from ``x``
    (batch, 2N). Each RK4 stage is one call of the kernel's forward dynamics for all the plants (compiled or
    numpy); the RK4 arithmetic is :func:`rk4` run in Python, the same floating-point operations as its printed
    C. (A compiled step of plants, each with its own parameters: :func:`udesmc.sim.integrate.step`.)

    Parameters
    ----------
    kernel : udesmc.model.runtime.Kernel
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
        If `dt` is not finite and > 0 or `n_sub` < 1.
    """

    def __init__(self, kernel, p, batch: int, dt: float, n_sub: int = 1, amp=None, wn: float = 0.0):
        n = kernel.n_dof
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        if int(n_sub) < 1:
            raise ValueError(f"n_sub must be >= 1, got {n_sub!r}")
        self.kernel, self.dt, self.n_sub = kernel, float(dt), int(n_sub)
        self.p = np.array(p, dtype=float)
        self.amp = None if amp is None else np.array(amp, dtype=float)
        self.wn = float(wn)
        B = int(batch)
        self.x = np.zeros((B, 2 * n))
        self.Q = np.zeros((B, n))
        S = 2 * n

        def plants(kind, B_, active, p_, y, Q_, amp_, wn_, r, ro, g, M, B0, limit, E, Ac, Bc, Cc, sat, load, use_sat,
                   out):
            Y = np.array(y[:B * S], dtype=float).reshape(B, S)
            qdd = kernel.forward_dynamics(self.p, Y[:, :n], Y[:, n:], self.Q, self.amp, self.wn)
            out[:B * S] = np.concatenate([Y[:, n:], qdd], axis=1).reshape(-1).tolist()
            return 0

        self._rk4 = types.FunctionType(rk4.__code__, {"NDOF": n, "NJOINT": n - 3, "derivative": plants}, "rk4")
        self._x = memoryview(self.x.reshape(-1))
        self._k = [[0.0] * (B * S) for _ in range(5)]

    def __call__(self) -> None:
        """Advance ``x`` by dt with ``Q`` held.

        Raises
        ------
        numpy.linalg.LinAlgError
            If a mass matrix is not positive definite (C) or singular (numpy) on the way.
        """
        h = self.dt / self.n_sub
        B = self.x.shape[0]
        for _ in range(self.n_sub):
            self._rk4(2, B, None, self.p, self._x, h, None, None, None, None, 0, None, None, None, 0.0, None, None,
                      None, None, 0.0, None, 0, *self._k)
