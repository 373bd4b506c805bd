"""The compile options and array types every numba kernel module of this package shares."""
from __future__ import annotations

from numba import types as nt
from numba.extending import intrinsic

#: ``cache=True``: compiled code on disk next to each module (see :func:`.set_cache_dir`).
_JIT = {'cache': True, 'nogil': True, 'fastmath': False}
_F1, _F2, _F3 = nt.float64[::1], nt.float64[:, ::1], nt.float64[:, :, ::1]
_I1 = nt.int64[::1]


@intrinsic
def _fma(typingctx, a, b, c):  # pragma: no cover - compiled
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``; Python 3.11 has no ``math.fma``).

    OpenBLAS's dgemm kernels (numpy's matmul) sum their products as such a chain from zero: the
    kernels that replace a numpy matmul make the same chain to give the same bits.
    """
    sig = nt.float64(nt.float64, nt.float64, nt.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)  # llvmlite's IRBuilder: a call of llvm.fma.f64

    return sig, codegen
