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
           'data_normal_equations', 'data_distances', 'damped_solve', 'pair_residuals', 'pair_normal_equations',
           'target_row_checks']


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
    rows = np.empty((3, 6))
    res = np.empty(3)
    for i in range(k):
        s = l_segments[i]
        x, y, z = _moved(seg2world, s, l_points[i, 0], l_points[i, 1], l_points[i, 2])
        n0, n1, n2 = lines_n[i, 0], lines_n[i, 1], lines_n[i, 2]
        res[0] = y * n2 - z * n1 - lines_m[i, 0]
        res[1] = z * n0 - x * n2 - lines_m[i, 1]
        res[2] = x * n1 - y * n0 - lines_m[i, 2]
        d = np.sqrt(res[0] * res[0] + res[1] * res[1] + res[2] * res[2])
        dist[i] = d
        # [n]x G(X), G = [-[X]x, I] (point_line_jacobian's products).
        rows[0, 0] = n1 * y - n2 * (-z)
        rows[0, 1] = n1 * (-x) - n2 * 0.0
        rows[0, 2] = n1 * 0.0 - n2 * x
        rows[0, 3] = n1 * 0.0 - n2 * 0.0
        rows[0, 4] = n1 * 0.0 - n2 * 1.0
        rows[0, 5] = n1 * 1.0 - n2 * 0.0
        rows[1, 0] = n2 * 0.0 - n0 * y
        rows[1, 1] = n2 * z - n0 * (-x)
        rows[1, 2] = n2 * (-y) - n0 * 0.0
        rows[1, 3] = n2 * 1.0 - n0 * 0.0
        rows[1, 4] = n2 * 0.0 - n0 * 0.0
        rows[1, 5] = n2 * 0.0 - n0 * 1.0
        rows[2, 0] = n0 * (-z) - n1 * 0.0
        rows[2, 1] = n0 * 0.0 - n1 * z
        rows[2, 2] = n0 * x - n1 * (-y)
        rows[2, 3] = n0 * 0.0 - n1 * 1.0
        rows[2, 4] = n0 * 1.0 - n1 * 0.0
        rows[2, 5] = n0 * 0.0 - n1 * 0.0
        used[s] = True
        _accumulate_rows(h6[s], g6[s], rows, res, l_weights[i] * (_robust_weight(d, loss, scale) * data_scale), 3)
    hess, grad = _map_segments(h6, g6, used, twist_map)
    if nt_ == 0:
        return dist, hess, grad
    h6[...] = 0.0
    g6[...] = 0.0
    used[...] = False
    for i in range(nt_):
        s = t_segments[i]
        x, y, z = _moved_as_einsum(seg2world, s, t_points[i, 0], t_points[i, 1], t_points[i, 2])
        res[0] = t_targets[i, 0] - x
        res[1] = t_targets[i, 1] - y
        res[2] = t_targets[i, 2] - z
        d = np.sqrt(res[0] * res[0] + res[1] * res[1] + res[2] * res[2])
        dist[k + i] = d
        # G(X) = [-[X]x, I] (solver.rows.point_twist_jacobian).
        rows[...] = 0.0
        rows[0, 1], rows[0, 2] = z, -y
        rows[1, 0], rows[1, 2] = -z, x
        rows[2, 0], rows[2, 1] = y, -x
        rows[0, 3] = rows[1, 4] = rows[2, 5] = 1.0
        used[s] = True
        _accumulate_rows(h6[s], g6[s], rows, res, t_weights[i] * (_robust_weight(d, loss, scale) * data_scale), 3)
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


@numba.njit(**_JIT)
def _first_bad_segment(segments, n_segments):  # pragma: no cover - compiled
    """Position of the first segment index outside ``[0, n_segments)``, -1 if none."""
    for i in range(segments.shape[0]):
        if segments[i] < 0 or segments[i] >= n_segments:
            return i
    return -1


