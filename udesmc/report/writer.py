"""Atomic file writing and the report's section container.

Everything is computed and rendered in memory first; the report folder is then
replaced whole (:func:`replace_folder`): the files are written into a hidden
sibling folder holding the old report's other files too, which is swapped in at
once, so an interrupted or failed run leaves either the old report or the new
one, never a mix, and no temporary file inside it.
"""

from __future__ import annotations

import ctypes
import io
import json
import os
import pickle
import shutil
import signal
import stat
import sys
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..util import atomic_write_bytes, atomic_write_text, to_jsonable  # the first two re-exported: the writer API

__all__ = ["Section", "atomic_write_bytes", "atomic_write_text", "figure_png_bytes", "figure_ref", "render_figures",
           "fork_call", "ForkedCall", "ChildFailed", "detach_figures", "JSON_DIGITS", "PERCENT_DECIMALS", "report_json",
           "replace_folder"]

#: Significant digits of every float in the report's JSON files (:func:`report_json`). Six carry every digit the
#: Markdown prints (at most six: "1028.36" of a Table 5 row; "{:.4g}" elsewhere) and drop the last ten digits of a
#: double, where the machine shows: BLAS kernels, thread counts and SIMD paths change the linear analysis by 1e-16
#: to 1e-12 relative and, amplified by the closed loops, the simulated results by up to 4e-10 relative, so a value
#: rounds the same on every machine unless it lies that close to a rounding boundary (about one value in 10^4).
JSON_DIGITS = 6
#: A percentage (a float under a key that names "percent") is also written to at most this many decimals (1e-6
#: percentage points): a run's small entries (its tracking-phase errors of 1e-3 %) carry the simulation's absolute
#: rounding noise, which relative digits would show.
PERCENT_DECIMALS = 6


def _rounded(obj, percent: bool = False):
    """`obj` (JSON-ready data) with every float at :data:`JSON_DIGITS` significant digits (and percentages at
    :data:`PERCENT_DECIMALS` decimals at most)."""
    if isinstance(obj, float):
        if percent:
            obj = round(obj, PERCENT_DECIMALS)
        return float(f"{obj:.{JSON_DIGITS}g}")
    if isinstance(obj, dict):
        return {k: _rounded(v, percent or "percent" in k) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_rounded(v, percent) for v in obj]
    return obj


def report_json(data) -> bytes:
    """The report's JSON text of `data`: :func:`udesmc.util.to_jsonable`, every float at :data:`JSON_DIGITS`
    significant digits (a percentage also at :data:`PERCENT_DECIMALS` decimals at most), indented by two, UTF-8,
    with a final newline.

    Parameters
    ----------
    data : object
        Anything :func:`udesmc.util.to_jsonable` takes.

    Returns
    -------
    bytes

    Raises
    ------
    ValueError
        If the data holds a value JSON cannot carry after :func:`udesmc.util.to_jsonable` (a NaN left as such).

    Examples
    --------
    >>> import json
    >>> from udesmc.report.writer import report_json
    >>> json.loads(report_json({"x": 1.0 / 3.0, "n": 3, "inf": float("inf"), "row_percent": [1234.56789, 2e-4 / 3]}))
    {'x': 0.333333, 'n': 3, 'inf': 'inf', 'row_percent': [1234.57, 6.7e-05]}
    """
    return (json.dumps(_rounded(to_jsonable(data)), indent=2, allow_nan=False) + "\n").encode("utf-8")


def figure_png_bytes(fig) -> bytes:
    """Render a matplotlib Figure to reproducible PNG bytes (no date or software stamp).

    A figure laid out by matplotlib's constrained layout is saved as laid out (cropping it to
    its tight bounding box would draw it twice); any other is cropped to that box.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    bytes
    """
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    buf = io.BytesIO()
    tight = None if isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine) else "tight"
    fig.savefig(buf, format="png", dpi=110, bbox_inches=tight, metadata={"Software": None})
    return buf.getvalue()


