"""Small helpers every layer may use: atomic file writes, conversion to plain JSON data and the
object every ``.plot()`` returns.

Files are written to a temporary file in their destination folder and moved into place with
``os.replace``, so an interrupted or failed run never leaves a half-written file behind.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

__all__ = ["PlotResult", "atomic_write_bytes", "atomic_write_text", "others_can_write", "to_jsonable",
           "readable_scale"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically (tmp file in the same folder + os.replace).

    The parent folders are created; the file gets the permissions a new file gets under the
    current umask. On any failure the temporary file is removed and `path` is left as it was.

    Parameters
    ----------
    path : str or Path
        Destination file.
    data : bytes
        The complete new content.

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
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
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
        arrays and tuples become lists, a complex number ``[re, im]``, a dataclass the dict of its
        fields, NaN None and an infinity the string ``"inf"`` or ``"-inf"``. Other objects are
        returned as they are.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.util import to_jsonable
    >>> to_jsonable({"poles": np.array([-1 + 2j, -3.0]), 1: (np.float64(np.inf), np.nan, np.int64(2))})
    {'poles': [[-1.0, 2.0], [-3.0, 0.0]], '1': ['inf', None, 2]}
    """
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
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


def others_can_write(path: str | Path) -> str | None:
    """Why a user other than this process's can write `path` (a file or folder), or None if none can.

    Another user can write it when it is owned by another user (who can change its mode), when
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
    if st.st_uid != me:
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
