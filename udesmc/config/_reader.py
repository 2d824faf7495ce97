"""One validation style for every TOML file of udesmc.

A :class:`Table` wraps one TOML table; each accessor checks a key's presence,
type and range and raises :class:`~udesmc.errors.ConfigError` naming the file,
the dotted key and the value. :meth:`Table.done` refuses unknown keys, so a
typo never passes silently.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..util import others_can_write

__all__ = ["Table", "read_toml", "read_input", "data_path", "file_error", "check_private_folder", "MAX_INPUT_BYTES"]

_MISSING = object()


def data_path(name: str) -> Path:
    """Path of a file shipped in ``udesmc/data/``.

    Parameters
    ----------
    name : str
        File name inside ``udesmc/data/`` (``""`` gives the folder itself).

    Returns
    -------
    Path
        The file's path in the installed package (it need not exist).

    Examples
    --------
    >>> from udesmc.config import data_path
    >>> data_path("gains.toml").name, data_path("gains.toml").is_file()
    ('gains.toml', True)
    """
    return Path(str(resources.files("udesmc") / "data" / name))


def read_toml(path: str | Path | None, default_name: str) -> tuple[dict, str]:
    """Read a TOML file (``None`` = the embedded default) and return (data, source name).

    Parameters
    ----------
    path : str, Path or None
        The file to read; None reads ``udesmc/data/<default_name>``.
    default_name : str
        Name of the embedded file read when `path` is None.

    Returns
    -------
    data : dict
        The parsed document.
    source : str
        The path read, as error messages name it.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable or not valid TOML.
    """
    path = data_path(default_name) if path is None else Path(path)
    source = str(path)
    try:
        text = read_input(path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise file_error(source, f"cannot read file ({exc})") from None
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise file_error(source, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise file_error(source, "not valid TOML here: its arrays or tables are nested too deeply") from None


#: the largest input file udesmc reads (bytes): the largest shipped file is a few kB; a bigger one is refused
#: before it is read whole (``/dev/zero`` included)
MAX_INPUT_BYTES = 1 << 20


def read_input(path: str | Path, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The content of an input file, refused when it holds more than `limit` bytes (read at most limit + 1).

    Parameters
    ----------
    path : str or Path
        The file.
    limit : int
        The most bytes allowed (default :data:`MAX_INPUT_BYTES`, 1 MiB).

    Returns
    -------
    bytes

    Raises
    ------
    ConfigError
        Naming the file: missing, a folder, unreadable, or larger than the limit (the message names it).

    Examples
    --------
    >>> from udesmc.config._reader import read_input
    >>> read_input("/dev/zero", limit=1000)
    Traceback (most recent call last):
    ...
    udesmc.errors.ConfigError: /dev/zero: larger than the 1000 bytes an input file may hold
    """
    source = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise file_error(source, "file not found") from None
    except IsADirectoryError:
        raise file_error(source, "is a folder, not a file") from None
    except OSError as exc:
        raise file_error(source, f"cannot read file ({exc.strerror or exc})") from None
    if len(data) > limit:
        shown = f"{limit >> 20} MiB" if limit % (1 << 20) == 0 else f"{limit} bytes"
        raise file_error(source, f"larger than the {shown} an input file may hold")
    return data


def packaged_or_file(key: str, packaged: dict, option: str, what: str, default_name: str):
    """A packaged entry by name, or a TOML file's table: what ``--sensors`` and ``--goals`` take.

    Parameters
    ----------
    key : str
        A packaged entry's name, or a file path.
    packaged : dict
        ``{name: entry}`` of the packaged file.
    option : str
        The option the key came from (for the error).
    what : str
        What an entry is (e.g. "profile").
    default_name : str
        The packaged file's name (:func:`read_toml`'s default).

    Returns
    -------
    (entry, None, None) or (None, dict, str)
        The packaged entry, or the file's data and its source.

    Raises
    ------
    ConfigError
        For a key that is neither a packaged name nor a ``.toml`` path or an existing file.
    """
    if key in packaged:
        return packaged[key], None, None
    path = Path(key)
    if path.suffix != ".toml" and not path.exists():
        raise ConfigError("", option, key, f"is neither a {what} ({', '.join(packaged)}) nor a TOML file")
    data, source = read_toml(path, default_name)
    return None, data, source


def file_error(source: str, reason: str) -> ConfigError:
    """A ConfigError about a whole file: the message reads ``FILE: reason`` (no key).

    Parameters
    ----------
    source : str
        The file.
    reason : str
        What is wrong with it.

    Returns
    -------
    ConfigError
        With ``source`` the file and an empty ``key``.
    """
    exc = ConfigError("", source, None, reason)
    exc.source, exc.key = source, ""
    return exc


