"""Results of a report section kept between runs, in the shared cache folder, keyed by what they depend on.

A section whose computation takes seconds (the limit-cycle study of the blocks section, the tuned design's runs
of the design section) keeps its result under ``udesmc.model.numeric.cache_dir()/<kind>/<key>.npz``, the key
a hash of its inputs and of the code it depends on (:func:`code_hash`), so a warm report only reads it back and
a change to that code computes it again.

Nothing read back is trusted: an entry holds arrays and one JSON document (:func:`udesmc.util.dump_data`, read
with ``allow_pickle=False``, so reading it cannot run code) and the SHA-256 of its content; an entry whose
checksum does not match, or that is not of this format, is computed again with ONE :class:`CacheWarning`. The
cache folder is refused when another user could write in it (:func:`udesmc.config.check_private_folder`).
Entries are written atomically, and an entry that cannot be written (a full disk, a read-only folder) only
warns: the result is returned all the same.
"""

from __future__ import annotations

import hashlib
import warnings
from importlib import resources
from pathlib import Path

from ..util import CacheWarning, UntrustedData, atomic_write_bytes, dump_data, load_data

__all__ = ["code_hash", "cached", "CacheWarning", "SIMULATION_CODE"]

#: The code every simulated result depends on: the controllers, the one sampled loop and its two backends, the
#: plants and the references (a section adds the code of its own study).
SIMULATION_CODE = (
    ("udesmc.control", ("controllers.py", "estimator.py", "observer.py", "ude.py", "smc.py", "bank.py",
                        "allocation.py")),
    ("udesmc.sim", ("engine.py", "sampled.py", "continuous_run.py", "compiled.py", "loop.py", "pyloop.py", "to_c.py",
                    "continuous.py", "integrate.py", "decoupled.py", "scenario.py", "results.py", "design.py",
                    "metrics.py")),
    ("udesmc.model", ("nominal.py",)), ("udesmc.config", ("reference.py",)))


def code_hash(code) -> str:
    """SHA-256 of the source files a cached result depends on, and of python-control's version.

    Parameters
    ----------
    code : sequence of (str, sequence of str or "*")
        (package, file names in it), e.g. ``(("udesmc.sim", ("engine.py",)),)``; ``"*"``: every ``.py`` file
        of the package (a package of one concept, e.g. ``("udesmc.studies.campaign", "*")``), by name.

    Returns
    -------
    str
        Hex digest.
    """
    from importlib.metadata import version

    h = hashlib.sha256()
    for package, names in code:
        folder = resources.files(package)
        if names == "*":
            names = sorted(p.name for p in folder.iterdir() if p.name.endswith(".py"))
        for n in names:
            h.update((folder / n).read_bytes())
    h.update(version("control").encode())          # from its metadata: importing python-control takes a second
    return h.hexdigest()


def cached(kind: str, key: str, compute, folder: str | Path | None = None, context: dict | None = None):
    """``compute()`` kept in the cache under `kind`, keyed by `key`; read back when the entry exists and checks.

    Parameters
    ----------
    kind : str
        The sub-folder of the cache (one per kind of result).
    key : str
        What the result depends on, as text (its inputs, the model's code version, :func:`code_hash`);
        hashed into the file name, and its hash stored in the entry (an entry of another key is not used).
    compute : callable
        Called without arguments when the entry is missing or fails its check; its value is made of the data
        :func:`udesmc.util.dump_data` stores.
    folder : str or Path, optional
        Cache folder; default :func:`udesmc.model.numeric.cache_dir`.
    context : dict, optional
        ``{name: object}`` of the objects the result refers to that are not data (a scenario set-up): stored as
        references, given back on reading (the key must cover them).

    Returns
    -------
    (object, bool)
        The result and whether it came from the cache.

    Raises
    ------
    ConfigError
        If another user could write in the cache folder.

    Warns
    -----
    CacheWarning
        When an entry fails its check (it is computed again), or cannot be written (its result is returned).
    """
    from ..config import check_private_folder
    from ..errors import ConfigError
    from ..model.numeric import cache_dir

    root = cache_dir() if folder is None else Path(folder)
    digest = hashlib.sha256(key.encode()).hexdigest()
    path = root / kind / f"{digest[:24]}.npz"
    check_private_folder(root, "the cache folder")            # before any work (a folder not there yet passes)
    check_private_folder(path.parent, "the cache folder")
    if path.exists():
        try:
            try:
                check_private_folder(path, "it")      # an entry another user could write is not read
            except ConfigError as exc:
                raise UntrustedData(exc.reason) from None
            entry = load_data(path.read_bytes(), context)
            if not (isinstance(entry, dict) and entry.get("key") == digest and "value" in entry):
                raise UntrustedData("it belongs to another key")
            return entry["value"], True
        except (UntrustedData, OSError) as exc:
            warnings.warn(f"udesmc: cache entry {path} is not used ({exc}); computing it again", CacheWarning,
                          stacklevel=2)
    value = compute()
    try:
        data = dump_data({"key": digest, "value": value}, context)
    except TypeError as exc:
        warnings.warn(f"udesmc: result not kept in the cache ({exc})", CacheWarning, stacklevel=2)
        return value, False
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)       # private, whatever the umask
        path.parent.mkdir(mode=0o700, exist_ok=True)
        check_private_folder(root, "the cache folder")
        atomic_write_bytes(path, data, mode=0o600)
    except OSError as exc:
        warnings.warn(f"udesmc: cannot write the cache entry {path} ({exc.strerror or exc}); the result is not "
                      "kept", CacheWarning, stacklevel=2)
    return value, False
