"""The API reference covers every public name of every module (what each ``__all__`` says).

The reference's pages are written by ``docs/_ext/udesmc_api.py`` (plain Python, no Sphinx). These tests
walk the package on their own (every module file, not the list the generator keeps) and check:

- every name an ``__all__`` lists exists in its module;
- ``udesmc.SUBPACKAGES`` names every subpackage but the command line;
- the pages the generator writes document every public name: the name itself, or (for a function or
  class a package above re-exports) the same object under the path it is documented at;
- the built site (when ``UDESMC_DOCS_HTML`` names it: CI builds it first) has every documented name in
  its ``objects.inv``, and every command and option of the argument parsers in its CLI reference.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
import zlib
from pathlib import Path

import pytest

import udesmc

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = ROOT / "udesmc"
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import udesmc_api  # noqa: E402


def every_module() -> list[str]:
    """Every public module of the package, from its files (independent of the generator's walk)."""
    out = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE_DIR).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts and parts[-1] == "__main__":
            continue
        if any(p.startswith("_") for p in parts):
            continue
        out.append(".".join(["udesmc", *parts]))
    return out


def public_names() -> dict[str, object]:
    """{module.name: object} of every name in every public module's ``__all__`` (modules left out)."""
    out = {}
    for module in every_module():
        mod = importlib.import_module(module)
        for name in getattr(mod, "__all__", ()):
            if f"{module}.{name}" in udesmc_api.KNOWN_MISSING:
                continue
            obj = getattr(mod, name)
            if not inspect.ismodule(obj):
                out[f"{module}.{name}"] = obj
    return out


def test_every_module_is_walked_by_the_generator():
    assert set(udesmc_api.public_modules()) == set(every_module())


def test_every_name_in_every_all_exists():
    missing = []
    for module in every_module():
        mod = importlib.import_module(module)
        missing += [f"{module}.{n}" for n in getattr(mod, "__all__", ()) if not hasattr(mod, n)]
    unknown = sorted(set(missing) - set(udesmc_api.KNOWN_MISSING))
    assert not unknown, f"__all__ lists names its module does not define: {unknown}"


def test_optimal_all_lists_only_its_own_names():
    from udesmc.studies import optimal

    assert all(hasattr(optimal, n) for n in optimal.__all__)


def test_subpackages_lists_every_subpackage_but_the_command_line():
    folders = {p.parent.name for p in PACKAGE_DIR.glob("*/__init__.py") if not p.parent.name.startswith("_")}
    assert folders - {"cli"} == set(udesmc.SUBPACKAGES) - {"util"}
    for name in udesmc.SUBPACKAGES:
        assert inspect.ismodule(getattr(udesmc, name))


def documented_by_pages(folder: Path) -> set[str]:
    """Dotted names the written pages document with autoclass, autofunction or autodata, and their modules."""
    out = set()
    for page in folder.glob("*.rst"):
        text = page.read_text(encoding="utf-8")
        current = re.search(r"^\.\. currentmodule:: (\S+)", text, re.M).group(1)
        out.add(re.search(r"^\.\. automodule:: (\S+)", text, re.M).group(1))
        out.update(f"{current}.{n}" for n in re.findall(r"^\.\. auto(?:class|function|data):: (\S+)", text, re.M))
    return out


def documented_at(name: str, obj, documented: set[str], objects: dict[str, object]) -> bool:
    """Whether `name` is documented, itself or (a function or class) as the same object elsewhere."""
    if name in documented:
        return True
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return any(objects.get(other) is obj for other in documented)
    return False


def test_the_pages_document_every_public_name(tmp_path):
    udesmc_api.write_api(tmp_path)
    documented = documented_by_pages(tmp_path)
    assert set(every_module()) <= documented
    names = public_names()
    assert len(names) > 400                     # the walk found the package's names
    missing = sorted(n for n, obj in names.items() if not documented_at(n, obj, documented, names))
    assert not missing, f"public names without an entry in the API reference: {missing}"


def test_a_name_missing_from_the_pages_is_found(tmp_path):
    """The check above can fail: drop one entry from the written pages and it is reported."""
    udesmc_api.write_api(tmp_path)
    page = tmp_path / "udesmc.linear.rst"
    page.write_text(page.read_text(encoding="utf-8").replace(".. autofunction:: verify_eq39\n", ""), encoding="utf-8")
    documented = documented_by_pages(tmp_path)
    names = public_names()
    assert not documented_at("udesmc.linear.verify_eq39", names["udesmc.linear.verify_eq39"], documented, names)


def read_inventory(path: Path) -> set[str]:
    """The object names of a Sphinx ``objects.inv`` (version 2: four header lines, then zlib)."""
    raw = path.read_bytes()
    body = raw.split(b"\n", 4)[4]
    lines = zlib.decompress(body).decode("utf-8").splitlines()
    return {line.split(" ", 1)[0] for line in lines if line}


def built_site() -> Path | None:
    """The built site ``UDESMC_DOCS_HTML`` names (CI sets it after building), else None: a site built
    earlier may be older than the code, and the test would report its age, not a fault."""
    given = os.environ.get("UDESMC_DOCS_HTML")
    return Path(given) if given else None


@pytest.mark.docs_site
@pytest.mark.skipif(built_site() is None, reason="UDESMC_DOCS_HTML is not set (python3 -m sphinx -W -b html docs "
                                                 "docs/_build/html, then UDESMC_DOCS_HTML=docs/_build/html; CI does)")
def test_the_built_site_has_every_public_name_and_command():
    site = built_site()
    inventory = read_inventory(site / "objects.inv")
    names = public_names()
    missing = sorted(n for n, obj in names.items() if not documented_at(n, obj, inventory, names))
    assert not missing, f"public names the built site does not document: {missing}"
    cli = (site / "guide" / "cli.html").read_text(encoding="utf-8")
    for path, parser in commands():
        assert f'id="{"-".join(path)}"' in cli, " ".join(path)
        for action in parser._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f">{option}<" in cli, f"{' '.join(path)} {option}"


def commands():
    """(path, parser) of ``udesmc`` and every subcommand below it, from the argument parsers."""
    import argparse

    from udesmc.cli import build_parser

    out, todo = [], [(["udesmc"], build_parser())]
    while todo:
        path, parser = todo.pop()
        out.append((path, parser))
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                todo += [(path + [name], sub) for name, sub in action.choices.items()]
    return out


def test_the_guide_explains_every_report_section_and_names_every_profile():
    """'Reading a report' has a row for each file the report writes, and the sensors page is in the guide.

    A section added to ``udesmc.report.SECTIONS`` without its row in the guide fails here.
    """
    from udesmc.config.sensors import HARDWARE_PROFILE
    from udesmc.report import SECTIONS

    guide = ROOT / "docs" / "guide"
    reading = (guide / "reports.rst").read_text(encoding="utf-8")
    rows = set(re.findall(r"^   \* - ``(\w+)\.md``", reading, flags=re.M))
    assert rows == set(SECTIONS), f"rows {sorted(rows)} against the report's sections {sorted(SECTIONS)}"
    assert re.search(r"^   sensors$", (guide / "index.rst").read_text(encoding="utf-8"), flags=re.M)
    assert f"``{HARDWARE_PROFILE}``" in (guide / "sensors.rst").read_text(encoding="utf-8")