def _nearest(name: str, candidates) -> str | None:
    """The candidate key closest to `name` (a likely typo), or None."""
    import difflib

    found = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return found[0] if found else None


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Table:
    """Checked access to one TOML table.

    Parameters
    ----------
    data : dict
        The parsed table.
    source : str
        File name used in error messages.
    prefix : str
        Dotted key of this table inside the file ("" at the top).

    Raises
    ------
    ConfigError
        If `data` is not a table; every accessor raises it for a missing key or a value of the
        wrong type or range.

    Examples
    --------
    >>> from udesmc.config._reader import Table
    >>> t = Table({"mass": 2.0, "shape": "sin"}, "arm.toml", "arms[0]")
    >>> t.number("mass", gt=0), t.string("shape", choices=("sin", "one_minus_cos"))
    (2.0, 'sin')
    >>> t.number("length", default=1.0)
    1.0
    >>> t.done()
    >>> Table({"mass": -2.0}, "arm.toml", "arms[0]").number("mass", gt=0)
    Traceback (most recent call last):
    ...
    udesmc.errors.ConfigError: arm.toml: arms[0].mass = -2.0: must be > 0
    """

    def __init__(self, data: Any, source: str, prefix: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(source, prefix or "<top>", data, "expected a table")
        self.data, self.source, self.prefix = data, source, prefix
        self._used: set[str] = set()

    # -- plumbing -------------------------------------------------------
    def key(self, name: str) -> str:
        """Dotted name of `name` inside this table.

        Parameters
        ----------
        name : str
            The key inside this table.

        Returns
        -------
        str
            ``"<prefix>.<name>"``, or `name` at the top of the file.
        """
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, value: Any, reason: str) -> ConfigError:
        """A ConfigError for key `name` of this table (returned, for the caller to raise).

        Parameters
        ----------
        name : str
            The key inside this table.
        value : object
            The offending value (None when missing).
        reason : str
            What is wrong with it.

        Returns
        -------
        ConfigError
        """
        return ConfigError(self.source, self.key(name), value, reason)

    def has(self, name: str) -> bool:
        """Whether the table has key `name` (the key is not marked as read).

        Parameters
        ----------
        name : str
            The key inside this table.

        Returns
        -------
        bool
        """
        return name in self.data

    def _get(self, name: str, default: Any):
        self._used.add(name)
        if name in self.data:
            return self.data[name]
        if default is _MISSING:
            near = _nearest(name, [k for k in self.data if k not in self._used])
            hint = f" (the table has {near!r}: a typo for {name!r}?)" if near else ""
            raise self.error(name, None, "missing key" + hint)
        return default

    def done(self) -> None:
        """Refuse keys that were never read (unknown keys, typos).

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        for name in self.data:
            if name not in self._used:
                near = _nearest(name, sorted(self._used))
                raise self.error(name, self.data[name], "unknown key" + (f"; did you mean {near!r}?" if near else ""))

    # -- scalars --------------------------------------------------------
    def _check_number(self, name: str, v: Any, *, gt=None, ge=None, lt=None, le=None) -> float:
        if not _is_number(v):
            raise self.error(name, v, "expected a number")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(name, v, "must be finite")
        if gt is not None and not v > gt:
            raise self.error(name, v, f"must be > {gt}")
        if ge is not None and not v >= ge:
            raise self.error(name, v, f"must be >= {ge}")
        if lt is not None and not v < lt:
            raise self.error(name, v, f"must be < {lt}")
        if le is not None and not v <= le:
            raise self.error(name, v, f"must be <= {le}")
        return v

    def number(self, name: str, default: Any = _MISSING, **bounds) -> float:
        """A finite float, optionally bounded (gt, ge, lt, le).

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        **bounds
            Any of ``gt``, ``ge``, ``lt``, ``le``: the value must be >, >=, <, <= it.

        Returns
        -------
        float

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        return self._check_number(name, v, **bounds)

    def integer(self, name: str, default: Any = _MISSING, *, ge=None, le=None) -> int:
        """An integer (not a bool), optionally bounded.

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        ge, le : int, optional
            Lower and upper bounds (inclusive).

        Returns
        -------
        int

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(name, v, "expected an integer")
        if ge is not None and v < ge:
            raise self.error(name, v, f"must be >= {ge}")
        if le is not None and v > le:
            raise self.error(name, v, f"must be <= {le}")
        return v

    def string(self, name: str, default: Any = _MISSING, *, choices=None) -> str:
        """A string, optionally one of `choices`.

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        choices : sequence of str, optional
            The allowed values.

        Returns
        -------
        str

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if not isinstance(v, str):
            raise self.error(name, v, "expected a string")
        if choices is not None and v not in choices:
            raise self.error(name, v, f"must be one of {', '.join(map(repr, choices))}")
        return v

    def boolean(self, name: str, default: Any = _MISSING) -> bool:
        """A TOML boolean (``true`` or ``false``).

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.

        Returns
        -------
        bool

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if not isinstance(v, bool):
            raise self.error(name, v, "expected true or false")
        return v

    # -- arrays ---------------------------------------------------------
    def numbers(self, name: str, default: Any = _MISSING, *, length=None, **bounds) -> tuple[float, ...]:
        """An array of finite floats (each checked against the bounds).

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        length : int, optional
            The required number of entries.
        **bounds
            Any of ``gt``, ``ge``, ``lt``, ``le``: the value must be >, >=, <, <= it.

        Returns
        -------
        tuple of float

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if not isinstance(v, list):
            raise self.error(name, v, "expected an array of numbers")
        if length is not None and len(v) != length:
            raise self.error(name, v, f"expected {length} numbers, got {len(v)}")
        out = []
        for i, item in enumerate(v):
            out.append(self._check_number(f"{name}[{i}]", item, **bounds))
        return tuple(out)

    def per_joint(self, name: str, n: int | None, default: Any = _MISSING, **bounds) -> tuple[float, ...] | float:
        """A number or an array of numbers, one per joint.

        With `n` given, a scalar is broadcast to `n` values and an array must
        have `n` entries; with `n` None a scalar is returned as a float and an
        array as a tuple.

        Parameters
        ----------
        name : str
            The key inside this table.
        n : int or None
            The number of joints K.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        **bounds
            Any of ``gt``, ``ge``, ``lt``, ``le``: the value must be >, >=, <, <= it.

        Returns
        -------
        tuple of float or float

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if _is_number(v):
            x = self._check_number(name, v, **bounds)
            return (x,) * n if n is not None else x
        self._used.discard(name)
        return self.numbers(name, default, length=n, **bounds)

    def table(self, name: str, default: Any = _MISSING) -> "Table":
        """A sub-table ``[name]``.

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.

        Returns
        -------
        Table
            Its keys are named ``"<prefix>.<name>.<key>"`` in errors.

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        return Table(v, self.source, self.key(name))

    def tables(self, name: str, default: Any = _MISSING, *, min_length=0, max_length=None) -> list["Table"]:
        """An array of tables ``[[name]]``.

        Parameters
        ----------
        name : str
            The key inside this table.
        default : object, optional
            Value used when the key is absent (checked like a given value); without it the key
            is required.
        min_length : int
            The fewest entries allowed.
        max_length : int, optional
            The most entries allowed (checked before any entry is read).

        Returns
        -------
        list of Table
            Named ``"<name>[i]"`` in errors.

        Raises
        ------
        ConfigError
            Naming the file, the dotted key and the value.
        """
        v = self._get(name, default)
        if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
            raise self.error(name, v if not isinstance(v, list) else "[...]", "expected an array of tables")
        if len(v) < min_length:
            raise self.error(name, v, f"needs at least {min_length} entr{'y' if min_length == 1 else 'ies'}")
        if max_length is not None and len(v) > max_length:
            raise self.error(name, f"<{len(v)} entries>", f"at most {max_length} allowed")
        return [Table(t, self.source, f"{self.key(name)}[{i}]") for i, t in enumerate(v)]


