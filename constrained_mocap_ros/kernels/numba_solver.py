"""Compiled (numba) kernels of the solver step: point-line residuals and rows, the factored normal
equations, residual norms and row checks.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_types import _JIT, _F1, _F2, _F3, _I1

__all__ = ['point_line_residuals', 'point_line_jacobian', 'segment_normal_equations', 'row_norms', 'line_row_checks',
           'data_normal_equations', 'data_distances']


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


@numba.njit(**_JIT)
def _accumulate_rows(h6, g6, rows, res, w, r):  # pragma: no cover - compiled
    """``h6 += w L^T L`` (upper triangle) and ``g6 += w L^T b`` of one item's ``r`` rows ``L`` (r, 6)."""
    for a in range(r):
        wb = w * res[a]
        for c in range(6):
            lc = rows[a, c]
            g6[c] += lc * wb
            wl = w * lc
            for d in range(c, 6):
                h6[c, d] += wl * rows[a, d]


@numba.njit(**_JIT)
def _map_segments(h6, g6, used, twist_map):  # pragma: no cover - compiled
    """``H = sum_s T_s^T H_s T_s``, ``g = sum_s T_s^T g_s`` over the used segments (``h6``: upper triangles)."""
    n_seg, _, dof = twist_map.shape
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


@numba.njit(**_JIT)
def _robust_weight(d, loss, scale):  # pragma: no cover - compiled
    """``solver.robust.robust_weights`` of one distance (the same formulas)."""
    if loss == 1:
        return min(1.0, scale / max(d, 1e-300))
    if loss == 2:
        q = d / scale
        return 1.0 / (1.0 + q * q)
    return 1.0


@numba.njit(**_JIT)
def _moved(seg2world, s, px, py, pz):  # pragma: no cover - compiled
    """``R_s x + t_s``, summed as :func:`point_line_residuals` does."""
    x = seg2world[s, 0, 0] * px + seg2world[s, 0, 1] * py + seg2world[s, 0, 2] * pz + seg2world[s, 0, 3]
    y = seg2world[s, 1, 0] * px + seg2world[s, 1, 1] * py + seg2world[s, 1, 2] * pz + seg2world[s, 1, 3]
    z = seg2world[s, 2, 0] * px + seg2world[s, 2, 1] * py + seg2world[s, 2, 2] * pz + seg2world[s, 2, 3]
    return x, y, z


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
    n_seg = twist_map.shape[0]
    k, r, _ = jacobian.shape
    h6 = np.zeros((n_seg, 6, 6))
    g6 = np.zeros((n_seg, 6))
    used = np.zeros(n_seg, np.bool_)
    for i in range(k):
        s = segments[i]
        used[s] = True
        _accumulate_rows(h6[s], g6[s], jacobian[i], residual[i], weights[i], r)
    return _map_segments(h6, g6, used, twist_map)


@numba.njit(**_JIT)
def _moved_as_einsum(seg2world, s, px, py, pz):  # pragma: no cover - compiled
    """``R_s x + t_s`` summed as ``KinematicTree.transform_points`` (numpy's einsum over a 3-long
    axis adds the first and last products first, here; any order agrees to round-off)."""
    x = (seg2world[s, 0, 0] * px + seg2world[s, 0, 2] * pz) + seg2world[s, 0, 1] * py + seg2world[s, 0, 3]
    y = (seg2world[s, 1, 0] * px + seg2world[s, 1, 2] * pz) + seg2world[s, 1, 1] * py + seg2world[s, 1, 3]
    z = (seg2world[s, 2, 0] * px + seg2world[s, 2, 2] * pz) + seg2world[s, 2, 1] * py + seg2world[s, 2, 3]
    return x, y, z


