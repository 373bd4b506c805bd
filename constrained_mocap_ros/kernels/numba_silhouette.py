"""Compiled (numba) kernels of the silhouettes: projection of the model's vertices, convex hulls and their fill,
contour samples and their visibility, re-posed contour points, the region energy's per-camera sum.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_densities import ratio_entry
from .numba_types import _JIT, _F1, _F2, _F3, _I1, _fma

__all__ = ['project_points', 'silhouette_labels', 'contour_samples', 'transform_points', 'region_log_ratio_sum',
           'posed_vertices', 'camera_view_box', 'silhouette_labels_kept', 'project_parts']


@numba.njit(**_JIT)
def _project_into(points, lo, hi, world2camera, fx, fy, cx, cy, dist, model, pixels, depth):  # pragma: no cover - compiled
    """:func:`project_points` of the points ``lo:hi``, written into ``pixels`` and ``depth``."""
    k1, k2, p1, p2, k3, k4, k5, k6 = dist[0], dist[1], dist[2], dist[3], dist[4], dist[5], dist[6], dist[7]
    for i in range(lo, hi):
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
    _project_into(points, 0, n, world2camera, fx, fy, cx, cy, dist, model, pixels, depth)
    return pixels, depth


@numba.njit((_F2, _F2, nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64, _I1, _I1, nt.float64, nt.int64,
             nt.int64), **_JIT)
def camera_view_box(points, world2camera, fx, fy, cx, cy, dist, model, offsets, part_segment, near, width,
                    height):  # pragma: no cover - compiled
    """What a frame's crop needs of one camera, in one pass over the posed vertices: whether the
    camera is inside (or within ``near`` of) a body part's bounding box in the camera frame
    (``region.camera_group._inside_reason``), and the pixel box of the parts wholly in front
    (``region.silhouette.projected_bbox``: the pixels of :func:`project_points`, so the same box).

    Args:
        points: shape (V, 3), the posed vertices (m).
        world2camera, fx, fy, cx, cy, dist, model: as :func:`project_points`.
        offsets: shape (P + 1,), each part's first vertex; part_segment: shape (P,), -1 occluders.
        near: ``NEAR_PLANE_M`` (m); width, height: the image size (px).

    Returns:
        ``(inside, nearest, status, x0, y0, w, h)``: ``inside`` the camera test, ``nearest`` the
        smallest distance of a body vertex to the camera (m; for the message); ``status`` 1 with
        the box, 0 when no body part is wholly in front or the box is empty.
    """
    n_parts = offsets.shape[0] - 1
    pixels, depth = project_points(points, world2camera, fx, fy, cx, cy, dist, model)
    inside = False
    nearest = np.inf
    minx, miny, maxx, maxy = np.inf, np.inf, -np.inf, -np.inf
    any_front = False
    for p in range(n_parts):
        lo, hi = offsets[p], offsets[p + 1]
        body = part_segment[p] >= 0
        mn0, mn1, mn2 = np.inf, np.inf, np.inf
        mx0, mx1, mx2 = -np.inf, -np.inf, -np.inf
        front = True
        for i in range(lo, hi):
            px, py, pz = points[i, 0], points[i, 1], points[i, 2]
            xc = world2camera[0, 0] * px + world2camera[0, 1] * py + world2camera[0, 2] * pz + world2camera[0, 3]
            yc = world2camera[1, 0] * px + world2camera[1, 1] * py + world2camera[1, 2] * pz + world2camera[1, 3]
            zc = depth[i]
            mn0, mx0 = min(mn0, xc), max(mx0, xc)
            mn1, mx1 = min(mn1, yc), max(mx1, yc)
            mn2, mx2 = min(mn2, zc), max(mx2, zc)
            if body:
                nearest = min(nearest, np.sqrt(xc * xc + yc * yc + zc * zc))
            if not zc > near:
                front = False
        if body and hi > lo and (mn0 - near <= 0.0 and mx0 + near >= 0.0 and mn1 - near <= 0.0 and mx1 + near >= 0.0
                                 and mn2 - near <= 0.0 and mx2 + near >= 0.0):
            inside = True
        if body and front and hi > lo:
            any_front = True
            for i in range(lo, hi):
                minx, maxx = min(minx, pixels[i, 0]), max(maxx, pixels[i, 0])
                miny, maxy = min(miny, pixels[i, 1]), max(maxy, pixels[i, 1])
    if not any_front:
        return inside, nearest, 0, 0, 0, 0, 0
    x0 = max(np.int64(np.floor(minx)), 0)
    y0 = max(np.int64(np.floor(miny)), 0)
    x1 = min(np.int64(np.ceil(maxx)) + 1, width)
    y1 = min(np.int64(np.ceil(maxy)) + 1, height)
    if x1 <= x0 or y1 <= y0:
        return inside, nearest, 0, 0, 0, 0, 0
    return inside, nearest, 1, x0, y0, x1 - x0, y1 - y0


@numba.njit((_F1, _F1, nt.int64, nt.int64, _I1), **_JIT)
def _convex_hull(x, y, lo, hi, out):  # pragma: no cover - compiled
    """Convex hull of the points ``lo:hi`` of ``(x, y)``: Andrew's monotone chain over the
    candidates left by an Akl-Toussaint filter.

    Writes the hull's point indices to ``out`` (size >= 2 (hi - lo) + 1: the chains' working space)
    from the leftmost point (lowest
    y among equals) in the order of positive shoelace area in image coordinates, the order of
    ``cv2.convexHull(clockwise=False)``; collinear and repeated points are dropped, as OpenCV drops
    them (of repeated points the lowest index stays). The same indices in the same order as the
    gift wrapping (Jarvis' march) this replaced, on 68750 hulls of the shipped and the real-clip
    models' parts in their rigs' cameras and 20000 random, collinear, gridded and repeated point
    sets (test/region/test_kernels.py keeps a copy of the march); ~30 % faster than the march's
    O(candidates x hull vertices) on ~45 candidates of a 128-vertex part. Returns the hull's size.
    """
    # Akl-Toussaint: points strictly inside the octagon of the extreme points in x, y, x + y and
    # x - y cannot be hull vertices; the chain is built from the others only. (The running
    # extremes and the octagon's edges are kept in locals: the same values and comparisons as
    # indexing the points each time, ~15 % less a hull.)
    e0 = e1 = e2 = e3 = e4 = e5 = e6 = e7 = lo
    v0, v1, v2, v3 = x[lo], x[lo] + y[lo], y[lo], y[lo] - x[lo]
    v4, v5, v6, v7 = v0, v1, v2, v3
    for i in range(lo, hi):
        xi, yi = x[i], y[i]
        s, d = xi + yi, yi - xi
        if xi < v0:
            e0, v0 = i, xi
        if s < v1:
            e1, v1 = i, s
        if yi < v2:
            e2, v2 = i, yi
        if d < v3:
            e3, v3 = i, d
        if xi > v4:
            e4, v4 = i, xi
        if s > v5:
            e5, v5 = i, s
        if yi > v6:
            e6, v6 = i, yi
        if d > v7:
            e7, v7 = i, d
    ext = np.empty(9, np.int64)
    ext[0], ext[1], ext[2], ext[3], ext[4], ext[5], ext[6], ext[7], ext[8] = e0, e1, e2, e3, e4, e5, e6, e7, e0
    ax = np.empty(8)
    ay = np.empty(8)
    dx = np.empty(8)
    dy = np.empty(8)
    for e in range(8):
        a, b = ext[e], ext[e + 1]
        ax[e], ay[e] = x[a], y[a]
        dx[e], dy[e] = x[b] - x[a], y[b] - y[a]
    cand = np.empty(hi - lo, np.int64)
    nc = 0
    for i in range(lo, hi):
        xi, yi = x[i], y[i]
        inside = True
        for e in range(8):
            if dx[e] * (yi - ay[e]) - dy[e] * (xi - ax[e]) <= 0.0:
                inside = False
                break
        if not inside:
            # Sorted by (x, y) as they come (insertion; ties stay in index order).
            j = nc
            while j > 0:
                pj = cand[j - 1]
                if x[pj] > xi or (x[pj] == xi and y[pj] > yi):
                    cand[j] = pj
                    j -= 1
                else:
                    break
            cand[j] = i
            nc += 1
    # Repeated points: the first index of each stays (the march kept the first it met).
    m = 0
    for ci in range(nc):
        i = cand[ci]
        if m > 0 and x[cand[m - 1]] == x[i] and y[cand[m - 1]] == y[i]:
            continue
        cand[m] = i
        m += 1
    if m <= 1:
        if m == 1:
            out[0] = cand[0]
        return m
    # Lower hull left to right, then upper hull back: positive shoelace order from the leftmost
    # (lowest y among equals) point; a point on the line of the last two replaces the last one.
    k = 0
    for ci in range(m):
        i = cand[ci]
        while k >= 2:
            o, a = out[k - 2], out[k - 1]
            if (x[a] - x[o]) * (y[i] - y[o]) - (y[a] - y[o]) * (x[i] - x[o]) <= 0.0:
                k -= 1
            else:
                break
        out[k] = i
        k += 1
    t = k + 1
    for ci in range(m - 2, -1, -1):
        i = cand[ci]
        while k >= t:
            o, a = out[k - 2], out[k - 1]
            if (x[a] - x[o]) * (y[i] - y[o]) - (y[a] - y[o]) * (x[i] - x[o]) <= 0.0:
                k -= 1
            else:
                break
        out[k] = i
        k += 1
    return k - 1


@numba.njit((nt.uint8[:, ::1], _F1, _F1, nt.int64, nt.int64, nt.float64, _F1, _F1), **_JIT)
def _fill_grown_convex(labels, hx, hy, m, value, grow, xl, xr):  # pragma: no cover - compiled
    """Set ``labels`` to ``value`` at every pixel whose centre lies in the convex polygon
    ``(hx, hy)[:m]`` grown by the L1 ball of radius ``grow`` (px).

    The grown polygon is the Minkowski sum with the diamond ``|dx| + |dy| <= grow`` (their edges
    merged by angle; ``(hx, hy)`` must be in positive shoelace order, as :func:`_convex_hull` gives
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


@numba.njit((_F1,), **_JIT)
def _far_to_near(depth):  # pragma: no cover - compiled
    """Indices of ``depth`` from the largest to the smallest value; equal values keep their index order.

    An insertion sort: the parts of a model are tens, and numba's ``np.argsort`` (its quicksort)
    cost ~5 s of the first compile. Up to 15 values numba's quicksort is this same insertion
    sort, so the order is the one ``np.argsort(-depth)`` gave there.
    """
    n = depth.shape[0]
    order = np.empty(n, np.int64)
    for i in range(n):
        j = i
        while j > 0 and depth[order[j - 1]] < depth[i]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    return order


@numba.njit((_F2, _F1, _I1, _I1, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.float64,
             nt.float64, nt.float64, nt.boolean, nt.int64[:, ::1], _I1, nt.boolean[::1], _I1), **_JIT)
def silhouette_labels_kept(pix, depth, offsets, part_segment, margin, bx0, by0, bx1, by1, background, near, fill_scale,
                           grow, reuse, hull_idx, hull_n, hull_ok, origin):  # pragma: no cover - compiled
    """:func:`silhouette_labels` (the one compiled body of both), with ``reuse`` keeping each part's
    hull for the next call: a part with ``hull_ok[p]`` set takes ``hull_idx[p, :hull_n[p]]``
    instead of computing its hull, the others compute it and store it there (and set ``hull_ok``).
    The caller clears ``hull_ok`` of the parts whose vertices moved (:func:`project_parts`); all
    are computed afresh when the ROI's origin differs from ``origin`` (the hulls are of coordinates
    relative to it), which then stores the new one. A kept hull is the one the part's same
    coordinates give, so the result is :func:`silhouette_labels`'. Without ``reuse`` the last four
    arguments are not touched.

    Args:
        pix ... grow: as :func:`silhouette_labels`.
        reuse: keep and take hulls.
        hull_idx: shape (P, max part vertices + 1), the kept hulls (vertex indices).
        hull_n: shape (P,), their sizes; hull_ok: shape (P,), which are kept.
        origin: shape (2,), the ROI origin the kept hulls are relative to.

    Returns:
        As :func:`silhouette_labels`.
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
    if reuse and (origin[0] != x0 or origin[1] != y0):
        # The hulls are of the ROI's float32 coordinates: kept ones hold only at the same origin.
        hull_ok[:] = False
        origin[0], origin[1] = x0, y0
    lx = np.empty(nv)
    ly = np.empty(nv)
    for v in range(nv):
        lx[v] = np.float32(pix[v, 0] - x0)
        ly[v] = np.float32(pix[v, 1] - y0)
    order = _far_to_near(pdepth)
    ea = np.empty(nv, np.int64)
    eb = np.empty(nv, np.int64)
    ep = np.empty(nv, np.int64)
    occluders = np.empty(n_parts, np.int64)
    n_occ = 0
    ne = 0
    xl = np.empty(h)
    xr = np.empty(h)
    hull = np.empty(2 * nv + 1, np.int64)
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
        if reuse and hull_ok[p]:
            m = hull_n[p]
            for i in range(m):
                hull[i] = hull_idx[p, i]
        else:
            m = _convex_hull(lx, ly, lo, hi, hull)
            if reuse:
                for i in range(m):
                    hull_idx[p, i] = hull[i]
                hull_n[p] = m
                hull_ok[p] = True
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
    if n_occ == 0:
        # No occluder in front: every labelled pixel is the model's (a branch-free count).
        for row in range(h):
            for col in range(w):
                area += labels[row, col] != background
    else:
        for row in range(h):
            for col in range(w):
                lab = labels[row, col]
                if lab != background and not is_occ[lab]:
                    area += 1
    return 2, roi, labels, ea[:ne], eb[:ne], ep[:ne], area, occluders[:n_occ]




def silhouette_labels(pix, depth, offsets, part_segment, margin, bx0, by0, bx1, by1, background, near, fill_scale,
                      grow):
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
    return silhouette_labels_kept(pix, depth, offsets, part_segment, margin, bx0, by0, bx1, by1, background, near,
                                  fill_scale, grow, False, *_NO_KEPT_HULLS)


#: The unused hull arguments of :func:`silhouette_labels_kept` without reuse.
_NO_KEPT_HULLS = (np.zeros((0, 0), np.int64), np.zeros(0, np.int64), np.zeros(0, np.bool_), np.zeros(2, np.int64))


@numba.njit((_F2, _F2, nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64, _F2, _F1, nt.boolean[::1],
             _I1, nt.boolean[::1]), **_JIT)
def project_parts(points, world2camera, fx, fy, cx, cy, dist, model, pix, depth, moved, offsets,
                  hull_ok):  # pragma: no cover - compiled
    """:func:`project_points` of the parts flagged in ``moved`` and of those without a kept hull,
    into the kept projection ``pix``, ``depth`` (the others' are those of their same vertices);
    their ``hull_ok`` is cleared (for :func:`silhouette_labels_kept`).

    Args:
        points, world2camera, fx, fy, cx, cy, dist, model: as :func:`project_points`.
        pix, depth: shape (V, 2), (V,), the kept projection (updated in place).
        moved: shape (P,), parts whose vertices changed since the previous call.
        offsets: shape (P + 1,), each part's first vertex; hull_ok: shape (P,), which hulls are kept.
    """
    for p in range(moved.shape[0]):
        if moved[p] or not hull_ok[p]:
            hull_ok[p] = False
            _project_into(points, offsets[p], offsets[p + 1], world2camera, fx, fy, cx, cy, dist, model, pix, depth)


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


@numba.njit((nt.uint8[:, ::1], _I1, nt.int32[:, :], nt.int64, nt.int64, _F2, _F2, _F2, nt.uint8[::1], nt.uint8[::1],
             nt.float64), **_JIT)
def region_log_ratio_sum(labels, seg_lut, bins, dx, dy, ratio, p1, p2, weak1, weak2, clip):  # pragma: no cover - compiled
    """``sum`` over the model's pixels of the clipped log-ratio of their segment and colour bin: the
    per-camera term of :meth:`.camera_group.CameraGroup.region_energy` (numpy: a segment image, a
    mask and a gather) in one pass.

    Args:
        labels: shape (h, w), the silhouette's label image.
        seg_lut: shape (256,), segment of every label (-1: background or occluder).
        bins: the colour bins of the crop; ``labels[y, x]`` is ``bins[y + dy, x + dx]``.
        dx, dy: offset of the label image in ``bins``.
        ratio: shape (S + 1, B), the clipped log-ratio table; NaN entries are made from
            ``p1, p2, weak1, weak2, clip`` when looked up (:func:`.numba_densities.ratio_entry`).
        p1, p2, weak1, weak2, clip: as :func:`.numba_densities.density_ratio_table`.

    Returns:
        The sum (the numpy reference sums the same terms in another order: equal to round-off).
    """
    h, w = labels.shape
    total = 0.0
    for y in range(h):
        for x in range(w):
            s = seg_lut[labels[y, x]]
            if s >= 0:
                b = bins[y + dy, x + dx]
                v = ratio[s, b]
                if v != v:  # not made yet
                    v = ratio_entry(ratio, s, b, p1, p2, weak1, weak2, clip)
                total += v
    return total


@numba.njit((_F2, _I1, _F3), **_JIT)
def posed_vertices(vertices, vertex_segment, seg2world):  # pragma: no cover - compiled
    """World positions of the part table's vertices: ``PartTable.posed_vertices`` (numpy: one
    ``vertices[block] @ R_s.T + t_s`` per segment block, in a Python loop) in one loop.

    numpy's matmul is OpenBLAS's dgemm, whose kernels sum the three products as a chain of fused
    multiply-adds from zero; this loop makes the same chain (:func:`_fma`), then adds ``t_s`` as
    numpy does, so the vertices are bit-equal wherever numpy's BLAS fuses (x86-64 with FMA; other
    BLAS builds differ from it by round-off).

    Args:
        vertices: shape (V, 3), reference coordinates (world for occluders).
        vertex_segment: shape (V,), segment of every vertex (-1: occluder, copied).
        seg2world: shape (S, 4, 4), segment motions.

    Returns:
        shape (V, 3), world positions (m).
    """
    n = vertices.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        s = vertex_segment[i]
        x, y, z = vertices[i, 0], vertices[i, 1], vertices[i, 2]
        if s < 0:
            out[i, 0], out[i, 1], out[i, 2] = x, y, z
            continue
        for r in range(3):
            acc = _fma(x, seg2world[s, r, 0], 0.0)
            acc = _fma(y, seg2world[s, r, 1], acc)
            acc = _fma(z, seg2world[s, r, 2], acc)
            out[i, r] = acc + seg2world[s, r, 3]
    return out
