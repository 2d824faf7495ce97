"""Controller gain files: the paper's Tables 2-4 as validated data.

Default ``udesmc/data/gains.toml``. Per-joint values may be one number (the
same for every joint) or an array with one entry per joint. Table 2 prints each
joint's observer pole pair as one number ("45.90" = -45 and -90); the file
stores the pairs explicitly, ``observer_poles = [[-45.0, -90.0], ...]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..util import ToDict
from ._reader import Table, read_toml

__all__ = ["SMCUDEGains", "SMCGains", "PDUDEGains", "Gains", "load_gains", "DEFAULT_GAINS_FILE"]

DEFAULT_GAINS_FILE = "gains.toml"


@dataclass(frozen=True)
class SMCUDEGains(ToDict):
    """Controller 3, SMC + UDE (Table 2).

    Parameters
    ----------
    lam : tuple of float, (K,)
        Slope lambda of the sliding surface s (1/s), Eq. (20), one per joint, > 0.
    eta0 : tuple of float, (K,)
        Reaching gain eta_0 (rad/s^2), Eq. (25), >= 0.
    D : tuple of float, (K,)
        Bound D on the UDE estimation error |d~| (rad/s^2), Eq. (19), (24), >= 0.
    tf : tuple of float, (K,)
        UDE filter time constant t_f (s), Eq. (15), > 0.
    observer_poles : tuple of (float, float), (K, 2)
        Desired eigenvalues of A - L C of each joint's velocity observer (1/s), Eq. (29), both < 0.
    """

    lam: tuple[float, ...]
    eta0: tuple[float, ...]
    D: tuple[float, ...]
    tf: tuple[float, ...]
    observer_poles: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class SMCGains(ToDict):
    """Controller 1, SMC without UDE (Table 3); it takes the true joint rates (no observer).

    Parameters
    ----------
    lam : tuple of float, (K,)
        Slope lambda of the sliding surface (1/s), Eq. (20), > 0.
    eta0 : tuple of float, (K,)
        Reaching gain eta_0 (rad/s^2), Eq. (25), >= 0.
    D : tuple of float, (K,)
        Bound D of Eq. (24) (rad/s^2), >= 0; the file may leave it out (0: no UDE error to cover).
    """

    lam: tuple[float, ...]
    eta0: tuple[float, ...]
    D: tuple[float, ...]


@dataclass(frozen=True)
class PDUDEGains(ToDict):
    """Controller 2, PD + UDE (Table 4).

    Parameters
    ----------
    kp : tuple of float, (K,)
        Proportional gain on the tracking error (1/s^2), > 0.
    kd : tuple of float, (K,)
        Derivative gain on the rate error (1/s), > 0.
    tf : tuple of float, (K,)
        UDE filter time constant t_f (s), Eq. (15), > 0.
    observer_poles : tuple of (float, float), (K, 2)
        Desired observer eigenvalues (1/s), Eq. (29), as in Table 2.
    """

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    tf: tuple[float, ...]
    observer_poles: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Gains(ToDict):
    """The three controllers' gains for `n_joints` joints (Tables 2-4).

    Parameters
    ----------
    smc_ude : SMCUDEGains
        Controller 3, SMC + UDE (Table 2).
    smc : SMCGains
        Controller 1, SMC (Table 3).
    pd_ude : PDUDEGains
        Controller 2, PD + UDE (Table 4).
    n_joints : int
        Joint count K every per-joint tuple has.
    source : str
        The file the gains were read from (``"<memory>"`` when built in code), for messages.
    """

    smc_ude: SMCUDEGains
    smc: SMCGains
    pd_ude: PDUDEGains
    n_joints: int
    source: str = "<memory>"


def _poles(t: Table, name: str, n: int) -> tuple[tuple[float, float], ...]:
    v = t.data.get(name)
    if name not in t.data:
        raise t.error(name, None, "missing key")
    if not isinstance(v, list) or len(v) != n:
        raise t.error(name, v, f"expected {n} pole pairs, one per joint")
    out = []
    for i, pair in enumerate(v):
        sub = Table({"pair": pair}, t.source, t.key(f"{name}[{i}]"))
        p = sub.numbers("pair", length=2, lt=0)
        out.append((p[0], p[1]))
    t._used.add(name)
    return tuple(out)


def _joint_count(tables) -> int | None:
    """The joint count most per-joint arrays of the tables agree on (ties: the first seen), None without arrays.

    So a single array of the wrong length is the one the error names, not the others.
    """
    counts: dict[int, int] = {}
    for t in tables:
        for v in t.data.values():
            if isinstance(v, list):
                counts[len(v)] = counts.get(len(v), 0) + 1
    return max(counts, key=lambda c: counts[c]) if counts else None


def parse_gains(data: dict, source: str, n_joints: int | None = None) -> Gains:
    """Validate a parsed gains document; with `n_joints` (the robot's) every array must have that many entries.

    Parameters
    ----------
    data : dict
        The parsed TOML document (tables ``smc_ude``, ``smc``, ``pd_ude``, optional ``n_joints``).
    source : str
        Where it came from, for messages.
    n_joints : int, optional
        The robot's joint count; default: the count the per-joint arrays agree on.

    Returns
    -------
    Gains

    Raises
    ------
    udesmc.errors.ConfigError
        On a missing, unknown or out-of-range key, or an array of the wrong length.
    """
    top = Table(data, source)
    tabs = {k: top.table(k) for k in ("smc_ude", "smc", "pd_ude")}
    n = top.integer("n_joints", default=None) if top.has("n_joints") else None
    if n is not None and n_joints is not None and n != n_joints:
        raise top.error("n_joints", n, f"the robot has {n_joints} joints")
    n = n_joints if n_joints is not None else n
    if n is None:
        n = _joint_count(tabs.values())
    if n is None or n < 1:
        raise top.error("n_joints", n, "give at least one per-joint array (or n_joints) so the joint count is known")
    for t in tabs.values():   # name the array whose count is wrong, before the pole pairs are read
        for k, v in t.data.items():
            if isinstance(v, list) and len(v) != n:
                what = "pole pairs" if k == "observer_poles" else "numbers"
                raise t.error(k, v, f"expected {n} {what}, one per joint, got {len(v)}")
    a = tabs["smc_ude"]
    smc_ude = SMCUDEGains(
        lam=a.per_joint("lam", n, gt=0), eta0=a.per_joint("eta0", n, ge=0),
        D=a.per_joint("D", n, ge=0), tf=a.per_joint("tf", n, gt=0),
        observer_poles=_poles(a, "observer_poles", n))
    a.done()
    b = tabs["smc"]
    smc = SMCGains(lam=b.per_joint("lam", n, gt=0), eta0=b.per_joint("eta0", n, ge=0),
                   D=b.per_joint("D", n, default=0.0, ge=0))
    b.done()
    c = tabs["pd_ude"]
    pd = PDUDEGains(kp=c.per_joint("kp", n, gt=0), kd=c.per_joint("kd", n, gt=0),
                    tf=c.per_joint("tf", n, gt=0), observer_poles=_poles(c, "observer_poles", n))
    c.done()
    top.done()
    return Gains(smc_ude=smc_ude, smc=smc, pd_ude=pd, n_joints=n, source=source)


def load_gains(path: str | Path | None = None, n_joints: int | None = None) -> Gains:
    """Load and validate a gains file; ``None`` loads the paper's Tables 2-4.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; default: the packaged ``udesmc/data/gains.toml``.
    n_joints : int, optional
        The robot's joint count; when given, every per-joint array must have that many entries.

    Returns
    -------
    Gains
        The validated gains of the three controllers.

    Raises
    ------
    udesmc.errors.ConfigError
        If the file cannot be read, is not TOML, or a key is missing, unknown or out of range
        (the message names the file, the key and the value).

    Examples
    --------
    >>> from udesmc.config import load_gains
    >>> g = load_gains()
    >>> g.smc_ude.lam
    (7.0, 6.5, 6.5, 8.0, 7.0, 7.0)
    >>> g.smc_ude.observer_poles[0]
    (-45.0, -90.0)
    """
    data, source = read_toml(path, DEFAULT_GAINS_FILE)
    return parse_gains(data, source, n_joints)