def check_private_folder(path: str | Path, what: str) -> None:
    """Refuse a folder whose content another user could write (a cache, a campaign store) before reading it.

    The rule is :func:`udesmc.util.others_can_write`'s (the campaign store's too): the folder must be owned by the
    current user (or by root), not writable by every user whatever its sticky bit (in a sticky folder another user
    cannot replace an entry, but can create one first), and group-writable only when its group holds no other user
    (a private group, as ``umask 002`` systems create them). A folder that does not exist passes.

    Parameters
    ----------
    path : str or Path
        The folder.
    what : str
        What it is, for the message (e.g. "the cache folder").

    Raises
    ------
    ConfigError
        Naming the folder, its owner or mode, and the command that makes it private.

    Examples
    --------
    >>> import os, tempfile
    >>> from udesmc.config import check_private_folder
    >>> tmp = tempfile.TemporaryDirectory()
    >>> check_private_folder(tmp.name, "the cache folder")           # mkdtemp makes it 0700: passes
    >>> os.chmod(tmp.name, 0o777)
    >>> check_private_folder(tmp.name, "the cache folder")
    Traceback (most recent call last):
    ...
    udesmc.errors.ConfigError: ...: the cache folder is writable by every user (mode 0777); make it private: chmod go-w ...
    >>> tmp.cleanup()
    """
    import stat

    path = Path(path)
    try:
        st = path.stat()
    except (FileNotFoundError, NotADirectoryError):      # not there (yet): nothing to trust or refuse
        return
    except OSError as exc:
        raise file_error(str(path), f"cannot check {what} ({exc.strerror})") from None
    why = others_can_write(path)                  # the one judgement (udesmc.util), shared with the campaign store
    if why is not None:
        fix = ("choose a folder of your own (a sticky folder such as /tmp is shared on purpose)"
               if st.st_mode & stat.S_ISVTX or why.startswith("owned") else f"make it private: chmod go-w {path}")
        raise file_error(str(path), f"{what} is {why}; {fix}")
