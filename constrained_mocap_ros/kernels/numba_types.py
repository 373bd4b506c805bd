"""The compile options and array types every numba kernel module of this package shares."""
from __future__ import annotations

from numba import types as nt

#: ``cache=True``: compiled code on disk next to each module (see :func:`.set_cache_dir`).
_JIT = {'cache': True, 'nogil': True, 'fastmath': False}
_F1, _F2, _F3 = nt.float64[::1], nt.float64[:, ::1], nt.float64[:, :, ::1]
_I1 = nt.int64[::1]
