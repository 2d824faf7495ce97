"""A campaign pack: a finished store's rows and spec in one compressed ``.npz`` file (what the package ships)."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ...config._reader import file_error
from ...errors import ConfigError
from ...util import atomic_write_bytes
from .spec import CampaignSpec
from .store import CampaignStore, _columns, _verdict_columns

__all__ = ["CampaignPack", "open_campaign", "pack"]


#: A campaign pack's file suffix, and the array that holds its spec.
PACK_SUFFIX = ".npz"


_PACK_SPEC = "udesmc_campaign_spec"


class CampaignPack:
    """A finished campaign in one file: its spec and every row (:func:`pack`), read with numpy alone.

    :func:`summary`, :func:`rerun` and the report's campaign section read a pack as they read a
    store (:func:`open_campaign`), so a campaign's outcome can be kept, shipped and reported without
    the campaign extra (pyarrow). The package ships one for its embedded configuration
    (``udesmc/data/campaign/``).

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file (read when a method needs it).
    """

    def __init__(self, path):
        self.root = Path(path)
        self.spec_path = self.root
        self._arrays = self._spec = self._columns = None        # read once: a pack does not change

    def _load(self) -> dict:
        if self._arrays is None:
            if not self.root.is_file():
                raise file_error(str(self.root), "no such campaign pack")
            if not zipfile.is_zipfile(self.root):
                raise file_error(str(self.root), "not a campaign pack (not a .npz archive: `udesmc campaign pack` "
                                                 "writes one)")
            try:
                with np.load(self.root, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
                raise file_error(str(self.root), f"not a campaign pack ({exc})") from None
            if _PACK_SPEC not in arrays:
                raise file_error(str(self.root), f"not a campaign pack (no {_PACK_SPEC!r} in it)")
            self._arrays = arrays
        return self._arrays

    def spec(self) -> CampaignSpec:
        """The packed spec.

        Returns
        -------
        CampaignSpec

        Raises
        ------
        ConfigError
            If the file is not a campaign pack or its spec is malformed (naming the file).
        """
        if self._spec is None:
            try:
                d = json.loads(str(self._load()[_PACK_SPEC]))
            except json.JSONDecodeError as exc:
                raise file_error(str(self.root), f"its spec is not JSON ({exc})") from None
            self._spec = CampaignSpec.from_dict(d, str(self.root))
        return self._spec

    def columns(self) -> dict:
        """Every row's columns, sorted by run then design: ``{column: ndarray}``.

        Returns
        -------
        dict
            The campaign's columns (its schema, :func:`run_row`), strings as numpy unicode arrays.

        Raises
        ------
        ConfigError
            If a column of the campaign's schema is missing, or the columns differ in length.
        """
        if self._columns is None:
            arrays, out = self._load(), {}
            for name, _ in _columns(self.spec()):
                if name not in arrays:
                    if name in _verdict_columns():
                        continue                   # a pack of older code: its rows predate the verdict rule
                    raise ConfigError(str(self.root), name, None, "the pack lacks this column of its campaign")
                out[name] = arrays[name]
            if len({len(v) for v in out.values()}) > 1:
                raise ConfigError(str(self.root), "columns", None, "the pack's columns differ in length")
            self._columns = out
        return self._columns

    def done(self, spec: CampaignSpec) -> np.ndarray:
        """Boolean (runs,): the runs the pack holds.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign (:meth:`spec`).

        Returns
        -------
        ndarray of bool (spec.runs,)
        """
        mask = np.zeros(spec.runs, dtype=bool)
        mask[np.asarray(self.columns()["run"], dtype=int)] = True
        return mask


def open_campaign(path):
    """A campaign by its path: a pack (a ``.npz`` file, :class:`CampaignPack`) or a store folder (:class:`CampaignStore`).

    Parameters
    ----------
    path : str, Path, CampaignStore or CampaignPack
        An object already opened is returned as it is.

    Returns
    -------
    CampaignStore or CampaignPack
    """
    if isinstance(path, (CampaignStore, CampaignPack)):
        return path
    p = Path(path)
    return CampaignPack(p) if p.suffix == PACK_SUFFIX and not p.is_dir() else CampaignStore(p)


def pack(store, path) -> Path:
    """Write a finished campaign's spec and rows into one file (atomically): a :class:`CampaignPack`.

    Parameters
    ----------
    store : str, Path or CampaignStore
        The campaign folder; every run must be present.
    path : str or Path
        The pack to write; must end in ``.npz``.

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    ConfigError
        If `path` does not end in ``.npz``, the folder holds no campaign, or runs are missing.
    """
    out = Path(path)
    if out.suffix != PACK_SUFFIX:
        raise ConfigError("", "--out", str(path), f"a campaign pack's name ends in {PACK_SUFFIX}")
    st = store if isinstance(store, CampaignStore) else CampaignStore(store)
    spec = st.spec()
    have = int(st.done(spec).sum())
    if have < spec.runs:
        raise ConfigError(str(st.root), "runs", have, f"the store holds {have} of its {spec.runs} runs; finish the "
                                                      "campaign (run its command again) before packing it")
    cols = st.columns()
    arrays = {name: (np.asarray(cols[name], dtype=str) if kind == "string" else np.asarray(cols[name], dtype=kind))
              for name, kind in _columns(spec)}
    arrays[_PACK_SPEC] = np.array(json.dumps(spec.to_dict(), sort_keys=True))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(out, buf.getvalue())
    return out
