"""The blocks of the paper's Figure 2 as ``control.NonlinearIOSystem`` objects with named signals.

Each block is built from the definition the simulation engine runs, never from a copy
of its equations:

* :func:`plant_block` - the robot's compiled forward dynamics (``SpaceRobot.accelerator``,
  Eq. 1-6, with the term of Eq. 40 when the scenario has it); any object with the
  ``accelerator`` interface (the decoupled model of :mod:`udesmc.sim.decoupled`) works.
* :func:`actuator_block` - saturation ``|tau| <= limit`` and the load torque, as in
  :func:`udesmc.sim.engine.run`.
* :func:`law_block` - :func:`udesmc.control.smc.feedback_law` (Eq. 22 with a PD part, the
  one definition of the three laws) with the controller's own ``law_gains()``.
* :func:`torque_block` - Eq. (11), tau = M (v + u_d), u_d = -d_hat, M the controller's
  ``torque_matrix()``.
* :func:`observer_block`, :func:`ude_block` - Eq. (29) and Eq. (14)-(18) from
  :func:`udesmc.control.observer.observer_matrices` and :func:`udesmc.control.ude.ude_matrices`;
  :func:`estimator_block` - the two as ONE linear system per joint from the estimator's own
  matrices (continuous, or discrete at T_s from :meth:`udesmc.control.Estimator.discretise`).
* :func:`reference_block` - the scenario's references (:func:`udesmc.sim.engine.scalar_reference`).

Signals are named so that :func:`control.interconnect` joins them by name (implicit
interconnection): the plant's outputs are the coordinates of q and qd (``x0``, ``y0``,
``th0``, ``theta[i]``, then ``x0_dot`` ... ``theta_dot[i]``), the joint torques it takes are
``tau[i]`` and the base wrench ``wrench[0..2]`` (fx N, fy N, n0 N m); joint indices are 0-based.
"""

from __future__ import annotations

import numpy as np

from ..control.estimator import estimator_matrices
from ..control.observer import observer_matrices
from ..control.smc import feedback_law
from ..control.ude import ude_matrices
from ..errors import ConfigError

__all__ = ["vector", "coordinate_names", "plant_block", "actuator_block", "law_block", "torque_block",
           "observer_block", "ude_block", "estimator_block", "reference_block", "LAW_PARAMS"]

#: parameter names of :func:`law_block` (those of :func:`udesmc.control.smc.feedback_law`)
LAW_PARAMS = ("kp", "kv", "lam", "D", "eta0")


def _memo(fn):
    """`fn(t, x, u, params)` remembered for the last (t, x, u, params): python-control's
    ``InterconnectedSystem`` evaluates every static block once per pass of its fixed-point
    iteration (as many passes as the loop's static chain is deep) with mostly unchanged
    inputs. The result is the same; only repeated evaluations are skipped."""
    last = [None, None, None, None, None]

    def wrapped(t, x, u, params):
        if (t == last[0] and params is last[3] and np.array_equal(u, last[2])
                and np.array_equal(x, last[1])):
            return last[4]
        y = fn(t, x, u, params)
        last[:] = [t, np.array(x, copy=True), np.array(u, copy=True), params, y]
        return y

    return wrapped


def vector(name: str, n: int) -> list[str]:
    """Signal labels ``name[0]`` to ``name[n-1]`` (python-control's vector-signal convention).

    Parameters
    ----------
    name : str
        The signal's base name.
    n : int
        Its length.

    Returns
    -------
    list of str
    """
    return [f"{name}[{i}]" for i in range(n)]


def coordinate_names(n_dof: int, n_joints: int) -> tuple[list[str], list[str]]:
    """Labels of q and qd: base coordinates (``x0``, ``y0``, ``th0``) then ``theta[i]``; rates with ``_dot``.

    Parameters
    ----------
    n_dof : int
        N, the generalized coordinates.
    n_joints : int
        K, the joints (N - K base coordinates come first).

    Returns
    -------
    q, qd : list of str
        N labels each.
    """
    base = ["x0", "y0"][:n_dof - n_joints - 1] + ["th0"]
    q = base + vector("theta", n_joints)
    qd = [f"{b}_dot" for b in base] + vector("theta_dot", n_joints)
    return q, qd


