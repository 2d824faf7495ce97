"""Small helpers every layer may use: atomic file writes, conversion to plain JSON data (every result's
``to_dict()``, :class:`ToDict`) and the object every ``.plot()`` returns.

Files are written to a temporary file in their destination folder and moved into place with
``os.replace``, so an interrupted or failed run never leaves a half-written file behind.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import asdict, fields, is_dataclass
from pathlib import Path

import numpy as np

__all__ = ["PlotResult", "ToDict", "UntrustedData", "CacheWarning", "atomic_write_bytes", "atomic_write_files",
           "atomic_write_text", "dump_data", "libm",
           "load_data", "others_can_write", "to_jsonable", "readable_scale"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes, mode: int | None = None) -> None:
    """Write `data` to `path` atomically (tmp file in the same folder + os.replace).

    The parent folders are created; the file gets the permissions a new file gets under the
    current umask (or `mode` under it). On any failure the temporary file is removed and `path` is left as it was.

    Parameters
    ----------
    path : str or Path
        Destination file.
    data : bytes
        The complete new content.
    mode : int, optional
        Permissions before the umask (default 0o666); e.g. 0o600 for a file nobody else may read or write.

    Raises
    ------
    OSError
        If the folder cannot be created or the file cannot be written or moved into place.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from udesmc.util import atomic_write_bytes
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = pathlib.Path(tmp.name) / "sub" / "x.bin"
    >>> atomic_write_bytes(path, b"udesmc")
    >>> path.read_bytes(), [p.name for p in path.parent.iterdir()]    # no temporary file left
    (b'udesmc', ['x.bin'])
    >>> tmp.cleanup()
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, (0o666 if mode is None else mode) & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            raise type(exc)(exc.errno, exc.strerror, str(path)) from exc    # name the file (a full disk does not)
        raise