class ChildFailed(RuntimeError):
    """A forked child gave no result (it raised, died, or its result could not be read back)."""


class ForkedCall:
    """``fn()`` run in a forked child process; :meth:`result` gives its return value through a pipe.

    The child inherits this process's memory (figures, models, compiled kernels), so nothing is set up
    again; it leaves with ``os._exit``. Use :func:`fork_call`, which returns None where there is no
    ``os.fork`` or a single core.

    Parameters
    ----------
    fn : callable
        Called without arguments in the child; its value must pickle.
    """

    def __init__(self, fn):
        r, w = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:                               # the child: compute, send, leave at once
            code = 1
            try:
                _parent_death_signal()
                if os.getppid() != parent:         # the parent died before the signal was armed
                    os._exit(1)
                os.close(r)
                try:
                    data = pickle.dumps((True, fn()), protocol=pickle.HIGHEST_PROTOCOL)
                except BaseException:              # the parent computes it itself and meets the error there
                    data = pickle.dumps((False, None))
                with os.fdopen(w, "wb") as out:
                    out.write(data)
                code = 0
            finally:
                os._exit(code)
        os.close(w)
        self._pid, self._r = pid, r

    def cancel(self) -> None:
        """End the child if it still runs (SIGKILL) and reap it; its result is not read. Idempotent."""
        if self._pid is None:
            return
        try:
            os.kill(self._pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self._pid, 0)
        os.close(self._r)
        self._pid = None

    def result(self):
        """The child's return value (waits for it).

        Returns
        -------
        object

        Raises
        ------
        ChildFailed
            If the child raised, died, or sent nothing readable.
        """
        try:
            with os.fdopen(self._r, "rb", closefd=False) as inp:
                data = inp.read()
        except BaseException:                      # interrupted while waiting: the child ends with us
            self.cancel()
            raise
        os.close(self._r)
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        try:
            ok, value = pickle.loads(data)
        except Exception as exc:
            raise ChildFailed(f"no readable result (exit status {status})") from exc
        if status != 0 or not ok:
            raise ChildFailed(f"the child failed (exit status {status})")
        return value