@numba.njit(**_JIT)
def _segment_sums_of_rows(kind, segments, seg2world, points, lines_n, lines_m, targets, weights, loss, scale, data_scale,
                          dist, offset, h6, g6, used):  # pragma: no cover - compiled
    """The per-segment sums ``h6[s] += w L^T L`` (upper triangle), ``g6[s] += w L^T b`` of
    :func:`data_normal_equations`' point-line (``kind`` 0) or point-target (1) rows, and their
    distances into ``dist[offset:]``: the products and sums of ``segment_normal_equations`` on the
    rows of ``point_line_jacobian`` / ``solver.rows.point_twist_jacobian``, in the same order per
    sum, with a run of items on one segment summed in local variables (the sums through memory
    were bound by their store-to-load latency: ~7x slower).
    """
    k = points.shape[0]
    cur = -1
    h00 = h01 = h02 = h03 = h04 = h05 = h11 = h12 = h13 = h14 = h15 = h22 = h23 = h24 = h25 = 0.0
    h33 = h34 = h35 = h44 = h45 = h55 = 0.0
    g0 = g1 = g2 = g3 = g4 = g5 = 0.0
    for i in range(k):
        s = segments[i]
        if s != cur:
            if cur >= 0:
                h6[cur, 0, 0], h6[cur, 0, 1], h6[cur, 0, 2], h6[cur, 0, 3] = h00, h01, h02, h03
                h6[cur, 0, 4], h6[cur, 0, 5], h6[cur, 1, 1] = h04, h05, h11
                h6[cur, 1, 2], h6[cur, 1, 3], h6[cur, 1, 4], h6[cur, 1, 5] = h12, h13, h14, h15
                h6[cur, 2, 2], h6[cur, 2, 3], h6[cur, 2, 4] = h22, h23, h24
                h6[cur, 2, 5], h6[cur, 3, 3], h6[cur, 3, 4], h6[cur, 3, 5] = h25, h33, h34, h35
                h6[cur, 4, 4], h6[cur, 4, 5], h6[cur, 5, 5] = h44, h45, h55
                g6[cur, 0], g6[cur, 1], g6[cur, 2], g6[cur, 3], g6[cur, 4], g6[cur, 5] = g0, g1, g2, g3, g4, g5
            h00, h01, h02, h03 = h6[s, 0, 0], h6[s, 0, 1], h6[s, 0, 2], h6[s, 0, 3]
            h04, h05, h11 = h6[s, 0, 4], h6[s, 0, 5], h6[s, 1, 1]
            h12, h13, h14, h15 = h6[s, 1, 2], h6[s, 1, 3], h6[s, 1, 4], h6[s, 1, 5]
            h22, h23, h24 = h6[s, 2, 2], h6[s, 2, 3], h6[s, 2, 4]
            h25, h33, h34, h35 = h6[s, 2, 5], h6[s, 3, 3], h6[s, 3, 4], h6[s, 3, 5]
            h44, h45, h55 = h6[s, 4, 4], h6[s, 4, 5], h6[s, 5, 5]
            g0, g1, g2, g3, g4, g5 = g6[s, 0], g6[s, 1], g6[s, 2], g6[s, 3], g6[s, 4], g6[s, 5]
            cur = s
            used[s] = True
        if kind == 0:
            x, y, z = _moved(seg2world, s, points[i, 0], points[i, 1], points[i, 2])
            n0, n1, n2 = lines_n[i, 0], lines_n[i, 1], lines_n[i, 2]
            b0 = y * n2 - z * n1 - lines_m[i, 0]
            b1 = z * n0 - x * n2 - lines_m[i, 1]
            b2 = x * n1 - y * n0 - lines_m[i, 2]
            # [n]x G(X), G = [-[X]x, I] (point_line_jacobian's products).
            r00, r01, r02 = n1 * y - n2 * (-z), n1 * (-x) - n2 * 0.0, n1 * 0.0 - n2 * x
            r03, r04, r05 = n1 * 0.0 - n2 * 0.0, n1 * 0.0 - n2 * 1.0, n1 * 1.0 - n2 * 0.0
            r10, r11, r12 = n2 * 0.0 - n0 * y, n2 * z - n0 * (-x), n2 * (-y) - n0 * 0.0
            r13, r14, r15 = n2 * 1.0 - n0 * 0.0, n2 * 0.0 - n0 * 0.0, n2 * 0.0 - n0 * 1.0
            r20, r21, r22 = n0 * (-z) - n1 * 0.0, n0 * 0.0 - n1 * z, n0 * x - n1 * (-y)
            r23, r24, r25 = n0 * 0.0 - n1 * 1.0, n0 * 1.0 - n1 * 0.0, n0 * 0.0 - n1 * 0.0
        else:
            x, y, z = _moved_as_einsum(seg2world, s, points[i, 0], points[i, 1], points[i, 2])
            b0 = targets[i, 0] - x
            b1 = targets[i, 1] - y
            b2 = targets[i, 2] - z
            # G(X) = [-[X]x, I] (solver.rows.point_twist_jacobian).
            r00, r01, r02, r03, r04, r05 = 0.0, z, -y, 1.0, 0.0, 0.0
            r10, r11, r12, r13, r14, r15 = -z, 0.0, x, 0.0, 1.0, 0.0
            r20, r21, r22, r23, r24, r25 = y, -x, 0.0, 0.0, 0.0, 1.0
        d = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        dist[offset + i] = d
        w = weights[i] * (_robust_weight(d, loss, scale) * data_scale)
        wb = w * b0
        g0 += r00 * wb
        wl = w * r00
        h00 += wl * r00; h01 += wl * r01; h02 += wl * r02; h03 += wl * r03; h04 += wl * r04; h05 += wl * r05
        g1 += r01 * wb
        wl = w * r01
        h11 += wl * r01; h12 += wl * r02; h13 += wl * r03; h14 += wl * r04; h15 += wl * r05
        g2 += r02 * wb
        wl = w * r02
        h22 += wl * r02; h23 += wl * r03; h24 += wl * r04; h25 += wl * r05
        g3 += r03 * wb
        wl = w * r03
        h33 += wl * r03; h34 += wl * r04; h35 += wl * r05
        g4 += r04 * wb
        wl = w * r04
        h44 += wl * r04; h45 += wl * r05
        g5 += r05 * wb
        wl = w * r05
        h55 += wl * r05
        wb = w * b1
        g0 += r10 * wb
        wl = w * r10
        h00 += wl * r10; h01 += wl * r11; h02 += wl * r12; h03 += wl * r13; h04 += wl * r14; h05 += wl * r15
        g1 += r11 * wb
        wl = w * r11
        h11 += wl * r11; h12 += wl * r12; h13 += wl * r13; h14 += wl * r14; h15 += wl * r15
        g2 += r12 * wb
        wl = w * r12
        h22 += wl * r12; h23 += wl * r13; h24 += wl * r14; h25 += wl * r15
        g3 += r13 * wb
        wl = w * r13
        h33 += wl * r13; h34 += wl * r14; h35 += wl * r15
        g4 += r14 * wb
        wl = w * r14
        h44 += wl * r14; h45 += wl * r15
        g5 += r15 * wb
        wl = w * r15
        h55 += wl * r15
        wb = w * b2
        g0 += r20 * wb
        wl = w * r20
        h00 += wl * r20; h01 += wl * r21; h02 += wl * r22; h03 += wl * r23; h04 += wl * r24; h05 += wl * r25
        g1 += r21 * wb
        wl = w * r21
        h11 += wl * r21; h12 += wl * r22; h13 += wl * r23; h14 += wl * r24; h15 += wl * r25
        g2 += r22 * wb
        wl = w * r22
        h22 += wl * r22; h23 += wl * r23; h24 += wl * r24; h25 += wl * r25
        g3 += r23 * wb
        wl = w * r23
        h33 += wl * r23; h34 += wl * r24; h35 += wl * r25
        g4 += r24 * wb
        wl = w * r24
        h44 += wl * r24; h45 += wl * r25
        g5 += r25 * wb
        wl = w * r25
        h55 += wl * r25
    if cur >= 0:
        h6[cur, 0, 0], h6[cur, 0, 1], h6[cur, 0, 2], h6[cur, 0, 3] = h00, h01, h02, h03
        h6[cur, 0, 4], h6[cur, 0, 5], h6[cur, 1, 1] = h04, h05, h11
        h6[cur, 1, 2], h6[cur, 1, 3], h6[cur, 1, 4], h6[cur, 1, 5] = h12, h13, h14, h15
        h6[cur, 2, 2], h6[cur, 2, 3], h6[cur, 2, 4] = h22, h23, h24
        h6[cur, 2, 5], h6[cur, 3, 3], h6[cur, 3, 4], h6[cur, 3, 5] = h25, h33, h34, h35
        h6[cur, 4, 4], h6[cur, 4, 5], h6[cur, 5, 5] = h44, h45, h55
        g6[cur, 0], g6[cur, 1], g6[cur, 2], g6[cur, 3], g6[cur, 4], g6[cur, 5] = g0, g1, g2, g3, g4, g5


