"""What ``udesmc model`` prints and the report's model section quotes: one function, one data object."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .nominal import nominal_model

__all__ = ["ModelSummary", "summarize"]


@dataclass(frozen=True)
class ModelSummary:
    """H and H* at the zero pose and b_ii both ways (Eq. 2, 9-10).

    b_spread is max_i |b_free_floating,i / b_paper,i - 1|: how far the two choices of the
    nominal input gain differ.
    """

    params: object
    n_dof: int
    n_joints: int
    backend: str
    H_zero: np.ndarray
    Hstar_zero: np.ndarray
    nominal: dict
    b_ratio: np.ndarray

    def to_dict(self) -> dict:
        source = display_source(self.params.source)
        params = {**self.params.to_dict(), "source": source}
        return {"name": self.params.name, "source": source, "params": params,
                "n_dof": self.n_dof, "n_joints": self.n_joints, "backend": self.backend,
                "H_zero": self.H_zero, "Hstar_zero": self.Hstar_zero,
                "H0": {m: nm.H0 for m, nm in self.nominal.items()},
                "b": {m: nm.b for m, nm in self.nominal.items()},
                "b_ratio_free_floating_over_paper": self.b_ratio}


def display_source(source: str) -> str:
    """A file's name as reports show it: ``udesmc/data/<name>`` for the embedded files, else as given."""
    from ..config import data_path

    try:
        if Path(source).resolve().parent == data_path("").resolve():
            return f"udesmc/data/{Path(source).name}"
    except OSError:
        pass
    return source


def summarize(robot, reference, nominal: dict | None = None) -> ModelSummary:
    """Summary of `robot` with H0 averaged along `reference` (a ReferenceSpec or joint angles).

    `nominal` ({"paper": NominalModel, "free_floating": NominalModel}) skips computing them
    again when the caller already has them.
    """
    if nominal is None:
        nominal = {m: nominal_model(robot, reference, m) for m in ("paper", "free_floating")}
    nominal = {m: nominal[m] for m in ("paper", "free_floating")}
    q0 = robot.poses["zero"]
    return ModelSummary(params=robot.params, n_dof=robot.n_dof, n_joints=robot.n_joints, backend=robot.backend,
                        H_zero=robot.mass_matrix(q0), Hstar_zero=robot.generalized_inertia(q0), nominal=nominal,
                        b_ratio=nominal["free_floating"].b / nominal["paper"].b)
