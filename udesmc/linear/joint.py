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

__all__ = ["LoopParameters", "plant_system", "controller_system", "equivalent_ude"]


@dataclass(frozen=True)
class LoopParameters:
    """Linear-loop parameters of K joints (arrays of shape (K,)).

    Attributes
    ----------
    b : nominal input gain b_ii (1/(kg m^2)); kp (1/s^2), kv (1/s) : linear feedback;
    beta1 (1/s), beta2 (1/s^2) : observer gain L; tf : UDE time constant t_f (s);
    lam, eta0, D : SMC gains (lam = kv and eta0 = D = 0 for PD + UDE);
    law : "smc-ude" or "pd-ude"; linearised : whether (kp, kv) include eta0 s.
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
        """Read a controller with a UDE (SMCUDE or PDUDE) of :mod:`udesmc.control`."""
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
        """The parameters of joint `j` (0-based) alone (arrays of shape (1,))."""
        if not 0 <= j < self.n_joints:
            raise DesignError(f"joint {j + 1} does not exist (there are {self.n_joints})")
        pick = {f: getattr(self, f)[j:j + 1].copy() for f in ("b", "kp", "kv", "beta1", "beta2", "tf", "lam",
                                                              "eta0", "D")}
        return replace(self, **pick)

    def controller_gain(self) -> np.ndarray:
        """K = [kp / b, kv / b] per joint (K, 2): Eq. (31) gives K = [0, lam / b]."""
        return np.stack([self.kp / self.b, self.kv / self.b], axis=1)

    def observer_gain(self) -> np.ndarray:
        """L = [beta1, beta2] per joint (K, 2), Eq. (29)."""
        return np.stack([self.beta1, self.beta2], axis=1)


def plant_system(b: float, name: str = "plant"):
    """The decoupled joint of Eq. (26)-(28) as ``control.StateSpace``: inputs (tau, d), outputs (theta, theta_dot).

    `b` is the input gain of the plant (the true one when studying a mismatch).
    """
    import control as ct

    A, B, Bd, _ = plant_matrices(b)
    return ct.ss(A, np.hstack([B, Bd]), np.eye(2), np.zeros((2, 2)), inputs=["tau", "d"],
                 outputs=["theta", "theta_dot"], states=["theta", "theta_dot"], name=name)


def controller_system(params: LoopParameters, j: int, name: str = "controller"):
    """Linear part of Eq. (11) with v_lin, a static ``control.StateSpace`` for joint `j`.

    Inputs (theta, x_hat2, d_hat, ref_pos, ref_vel, ref_acc); output tau = (v_lin - d_hat) / b.
    """
    import control as ct

    b, kp, kv = params.b[j], params.kp[j], params.kv[j]
    D = np.array([[-kp, -kv, -1.0, kp, kv, 1.0]]) / b
    return ct.ss(np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((1, 0)), D,
                 inputs=["theta", "x_hat2", "d_hat", "ref_pos", "ref_vel", "ref_acc"], outputs=["tau"], name=name)


def equivalent_ude(tf: float):
    """The equivalent UDE controller of Eq. (17): u_d = -(1 / (t_f s)) (theta'' - v), a ``control.TransferFunction``."""
    import control as ct

    return ct.tf([-1.0], [tf, 0.0], inputs="accel_minus_v", outputs="u_d", name="ude_equivalent")
