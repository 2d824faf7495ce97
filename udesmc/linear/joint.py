"""Per-joint linear models, Eq. (26)-(28) and (31), as data and as python-control objects.

:class:`LoopParameters` holds, per joint, what the linear analysis needs and
reads it from the controller blocks of :mod:`udesmc.control` (the estimator's
observer gain and t_f, the controller's linear feedback), so that what is
analysed is what the simulation runs. The linear feedback is

    v_lin = ref_acc - kv (rate_hat - ref_vel) - kp (theta - ref_pos),

with (kp, kv) = (0, lam) for the SMC of Eq. (30) as printed (K = [0, lam / b],
Eq. 31), (eta0 lam, lam + eta0) with the switching term linearised about s = 0,
and (kp, kd) for PD + UDE.

python-control is imported only by the functions that return its objects.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..control import SMCUDE, PDUDE, Controller
from ..control.observer import plant_matrices
from ..errors import DesignError
from ..util import ToDict

__all__ = ["LoopParameters", "plant_system", "controller_system", "equivalent_ude"]


@dataclass(frozen=True)
class LoopParameters(ToDict):
    """Linear-loop parameters of K joints (arrays of shape (K,)).

    Attributes
    ----------
    b : ndarray (K,)
        Nominal input gain b_ii = 1 / H0_ii (1/(kg m^2)), Eq. (9)-(10).
    kp : ndarray (K,)
        Linear feedback on the angle error (1/s^2): 0 for the SMC as printed, eta0 lam with the
        switching term linearised, kp for PD + UDE.
    kv : ndarray (K,)
        Linear feedback on the rate error (1/s): lam (SMC), lam + eta0 (linearised), kd (PD + UDE).
    beta1, beta2 : ndarray (K,)
        Observer gain L = [beta1, beta2] of Eq. (29) (1/s, 1/s^2).
    tf : ndarray (K,)
        UDE filter time constant t_f (s), Eq. (15).
    lam, eta0, D : ndarray (K,)
        SMC slope (1/s), reaching gain (rad/s^2) and bound (rad/s^2) of Eq. (20)-(25);
        lam = kv and eta0 = D = 0 for PD + UDE.
    law : str
        ``"smc-ude"`` or ``"pd-ude"``.
    linearised : bool
        Whether (kp, kv) include the switching term eta0 s linearised about s = 0.
    """

    b: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    beta1: np.ndarray
    beta2: np.ndarray
    tf: np.ndarray
    lam: np.ndarray
    eta0: np.ndarray
    D: np.ndarray
    law: str = "smc-ude"
    linearised: bool = False

    @classmethod
    def from_controller(cls, ctrl: Controller, linearise_switching: bool = False) -> "LoopParameters":
        """Read a controller with a UDE (SMCUDE or PDUDE) of :mod:`udesmc.control`.

        Parameters
        ----------
        ctrl : udesmc.control.Controller
            A controller with an estimator (UDE and observer); its own linear feedback, observer
            gain and t_f are read, so the analysis sees what the simulation runs.
        linearise_switching : bool
            Linearise the switching term eta0 (1 - exp(-|s|)) sgn(s) of Eq. (25) about s = 0
            (it adds eta0 s to the feedback; the SMC as printed has none).

        Returns
        -------
        LoopParameters

        Raises
        ------
        udesmc.errors.DesignError
            If `ctrl` has no estimator (the SMC baseline): Eq. (37)-(38) needs a UDE.
        """
        if ctrl.estimator is None:
            raise DesignError(f"{ctrl.name}: the linear error system of Eq. (37)-(38) needs a controller with a UDE")
        kp, kv = ctrl.linear_feedback(linearise_switching)
        est = ctrl.estimator
        zeros = np.zeros(ctrl.n_joints)
        is_smc = isinstance(ctrl, SMCUDE)
        return cls(b=ctrl.b.copy(), kp=np.asarray(kp, float), kv=np.asarray(kv, float),
                   beta1=est.observer_gain[:, 0].copy(), beta2=est.observer_gain[:, 1].copy(), tf=est.tf.copy(),
                   lam=ctrl.lam.copy() if is_smc else np.asarray(kv, float).copy(),
                   eta0=ctrl.eta0.copy() if is_smc else zeros, D=ctrl.D.copy() if is_smc else zeros,
                   law=ctrl.name, linearised=bool(linearise_switching and is_smc))

    @classmethod
    def from_gains(cls, gains, b, linearise_switching: bool = False) -> "LoopParameters":
        """From :class:`udesmc.config.SMCUDEGains` or :class:`udesmc.config.PDUDEGains` and b (K,).

        Parameters
        ----------
        gains : udesmc.config.SMCUDEGains or udesmc.config.PDUDEGains
            The gains of one controller with a UDE.
        b : array_like (K,)
            Nominal input gain per joint (1/(kg m^2)).
        linearise_switching : bool
            As for :meth:`from_controller`.

        Returns
        -------
        LoopParameters
            Those of the continuous-time controller built from the gains.

        Examples
        --------
        >>> import numpy as np
        >>> from udesmc.config import load_gains
        >>> from udesmc.linear import LoopParameters
        >>> p = LoopParameters.from_gains(load_gains().smc_ude, np.ones(6))
        >>> [float(x[2]) for x in (p.beta1, p.beta2, p.kv, p.kp)]
        [75.0, 1100.0, 6.5, 0.0]
        """
        if hasattr(gains, "lam"):
            ctrl = SMCUDE.from_gains(gains, b, None)
        else:
            ctrl = PDUDE.from_gains(gains, b, None)
        return cls.from_controller(ctrl, linearise_switching)

    @property
    def n_joints(self) -> int:
        return int(self.b.shape[0])

    def joint(self, j: int) -> "LoopParameters":
        """The parameters of joint `j` (0-based) alone (arrays of shape (1,)).

        Parameters
        ----------
        j : int
            Joint index, 0-based.

        Returns
        -------
        LoopParameters

        Raises
        ------
        udesmc.errors.DesignError
            If `j` is not a joint.
        """
        if not 0 <= j < self.n_joints:
            raise DesignError(f"joint {j + 1} does not exist (there are {self.n_joints})")
        pick = {f: getattr(self, f)[j:j + 1].copy() for f in ("b", "kp", "kv", "beta1", "beta2", "tf", "lam",
                                                              "eta0", "D")}
        return replace(self, **pick)

    def controller_gain(self) -> np.ndarray:
        """The state feedback gain K = [kp / b, kv / b] per joint, Eq. (31) (K = [0, lam / b] as printed).

        Returns
        -------
        ndarray (K, 2)
            Per joint (kg m^2 / s^2, kg m^2 / s), i.e. N m per rad and per rad/s.
        """
        return np.stack([self.kp / self.b, self.kv / self.b], axis=1)

    def observer_gain(self) -> np.ndarray:
        """The observer gain L = [beta1, beta2] per joint, Eq. (29).

        Returns
        -------
        ndarray (K, 2)
            beta1 (1/s), beta2 (1/s^2).
        """
        return np.stack([self.beta1, self.beta2], axis=1)


def plant_system(b: float, name: str = "plant"):
    """The decoupled joint of Eq. (26)-(28) as ``control.StateSpace``: inputs (tau, d), outputs (theta, theta_dot).

    Parameters
    ----------
    b : float
        Input gain of the plant (1/(kg m^2)); the true one when studying a mismatch.
    name : str
        The system's name in python-control interconnections.

    Returns
    -------
    control.StateSpace
        States and outputs (theta (rad), theta_dot (rad/s)); inputs tau (N m) and d (rad/s^2).
    """
    import control as ct

    A, B, Bd, _ = plant_matrices(b)
    return ct.ss(A, np.hstack([B, Bd]), np.eye(2), np.zeros((2, 2)), inputs=["tau", "d"],
                 outputs=["theta", "theta_dot"], states=["theta", "theta_dot"], name=name)


def controller_system(params: LoopParameters, j: int, name: str = "controller"):
    """Linear part of Eq. (11) with v_lin, a static ``control.StateSpace`` for joint `j`.

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters (K joints).
    j : int
        Joint index, 0-based.
    name : str
        The system's name in python-control interconnections.

    Returns
    -------
    control.StateSpace
        No states; inputs (theta (rad), x_hat2 (rad/s), d_hat (rad/s^2), ref_pos (rad),
        ref_vel (rad/s), ref_acc (rad/s^2)); output tau = (v_lin - d_hat) / b (N m).
    """
    import control as ct

    b, kp, kv = params.b[j], params.kp[j], params.kv[j]
    D = np.array([[-kp, -kv, -1.0, kp, kv, 1.0]]) / b
    return ct.ss(np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((1, 0)), D,
                 inputs=["theta", "x_hat2", "d_hat", "ref_pos", "ref_vel", "ref_acc"], outputs=["tau"], name=name)


def equivalent_ude(tf: float):
    """The equivalent UDE controller of Eq. (17): u_d = -(1 / (t_f s)) (theta'' - v).

    Parameters
    ----------
    tf : float
        UDE filter time constant t_f (s).

    Returns
    -------
    control.TransferFunction
        Input ``accel_minus_v`` (rad/s^2), output ``u_d`` (rad/s^2).
    """
    import control as ct

    return ct.tf([-1.0], [tf, 0.0], inputs="accel_minus_v", outputs="u_d", name="ude_equivalent")
