"""The campaign store: a Parquet dataset of one file per chunk, one writer at a time, checked chunks."""

from __future__ import annotations

import json
import os
import re
import socket
import time
import warnings
from pathlib import Path

import numpy as np

from ...config._reader import file_error
from ...config.dispersions import input_columns
from ...errors import ConfigError
from ...sim.verdict import ROW_MEASURES
from ...util import atomic_write_bytes, others_can_write
from .spec import CampaignSpec, METRICS, _config

__all__ = ["CampaignStore", "CampaignStoreWarning", "read_rows"]


SPEC_FILE = "_campaign.json"


#: The spec's name in stores of the earlier layout (read as they are; a writer renames it to SPEC_FILE).
OLD_SPEC_FILE = "campaign.json"


CHUNK_DIR = "chunks"


LOCK_FILE = "_writer.lock"


QUARANTINE_DIR = "_quarantine"


#: A chunk file larger than this plus this per row is not read (no chunk of the campaign's can be).
_CHUNK_MAX_BYTES = (1 << 20, 1 << 14)


#: What a writer creates (before the umask): only its owner may write, whatever the umask (under umask 000 the
#: store a writer made would be one that every user can write, which it refuses), and every user may read.
_FOLDER_MODE, _FILE_MODE = 0o755, 0o644


_CHUNK_RE = re.compile(r"^runs-(\d{9})-(\d{9})\.parquet$")


def _verdict_columns() -> tuple[str, ...]:
    """The columns of the one verdict rule (rows of older code, e.g. an older pack, lack them)."""
    return tuple(ROW_MEASURES) + ("stable", "smooth")


def _columns(spec: CampaignSpec) -> list[tuple[str, str]]:
    cfg_struct = _config(spec).robot_params.structure
    K = sum(cfg_struct)
    cols = [("run", "int64"), ("design", "string"), ("seed", "int64")]
    cols += [(c, "float64") for c in input_columns(cfg_struct)]
    cols += [(f"{stem}_{j + 1}", "float64") for stem in METRICS for j in range(K)]
    cols += [("base_attitude_max", "float64"), ("diverged", "bool"), ("diverged_at", "float64"),
             ("t_end", "float64"), ("message", "string")]
    cols += [(k, "bool" if k in ("stable", "smooth") else "float64") for k in _verdict_columns()]
    return cols


def _schema(spec: CampaignSpec):
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    return pa.schema([(n, types[t]) for n, t in _columns(spec)], metadata={b"udesmc.spec": spec.key.encode()})


class CampaignStoreWarning(UserWarning):
    """A file of a campaign store's chunk folder failed its check: skipped by readers, moved aside by the writer."""