def plant_block(robot, perturbation=None, name: str = "plant"):
    """The free-floating robot, states x = (q, qd), Eq. (1)-(6), as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    robot : SpaceRobot or DecoupledPlant
        Anything with ``n_dof``, ``n_joints`` and ``accelerator(perturbation)`` (the
        compiled ``H qdd = Q - c`` solve of :meth:`udesmc.model.SpaceRobot.accelerator`).
    perturbation : tuple or None
        ``(amplitude (K,) rad/s^2, wavenumber 1/rad)`` of Eq. (40), as ``ScenarioSetup.perturbation``.
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``tau[i]`` (N m) and ``wrench[0..2]`` (fx, fy N; n0 N m), outputs and states the
        coordinates of q (m, rad) and qd (m/s, rad/s), see :func:`coordinate_names`.
    """
    import control as ct

    N, K = robot.n_dof, robot.n_joints
    accel = robot.accelerator(perturbation)
    nb = N - K
    Q = np.zeros(N)

    def update(t, x, u, params):
        Q[:nb] = u[K:]
        Q[nb:] = u[:K]
        return np.concatenate([x[N:], accel(x, Q)])

    def output(t, x, u, params):
        return x

    q, qd = coordinate_names(N, K)
    return ct.nlsys(update, output, inputs=vector("tau", K) + vector("wrench", nb), outputs=q + qd,
                    states=q + qd, name=name)


def actuator_block(n_joints: int, saturation: float, load_torque, name: str = "actuator"):
    """The actuator of the scenario: tau_sat = clip(tau_cmd, -limit, limit), tau = tau_sat + load (N m).

    Parameters
    ----------
    n_joints : int
        K.
    saturation : float
        Torque limit (N m), the block's default parameter ``saturation``.
    load_torque : float or array_like (K,)
        Load added after the clip (N m), the default parameter ``load_torque``.
    name : str
        The block's name in the interconnection (its signals are prefixed with it).

    Returns
    -------
    control.NonlinearIOSystem
        Static; inputs ``tau_cmd[i]``, outputs ``tau_sat[i]`` then ``tau[i]``.
    """
    import control as ct

    K = int(n_joints)
    load = np.broadcast_to(np.asarray(load_torque, dtype=float), (K,)).copy()

    def output(t, x, u, params):
        lim = params["saturation"]
        sat = np.minimum(np.maximum(u, -lim), lim)
        return np.concatenate([sat, sat + params["load_torque"]])

    return ct.nlsys(None, _memo(output), inputs=vector("tau_cmd", K), outputs=vector("tau_sat", K) + vector("tau", K),
                    params={"saturation": float(saturation), "load_torque": load}, name=name)


def _check_block_controller(controller):
    if getattr(controller, "torque_limit", None) is not None:
        raise ConfigError("", "design", getattr(controller, "name", controller),
                          "torque allocation (torque_limit) has no block; use a controller without it")
    if not hasattr(controller, "law_gains"):
        raise ConfigError("", "design", controller, "must be a controller of udesmc.control")


def law_block(controller, rate: str = "x_hat2", name: str = "law"):
    """The feedback law v (rad/s^2) and surface s (rad/s) of a controller, Eq. (22) with a PD part.

    Calls :func:`udesmc.control.smc.feedback_law` with the controller's ``law_gains()``
    (kp, kv, lam, D, eta0), which are the block's parameters: e.g.
    ``control.linearize(sys, x0, u0, params={"D": zeros})`` drops the discontinuous D sgn(s).

    Parameters
    ----------
    controller : Controller
    rate : str
        Name of the rate signal the law takes: ``"x_hat2"`` (the observer's, Eq. 30) or
        ``"theta_dot"`` (the true joint rate of the SMC baseline).
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Static; inputs ``theta[i]``, ``<rate>[i]``, ``ref_pos[i]``, ``ref_vel[i]``, ``ref_acc[i]``;
        outputs ``v[i]``, ``s[i]``.
    """
    import control as ct

    _check_block_controller(controller)
    K = controller.n_joints
    gains = {k: np.asarray(g, dtype=float).copy() for k, g in zip(LAW_PARAMS, controller.law_gains())}

    def output(t, x, u, params):
        v, s = feedback_law(u[:K], u[K:2 * K], u[2 * K:3 * K], u[3 * K:4 * K], u[4 * K:],
                            *(params[k] for k in LAW_PARAMS))
        return np.concatenate([v, s])

    ins = (vector("theta", K) + vector(rate, K) + vector("ref_pos", K) + vector("ref_vel", K)
           + vector("ref_acc", K))
    return ct.nlsys(None, _memo(output), inputs=ins, outputs=vector("v", K) + vector("s", K), params=gains, name=name)


