"""Small helpers every layer may use: atomic file writing.

A file is written to a temporary file in its destination folder and moved into
place with ``os.replace``, so an interrupted or failed run never leaves a
half-written file (a report, a cache entry) behind.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically (tmp file in the same folder + os.replace).

    Parameters
    ----------
    path : str or Path
        Destination; its folder is created if missing.
    data : bytes
        The whole content.

    Raises
    ------
    OSError
        If the folder cannot be created or written (no temporary file is left behind).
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
    text : str

    Raises
    ------
    OSError
        As :func:`atomic_write_bytes`.
    """
    atomic_write_bytes(path, text.encode("utf-8"))
