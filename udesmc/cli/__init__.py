"""The ``udesmc`` command line: argument parsing and printing only.

Every number printed comes from the library. Each subcommand lives in a module
``udesmc.cli.<name>`` with ``register(subparsers)``. User errors print one line
on stderr and exit with code 2; a failed verification exits with 3, a diverged
simulation (or a numerically singular one) with 4. What the system refuses (a full
disk, a permission, memory) is one line too, exit 1; Ctrl-C and SIGTERM print
``udesmc: interrupted`` and exit 130 and 143. A traceback is printed only with
``--debug`` or ``UDESMC_DEBUG=1`` (for a bug report); warnings are one line each.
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
    parser.add_argument("--debug", action="store_true",
                        help="on an error, print the Python traceback too (for a bug report; or set UDESMC_DEBUG=1)")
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


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C (the same clean-up), with its own exit code."""


def _on_interrupt(signum, frame):
    """Ctrl-C or SIGTERM: silence the libraries' logging first (a Dask client shutting down under an interrupt logs
    its event loop's errors, which are not the user's), then interrupt as Python does."""
    import logging
    import signal

    logging.disable(logging.CRITICAL)
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings on stderr as one line each (no source line under them)."""
    text = " ".join(str(message).split())
    print(text if text.startswith("udesmc:") else f"udesmc: warning: {text}", file=file or sys.stderr)


def _system_error(exc: BaseException) -> str:
    """One line for what the system refused: the operation's file and reason, not a traceback."""
    import errno

    from ..errors import shorten

    if isinstance(exc, MemoryError):
        return "out of memory" + (f" ({shorten(str(exc), 120)})" if str(exc) else "") + "; give a smaller problem"
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        why = exc.strerror or str(exc) or type(exc).__name__
        hint = {errno.ENOSPC: "; free some space (or choose another --out or UDESMC_CACHE_DIR)",
                errno.EDQUOT: "; free some space", errno.EACCES: "", errno.EROFS: ""}.get(exc.errno, "")
        return shorten(f"{where}{why}", 400) + hint
    return shorten(f"{type(exc).__name__}: {exc}", 400)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or the exit code of the failure (2 user error, 3 failed verification, 4 diverged, 1 refused by the
        system, 130 interrupted, 143 terminated).
    """
    import signal
    import threading
    import traceback
    import warnings

    import numpy as np

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    debug = bool(getattr(args, "debug", False)) or os.environ.get("UDESMC_DEBUG", "").strip() not in ("", "0")
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, _on_interrupt)
    shown = warnings.showwarning
    if not debug:
        warnings.showwarning = _one_line_warning

    def fail(message: str, code: int) -> int:
        if debug:
            traceback.print_exc()
        print(f"udesmc: error: {message}", file=sys.stderr)
        return code

    try:
        return int(args.func(args) or 0)
    except UdesmcError as exc:
        from ..errors import shorten

        return fail(shorten(str(exc), 2000), exc.exit_code)
    except Terminated:
        print("udesmc: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("udesmc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except (OSError, MemoryError) as exc:
        return fail(_system_error(exc), 1)
    except np.linalg.LinAlgError as exc:
        from ..errors import EXIT_DIVERGED

        return fail(f"numerically singular: {_system_error(exc)} (a gain, pole or time constant far out of range?)",
                    EXIT_DIVERGED)
    finally:
        warnings.showwarning = shown
        for sig, handler in previous.items():
            signal.signal(sig, handler)
