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
           'segment_normal_equations']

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
