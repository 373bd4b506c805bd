"""Limit the BLAS thread pool of the running process (OpenBLAS via ctypes; no extra dependency).

Why: the tracker's normal equations are small (a few thousand rows x ~40 columns). On this 2-core
machine, shared with other processes, multi-threaded OpenBLAS spends ~77 ms in a 7000 x 37
``A.T @ A`` that takes ~0.5 ms single-threaded (measured), i.e. it dominates a frame. Setting
``OPENBLAS_NUM_THREADS=1`` works only before numpy is imported; this module changes the pool size
of the already loaded library with its ``*openblas_set_num_threads*`` entry point.
"""
from __future__ import annotations

import ctypes

__all__ = ['set_blas_threads']

_SYMBOLS = (
    'scipy_openblas_set_num_threads64_',
    'scipy_openblas_set_num_threads',
    'openblas_set_num_threads64_',
    'openblas_set_num_threads',
)


def _loaded_openblas() -> list[str]:
    try:
        with open('/proc/self/maps', encoding='utf-8') as fh:
            paths = {line.split()[-1] for line in fh if 'openblas' in line.lower() and '/' in line}
    except OSError:
        return []
    return sorted(paths)


def set_blas_threads(n: int) -> bool:
    """Set the OpenBLAS thread count of every loaded OpenBLAS library.

    Args:
        n: threads (>= 1).

    Returns:
        True if at least one library accepted the call (False: no OpenBLAS found, nothing done).
    """
    import numpy  # noqa: F401  (make sure numpy's BLAS is loaded)

    done = False
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in _SYMBOLS:
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(int(n)))
                done = True
                break
    return done
