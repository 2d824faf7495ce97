"""Formatting helpers of the report's templates: they format values, never compute or judge."""

from __future__ import annotations

import numpy as np

#: How a run phase (:data:`udesmc.studies.report_data.PHASES`) reads in a sentence.
PHASE_TEXT = {"start": "at the start", "tracking": "during tracking", "stop": "at the stop"}

#: What the torque limit's lower bound is, printed beside it wherever it is shown
#: (:func:`udesmc.studies.bound.lower_bound`).
LOWER_BOUND_TEXT = "a first-order linear programme along the references"
#: What the torque limit's achievable side is, printed beside it wherever it is shown
#: (:mod:`udesmc.studies.optimal`).
ACHIEVABLE_TEXT = ("an open-loop optimal torque on the exactly known plant, re-simulated on it; not a feedback "
                   "controller")

__all__ = ["PHASE_TEXT", "num", "per_joint", "table", "z", "zs", "joints_list", "pct", "LOWER_BOUND_TEXT",
           "ACHIEVABLE_TEXT", "bound_conditions", "within", "with_options", "command_options", "run_cell"]


def bound_conditions(initial_state: str, t0: float) -> str:
    """The conditions of the torque limit's lower bound: "a first-order linear programme along the references,
    from rest at t = 0 s" (or "from the reference at t = 11 s").

    Parameters
    ----------
    initial_state : str
        "rest" or "on_reference" (:class:`udesmc.studies.report_data.LimitWindow`).
    t0 : float
        The window's start (s).

    Returns
    -------
    str
    """
    where = "from rest" if initial_state == "rest" else "from the reference"
    return f"{LOWER_BOUND_TEXT}, {where} at t = {t0:g} s"


def within(tolerance: float, holds: bool) -> str:
    """An agreement printed against its tolerance, not as the machine-dependent difference itself:
    "within 1e-06" / "**not** within 1e-06".

    Parameters
    ----------
    tolerance : float
    holds : bool
        The difference is at most `tolerance`.

    Returns
    -------
    str
    """
    return ("within " if holds else "**not** within ") + f"{tolerance:g}"


def num(v, fmt: str = "{:.3g}") -> str:
    """One value; "-" for None or NaN.

    Parameters
    ----------
    v : float, complex or None
    fmt : str
        Format of a real value.

    Returns
    -------
    str
    """
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "-"
    if isinstance(v, (complex, np.complexfloating)):
        return z(v)
    return fmt.format(v)


def per_joint(values, fmt: str = "{:.3g}", unit: str = "") -> str:
    """Per-joint values in one phrase: "-0.1 1/s on every joint" when they print the same, else the list.

    Parameters
    ----------
    values : sequence of float
    fmt : str
    unit : str
        Appended after the values ("" for none).

    Returns
    -------
    str
    """
    items = [num(v, fmt) for v in values]
    u = f" {unit}" if unit else ""
    if len(items) > 1 and len(set(items)) == 1:
        return f"{items[0]}{u} on every joint"
    return ", ".join(items) + u + (" (joints 1-%d)" % len(items) if len(items) > 1 else "")


def pct(v, fmt: str = "{:.3g}") -> str:
    """A value in percent, "-" for None.

    Parameters
    ----------
    v : float or None
        In %.
    fmt : str

    Returns
    -------
    str
    """
    return num(v, fmt) + " %" if v is not None else "-"


def joints_list(js) -> str:
    """"joints 3, 5, 6" / "joint 2" / "no joint".

    Parameters
    ----------
    js : iterable of int
        1-based joints.

    Returns
    -------
    str
    """
    js = list(js)
    if not js:
        return "no joint"
    return ("joint " if len(js) == 1 else "joints ") + ", ".join(str(j) for j in js)


def z(v, digits: int = 4) -> str:
    """A complex eigenvalue as "re" or "re +/- im j".

    Parameters
    ----------
    v : complex
        (1/s).
    digits : int
        Significant digits.

    Returns
    -------
    str
    """
    v = complex(v)
    if abs(v.imag) <= 1e-12 * max(1.0, abs(v)):
        return f"{v.real:.{digits}g}"
    return f"{v.real:.{digits}g} {'+' if v.imag > 0 else '-'} {abs(v.imag):.{digits}g}j"


def zs(values, digits: int = 4) -> str:
    """Eigenvalues, rightmost first.

    Parameters
    ----------
    values : array_like of complex
        (1/s).
    digits : int

    Returns
    -------
    str
    """
    return ", ".join(z(v, digits) for v in sorted(np.asarray(values, dtype=complex), key=lambda w: (-w.real, w.imag)))


def table(headers, rows) -> str:
    """A Markdown table.

    Parameters
    ----------
    headers : sequence
    rows : sequence of sequences
        One cell per header.

    Returns
    -------
    str
    """
    out = "| " + " | ".join(str(h) for h in headers) + " |\n|" + "---|" * len(headers) + "\n"
    for r in rows:
        out += "| " + " | ".join(str(c) for c in r) + " |\n"
    return out


def command_options(params=None, scenario=None) -> str:
    """The ``--params``/``--scenario`` options of a command on these files, each only when given.

    Parameters
    ----------
    params, scenario : str or None
        The robot and scenario files as given.

    Returns
    -------
    str
        E.g. ``" --params robot.toml"``; "" for the embedded files.

    Examples
    --------
    >>> from udesmc.report.format import command_options
    >>> command_options("r.toml"), command_options()
    (' --params r.toml', '')
    """
    return "".join(f" {o} {v}" for o, v in (("--params", params), ("--scenario", scenario)) if v)


def with_options(text: str, options: str) -> str:
    """`text` with `options` (e.g. ``" --params robot.toml"``) after each backquoted ``udesmc CMD`` hint.

    The hints the lower layers write (``run `udesmc bound --solve` once``) name no file; a report or
    command on the user's robot adds its own ``--params``/``--scenario`` so that copying the hint runs
    that robot, not the paper's.

    Parameters
    ----------
    text : str
    options : str
        The options, each with its leading space; "" leaves `text` as it is.

    Returns
    -------
    str

    Examples
    --------
    >>> from udesmc.report.format import with_options
    >>> with_options("Not cached yet: run `udesmc bound --solve` once.", " --params r.toml")
    'Not cached yet: run `udesmc bound --params r.toml --solve` once.'
    """
    import re

    if not options:
        return text
    return re.sub(r"`udesmc ([a-z][a-z0-9-]*)(?![a-z0-9-]* --params)", lambda m: f"`udesmc {m.group(1)}{options}", text)


def run_cell(r) -> str:
    """One design's run under one profile in a table cell: largest entry / samples at the limit / torque TV; verdict.

    Parameters
    ----------
    r : udesmc.studies.sensors.ProfileRun

    Returns
    -------
    str
    """
    v = r.verdict
    word = "passes" if v.passes else (v.status if not v.stable else "not smooth")
    if v.stable and not v.smooth:
        word = "stable, not smooth"
    tv = r.tv_max_Nm
    tv_text = f"{tv / 1e3:.3g} kN m" if tv >= 1e3 else f"{tv:.3g} N m"
    return f"{r.largest_percent:.3g} % / {100 * r.at_limit_share:.0f} % / {tv_text}; {word}"
