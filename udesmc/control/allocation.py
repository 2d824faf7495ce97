"""Torque allocation under the actuator limit, written in the loop subset (:mod:`udesmc.sim.to_c`).

With a coupled nominal model (H0 not diagonal) the acceleration a the law asks for maps to
tau = H0 a (Eq. 11), and clipping each torque at the limit turns a into a different direction.
Allocation instead finds the torque inside the box |tau_i| <= limit whose acceleration B0 tau
(B0 = H0^-1) is closest to a (bounded least squares). :func:`allocate` is the one definition:
the sampled loop's compiled backend prints it to C, its Python backend and
:func:`allocate_torque` (the numpy interface) run it as it stands.
"""

from __future__ import annotations

import math
import types

import numpy as np

# Supplied by the backend that runs or prints allocate (see python_globals); defined here only so
# that the module imports and reads as Python.
NJOINT = 0
vector = ivector = sqrt = inf = None

__all__ = ["allocate", "allocate_torque", "python_globals"]


def python_globals(n_joints: int) -> dict:
    """The loop subset's primitives in Python for K = `n_joints` joints (local arrays are lists).

    Parameters
    ----------
    n_joints : int
        K.

    Returns
    -------
    dict
        ``NJOINT``, ``vector``, ``ivector``, ``sqrt``, ``inf``.
    """
    return {"NJOINT": int(n_joints), "vector": lambda m: [0.0] * m, "ivector": lambda m: [0] * m,
            "sqrt": math.sqrt, "inf": math.inf}


def allocate(B0: "const double *", o: "long", a: "const double *", lim: "double", tau: "double *") -> "void":
    """Torque allocation: the torque, |tau_i| <= lim, whose acceleration B0 tau is closest to a.

    Bounded least squares by an active-set method: the torques beyond the limit are fixed at it,
    the free ones solved by least squares (Householder QR of B0's free columns), and a fixed one
    released when the gradient of 0.5 ||B0 tau - a||^2 shows it should move inward; at most 30
    iterations, then clipped to the box.

    Parameters
    ----------
    B0 : array (flat), its K x K row-major block at offset `o`
        Nominal input matrix (1/(kg m^2)).
    o : int
        Offset of the block in `B0`.
    a : array (K,)
        Commanded acceleration (rad/s^2).
    lim : float
        Torque limit (N m).
    tau : array (K,)
        On entry the unconstrained torque (B0 tau = a); on return the allocated torque.

    Returns
    -------
    None
    """
    fixed = ivector(NJOINT)
    cols = ivector(NJOINT)
    r = vector(NJOINT)
    rhs = vector(NJOINT)
    A = vector(NJOINT * NJOINT)              # B0's free columns, column-major
    amax: float = 0.0
    bmax: float = 0.0
    for i in range(NJOINT):
        fixed[i] = 0
        if abs(a[i]) > amax:
            amax = abs(a[i])
        for j in range(NJOINT):
            if abs(B0[o + i * NJOINT + j]) > bmax:
                bmax = abs(B0[o + i * NJOINT + j])
    tol: float = 1e-12 * (1.0 + amax) * bmax
    for it in range(30):
        viol: int = 0
        for i in range(NJOINT):
            if not fixed[i] and abs(tau[i]) > lim:
                fixed[i] = 1
                tau[i] = lim if tau[i] > 0.0 else -lim
                viol = 1
        if not viol:
            for i in range(NJOINT):            # r = B0 tau - a
                r[i] = -a[i]
                for j in range(NJOINT):
                    r[i] += B0[o + i * NJOINT + j] * tau[j]
            best: int = -1
            push: float = -inf
            for j in range(NJOINT):            # the bound that holds its torque furthest from the optimum
                if fixed[j]:
                    g: float = 0.0
                    for i in range(NJOINT):
                        g += B0[o + i * NJOINT + j] * r[i]
                    g *= 1.0 if tau[j] > 0.0 else (-1.0 if tau[j] < 0.0 else 0.0)
                    if g > push:
                        push = g
                        best = j
            if best < 0 or push <= tol:
                break
            fixed[best] = 0
        nf: int = 0
        for j in range(NJOINT):
            if not fixed[j]:
                cols[nf] = j
                nf += 1
        if nf == 0:
            continue
        for i in range(NJOINT):
            rhs[i] = a[i]
            for j in range(NJOINT):
                if fixed[j]:
                    rhs[i] -= B0[o + i * NJOINT + j] * tau[j]
            for c in range(nf):
                A[c * NJOINT + i] = B0[o + i * NJOINT + cols[c]]
        for c in range(nf):                    # Householder QR, Q^T applied to rhs as it goes
            norm: float = 0.0
            for i in range(c, NJOINT):
                norm += A[c * NJOINT + i] * A[c * NJOINT + i]
            norm = sqrt(norm)
            if norm == 0.0:
                continue
            alpha: float = -norm if A[c * NJOINT + c] > 0.0 else norm
            A[c * NJOINT + c] -= alpha
            vv: float = 0.0
            for i in range(c, NJOINT):
                vv += A[c * NJOINT + i] * A[c * NJOINT + i]
            for d in range(c + 1, nf):
                s: float = 0.0
                for i in range(c, NJOINT):
                    s += A[c * NJOINT + i] * A[d * NJOINT + i]
                s = 2.0 * s / vv
                for i in range(c, NJOINT):
                    A[d * NJOINT + i] -= s * A[c * NJOINT + i]
            h: float = 0.0
            for i in range(c, NJOINT):
                h += A[c * NJOINT + i] * rhs[i]
            h = 2.0 * h / vv
            for i in range(c, NJOINT):
                rhs[i] -= h * A[c * NJOINT + i]
            A[c * NJOINT + c] = alpha          # R's diagonal
        for c in range(nf - 1, -1, -1):        # R tau_free = (Q^T rhs)[:nf]
            y: float = rhs[c]
            for d in range(c + 1, nf):
                y -= A[d * NJOINT + c] * tau[cols[d]]
            tau[cols[c]] = y / A[c * NJOINT + c] if A[c * NJOINT + c] != 0.0 else 0.0
    for i in range(NJOINT):
        if tau[i] > lim:
            tau[i] = lim
        elif tau[i] < -lim:
            tau[i] = -lim