@numba.njit((_I1, _F2, _F2, _F2, _F1, nt.float64, nt.int64), **_JIT)
def line_row_checks(segments, points, lines_n, lines_m, weights, min_norm, n_segments):  # pragma: no cover - compiled
    """``solver.data.clean_correspondences``' checks in one pass: the segment indices, the direction
    norms (bit-equal to ``np.linalg.norm``), which rows are usable (all numbers finite, direction
    norm above ``min_norm``) and whether the usable rows' directions are unit (within 1e-12).

    Returns:
        ``(norm (N,), ok (N,) bool, bad, dropped, unit)``: ``bad`` the position of the first
        segment index outside ``[0, n_segments)`` (-1: none; the other outputs are then incomplete),
        ``dropped`` the rows not ok.
    """
    n = points.shape[0]
    norm = np.empty(n)
    ok = np.empty(n, np.bool_)
    bad = _first_bad_segment(segments, n_segments)
    if bad >= 0:
        return norm, ok, bad, 0, False
    dropped = 0
    unit = True
    for i in range(n):
        d = np.sqrt(lines_n[i, 0] * lines_n[i, 0] + lines_n[i, 1] * lines_n[i, 1] + lines_n[i, 2] * lines_n[i, 2])
        norm[i] = d
        good = np.isfinite(weights[i]) and d > min_norm
        for c in range(3):
            good = good and np.isfinite(points[i, c]) and np.isfinite(lines_n[i, c]) and np.isfinite(lines_m[i, c])
        ok[i] = good
        if not good:
            dropped += 1
        elif abs(d - 1.0) > 1e-12:
            unit = False
    return norm, ok, bad, dropped, unit


@numba.njit((_I1, _F2, _F2, _F1, nt.int64), **_JIT)
def target_row_checks(segments, points, targets, weights, n_segments):  # pragma: no cover - compiled
    """``solver.data.clean_targets``' checks in one pass: the segment indices and which rows are
    usable (all numbers finite).

    Returns:
        ``(ok (N,) bool, bad, dropped)``: as :func:`line_row_checks`.
    """
    n = points.shape[0]
    ok = np.empty(n, np.bool_)
    bad = _first_bad_segment(segments, n_segments)
    if bad >= 0:
        return ok, bad, 0
    dropped = 0
    for i in range(n):
        good = np.isfinite(weights[i])
        for c in range(3):
            good = good and np.isfinite(points[i, c]) and np.isfinite(targets[i, c])
        ok[i] = good
        if not good:
            dropped += 1
    return ok, bad, dropped


@numba.njit((_F2, _F1, _F1, _F1, _F1, _F1, nt.boolean), **_JIT)
def damped_solve(hess, grad, damping, theta, lower, upper, clamp):  # pragma: no cover - compiled
    """``solver.damped.damped_solve`` in one call: solve ``(H + diag(damping)) chi = g``; with ``clamp``, a
    joint whose increment would leave ``[lower, upper]`` gets the increment that lands on the limit
    and the other unknowns are solved again with it fixed (at most one pass per unknown).

    The same passes and LAPACK solve (``np.linalg.solve``: numba calls SciPy's LAPACK) as the
    numpy reference; only the sum over the fixed unknowns of a later pass is a plain loop, so the
    results agree to round-off. ~0.03 ms against ~0.1 ms per pass in numpy for 37 unknowns.

    Returns:
        ``(chi, ok)``: ok False when a matrix is singular or a result not finite (chi then undefined).
    """
    dof = grad.shape[0]
    mat = hess.copy()
    for i in range(dof):
        mat[i, i] += damping[i]
    free = np.ones(dof, dtype=np.bool_)
    chi = np.zeros(dof)
    for _ in range(dof):
        nfree = 0
        for i in range(dof):
            if free[i]:
                nfree += 1
        idx = np.empty(nfree, dtype=np.int64)
        k = 0
        for i in range(dof):
            if free[i]:
                idx[k] = i
                k += 1
        sub = np.empty((nfree, nfree))
        rhs = np.empty(nfree)
        for a in range(nfree):
            ia = idx[a]
            acc = grad[ia]
            for j in range(dof):
                if not free[j]:
                    acc -= mat[ia, j] * chi[j]
            rhs[a] = acc
            for b in range(nfree):
                sub[a, b] = mat[ia, idx[b]]
        try:
            part = np.linalg.solve(sub, rhs)
        except Exception:  # noqa: BLE001 - numba raises LinAlgError for a singular matrix
            return chi, False
        for a in range(nfree):
            if not np.isfinite(part[a]):
                return chi, False
            chi[idx[a]] = part[a]
        if not clamp:
            return chi, True
        moved = False
        for j in range(dof - 6):
            if not free[6 + j]:
                continue
            new = theta[j] + chi[6 + j]
            if new < lower[j] or new > upper[j]:
                chi[6 + j] = min(max(new, lower[j]), upper[j]) - theta[j]
                free[6 + j] = False
                moved = True
        if not moved:
            return chi, True
    return chi, True


