"""Design files: what a controller is, in one validated TOML file.

A design names a controller, its kind, its structure and its gains per joint. The
scenario (:mod:`udesmc.config.scenario`) keeps what the world is; the design keeps what the
controller is. One file holds one design (top-level keys) or several named ones
(``[designs.NAME]`` tables)::

    name = "paper-smc-ude"
    kind = "smc-ude"                 # "smc" | "pd-ude" | "smc-ude"

    [structure]
    nominal = "paper"                # "paper" | "free_floating" | "coupled" (Eq. 9-10), or give b / H0
    # b = [0.42, 1.77]               # explicit nominal input gains b_ii (1/(kg m^2)), Eq. (10)
    # H0 = [[2.3, 0.4], [0.4, 0.6]]  # explicit full nominal inertia (kg m^2), tau = H0 (u_d + v)
    hold = "zoh"                     # sampled estimator: "zoh" (the paper) or "foh"
    estimator_torque = "saturated"   # what the UDE and observer take: "commanded" or "saturated"
    torque = "clip"                  # "clip" (the actuator clips) or "allocate" (under the scenario's limit)
    anti_windup = false
    # reference_window = 0.5         # s, beyond the paper: track the references smoothed over 0.5 s
    # reference_start = 0.5          # s, beyond the paper: blend them in from rest over 0.5 s

    [gains]                          # one number (every joint) or one entry per joint
    lam = [7.0, 6.5]                 # 1/s, Eq. (20)
    eta0 = 0.1                       # rad/s^2, Eq. (25)
    D = 0.005                        # rad/s^2, Eq. (19)
    tf = 0.05                        # s, Eq. (15)
    observer_poles = [[-45.0, -90.0], [-15.0, -50.0]]   # 1/s, Eq. (29); or observer_gain = [[beta1, beta2], ...]

Gains by kind: ``smc`` lam, eta0, D (default 0); ``pd-ude`` kp (1/s^2), kd (1/s), tf and the
observer; ``smc-ude`` lam, eta0, D, tf and the observer. A complex observer pole is written as a
string, ``"-30+40j"``. :func:`design_to_toml` writes a design back (floats by ``repr``), so an
exported design loads to an equal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import ToDict
from ._reader import Table, _is_number, read_toml

__all__ = ["Structure", "Design", "KINDS", "HOLDS", "NOMINALS", "estimator_feed", "load_designs", "parse_designs", "design_to_toml",
           "designs_from_gains", "DEFAULT_DESIGNS_FILE", "check_joint_count"]

DEFAULT_DESIGNS_FILE = "paper_designs.toml"
#: The controller kinds, the paper's controllers 1-3 (Tables 2-4): every module that names them takes them from here.
KINDS = ("smc", "pd-ude", "smc-ude")
NOMINALS = ("paper", "free_floating", "coupled", "explicit")
#: How a sampled estimator treats the measured angle between samples (:mod:`udesmc.control.estimator`).
HOLDS = ("zoh", "foh")
ESTIMATOR_TORQUES = ("commanded", "saturated")
TORQUES = ("clip", "allocate")

#: The gains each kind takes (observer = observer_poles or observer_gain).
_GAINS = {"smc": ("lam", "eta0", "D"), "pd-ude": ("kp", "kd", "tf"), "smc-ude": ("lam", "eta0", "D", "tf")}
_OBSERVED = ("pd-ude", "smc-ude")


@dataclass(frozen=True)
class Structure(ToDict):
    """How a controller is built.

    Parameters
    ----------
    nominal : str
        "paper" (H0 = mean diag H, Eq. 9-10), "free_floating" (mean diag H*), "coupled" (the full
        mean of H*, beyond the paper) or "explicit" (`b` or `H0` given).
    b : tuple of float or None
        Explicit nominal input gains b_ii (1/(kg m^2)).
    H0 : tuple of tuples of float or None
        Explicit full nominal inertia (kg m^2), by rows.
    hold : str
        The sampled estimator's treatment of the angle between samples, "zoh" or "foh".
    estimator_torque : str
        What the UDE and observer take, "commanded" or "saturated".
    torque : str
        "clip" (the actuator clips joint by joint) or "allocate" (the controller keeps the box
        |tau_i| <= the scenario's limit, :func:`udesmc.control.allocation.allocate_torque`).
    anti_windup : bool
        The estimators take the saturated torque whatever `estimator_torque` says.
    reference_window : float
        Beyond the paper: the law tracks the scenario's references smoothed by a centred moving
        average of this width (s; :func:`udesmc.config.reference.smoothed_reference`), which needs
        them half a window ahead; the run is still measured against the references themselves.
        0 (default, the paper): the references as they are. Sampled runs only.
    reference_start : float
        Beyond the paper: over the first `reference_start` seconds the law tracks a blend from the
        robot's initial rest into the references (:func:`udesmc.config.reference.shaped_reference`);
        0 (default, the paper): none. Sampled runs only.
    """

    nominal: str = "paper"
    b: tuple[float, ...] | None = None
    H0: tuple[tuple[float, ...], ...] | None = None
    hold: str = "zoh"
    estimator_torque: str = "saturated"
    torque: str = "clip"
    anti_windup: bool = False
    reference_window: float = 0.0
    reference_start: float = 0.0

    @property
    def estimator_feed(self) -> str:
        """The torque the estimators take: :func:`estimator_feed` of this structure's options."""
        return estimator_feed(self.estimator_torque, self.anti_windup)


def estimator_feed(estimator_torque: str, anti_windup: bool) -> str:
    """The torque the UDE and observer take: ``"saturated"`` with anti-windup or that feed, else ``"commanded"``.

    The one rule (the engine's loops, the blocks and the limit-cycle study read it): anti-windup makes
    the estimators take the saturated torque whatever `estimator_torque` says.

    Parameters
    ----------
    estimator_torque : {"commanded", "saturated"}
    anti_windup : bool

    Returns
    -------
    str
        ``"saturated"`` or ``"commanded"``.
    """
    return "saturated" if (anti_windup or estimator_torque == "saturated") else "commanded"


@dataclass(frozen=True)
class Design(ToDict):
    """One controller: its name, kind, structure and gains per joint (tuples of K values).

    Gains a kind does not take are None; exactly one of `observer_poles` and `observer_gain` is given
    for the kinds with an estimator.

    Parameters
    ----------
    name : str
        Distinct name (what runs and reports call it).
    kind : str
        "smc", "pd-ude" or "smc-ude".
    n_joints : int
        K.
    structure : Structure
    lam, eta0, D : tuple of float or None
        Sliding-surface slope (1/s, Eq. 20), reaching gain (rad/s^2, Eq. 25), UDE error bound
        (rad/s^2, Eq. 19).
    tf : tuple of float or None
        UDE filter time constant t_f (s), Eq. (15).
    kp, kd : tuple of float or None
        PD gains (1/s^2, 1/s).
    observer_poles : tuple of pairs or None
        (K, 2) poles of A - L C (1/s), Eq. (29): float, or complex for a conjugate pair.
    observer_gain : tuple of pairs or None
        (K, 2) [beta1 (1/s), beta2 (1/s^2)].
    source : str
        The file it was read from (not compared).
    """

    name: str
    kind: str
    n_joints: int
    structure: Structure = Structure()
    lam: tuple[float, ...] | None = None
    eta0: tuple[float, ...] | None = None
    D: tuple[float, ...] | None = None
    tf: tuple[float, ...] | None = None
    kp: tuple[float, ...] | None = None
    kd: tuple[float, ...] | None = None
    observer_poles: tuple[tuple[complex, complex], ...] | None = None
    observer_gain: tuple[tuple[float, float], ...] | None = None
    source: str = field(default="<memory>", compare=False)

    @property
    def has_estimator(self) -> bool:
        return self.kind in _OBSERVED

    def gains(self) -> dict:
        """The gains this design's kind takes.

        Returns
        -------
        dict
            {gain name: tuple}, in the order a design file lists them.
        """
        names = _GAINS[self.kind] + ((("observer_poles",) if self.observer_poles is not None else ("observer_gain",))
                                     if self.has_estimator else ())
        return {k: getattr(self, k) for k in names}

    def _dict_fields(self) -> dict:
        """Plain data (JSON-ready).

        Returns
        -------
        dict
            name, kind, n_joints, structure, the gains and source.
        """
        from dataclasses import asdict
        return {"name": self.name, "kind": self.kind, "n_joints": self.n_joints,
                "structure": asdict(self.structure), **self.gains(), "source": self.source}


# -- reading ------------------------------------------------------------------------------------

def _pole(t: Table, key: str, v):
    """One observer pole: a number, or a string like "-30+40j" for a complex pole."""
    if _is_number(v):
        z = float(v)
    elif isinstance(v, str):
        try:
            z = complex(v.replace(" ", ""))
        except ValueError:
            raise t.error(key, v, "expected a number or a complex number written like \"-30+40j\"") from None
        if z.imag == 0:
            z = z.real
    else:
        raise t.error(key, v, "expected a number (or a complex number as a string)")
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise t.error(key, v, "must be finite")
    if z.real >= 0:
        raise t.error(key, v, f"pole {_fmt_pole(z)} is not in the open left half-plane (real part must be < 0)")
    return z


def _fmt_pole(z) -> str:
    z = complex(z)
    return f"{z.real:g}" if z.imag == 0 else f"{z.real:g}{z.imag:+g}j"


def _pairs(t: Table, name: str, n: int, what: str):
    """(K, 2) per-joint pairs: one pair for every joint, or one pair per joint."""
    v = t._get(name, None)
    key = t.key(name)
    if not isinstance(v, list) or not v:
        raise ConfigError(t.source, key, v, f"expected a pair {what} or one pair per joint")
    if not isinstance(v[0], list):
        v = [v] * n
        broadcast = True
    else:
        broadcast = False
    if len(v) != n:
        raise ConfigError(t.source, key, t.data[name], f"expected {n} pairs {what}, one per joint, got {len(v)}")
    out = []
    for i, pair in enumerate(v):
        sub = f"{name}[{i}]" if not broadcast else name
        if not isinstance(pair, list) or len(pair) != 2:
            raise t.error(sub, pair, f"expected a pair {what}")
        out.append(pair)
    return out, broadcast


def _observer_poles(t: Table, n: int):
    rows, bc = _pairs(t, "observer_poles", n, "of poles")
    out = []
    for i, pair in enumerate(rows):
        sub = "observer_poles" if bc else f"observer_poles[{i}]"
        p = tuple(_pole(t, f"{sub}[{m}]", x) for m, x in enumerate(pair))
        if isinstance(p[0], complex) or isinstance(p[1], complex):
            a, b = complex(p[0]), complex(p[1])
            if abs(a - b.conjugate()) > 1e-9 * max(abs(a), 1.0):
                raise t.error(sub, pair, "complex poles must come as a conjugate pair")
        out.append(p)
    return tuple(out)


def _observer_gain(t: Table, n: int):
    rows, bc = _pairs(t, "observer_gain", n, "[beta1, beta2]")
    out = []
    for i, pair in enumerate(rows):
        sub = Table({"g": pair}, t.source, t.key("observer_gain" if bc else f"observer_gain[{i}]"))
        g = sub.numbers("g", length=2, gt=0)
        out.append((g[0], g[1]))
    return tuple(out)


def _joint_count(t: Table) -> int | None:
    """The joint count the per-joint arrays of `t` agree on most (ties: the first), None without arrays.

    A single array of the wrong length is then the one the error names, not the others.
    """
    counts: dict[int, int] = {}
    for name, v in t.data.items():
        if isinstance(v, list):
            if name in ("observer_poles", "observer_gain") and v and not isinstance(v[0], list):
                continue  # one pair for every joint
            counts[len(v)] = counts.get(len(v), 0) + 1
    return max(counts, key=lambda c: counts[c]) if counts else None


def check_joint_count(design: Design, n_joints: int, robot: str) -> None:
    """Refuse a design whose joint count differs from the robot's, naming the file and the first gain.

    Parameters
    ----------
    design : Design
    n_joints : int
        The robot's joint count.
    robot : str
        The robot's name or file, for the message.

    Raises
    ------
    ConfigError
        ``FILE: gains.lam = [...]: design NAME: expected K values, one per joint of ROBOT, got M``.
    """
    if design.n_joints == n_joints:
        return
    first, value = next(iter(design.gains().items()))
    raise ConfigError(design.source, f"gains.{first}", list(value),
                      f"design {design.name!r}: expected {n_joints} numbers, one per joint of the robot {robot}, "
                      f"got {design.n_joints}")


def _parse_one(t: Table, name: str, n_expected: int | None) -> Design:
    kind = t.string("kind", choices=KINDS)
    s = t.table("structure", default={})
    nominal = s.string("nominal", default=None) if s.has("nominal") else None
    g = t.table("gains")
    n = n_expected
    if t.has("n_joints"):
        n_file = t.integer("n_joints", ge=1)
        if n is not None and n_file != n:
            raise t.error("n_joints", n_file, f"expected {n}, one per joint of the robot")
        n = n_file
    if n is None:
        n = _joint_count(g) or (len(s.data["b"]) if isinstance(s.data.get("b"), list) else None)
    if n is None:
        raise t.error("n_joints", None, "give at least one per-joint array (or n_joints) so the joint count is known")
    b = H0 = None
    if s.has("b") and s.has("H0"):
        raise s.error("H0", s.data["H0"], "give either b or H0, not both")
    if s.has("b"):
        b = s.numbers("b", length=n, gt=0)
    if s.has("H0"):
        H0 = _matrix(s, "H0", n)
    if b is not None or H0 is not None:
        if nominal not in (None, "explicit"):
            raise s.error("nominal", nominal, "an explicit b or H0 is given: leave nominal out (or \"explicit\")")
        nominal = "explicit"
    elif nominal is None:
        nominal = "paper"
    elif nominal not in NOMINALS[:3]:
        raise s.error("nominal", nominal, f"must be one of {', '.join(map(repr, NOMINALS[:3]))} (or give b or H0)")
    st = Structure(nominal=nominal, b=b, H0=H0,
                   hold=s.string("hold", default="zoh", choices=HOLDS),
                   estimator_torque=s.string("estimator_torque", default="saturated", choices=ESTIMATOR_TORQUES),
                   torque=s.string("torque", default="clip", choices=TORQUES),
                   anti_windup=s.boolean("anti_windup", default=False),
                   reference_window=s.number("reference_window", default=0.0, ge=0.0),
                   reference_start=s.number("reference_start", default=0.0, ge=0.0))
    s.done()
    vals = {}
    for k in _GAINS[kind]:
        if k in ("lam", "tf", "kp", "kd"):
            vals[k] = _per_joint(g, k, n, gt=0)
        elif k == "D" and kind == "smc":
            vals[k] = _per_joint(g, k, n, default=0.0, ge=0)
        else:
            vals[k] = _per_joint(g, k, n, ge=0)
    if kind in _OBSERVED:
        if g.has("observer_poles") and g.has("observer_gain"):
            raise g.error("observer_gain", g.data["observer_gain"], "give either observer_poles or observer_gain")
        if g.has("observer_gain"):
            vals["observer_gain"] = _observer_gain(g, n)
        elif g.has("observer_poles"):
            vals["observer_poles"] = _observer_poles(g, n)
        else:
            raise g.error("observer_poles", None, "missing key (or give observer_gain)")
    g.done()
    t.done()
    return Design(name=name, kind=kind, n_joints=n, structure=st, source=t.source, **vals)


def _per_joint(g: Table, k: str, n: int, **kw):
    v = g.data.get(k)
    if isinstance(v, list) and len(v) != n:
        raise g.error(k, v, f"expected {n} numbers, one per joint, got {len(v)}")
    return g.per_joint(k, n, **kw)


def _matrix(s: Table, name: str, n: int) -> tuple[tuple[float, ...], ...]:
    v = s._get(name, None)
    if not isinstance(v, list) or len(v) != n:
        raise s.error(name, v, f"expected {n} rows of {n} numbers (kg m^2)")
    rows = []
    for i, row in enumerate(v):
        sub = Table({"r": row}, s.source, s.key(f"{name}[{i}]"))
        rows.append(sub.numbers("r", length=n))
    for i in range(n):
        for j in range(i):
            if abs(rows[i][j] - rows[j][i]) > 1e-12 * max(abs(rows[i][j]), abs(rows[j][i]), 1e-300):
                raise s.error(f"{name}[{i}][{j}]", rows[i][j], f"H0 must be symmetric (H0[{j}][{i}] = {rows[j][i]!r})")
    ev = np.linalg.eigvalsh(np.asarray(rows))
    if min(ev) <= 0:
        raise s.error(name, v, f"H0 must be positive definite (smallest eigenvalue {min(ev):g})")
    return tuple(rows)


def parse_designs(data: dict, source: str, n_joints: int | None = None) -> list[Design]:
    """Validate a parsed design document: one design (top-level ``name``) or ``[designs.NAME]`` tables.

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    source : str
        File name for messages.
    n_joints : int, optional
        The robot's joint count, required of every per-joint array.

    Returns
    -------
    list of Design

    Raises
    ------
    ConfigError
        Naming the file, the dotted key and the value.
    """
    top = Table(data, source)
    if top.has("designs"):
        if top.has("name") or top.has("kind"):
            raise top.error("designs", "{...}", "a file holds either one design (name, kind, ...) or [designs.NAME] tables")
        tabs = top.table("designs")
        if not tabs.data:
            raise tabs.error("designs", {}, "needs at least one design")
        out = [_parse_one(tabs.table(nm), nm, n_joints) for nm in tabs.data]
        top.done()
    else:
        name = top.string("name")
        if not name.strip():
            raise top.error("name", name, "must not be empty")
        out = [_parse_one(top, name, n_joints)]
    for d in out:
        if not d.name.strip():
            raise ConfigError(source, "designs", d.name, "a design name must not be empty")
    return out


def load_designs(path: str | Path | None = None, n_joints: int | None = None) -> list[Design]:
    """Load and validate a design file; ``None`` loads the paper's Tables 2-4 as three designs.

    Parameters
    ----------
    path : str or Path, optional
    n_joints : int, optional
        The robot's joint count: every per-joint array must have this many entries.

    Returns
    -------
    list of Design
        In the file's order.

    Raises
    ------
    ConfigError
        Naming the file, the dotted key and the value.

    Examples
    --------
    >>> from udesmc.config.design import load_designs
    >>> [(d.name, d.kind, d.structure.nominal) for d in load_designs()]
    [('paper-smc', 'smc', 'paper'), ('paper-pd-ude', 'pd-ude', 'paper'), ('paper-smc-ude', 'smc-ude', 'paper')]
    """
    data, source = read_toml(path, DEFAULT_DESIGNS_FILE)
    return parse_designs(data, source, n_joints)


def designs_from_gains(gains, structure: Structure = Structure(), prefix: str = "paper") -> list[Design]:
    """The three controllers of a gains file (Tables 2-4) as designs ``PREFIX-smc``, ``-pd-ude``, ``-smc-ude``.

    The SMC baseline takes no estimator, so `structure`'s hold and estimator feed do not matter for it.

    Parameters
    ----------
    gains : Gains
    structure : Structure
        The structure of all three (default: the paper's).
    prefix : str

    Returns
    -------
    list of Design
    """
    n, src = gains.n_joints, gains.source
    a, b, c = gains.smc, gains.pd_ude, gains.smc_ude
    return [Design(f"{prefix}-smc", "smc", n, structure, lam=a.lam, eta0=a.eta0, D=a.D, source=src),
            Design(f"{prefix}-pd-ude", "pd-ude", n, structure, kp=b.kp, kd=b.kd, tf=b.tf,
                   observer_poles=b.observer_poles, source=src),
            Design(f"{prefix}-smc-ude", "smc-ude", n, structure, lam=c.lam, eta0=c.eta0, D=c.D, tf=c.tf,
                   observer_poles=c.observer_poles, source=src)]


# -- writing ------------------------------------------------------------------------------------

def _num(x) -> str:
    if isinstance(x, complex):
        return f'"{_complex_text(x)}"'
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write the non-finite value {x!r}")
    return repr(x)


def _complex_text(z: complex) -> str:
    return f"{repr(z.real)}{'+' if z.imag >= 0 or math.copysign(1, z.imag) > 0 else '-'}{repr(abs(z.imag))}j"


def _array(v) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_array(x) for x in v) + "]"
    return _num(v)


