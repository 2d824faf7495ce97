"""Helpers shared by the subcommands: common options and JSON output."""

from __future__ import annotations

import json
import sys

import numpy as np

from ..util import to_jsonable

__all__ = ["add_common", "to_jsonable", "print_json", "print_table"]


def add_common(parser, params: bool = True, gains: bool = False, scenario: bool = False, json_flag: bool = True):
    """Add the options most subcommands share."""
    if params:
        parser.add_argument("--params", metavar="FILE", default=None,
                            help="robot parameter TOML file (default: the embedded dual arm)")
    if gains:
        parser.add_argument("--gains", metavar="FILE", default=None,
                            help="controller gains TOML file (default: the paper's Tables 2-4)")
    if scenario:
        parser.add_argument("--scenario", metavar="FILE", default=None,
                            help="scenario TOML file (default: the paper's study)")
    if json_flag:
        parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")


def print_json(obj) -> None:
    """Print one JSON document (and nothing else) on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def print_table(headers, rows, fmt="{:>12.6g}") -> None:
    """Print a plain text table on stdout."""
    widths = [max(12, len(h)) for h in headers]
    print("  ".join(h.rjust(w) for h, w in zip(headers, widths)))
    for row in rows:
        cells = []
        for v, w in zip(row, widths):
            cells.append((fmt.format(v) if isinstance(v, (int, float, np.floating)) else str(v)).rjust(w))
        print("  ".join(cells))
