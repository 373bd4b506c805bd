"""Compiled (numba) kernels of the tracker's hot path; select them through :mod:`constrained_mocap_ros.kernels`.

Each function does what the numpy reference named in its docstring does, sample by sample in one
loop (same formulas, same rounding: ``np.rint`` is numpy's round-half-to-even), so the results
agree to round-off. Arrays in, arrays out, compiled in nopython mode for the one signature given
(callers pass C-contiguous float64 / int64 arrays), eagerly at import and cached on disk.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

__all__ = ['contour_samples', 'force_split', 'lab_bin_index', 'plucker_from_normalised', 'project_points',
           'density_histograms', 'point_line_jacobian', 'point_line_residuals', 'region_log_ratio_sum', 'segment_normal_equations',
           'silhouette_labels', 'transform_points', 'smooth_histograms', 'blend_density_rows', 'density_ratio_table', 'row_norms', 'line_row_checks']

_JIT = {'cache': True, 'nogil': True, 'fastmath': False}
_F1, _F2, _F3 = nt.float64[::1], nt.float64[:, ::1], nt.float64[:, :, ::1]
_I1 = nt.int64[::1]


@numba.njit((_F2, _F2, _I1, nt.int32[:, :], nt.int64, nt.int64, _F2, nt.int64, nt.float64, nt.float64, nt.float64),
            **_JIT)
def force_split(q, nrm, segments, bins, ox, oy, ratio, k, step, min_evidence, min_weight):  # pragma: no cover - compiled
    """The force of every contour sample: :func:`.forces.contour_forces` (numpy) in one loop.

    Args:
        q: shape (N, 2), contour samples (px).
        nrm: shape (N, 2), unit outward normals.
        segments: shape (N,), segment index of each sample.
        bins: shape (H, W) int32, colour bin indices of the crop.
        ox, oy: image pixel of ``bins[0, 0]``.
        ratio: shape (S + 1, B), the densities' clipped log-ratio table.
        k: samples each side of the contour.
        step: distance between samples (px).
        min_evidence, min_weight: the weight rule of :class:`.forces.ForceConfig`.

    Returns:
        ``(shift (N,), weights (N,), evidence (N,), shifted (N, 2))``.
    """
    n = q.shape[0]
    h, w = bins.shape
    kk = 2 * k
    shift = np.empty(n)
    weights = np.empty(n)
    evidence = np.empty(n)
    shifted = np.empty((n, 2))
    s = np.empty(kk)
    score = np.empty(kk + 1)
    den_evidence = max(min_evidence, 1e-9)
    for i in range(n):
        seg = segments[i]
        qx, qy, nx, ny = q[i, 0], q[i, 1], nrm[i, 0], nrm[i, 1]
        total = 0.0
        mag = 0.0
        for j in range(kk):
            t = (j - k + 0.5) * step
            ix = np.int64(np.rint(qx + t * nx)) - ox
            iy = np.int64(np.rint(qy + t * ny)) - oy
            if ix >= 0 and ix < w and iy >= 0 and iy < h:
                v = ratio[seg, bins[iy, ix]]
            else:
                v = 0.0
            s[j] = v
            total += v
            mag += abs(v)
        # score_j = sum_{k<j} s_k - sum_{k>=j} s_k, minus the tie-break toward the smallest shift.
        csum = 0.0
        best = 0
        best_score = -np.inf
        for j in range(kk + 1):
            if j > 0:
                csum += s[j - 1]
            boundary = j * step - k * step
            sc = 2.0 * csum - total - 1e-6 * abs(boundary)
            score[j] = sc
            if sc > best_score:
                best_score = sc
                best = j
        sh = best * step - k * step
        if best > 0 and best < kk:
            sm, s0, sp = score[best - 1], score[best], score[best + 1]
            den = sm - 2.0 * s0 + sp
            if den < -1e-9:
                delta = 0.5 * (sm - sp) / den
                sh += min(max(delta, -0.5), 0.5) * step
        shift[i] = sh
        weights[i] = min(max((mag / kk) / den_evidence, min_weight), 1.0)
        evidence[i] = 0.5 * (s[k - 1] + s[k])
        shifted[i, 0] = qx + sh * nx
        shifted[i, 1] = qy + sh * ny
    return shift, weights, evidence, shifted


@numba.njit((_F2, _F2, _I1, _I1, _I1, nt.int64, nt.uint8[:, ::1], nt.int64, nt.int64, nt.float64, nt.int64,
             nt.int64, nt.float64, nt.float64, nt.int64), **_JIT)
def contour_samples(pix, vertices, ea, eb, epart, n_parts, labels, x0, y0, spacing, width, height,
                    inside_px, outside_px, background):  # pragma: no cover - compiled
    """Sample the hull edges and keep the visible outer-contour samples: the tail of
    :func:`.silhouette.render_silhouette` (numpy) after the hulls are filled.

    Args:
        pix: shape (V, 2), projected vertices (px).
        vertices: shape (V, 3), reference-configuration vertices (m).
        ea, eb: shape (E,), first and second vertex of every hull edge (indices into ``pix``).
        epart: shape (E,), part of every edge.
        n_parts: number of parts.
        labels: shape (h, w) uint8, the filled label image of the ROI.
        x0, y0: ROI origin (px).
        spacing: contour sample spacing (px).
        width, height: image size (px).
        inside_px, outside_px: visibility test offsets (px).
        background: the background label.

    Returns:
        ``(points (N, 2), normals (N, 2), ref_points (N, 3), parts (N,))`` of the visible samples.
    """
    ne = ea.shape[0]
    keep = np.zeros(ne, np.bool_)
    length = np.empty(ne)
    normal = np.empty((ne, 2))
    centre = np.zeros((n_parts, 2))
    count = np.zeros(n_parts, np.int64)
    for e in range(ne):
        dx = pix[eb[e], 0] - pix[ea[e], 0]
        dy = pix[eb[e], 1] - pix[ea[e], 1]
        ln = np.sqrt(dx * dx + dy * dy)
        length[e] = ln
        if ln > 1e-9:
            keep[e] = True
            p = epart[e]
            centre[p, 0] += pix[ea[e], 0]
            centre[p, 1] += pix[ea[e], 1]
            count[p] += 1
    for p in range(n_parts):
        c = max(count[p], 1)
        centre[p, 0] /= c
        centre[p, 1] /= c
    total = 0
    nsamp = np.zeros(ne, np.int64)
    for e in range(ne):
        if not keep[e]:
            continue
        ax, ay = pix[ea[e], 0], pix[ea[e], 1]
        dx, dy = pix[eb[e], 0] - ax, pix[eb[e], 1] - ay
        tx, ty = dx / length[e], dy / length[e]
        nx, ny = ty, -tx
        p = epart[e]
        if nx * (ax + 0.5 * dx - centre[p, 0]) + ny * (ay + 0.5 * dy - centre[p, 1]) < 0:
            nx, ny = -nx, -ny
        normal[e, 0], normal[e, 1] = nx, ny
        nsamp[e] = max(1, np.int64(np.ceil(length[e] / spacing)))
        total += nsamp[e]
    h, w = labels.shape
    points = np.empty((total, 2))
    normals = np.empty((total, 2))
    refs = np.empty((total, 3))
    parts = np.empty(total, np.int64)
    out = 0
    for e in range(ne):
        if not keep[e]:
            continue
        a, b, p = ea[e], eb[e], epart[e]
        ax, ay = pix[a, 0], pix[a, 1]
        dx, dy = pix[b, 0] - ax, pix[b, 1] - ay
        nx, ny = normal[e, 0], normal[e, 1]
        ns = nsamp[e]
        for i in range(ns):
            t = i / ns
            qx, qy = ax + t * dx, ay + t * dy
            lx, ly = qx - x0, qy - y0
            ix = np.int64(np.rint(lx - inside_px * nx))
            iy = np.int64(np.rint(ly - inside_px * ny))
            if not (ix >= 0 and ix < w and iy >= 0 and iy < h):
                continue
            if labels[iy, ix] != p:
                continue
            ox = np.int64(np.rint(lx + outside_px * nx))
            oy = np.int64(np.rint(ly + outside_px * ny))
            if not (ox >= 0 and ox < w and oy >= 0 and oy < h):
                continue
            if labels[oy, ox] != background:
                continue
            if not (qx >= 0 and qx <= width - 1 and qy >= 0 and qy <= height - 1):
                continue
            points[out, 0], points[out, 1] = qx, qy
            normals[out, 0], normals[out, 1] = nx, ny
            for c in range(3):
                va = vertices[a, c]
                refs[out, c] = va + t * (vertices[b, c] - va)
            parts[out] = p
            out += 1
    return points[:out], normals[:out], refs[:out], parts[:out]


@numba.njit((_F2, _F2, _F1), **_JIT)
def plucker_from_normalised(xy, rot, centre):  # pragma: no cover - compiled
    """Plücker lines ``(n, m)`` of undistorted normalised coordinates: the tail of
    :meth:`Camera.plucker_lines` (numpy) after the undistortion.

    Args:
        xy: shape (N, 2), normalised coordinates in the optical frame.
        rot: shape (3, 3), camera-to-world rotation.
        centre: shape (3,), camera centre in the world (m).

    Returns:
        ``(n (N, 3) unit directions, m (N, 3) moments c x n)``.
    """
    n_pts = xy.shape[0]
    n = np.empty((n_pts, 3))
    m = np.empty((n_pts, 3))
    cx, cy, cz = centre[0], centre[1], centre[2]
    for i in range(n_pts):
        x, y = xy[i, 0], xy[i, 1]
        a = x * rot[0, 0] + y * rot[0, 1] + rot[0, 2]
        b = x * rot[1, 0] + y * rot[1, 1] + rot[1, 2]
        c = x * rot[2, 0] + y * rot[2, 1] + rot[2, 2]
        norm = np.sqrt(a * a + b * b + c * c)
        a, b, c = a / norm, b / norm, c / norm
        n[i, 0], n[i, 1], n[i, 2] = a, b, c
        m[i, 0] = cy * c - cz * b
        m[i, 1] = cz * a - cx * c
        m[i, 2] = cx * b - cy * a
    return n, m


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


@numba.njit((nt.uint8[:, :, ::1], nt.int32[::1], nt.int32[::1], nt.int32[::1]), **_JIT)
def lab_bin_index(lab, lut_l, lut_a, lut_b):  # pragma: no cover - compiled
    """Colour bin of every pixel of a CIELab image: the lookup-and-add tail of
    :func:`.densities.lab_bins` (numpy) after ``cv2.cvtColor``, one pass, no temporaries.

    Args:
        lab: shape (H, W, 3) uint8, 8-bit CIELab.
        lut_l, lut_a, lut_b: shape (256,), per-channel bin offsets (pre-multiplied by the strides).

    Returns:
        shape (H, W) int32 bin indices.
    """
    h, w, _ = lab.shape
    out = np.empty((h, w), np.int32)
    for y in range(h):
        for x in range(w):
            out[y, x] = lut_l[lab[y, x, 0]] + lut_a[lab[y, x, 1]] + lut_b[lab[y, x, 2]]
    return out


@numba.njit((_F2, _F2, nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64), **_JIT)
def project_points(points, world2camera, fx, fy, cx, cy, dist, model):  # pragma: no cover - compiled
    """Pixels and depths of world points: :meth:`Camera.project_with_depth` (numpy) in one loop.

    Args:
        points: shape (N, 3), world points (m).
        world2camera: shape (4, 4).
        fx, fy, cx, cy: the intrinsics (px).
        dist: shape (8,), ``k1 k2 p1 p2 k3 k4 k5 k6`` (zeros past the model's coefficients).
        model: 0 no distortion, 1 plumb_bob, 2 rational_polynomial.

    Returns:
        ``(pixels (N, 2), NaN where not in front; depth (N,))``.
    """
    n = points.shape[0]
    pixels = np.empty((n, 2))
    depth = np.empty(n)
    k1, k2, p1, p2, k3, k4, k5, k6 = dist[0], dist[1], dist[2], dist[3], dist[4], dist[5], dist[6], dist[7]
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        xc = world2camera[0, 0] * px + world2camera[0, 1] * py + world2camera[0, 2] * pz + world2camera[0, 3]
        yc = world2camera[1, 0] * px + world2camera[1, 1] * py + world2camera[1, 2] * pz + world2camera[1, 3]
        zc = world2camera[2, 0] * px + world2camera[2, 1] * py + world2camera[2, 2] * pz + world2camera[2, 3]
        depth[i] = zc
        if not zc > 1e-6:  # camera.pinhole.MIN_DEPTH
            pixels[i, 0] = np.nan
            pixels[i, 1] = np.nan
            continue
        x, y = xc / zc, yc / zc
        if model != 0:
            r2 = x * x + y * y
            r4 = r2 * r2
            r6 = r4 * r2
            radial = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
            if model == 2:
                radial = radial / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
            xy2 = 2.0 * x * y
            xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
            yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
            x, y = xd, yd
        pixels[i, 0] = fx * x + cx
        pixels[i, 1] = fy * y + cy
    return pixels, depth


@numba.njit((_F1, _F1, nt.int64, nt.int64, _I1), **_JIT)
def _wrapped_hull(x, y, lo, hi, out):  # pragma: no cover - compiled
    """Convex hull of the points ``lo:hi`` of ``(x, y)`` by gift wrapping (Jarvis' march).

    Writes the hull's point indices to ``out`` (size >= hi - lo + 1) from the leftmost point (lowest
    y among equals) in the order of positive shoelace area in image coordinates, the order of
    ``cv2.convexHull(clockwise=False)``; collinear and repeated points are dropped, as OpenCV drops
    them. No sort: O(points x hull vertices), a few microseconds for a part's ~100 vertices.
    Returns the hull's size.
    """
    start = lo
    for i in range(lo + 1, hi):
        if x[i] < x[start] or (x[i] == x[start] and y[i] < y[start]):
            start = i
    # Akl-Toussaint: points strictly inside the octagon of the extreme points in x, y, x + y and
    # x - y cannot be hull vertices; the march visits the others only.
    ext = np.empty(8, np.int64)
    for e in range(8):
        ext[e] = lo
    for i in range(lo, hi):
        if x[i] < x[ext[0]]:
            ext[0] = i
        if x[i] + y[i] < x[ext[1]] + y[ext[1]]:
            ext[1] = i
        if y[i] < y[ext[2]]:
            ext[2] = i
        if y[i] - x[i] < y[ext[3]] - x[ext[3]]:
            ext[3] = i
        if x[i] > x[ext[4]]:
            ext[4] = i
        if x[i] + y[i] > x[ext[5]] + y[ext[5]]:
            ext[5] = i
        if y[i] > y[ext[6]]:
            ext[6] = i
        if y[i] - x[i] > y[ext[7]] - x[ext[7]]:
            ext[7] = i
    # ext is the octagon in the march's orientation; inside is to the left of all its edges.
    cand = np.empty(hi - lo, np.int64)
    nc = 0
    for i in range(lo, hi):
        inside = True
        for e in range(8):
            a = ext[e]
            b = ext[(e + 1) % 8]
            c = (x[b] - x[a]) * (y[i] - y[a]) - (y[b] - y[a]) * (x[i] - x[a])
            if c <= 0.0:
                inside = False
                break
        if not inside:
            cand[nc] = i
            nc += 1
    k = 0
    p = start
    while k < hi - lo:
        out[k] = p
        k += 1
        q = -1
        for ci in range(nc):
            i = cand[ci]
            if x[i] == x[p] and y[i] == y[p]:
                continue
            if q < 0:
                q = i
                continue
            c = (x[q] - x[p]) * (y[i] - y[p]) - (y[q] - y[p]) * (x[i] - x[p])
            if c < 0.0:
                q = i
            elif c == 0.0:
                dq = (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2
                di = (x[i] - x[p]) ** 2 + (y[i] - y[p]) ** 2
                if di > dq:
                    q = i
        if q < 0 or q == start:
            break
        p = q
    return k


@numba.njit((nt.uint8[:, ::1], _F1, _F1, nt.int64, nt.int64, nt.float64, _F1, _F1), **_JIT)
def _fill_grown_convex(labels, hx, hy, m, value, grow, xl, xr):  # pragma: no cover - compiled
    """Set ``labels`` to ``value`` at every pixel whose centre lies in the convex polygon
    ``(hx, hy)[:m]`` grown by the L1 ball of radius ``grow`` (px).

    The grown polygon is the Minkowski sum with the diamond ``|dx| + |dy| <= grow`` (their edges
    merged by angle; ``(hx, hy)`` must be in positive shoelace order, as :func:`_wrapped_hull` gives
    it). An 8-connected line covers the pixels within L1 distance 0.5 of it, so ``grow`` 0.5 is
    about the region OpenCV's ``fillConvexPoly(LINE_8)`` paints (its outline plus the inside; ~2 % of
    a silhouette's pixels differ, all on outlines). ``xl``, ``xr`` are scratch rows (size >= labels' height).
    """
    h, w = labels.shape
    # Minkowski sum of the polygon (positive orientation) and the diamond: merge their edges by
    # angle, both starting at their vertex of least y (then least x).
    start = 0
    for i in range(1, m):
        if hy[i] < hy[start] or (hy[i] == hy[start] and hx[i] < hx[start]):
            start = i
    dx = np.array([0.0, grow, 0.0, -grow])
    dy = np.array([-grow, 0.0, grow, 0.0])
    k = m + 4
    gx = np.empty(k)
    gy = np.empty(k)
    i = j = n = 0
    while (i < m or j < 4) and n < k:
        a, b = (start + i) % m, j % 4
        gx[n], gy[n] = hx[a] + dx[b], hy[a] + dy[b]
        n += 1
        a1, b1 = (start + i + 1) % m, (j + 1) % 4
        if i < m and hx[a1] == hx[a] and hy[a1] == hy[a]:
            i += 1  # two hull vertices rounded to one point: no edge
            n -= 1
            continue
        c = (hx[a1] - hx[a]) * (dy[b1] - dy[b]) - (hy[a1] - hy[a]) * (dx[b1] - dx[b])
        if j >= 4 or (i < m and c > 0.0):
            i += 1
        elif i >= m or c < 0.0:
            j += 1
        else:
            i += 1
            j += 1
    k = n
    if k < 3:
        return
    ymin, ymax = gy[0], gy[0]
    for i in range(k):
        ymin = min(ymin, gy[i])
        ymax = max(ymax, gy[i])
    r0 = max(0, np.int64(np.ceil(ymin)))
    r1 = min(h - 1, np.int64(np.floor(ymax)))
    if r1 < r0:
        return
    for row in range(r0, r1 + 1):
        xl[row] = np.inf
        xr[row] = -np.inf
    # Each edge widens the span of the rows whose centre line it crosses.
    for i in range(k):
        ax, ay = gx[i], gy[i]
        j = i + 1 if i + 1 < k else 0
        bx, by = gx[j], gy[j]
        lo, hi = min(ay, by), max(ay, by)
        e0 = max(r0, np.int64(np.ceil(lo)))
        e1 = min(r1, np.int64(np.floor(hi)))
        if hi == lo:
            for row in range(e0, e1 + 1):
                xl[row] = min(xl[row], min(ax, bx))
                xr[row] = max(xr[row], max(ax, bx))
            continue
        slope = (bx - ax) / (by - ay)
        for row in range(e0, e1 + 1):
            xx = ax + (row - ay) * slope
            xl[row] = min(xl[row], xx)
            xr[row] = max(xr[row], xx)
    for row in range(r0, r1 + 1):
        c0 = max(0, np.int64(np.ceil(xl[row])))
        c1 = min(w - 1, np.int64(np.floor(xr[row])))
        for col in range(c0, c1 + 1):
            labels[row, col] = value


@numba.njit((_F2, _F1, _I1, _I1, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.float64,
             nt.float64, nt.float64), **_JIT)
def silhouette_labels(pix, depth, offsets, part_segment, margin, bx0, by0, bx1, by1, background, near, fill_scale,
                      grow):  # pragma: no cover - compiled
    """The region of interest, label image and hull edges of the posed parts: the head of
    :func:`.silhouette.render_silhouette` (numpy: ``cv2.convexHull`` and ``cv2.fillConvexPoly`` per part)
    for all parts in one call.

    Parts are drawn far to near by mean depth; a part is drawn only with every vertex deeper than
    ``near``. Hulls are taken of the float32 ROI coordinates (as the reference passes them to OpenCV),
    filled at vertices rounded to ``1 / fill_scale`` px, grown by ``grow`` (:func:`_fill_grown_convex`).

    Args:
        pix: shape (V, 2), projected vertices (px).
        depth: shape (V,), their depths (m).
        offsets: shape (P + 1,), vertices of part p are ``offsets[p]:offsets[p + 1]``.
        part_segment: shape (P,), segment of every part (-1: occluder).
        margin: ROI margin around the projected model (px).
        bx0, by0, bx1, by1: the box the ROI is clipped to (px, exclusive upper bounds).
        background: the label of background pixels.
        near: near plane (m).
        fill_scale: vertex rounding of the fill (``1 << FILL_SHIFT``).
        grow: the fill's growth (px; see :func:`_fill_grown_convex`).

    Returns:
        ``(status, roi (4,), labels (h, w) uint8, ea, eb, epart, area, occluders)``: status 0 nothing
        in front or the ROI is empty (roi zeros), 1 no model part was drawn, 2 drawn; ``ea``, ``eb``
        the first and second vertex of every hull edge of the drawn model parts, ``epart`` their part;
        ``area`` the model's pixels; ``occluders`` the occluder parts in front, far to near.
    """
    n_parts = part_segment.shape[0]
    nv = pix.shape[0]
    front = np.zeros(n_parts, np.bool_)
    pdepth = np.zeros(n_parts)
    xmin, ymin, xmax, ymax = np.inf, np.inf, -np.inf, -np.inf
    for p in range(n_parts):
        ok = True
        s = 0.0
        for v in range(offsets[p], offsets[p + 1]):
            if not depth[v] > near:
                ok = False
            s += depth[v]
        front[p] = ok
        pdepth[p] = s / max(offsets[p + 1] - offsets[p], 1)
        if ok and part_segment[p] >= 0:
            for v in range(offsets[p], offsets[p + 1]):
                xmin = min(xmin, pix[v, 0])
                xmax = max(xmax, pix[v, 0])
                ymin = min(ymin, pix[v, 1])
                ymax = max(ymax, pix[v, 1])
    roi = np.zeros(4, np.int64)
    empty = np.full((0, 0), background, np.uint8)
    no_edges = np.zeros(0, np.int64)
    if not xmin <= xmax:
        return 0, roi, empty, no_edges, no_edges, no_edges, 0, no_edges
    x0 = max(np.int64(np.floor(xmin)) - margin, bx0)
    y0 = max(np.int64(np.floor(ymin)) - margin, by0)
    x1 = min(np.int64(np.ceil(xmax)) + margin + 1, bx1)
    y1 = min(np.int64(np.ceil(ymax)) + margin + 1, by1)
    if x1 <= x0 or y1 <= y0:
        return 0, roi, empty, no_edges, no_edges, no_edges, 0, no_edges
    w, h = x1 - x0, y1 - y0
    roi[0], roi[1], roi[2], roi[3] = x0, y0, w, h
    labels = np.full((h, w), background, np.uint8)
    lx = np.empty(nv)
    ly = np.empty(nv)
    for v in range(nv):
        lx[v] = np.float32(pix[v, 0] - x0)
        ly[v] = np.float32(pix[v, 1] - y0)
    order = np.argsort(-pdepth)
    ea = np.empty(nv, np.int64)
    eb = np.empty(nv, np.int64)
    ep = np.empty(nv, np.int64)
    occluders = np.empty(n_parts, np.int64)
    n_occ = 0
    ne = 0
    xl = np.empty(h)
    xr = np.empty(h)
    hull = np.empty(nv + 1, np.int64)
    hx = np.empty(nv)
    hy = np.empty(nv)
    is_occ = np.zeros(256, np.bool_)
    drawn = False
    for oi in range(n_parts):
        p = order[oi]
        if not front[p]:
            continue
        if part_segment[p] < 0:
            occluders[n_occ] = p
            n_occ += 1
            is_occ[p] = True
        lo, hi = offsets[p], offsets[p + 1]
        m = _wrapped_hull(lx, ly, lo, hi, hull)
        if m < 3:
            continue
        for i in range(m):
            hx[i] = np.rint(lx[hull[i]] * fill_scale) / fill_scale
            hy[i] = np.rint(ly[hull[i]] * fill_scale) / fill_scale
        _fill_grown_convex(labels, hx, hy, m, p, grow, xl, xr)
        if part_segment[p] < 0:
            continue
        drawn = True
        for i in range(m):
            ea[ne] = hull[i]
            eb[ne] = hull[i + 1 if i + 1 < m else 0]
            ep[ne] = p
            ne += 1
    if not drawn:
        return 1, roi, labels, no_edges, no_edges, no_edges, 0, occluders[:n_occ]
    area = 0
    for row in range(h):
        for col in range(w):
            lab = labels[row, col]
            if lab != background and not is_occ[lab]:
                area += 1
    return 2, roi, labels, ea[:ne], eb[:ne], ep[:ne], area, occluders[:n_occ]


@numba.njit((nt.uint8[:, ::1], _I1, nt.int32[:, :], nt.int64, nt.int64, _F2), **_JIT)
def region_log_ratio_sum(labels, seg_lut, bins, dx, dy, ratio):  # pragma: no cover - compiled
    """``sum`` over the model's pixels of the clipped log-ratio of their segment and colour bin: the
    per-camera term of :meth:`.camera_group.CameraGroup.region_energy` (numpy: a segment image, a
    mask and a gather) in one pass.

    Args:
        labels: shape (h, w), the silhouette's label image.
        seg_lut: shape (256,), segment of every label (-1: background or occluder).
        bins: the colour bins of the crop; ``labels[y, x]`` is ``bins[y + dy, x + dx]``.
        dx, dy: offset of the label image in ``bins``.
        ratio: shape (S + 1, B), the clipped log-ratio table.

    Returns:
        The sum (the numpy reference sums the same terms in another order: equal to round-off).
    """
    h, w = labels.shape
    total = 0.0
    for y in range(h):
        for x in range(w):
            s = seg_lut[labels[y, x]]
            if s >= 0:
                total += ratio[s, bins[y + dy, x + dx]]
    return total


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


@numba.njit((nt.int64[:, ::1], nt.uint8[:, ::1], nt.float32[:, ::1], nt.int32[:, ::1], nt.int32[:, :], nt.int64,
             nt.int64, nt.float64, nt.float64), **_JIT)
def density_histograms(seg_img, inner, dist, nearest_label, bins, n_segments, n_bins, boundary, band):  # pragma: no cover - compiled
    """Object and background colour histograms of one segmentation: the counting part of
    ``ColourDensities.update`` (numpy: masks, a gather of the nearest segment and two ``np.bincount``)
    in two passes, the same integer counts.

    Args:
        seg_img: shape (h, w), segment per pixel (>= 0 model, -1 background, -2 occluder).
        inner: shape (h, w), non-zero where the eroded object mask is set.
        dist: shape (h, w), distance to the nearest object pixel (``cv2.distanceTransformWithLabels``).
        nearest_label: shape (h, w), its label: the nearest object pixel's rank (1-based) in raster order.
        bins: shape (h, w), colour bins.
        n_segments, n_bins: the tables' size is (n_segments + 1, n_bins).
        boundary, band: background pixels count when ``boundary < dist <= band``.

    Returns:
        ``(hist1, hist2)``, float64 counts; row ``n_segments`` is left zero (the caller pools it).
    """
    h, w = seg_img.shape
    n_obj = 0
    for y in range(h):
        for x in range(w):
            if seg_img[y, x] >= 0:
                n_obj += 1
    obj_seg = np.empty(max(n_obj, 1), np.int64)
    k = 0
    for y in range(h):
        for x in range(w):
            if seg_img[y, x] >= 0:
                obj_seg[k] = seg_img[y, x]
                k += 1
    hist1 = np.zeros((n_segments + 1, n_bins))
    hist2 = np.zeros((n_segments + 1, n_bins))
    for y in range(h):
        for x in range(w):
            s = seg_img[y, x]
            if s >= 0:
                if inner[y, x] != 0:
                    hist1[s, bins[y, x]] += 1.0
            elif s == -1:
                d = dist[y, x]
                if d > boundary and d <= band:
                    j = min(max(nearest_label[y, x] - 1, 0), n_obj - 1)
                    hist2[obj_seg[j], bins[y, x]] += 1.0
    return hist1, hist2


@numba.njit((_F3, _I1, _F2), **_JIT)
def transform_points(seg2world, segments, points):  # pragma: no cover - compiled
    """``R_s x + t_s`` of every point: ``KinematicTree.transform_points`` / the einsum of
    ``CameraGroup.forces`` (numpy) in one loop, no (P, 3, 3) gather.

    Args:
        seg2world: shape (S, 4, 4), segment motions.
        segments: shape (P,), segment of every point.
        points: shape (P, 3), reference points (m).

    Returns:
        shape (P, 3), world points (m).
    """
    k = points.shape[0]
    out = np.empty((k, 3))
    for i in range(k):
        s = segments[i]
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for r in range(3):
            out[i, r] = seg2world[s, r, 0] * px + seg2world[s, r, 1] * py + seg2world[s, r, 2] * pz + seg2world[s, r, 3]
    return out


@numba.njit((_F2,), **_JIT)
def _band(m):  # pragma: no cover - compiled
    """Per row of ``m``, the column range [lo, hi) outside which it is zero."""
    n, c = m.shape
    lo = np.zeros(n, np.int64)
    hi = np.zeros(n, np.int64)
    for j in range(n):
        first, last = c, -1
        for i in range(c):
            if m[j, i] != 0.0:
                if first == c:
                    first = i
                last = i
        if last >= 0:
            lo[j], hi[j] = first, last + 1
    return lo, hi


@numba.njit((_F2, nt.int64, nt.int64, nt.int64, _F2, _F2, _F2, nt.float64), **_JIT)
def smooth_histograms(hist, nl, na, nb, m_l, m_a, m_b, floor):  # pragma: no cover - compiled
    """Gaussian-smoothed, floored and normalised histograms: ``region.densities._smooth`` (numpy:
    three batched matrix products, one per axis of the (L, a, b) table) as three banded passes per
    row over the same filter matrices (their zero entries skipped), the same numbers to round-off.

    Args:
        hist: shape (K, nl * na * nb), counts; row-major (L, a, b) bins.
        nl, na, nb: bins per axis.
        m_l, m_a, m_b: the axes' filter matrices (``_smoothing_matrix``), out = M @ in along the axis.
        floor: added to every smoothed bin before normalising.

    Returns:
        shape (K, nl * na * nb), each row summing to 1.
    """
    k = hist.shape[0]
    nbins = nl * na * nb
    plane = na * nb
    out = np.empty((k, nbins))
    t1 = np.empty(nbins)
    t2 = np.empty(nbins)
    lo_l, hi_l = _band(m_l)
    lo_a, hi_a = _band(m_a)
    lo_b, hi_b = _band(m_b)
    line_nz = np.zeros(nl * na, np.bool_)  # (L, a) lines of the table that are not all zero
    plane_nz = np.zeros(nl, np.bool_)  # L planes of the a-smoothed table that are not all zero
    for r in range(k):
        # Along b (contiguous): short dot products per output bin; a segment's histogram is
        # sparse, so all-zero lines (and below, planes) are skipped: adding zeros changes nothing.
        for row in range(nl * na):
            base = row * nb
            nz = False
            for i in range(nb):
                if hist[r, base + i] != 0.0:
                    nz = True
                    break
            line_nz[row] = nz
            if not nz:
                continue
            for j in range(nb):
                acc = 0.0
                for i in range(lo_b[j], hi_b[j]):
                    acc += m_b[j, i] * hist[r, base + i]
                t1[base + j] = acc
        # Along a and along L: whole contiguous lines scaled and added.
        for l in range(nl):
            plane_nz[l] = False
            for j in range(na):
                dst = (l * na + j) * nb
                for b in range(nb):
                    t2[dst + b] = 0.0
                for i in range(lo_a[j], hi_a[j]):
                    if not line_nz[l * na + i]:
                        continue
                    plane_nz[l] = True
                    w = m_a[j, i]
                    src = (l * na + i) * nb
                    for b in range(nb):
                        t2[dst + b] += w * t1[src + b]
        for q in range(nbins):
            out[r, q] = 0.0
        for j in range(nl):
            for i in range(lo_l[j], hi_l[j]):
                if not plane_nz[i]:
                    continue
                w = m_l[j, i]
                for q in range(plane):
                    out[r, j * plane + q] += w * t2[i * plane + q]
        total = 0.0
        for q in range(nbins):
            v = out[r, q] + floor
            out[r, q] = v
            total += v
        for q in range(nbins):
            out[r, q] /= total
    return out


@numba.njit((_F2, _F2, nt.int64[::1], nt.float64), **_JIT)
def blend_density_rows(old, new, mode, forgetting):  # pragma: no cover - compiled
    """In place, per row: 0 keep ``old``, 1 ``(1 - a) old + a new``, 2 take ``new``
    (``ColourDensities._blend``'s masked assignments, the same arithmetic)."""
    k, nbins = old.shape
    keep = 1.0 - forgetting
    for r in range(k):
        if mode[r] == 1:
            for q in range(nbins):
                old[r, q] = keep * old[r, q] + forgetting * new[r, q]
        elif mode[r] == 2:
            for q in range(nbins):
                old[r, q] = new[r, q]


@numba.njit((_F2, _F2, nt.uint8[::1], nt.uint8[::1], nt.float64), **_JIT)
def density_ratio_table(p1, p2, weak1, weak2, clip):  # pragma: no cover - compiled
    """The clipped ``log p1 - log p2`` table the forces and the region energy look up:
    ``ColourDensities._logs`` twice and the ``np.clip`` of their difference (numpy), as one log
    of the ratio per entry (half the logs; the same table to round-off).

    Args:
        p1, p2: shape (S + 1, B), densities; row S pools all segments.
        weak1, weak2: shape (S,), non-zero for segments with too few pixels seen (their rows use
            the pooled row S of that density).
        clip: the ratio is clipped to ``+-clip``.

    Returns:
        shape (S + 1, B).
    """
    k, nbins = p1.shape
    ns = k - 1
    ratio = np.empty((k, nbins))
    for r in range(k):
        r1 = ns if r < ns and weak1[r] else r
        r2 = ns if r < ns and weak2[r] else r
        for q in range(nbins):
            d = np.log(p1[r1, q] / p2[r2, q])
            ratio[r, q] = -clip if d < -clip else (clip if d > clip else d)
    return ratio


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