def _string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _key(name: str) -> str:
    bare = name and all(ch.isalnum() or ch in "-_" for ch in name)
    return name if bare else _string(name)


def _design_lines(d: Design, prefix: str) -> list[str]:
    st = d.structure
    out = [f"kind = {_string(d.kind)}", "", f"[{prefix}structure]"]
    if st.nominal == "explicit":
        out.append(f"b = {_array(st.b)}" if st.b is not None else f"H0 = {_array(st.H0)}")
    else:
        out.append(f"nominal = {_string(st.nominal)}")
    out += [f"hold = {_string(st.hold)}", f"estimator_torque = {_string(st.estimator_torque)}",
            f"torque = {_string(st.torque)}", f"anti_windup = {'true' if st.anti_windup else 'false'}"]
    if st.reference_window > 0.0:
        out.append(f"reference_window = {st.reference_window!r}   # s, beyond the paper: smoothed references")
    if st.reference_start > 0.0:
        out.append(f"reference_start = {st.reference_start!r}   # s, beyond the paper: blended in from rest")
    out += ["", f"[{prefix}gains]"]
    out += [f"{k} = {_array(v)}" for k, v in d.gains().items()]
    return out


def design_to_toml(designs, header_comment: str = "") -> str:
    """TOML text of one design (top-level keys) or several (``[designs.NAME]``) that loads back equal.

    Floats are written by ``repr`` (exact round trip); complex observer poles as strings.

    Parameters
    ----------
    designs : Design or sequence of Design
    header_comment : str
        Written first, each line prefixed with ``#`` and a space.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If names repeat or a value is not finite.

    Examples
    --------
    >>> from udesmc.config.design import load_designs, design_to_toml, parse_designs
    >>> import tomllib
    >>> ds = load_designs()
    >>> parse_designs(tomllib.loads(design_to_toml(ds)), "x") == ds
    True
    """
    many = not isinstance(designs, Design)
    ds = list(designs) if many else [designs]
    names = [d.name for d in ds]
    if len(set(names)) != len(names):
        raise ValueError(f"design names must be distinct, got {names}")
    head = [("# " + line).rstrip() for line in header_comment.splitlines()] if header_comment else []
    if head:
        head.append("")
    if not many:
        return "\n".join(head + [f"name = {_string(ds[0].name)}"] + _design_lines(ds[0], "")) + "\n"
    out = list(head)
    for d in ds:
        key = f"designs.{_key(d.name)}"
        out += [f"[{key}]"] + _design_lines(d, key + ".") + [""]
    return "\n".join(out)
