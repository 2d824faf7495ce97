"""What ``udesmc model`` prints and the report's model section quotes: one function, one data object."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..util import ToDict
from .nominal import nominal_model

__all__ = ["ModelSummary", "summarize"]


@dataclass(frozen=True)
class ModelSummary(ToDict):
    """H and H* at the zero pose and b_ii both ways (Eq. 2, 9-10).

    Attributes
    ----------
    params : RobotParams
        The robot's parameters.
    n_dof, n_joints : int
        N generalised coordinates and K joints (Eq. 6).
    backend : str
        Which model code evaluated H (``"c"`` or ``"numpy"``).
    H_zero : ndarray, shape (N, N)
        Mass matrix H at the zero pose (Eq. 2; kg, kg m, kg m^2 by entry).
    Hstar_zero : ndarray, shape (K, K)
        Free-floating joint-space inertia H* at the zero pose (kg m^2).
    nominal : dict
        ``{"paper": NominalModel, "free_floating": NominalModel}`` (Eq. 9-10).
    b_ratio : ndarray, shape (K,)
        b_free_floating / b_paper per joint: how far the two choices of the nominal input gain
        differ.
    """

    params: object
    n_dof: int
    n_joints: int
    backend: str
    H_zero: np.ndarray
    Hstar_zero: np.ndarray
    nominal: dict
    b_ratio: np.ndarray

    def _dict_fields(self) -> dict:
        """Plain-data form (arrays as they are; :func:`udesmc.util.to_jsonable` makes it JSON).

        Returns
        -------
        dict
            ``name, source, params, n_dof, n_joints, backend, H_zero, Hstar_zero``, ``H0`` and
            ``b`` by method, ``b_ratio_free_floating_over_paper``.
        """
        source = display_source(self.params.source)
        params = {**self.params.to_dict(), "source": source}
        return {"name": self.params.name, "source": source, "params": params,
                "n_dof": self.n_dof, "n_joints": self.n_joints, "backend": self.backend,
                "H_zero": self.H_zero, "Hstar_zero": self.Hstar_zero,
                "H0": {m: nm.H0 for m, nm in self.nominal.items()},
                "b": {m: nm.b for m, nm in self.nominal.items()},
                "b_ratio_free_floating_over_paper": self.b_ratio}


def display_source(source: str) -> str:
    """A file's name as reports show it: ``udesmc/data/<name>`` for the embedded files, else as given.

    Parameters
    ----------
    source : str
        A file path (or a label such as ``"<memory>"``).

    Returns
    -------
    str
        ``"udesmc/data/<name>"`` for a file of the package's data folder (``<name>`` relative to it, e.g.
        ``tuned/tuned-smc-ude.toml``), else `source`.

    Examples
    --------
    >>> from udesmc.config import data_path
    >>> from udesmc.model.summary import display_source
    >>> display_source(str(data_path("dual_arm.toml"))), display_source("<memory>")
    ('udesmc/data/dual_arm.toml', '<memory>')
    """
    from ..config import data_path

    try:
        inside = Path(source).resolve().relative_to(data_path("").resolve())
        return f"udesmc/data/{inside.as_posix()}"
    except (OSError, ValueError):
        pass
    return source


def summarize(robot, reference, nominal: dict | None = None) -> ModelSummary:
    """Summary of `robot` with H0 averaged along `reference` (a ReferenceSpec or joint angles).

    Parameters
    ----------
    robot : SpaceRobot
        The robot to summarise.
    reference : ReferenceSpec or array_like (T, K)
        The joint trajectory H0 is averaged along (see
        :func:`udesmc.model.nominal.nominal_model`; rad).
    nominal : dict, optional
        ``{"paper": NominalModel, "free_floating": NominalModel}`` already computed; skips
        computing them again (other keys are ignored).

    Returns
    -------
    ModelSummary

    Examples
    --------
    >>> import udesmc
    >>> from udesmc.config import load_scenario
    >>> from udesmc.model.summary import summarize
    >>> s = summarize(udesmc.model.load(), load_scenario().reference)
    >>> s.H_zero.shape, s.Hstar_zero.shape, sorted(s.nominal)
    ((9, 9), (6, 6), ['free_floating', 'paper'])
    """
    if nominal is None:
        nominal = {m: nominal_model(robot, reference, m) for m in ("paper", "free_floating")}
    nominal = {m: nominal[m] for m in ("paper", "free_floating")}
    q0 = robot.poses["zero"]
    return ModelSummary(params=robot.params, n_dof=robot.n_dof, n_joints=robot.n_joints, backend=robot.backend,
                        H_zero=robot.mass_matrix(q0), Hstar_zero=robot.generalized_inertia(q0), nominal=nominal,
                        b_ratio=nominal["free_floating"].b / nominal["paper"].b)
