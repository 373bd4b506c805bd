"""Compiled (numba) kernels of the solver step: point-line residuals and rows, the factored normal
equations, residual norms and row checks.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_types import _JIT, _F1, _F2, _F3, _I1

__all__ = ['point_line_residuals', 'point_line_jacobian', 'segment_normal_equations', 'row_norms', 'line_row_checks']


@numba.njit((_F3, _I1, _F2, _F2, _F2), **_JIT)
def point_line_residuals(seg2world, segments, points, lines_n, lines_m):  # pragma: no cover - compiled
    """World points ``X' = R_s x + t_s`` and residuals ``X' x n - m``: ``solver.rows.point_line_residuals``
    (numpy: ``KinematicTree.transform_points`` and ``np.cross``) in one loop.

    Args:
        seg2world: shape (S, 4, 4), segment motions.
        segments: shape (P,), segment of every point.
        points: shape (P, 3), reference points (m).
        lines_n, lines_m: shape (P, 3), the Plücker lines.

    Returns:
        ``(world (P, 3), residual (P, 3))``.
    """
    k = points.shape[0]
    world = np.empty((k, 3))
    res = np.empty((k, 3))
    for i in range(k):
        s = segments[i]
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        x = seg2world[s, 0, 0] * px + seg2world[s, 0, 1] * py + seg2world[s, 0, 2] * pz + seg2world[s, 0, 3]
        y = seg2world[s, 1, 0] * px + seg2world[s, 1, 1] * py + seg2world[s, 1, 2] * pz + seg2world[s, 1, 3]
        z = seg2world[s, 2, 0] * px + seg2world[s, 2, 1] * py + seg2world[s, 2, 2] * pz + seg2world[s, 2, 3]
        world[i, 0], world[i, 1], world[i, 2] = x, y, z
        n0, n1, n2 = lines_n[i, 0], lines_n[i, 1], lines_n[i, 2]
        res[i, 0] = y * n2 - z * n1 - lines_m[i, 0]
        res[i, 1] = z * n0 - x * n2 - lines_m[i, 1]
        res[i, 2] = x * n1 - y * n0 - lines_m[i, 2]
    return world, res


@numba.njit((_F2, _F2), **_JIT)
def point_line_jacobian(world, lines_n):  # pragma: no cover - compiled
    """``[n]x G(X')`` per point, shape (P, 3, 6), ``G(X) = [-[X]x, I]``: the rows of
    ``solver.rows.point_line_rows`` (numpy: ``_cross_columns(n, point_twist_jacobian(X'))``) in one loop.
    """
    k = world.shape[0]
    out = np.zeros((k, 3, 6))
    g = np.zeros((3, 6))
    for i in range(k):
        x, y, z = world[i, 0], world[i, 1], world[i, 2]
        g[0, 1], g[0, 2] = z, -y
        g[1, 0], g[1, 2] = -z, x
        g[2, 0], g[2, 1] = y, -x
        g[0, 3] = g[1, 4] = g[2, 5] = 1.0
        n0, n1, n2 = lines_n[i, 0], lines_n[i, 1], lines_n[i, 2]
        for c in range(6):
            out[i, 0, c] = n1 * g[2, c] - n2 * g[1, c]
            out[i, 1, c] = n2 * g[0, c] - n0 * g[2, c]
            out[i, 2, c] = n0 * g[1, c] - n1 * g[0, c]
    return out


@numba.njit((_F3, _F2, _F1, _I1, _F3), **_JIT)
def segment_normal_equations(jacobian, residual, weights, segments, twist_map):  # pragma: no cover - compiled
    """``H = sum_s T_s^T (sum_i w_i L_i^T L_i) T_s`` and ``g = sum_s T_s^T (sum_i w_i L_i^T b_i)`` of
    one factored row block: the factored branch of ``solver.Problem.normal_equations`` (numpy).

    Args:
        jacobian: shape (K, R, 6), rows ``L_i`` per correspondence in segment-twist coordinates.
        residual: shape (K, R), residuals ``b_i``.
        weights: shape (K,), row weights ``w_i``.
        segments: shape (K,), segment of each correspondence.
        twist_map: shape (S, 6, D), ``T_s`` (segment twist from the D parameters).

    Returns:
        ``(H (D, D), g (D,))``.
    """
    n_seg, _, dof = twist_map.shape
    k, r, _ = jacobian.shape
    h6 = np.zeros((n_seg, 6, 6))
    g6 = np.zeros((n_seg, 6))
    used = np.zeros(n_seg, np.bool_)
    for i in range(k):
        s = segments[i]
        used[s] = True
        w = weights[i]
        for a in range(r):
            wb = w * residual[i, a]
            for c in range(6):
                lc = jacobian[i, a, c]
                g6[s, c] += lc * wb
                wl = w * lc
                for d in range(c, 6):
                    h6[s, c, d] += wl * jacobian[i, a, d]
    hess = np.zeros((dof, dof))
    grad = np.zeros(dof)
    tmp = np.empty((6, dof))
    for s in range(n_seg):
        if not used[s]:
            continue
        for c in range(6):
            for d in range(c + 1, 6):
                h6[s, d, c] = h6[s, c, d]
        # tmp = H_s T_s; H += T_s^T tmp; g += T_s^T g_s. Columns of T_s that are zero (joints not
        # moving segment s) are skipped.
        for c in range(6):
            for j in range(dof):
                acc = 0.0
                for d in range(6):
                    acc += h6[s, c, d] * twist_map[s, d, j]
                tmp[c, j] = acc
        for j in range(dof):
            nz = False
            for c in range(6):
                if twist_map[s, c, j] != 0.0:
                    nz = True
                    break
            if not nz:
                continue
            gj = 0.0
            for c in range(6):
                gj += twist_map[s, c, j] * g6[s, c]
            grad[j] += gj
            for l in range(dof):
                acc = 0.0
                for c in range(6):
                    acc += twist_map[s, c, j] * tmp[c, l]
                hess[j, l] += acc
    return hess, grad


@numba.njit((_F2,), **_JIT)
def row_norms(a):  # pragma: no cover - compiled
    """Euclidean norm of every row of an (N, 3) array: ``np.linalg.norm(a, axis=1)`` (numpy: a
    reduction along a 3-long axis, slow per call), the same sum order, bit-equal."""
    n = a.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = np.sqrt(a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1] + a[i, 2] * a[i, 2])
    return out


@numba.njit((_F2, _F2, _F2, _F1, nt.float64), **_JIT)
def line_row_checks(points, lines_n, lines_m, weights, min_norm):  # pragma: no cover - compiled
    """``solver.data.clean_correspondences``' checks in one pass: the direction norms (bit-equal to
    ``np.linalg.norm``) and which rows are usable (all numbers finite, direction norm above
    ``min_norm``).

    Returns:
        ``(norm (N,), ok (N,) bool)``.
    """
    n = points.shape[0]
    norm = np.empty(n)
    ok = np.empty(n, np.bool_)
    for i in range(n):
        d = np.sqrt(lines_n[i, 0] * lines_n[i, 0] + lines_n[i, 1] * lines_n[i, 1] + lines_n[i, 2] * lines_n[i, 2])
        norm[i] = d
        good = np.isfinite(weights[i]) and d > min_norm
        for c in range(3):
            good = good and np.isfinite(points[i, c]) and np.isfinite(lines_n[i, c]) and np.isfinite(lines_m[i, c])
        ok[i] = good
    return norm, ok
