"""Symbolic model of a planar multi-arm free-floating manipulator (sympy), Eq. (1)-(6).

The derivation keeps every physical parameter symbolic, so one derivation (and
one generated kernel) serves every robot with the same number of arms and
links per arm: the nominal model and the +20 % true plant share it.

Coordinates (Eq. 6): ``q = (x0, y0, th0, th_1^(1), ..., th_{N_1}^(1), th_1^(2), ...)``,
the base CoM position in the inertial frame, the base attitude, then the
relative joint angles. Link k of arm m has the absolute angle
``th0 + mount_angle^(m) + sum_{j<=k} th_j^(m)``.

No ``simplify``/``trigsimp`` is called: they take tens of seconds on the 9 x 9
mass matrix and can grow it; common subexpressions are removed at code
generation instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

__all__ = ["SymbolicModel", "derive", "parameter_symbols"]


def parameter_symbols(structure: tuple[int, ...]) -> list[sp.Symbol]:
    """Parameter symbols in the order of :meth:`udesmc.config.RobotParams.vector`.

    Parameters
    ----------
    structure : tuple of int
        Number of links of each arm.

    Returns
    -------
    list of sympy.Symbol
        ``m_0, I_0`` (base mass kg, inertia kg m^2), then per arm a ``mx_a, my_a, alpha_a``
        (mount position m, mount angle rad) and per link k ``m_a_k, l_a_k, c_a_k, I_a_k``
        (mass kg, length m, CoM distance m, inertia kg m^2).

    Examples
    --------
    >>> from udesmc.model.symbolic import parameter_symbols
    >>> [str(p) for p in parameter_symbols((1,))]
    ['m_0', 'I_0', 'mx_1', 'my_1', 'alpha_1', 'm_1_1', 'l_1_1', 'c_1_1', 'I_1_1']
    """
    syms = [sp.Symbol("m_0", positive=True), sp.Symbol("I_0", positive=True)]
    for a, n_links in enumerate(structure, start=1):
        syms += [sp.Symbol(f"mx_{a}", real=True), sp.Symbol(f"my_{a}", real=True), sp.Symbol(f"alpha_{a}", real=True)]
        for k in range(1, n_links + 1):
            syms += [sp.Symbol(f"m_{a}_{k}", positive=True), sp.Symbol(f"l_{a}_{k}", positive=True),
                     sp.Symbol(f"c_{a}_{k}", nonnegative=True), sp.Symbol(f"I_{a}_{k}", positive=True)]
    return syms


@dataclass(frozen=True)
class Body:
    """One rigid body: mass and inertia symbols, CoM position (2,) and absolute angle, as functions of q."""

    mass: sp.Expr
    inertia: sp.Expr
    position: sp.Matrix
    angle: sp.Expr


@dataclass
class SymbolicModel:
    """The sympy matrices of the model.

    Attributes
    ----------
    structure : tuple of int
        Number of links of each arm.
    q, qd : sympy Matrix (N, 1)
        Generalised coordinates and speeds.
    params : list of Symbol
        Physical parameters (order of ``RobotParams.vector()``).
    bodies : list of Body
        The base first, then the links arm by arm.
    kinetic_energy : Expr
        T(q, qd) (the potential energy is zero in orbit).
    mass_matrix : Matrix (N, N)
        H(q), Eq. (2): sum over bodies of ``m J_v^T J_v + I J_w^T J_w``.
    bias : Matrix (N, 1)
        c(q, qd) = C1 qd + C2, Eq. (3)-(4), so that ``H qdd + c = Q`` (Eq. 1, 5).
    momentum : Matrix (3, 1)
        Total linear momentum (px, py) (kg m/s) and angular momentum about the inertial
        origin (kg m^2/s).
    """

    structure: tuple[int, ...]
    q: sp.Matrix
    qd: sp.Matrix
    params: list
    bodies: list
    kinetic_energy: sp.Expr
    mass_matrix: sp.Matrix
    bias: sp.Matrix
    momentum: sp.Matrix

    @property
    def n_dof(self) -> int:
        """N = 3 + K generalised coordinates (Eq. 6)."""
        return 3 + sum(self.structure)


def _bodies(structure, q, params) -> list[Body]:
    it = iter(params)
    m0, I0 = next(it), next(it)
    x0, y0, th0 = q[0], q[1], q[2]
    bodies = [Body(m0, I0, sp.Matrix([x0, y0]), th0)]
    idx = 3
    for n_links in structure:
        mx, my, alpha = next(it), next(it), next(it)
        joint = sp.Matrix([x0 + mx * sp.cos(th0) - my * sp.sin(th0),
                           y0 + mx * sp.sin(th0) + my * sp.cos(th0)])
        phi = th0 + alpha
        for _ in range(n_links):
            m, l, c, inertia = next(it), next(it), next(it), next(it)
            phi = phi + q[idx]
            idx += 1
            u = sp.Matrix([sp.cos(phi), sp.sin(phi)])
            bodies.append(Body(m, inertia, joint + c * u, phi))
            joint = joint + l * u
    return bodies


def derive(structure: tuple[int, ...]) -> SymbolicModel:
    """Derive the model of a robot with ``structure[m]`` links on arm m (Lagrange, Eq. 1-6).

    The kinetic energy is ``T = sum_b (m_b |v_b|^2 + I_b w_b^2) / 2`` with
    ``v_b = J_b qd`` and ``w_b = S_b qd``. Lagrange's equations give
    ``H qdd + c = Q`` with ``H = d^2 T / d qd^2 = sum_b (m_b J_b^T J_b + I_b S_b^T S_b)``
    (Eq. 2) and ``c = dH/dt qd - dT/dq``; for rigid bodies this equals
    ``sum_b m_b J_b^T (dJ_b/dt qd)`` (Eq. 3-4), since every body angle is
    linear in q (S_b is constant) and the planar gyroscopic term vanishes.

    Parameters
    ----------
    structure : tuple of int
        Number of links of each arm (at least one arm, each with at least one link).

    Returns
    -------
    SymbolicModel
        H (Eq. 2), c (Eq. 3-4), T and the momentum, in the symbols of :func:`parameter_symbols`.

    Raises
    ------
    ValueError
        If `structure` is empty or an arm has no link.

    Examples
    --------
    >>> from udesmc.model.symbolic import derive
    >>> m = derive((2,))
    >>> m.mass_matrix.shape, m.bias.shape
    ((5, 5), (5, 1))
    """
    structure = tuple(int(n) for n in structure)
    if not structure or any(n < 1 for n in structure):
        raise ValueError(f"structure must list at least one arm with >= 1 link, got {structure!r}")
    n = 3 + sum(structure)
    q = sp.Matrix(sp.symbols(f"q0:{n}", real=True))
    qd = sp.Matrix(sp.symbols(f"qd0:{n}", real=True))
    params = parameter_symbols(structure)
    bodies = _bodies(structure, q, params)

    H = sp.zeros(n, n)
    c = sp.zeros(n, 1)
    T = sp.Integer(0)
    p_lin = sp.zeros(2, 1)
    L_ang = sp.Integer(0)
    for b in bodies:
        J = b.position.jacobian(q)
        S = sp.Matrix([[sp.diff(b.angle, qi) for qi in q]])
        v = J * qd
        w = (S * qd)[0]
        H += b.mass * (J.T * J) + b.inertia * (S.T * S)
        acc_bias = v.jacobian(q) * qd  # dJ/dt qd
        c += b.mass * (J.T * acc_bias)
        T += (b.mass * (v.T * v)[0] + b.inertia * w**2) / 2
        p_lin += b.mass * v
        L_ang += b.mass * (b.position[0] * v[1] - b.position[1] * v[0]) + b.inertia * w
    return SymbolicModel(structure=structure, q=q, qd=qd, params=params, bodies=bodies, kinetic_energy=T,
                         mass_matrix=H, bias=c, momentum=sp.Matrix([p_lin[0], p_lin[1], L_ang]))
