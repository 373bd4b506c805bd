"""Compiled (numba) kernels of the forces: the 1-D object/background split along the normals and the
back-projection of the shifted points to Plücker lines.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_densities import ratio_entry
from .numba_silhouette import project_points, transform_points
from .numba_types import _JIT, _F1, _F2, _F3, _I1

__all__ = ['force_lines', 'force_split', 'linear_luminance', 'plucker_from_normalised', 'reprojected_force_lines',
           'undistort_normalised']


@numba.njit((_F2, _F2, _I1, nt.int32[:, :], nt.int64, nt.int64, _F2, _F2, _F2, nt.uint8[::1], nt.uint8[::1],
             nt.float64, nt.int64, nt.float64, nt.float64, nt.float64, nt.boolean, nt.float32[:, :], nt.float64), **_JIT)
def force_split(q, nrm, segments, bins, ox, oy, ratio, p1, p2, weak1, weak2, clip, k, step, min_evidence, min_weight,
                mid_level, luma, luma_contrast):  # pragma: no cover - compiled
    """The force of every contour sample: :func:`.forces.contour_forces` (numpy) in one loop.

    Args:
        q: shape (N, 2), contour samples (px).
        nrm: shape (N, 2), unit outward normals.
        segments: shape (N,), segment index of each sample.
        bins: shape (H, W) int32, colour bin indices of the crop.
        ox, oy: image pixel of ``bins[0, 0]``.
        ratio: shape (S + 1, B), the densities' clipped log-ratio table; NaN entries are made
            from ``p1, p2, weak1, weak2, clip`` when looked up (:func:`.numba_densities.ratio_entry`).
        p1, p2, weak1, weak2, clip: as :func:`.numba_densities.density_ratio_table`.
        k: samples each side of the contour.
        step: distance between samples (px).
        min_evidence, min_weight: the weight rule of :class:`.forces.ForceConfig`.
        mid_level: the sub-pixel edge lies where the samples cross halfway between the two
            sides' levels (``ForceConfig.split_level`` 'mid'); else where they cross 0 (the
            parabola through the split scores).
        luma: shape (H, W) float32, the crop's linear-light luminance (``forces.linear_luminance``),
            or any other shape for none: with it and ``luma_contrast`` > 0, the sub-pixel edge
            lies where the luminance of the two samples next to the split crosses halfway between
            the two sides' luminance levels, where those differ by at least ``luma_contrast``
            times the brighter level and the pair falls from the object's level to the
            background's (``ForceConfig.split_level`` 'luma'); elsewhere the rule above.
        luma_contrast: see ``luma``.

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
    y = np.empty(kk)
    score = np.empty(kk + 1)
    den_evidence = max(min_evidence, 1e-9)
    use_luma = luma_contrast > 0.0 and luma.shape[0] == h and luma.shape[1] == w
    # Two passes: first every sample's lookups (bins, ratio, luminance) for all the contour
    # samples, a loop whose only branches are the bounds and the not-made-yet test, so the
    # out-of-order core keeps many cache misses in flight (the tables are mostly out of cache at a camera's turn: ~2000
    # lines a call at 7 x VGA); then the split of each sample from the gathered values, the same
    # arithmetic in the same order (bit-equal to the one-pass loop; ~15 % less a call).
    s_all = np.empty((n, kk))
    y_all = np.empty((n, kk))
    luma_in = np.empty(n, np.bool_)
    for i in range(n):
        seg = segments[i]
        qx, qy, nx, ny = q[i, 0], q[i, 1], nrm[i, 0], nrm[i, 1]
        luma_ok = use_luma
        for j in range(kk):
            t = (j - k + 0.5) * step
            ix = np.int64(np.rint(qx + t * nx)) - ox
            iy = np.int64(np.rint(qy + t * ny)) - oy
            if ix >= 0 and ix < w and iy >= 0 and iy < h:
                b = bins[iy, ix]
                v = ratio[seg, b]
                if v != v:  # not made yet
                    v = ratio_entry(ratio, seg, b, p1, p2, weak1, weak2, clip)
                if use_luma:
                    y_all[i, j] = luma[iy, ix]
            else:
                v = 0.0
                luma_ok = False
            s_all[i, j] = v
        luma_in[i] = luma_ok
    for i in range(n):
        qx, qy, nx, ny = q[i, 0], q[i, 1], nrm[i, 0], nrm[i, 1]
        total = 0.0
        mag = 0.0
        luma_ok = luma_in[i]
        for j in range(kk):
            v = s_all[i, j]
            s[j] = v
            y[j] = y_all[i, j]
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
            if mid_level:
                # The two sides' levels: their samples' means without the pair at the split
                # (the blurred edge's mixed pixels), unless that leaves a side none.
                hi = best - 1 if best >= 2 else best
                lo = best + 1 if kk - best >= 2 else best
                inner = 0.0
                for j in range(hi):
                    inner += s[j]
                outer = 0.0
                for j in range(lo, kk):
                    outer += s[j]
                level = 0.5 * (inner / hi + outer / (kk - lo))
                above = s[best - 1] - level
                below = s[best] - level
                delta = 0.0
                if above - below > 1e-9:
                    # Up to a sample either way: with one side's evidence far the larger, the
                    # zero split lands more than half a sample off the halfway crossing.
                    delta = 0.5 * (above + below) / (above - below)
                if luma_ok:
                    # The same crossing in linear light (the lens blurs radiance, not its display values).
                    y_in = 0.0
                    for j in range(hi):
                        y_in += y[j]
                    y_in /= hi
                    y_out = 0.0
                    for j in range(lo, kk):
                        y_out += y[j]
                    y_out /= kk - lo
                    c = y_in - y_out
                    if abs(c) > luma_contrast * max(abs(y_in), abs(y_out)):
                        a0 = (y[best - 1] - y_out) / c
                        a1 = (y[best] - y_out) / c
                        if a0 - a1 > 1e-6:
                            delta = (a0 - 0.5) / (a0 - a1) - 0.5
                sh += min(max(delta, -1.0), 1.0) * step
            else:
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