def _parent_death_signal() -> None:
    """In a forked child: be killed when the parent dies (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), so a parent
    killed outright leaves no orphan computing on; elsewhere nothing."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)   # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass


def fork_call(fn) -> ForkedCall | None:
    """``fn()`` started in a forked child (:class:`ForkedCall`), or None where that does not pay: no
    ``os.fork`` (Windows), or one core.

    Parameters
    ----------
    fn : callable

    Returns
    -------
    ForkedCall or None
    """
    if not hasattr(os, "fork") or (os.cpu_count() or 1) < 2:
        return None
    return ForkedCall(fn)


def render_figures(figures) -> list[bytes]:
    """PNG bytes of each figure (:func:`figure_png_bytes`), on two processes where the platform can fork.

    The figures are split between this process and one forked child (:func:`fork_call`); the bytes are
    those of rendering them here, in order. Without a child, with fewer than two figures, or if the
    child fails, all render here.

    Parameters
    ----------
    figures : sequence of matplotlib.figure.Figure

    Returns
    -------
    list of bytes
    """
    figures = list(figures)
    if len(figures) < 2:
        return [figure_png_bytes(f) for f in figures]
    # balance by the number of axes (the text layout, most of a figure's cost, grows with it)
    order = sorted(range(len(figures)), key=lambda i: -len(figures[i].axes))
    theirs, mine = order[1::2], order[0::2]
    child = fork_call(lambda: [figure_png_bytes(figures[i]) for i in theirs])
    if child is None:
        mine, theirs = order, []
    out: list = [None] * len(figures)
    try:
        for i in mine:
            out[i] = figure_png_bytes(figures[i])
    except BaseException:
        if child is not None:
            child.cancel()
        raise
    if child is not None:
        try:
            got = child.result()
        except ChildFailed:
            got = [figure_png_bytes(figures[i]) for i in theirs]
        for i, png in zip(theirs, got):
            out[i] = png
    return out


def detach_figures(section: Section) -> Section:
    """`section` with its figures rendered to PNG (:attr:`Section.rendered`) and closed: a Section that
    pickles small and needs no matplotlib state to be written.

    Parameters
    ----------
    section : Section

    Returns
    -------
    Section
    """
    import matplotlib.pyplot as plt

    done = dict(section.rendered)
    for key, fig in section.figures.items():
        done[key] = figure_png_bytes(fig)
        plt.close(fig)
    return replace(section, figures={}, rendered=done)


def figure_ref(section: str, key: str) -> str:
    """Relative path the report uses for figure `key` of `section`.

    Parameters
    ----------
    section : str
        The section's name (:attr:`Section.name`, its file stem).
    key : str
        The figure's key in :attr:`Section.figures`.

    Returns
    -------
    str
        ``"figures/<section>_<key>.png"``, relative to the report folder (where :meth:`Section.render`
        puts the figure's PNG).
    """
    return f"figures/{section}_{key}.png"


@dataclass
class Section:
    """One section of the report.

    Attributes
    ----------
    name : str
        File stem (``reports/<name>.md``).
    title : str
    markdown : str
        Body; refer to figures with ``figure_ref(name, key)``.
    figures : dict of str -> matplotlib Figure
    data : dict
        Every number the section quotes (written to ``reports/<name>.json``).
    findings : object, optional
        The section's typed result (verdict fields) the index's summary reads.
    files : dict of str -> bytes
        Further files of the section (e.g. design files), {path relative to the report folder: content}.
    rendered : dict of str -> bytes
        Figures already rendered to PNG, {key: bytes} (a section built in another process, whose
        figures stayed there).
    """

    name: str
    title: str
    markdown: str
    figures: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    findings: object = None
    files: dict = field(default_factory=dict)
    rendered: dict = field(default_factory=dict)

    def render(self, pngs: list | None = None) -> dict[str, bytes]:
        """All files of the section as {relative path: bytes}, rendered in memory.

        Each figure is rendered to PNG (:func:`render_figures`) and then closed.

        Parameters
        ----------
        pngs : list of bytes, optional
            The figures' PNG bytes in :attr:`figures` order, already rendered (:func:`render_figures`
            over every section's figures at once).

        Returns
        -------
        dict of str -> bytes
            Paths relative to the report folder: the section's :attr:`files`, one PNG per figure
            at :func:`figure_ref` ``(name, key)``, ``<name>.md`` (the title as a heading, then the
            markdown; UTF-8) and ``<name>.json`` (:attr:`data` as :func:`report_json` writes it: every float
            at :data:`JSON_DIGITS` significant digits).
        """
        import matplotlib.pyplot as plt

        files = dict(self.files)
        files.update({figure_ref(self.name, key): png for key, png in self.rendered.items()})
        pngs = render_figures(list(self.figures.values())) if pngs is None else pngs
        for (key, fig), png in zip(self.figures.items(), pngs):
            files[figure_ref(self.name, key)] = png
            plt.close(fig)
        files[f"{self.name}.md"] = (f"# {self.title}\n\n{self.markdown.strip()}\n").encode("utf-8")
        files[f"{self.name}.json"] = report_json(self.data)
        return files


#: the top-level entries a report writes besides its sections' files (``<section>.md``, ``<section>.json``)
REPORT_ENTRIES = ("index.md", "figures", "designs")
_STAGE = ".udesmc-stage-"


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False where the system cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):                       # EINVAL, ENOSYS, EOPNOTSUPP: this file system cannot
        return False
    raise OSError(err, os.strerror(err), str(b))


def _remove_stale_stages(parent: Path, name: str) -> None:
    """Remove the staging folders of earlier runs on `name` whose process is gone (killed outright)."""
    for p in parent.glob(f".{name}{_STAGE}*"):
        try:
            pid = int(p.name[len(f".{name}{_STAGE}"):].split("-")[0])
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except (ValueError, PermissionError, OSError):
            continue


def replace_folder(folder: str | Path, files: dict, own: tuple = ()) -> None:
    """Replace `folder` whole by its old content with `files` written over it: the old or the new, never a mix.

    The new folder is made beside it (a hidden sibling): the old folder's entries are linked into it (hard links,
    or copies where the file system has none), `files` written over them, and the two folders swapped in one
    step where the system can (``renameat2``), else by two renames; the old one is then removed. An interrupted
    or failed run removes its sibling and leaves `folder` as it was; one killed outright leaves its sibling, which
    the next run removes.

    Parameters
    ----------
    folder : str or Path
        The report folder (created if it does not exist).
    files : dict of str -> bytes
        {path relative to `folder`: content}.
    own : tuple of str
        Further top-level names the folder may hold (besides :data:`REPORT_ENTRIES`, the top-level names of
        `files` and hidden entries such as ``.gitignore``, which are kept): a folder holding anything else is
        refused, as it is not a report to replace.

    Raises
    ------
    ConfigError
        If `folder` holds an entry that no report writes (naming it).
    OSError
        If the new folder cannot be written (nothing is changed then).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from udesmc.report.writer import replace_folder
    >>> tmp = tempfile.TemporaryDirectory()
    >>> out = pathlib.Path(tmp.name) / "r"
    >>> replace_folder(out, {"a.md": b"old", "figures/x.png": b"1"})
    >>> replace_folder(out, {"a.md": b"new"})
    >>> sorted(str(p.relative_to(out)) for p in out.rglob("*")), (out / "a.md").read_bytes()
    (['a.md', 'figures', 'figures/x.png'], b'new')
    >>> sorted(p.name for p in out.parent.iterdir())     # no staging folder left
    ['r']
    >>> tmp.cleanup()
    """
    from ..errors import ConfigError

    folder = Path(folder)
    if folder.is_symlink():                       # a link to the report folder: replace the folder it names
        folder = Path(os.path.realpath(folder))
    parent = folder.parent if str(folder.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    allowed = set(REPORT_ENTRIES) | set(own) | {Path(rel).parts[0] for rel in files}
    old_mode = None
    if folder.exists():
        foreign = sorted(p.name for p in folder.iterdir() if p.name not in allowed and not p.name.startswith("."))
        if foreign:
            raise ConfigError("", "--out", str(folder), f"holds {foreign[0]!r}{' and more' if len(foreign) > 1 else ''}, "
                                                        "which no report writes; a report replaces its folder whole: "
                                                        "give an empty folder or a report's")
        old_mode = stat.S_IMODE(folder.stat().st_mode)
    _remove_stale_stages(parent, folder.name)
    stage = Path(tempfile.mkdtemp(prefix=f".{folder.name}{_STAGE}{os.getpid()}-", dir=parent))
    swapped = False
    try:
        if old_mode is None:
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(stage, 0o777 & ~mask)
        else:
            os.chmod(stage, old_mode)

        def link(src, dst):
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)

        if old_mode is not None:
            shutil.copytree(folder, stage, copy_function=link, dirs_exist_ok=True, symlinks=True)
        for rel, data in files.items():
            try:
                atomic_write_bytes(stage / rel, data)  # a new file: the old report's linked one is not changed
            except OSError as exc:                     # named as the user knows it, not as staged
                if exc.errno is None:
                    raise
                raise type(exc)(exc.errno, exc.strerror, str(folder / rel)) from exc
        if old_mode is None:
            os.rename(stage, folder)
            swapped = True
            return
        if _exchange(stage, folder):
            swapped = True                             # `stage` now holds the old report
        else:
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}{_STAGE}{os.getpid()}-old-", dir=parent))
            os.rmdir(old)
            os.rename(folder, old)
            try:
                os.rename(stage, folder)
            except BaseException:
                os.rename(old, folder)
                raise
            swapped = True
            stage = old
        shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        if not swapped:
            shutil.rmtree(stage, ignore_errors=True)
        raise
