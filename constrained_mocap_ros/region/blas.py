"""Limit the BLAS thread pools of the running process (threadpoolctl).

Why: the tracker's normal equations are small (a few thousand rows x ~40 columns). On this 2-core
machine, shared with other processes, multi-threaded OpenBLAS spends ~77 ms in a 7000 x 37
``A.T @ A`` that takes ~0.5 ms single-threaded (measured), i.e. it dominates a frame. Setting
``OPENBLAS_NUM_THREADS=1`` works only before numpy is imported; :mod:`threadpoolctl` changes the
pool size of the already loaded libraries.
"""
from __future__ import annotations

__all__ = ['set_blas_threads']


def set_blas_threads(n: int) -> bool:
    """Set the thread count of every BLAS library loaded in this process, for good.

    Args:
        n: threads (>= 1).

    Returns:
        True if at least one BLAS library was found (False: none loaded, nothing done).
    """
    import numpy  # noqa: F401  (make sure numpy's BLAS is loaded)
    from threadpoolctl import ThreadpoolController

    blas = ThreadpoolController().select(user_api='blas')
    if not blas.info():
        return False
    # limit() returns a context manager that would restore the old counts on exit; not exiting
    # it keeps the new count for the life of the process, which is what the tracker wants.
    blas.limit(limits=int(n))
    return True
