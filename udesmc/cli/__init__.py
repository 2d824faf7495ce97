"""The ``udesmc`` command line: argument parsing and printing only.

Every number printed comes from the library. Each subcommand lives in a module
``udesmc.cli.<name>`` with ``register(subparsers)``. User errors print one line
on stderr and exit with code 2; a failed verification exits with 3, a diverged
simulation with 4.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import UdesmcError

__all__ = ["main", "COMMANDS"]

COMMANDS = ("init", "model", "design", "verify_eq39", "simulate", "report", "blocks", "bound", "campaign",
            "tune")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="udesmc",
        description="UDE + sliding-mode control of multi-arm free-floating space manipulators: "
                    "model, linear analysis, nonlinear verification, reports.")
    from .._version import __version__
    parser.add_argument("--version", action="version", version=f"udesmc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # a command whose module is not part of this build
            raise
        module.register(sub)
    return parser


def _on_interrupt(signum, frame):
    """Ctrl-C: silence the libraries' logging first (a Dask client shutting down under an interrupt logs its event
    loop's errors, which are not the user's), then interrupt as Python does."""
    import logging

    logging.disable(logging.CRITICAL)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success, 2 for a user error, 3 for a failed verification, 4 for a diverged
        simulation, 130 when interrupted.
    """
    import signal
    import threading

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, _on_interrupt)
    try:
        return int(args.func(args) or 0)
    except UdesmcError as exc:
        print(f"udesmc: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("udesmc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
