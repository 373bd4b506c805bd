"""Compiled (numba) kernels of the colour densities: CIELab bins, histogram counts, smoothing, row blends
and the clipped log-ratio table.

See :mod:`.numba_impl` (the module the rest of the package imports) for the conventions.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types as nt

from .numba_types import _JIT, _F1, _F2, _I1

__all__ = ['lab_bin_index', 'density_histograms', 'density_masks', 'smooth_histograms', 'blend_density_rows',
           'density_ratio_table', 'ratio_entry', 'seen_ratio_table']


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


@numba.njit((nt.uint8[:, ::1], nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, nt.int64, _I1),
             **_JIT)
def density_masks(labels, ly0, lx0, ey0, ex0, sh, sw, h, w, part_segment):  # pragma: no cover - compiled
    """The segmentation images of ``ColourDensities.update`` in one pass (numpy: the label image
    pasted into a background canvas, a segment lookup and three masks): the same values.

    Args:
        labels: shape (H, W), a silhouette's part labels (255 background).
        ly0, lx0: first row and column of ``labels`` to take; ``sh`` x ``sw`` pixels from there
            go to rows ``ey0 ..`` and columns ``ex0 ..`` of the (h, w) images (the rest is background).
        part_segment: shape (P,), segment of every part (-1 occluder).

    Returns:
        ``(seg_img (h, w) int64: segment per pixel, >= 0 model, -1 background, -2 occluder;
        obj (h, w) uint8: 1 on the model; src (h, w) uint8: 1 - obj; the model's pixel count)``.
    """
    lut = np.full(256, -1, np.int64)
    for p in range(min(part_segment.shape[0], 256)):
        lut[p] = part_segment[p] if part_segment[p] >= 0 else -2
    seg_img = np.full((h, w), lut[255], np.int64)
    obj = np.zeros((h, w), np.uint8)
    src = np.ones((h, w), np.uint8)
    n_obj = 0
    for y in range(sh):
        for x in range(sw):
            s = lut[labels[ly0 + y, lx0 + x]]
            seg_img[ey0 + y, ex0 + x] = s
            if s >= 0:
                obj[ey0 + y, ex0 + x] = 1
                src[ey0 + y, ex0 + x] = 0
                n_obj += 1
    return seg_img, obj, src, n_obj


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


@numba.njit(nt.float64(_F1), **_JIT)
def _pairwise_sum(a):  # pragma: no cover - compiled
    """``a.sum()`` as numpy adds a contiguous float64 array (its pairwise summation: blocks of up
    to 128 with eight running sums, halves above that), the same bits."""
    n = a.shape[0]
    if n < 8:
        s = 0.0
        for i in range(n):
            s += a[i]
        return s
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
        i = 8
        while i < n - n % 8:
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            s += a[i]
            i += 1
        return s
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a[:n2]) + _pairwise_sum(a[n2:])


@numba.njit((_F2, nt.int64, nt.int64, nt.int64, _F2, _F2, _F2, nt.float64), **_JIT)
def smooth_histograms(hist, nl, na, nb, m_l, m_a, m_b, floor):  # pragma: no cover - compiled
    """Gaussian-smoothed, floored and normalised histograms: ``region.densities._smooth`` (numpy:
    three batched matrix products, one per axis of the (L, a, b) table) as three banded passes per
    row over the same filter matrices (their zero entries and the histogram's skipped), the same
    numbers to round-off; each row's total is numpy's pairwise sum of it.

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
    clo_b, chi_b = _band(np.ascontiguousarray(m_b.T))  # per input bin, the outputs its column reaches
    clo_a, chi_a = _band(np.ascontiguousarray(m_a.T))
    line_nz = np.zeros(nl * na, np.bool_)  # (L, a) lines of the table that are not all zero
    plane_nz = np.zeros(nl, np.bool_)  # L planes of the a-smoothed table that are not all zero
    for r in range(k):
        # Along b (contiguous), scattered from each non-zero bin of a line into the outputs its
        # filter column reaches: a segment's histogram is sparse. Each output gets the same
        # non-zero products in the same order (ascending input bin) as the banded dot product
        # of every output, and the terms left out are exact zeros, so the same sums.
        for row in range(nl * na):
            base = row * nb
            nz = False
            for i in range(nb):
                v = hist[r, base + i]
                if v == 0.0:
                    continue
                if not nz:
                    nz = True
                    for j in range(nb):
                        t1[base + j] = 0.0
                for j in range(clo_b[i], chi_b[i]):
                    t1[base + j] += m_b[j, i] * v
            line_nz[row] = nz
        # Along a: each non-zero line scaled into the lines its filter column reaches (the same
        # order per output line as summing the banded rows; zero lines add nothing). Then along L:
        # whole planes scaled and added, all-zero planes skipped.
        for l in range(nl):
            plane_nz[l] = False
            for q in range(l * plane, (l + 1) * plane):
                t2[q] = 0.0
            for i in range(na):
                if not line_nz[l * na + i]:
                    continue
                plane_nz[l] = True
                src = (l * na + i) * nb
                for j in range(clo_a[i], chi_a[i]):
                    w = m_a[j, i]
                    dst = (l * na + j) * nb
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
        for q in range(nbins):
            out[r, q] += floor
        # numpy's pairwise sum (as the reference's ``h.sum(axis=1)``): 8 running sums, not one
        # chain of 4096 dependent additions.
        total = _pairwise_sum(out[r])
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


@numba.njit((_F2, _F2, nt.uint8[::1], nt.uint8[::1], nt.float64, _F2, _F2), **_JIT)
def seen_ratio_table(p1, p2, weak1, weak2, clip, hist1, hist2):  # pragma: no cover - compiled
    """The table the compiled density update leaves: NaN (made when looked up, :func:`ratio_entry`)
    except the entries of the bins the update counted for each row (``hist1`` or ``hist2`` non-zero),
    made now, while ``p1`` and ``p2`` are in cache: the next frame's forces look up mostly those
    (a segment's colours and its background's), each of which cost a cache miss made lazily.

    Args:
        p1, p2, weak1, weak2, clip: as :func:`density_ratio_table`.
        hist1, hist2: shape (S + 1, B), the update's counts.

    Returns:
        shape (S + 1, B): entries equal to :func:`density_ratio_table`'s or NaN.
    """
    k, nbins = p1.shape
    ns = k - 1
    ratio = np.full((k, nbins), np.nan)
    for r in range(k):
        r1 = ns if r < ns and weak1[r] else r
        r2 = ns if r < ns and weak2[r] else r
        for q in range(nbins):
            if hist1[r, q] != 0.0 or hist2[r, q] != 0.0:
                d = np.log(p1[r1, q] / p2[r2, q])
                ratio[r, q] = -clip if d < -clip else (clip if d > clip else d)
    return ratio


@numba.njit((_F2, nt.int64, nt.int64, _F2, _F2, nt.uint8[::1], nt.uint8[::1], nt.float64), **_JIT)
def ratio_entry(ratio, r, q, p1, p2, weak1, weak2, clip):  # pragma: no cover - compiled
    """Make, store and return ``ratio[r, q]``, the entry of :func:`density_ratio_table` by the same
    formula (arguments as there): for a table the density update leaves NaN, so that only the
    entries the forces and the region energy look up are computed. Callers test for NaN
    themselves and call this only then (a call passes five arrays: ~100 ns, a lookup ~1 ns)."""
    ns = ratio.shape[0] - 1
    r1 = ns if r < ns and weak1[r] else r
    r2 = ns if r < ns and weak2[r] else r
    d = np.log(p1[r1, q] / p2[r2, q])
    v = -clip if d < -clip else (clip if d > clip else d)
    ratio[r, q] = v
    return v