def allocate_torque(input_matrix, acceleration, limit: float) -> np.ndarray:
    """The torque (N m) with |tau_i| <= limit whose acceleration B0 tau is closest to `acceleration`.

    Minimises ||B0 tau - a||_2 over the box by the active-set method of :func:`allocate`:
    violators are fixed at the bound, the free torques solved by least squares, and a fixed one
    released when the gradient shows it should move inward. Where B0 tau = a is feasible, tau = B0^-1 a.

    Parameters
    ----------
    input_matrix : ndarray (K, K)
        Nominal input matrix B0 = H0^-1 (1/(kg m^2)).
    acceleration : ndarray (K,)
        Commanded joint acceleration a (rad/s^2).
    limit : float
        Torque limit (N m).

    Returns
    -------
    ndarray (K,)
        The torque tau (N m), every |tau_i| <= `limit`: B0^-1 a itself when that lies inside
        the box.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control.allocation import allocate_torque
    >>> allocate_torque(np.eye(2), np.array([3.0, -0.5]), 1.0).tolist()
    [1.0, -0.5]
    """
    B = np.asarray(input_matrix, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    tau = np.linalg.solve(B, a)
    if np.all(np.abs(tau) <= limit):
        return tau
    K = a.size
    fn = _BOUND.get(K)
    if fn is None:
        g = dict(globals())
        g.update(python_globals(K))
        fn = _BOUND[K] = types.FunctionType(allocate.__code__, g, "allocate")
    out = tau.tolist()
    fn(B.reshape(-1).tolist(), 0, a.tolist(), float(limit), out)
    return np.array(out)


_BOUND: dict = {}
