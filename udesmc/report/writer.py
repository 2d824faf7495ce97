"""Atomic file writing and the report's section container.

Everything is computed and rendered in memory first; each file is then written
to a temporary file in its destination folder and moved into place with
``os.replace``, so an interrupted or failed run never leaves a half-written
file behind.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field

from ..util import atomic_write_bytes, atomic_write_text  # re-exported: the report's writer API

from ..util import atomic_write_bytes, atomic_write_text, to_jsonable

__all__ = ["Section", "atomic_write_bytes", "atomic_write_text", "figure_png_bytes", "figure_ref"]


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
    """

    name: str
    title: str
    markdown: str
    figures: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    findings: object = None
    files: dict = field(default_factory=dict)

    def render(self) -> dict[str, bytes]:
        """All files of the section as {relative path: bytes}, rendered in memory.

        Each figure is rendered to PNG (:func:`figure_png_bytes`) and then closed.

        Returns
        -------
        dict of str -> bytes
            Paths relative to the report folder: the section's :attr:`files`, one PNG per figure
            at :func:`figure_ref` ``(name, key)``, ``<name>.md`` (the title as a heading, then the
            markdown; UTF-8) and ``<name>.json`` (:attr:`data` made JSON-ready by
            :func:`udesmc.util.to_jsonable`, indented).
        """
        import matplotlib.pyplot as plt

        files = dict(self.files)
        for key, fig in self.figures.items():
            files[figure_ref(self.name, key)] = figure_png_bytes(fig)
            plt.close(fig)
        files[f"{self.name}.md"] = (f"# {self.title}\n\n{self.markdown.strip()}\n").encode("utf-8")
        files[f"{self.name}.json"] = (json.dumps(to_jsonable(self.data), indent=2, allow_nan=False) + "\n").encode("utf-8")
        return files
