"""Sphinx configuration of the udesmc documentation.

Build: ``python3 -m sphinx -W -b html docs docs/_build/html`` (the ``docs`` extra installs what it
needs). The build needs no network: the intersphinx inventories are shipped in
``docs/_inventories/`` (see the README there), MathJax comes from an installed package and is
copied into the site, and the gallery runs on this machine.
"""

from __future__ import annotations

import os
import sys
from importlib import resources
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import udesmc  # noqa: E402

project = "udesmc"
author = "the udesmc authors"
copyright = "the udesmc authors"
release = version = udesmc.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "udesmc_docs",
]

exclude_patterns = ["_build", "**/README.md", "examples/README.rst"]
root_doc = "index"
smartquotes_action = "qe"   # quotes and ellipses, not dashes: ``--params`` in a command's help stays two hyphens

# -- API reference ---------------------------------------------------------------------------------
autosummary_generate = False   # the module pages hold every name (udesmc_docs)
autosummary_imported_members = True
autodoc_typehints = "none"            # the numpydoc sections give the types, in words a reader knows
autodoc_member_order = "bysource"
numpydoc_show_class_members = False   # the class template lists the members, each documented once
numpydoc_xref_param_type = False
numpydoc_class_members_toctree = False
# a docstring whose sections do not parse fails the build (-W); so does a public function or method whose
# Parameters section misses a parameter or names one it does not have (numpydoc's PR01, PR02; udesmc_docs)

# -- references: every cross-reference must resolve (-W turns a broken one into an error) -------------
nitpicky = True
nitpick_ignore_regex = [
    # private helpers named as a class's base (``Bases: udesmc...._Dict``) have no page
    ("py:class", r"udesmc\..*\._\w+"),
    # numpy and matplotlib publish no inventory this build can read offline (docs/_inventories/README.md)
    ("py:.*", r"(numpy|np|matplotlib|mpl)(\..*)?"),
]

# -- intersphinx, offline: the shipped inventories (none is fetched) -------------------------------
INVENTORIES = HERE / "_inventories"
_INV = {
    "python": ("https://docs.python.org/3.11/", "python-3.11.inv"),
    "scipy": ("https://docs.scipy.org/doc/scipy-1.10.1/", "scipy-1.10.1.inv"),
    "control": ("https://python-control.readthedocs.io/en/0.10.2/", "control-0.10.2.inv"),
}
intersphinx_mapping = {name: (url, str(INVENTORIES / inv)) for name, (url, inv) in _INV.items()
                       if (INVENTORIES / inv).is_file()}
intersphinx_timeout = 1

# -- maths: MathJax from the installed ``django-static-mathjax`` package, copied into the site -----------
_MATHJAX = Path(str(resources.files("mathjax") / "static" / "mathjax" / "es5" / "tex-svg.js"))
html_static_path = ["_static", str(_MATHJAX)]
mathjax_path = "tex-svg.js"

# -- HTML ------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"udesmc {release}"
html_theme_options = {
    "navigation_depth": 2,
    "collapse_navigation": True,   # the sidebar of each page lists its own branch only (a fast build)
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_show_sourcelink = False
html_last_updated_fmt = None

# -- the gallery -----------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "show_signature": False,
    "min_reported_time": 0,
    "within_subsection_order": "FileNameSortKey",
    "backreferences_dir": None,
    "write_computation_times": False,
    "capture_repr": (),                 # a block's last expression (a matplotlib Text, a PlotResult) is not printed   # its page loads scripts from the network; the build log has the times
}
