"""One BLAS thread around the linear analysis' small-matrix work.

The analysis does thousands of LAPACK calls on 2 x 2 to 30 x 30 matrices; with OpenBLAS
left at its default threads, each call wakes a pool that spins for longer than the work
takes (the report ran 4-5 times slower on two cores). :func:`small_matrix_work` limits the
BLAS pool to one thread for the duration of a public entry point of :mod:`udesmc.linear`
and restores it afterwards; nested entry points do not touch it again. One
``threadpoolctl.ThreadpoolController`` is made on first use (``threadpool_limits`` itself
re-scans the loaded libraries at every call, about 2 ms).
"""

from __future__ import annotations

import functools
import threading

__all__ = ["small_matrix_work", "single_blas_thread"]

_state = threading.local()
_controller = None


class single_blas_thread:
    """Context manager: BLAS limited to one thread inside (re-entrant, per thread)."""

    def __enter__(self):
        global _controller
        depth = getattr(_state, "depth", 0)
        _state.depth = depth + 1
        self._limit = None
        if depth == 0:
            if _controller is None:
                from threadpoolctl import ThreadpoolController

                _controller = ThreadpoolController()
            self._limit = _controller.limit(limits=1, user_api="blas")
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
