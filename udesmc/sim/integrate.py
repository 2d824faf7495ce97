"""A step in time of plants with their generalised forces held: the loop definition's RK4 on its own.

:func:`step` advances one or B plants over dt in n_sub RK4 steps with Q held (zero-order hold), through the
sampled loop's own plant step (:func:`udesmc.sim.loop.udesmc_step_plants`, which calls the one RK4,
:func:`udesmc.model.rk4.rk4`): compiled with the model's kernel when the closed loops' extension is built,
else the same definition run in Python (:mod:`udesmc.sim.pyloop`) around the model's forward dynamics. The
model gives the derivative (:meth:`udesmc.model.SpaceRobot.rhs`); this is the one place the plant alone is
integrated.
"""

from __future__ import annotations

import numpy as np

from . import compiled as _c
from . import loop as _loop
from .pyloop import bind, plants_rhs

__all__ = ["step"]


def step(plant, x, Q, dt: float, n_sub: int = 1, perturbation=None, compiled: bool | None = None) -> np.ndarray:
    """Fixed-step RK4 of one or B plants over `dt` (s) in `n_sub` steps with Q held (zero-order hold).

    Parameters
    ----------
    plant : udesmc.model.SpaceRobot or a stand-in plant
        The plant (every row of `x` is this plant; a stand-in gives its own ``rhs``).
    x : array_like (2N,) or (B, 2N)
        States (q, qd) (m, rad; m/s, rad/s).
    Q : array_like (N,) or (B, N)
        Generalised forces held over the step (N, N m).
    dt : float
        Step (s), finite and > 0.
    n_sub : int
        RK4 steps in `dt` (>= 1).
    perturbation : tuple, optional
        (amplitude (K,) in rad/s^2, wavenumber in 1/rad) of Eq. (40); None: none.
    compiled : bool, optional
        True: the compiled plant step (an error without it); False: the definition in Python; default compiled
        when the plant's closed loops are built.

    Returns
    -------
    ndarray
        The new states, the shape of `x`.

    Raises
    ------
    ValueError
        If `dt` is not finite and > 0, `n_sub` < 1, `x` does not end in 2N, or `compiled` is True without the
        compiled loops.
    numpy.linalg.LinAlgError
        If a mass matrix could not be solved on the way (a finite state whose step is not finite).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if int(n_sub) < 1:
        raise ValueError(f"n_sub must be >= 1, got {n_sub!r}")
    N, K = plant.n_dof, plant.n_joints
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (2 * N,) or x.ndim > 2:
        raise ValueError(f"x must have shape (2N,) or (B, 2N) with 2N = {2 * N}, got {x.shape}")
    X = np.array(x.reshape(-1, 2 * N), order="C")
    B = X.shape[0]
    Qb = np.ascontiguousarray(np.broadcast_to(np.asarray(Q, dtype=float), (B, N)))
    p = np.ascontiguousarray(np.broadcast_to(_c.parameters(plant), (B, _c.parameters(plant).size)))
    amp = None if perturbation is None else np.ascontiguousarray(
        np.broadcast_to(np.asarray(perturbation[0], dtype=float), (B, K)))
    wn = np.full(B, 0.0 if perturbation is None else float(perturbation[1]))
    lib = None if compiled is False else _c.library(plant)
    if compiled and lib is None:
        raise ValueError("the compiled plant step needs the C kernel and its closed loops")
    for lo in range(0, B, _c.MAX_PLANTS):
        hi = min(B, lo + _c.MAX_PLANTS)
        part = dict(B=hi - lo, active=np.ones(hi - lo, dtype=np.dtype("l")), p=p[lo:hi], x=X[lo:hi], Q=Qb[lo:hi],
                    Ts=float(dt), nsub=int(n_sub), amp=None if amp is None else amp[lo:hi], wn=wn[lo:hi])
        if lib is not None:
            lib.call("udesmc_step_plants", **part)
        else:
            fn = bind(_loop.udesmc_step_plants, K, N, p.shape[1], MAX_PLANTS=hi - lo,
                      plants_rhs=plants_rhs(plant, part["p"], part["amp"], part["wn"]))
            views = {k: (memoryview(v.reshape(-1)) if isinstance(v, np.ndarray) else v) for k, v in part.items()}
            fn(**views)
    bad = np.isfinite(x.reshape(-1, 2 * N)).all(axis=1) & ~np.isfinite(X).all(axis=1)
    if bad.any():
        raise np.linalg.LinAlgError(f"mass matrix is not positive definite (plant {int(np.argmax(bad))})")
    return X.reshape(x.shape)
