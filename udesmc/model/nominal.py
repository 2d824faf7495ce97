"""The nominal decoupled model, Eq. (9)-(10): H0 and the input gains b_ii.

The paper takes H0 = diag(H_11 ... H_nn), "the average of the diagonal
elements of H during the motion", with b_ii = 1/H0_ii (J_Q is the identity).
For a free-floating robot the joints actually see the generalised inertia
H* = H_jj - H_jb H_bb^-1 H_bj (the base recoils), so the alternative
``method="free_floating"`` averages diag(H*) instead.

Beyond the paper, ``method="coupled"`` keeps Eq. (9)'s H0 as a constant FULL matrix, the
average of H*(q) along the motion: the controllers then apply tau = H0 (u_d + v) and each
joint's estimator takes the commanded acceleration a = H0^-1 tau (unit input gain), so the
joints see the input matrix H*(q)^-1 H0, close to the identity, instead of H*(q)^-1 diag(1/b).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.scenario import ReferenceSpec
from ..errors import ConfigError
from ..util import ToDict
from . import dense

__all__ = ["NominalModel", "nominal_model", "joint_trajectory_configurations", "METHODS"]

METHODS = ("paper", "free_floating", "coupled")


@dataclass(frozen=True)
class NominalModel(ToDict):
    """H0 (kg m^2) and b = 1/H0 (1/(kg m^2)) per joint, Eq. (9)-(10), and how they were obtained.

    Attributes
    ----------
    method : {"paper", "free_floating", "coupled"}
        How H0 was averaged (see :func:`nominal_model`).
    H0 : ndarray, shape (K,)
        Diagonal of the nominal inertia (kg m^2).
    b : ndarray, shape (K,)
        Per-joint input gains b_ii (1/(kg m^2)), Eq. (10): 1 / H0 for the diagonal methods; for
        ``"coupled"`` diag(matrix^-1), the joint's nominal acceleration per unit torque with the
        others free, for display only.
    n_samples : int
        Number of configurations averaged over.
    matrix : ndarray, shape (K, K), or None
        The full nominal inertia H0 (kg m^2) for ``"coupled"``; None for the diagonal methods.
    """

    method: str
    H0: np.ndarray
    b: np.ndarray
    n_samples: int
    matrix: np.ndarray | None = None

    @property
    def H0_matrix(self) -> np.ndarray:
        """The nominal inertia H0 as a K x K matrix (kg m^2)."""
        return np.diag(self.H0) if self.matrix is None else self.matrix

    @property
    def is_coupled(self) -> bool:
        """True when H0 is a full matrix (off-diagonal terms present)."""
        return self.matrix is not None

    @property
    def controller_input(self) -> np.ndarray:
        """What the controllers take as b: the gains (K,), or the input matrix H0^-1 (K, K) when coupled."""
        return dense.inv(self.matrix) if self.matrix is not None else self.b


def joint_trajectory_configurations(robot, joint_angles) -> np.ndarray:
    """Full configurations (T, N) for joint angles (T, K), base at the origin with zero attitude.

    The joint block of H and H* does not depend on the base pose (x0, y0, th0)
    of a planar free-floating robot, so the base pose along the motion is not needed.

    Parameters
    ----------
    robot : SpaceRobot
        Gives the number of joints K.
    joint_angles : array_like, shape (K,) or (T, K)
        Joint angles (rad).

    Returns
    -------
    ndarray, shape (T, N)
        ``q = (0, 0, 0, theta_1, ..., theta_K)`` per row (m, m, rad, rad...).

    Raises
    ------
    ValueError
        If `joint_angles` does not have K columns.
    """
    th = np.atleast_2d(np.asarray(joint_angles, dtype=float))
    if th.shape[-1] != robot.n_joints:
        raise ValueError(f"joint angles must have {robot.n_joints} columns, got {th.shape}")
    return np.concatenate([np.zeros(th.shape[:-1] + (3,)), th], axis=-1)


def nominal_model(robot, reference, method: str = "paper", n_samples: int = 1201) -> NominalModel:
    """H0 and b along a joint trajectory, Eq. (9)-(10).

    Parameters
    ----------
    robot : SpaceRobot
        The nominal robot (what the controller knows).
    reference : ReferenceSpec or array_like (T, K)
        The joint trajectory to average along: a scenario's references (sampled
        at `n_samples` points over ``[0, stop_time]``) or joint angles (rad).
    method : {"paper", "free_floating", "coupled"}
        Average diag of the joint block of H (the paper), diag of H*, or the whole H*
        (a full H0, beyond the paper).
    n_samples : int
        Number of instants sampled over ``[0, stop_time]`` when `reference` is a ReferenceSpec
        (ignored for given joint angles).

    Returns
    -------
    NominalModel
        H0 (kg m^2) and b = 1/H0 (1/(kg m^2)) of Eq. (9)-(10).

    Raises
    ------
    ConfigError
        If `method` is not one of :data:`METHODS`.

    Examples
    --------
    >>> import udesmc
    >>> from udesmc.config import load_scenario
    >>> from udesmc.model.nominal import nominal_model
    >>> robot = udesmc.model.load()
    >>> nm = nominal_model(robot, load_scenario().reference)
    >>> nm.b.shape, bool(all(nm.b > 0))
    ((6,), True)
    """
    if method not in METHODS:
        raise ConfigError("", "method", method, f"must be one of {', '.join(METHODS)}")
    if isinstance(reference, ReferenceSpec):
        from ..config.reference import reference as evaluate
        t = np.linspace(0.0, reference.stop_time, n_samples)
        angles = evaluate(reference, t)[0]
    else:
        angles = np.asarray(reference, dtype=float)
    q = joint_trajectory_configurations(robot, angles)
    if method == "coupled":
        full = robot.generalized_inertia(q).mean(axis=0)
        full = 0.5 * (full + full.T)
        return NominalModel(method=method, H0=np.diag(full).copy(), b=np.diag(dense.inv(full)).copy(),
                            n_samples=q.shape[0], matrix=full)
    if method == "paper":
        diag = np.diagonal(robot.mass_matrix(q)[..., 3:, 3:], axis1=-2, axis2=-1)
    else:
        diag = np.diagonal(robot.generalized_inertia(q), axis1=-2, axis2=-1)
    H0 = diag.mean(axis=0)
    return NominalModel(method=method, H0=H0, b=1.0 / H0, n_samples=q.shape[0])