def torque_block(controller, name: str = "torque"):
    """Eq. (11): tau_cmd = M (v + u_d) with u_d = -d_hat (N m); M = ``controller.torque_matrix()``.

    Parameters
    ----------
    controller : udesmc.control.Controller
        The controller (its torque matrix M and whether it has a UDE).
    name : str
        The block's name in the interconnection (its signals are prefixed with it).

    Returns
    -------
    control.StateSpace
        Static; inputs ``v[i]`` (rad/s^2, and ``d_hat[i]`` when the controller has a UDE),
        outputs ``tau_cmd[i]`` (N m).

    Raises
    ------
    udesmc.errors.ConfigError
        If `controller` is not a controller of :mod:`udesmc.control`, or allocates torque
        under a limit (that has no block).
    """
    import control as ct

    _check_block_controller(controller)
    K = controller.n_joints
    M = np.asarray(controller.torque_matrix(), dtype=float)
    has_ude = controller.estimator is not None
    D = np.hstack([M, -M]) if has_ude else M
    ins = vector("v", K) + (vector("d_hat", K) if has_ude else [])
    return ct.ss(np.zeros((0, 0)), np.zeros((0, len(ins))), np.zeros((K, 0)), D, inputs=ins,
                 outputs=vector("tau_cmd", K), name=name)


def _stack_joints(parts, inputs, outputs, states, input_map=None):
    """One block of K joints from per-joint (A, B, C, D): signals grouped by kind, joint j at kind * K + j.

    `input_map` (K, K), optional, multiplies the LAST input kind (the torque) before it enters:
    with a coupled nominal model the estimator takes a = B0^T tau with unit gains.
    """
    K = len(parts)
    ns, ni, no = (len(x) for x in (states, inputs, outputs))
    A = np.zeros((ns * K, ns * K))
    B = np.zeros((ns * K, ni * K))
    C = np.zeros((no * K, ns * K))
    D = np.zeros((no * K, ni * K))
    for j, (a, b, c, d) in enumerate(parts):
        si, ii, oi = (np.arange(n) * K + j for n in (ns, ni, no))
        A[np.ix_(si, si)] = a
        B[np.ix_(si, ii)] = b
        C[np.ix_(oi, si)] = c
        D[np.ix_(oi, ii)] = d
    if input_map is not None:
        last = slice((ni - 1) * K, ni * K)
        B[:, last] = B[:, last] @ input_map
        D[:, last] = D[:, last] @ input_map
    labels = lambda kinds: [f"{k}[{j}]" for k in kinds for j in range(K)]  # noqa: E731
    return A, B, C, D, labels(inputs), labels(outputs), labels(states)


def _estimator_torque_map(controller):
    """B0^T (K, K) when the estimator takes a = B0^T tau (coupled nominal model), else None."""
    B0 = getattr(controller, "input_matrix", None)
    return None if B0 is None else np.asarray(B0, dtype=float).T


def _estimator_of(controller):
    _check_block_controller(controller)
    est = controller.estimator
    if est is None:
        raise ConfigError("", "design", controller.name, "has no observer or UDE (it uses the true rates)")
    return est


def observer_block(controller, torque: str = "tau_sat", name: str = "observer"):
    """The robust velocity observer of K joints, Eq. (29), from :func:`~udesmc.control.observer.observer_matrices`.

    Parameters
    ----------
    controller : Controller
        With an estimator (PDUDE, SMCUDE); its b and observer gain are used.
    torque : str
        Name of the torque signal it takes (``"tau_sat"``, the applied one, or ``"tau_cmd"``).
    name : str

    Returns
    -------
    control.StateSpace
        Inputs ``theta[i]`` (rad), ``d_hat[i]`` (rad/s^2), ``<torque>[i]`` (N m); states and
        outputs ``x_hat1[i]`` (rad), ``x_hat2[i]`` (rad/s).
    """
    import control as ct

    est = _estimator_of(controller)
    parts = []
    for j in range(est.n_joints):
        a, b, c = observer_matrices(est.b[j], est.observer_gain[j])     # inputs theta, tau, d_hat
        parts.append((a, b[:, [0, 2, 1]], c, np.zeros((2, 3))))
    A, B, C, D, ins, outs, sts = _stack_joints(parts, ("theta", "d_hat", torque), ("x_hat1", "x_hat2"),
                                               ("x_hat1", "x_hat2"), _estimator_torque_map(controller))
    return ct.ss(A, B, C, D, inputs=ins, outputs=outs, states=sts, name=name)


def ude_block(controller, torque: str = "tau_sat", name: str = "ude"):
    """The UDE of K joints fed by the observer's rate, Eq. (14)-(18), from :func:`~udesmc.control.ude.ude_matrices`.

    Parameters
    ----------
    controller : udesmc.control.Controller
        A controller with a UDE (its estimator's b and t_f).
    torque : str
        The signal the UDE takes as its torque: ``"tau_sat"`` (saturated) or ``"tau_cmd"``.
    name : str
        The block's name in the interconnection (its signals are prefixed with it).

    Returns
    -------
    control.StateSpace
        Inputs ``x_hat2[i]`` (rad/s) and ``<torque>[i]`` (N m); state ``z[i]`` (rad/s); output
        ``d_hat[i]`` (rad/s^2).
    """
    import control as ct

    est = _estimator_of(controller)
    parts = [ude_matrices(est.b[j], est.tf[j]) for j in range(est.n_joints)]
    A, B, C, D, ins, outs, sts = _stack_joints(parts, ("x_hat2", torque), ("d_hat",), ("z",),
                                               _estimator_torque_map(controller))
    return ct.ss(A, B, C, D, inputs=ins, outputs=outs, states=sts, name=name)


