"""Compiled (numba) kernel of the forward kinematics (``KinematicTree._forward_uncached``).

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np

from .numba_types import _JIT, _F1, _F2, _F3, _I1, _fma

__all__ = ['forward_kinematics']


@numba.njit((_F3, _I1), **_JIT)
def _gather(stack, position):  # pragma: no cover - compiled
    """``stack[position]`` of (N, 4, 4) motions, element by element."""
    out = np.empty((position.shape[0], 4, 4))
    for k in range(position.shape[0]):
        p = position[k]
        for a in range(4):
            for b in range(4):
                out[k, a, b] = stack[p, a, b]
    return out


@numba.njit((_F1, _F1, _F3, _F3, _F2, _F2, _I1, _I1, _I1), **_JIT)
def forward_kinematics(sin, cos, hat, hat2, q, model2world, pred, segment_position, joint_position):  # pragma: no cover - compiled
    """Segment and joint motions: ``KinematicTree._forward_uncached`` (numpy: the joints' exponentials
    as batched arrays, then one batched matmul per depth of the tree) in one loop over the joints.

    The exponential ``R = I + sin K + (1 - cos) K^2``, ``t = q - R q`` and the chain products
    ``M[pred(j)] @ exp_j`` with numpy's roundings: its matmuls are OpenBLAS's fused chains from
    zero (:func:`.numba_types._fma`), so the motions are bit-equal where numpy's BLAS fuses
    (x86-64 with FMA; round-off elsewhere). ``sin`` and ``cos`` come from numpy (its SIMD
    ``np.sin`` is not libm's).

    Args:
        sin, cos: shape (n,), of the joint angles (times the axis norms), joints in depth order.
        hat, hat2: shape (n, 3, 3), ``K`` and ``K @ K`` of the unit axes, depth order.
        q: shape (n, 3), the joints' points, depth order.
        model2world: shape (4, 4), the root motion.
        pred: shape (n,), position (depth order; n: the root motion) of the motion before each joint.
        segment_position, joint_position: positions of each segment's and joint's motion.

    Returns:
        ``(segments (S, 4, 4), joints (n, 4, 4))``.
    """
    n = sin.shape[0]
    stack = np.empty((n + 1, 4, 4))
    for a in range(4):
        for b in range(4):
            stack[n, a, b] = model2world[a, b]
    exp = np.zeros((4, 4))
    exp[3, 3] = 1.0
    for i in range(n):  # depth order: a joint's predecessor is made before it
        s, c1 = sin[i], 1.0 - cos[i]
        for a in range(3):
            for b in range(3):
                v = s * hat[i, a, b]
                v = v + c1 * hat2[i, a, b]
                if a == b:
                    v = v + 1.0
                exp[a, b] = v
        for a in range(3):
            acc = _fma(exp[a, 0], q[i, 0], 0.0)
            acc = _fma(exp[a, 1], q[i, 1], acc)
            acc = _fma(exp[a, 2], q[i, 2], acc)
            exp[a, 3] = q[i, a] - acc
        p = pred[i]
        for a in range(4):
            for b in range(4):
                acc = _fma(stack[p, a, 0], exp[0, b], 0.0)
                acc = _fma(stack[p, a, 1], exp[1, b], acc)
                acc = _fma(stack[p, a, 2], exp[2, b], acc)
                acc = _fma(stack[p, a, 3], exp[3, b], acc)
                stack[i, a, b] = acc
    return _gather(stack, segment_position), _gather(stack, joint_position)
