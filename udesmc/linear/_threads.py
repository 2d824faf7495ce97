"""One BLAS thread around the linear analysis' small-matrix work.

The analysis does thousands of LAPACK calls on 2 x 2 to 30 x 30 matrices; with OpenBLAS
left at its default threads, each call wakes a pool that spins for longer than the work
takes (the report ran 4-5 times slower on two cores). :func:`small_matrix_work` limits the
BLAS pool to one thread for the duration of a public entry point of :mod:`udesmc.linear`
and restores it afterwards; nested entry points do not touch it again. One
``threadpoolctl.ThreadpoolController`` is made on first use (``threadpool_limits`` itself
re-scans the loaded libraries at every call, about 2 ms).

``UDESMC_BLAS_THREADS`` (a positive integer, default 1) sets the number of threads the limit allows: the
report's reproducibility check regenerates it with two threads to show that its files do not depend on
it (:func:`blas_threads`).
"""

from __future__ import annotations

import functools
import os
import threading

__all__ = ["small_matrix_work", "single_blas_thread", "blas_threads"]

_state = threading.local()
_controller = None


def blas_threads() -> int:
    """The BLAS threads :class:`single_blas_thread` allows: ``UDESMC_BLAS_THREADS``, default 1.

    Returns
    -------
    int
        >= 1.

    Raises
    ------
    ConfigError
        If ``UDESMC_BLAS_THREADS`` is set but is not a positive integer.
    """
    raw = os.environ.get("UDESMC_BLAS_THREADS", "").strip()
    if not raw:
        return 1
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        from ..errors import ConfigError

        raise ConfigError("<environment>", "UDESMC_BLAS_THREADS", raw, "must be a positive integer")
    return n


class single_blas_thread:
    """Context manager: BLAS limited to one thread inside (re-entrant, per thread); to
    ``UDESMC_BLAS_THREADS`` threads where that is set (:func:`blas_threads`)."""

    def __enter__(self):
        global _controller
        depth = getattr(_state, "depth", 0)
        _state.depth = depth + 1
        self._limit = None
        if depth == 0:
            if _controller is None:
                from threadpoolctl import ThreadpoolController

                _controller = ThreadpoolController()
            self._limit = _controller.limit(limits=blas_threads(), user_api="blas")
        return self

    def __exit__(self, *exc):
        _state.depth -= 1
        if self._limit is not None:
            self._limit.restore_original_limits()
        return False


def small_matrix_work(fun):
    """Decorator: run `fun` inside :class:`single_blas_thread`.

    Parameters
    ----------
    fun : callable
        The function to wrap (a public entry point of :mod:`udesmc.linear`).

    Returns
    -------
    callable
        A wrapper with `fun`'s name, docstring and signature (``functools.wraps``) that calls
        `fun` with BLAS limited to one thread and returns what `fun` returns.
    """

    @functools.wraps(fun)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return fun(*args, **kwargs)

    return wrapper
