"""The Python backend of the sampled closed loop: :mod:`udesmc.sim.loop` run as it stands.

:class:`PythonLoop` binds the definition's functions to one robot's dimensions and to the
primitives of this backend: the law is :func:`udesmc.control.smc.feedback_law` on Python floats,
the plant step the robot's own stepper (compiled RK4 or numpy; all plants share the parameters of
the stepper), and the hooks call a controller written in Python (one that is not a library
controller: its own ``output`` and ``advance``). Arrays are read and written through flat
memoryviews of the numpy arrays, so the logs land where the compiled backend writes them.
"""

from __future__ import annotations

import math
import types
from types import SimpleNamespace

import numpy as np

from ..control.allocation import python_globals
from ..control.smc import feedback_law
from . import loop as _loop

__all__ = ["PythonLoop", "bind", "MAX_PLANTS"]

#: Plants per call of the loop (the compiled backend's fixed buffers; the same limit here).
MAX_PLANTS = 64

_MATH = SimpleNamespace(exp=math.exp, abs=abs, sign=lambda v: float((v > 0.0) - (v < 0.0)))


def _law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0):
    return feedback_law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0, fn=_MATH)[0]


def _never(b):
    return False


def bind(fn, n_joints: int, n_dof: int, n_param: int = 0, **primitives):
    """`fn` of :mod:`udesmc.sim.loop` with the dimensions and primitives of one robot as its globals.

    Parameters
    ----------
    fn : function
        A function of the definition (:func:`~udesmc.sim.loop.allocate`,
        :func:`~udesmc.sim.loop.udesmc_sampled`).
    n_joints, n_dof, n_param : int
        K, N and the length of the parameter vector.
    **primitives
        ``step_plants``, ``python_hook``, ``hook_output``, ``hook_advance``, ``MAX_PLANTS`` (the law,
        ``nearbyint`` and :func:`udesmc.control.allocation.python_globals` are this backend's own).

    Returns
    -------
    function
        The same code with its own globals.
    """
    g = dict(vars(_loop))
    g.update(python_globals(n_joints))
    g.update(NDOF=int(n_dof), NPARAM=int(n_param), MAX_PLANTS=MAX_PLANTS, law=_law,
             nearbyint=lambda v: float(round(v)), python_hook=_never)
    g.update(primitives)
    for f, _ in _loop.FUNCTIONS:
        g[f.__name__] = types.FunctionType(f.__code__, g, f.__name__)
    return g[fn.__name__]


def _flat(a):
    """A flat memoryview of a C-contiguous array (None stays None)."""
    if a is None:
        return None
    a = np.asarray(a)
    if not a.flags.c_contiguous:
        raise ValueError("the loop's arrays must be C-contiguous")
    return memoryview(a.reshape(-1))


class PythonLoop:
    """The sampled loop of :mod:`udesmc.sim.loop` in Python on plants stepped by one stepper.

    Parameters
    ----------
    loop : udesmc.sim.compiled.SampledLoop
        The arrays, named as the definition's arguments; ``loop.x`` must be ``stepper.x``.
    stepper : udesmc.model.numeric.Stepper or compatible
        Advances ``.x`` (B, 2N) in place with ``.Q`` (B, N) held (:meth:`udesmc.model.SpaceRobot.stepper`).
    n_dof : int
        N.
    controllers : sequence
        The B controllers; the members listed in `python` are called through their own ``output``
        and ``advance`` (``rate_hat``, ``d_hat`` read after ``output``).
    python : collection of int
        Indices of the controllers written in Python (not library controllers).
    """

    def __init__(self, loop, stepper, n_dof: int, controllers=(), python=()):
        self.loop, self.stepper = loop, stepper
        B, K = loop.tau_cmd.shape[0], loop.tau_cmd.shape[2]
        N = int(n_dof)
        if loop.x is not stepper.x:
            raise ValueError("the loop's x must be the stepper's state")
        py = set(int(j) for j in python)
        ctrls = list(controllers)
        act = loop.active
        used = loop.tau_sat if loop.use_sat else loop.tau_cmd
        ref, ref_of = loop.ref, loop.ref_of
        jqd = slice(2 * N - K, 2 * N)

        def step_plants(B_, active, p, x, Q, Ts, nsub, amp, wn):
            Qs = stepper.Q
            Qs[...] = np.asarray(Q[:B * N]).reshape(B, N)
            Qs[act == 0] = 0.0
            stepper()
            return 0

        def hook_output(b, k, th, x, tc, rate_hat, d_hat):
            c = ctrls[b]
            theta = np.array(th[b * K:(b + 1) * K])
            rate = stepper.x[b, jqd] if getattr(c, "uses_true_rate", False) else None
            r = ref[ref_of[b], k]
            tc[:K] = np.asarray(c.output(theta, r[:K], r[K:2 * K], r[2 * K:], true_rate=rate), dtype=float).tolist()
            loop.rate_hat[b, k] = c.rate_hat
            loop.d_hat[b, k] = c.d_hat

        def hook_advance(b, k, th, tau):
            ctrls[b].advance(np.array(th[b * K:(b + 1) * K]), used[b, k].copy())

        self._fn = bind(_loop.udesmc_sampled, K, N, step_plants=step_plants, python_hook=lambda b: b in py, MAX_PLANTS=max(B, 1),
                        hook_output=hook_output, hook_advance=hook_advance)
        self._views = {k: (v if v is None or np.isscalar(v) else _flat(v)) for k, v in loop.arguments().items()}
        self._views.update(use_sat=int(bool(loop.use_sat)), Ts=float(loop.Ts), nsub=int(loop.nsub))

    def run(self, k0: int) -> int:
        """Run from sample k0.

        Parameters
        ----------
        k0 : int

        Returns
        -------
        int
            n when done; k < n if an active plant's state at sample k is non-finite or beyond the
            bounds (X[k] recorded, nothing of sample k done).
        """
        return self._fn(k0=k0, **self._views)