def _cut(text: str, n: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _stat_key(p: Path):
    st = p.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns


class CampaignStore:
    """A campaign's folder: ``_campaign.json`` (the spec) and ``chunks/runs-LO-HI.parquet`` (rows of runs [LO, HI)).

    The folder is a Parquet dataset of the rows (``pandas.read_parquet(STORE)``). One process writes
    it at a time (:meth:`open`, an exclusive lock); any number read it without a lock, and every
    chunk they count has been read in full and checked (:meth:`chunks`).

    Parameters
    ----------
    root : str or Path
        The campaign folder (nothing is created or read until a method needs it).
    """

    def __init__(self, root):
        self.root = Path(root)
        self.chunk_dir = self.root / CHUNK_DIR
        self.quarantine_dir = self.root / QUARANTINE_DIR
        self.lock_path = self.root / LOCK_FILE
        self._lock_fd = None
        self._checked: dict[str, tuple] = {}        # file name -> (stat key, (lo, hi, table) or reason)
        self._warned: set = set()

    @property
    def spec_path(self) -> Path:
        """``_campaign.json``, or ``campaign.json`` in a store of the earlier layout that holds only that."""
        new, old = self.root / SPEC_FILE, self.root / OLD_SPEC_FILE
        return old if not new.is_file() and old.is_file() else new

    def spec(self) -> CampaignSpec:
        """The stored spec.

        Returns
        -------
        CampaignSpec
            Read from ``_campaign.json`` (``campaign.json`` in a store of the earlier layout).

        Raises
        ------
        ConfigError
            If the folder holds no campaign, its spec file is unreadable, or another user can write the
            folder, its chunk folder or its spec (naming the path and the permission).
        """
        path = self.spec_path
        if not path.is_file():
            raise ConfigError(str(self.root), SPEC_FILE, None, "no campaign in this folder (run `udesmc campaign run`)")
        self._refuse_shared()
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise file_error(str(path), f"not a campaign spec ({_cut(exc)})") from None
        if not isinstance(d, dict):
            raise file_error(str(path), "not a campaign spec (not a JSON object)")
        return CampaignSpec.from_dict(d, str(path))

    def _refuse_shared(self) -> None:
        """Refuse a store that another user can write (the folder, its chunk folder, its spec): they could plant
        or change its rows, which every check here would take for the campaign's."""
        for p in (self.root, self.chunk_dir, self.spec_path):
            why = others_can_write(p) if p.exists() else None
            if why:
                raise ConfigError(str(p), "permissions", None, f"{why}: another user could change the campaign's "
                                  "rows; take their write access away (chmod go-w) or copy the store")

    # -- the one writer
    def _foreign(self) -> str:
        """Names in the folder that a store does not hold, shown ("": none; a store starts only in an empty folder
        or its own)."""
        ours = {SPEC_FILE, OLD_SPEC_FILE, CHUNK_DIR, LOCK_FILE, QUARANTINE_DIR}
        names = sorted(p.name for p in self.root.iterdir()
                       if p.name not in ours and not (p.name.startswith(f".{SPEC_FILE}.") and p.name.endswith(".tmp")))
        return ", ".join(_cut(n, 40) for n in names[:3]) + (", ..." if len(names) > 3 else "")

    def _not_a_store(self, foreign: str) -> ConfigError:
        return ConfigError(str(self.root), "<store>", None, f"folder exists, is not empty and holds no campaign "
                                                            f"({foreign}); give a new or empty folder")

    def _holder(self, fd: int) -> str:
        """Who holds the lock, as its lock file says (it may be writing it this moment: read again briefly)."""
        for _ in range(20):
            try:
                d = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
                return f"pid {int(d['pid'])} on host {_cut(d['host'], 64)} since {_cut(d['started'], 32)}"
            except (ValueError, KeyError, TypeError, OSError):
                time.sleep(0.05)
        return "a process that has not written its name into the lock file"

    def _acquire(self) -> None:
        import fcntl

        try:
            self.root.mkdir(mode=_FOLDER_MODE, parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise ConfigError(str(self.root), LOCK_FILE, None, f"cannot open the store's lock file to write the "
                              f"store ({exc.strerror or exc})") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ConfigError(str(self.root), "writer", None,
                                  f"another campaign run writes this store ({self._holder(fd)}, lock file "
                                  f"{LOCK_FILE}); wait for it to end or use another --store") from None
            me = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            data = (json.dumps(me) + "\n").encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
        except BaseException:
            os.close(fd)
            raise
        self._lock_fd = fd

    def close(self) -> None:
        """Release the writer's lock (:meth:`open`), its partial files removed first (an interrupt that came
        while a chunk was being written, e.g. between the temporary file's creation and the write's own clean-up,
        leaves none); nothing happens when this object does not hold it."""
        if self._lock_fd is not None:
            try:
                self._remove_partial_files()
            finally:
                fd, self._lock_fd = self._lock_fd, None
                os.close(fd)                # closing the last descriptor releases the flock

    def _remove_partial_files(self) -> None:
        """Remove the temporary files a writer of this store left (only while holding the lock: never a live one's)."""
        for p in list(self.root.glob(f".{SPEC_FILE}.*.tmp")) + list(self.chunk_dir.glob(".runs-*.tmp")):
            p.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def open(self, spec: CampaignSpec) -> "CampaignStore":
        """Become the store's one writer, then start it with `spec` or check that it holds the same campaign.

        The lock is an exclusive ``fcntl.flock`` on ``_writer.lock``, taken without waiting and held
        until :meth:`close` (``with store.open(spec): ...``). ``flock`` because the kernel releases it
        when the process ends, however it ends (``kill -9`` included), so no stale lock is ever left
        to judge; and because it belongs to the open file, not to the process as POSIX record locks
        do (which any other ``close`` of the same file in the process would release). The holder
        writes its pid, host and start time into the file, which a refused writer names. Under the
        lock: a new store gets ``_campaign.json`` written atomically; a store of the earlier layout
        gets its ``campaign.json`` renamed so; a campaign asked for with more runs than the store's gets
        the spec rewritten (the runs it holds stay valid); chunk files that fail their check are
        moved into ``_quarantine/`` (one warning each) and the temporary files of killed writers removed.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign to run into this store.

        Returns
        -------
        CampaignStore
            This store, holding the lock (a context manager that releases it).

        Raises
        ------
        ConfigError
            When another process writes the store (naming its pid, host and start time), naming what
            differs when the store holds another campaign, when the folder exists, is not empty
            and holds no campaign (nothing is created in it then), or when another user can write
            it (naming the path and the permission).
        """
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError("", "--store", str(self.root), "is a file, not a folder")
        if self.root.is_dir() and not self.spec_path.is_file() and self._foreign():
            raise self._not_a_store(self._foreign())           # before the lock: nothing is created in it
        if self.root.is_dir():
            self._refuse_shared()
        if self._lock_fd is None:
            self._acquire()
        try:
            self._start(spec)
        except BaseException:
            self.close()
            raise
        return self

    def _start(self, spec: CampaignSpec) -> None:
        self._refuse_shared()                  # a folder this call made too (under a umask that lets others write)
        for d in (self.chunk_dir, self.quarantine_dir):
            if d.exists() and not d.is_dir():
                raise ConfigError(str(self.root), d.name, None, "is a file where the store keeps a folder")
        text = json.dumps(spec.to_dict(), indent=1, sort_keys=True) + "\n"
        new = self.root / SPEC_FILE
        if self.spec_path.is_file():
            old = self.spec()
            diff = old.differences(spec)
            if diff:
                raise ConfigError(str(self.spec_path), "campaign", None,
                                  "this store holds another campaign; it differs in " + "; ".join(diff)
                                  + ". Use another --store or the same settings")
            if self.spec_path != new:              # the earlier layout: the spec gets the name datasets skip
                os.replace(self.spec_path, new)
            if spec.runs > old.runs:           # the campaign grows: its spec says so before any new chunk lands
                atomic_write_bytes(new, text.encode(), mode=_FILE_MODE)
        else:
            foreign = self._foreign()
            if foreign:
                raise self._not_a_store(foreign)
            atomic_write_bytes(new, text.encode(), mode=_FILE_MODE)
        self.chunk_dir.mkdir(mode=_FOLDER_MODE, exist_ok=True)
        self._remove_partial_files()           # a killed writer's (kill -9 runs no clean-up)
        self._scan(spec, move=True)

    # -- the chunks, checked
    def _check(self, p: Path, spec: CampaignSpec, schema):
        """(lo, hi, table) of a chunk file whose rows are the ones its name says, else the reason it is not."""
        import pyarrow.parquet as pq

        m = _CHUNK_RE.match(p.name)
        if not m:
            return "not a chunk file's name"
        if not p.is_file():
            return "not a regular file"
        lo, hi = int(m.group(1)), int(m.group(2))
        if not 0 <= lo < hi <= spec.runs:
            return f"names runs outside the campaign's [0, {spec.runs})"
        n = (hi - lo) * len(spec.designs)
        if p.stat().st_size > _CHUNK_MAX_BYTES[0] + n * _CHUNK_MAX_BYTES[1]:
            return f"{p.stat().st_size} bytes, more than the {n} row(s) of runs [{lo}, {hi}) can take"
        try:
            table = pq.ParquetFile(p, page_checksum_verification=True).read()
        except Exception as exc:   # anything the reader meets in an untrusted file: the chunk is not one
            return f"not readable Parquet ({type(exc).__name__}: {_cut(exc, 120)})"
        if (table.schema.metadata or {}).get(b"udesmc.spec") != spec.key.encode():
            return "not marked with this campaign's spec key"
        if not table.schema.remove_metadata().equals(schema.remove_metadata()):
            return "its columns are not the campaign's"
        if table.num_rows != n:
            return f"{table.num_rows} rows, not the {n} of runs [{lo}, {hi}) x {len(spec.designs)} design(s)"
        runs, designs = table.column("run").to_pylist(), table.column("design").to_pylist()
        want = [(i, d) for i in range(lo, hi) for d in spec.designs]
        if list(zip(runs, designs)) != want:
            bad = next(k for k, (a, b) in enumerate(zip(zip(runs, designs), want)) if a != b)
            return (f"row {bad} is run {runs[bad]} of {designs[bad]!r}, not run {want[bad][0]} of {want[bad][1]!r} "
                    f"(its rows are not runs [{lo}, {hi}) each once, as its name says)")
        if set(table.column("seed").to_pylist()) != {spec.seed}:
            return f"its seed column is not the campaign's seed {spec.seed}"
        return lo, hi, table

    def _scan(self, spec: CampaignSpec, move: bool = False) -> dict:
        """``{(lo, hi): (path, table)}`` of the chunks that pass :meth:`_check` and overlap no earlier one; the others
        warned about once (and, with `move`, by the writer only, moved into ``_quarantine/``)."""
        out = {}
        if not self.chunk_dir.is_dir():
            return out
        schema = _schema(spec)
        covered = np.zeros(spec.runs, dtype=bool)
        for p in sorted(self.chunk_dir.iterdir()):
            if p.name.startswith("."):
                continue                           # a writer's temporary file (skipped by datasets too)
            try:
                key = (*_stat_key(p), spec.key, spec.runs)      # a result holds for this file under this spec
                seen = self._checked.get(p.name)
                res = seen[1] if seen is not None and seen[0] == key else self._check(p, spec, schema)
            except FileNotFoundError:              # moved aside by the writer meanwhile
                continue
            self._checked[p.name] = (key, res)
            if not isinstance(res, str):
                lo, hi, table = res
                if covered[lo:hi].any():
                    res = "holds runs another chunk file holds"
                else:
                    covered[lo:hi] = True
                    out[(lo, hi)] = (p, table)
                    continue
            if move:
                self._quarantine(p, res)
            elif (p.name, key) not in self._warned:
                self._warned.add((p.name, key))
                warnings.warn(f"campaign store {self.root}: chunk file {p.name} ignored: {res} (`udesmc campaign run` "
                              f"moves it into {QUARANTINE_DIR}/ and computes its runs again)", CampaignStoreWarning,
                              stacklevel=3)
        return out

    def _quarantine(self, p: Path, reason: str) -> None:
        self.quarantine_dir.mkdir(mode=_FOLDER_MODE, exist_ok=True)
        k, dest = 0, self.quarantine_dir / f"{p.name}.bad"
        while dest.exists():
            k += 1
            dest = self.quarantine_dir / f"{p.name}.{k}.bad"
        os.replace(p, dest)                 # the name no longer ends in .parquet: no reader takes it for a chunk
        self._checked.pop(p.name, None)
        warnings.warn(f"campaign store {self.root}: chunk file {p.name} moved to {QUARANTINE_DIR}/{dest.name}: "
                      f"{reason}; its runs are computed again", CampaignStoreWarning, stacklevel=4)

    def chunks(self, spec: CampaignSpec) -> dict[tuple[int, int], Path]:
        """The complete chunk files of `spec`: ``{(lo, hi): path}``; any other file is skipped with one warning.

        A chunk file counts when its name is ``runs-LO-HI.parquet`` with 0 <= LO < HI <= runs and its
        rows, read in full (page checksums verified), are runs LO..HI-1 each once with every design
        in the spec's order, in the campaign's schema, with its seed, marked with `spec`'s key, and
        it holds no run that an earlier file (by name) holds. A file read once is not read again
        while it is unchanged.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign the files must belong to.

        Returns
        -------
        dict
            ``{(lo, hi): Path}`` sorted by file name (empty when there is no chunk folder).

        Warns
        -----
        CampaignStoreWarning
            Once per failing file, naming it and why it fails.
        """
        return {k: p for k, (p, _) in self._scan(spec).items()}

    def done(self, spec: CampaignSpec) -> np.ndarray:
        """Boolean (runs,): runs held by a complete chunk.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign.

        Returns
        -------
        ndarray of bool (spec.runs,)
            True where run i is in a complete chunk (:meth:`chunks`).
        """
        mask = np.zeros(spec.runs, dtype=bool)
        for lo, hi in self.chunks(spec):
            mask[lo:hi] = True
        return mask

    def columns(self) -> dict:
        """Every row's columns (:func:`read_rows`), sorted by run then design: ``{column: ndarray}``.

        Returns
        -------
        dict
            The campaign's columns (its schema, :func:`run_row`).
        """
        table = read_rows(self)
        return {n: table.column(n).to_numpy(zero_copy_only=False) for n in table.column_names}

    def write(self, lo: int, hi: int, table) -> Path:
        """Write the rows of runs [lo, hi) atomically.

        Parameters
        ----------
        lo, hi : int
            The runs [lo, hi) the rows belong to (they name the file).
        table : pyarrow.Table
            Their rows, every design (written zstd-compressed with page checksums and its schema's metadata).

        Returns
        -------
        Path
            The chunk file written, ``chunks/runs-LO-HI.parquet``.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd", write_page_checksum=True)
        path = self.chunk_dir / f"runs-{lo:09d}-{hi:09d}.parquet"
        atomic_write_bytes(path, sink.getvalue().to_pybytes(), mode=_FILE_MODE)
        return path


def read_rows(store):
    """All rows of a store as one pyarrow Table, sorted by run then design (the spec's order), each once.

    Parameters
    ----------
    store : str, Path or CampaignStore
        The campaign folder.

    Returns
    -------
    pyarrow.Table
        The rows of the complete chunks (:meth:`CampaignStore.chunks`; a failing file is skipped with
        one warning), in the campaign's schema; empty with that schema when no chunk is stored.

    Raises
    ------
    ConfigError
        If the folder holds no campaign (:meth:`CampaignStore.spec`).
    """
    import pyarrow as pa

    st = store if isinstance(store, CampaignStore) else CampaignStore(store)
    spec = st.spec()
    schema = _schema(spec)
    tables = [t.replace_schema_metadata(schema.metadata) for _, (_, t) in sorted(st._scan(spec).items())]
    if not tables:
        return schema.empty_table()
    return pa.concat_tables(tables)        # files in run order, each run's designs in the spec's order