@numba.njit((nt.Array(nt.uint8, 3, 'A', readonly=True), nt.float32[::1], nt.float32[::1]), **_JIT)
def linear_luminance(rgb, lut, weights):  # pragma: no cover - compiled
    """Linear-light luminance of an RGB crop: :func:`.forces.linear_luminance` (numpy: the gamma table
    of each channel, then ``@`` the Rec. 709 weights) in one loop, without numpy's (H, W, 3) float32
    intermediate.

    The same float32 products summed left to right, each rounded (no fused multiply-add): bit-equal
    to numpy's on this package's x86-64 builds, checked on all 2**24 colours.

    Args:
        rgb: shape (H, W, 3) uint8, any strides (a crop of a larger image), writable or not
            (a frame in shared memory or a message buffer).
        lut: shape (256,) float32, the channel value -> linear light table.
        weights: shape (3,) float32, the R, G, B weights.

    Returns:
        shape (H, W) float32.
    """
    h, w = rgb.shape[0], rgb.shape[1]
    out = np.empty((h, w), np.float32)
    w0, w1, w2 = weights[0], weights[1], weights[2]
    for i in range(h):
        for j in range(w):
            out[i, j] = (lut[rgb[i, j, 0]] * w0 + lut[rgb[i, j, 1]] * w1) + lut[rgb[i, j, 2]] * w2
    return out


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


@numba.njit((_F2, nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64, nt.int64, nt.float64), **_JIT)
def undistort_normalised(pixels, fx, fy, cx, cy, dist, model, max_count, eps):  # pragma: no cover - compiled
    """Undistorted normalised coordinates of distorted pixels: ``Camera.undistort_pixels`` (numpy:
    ``cv2.undistortPoints`` with criteria ``COUNT | EPS``, ``(max_count, eps)``) in one loop.

    OpenCV's fixed-point iteration for the plumb_bob / rational models (no thin-prism or tilt
    terms, no R or P), operation for operation, so the same numbers: ``x = (x0 - delta(x)) / d(x)``
    from the distorted normalised point ``x0`` until ``max_count`` iterations or the re-projection
    error (px) is below ``eps``; with no distortion (model 0 or all coefficients zero) ``(u - cx) / fx``
    as the numpy reference computes it.

    Args:
        pixels: shape (N, 2), distorted pixels.
        fx, fy, cx, cy: the intrinsics (px).
        dist: shape (8,), ``k1 k2 p1 p2 k3 k4 k5 k6`` (zeros past the model's coefficients).
        model: 0 no distortion, 1 plumb_bob, 2 rational_polynomial.
        max_count, eps: the termination criteria.

    Returns:
        shape (N, 2).
    """
    n = pixels.shape[0]
    out = np.empty((n, 2))
    k0, k1, k2, k3, k4, k5, k6, k7 = dist[0], dist[1], dist[2], dist[3], dist[4], dist[5], dist[6], dist[7]
    distorted = model != 0
    if distorted:
        distorted = False
        for c in range(8):
            if dist[c] != 0.0:
                distorted = True
    ifx = 1.0 / fx
    ify = 1.0 / fy
    for i in range(n):
        u, v = pixels[i, 0], pixels[i, 1]
        if not distorted:
            out[i, 0] = (u - cx) / fx
            out[i, 1] = (v - cy) / fy
            continue
        x = (u - cx) * ifx
        y = (v - cy) * ify
        x0, y0 = x, y
        error = np.inf
        j = 0
        while j < max_count and not error < eps:
            j += 1
            r2 = x * x + y * y
            icdist = (1.0 + ((k7 * r2 + k6) * r2 + k5) * r2) / (1.0 + ((k4 * r2 + k1) * r2 + k0) * r2)
            if icdist < 0.0:
                x = (u - cx) * ifx
                y = (v - cy) * ify
                break
            dx = 2.0 * k2 * x * y + k3 * (r2 + 2.0 * x * x)
            dy = k2 * (r2 + 2.0 * y * y) + 2.0 * k3 * x * y
            x = (x0 - dx) * icdist
            y = (y0 - dy) * icdist
            r2 = x * x + y * y
            r4 = r2 * r2
            r6 = r4 * r2
            a1 = 2.0 * x * y
            a2 = r2 + 2.0 * x * x
            a3 = r2 + 2.0 * y * y
            cdist = 1.0 + k0 * r2 + k1 * r4 + k4 * r6
            icdist2 = 1.0 / (1.0 + k5 * r2 + k6 * r4 + k7 * r6)
            xd = x * cdist * icdist2 + k2 * a1 + k3 * a2
            yd = y * cdist * icdist2 + k2 * a3 + k3 * a1
            ex = xd * fx + cx - u
            ey = yd * fy + cy - v
            error = np.sqrt(ex * ex + ey * ey)
        out[i, 0] = x
        out[i, 1] = y
    return out