@numba.njit((_F3, _F3, _I1, _F2, _F2, _F2, _F1, _I1, _F2, _F2, _F1, nt.int64, nt.float64, nt.float64), **_JIT)
def data_normal_equations(seg2world, twist_map, l_segments, l_points, lines_n, lines_m, l_weights,
                          t_segments, t_points, t_targets, t_weights, loss, scale, data_scale):  # pragma: no cover - compiled
    """The normal equations of the solver's data rows, point-line and point-target, in one call:
    what ``solver.Problem.row_blocks`` and ``normal_equations`` do for these two blocks (residuals,
    their norms, robust IRLS weights times ``data_scale``, the factored rows, the per-segment
    accumulation), the same operations in the same order, so the same numbers.

    Args:
        seg2world: shape (S, 4, 4), segment motions at the pose.
        twist_map: shape (S, 6, D), ``solver.rows.segment_twist_map`` at the pose.
        l_segments, l_points, lines_n, lines_m, l_weights: the point-line rows (unit ``n``).
        t_segments, t_points, t_targets, t_weights: the point-target rows.
        loss: robust loss code (``solver.robust.LOSS_CODES``: 0 none, 1 huber, 2 cauchy); scale: its scale (m); data_scale: the data normalisation.

    Returns:
        ``(dist (K + T,), H (D, D), g (D,))``: the distances (point-line first), and
        ``H_lines + H_targets``, ``g_lines + g_targets``.
    """
    n_seg, _, dof = twist_map.shape
    k = l_points.shape[0]
    nt_ = t_points.shape[0]
    dist = np.empty(k + nt_)
    h6 = np.zeros((n_seg, 6, 6))
    g6 = np.zeros((n_seg, 6))
    used = np.zeros(n_seg, np.bool_)
    _segment_sums_of_rows(0, l_segments, seg2world, l_points, lines_n, lines_m, lines_m, l_weights, loss, scale,
                          data_scale, dist, 0, h6, g6, used)
    hess, grad = _map_segments(h6, g6, used, twist_map)
    if nt_ == 0:
        return dist, hess, grad
    h6[...] = 0.0
    g6[...] = 0.0
    used[...] = False
    _segment_sums_of_rows(1, t_segments, seg2world, t_points, t_points, t_points, t_targets, t_weights, loss, scale,
                          data_scale, dist, k, h6, g6, used)
    h_t, g_t = _map_segments(h6, g6, used, twist_map)
    for j in range(dof):
        grad[j] += g_t[j]
        for l in range(dof):
            hess[j, l] += h_t[j, l]
    return dist, hess, grad


