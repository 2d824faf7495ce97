"""The Python backend of the closed loops: :mod:`udesmc.sim.loop` run as it stands.

:class:`PythonLoop` (the sampled loop) binds the definition's functions to one robot's dimensions and to the
primitives of this backend: the law is :func:`udesmc.control.smc.feedback_law` on Python floats,
the plants' derivative (:func:`plants_rhs`) the model's forward dynamics of all plants at once, each
with its own parameters and Eq. (40) term (as the compiled backend runs them: the definition's RK4,
:func:`udesmc.model.rk4.rk4`, around it), and the hooks call a controller written in Python (one that is
not a library controller: its own ``output`` and ``advance``). Arrays are read and written through flat
memoryviews of the numpy arrays, so the logs land where the compiled backend writes them.

:class:`PythonLibrary` (the continuous loops) binds their functions the same way, with the model
kernel's forward dynamics as the plant's derivative, behind the interface of the compiled library.
"""

from __future__ import annotations

import math
import types
from types import SimpleNamespace

import numpy as np

from ..control.allocation import python_globals
from ..control.smc import feedback_law
from . import compiled as _c
from . import loop as _loop

__all__ = ["PythonLoop", "PythonLibrary", "bind", "plants_rhs", "MAX_PLANTS"]

#: Plants per call of the loop (the compiled backend's fixed buffers; the same limit here).
MAX_PLANTS = _c.MAX_PLANTS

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
        ``plants_rhs`` (:func:`plants_rhs`), ``python_hook``, ``hook_output``, ``hook_advance``, ``hook_torque``,
        ``rhs_at``, ``MAX_PLANTS`` (the law,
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


def plants_rhs(robot, p, amp, wn):
    """The Python backend's ``plants_rhs`` (:func:`udesmc.sim.loop.plants_rhs_c`): B plants, each its own parameters.

    Plants that share a parameter vector and an Eq. (40) term are evaluated together in one call of the model's
    forward dynamics (either backend of the model); with the numpy model and several distinct plants, all of them
    in one evaluation of the generated module (:meth:`udesmc.model.numeric.Kernel.forward_dynamics_plants`). A
    stand-in plant without a parameter vector (``p`` of width 0) gives its own ``rhs``.

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot or a duck-typed plant
        A plant of the structure (``n_dof``; ``kernel`` for a SpaceRobot, ``rhs(x, Q, perturbation)`` otherwise).
    p : ndarray (B, P)
        Each plant's parameter vector (read once: the function keeps its grouping).
    amp : ndarray (B, K) or None
        Each plant's Eq. (40) amplitudes (rad/s^2).
    wn : ndarray (B,)
        Each plant's Eq. (40) wavenumber (1/rad).

    Returns
    -------
    callable
        ``f(B, active, p, y, Q, amp, wn, out) -> 0`` as the definition calls it (its array arguments flat
        sequences: y (B, 2N), Q (B, N), out (B, 2N) written): a stopped plant's derivative is 0, that of a plant
        whose mass matrix could not be solved not a number.
    """
    N = robot.n_dof
    S = 2 * N
    p = np.asarray(p, dtype=float)
    B = p.shape[0]
    amp = None if amp is None else np.asarray(amp, dtype=float)
    wn = np.asarray(wn, dtype=float).reshape(B)
    kernel = getattr(robot, "kernel", None)
    own = kernel is not None and p.shape[1] > 0 and p.shape[1] == kernel.n_params
    groups: dict = {}
    for b in range(B):
        key = (p[b].tobytes(), None if amp is None else amp[b].tobytes(), float(wn[b]))
        groups.setdefault(key, []).append(b)
    groups = [(np.array(ix), np.ascontiguousarray(p[ix[0]]), None if amp is None else amp[ix[0]].copy(),
               float(wn[ix[0]])) for ix in groups.values()]
    together = own and kernel.lib is None and len(groups) > 1

    def accel(Y, Qm, pg, ag, wg):
        if own:
            return kernel.forward_dynamics(pg, Y[:, :N], Y[:, N:], Qm, ag, wg)
        return robot.rhs(Y, Qm, perturbation=None if ag is None else (ag, wg))[:, N:]

    def f(B_, active, p_, y, Q, amp_, wn_, out):
        Y = np.array(y[:B * S], dtype=float).reshape(B, S)
        Qm = np.array(Q[:B * N], dtype=float).reshape(B, N)
        on = np.asarray(active[:B]) != 0
        F = np.zeros((B, S))
        if together:
            ix = np.flatnonzero(on)
            F[ix, :N] = Y[ix, N:]
            F[ix, N:] = kernel.forward_dynamics_plants(p[ix], Y[ix, :N], Y[ix, N:], Qm[ix],
                                                       None if amp is None else amp[ix], wn[ix])
        else:
            for idx, pg, ag, wg in groups:
                ix = idx[on[idx]]
                if not ix.size:
                    continue
                F[ix, :N] = Y[ix, N:]
                try:
                    F[ix, N:] = accel(Y[ix], Qm[ix], pg, ag, wg)
                except np.linalg.LinAlgError:       # find the plant(s) whose mass matrix failed
                    for b in ix:
                        try:
                            F[b, N:] = accel(Y[b:b + 1], Qm[b:b + 1], pg, ag, wg)[0]
                        except np.linalg.LinAlgError:
                            F[b] = np.nan
        out[:B * S] = F.reshape(-1).tolist()
        return 0

    return f


class PythonLoop:
    """The sampled loop of :mod:`udesmc.sim.loop` in Python on B plants, each with its own parameters.

    Parameters
    ----------
    loop : udesmc.sim.compiled.SampledLoop
        The arrays, named as the definition's arguments (``loop.p`` each plant's parameter vector, width 0
        for a stand-in plant without one).
    robot : udesmc.model.SpaceRobot or compatible
        A plant of the structure (:func:`plants_rhs`).
    n_dof : int
        N.
    controllers : sequence
        The B controllers; the members listed in `python` are called through their own ``output``
        and ``advance`` (``rate_hat``, ``d_hat`` read after ``output``).
    python : collection of int
        Indices of the controllers written in Python (not library controllers).
    """

    def __init__(self, loop, robot, n_dof: int, controllers=(), python=()):
        self.loop = loop
        B, K = loop.tau_cmd.shape[0], loop.tau_cmd.shape[2]
        N = int(n_dof)
        py = set(int(j) for j in python)
        ctrls = list(controllers)
        used = loop.tau_sat if loop.use_sat else loop.tau_cmd
        ref, ref_of = loop.ref, loop.ref_of
        jqd = slice(2 * N - K, 2 * N)
        wn = np.zeros(B) if loop.wn is None else loop.wn

        def hook_output(b, k, th, x, tc, rate_hat, d_hat):
            c = ctrls[b]
            theta = np.array(th[b * K:(b + 1) * K])
            rate = loop.x[b, jqd] if getattr(c, "uses_true_rate", False) else None
            r = ref[ref_of[b], k]
            tc[:K] = np.asarray(c.output(theta, r[:K], r[K:2 * K], r[2 * K:], true_rate=rate), dtype=float).tolist()
            loop.rate_hat[b, k] = c.rate_hat
            loop.d_hat[b, k] = c.d_hat

        def hook_advance(b, k, th, tau):
            ctrls[b].advance(np.array(th[b * K:(b + 1) * K]), used[b, k].copy())

        self._fn = bind(_loop.udesmc_sampled, K, N, plants_rhs=plants_rhs(robot, loop.p, loop.amp, wn),
                        python_hook=lambda b: b in py, MAX_PLANTS=max(B, 1), hook_output=hook_output,
                        hook_advance=hook_advance)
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


class PythonLibrary:
    """The closed loops of :mod:`udesmc.sim.loop` in Python, called as the compiled ones are.

    The same interface as :class:`udesmc.sim.compiled.ClosedLoopLibrary` (``fn``, ``arguments``,
    ``call``, the arguments checked against :data:`udesmc.sim.compiled.CLOSED_LOOP_FUNCTIONS`), so that
    :func:`udesmc.sim.compiled.closed_loop_rk4` and :class:`udesmc.sim.compiled.ClosedLoopField` run
    either backend. The plant's derivative is the plant's own forward dynamics
    (``robot.accelerator``, either backend of the model, or a stand-in plant's) with the Eq. (40)
    amplitude and wavenumber each call passes; the plant keeps its own parameters (the vector `p`
    of a call is checked, not read).

    Parameters
    ----------
    robot : udesmc.model.SpaceRobot or compatible
        The plant: ``n_dof``, ``n_joints``, ``accelerator(perturbation)``.
    controller : object, optional
        A controller without states written in Python (``output(theta, ref_pos, ref_vel, ref_acc,
        true_rate=...)``): the continuous loop takes its torque from it instead of the law (the
        gains and torque map passed are then not read).
    """

    def __init__(self, robot, controller=None):
        self._table = _c._BY_NAME
        N, K = robot.n_dof, robot.n_joints
        self.dims = {"N": N, "K": K, "P": _c.parameters(robot).size}
        accels = {}

        def rhs_at(p, x, xo, Q, amp, wn, xdot, xdo):
            key = (None if amp is None else bytes(amp), wn)
            f = accels.get(key)
            if f is None:
                f = accels[key] = robot.accelerator(None if amp is None else (np.array(amp), wn))
            xs = np.array(x[xo:xo + 2 * N], dtype=float)
            try:
                qdd = f(xs, np.array(Q, dtype=float))
            except np.linalg.LinAlgError:
                return 1
            out = np.concatenate([xs[N:], qdd])
            xdot[xdo:xdo + 2 * N] = out.tolist() if type(xdot) is list else out
            return 0

        def hook_torque(x, xo, r, ro, tc):
            y = np.array(x[xo:xo + 2 * N], dtype=float)
            rr = np.array(r[ro:ro + 3 * K], dtype=float)
            tau = controller.output(y[N - K:N], rr[:K], rr[K:2 * K], rr[2 * K:], true_rate=y[2 * N - K:])
            tc[:K] = np.asarray(tau, dtype=float).reshape(K).tolist()

        hooked = controller is not None
        prim = dict(rhs_at=rhs_at, hook_torque=hook_torque, python_hook=lambda b: hooked)
        self.fn = {name: bind(getattr(_loop, name), K, N, self.dims["P"], **prim)
                   for name in ("udesmc_cl_rhs", "udesmc_cl_rk4", "udesmc_cle_rhs", "udesmc_cle_rk4")}

    def arguments(self, name: str, **values) -> tuple:
        """The arguments of `name` in order, checked as the compiled call checks them, arrays as flat views.

        Parameters
        ----------
        name : str
            A continuous loop: ``"udesmc_cl_rhs"``, ``"udesmc_cl_rk4"``, ``"udesmc_cle_rhs"`` or ``"udesmc_cle_rk4"``.
        **values
            Every argument by its C name (:meth:`udesmc.sim.compiled.ClosedLoopLibrary.arguments`).

        Returns
        -------
        tuple
            Scalars as int/float, arrays as flat memoryviews (written in place), None for an absent one.

        Raises
        ------
        KeyError
            If `name` is not a loop of this backend.
        TypeError, ValueError
            As :meth:`udesmc.model.cabi.CFunction.arguments`.
        """
        if name not in self.fn:
            raise KeyError(name)
        spec = self._table[name]
        spec.arguments(self.dims, **values)                     # the same checks as the compiled call
        out = []
        for a in spec.args:
            v = values[a.name]
            out.append(_flat(v) if isinstance(v, np.ndarray) else v if v is None else
                       (int(v) if a.ctype == "long" else float(v)))
        return tuple(out)

    def call(self, name: str, **values) -> int:
        """Run `name` with its arguments by name (:meth:`arguments`), the output arrays written in place.

        Parameters
        ----------
        name : str
            A continuous loop (as for :meth:`arguments`).
        **values
            Every argument by its C name.

        Returns
        -------
        int
            The function's status (as the compiled one's).
        """
        return int(self.fn[name](*self.arguments(name, **values)))
