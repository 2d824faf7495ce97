"""Helpers shared by the subcommands: common options, the configuration, output folders, JSON output."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import to_jsonable

__all__ = ["add_common", "sensor_profile", "to_jsonable", "print_json", "print_table", "check_output_dir", "resolve", "plain",
           "add_parser"]


def plain(text: str) -> str:
    """Docstring text as plain help text: reStructuredText roles and literals removed.

    Examples
    --------
    >>> from udesmc.cli._common import plain
    >>> plain("see :func:`udesmc.linear.design` and ``--tf``")
    'see udesmc.linear.design and --tf'
    """
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", text)
    return text.replace("``", "").replace("`", "")


def add_parser(sub, name: str, help: str, description: str | None = None):
    """A subcommand parser whose help text is printed as written (plain text, no reStructuredText)."""
    return sub.add_parser(name, help=help, description=plain(description or help),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def add_common(parser, params: bool = True, gains: bool = False, scenario: bool = False, json_flag: bool = True,
               designs: bool = False, sensors: str | None = None, sensors_repeat: bool = False):
    """Add the options most subcommands share (`sensors`: the ``--sensors`` option's default text, None: no
    option; `sensors_repeat`: the option may be given several times)."""
    if params:
        parser.add_argument("--params", metavar="FILE", default=None,
                            help="robot parameter TOML file (default: the embedded dual arm)")
    if scenario:
        parser.add_argument("--scenario", metavar="FILE", default=None,
                            help="scenario TOML file (default: the paper's study for the paper's robot, "
                                 "the derived scenario for any other robot)")
    if designs:
        parser.add_argument("--design", metavar="FILE", action="append", default=None, dest="design",
                            help="design TOML file (repeatable; a file with several designs gives all of them; "
                                 "default: the paper's Tables 2-4 for the paper's robot, the derived designs "
                                 "for any other robot)")
    if gains:
        parser.add_argument("--gains", metavar="FILE", default=None,
                            help="gains TOML file in the Tables 2-4 layout: its three controllers as designs "
                                 "gains-smc, gains-pd-ude, gains-smc-ude (the scenario's [controller] options, "
                                 "or the paper's, as their structure)")
    if sensors is not None:
        from ..config.sensors import profile_names

        parser.add_argument("--sensors", metavar="NAME|FILE", default=None, action="append" if sensors_repeat else "store",
                            help=("repeatable: " if sensors_repeat else "") + "joint-angle sensor profile: " + ", ".join(profile_names())
                                 + " (udesmc/data/sensors.toml), or a TOML file with its keys (noise, counts_per_rev, "
                                 f"delay, seed); default: {sensors}")
    if json_flag:
        parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")


def check_output_dir(path, option: str) -> Path:
    """Check, before any computing, that `path` is or can become a writable folder.

    A file, a folder where no file can be created, or a path whose nearest existing parent is a
    file or not writable is refused with one line naming the option and the path. Nothing is
    created: the probe file lives in the nearest existing folder and is removed at once.

    Raises
    ------
    ConfigError
        ``--out = 'x': is a file, not a folder`` and the like (exit 2).
    """
    p = Path(path)
    probe = p
    while not probe.exists():
        parent = probe.parent
        if parent == probe:
            break
        probe = parent
    if p.exists() and not p.is_dir():
        raise ConfigError("", option, str(path), "is a file, not a folder")
    if not probe.exists():
        raise ConfigError("", option, str(path), "cannot be created (no existing parent folder)")
    if not probe.is_dir():
        raise ConfigError("", option, str(path), f"cannot be created: {probe} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".udesmc-probe.", dir=probe)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        where = "is not writable" if probe == p else f"cannot be created: {probe} is not writable"
        raise ConfigError("", option, str(path), f"{where} ({exc.strerror or exc})") from None
    return p


def resolve(args, need_designs: bool = True):
    """The :class:`udesmc.studies.defaults.Configuration` of the command's options; prints its notice on stderr."""
    from ..studies.defaults import configuration

    cfg = configuration(getattr(args, "params", None), getattr(args, "scenario", None),
                        getattr(args, "design", None) or (), getattr(args, "gains", None), need_designs=need_designs)
    if cfg.notice:
        print(cfg.notice, file=sys.stderr)
    return cfg


def sensor_profile(args, default=None):
    """The :class:`udesmc.config.sensors.SensorProfile` of ``--sensors`` (`default` when it is not given).

    Parameters
    ----------
    args : argparse.Namespace
    default : str or None
        The profile name without the option; None: no profile (the scenario's own ``[sensors]``).

    Returns
    -------
    SensorProfile or None

    Raises
    ------
    ConfigError
        For an unknown name or a bad file.
    """
    from ..config.sensors import load_sensor_profile

    value = getattr(args, "sensors", None) or default
    if isinstance(value, list):
        value = value[0]
    return None if value is None else load_sensor_profile(value)


def print_json(obj) -> None:
    """Print one JSON document (and nothing else) on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def table_lines(headers, rows, fmt="{:.6g}") -> list[str]:
    """A plain text table as lines, each column as wide as its widest cell (at least 12 characters)."""
    cells = [[(fmt.format(v) if isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) else str(v))
              for v in row] for row in rows]
    widths = [max([12, len(h)] + [len(r[i]) for r in cells if i < len(r)]) for i, h in enumerate(headers)]
    out = ["  ".join(h.rjust(w) for h, w in zip(headers, widths))]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    return out


def print_table(headers, rows, fmt="{:.6g}") -> None:
    """Print a plain text table on stdout (:func:`table_lines`)."""
    for line in table_lines(headers, rows, fmt):
        print(line)


def on_terminal(stream=None) -> bool:
    """Whether `stream` (default stderr) is a terminal: progress bars only there, plain lines elsewhere."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