@numba.njit((_F3, _I1, _F2, _F2, _F2, _I1, _F2, _F2), **_JIT)
def data_distances(seg2world, l_segments, l_points, lines_n, lines_m, t_segments, t_points, t_targets):  # pragma: no cover - compiled
    """The distances of :func:`data_normal_equations` alone (``solver.Problem.data_distances``):
    point-line distances, then point-target distances (m)."""
    k = l_points.shape[0]
    nt_ = t_points.shape[0]
    dist = np.empty(k + nt_)
    for i in range(k):
        x, y, z = _moved(seg2world, l_segments[i], l_points[i, 0], l_points[i, 1], l_points[i, 2])
        n0, n1, n2 = lines_n[i, 0], lines_n[i, 1], lines_n[i, 2]
        r0 = y * n2 - z * n1 - lines_m[i, 0]
        r1 = z * n0 - x * n2 - lines_m[i, 1]
        r2 = x * n1 - y * n0 - lines_m[i, 2]
        dist[i] = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    for i in range(nt_):
        x, y, z = _moved_as_einsum(seg2world, t_segments[i], t_points[i, 0], t_points[i, 1], t_points[i, 2])
        r0 = t_targets[i, 0] - x
        r1 = t_targets[i, 1] - y
        r2 = t_targets[i, 2] - z
        dist[k + i] = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    return dist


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
