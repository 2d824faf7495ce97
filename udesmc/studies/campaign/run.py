"""Running a campaign: the chunks not yet stored, each one Dask task, on a ``distributed`` cluster (a local one by
default).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import socket
import threading
import time
from dataclasses import dataclass
from urllib.parse import urlsplit

import numpy as np

from ...errors import ConfigError
from ...util import ToDict
from .evaluation import evaluate_chunk
from .spec import CampaignSpec
from .store import CampaignStore, _schema

__all__ = ["CampaignRun", "run_campaign", "local_cluster", "dask_client", "dask_setup"]


def _chunk_task(spec_dict: dict, lo: int, hi: int):
    """One Dask task: the rows of runs [lo, hi) as a pyarrow Table (pure: same inputs, same table)."""
    import pyarrow as pa

    spec = CampaignSpec.from_dict(spec_dict)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = evaluate_chunk(spec, range(lo, hi))
    schema = _schema(spec)
    table = pa.Table.from_pylist(rows, schema=schema)
    meta = dict(schema.metadata)
    meta[b"udesmc.wall_s"] = repr(time.perf_counter() - t0).encode()
    meta[b"udesmc.cpu_s"] = repr(time.process_time() - c0).encode()
    meta[b"udesmc.pid"] = str(os.getpid()).encode()
    return table.replace_schema_metadata(meta)


@dataclass(frozen=True)
class CampaignRun(ToDict):
    """What one call of :func:`run_campaign` did.

    Attributes
    ----------
    store : str
        The campaign folder.
    runs : int
        The campaign's number of runs.
    designs : tuple of str
        The campaign's designs.
    chunks : int
        Chunks of the whole campaign now in the store.
    resumed_runs : int
        Runs found in the store before this call.
    computed_runs : int
        Runs this call computed.
    wall_s : float
        Wall time of this call (s).
    workers : int
        Dask workers used (0 = in process, or nothing to compute).
    compute_s : float
        The chunks' own evaluation time added up (s).
    compute_cpu_s : float
        The CPU time of the processes that evaluated them, added up over the chunks (s; unlike wall
        time, not stretched by other programs sharing the cores).
    """

    store: str
    runs: int
    designs: tuple[str, ...]
    chunks: int
    resumed_runs: int
    computed_runs: int
    wall_s: float
    workers: int
    compute_s: float
    compute_cpu_s: float = 0.0

def _plan(done: np.ndarray, chunk_size: int) -> list[tuple[int, int]]:
    """Contiguous ranges [lo, hi) of at most `chunk_size` runs covering the runs not done."""
    out = []
    i, n = 0, len(done)
    while i < n:
        if done[i]:
            i += 1
            continue
        j = i
        while j < n and not done[j] and j - i < chunk_size:
            j += 1
        out.append((i, j))
        i = j
    return out


def run_campaign(spec: CampaignSpec, store, client=None, *, n_workers: int | None = None,
                 chunk_size: int | None = None, progress=None, in_process: bool = False) -> CampaignRun:
    """Run (or resume) a campaign into `store`.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (:meth:`CampaignSpec.create`).
    store : str or Path
        The campaign folder (created; an existing one must hold the same spec).
    client : distributed.Client or str, optional
        A client, or a scheduler address ("tcp://HOST:PORT"). Default: a ``LocalCluster`` of
        `n_workers` single-threaded worker processes (default one per core), closed at the end.
    n_workers : int, optional
        Worker processes of the default local cluster, >= 1 (ignored with `client`).
    chunk_size : int, optional
        Runs per task; default about four chunks per worker, at most 50 runs.
    progress : callable, optional
        ``progress(done_runs, total_runs)`` after each stored chunk (and once at the start).
    in_process : bool
        Evaluate the chunks one after the other in this process, without Dask (the same rows).

    Returns
    -------
    CampaignRun

    Raises
    ------
    ConfigError
        A bad argument (before anything is created), another process writing the store (naming it), or
        a store that holds another campaign (:meth:`CampaignStore.open`).
    KeyboardInterrupt
        Passed on after the pending tasks are cancelled; every stored chunk is complete.
    """
    t0 = time.perf_counter()
    for name, v in (("workers", n_workers), ("chunk_size", chunk_size)):     # before anything is created
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1):
            raise ConfigError("", name, v, "must be an integer >= 1")
    if isinstance(client, str) and not in_process:
        _reachable(client, "scheduler")
    with CampaignStore(store).open(spec) as st:      # the one writer until the campaign ends, however it ends
        return _run_locked(spec, st, client, n_workers, chunk_size, progress, in_process, t0)


def _run_locked(spec, st, client, n_workers, chunk_size, progress, in_process, t0) -> CampaignRun:
    """:func:`run_campaign` once the store is opened (its lock held)."""
    done = st.done(spec)
    resumed = int(done.sum())
    todo = spec.runs - resumed
    workers_hint = n_workers or os.cpu_count() or 1
    size = int(chunk_size) if chunk_size else max(1, min(50, math.ceil(todo / (4 * workers_hint)) if todo else 1))
    plan = _plan(done, size)
    n_done = resumed
    compute = cpu = 0.0
    if progress:
        progress(n_done, spec.runs)

    def store_one(lo, hi, table):
        nonlocal n_done, compute, cpu
        st.write(lo, hi, table)
        meta = table.schema.metadata or {}
        compute += float(meta.get(b"udesmc.wall_s", b"0"))
        cpu += float(meta.get(b"udesmc.cpu_s", b"0"))
        n_done += hi - lo
        if progress:
            progress(n_done, spec.runs)

    workers = 0
    if plan and in_process:
        d = spec.to_dict()
        for lo, hi in plan:
            store_one(lo, hi, _chunk_task(d, lo, hi))
    elif plan:
        workers = _run_dask(spec, plan, client, n_workers, store_one)
    chunks = len(st.chunks(spec))
    return CampaignRun(store=str(st.root), runs=spec.runs, designs=spec.designs, chunks=chunks, resumed_runs=resumed,
                       computed_runs=n_done - resumed, wall_s=time.perf_counter() - t0, workers=workers,
                       compute_s=compute, compute_cpu_s=cpu)


def local_cluster(n_workers: int | None = None, processes: bool = True):
    """A ``distributed.LocalCluster`` on 127.0.0.1 of `n_workers` single-threaded workers (default one per core),
    without a dashboard (its HTTP server on a free port) and quiet logs.

    Parameters
    ----------
    n_workers : int, optional
        Number of workers; None: one per core (``os.cpu_count()``).
    processes : bool
        True: each worker a separate process on 127.0.0.1; False: worker threads in this process.

    Returns
    -------
    distributed.LocalCluster
        The running cluster; the caller closes it.

    Notes
    -----
    Ctrl-C in a terminal sends SIGINT to the whole process group, the worker processes too: they
    ignore it (from birth, and once started through :func:`dask_setup`), so this process alone
    handles it and nothing but its own line is printed. While the workers are being started (called
    from the main thread, about a second), this process ignores SIGINT too, which is how they inherit
    it: a Ctrl-C at that moment is not seen.
    """
    from distributed import LocalCluster

    where = {"host": "127.0.0.1", "preload": [__name__]} if processes else {}   # worker threads talk in process
    # Ctrl-C in a terminal interrupts the whole process group: the workers leave it to this process, which
    # cancels the tasks and closes them. They ignore SIGINT from birth (inherited across fork and exec while
    # this process ignores it, as they are started), and again once started (dask_setup: a worker the nanny
    # restarts later).
    quiet = processes and threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if quiet else None
    try:
        return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=processes,
                            dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.CRITICAL, **where)
    finally:
        if quiet:
            signal.signal(signal.SIGINT, previous)


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each worker process of :func:`local_cluster` as it starts: ignore SIGINT.

    Ctrl-C in a terminal reaches every process of the group; the process that runs the campaign
    handles it (cancels the tasks, closes the cluster, prints one line), so the workers print nothing.

    Parameters
    ----------
    worker : distributed.Worker
        The starting worker (unused).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _reachable(address: str, option: str) -> None:
    """Refuse at once a tcp:// scheduler address that is not tcp://HOST:PORT or where nothing listens (Dask's client
    would retry for 30 s)."""
    u = urlsplit(address if "://" in address else f"tcp://{address}")
    if u.scheme != "tcp":
        return                                   # other protocols: the client's own connect decides
    try:
        host, port = u.hostname, u.port
    except ValueError:                           # a port that is not a number
        host = port = None
    if not host or port is None:
        raise ConfigError("", option, address, "expected a scheduler address tcp://HOST:PORT")
    try:
        socket.create_connection((host, port), timeout=5.0).close()
    except OSError as exc:
        raise ConfigError("", option, address, f"cannot connect: nothing answers at {host}:{port} "
                          f"({exc.strerror or exc})") from None


@contextlib.contextmanager
def dask_client(client=None, n_workers: int | None = None, option: str = "scheduler"):
    """A ``distributed.Client`` for the block: `client` itself, one connected to a scheduler address, or one
    of a new :func:`local_cluster`; what it made is closed at the end (an error while closing after an
    interrupt does not hide the interrupt).

    Parameters
    ----------
    client : distributed.Client, str or None
        A client, a scheduler address ("tcp://HOST:PORT"), or None for a local cluster.
    n_workers : int, optional
        The local cluster's workers (default one per core).
    option : str
        The option named when the address cannot be reached.

    Yields
    ------
    distributed.Client

    Raises
    ------
    ConfigError
        If the scheduler cannot be reached (naming `option` and the address).
    """
    from distributed import Client

    own = []
    try:
        if client is None:
            cluster = local_cluster(n_workers)
            own.append(cluster)
            client = Client(cluster)
            own.insert(0, client)
        elif isinstance(client, str):
            _reachable(client, option)
            try:
                client = Client(client, timeout=30)
            except (OSError, TimeoutError, ValueError) as exc:     # ValueError: an address Dask cannot parse
                raise ConfigError("", option, client, f"cannot connect ({exc})") from None
            own.append(client)
        yield client
    finally:
        for obj in own:
            try:
                obj.close()
            except Exception:   # closing after an interrupt must not hide it
                pass


def _run_dask(spec, plan, client, n_workers, store_one) -> int:
    """Submit the chunks of `plan` as pure tasks and store each as it completes; returns the worker count."""
    from distributed import as_completed

    with dask_client(client, n_workers) as client:
        d = spec.to_dict()
        futures = {client.submit(_chunk_task, d, lo, hi, key=f"udesmc-chunk-{spec.key}-{lo}-{hi}", pure=True): (lo, hi)
                   for lo, hi in plan}
        try:
            for fut in as_completed(futures):
                lo, hi = futures[fut]
                store_one(lo, hi, fut.result())
                fut.release()
        except BaseException:
            client.cancel(list(futures))
            raise
        return len(client.scheduler_info().get("workers", {}))
