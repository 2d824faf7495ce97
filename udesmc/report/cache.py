"""Results of a report section kept between runs: pickled in the shared cache folder, keyed by what they depend on.

A section whose computation takes seconds (the limit-cycle study of the blocks section, the tuned design's runs
of the design section) keeps its result under ``udesmc.model.numeric.cache_dir()/<kind>/<key>.pkl``, the key
a hash of its inputs and of the code it depends on (:func:`code_hash`), so a warm report only reads it back and
a change to that code computes it again. Entries are written atomically; an unreadable one is computed again.
"""

from __future__ import annotations

import hashlib
import pickle
from importlib import resources
from pathlib import Path

from ..util import atomic_write_bytes

__all__ = ["code_hash", "cached", "SIMULATION_CODE"]

#: The code every simulated result depends on: the controllers, the one sampled loop and its two backends, the
#: plants and the references (a section adds the code of its own study).
SIMULATION_CODE = (
    ("udesmc.control", ("controllers.py", "estimator.py", "observer.py", "ude.py", "smc.py", "bank.py",
                        "allocation.py")),
    ("udesmc.sim", ("engine.py", "compiled.py", "loop.py", "pyloop.py", "to_c.py", "continuous.py",
                    "decoupled.py", "scenario.py", "results.py", "design.py", "metrics.py")),
    ("udesmc.model", ("nominal.py",)), ("udesmc.config", ("reference.py",)))


def code_hash(code) -> str:
    """SHA-256 of the source files a cached result depends on, and of python-control's version.

    Parameters
    ----------
    code : sequence of (str, sequence of str)
        (package, file names in it), e.g. ``(("udesmc.sim", ("engine.py",)),)``.

    Returns
    -------
    str
        Hex digest.
    """
    from importlib.metadata import version

    h = hashlib.sha256()
    for package, names in code:
        for n in names:
            h.update((resources.files(package) / n).read_bytes())
    h.update(version("control").encode())          # from its metadata: importing python-control takes a second
    return h.hexdigest()


def cached(kind: str, key: str, compute, folder: str | Path | None = None):
    """``compute()`` kept in the cache under `kind`, keyed by `key`; read back when the entry exists.

    Parameters
    ----------
    kind : str
        The sub-folder of the cache (one per kind of result).
    key : str
        What the result depends on, as text (its inputs, the model's code version, :func:`code_hash`);
        hashed into the file name.
    compute : callable
        Called without arguments when the entry is missing or unreadable; its value must pickle.
    folder : str or Path, optional
        Cache folder; default :func:`udesmc.model.numeric.cache_dir`.

    Returns
    -------
    (object, bool)
        The result and whether it came from the cache.
    """
    from ..model.numeric import cache_dir

    name = hashlib.sha256(key.encode()).hexdigest()[:24]
    path = (cache_dir() if folder is None else Path(folder)) / kind / f"{name}.pkl"
    if path.exists():
        try:
            return pickle.loads(path.read_bytes()), True
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            pass                                  # an unreadable entry is recomputed and replaced
    value = compute()
    atomic_write_bytes(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    return value, False