@numba.njit(**_JIT)
def _pair_point(seg2world, s, px, py, pz):  # pragma: no cover - compiled
    """A constraint side's world point: segment ``s``'s motion of (px, py, pz), or the world point itself (s < 0)."""
    if s < 0:
        return px, py, pz
    return _moved(seg2world, s, px, py, pz)


@numba.njit((_F3, _I1, _F2, _I1, _F2), **_JIT)
def pair_residuals(seg2world, seg_a, pts_a, seg_b, pts_b):  # pragma: no cover - compiled
    """``P_a - P_b`` of every constraint pair (``rows.constraint_residuals``), shape (k, 3): side b on
    segment ``seg_b`` or, where it is -1, the world point ``pts_b``."""
    k = seg_a.shape[0]
    out = np.empty((k, 3))
    for i in range(k):
        ax, ay, az = _pair_point(seg2world, seg_a[i], pts_a[i, 0], pts_a[i, 1], pts_a[i, 2])
        bx, by, bz = _pair_point(seg2world, seg_b[i], pts_b[i, 0], pts_b[i, 1], pts_b[i, 2])
        out[i, 0] = ax - bx
        out[i, 1] = ay - by
        out[i, 2] = az - bz
    return out


@numba.njit((_F3, _F3, _I1, _F2, _I1, _F2, _F1, _F2, _F1), **_JIT)
def pair_normal_equations(seg2world, twist_map, seg_a, pts_a, seg_b, pts_b, weights, hess, grad):  # pragma: no cover - compiled
    """The relative constraint rows (``rows.relative_constraint_rows``: ``(J_a - J_b) chi = P_b - P_a``,
    both sides moving, weight ``w`` per pair) added to ``hess += w J^T J`` and ``grad += w J^T (P_b - P_a)``
    in place; returns ``P_a - P_b`` (k, 3).

    A side's point Jacobian is ``G(X) T_s`` with ``G(X) = [-[X]x, I]`` and the segment's twist map
    ``T_s`` (``rows.segment_twist_map``); a world point (segment -1) does not move.
    """
    k = seg_a.shape[0]
    dof = twist_map.shape[2]
    c = np.empty((k, 3))
    jac = np.zeros((3, dof))
    for i in range(k):
        sa, sb = seg_a[i], seg_b[i]
        ax, ay, az = _pair_point(seg2world, sa, pts_a[i, 0], pts_a[i, 1], pts_a[i, 2])
        bx, by, bz = _pair_point(seg2world, sb, pts_b[i, 0], pts_b[i, 1], pts_b[i, 2])
        c[i, 0] = ax - bx
        c[i, 1] = ay - by
        c[i, 2] = az - bz
        t = twist_map[sa]
        u = twist_map[max(sb, 0)]
        for d in range(dof):
            # G(a) T: rows (z w1 - y w2 + v0, x w2 - z w0 + v1, y w0 - x w1 + v2) of the column's twist.
            jac[0, d] = az * t[1, d] - ay * t[2, d] + t[3, d]
            jac[1, d] = ax * t[2, d] - az * t[0, d] + t[4, d]
            jac[2, d] = ay * t[0, d] - ax * t[1, d] + t[5, d]
            if sb >= 0:
                jac[0, d] -= bz * u[1, d] - by * u[2, d] + u[3, d]
                jac[1, d] -= bx * u[2, d] - bz * u[0, d] + u[4, d]
                jac[2, d] -= by * u[0, d] - bx * u[1, d] + u[5, d]
        w = weights[i]
        for r in range(3):
            res = -c[i, r]
            for p in range(dof):
                jp = w * jac[r, p]
                if jp == 0.0:
                    continue
                grad[p] += jp * res
                for q in range(dof):
                    hess[p, q] += jp * jac[r, q]
    return c
