"""Exceptions that udesmc raises for user errors and failed checks.

Every error a user can cause (a bad file, a bad gain, a diverging run) is a
:class:`UdesmcError`; the command line prints its message and exits with
:attr:`UdesmcError.exit_code`, never with a traceback.
"""

from __future__ import annotations

__all__ = [
    "UdesmcError",
    "ConfigError",
    "DesignError",
    "SimulationDiverged",
    "VerificationFailed",
    "EXIT_USER_ERROR",
    "EXIT_VERIFICATION_FAILED",
    "EXIT_DIVERGED",
    "MAX_SHOWN",
    "shorten",
]

EXIT_USER_ERROR = 2
EXIT_VERIFICATION_FAILED = 3
EXIT_DIVERGED = 4


#: the longest value an error message shows (a longer one is cut, its length said)
MAX_SHOWN = 200


def shorten(text: str, limit: int = MAX_SHOWN) -> str:
    """`text` cut to about `limit` characters, saying how long it was, so an error message stays one short line.

    Parameters
    ----------
    text : str
        What the message shows (a value's repr, a file name).
    limit : int
        The most characters kept.

    Returns
    -------
    str

    Examples
    --------
    >>> from udesmc.errors import shorten
    >>> shorten("[" + "1.0, " * 1000 + "]", 20)
    '[1.0, 1.0, 1.0, 1.0,... (5002 characters)'
    """
    text = " ".join(str(text).split())             # one line: no newline from a multi-line value
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class UdesmcError(Exception):
    """Base class of the errors a user can cause; the CLI exits with `exit_code`."""

    exit_code = EXIT_USER_ERROR


class ConfigError(UdesmcError, ValueError):
    """A configuration file or value is invalid.

    The message reads ``"<source>: <key> = <value>: <reason>"``.

    Parameters
    ----------
    source : str
        The file the value came from, or "" for a function argument or a command-line option (the key names it).
    key : str
        Dotted key of the offending value, e.g. ``"arms[1].links[0].mass"``.
    value : object
        The offending value (``None`` when the key is missing).
    reason : str
        What is wrong with it.

    Examples
    --------
    >>> from udesmc.errors import ConfigError
    >>> str(ConfigError("robot.toml", "base.mass", -1.0, "must be > 0"))
    'robot.toml: base.mass = -1.0: must be > 0'
    """

    def __init__(self, source: str, key: str, value: object, reason: str):
        self.source, self.key, self.value, self.reason = source, key, value, reason
        where = f"{source}: " if source else ""
        shown = "" if value is None else f" = {shorten(repr(value))}"
        super().__init__(f"{where}{key}{shown}: {reason}")


class DesignError(UdesmcError, ValueError):
    """A design request (poles, gains, time constants) cannot be met."""


class SimulationDiverged(UdesmcError, RuntimeError):
    """A simulation left its stated bounds or produced a non-finite state.

    The partial result up to the failure is kept in :attr:`partial`.

    Parameters
    ----------
    message : str
        What diverged, shown to the user.
    time : float
        Simulation time of the failure (s).
    state : ndarray, optional
        The state at the failure (e.g. ``(q, qd)``), for diagnosis.
    partial : object, optional
        The result logged up to the failure (a ``Study`` or a ``TrackingResult``), or None.

    Examples
    --------
    >>> from udesmc.errors import SimulationDiverged, EXIT_DIVERGED
    >>> err = SimulationDiverged("joint 2 left |theta| <= 10 rad", time=3.2)
    >>> err.time, err.exit_code == EXIT_DIVERGED, err.partial is None
    (3.2, True, True)
    """

    exit_code = EXIT_DIVERGED

    def __init__(self, message: str, time: float, state=None, partial=None):
        super().__init__(message)
        self.time = time
        self.state = state
        self.partial = partial


class VerificationFailed(UdesmcError):
    """A numerical verification did not confirm its claim."""

    exit_code = EXIT_VERIFICATION_FAILED