def atomic_write_files(files: dict) -> None:
    """Write several files so that either all of them are replaced or none is (e.g. a design and its record).

    Every content is written to a temporary file beside its destination first (where a full disk or a
    permission fails, and then nothing has changed); only then are they moved into place, which needs no space.

    Parameters
    ----------
    files : dict of (str or Path) -> bytes
        {destination: complete new content}, moved into place in this order.

    Raises
    ------
    OSError
        If a file cannot be written (no destination changed then; the temporary files are removed).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from udesmc.util import atomic_write_files
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write_files({tmp / "a.toml": b"a", tmp / "a.json": b"{}"})
    >>> sorted(p.name for p in tmp.iterdir())
    ['a.json', 'a.toml']
    >>> import shutil; shutil.rmtree(tmp)
    """
    staged = []
    try:
        for path, data in files.items():
            path = Path(path)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.staged")
            try:
                atomic_write_bytes(tmp, data)
            except OSError as exc:                 # named as the user knows it
                if exc.errno is None:
                    raise
                raise type(exc)(exc.errno, exc.strerror, str(path)) from exc
            staged.append((tmp, path))
        for tmp, path in staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 text atomically (see :func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or Path
        Destination file.
    text : str
        The complete new content, encoded as UTF-8.

    Raises
    ------
    OSError
        If the file cannot be written or moved into place.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


def to_jsonable(obj):
    """Convert numpy arrays/scalars, complex numbers ([re, im]) and dataclasses to plain JSON data.

    Parameters
    ----------
    obj : object
        Any nesting of dicts, lists, tuples, dataclass instances, numpy arrays and scalars,
        complex numbers and plain Python values.

    Returns
    -------
    object
        The same data made of dict (string keys), list, float, int, bool, str and None only:
        arrays and tuples become lists, a complex number ``[re, im]``, a dataclass its ``to_dict()``
        (:class:`ToDict`'s, or one of its own) or else the dict of its fields, a path its text, NaN None and
        an infinity the string ``"inf"`` or ``"-inf"``. Other objects are returned as they are.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.util import to_jsonable
    >>> to_jsonable({"poles": np.array([-1 + 2j, -3.0]), 1: (np.float64(np.inf), np.nan, np.int64(2))})
    {'poles': [[-1.0, 2.0], [-3.0, 0.0]], '1': ['inf', None, 2]}
    """
    if isinstance(obj, ToDict) and not isinstance(obj, type):
        return obj.to_dict()
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(obj.to_dict() if callable(getattr(obj, "to_dict", None)) else asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return obj


class ToDict:
    """The one ``to_dict()`` of udesmc's results: a dataclass that inherits it gives its fields as plain JSON data.

    ``to_dict()`` is :func:`to_jsonable` of the result's document: by default every field by name; a nested
    result gives its own ``to_dict()``, arrays and tuples become lists, NaN None, an infinity ``"inf"``, so
    ``json.dumps(result.to_dict(), allow_nan=False)`` holds. A result whose document has another shape (keys
    with units, derived values, a field left out because it is not data, e.g. a robot model or a figure)
    returns that document from ``_dict_fields()``; the conversion stays here.

    Examples
    --------
    >>> import json
    >>> from dataclasses import dataclass
    >>> import numpy as np
    >>> from udesmc.util import ToDict
    >>> @dataclass
    ... class Peak(ToDict):
    ...     joint: int
    ...     value: np.ndarray
    >>> d = Peak(2, np.array([0.5, np.inf])).to_dict()
    >>> d, json.dumps(d, allow_nan=False)
    ({'joint': 2, 'value': [0.5, 'inf']}, '{"joint": 2, "value": [0.5, "inf"]}')
    """

    __slots__ = ()

    def _dict_fields(self) -> dict:
        """The document before conversion: every dataclass field by name (a result overrides it for another shape)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict:
        """Plain JSON data of the result (:func:`to_jsonable` of its fields; units in the key names).

        Returns
        -------
        dict
            Made of dict, list, float, int, bool, str and None only.
        """
        return to_jsonable(self._dict_fields())


class PlotResult:
    """What every ``.plot()`` of udesmc returns: the figure, its axes and their lines.

    Computation and drawing are separate in udesmc (a result object first, its ``.plot()``
    second); the drawing hands back this object so a caller can adjust the axes or save the
    figure, the way ``control.ControlPlot`` does for python-control's plots.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure that was drawn.
    axes : sequence of matplotlib.axes.Axes, optional
        The panels that carry the data, in the order the plot documents (e.g. one per joint);
        default: every Axes of `figure`, in the order they were added.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    axes : numpy.ndarray of matplotlib.axes.Axes
        The panels, one-dimensional.
    lines : numpy.ndarray of list of matplotlib.lines.Line2D
        ``lines[i]`` is the list of lines drawn in ``axes[i]`` when the plot was made
        (filled areas and markers drawn with ``scatter`` are not lines and are not listed).

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from udesmc.util import PlotResult
    >>> fig = Figure()
    >>> ax = fig.subplots()
    >>> _ = ax.plot([0.0, 1.0], [0.0, 2.0])
    >>> out = PlotResult(fig)
    >>> out.figure is fig, out.axes.shape, len(out.lines[0])
    (True, (1,), 1)
    """

    def __init__(self, figure, axes=None):
        self.figure = figure
        panels = list(figure.axes if axes is None else axes)
        self.axes = np.empty(len(panels), dtype=object)
        self.axes[:] = panels
        self.lines = np.empty(len(panels), dtype=object)
        for i, ax in enumerate(panels):
            self.lines[i] = list(ax.get_lines())

    def savefig(self, *args, **kwargs):
        """Save the figure: ``self.figure.savefig(*args, **kwargs)``.

        Parameters
        ----------
        *args, **kwargs
            Passed to :meth:`matplotlib.figure.Figure.savefig` (file name or file object,
            ``format``, ``dpi``, ``metadata``, ...).
        """
        self.figure.savefig(*args, **kwargs)

    def __repr__(self) -> str:
        return f"PlotResult(figure={self.figure!r}, {len(self.axes)} axes)"


def readable_scale(axis, values, *, decade: float = 10.0) -> str:
    """Give a matplotlib axis (``ax.xaxis`` or ``ax.yaxis``) a scale whose ticks can be read.

    A log scale over less than a decade shows one tick or none (and matplotlib prints it as
    ``8x10^0``); such a range gets a linear scale. A wider one gets a log scale with ticks at 1, 2
    and 5 of each decade, printed as plain numbers.

    Parameters
    ----------
    axis : matplotlib.axis.Axis
    values : array_like
        The data the axis shows (non-finite and non-positive values are ignored).
    decade : float
        The span (max / min) from which a log scale is used.

    Returns
    -------
    str
        "log" or "linear", the scale set.
    """
    from matplotlib.ticker import LogLocator, MaxNLocator, NullFormatter, ScalarFormatter

    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    setter = axis.axes.set_xscale if axis is axis.axes.xaxis else axis.axes.set_yscale
    if v.size == 0 or v.max() / v.min() < decade:
        setter("linear")
        axis.set_major_locator(MaxNLocator(nbins=6))
        return "linear"
    setter("log")
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    axis.set_major_formatter(fmt)
    axis.set_minor_formatter(NullFormatter())
    return "log"


def libm(f):
    """`f`, a function of the C library (``math.sin``, ``math.exp``), applied elementwise to an array.

    numpy's own ``sin``, ``cos``, ``exp`` and ``power`` take other SIMD code on another CPU (AVX-512 or not)
    and differ in the last bit, which a run under an encoder turns into another trajectory; what a run is
    built from is computed with the C library's functions instead (the same on every x86-64 machine).

    Parameters
    ----------
    f : callable
        A function of one float returning a float.

    Returns
    -------
    callable
        ``x -> ndarray`` of ``f`` at every element of ``x`` (same shape, float).

    Examples
    --------
    >>> import math
    >>> from udesmc.util import libm
    >>> libm(math.exp)([[0.0, 1.0]]).tolist() == [[1.0, math.e]]
    True
    """
    u = np.frompyfunc(f, 1, 1)
    return lambda x: np.asarray(u(np.asarray(x, dtype=float)), dtype=float)


def others_can_write(path: str | Path) -> str | None:
    """Why a user other than this process's can write `path` (a file or folder), or None if none can.

    Another user can write it when it is owned by another user but root (who can change its mode), when
    its mode lets every user write it (o+w), or when it lets its group write it (g+w) and that group
    holds a user other than this one (a private group of one user, common with umask 002, is not
    another user). What the caller refuses it for (a campaign store, a cache folder) is theirs to say.

    Parameters
    ----------
    path : str or Path
        An existing file or folder (not followed through a last symbolic link: its target is judged).

    Returns
    -------
    str or None
        The reason, naming the owner, the mode and the group, e.g. ``"writable by every user (mode
        0777)"``; None when only this user (and root) can write it.

    Raises
    ------
    OSError
        If `path` cannot be examined (e.g. it does not exist).

    Examples
    --------
    >>> import os, tempfile
    >>> from udesmc.util import others_can_write
    >>> d = tempfile.mkdtemp()
    >>> os.chmod(d, 0o700); others_can_write(d) is None
    True
    >>> os.chmod(d, 0o777); others_can_write(d)
    'writable by every user (mode 0777)'
    >>> os.rmdir(d)
    """
    import grp
    import pwd
    import stat

    st = os.stat(path)
    mode = stat.S_IMODE(st.st_mode)
    me = os.geteuid()
    if st.st_uid not in (me, 0):                   # root can write anything anyway: owning is no more
        try:
            owner = pwd.getpwuid(st.st_uid).pw_name
        except KeyError:
            owner = str(st.st_uid)
        return f"owned by another user ({owner}, mode {mode:04o})"
    if mode & stat.S_IWOTH:
        return f"writable by every user (mode {mode:04o})"
    if mode & stat.S_IWGRP:
        try:
            group = grp.getgrgid(st.st_gid)
            name, members = group.gr_name, set(group.gr_mem)
        except KeyError:
            return f"writable by its group {st.st_gid}, which this system does not name (mode {mode:04o})"
        members |= {p.pw_name for p in pwd.getpwall() if p.pw_gid == st.st_gid}
        try:
            members.discard(pwd.getpwuid(me).pw_name)
        except KeyError:
            pass
        if members:
            shown = ", ".join(sorted(members)[:3]) + (", ..." if len(members) > 3 else "")
            return f"writable by its group {name}, which holds other users ({shown}; mode {mode:04o})"
    return None


# --- data read back from disk: arrays and JSON, never code ----------------------------------------------------------

class UntrustedData(ValueError):
    """A file read back (a cache entry, a checkpoint) is not what was written: corrupt, foreign or of another format.

    The caller computes the value again (a cache) or refuses it in one line (a checkpoint); nothing in such a file
    is ever run.
    """


#: the format tag of :func:`dump_data` files
DATA_FORMAT = "udesmc-data-1"
_MAX_JSON = 64 << 20


def _checksum(meta: bytes, arrays: list) -> str:
    h = hashlib.sha256(meta)
    for a in arrays:
        h.update(f"|{a.dtype.str}|{a.shape}|".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _class_name(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _allowed_class(name: str):
    """The dataclass or Enum `name` ("module:qualname") of the udesmc package; anything else is refused."""
    import enum
    import importlib

    module, _, qual = name.partition(":")
    if not (module == "udesmc" or module.startswith("udesmc.")) or not qual:
        raise UntrustedData(f"class {name[:80]!r} is not one of udesmc's")
    try:
        obj = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UntrustedData(f"class {name[:80]!r} does not exist") from exc
    if not isinstance(obj, type) or not (is_dataclass(obj) or issubclass(obj, enum.Enum)):
        raise UntrustedData(f"{name[:80]!r} is not a data class")
    return obj


def dump_data(value, context: dict | None = None) -> bytes:
    """`value` as bytes that cannot run code when read: a ``.npz`` of its arrays and one JSON document, with the
    SHA-256 of both inside (read it back with :func:`load_data`).

    Parameters
    ----------
    value : object
        Any nesting of None, bool, int, float, complex, str, list, tuple, dict, numpy arrays (not of objects) and
        scalars, and instances of udesmc's dataclasses and enums (their fields are stored, not their cached
        properties).
    context : dict, optional
        ``{name: object}`` of objects that are not data (a scenario set-up with its robot): an object met that *is*
        one of them is stored as a reference to its name, a dataclass of the same class as one of them as that
        object with the fields that differ. :func:`load_data` must be given the same names.

    Returns
    -------
    bytes
        The content of a ``.npz`` file.

    Raises
    ------
    TypeError
        If `value` holds an object of another kind.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.util import dump_data, load_data
    >>> back = load_data(dump_data({"x": np.arange(3.0), "why": ("a", 1 + 2j, None)}))
    >>> back["x"], back["why"]
    (array([0., 1., 2.]), ('a', (1+2j), None))
    """
    import enum
    import io
    import json

    context = dict(context or {})
    by_id = {id(v): k for k, v in context.items()}
    by_class = {type(v): k for k, v in context.items() if is_dataclass(v)}
    arrays: list = []

    def enc(v):
        if id(v) in by_id:
            return {"ref": by_id[id(v)]}
        if isinstance(v, (np.ndarray, np.generic)):     # first: np.float64 is a float too, and kept as it is
            a = np.asarray(v)
            if a.dtype.hasobject:
                return {"objects": [enc(x) for x in a.ravel().tolist()], "shape": list(a.shape)}
            arrays.append(a)
            return {"array": len(arrays) - 1, "scalar": isinstance(v, np.generic)}
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, int) and not isinstance(v, enum.Enum):
            return v
        if isinstance(v, float):
            return v if math.isfinite(v) else {"float": repr(v)}
        if isinstance(v, complex):
            return {"complex": [enc(v.real), enc(v.imag)]}
        if isinstance(v, list):
            return [enc(x) for x in v]
        if isinstance(v, tuple):
            return {"tuple": [enc(x) for x in v]}
        if isinstance(v, dict):
            return {"dict": [[enc(k), enc(x)] for k, x in v.items()]}
        if isinstance(v, enum.Enum):
            _allowed_class(_class_name(type(v)))
            return {"enum": _class_name(type(v)), "value": enc(v.value)}
        if is_dataclass(v) and not isinstance(v, type):
            from dataclasses import fields

            if type(v) in by_class:                  # a variant of a context object: only the fields that differ
                base = context[by_class[type(v)]]
                return {"replace": by_class[type(v)],
                        "fields": {f.name: enc(getattr(v, f.name)) for f in fields(v)
                                   if getattr(v, f.name) is not getattr(base, f.name)}}
            name = _class_name(type(v))
            try:
                _allowed_class(name)
            except UntrustedData as exc:
                raise TypeError(f"cannot store {name}: {exc}") from None
            return {"dataclass": name, "fields": {f.name: enc(getattr(v, f.name)) for f in fields(v)}}
        raise TypeError(f"cannot store an object of type {_class_name(type(v))}")

    meta = json.dumps({"format": DATA_FORMAT, "value": enc(value)}, allow_nan=False).encode()
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(meta, dtype=np.uint8),
             checksum=np.frombuffer(_checksum(meta, arrays).encode(), dtype=np.uint8),
             **{f"a{i}": a for i, a in enumerate(arrays)})
    return buf.getvalue()


def load_data(data: bytes, context: dict | None = None):
    """The value :func:`dump_data` stored, after its checksum matched; nothing read is run.

    Parameters
    ----------
    data : bytes
        The content of the file.
    context : dict, optional
        The objects :func:`dump_data` was given under the same names.

    Returns
    -------
    object

    Raises
    ------
    UntrustedData
        If the bytes are not such a file, its checksum does not match, or it names a class that is not one of
        udesmc's dataclasses or a context object not given.
    """
    import dataclasses
    import io
    import json
    import zipfile

    context = dict(context or {})
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            names = set(z.files)
            if not {"meta", "checksum"} <= names or len(names) > 2 + (1 << 20):
                raise UntrustedData("not a udesmc data file")
            meta = z["meta"]
            if meta.dtype != np.uint8 or meta.ndim != 1 or meta.size > _MAX_JSON:
                raise UntrustedData("not a udesmc data file")
            meta = meta.tobytes()
            arrays = [z[f"a{i}"] for i in range(len(names) - 2)]
            stored = z["checksum"].tobytes().decode("ascii")
    except UntrustedData:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise UntrustedData(f"unreadable ({type(exc).__name__})") from None
    if _checksum(meta, arrays) != stored:
        raise UntrustedData("its checksum does not match its content")
    try:
        doc = json.loads(meta)
    except (ValueError, RecursionError) as exc:
        raise UntrustedData(f"unreadable ({type(exc).__name__})") from None
    if not isinstance(doc, dict) or doc.get("format") != DATA_FORMAT:
        raise UntrustedData("not a udesmc data file of this format")

    def dec(v):
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, list):
            return [dec(x) for x in v]
        if not isinstance(v, dict) or len(v) == 0:
            raise UntrustedData("malformed")
        if "ref" in v:
            if v["ref"] not in context:
                raise UntrustedData(f"refers to {str(v['ref'])[:40]!r}, which was not given")
            return context[v["ref"]]
        if "float" in v:
            if v["float"] not in ("inf", "-inf", "nan"):
                raise UntrustedData("malformed float")
            return float(v["float"])
        if "complex" in v:
            re, im = v["complex"]
            return complex(dec(re), dec(im))
        if "array" in v:
            i = v["array"]
            if not isinstance(i, int) or not 0 <= i < len(arrays):
                raise UntrustedData("malformed array reference")
            return arrays[i][()] if v.get("scalar") else arrays[i]
        if "objects" in v:
            a = np.empty(len(v["objects"]), dtype=object)
            a[:] = [dec(x) for x in v["objects"]]
            return a.reshape(v["shape"])
        if "tuple" in v:
            return tuple(dec(x) for x in v["tuple"])
        if "dict" in v:
            return {_hashable(dec(k)): dec(x) for k, x in v["dict"]}
        if "enum" in v:
            return _allowed_class(v["enum"])(dec(v["value"]))
        if "replace" in v:
            if v["replace"] not in context:
                raise UntrustedData(f"refers to {str(v['replace'])[:40]!r}, which was not given")
            return dataclasses.replace(context[v["replace"]], **{k: dec(x) for k, x in v["fields"].items()})
        if "dataclass" in v:
            cls = _allowed_class(v["dataclass"])
            known = {f.name for f in dataclasses.fields(cls)}
            given = v["fields"]
            if set(given) != known:
                raise UntrustedData(f"{v['dataclass'][:80]} has other fields")
            obj = cls.__new__(cls)                 # as pickle restores an object: its fields, no __init__
            for k, x in given.items():
                object.__setattr__(obj, k, dec(x))
            return obj
        raise UntrustedData("malformed")

    try:
        return dec(doc.get("value"))
    except UntrustedData:
        raise
    except (TypeError, ValueError, KeyError, RecursionError) as exc:
        raise UntrustedData(f"malformed ({type(exc).__name__})") from None


def _hashable(k):
    if isinstance(k, list):
        raise UntrustedData("malformed dict key")
    return k


class CacheWarning(UserWarning):
    """A cache entry failed its check and was computed again, or could not be written (the result stands)."""