def estimator_block(controller, sample_time: float | None = None, torque: str = "tau_sat", name: str = "estimator"):
    """The observer + UDE of K joints as ONE linear system, the estimator's own matrices.

    Continuous: :func:`udesmc.control.estimator.estimator_matrices` per joint. With
    `sample_time` (s): the discrete system the sampled loop runs,
    :meth:`udesmc.control.Estimator.discretise` with the controller's hold. With zero-order
    hold the state is the estimator's, x_{k+1} = Ad x_k + Bd [theta_k, tau_k]. With
    first-order hold (a current estimator: the update to k + 1 is completed with G1 theta_{k+1})
    the state is w_k = x_k - G1 theta_k, which gives the proper system
    w_{k+1} = Ad w_k + (Ad G1 + G0) theta_k + Bd_tau tau_k, outputs C (w_k + G1 theta_k)
    (so the estimator's initial x_0 is w_0 = x_0 - G1 theta_0).

    Parameters
    ----------
    controller : Controller
        With an estimator.
    sample_time : float, optional
        T_s (s) for the discrete-time block (``dt`` = T_s).
    torque : str
        Name of the torque signal it takes.
    name : str

    Returns
    -------
    control.StateSpace
        Inputs ``theta[i]``, ``<torque>[i]``; states ``x_hat1[i]``, ``x_hat2[i]``, ``z[i]`` (FOH:
        ``w1[i]``, ``w2[i]``, ``w3[i]``); outputs ``x_hat1[i]``, ``x_hat2[i]``, ``d_hat[i]``.
    """
    import control as ct

    est = _estimator_of(controller)
    K = est.n_joints
    cont = [estimator_matrices(est.b[j], est.observer_gain[j], est.tf[j]) for j in range(K)]
    states = ("x_hat1", "x_hat2", "z")
    if sample_time is None:
        parts = cont
        dt = 0
    else:
        disc = est.discretise(sample_time, getattr(controller, "hold", "zoh"))
        dt = disc.sample_time
        parts = []
        for j in range(K):
            C, D = cont[j][2], cont[j][3]
            ad, bd = disc.Ad[j], disc.Bd[j]
            if disc.theta_next is None:
                parts.append((ad, bd, C, D))
            else:
                g1 = disc.theta_next[j][:, None]
                b = bd.copy()
                b[:, :1] = ad @ g1 + bd[:, :1]
                d = D.copy()
                d[:, :1] = d[:, :1] + C @ g1
                parts.append((ad, b, C, d))
        if disc.theta_next is not None:
            states = ("w1", "w2", "w3")
    A, B, C, D, ins, outs, sts = _stack_joints(parts, ("theta", torque), ("x_hat1", "x_hat2", "d_hat"), states,
                                               _estimator_torque_map(controller))
    return ct.ss(A, B, C, D, dt, inputs=ins, outputs=outs, states=sts, name=name)


def reference_block(spec, name: str = "reference"):
    """The scenario's joint references (pos rad, vel rad/s, acc rad/s^2) as a source block.

    :func:`udesmc.sim.engine.scalar_reference` of a :class:`udesmc.config.scenario.ReferenceSpec`.
    Parameter ``freeze_time`` (s, default None): when set, the block outputs the position at
    that instant with zero rate and acceleration at every t (a configuration along the
    reference held still, e.g. to linearise about it).

    Parameters
    ----------
    spec : udesmc.config.scenario.ReferenceSpec
        The references.
    name : str
        The block's name in the interconnection (its signals are prefixed with it).

    Returns
    -------
    control.NonlinearIOSystem
        No inputs; outputs ``ref_pos[i]``, ``ref_vel[i]``, ``ref_acc[i]``.
    """
    import control as ct

    from ..sim.engine import scalar_reference_rows

    rows = scalar_reference_rows(spec)
    K = len(spec.amplitude)

    def output(t, x, u, params):
        frozen = params.get("freeze_time")
        if frozen is None:
            return rows(t)
        out = rows(float(frozen))
        out[K:] = 0.0
        return out

    return ct.nlsys(None, _memo(output), inputs=0,
                    outputs=vector("ref_pos", K) + vector("ref_vel", K) + vector("ref_acc", K),
                    params={"freeze_time": None}, name=name)
