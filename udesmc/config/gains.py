"""Controller gain files: the paper's Tables 2-4 as validated data.

Default ``udesmc/data/gains.toml``. Per-joint values may be one number (the
same for every joint) or an array with one entry per joint. Table 2 prints each
joint's observer pole pair as one number ("45.90" = -45 and -90); the file
stores the pairs explicitly, ``observer_poles = [[-45.0, -90.0], ...]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ._reader import Table, read_toml

__all__ = ["SMCUDEGains", "SMCGains", "PDUDEGains", "Gains", "load_gains", "DEFAULT_GAINS_FILE"]

DEFAULT_GAINS_FILE = "gains.toml"


@dataclass(frozen=True)
class SMCUDEGains:
    """Controller 3, SMC + UDE (Table 2).

    lam : slope of the sliding surface lambda (1/s), Eq. (20);
    eta0 : reaching gain eta_0 (rad/s^2), Eq. (25); D : bound on the UDE error (rad/s^2), Eq. (19), (24);
    tf : UDE filter time constant t_f (s), Eq. (15); observer_poles : desired poles of A - L C (1/s), Eq. (29).
    """

    lam: tuple[float, ...]
    eta0: tuple[float, ...]
    D: tuple[float, ...]
    tf: tuple[float, ...]
    observer_poles: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class SMCGains:
    """Controller 1, SMC without UDE (Table 3); D = 0 and true joint rates."""

    lam: tuple[float, ...]
    eta0: tuple[float, ...]
    D: tuple[float, ...]


@dataclass(frozen=True)
class PDUDEGains:
    """Controller 2, PD + UDE (Table 4): kp (1/s^2), kd (1/s); observer poles as Table 2."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    tf: tuple[float, ...]
    observer_poles: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Gains:
    """The three controllers' gains for `n_joints` joints."""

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
    """Validate a parsed gains document; with `n_joints` (the robot's) every array must have that many entries."""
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

    `n_joints` (the robot's joint count), when given, is required of every per-joint array.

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