@numba.njit((_F2, _F2, _I1, nt.int32[:, :], nt.int64, nt.int64, _F2, _F2, _F2, nt.uint8[::1], nt.uint8[::1],
             nt.float64, nt.int64, nt.float64, nt.float64, nt.float64, nt.boolean, nt.float32[:, :], nt.float64,
             nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64, nt.int64, nt.float64, _F2, _F1), **_JIT)
def force_lines(q, nrm, segments, bins, ox, oy, ratio, p1, p2, weak1, weak2, clip, k, step, min_evidence, min_weight,
                mid_level, luma, luma_contrast, fx, fy, cx, cy, dist, model, max_count, eps, rot, centre):  # pragma: no cover - compiled
    """One camera's forces and their Plücker lines in one call: :func:`force_split`, then
    :func:`undistort_normalised` of the shifted points and :func:`plucker_from_normalised` (the
    numpy reference: ``forces.contour_forces`` then ``forces.contour_correspondences``).

    Args:
        q, nrm, segments, bins, ox, oy, ratio, p1, p2, weak1, weak2, clip, k, step, min_evidence, min_weight, mid_level,
        luma, luma_contrast: as :func:`force_split`.
        fx, fy, cx, cy, dist, model, max_count, eps: as :func:`undistort_normalised`.
        rot, centre: as :func:`plucker_from_normalised` (camera-to-world rotation, camera centre).

    Returns:
        ``(shift, weights, evidence, shifted, n, m)``.
    """
    shift, weights, evidence, shifted = force_split(q, nrm, segments, bins, ox, oy, ratio, p1, p2, weak1, weak2, clip, k,
                                                    step, min_evidence, min_weight, mid_level, luma, luma_contrast)
    xy = undistort_normalised(shifted, fx, fy, cx, cy, dist, model, max_count, eps)
    n, m = plucker_from_normalised(xy, rot, centre)
    return shift, weights, evidence, shifted, n, m


@numba.njit((_F3, _I1, _F2, _F2, nt.float64, nt.float64, nt.float64, nt.float64, _F1, nt.int64, _F2, nt.int32[:, :],
             nt.int64, nt.int64, _F2, _F2, _F2, nt.uint8[::1], nt.uint8[::1], nt.float64, nt.int64, nt.float64,
             nt.float64, nt.float64, nt.boolean, nt.float32[:, :], nt.float64, nt.int64, nt.float64, _F2, _F1), **_JIT)
def reprojected_force_lines(seg2world, segments, ref_points, world2camera, fx, fy, cx, cy, dist, model, nrm, bins, ox, oy,
                            ratio, p1, p2, weak1, weak2, clip, k, step, min_evidence, min_weight, mid_level, luma,
                            luma_contrast, max_count, eps, rot, centre):  # pragma: no cover - compiled
    """The forces of a kept silhouette's contour at a new pose, in one call: its reference points
    posed (:func:`.numba_silhouette.transform_points`) and projected
    (:func:`.numba_silhouette.project_points`), then :func:`force_lines` at them (the numpy
    reference: ``CameraGroup.forces`` re-projecting, then ``forces.contour_rows``; the same numbers).

    Args:
        seg2world: shape (S, 4, 4), the segment motions.
        segments, ref_points: shape (N,), (N, 3), the contour samples' segments and points in them.
        world2camera, fx, fy, cx, cy, dist, model: as :func:`.numba_silhouette.project_points`
            (``fx .. model`` also the undistortion's).
        nrm ... luma_contrast: as :func:`force_split` (``nrm`` the kept normals).
        max_count, eps, rot, centre: as :func:`force_lines`.

    Returns:
        ``(points (N, 2), shift, weights, evidence, shifted, n, m)``: the projected samples, then as
        :func:`force_lines`.
    """
    world = transform_points(seg2world, segments, ref_points)
    q, _ = project_points(world, world2camera, fx, fy, cx, cy, dist, model)
    shift, weights, evidence, shifted, n, m = force_lines(
        q, nrm, segments, bins, ox, oy, ratio, p1, p2, weak1, weak2, clip, k, step, min_evidence, min_weight, mid_level,
        luma, luma_contrast, fx, fy, cx, cy, dist, model, max_count, eps, rot, centre)
    return q, shift, weights, evidence, shifted, n, m
