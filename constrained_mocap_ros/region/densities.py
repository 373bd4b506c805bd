"""CIELab colour densities of object (p1) and background (p2), per camera, adapted over time.

Choice (and why): the object density is kept **per segment**, the background density **locally**:
per segment too, from the band of background pixels nearest to that segment.

* Athletes and gear are multi-coloured (jacket, trousers, boots, board, bike parts). One global p1
  is the mixture of all of them and overlaps a cluttered background far more than each segment's
  own colour does; a contour sample of segment ``s`` is judged with ``p1_s`` (falling back to the
  all-segment p1 while a segment has too few visible pixels, e.g. when it is occluded).
* Only the background next to the contour matters for the decision at the contour. A single band
  around the whole silhouette was measured too weak on the synthetic lab scene: the beige wall
  behind the head is a small share of the band (floor dominates), so skin looked like object and
  the head contour was pushed outward at the true pose (mean |force| ~3 px). With the band split by
  nearest segment (one ``cv2.distanceTransformWithLabels``), the head's p2 is the wall behind it.
* Light changes and hard shadows mostly change CIELab lightness L, little the chroma (a, b); but a
  JPEG (4:2:0) carries a and b at half the image's resolution, so at a contour only L is sharp. L
  gets as many bins as a and b (``l_bins`` 16: fewer made the force split lean on the blurred
  chroma, which cost most at 320x240), histograms are smoothed, and both densities forget the past
  exponentially (``forgetting`` = weight of the newest frame) so slow light changes are followed.
  Shadowed background is also present in the band after a frame or two, so it becomes background.

Histograms are counted with one ``np.bincount`` over a precomputed bin-index image (one lookup
table per channel), which gives all segment histograms in one pass; cost is linear in ROI pixels.
Occluders (static world objects, e.g. the bike frame) belong to neither region.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels

from .silhouette import BACKGROUND_LABEL, Silhouette

__all__ = ['LOG_RATIO_CLIP', 'ColourDensities', 'DensityConfig', 'lab_bins']

FloatArray = npt.NDArray[np.float64]

#: Probability floor of a smoothed, normalised histogram bin (keeps log p finite).
DENSITY_FLOOR = 1e-6
#: Log-ratio samples are clipped to +-this (one outlier pixel cannot dominate a split or an energy).
LOG_RATIO_CLIP = 3.0


@dataclass(frozen=True)
class DensityConfig:
    """Colour-density parameters.

    Attributes:
        density_bins: bins per chroma channel (a, b) of CIELab.
        l_bins: bins of the lightness channel L (as many as a and b: only L is at full resolution
            in a 4:2:0 JPEG; see ``TrackerConfig.l_bins``).
        forgetting: weight of the newest frame's histogram in the running density, in (0, 1].
        band_px: width of the background band around the silhouette (px, at full resolution).
        boundary_px: pixels next to the contour left out of both regions (px).
        min_segment_pixels: a segment's own p1 is used once it had this many pixels.
        smoothing: Gaussian sigma of the histogram smoothing (bins).
        chroma_scale: scale of the tanh compression of the a, b axes (8-bit Lab units).
    """

    density_bins: int = 16
    l_bins: int = 16
    forgetting: float = 0.3
    band_px: int = 20
    boundary_px: int = 2
    min_segment_pixels: int = 40
    smoothing: float = 0.6
    chroma_scale: float = 40.0


def lab_bins(rgb: npt.NDArray[np.uint8], config: DensityConfig, kernels: str = 'numpy') -> npt.NDArray[np.int32]:
    """Histogram bin index of every pixel of an RGB image.

    Args:
        rgb: shape (H, W, 3) uint8, RGB.
        config: bins per channel.
        kernels: ``TrackerConfig.kernels``; compiled: the three lookups and the sum in one pass
            (:func:`constrained_mocap_ros.kernels.numba_impl.lab_bin_index`, the same integers).

    Returns:
        shape (H, W) int32, ``iL * a_bins * b_bins + ia * b_bins + ib``.
    """
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab)
    lut_l, lut_a, lut_b = _luts(config)
    if compiled(kernels):
        return numba_kernels().lab_bin_index(np.ascontiguousarray(lab), lut_l, lut_a, lut_b)
    return lut_l[lab[..., 0]] + lut_a[lab[..., 1]] + lut_b[lab[..., 2]]


@lru_cache(maxsize=16)
def _luts(config: DensityConfig) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32], npt.NDArray[np.int32]]:
    """Per-channel bin lookup tables, pre-multiplied by the channel strides.

    Chroma uses a tanh-compressed axis: 8-bit Lab a, b of natural colours crowd around the neutral
    128 (skin a=133 b=144 vs a beige wall a=130 b=133, measured on the synthetic lab scene), so
    uniform 16-unit bins merge them; bins of ~``chroma_scale / density_bins * 2`` units near
    neutral separate them while saturated colours still get their own (wider) bins.
    """
    nb = config.density_bins
    lut_l = (np.arange(256) * config.l_bins // 256).astype(np.int32) * (nb * nb)
    x = np.tanh((np.arange(256) - 128.0) / config.chroma_scale)
    lut_c = np.clip(np.floor((x + 1.0) * 0.5 * nb), 0, nb - 1).astype(np.int32)
    return lut_l, (lut_c * nb).astype(np.int32), lut_c  # cached: shared by every call with this config


@lru_cache(maxsize=8)
def _ellipse(radius: int) -> npt.NDArray[np.uint8]:
    """The elliptic structuring element of the density update's erosion (``2 radius + 1`` wide)."""
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


@lru_cache(maxsize=32)
def _smoothing_matrix(n: int, sigma: float) -> FloatArray:
    """The (n, n) operator of a 1-D Gaussian filter (``mode='nearest'``, scipy's default truncation).

    Column ``j`` is the filtered unit vector ``e_j``, so ``M @ h`` filters ``h`` along its first axis
    exactly as ``scipy.ndimage.gaussian_filter1d`` does (a linear filter is its own matrix).
    """
    from scipy.ndimage import gaussian_filter1d

    m = gaussian_filter1d(np.eye(n), sigma, axis=0, mode='nearest')
    m.setflags(write=False)
    return m


def _smooth(hist: FloatArray, shape: tuple[int, int, int], sigma: float) -> FloatArray:
    """Gaussian-smooth and normalise histograms; hist shape (K, nbins) -> (K, nbins).

    The 3-D Gaussian (``sigma`` bins on each of L, a, b; ``scipy.ndimage.gaussian_filter`` with
    ``mode='nearest'``) as three small matrix products, one per axis: the same linear filter to
    round-off (test/region/test_densities_forces.py), ~5x faster than ``gaussian_filter`` on
    (S + 1) x 8 x 16 x 16 tables, which spent most of its time in per-axis set-up.
    """
    k = hist.shape[0]
    nl, na, nb = shape
    h = hist.reshape(k, nl, na, nb)
    if sigma > 0:
        h = h @ _smoothing_matrix(nb, sigma).T  # along b (last axis)
        h = _smoothing_matrix(na, sigma) @ h  # along a (rows of each (a, b) plane)
        h = (_smoothing_matrix(nl, sigma) @ h.reshape(k, nl, na * nb)).reshape(k, nl, na, nb)  # along L
    h = h.reshape(k, -1) + DENSITY_FLOOR
    return h / h.sum(axis=1, keepdims=True)


class ColourDensities:
    """p1 per segment and local p2 per segment (the band next to it), for one camera.

    Row ``s`` of the density tables is segment ``s``; row ``n_segments`` pools all segments
    (the fallback for segments seen with too few pixels).

    Args:
        n_segments: number of model segments.
        config: the density parameters.
    """

    def __init__(self, n_segments: int, config: DensityConfig) -> None:
        self.config = config
        self.n_segments = n_segments
        self.shape = (config.l_bins, config.density_bins, config.density_bins)
        self.n_bins = int(np.prod(self.shape))
        self._log_p1: FloatArray | None = None
        self._log_p2: FloatArray | None = None
        self._logs_pending = False  # the compiled update made only the ratio table; logs on demand
        self._clipped_ratio: FloatArray | None = None
        self._ratio_pending = False  # compiled update: entries NaN until a kernel looks them up
        self._weak: tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]] | None = None
        self._p = [None, None]  # running p1, p2 tables, each (S + 1, n_bins)
        self._seen = [np.zeros(n_segments + 1), np.zeros(n_segments + 1)]
        self.updates = 0
        # The smoothing's per-axis filters, made now rather than in the first frame (the first
        # imports scipy.ndimage: ~130 ms); writable copies, which the compiled signature takes.
        self._filters = tuple(np.array(_smoothing_matrix(n, config.smoothing)) if config.smoothing > 0 else np.eye(n)
                              for n in self.shape)

    @property
    def ready(self) -> bool:
        """True once at least one update happened."""
        return self._clipped_ratio is not None

    @property
    def log_p1(self) -> FloatArray | None:
        """shape (S + 1, B), ``log p1`` per segment (weak segments: the pooled row), None before an update."""
        self._make_logs()
        return self._log_p1

    @property
    def log_p2(self) -> FloatArray | None:
        """shape (S + 1, B), ``log p2`` per segment (weak segments: the pooled row), None before an update."""
        self._make_logs()
        return self._log_p2

    def _make_logs(self) -> None:
        if self._logs_pending:
            self._log_p1, self._log_p2 = self._logs(0), self._logs(1)
            self._logs_pending = False

    def reset(self) -> None:
        """Forget everything (e.g. after tracking loss)."""
        self.__init__(self.n_segments, self.config)  # type: ignore[misc]

    def forget_segments(self, segments: npt.ArrayLike) -> None:
        """Forget these segments' own densities (e.g. a limb re-fitted after it was tracked at a
        wrong place): they use the all-segment density until they are seen again."""
        idx = np.asarray(segments, dtype=np.intp)
        for seen in self._seen:
            seen[idx] = 0.0
        if self._p[0] is not None and self._p[1] is not None:
            self._log_p1, self._log_p2, self._logs_pending = self._logs(0), self._logs(1), False
            self._clipped_ratio = np.clip(self._log_p1 - self._log_p2, -LOG_RATIO_CLIP, LOG_RATIO_CLIP)
            self._ratio_pending = False

    def _blend(self, k: int, hist: FloatArray, trusted: npt.NDArray[np.bool_] | None = None, kernels: str = 'numpy') -> None:
        cfg = self.config
        counts = hist.sum(axis=1)
        fast = compiled(kernels)
        if fast:
            new = numba_kernels().smooth_histograms(np.ascontiguousarray(hist, np.float64), *self.shape,
                                                    *self._filters, DENSITY_FLOOR)
        else:
            new = _smooth(hist, self.shape, cfg.smoothing)
        seen = counts >= cfg.min_segment_pixels
        if trusted is not None and self._p[k] is not None:
            # An untrusted segment (its contour disagrees with the image) keeps its densities:
            # learning from a wrong segmentation would make the error self-confirming.
            seen[: self.n_segments] &= trusted
            counts = np.where(np.concatenate([trusted, [True]]), counts, 0.0)
        if self._p[k] is None:
            self._p[k] = new
            self._seen[k] = counts.copy()
            return
        old = self._p[k]
        a = cfg.forgetting
        first = seen & (self._seen[k] < cfg.min_segment_pixels)
        keep = seen & ~first
        # Rows never seen with enough pixels follow the newest estimate (they are not used anyway).
        never = ~seen & (self._seen[k] < cfg.min_segment_pixels)
        if fast:
            mode = np.where(keep, 1, np.where(first | never, 2, 0)).astype(np.int64)
            numba_kernels().blend_density_rows(old, new, mode, float(a))
        else:
            old[keep] = (1 - a) * old[keep] + a * new[keep]
            old[first] = new[first]
            old[never] = new[never]
        self._seen[k] = np.maximum(self._seen[k], counts)

    def _logs(self, k: int) -> FloatArray:
        log = np.log(self._p[k])
        weak = self._seen[k][: self.n_segments] < self.config.min_segment_pixels
        log[: self.n_segments][weak] = log[self.n_segments]
        return log

    def update(
        self,
        bins: npt.NDArray[np.int32],
        bins_origin: tuple[int, int],
        silhouette: Silhouette,
        part_segment: npt.NDArray[np.intp],
        scale: float = 1.0,
        trusted: npt.NDArray[np.bool_] | None = None,
        kernels: str = 'numpy',
    ) -> None:
        """Blend in the histograms of the current segmentation.

        Object pixels (eroded by ``boundary_px``) count for their segment's p1; background pixels
        between ``boundary_px`` and ``band_px`` from the contour count for the p2 of the segment
        they are nearest to (``cv2.distanceTransformWithLabels``). Occluder pixels count for neither.

        Args:
            bins: shape (H, W), bin indices of a crop of the image (from :func:`lab_bins`).
            bins_origin: ``(x, y)`` of ``bins[0, 0]`` in image pixels.
            silhouette: the silhouette at the current pose, at the same resolution as ``bins``.
            part_segment: shape (P,), segment of each part (``PartTable.part_segment``; -1 occluder).
            scale: resolution of ``bins`` relative to full resolution (band widths scale with it).
            trusted: shape (S,), segments whose densities may be updated (default all).
            kernels: ``TrackerConfig.kernels``; compiled: the two histograms are counted in one
                kernel (:func:`constrained_mocap_ros.kernels.numba_impl.density_histograms`, the same counts)
                and smoothed, blended and logged by kernels (:meth:`_blend_histograms`, the same
                tables to round-off).
        """
        cfg = self.config
        x0, y0, w, h = silhouette.roi
        if w == 0 or h == 0 or silhouette.area == 0:
            return
        band = max(2, int(round(cfg.band_px * scale)))
        bx, by = bins_origin
        bh, bw = bins.shape
        ex0, ey0 = max(x0 - band, bx), max(y0 - band, by)
        ex1, ey1 = min(x0 + w + band, bx + bw), min(y0 + h + band, by + bh)
        if ex1 <= ex0 or ey1 <= ey0:
            return
        sx0, sy0 = max(x0, ex0), max(y0, ey0)
        sx1, sy1 = min(x0 + w, ex1), min(y0 + h, ey1)
        crop = bins[ey0 - by:ey1 - by, ex0 - bx:ex1 - bx]
        bpx = max(1, int(round(cfg.boundary_px * max(scale, 0.5))))
        kernel = _ellipse(bpx)
        if compiled(kernels):
            # The canvas, the segment lookup and the masks in one pass (the same images).
            seg_img, obj_u8, src, n_obj = numba_kernels().density_masks(
                np.ascontiguousarray(silhouette.labels, np.uint8), sy0 - y0, sx0 - x0, sy0 - ey0, sx0 - ex0,
                max(sy1 - sy0, 0), max(sx1 - sx0, 0), ey1 - ey0, ex1 - ex0, part_segment.astype(np.int64, copy=False))
            if n_obj == 0:
                return
            inner = cv2.erode(obj_u8, kernel)
        else:
            labels = np.full((ey1 - ey0, ex1 - ex0), BACKGROUND_LABEL, np.uint8)
            if sx1 > sx0 and sy1 > sy0:
                labels[sy0 - ey0:sy1 - ey0, sx0 - ex0:sx1 - ex0] = silhouette.labels[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0]
            # Segment per pixel: >= 0 model, -1 background, -2 occluder.
            seg_lut = np.full(256, -1, np.intp)
            seg_lut[: part_segment.shape[0]] = np.where(part_segment >= 0, part_segment, -2)
            seg_img = seg_lut[labels]
            obj = seg_img >= 0
            if not obj.any():
                return
            inner = cv2.erode(obj.astype(np.uint8), kernel) > 0
            src = np.where(obj, 0, 1).astype(np.uint8)
        # The label image's edge pixels straddle the model's contour (silhouette.FILL_GROW_PX): the
        # erosion keeps object pixels from bpx px inside the last labelled pixel, and background
        # pixels count from bpx px beyond it (a distance above bpx - 0.5; the distance transform's
        # unit step is 0.955), so both regions leave out as much of the blurred edge. Counted from
        # bpx + 1 px out (before), the edge colours were more common in a thin segment's p1 than in
        # its p2 and pushed its contour outward (320x240 JPEG 90, cyclist at the true pose, 30
        # frames: mean weighted shift +0.41 px, +0.25 px with this).
        ring_from = bpx - 0.5
        dist, lab = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
        nb, ns = self.n_bins, self.n_segments
        if compiled(kernels):
            hist1, hist2 = numba_kernels().density_histograms(
                seg_img, inner,
                np.ascontiguousarray(dist, np.float32), np.ascontiguousarray(lab, np.int32), crop, ns, nb,
                float(ring_from), float(band))
            self._blend_histograms(hist1, hist2, trusted, kernels)
            return
        zero_idx = np.flatnonzero(obj.ravel())
        nearest = seg_img.ravel()[zero_idx[np.clip(lab.ravel() - 1, 0, zero_idx.shape[0] - 1)]].reshape(obj.shape)
        ring = (seg_img == -1) & (dist > ring_from) & (dist <= band)
        hist1 = np.bincount(seg_img[inner] * nb + crop[inner], minlength=(ns + 1) * nb).astype(np.float64).reshape(ns + 1, nb)
        hist2 = np.bincount(nearest[ring] * nb + crop[ring], minlength=(ns + 1) * nb).astype(np.float64).reshape(ns + 1, nb)
        self._blend_histograms(hist1, hist2, trusted)

    def _blend_histograms(self, hist1: FloatArray, hist2: FloatArray, trusted: npt.NDArray[np.bool_] | None,
                          kernels: str = 'numpy') -> None:
        """Pool the segments' histograms into row S and blend both into the densities.

        Compiled (``kernels``): the smoothing, the row blends and the clipped ratio table run as
        kernels (:func:`constrained_mocap_ros.kernels.numba_impl.smooth_histograms`,
        ``blend_density_rows``, ``density_ratio_table``: one log per entry), the same tables to
        round-off; :attr:`log_p1` and :attr:`log_p2` are then computed when first asked for.
        """
        cfg = self.config
        ns = self.n_segments
        hist1[ns] = hist1[:ns].sum(axis=0)
        hist2[ns] = hist2[:ns].sum(axis=0)
        if hist1[ns].sum() < cfg.min_segment_pixels or hist2[ns].sum() < cfg.min_segment_pixels:
            return
        self._blend(0, hist1, trusted, kernels)
        self._blend(1, hist2, trusted, kernels)
        if compiled(kernels):
            # Only the ratio table is used while tracking: log_p1 / log_p2 are made when asked.
            # The kernels make the entries they look up (a frame's forces use a few thousand
            # of the ~70k), those of the bins just counted are made now (kernel docstring);
            # :attr:`clipped_ratio_table` makes the rest when asked for.
            w1, w2 = (np.ascontiguousarray(seen[:ns] < cfg.min_segment_pixels, np.uint8) for seen in self._seen)
            self._weak = (w1, w2)
            self._clipped_ratio = numba_kernels().seen_ratio_table(self._p[0], self._p[1], w1, w2, LOG_RATIO_CLIP,
                                                                   hist1, hist2)
            self._ratio_pending = True
            self._log_p1 = self._log_p2 = None
            self._logs_pending = True
        else:
            self._log_p1, self._log_p2, self._logs_pending = self._logs(0), self._logs(1), False
            self._clipped_ratio = np.clip(self._log_p1 - self._log_p2, -LOG_RATIO_CLIP, LOG_RATIO_CLIP)
            self._ratio_pending = False
        self.updates += 1

    def log_ratio(self, segments: npt.NDArray[np.intp], bins: npt.NDArray[np.int32]) -> FloatArray:
        """``log p1_s(c) - log p2_s(c)`` for samples of segments ``segments`` with colour bins ``bins``.

        Args:
            segments: shape (...,), segment index per sample (broadcast against ``bins``).
            bins: shape (...,), colour bin index per sample.

        Returns:
            The log ratio, same shape as ``bins``; positive = looks like the object.
        """
        return self.log_p1[segments, bins] - self.log_p2[segments, bins]

    @property
    def clipped_ratio_table(self) -> FloatArray:
        """shape (S + 1, B), the table :meth:`clipped_log_ratio` looks up (row S: all segments pooled)."""
        if self._ratio_pending:
            self._clipped_ratio = numba_kernels().density_ratio_table(self._p[0], self._p[1], *self._weak, LOG_RATIO_CLIP)
            self._ratio_pending = False
        return self._clipped_ratio

    def ratio_lookup_args(self) -> tuple:
        """``(ratio, p1, p2, weak1, weak2, clip)``, the arguments of the compiled lookups
        (:func:`constrained_mocap_ros.kernels.numba_impl.ratio_entry`): the table as the last compiled
        update left it (entries not looked up yet are NaN and made from the rest when looked up)."""
        if not self._ratio_pending:
            # Complete (a NaN entry would stay NaN: log(NaN / NaN)); no segment is weak.
            table = self.clipped_ratio_table
            none_weak = np.zeros(self.n_segments, np.uint8)
            return table, table, table, none_weak, none_weak, LOG_RATIO_CLIP
        return (self._clipped_ratio, self._p[0], self._p[1], *self._weak, LOG_RATIO_CLIP)

    def clipped_log_ratio(self, segments: npt.NDArray[np.intp], bins: npt.NDArray[np.int32]) -> FloatArray:
        """:meth:`log_ratio` clipped to ``+-LOG_RATIO_CLIP``, from a table made at each update.

        What the contour forces and the region energy use: one lookup instead of two lookups,
        a subtraction and a clip per sample.
        """
        return self.clipped_ratio_table[segments, bins]

    def pixel_probability(self, bins: npt.NDArray[np.int32]) -> FloatArray:
        """Posterior of 'object' with the pooled p1, p2 and equal priors, same shape as ``bins``."""
        l1 = self.log_p1[self.n_segments][bins]
        l2 = self.log_p2[self.n_segments][bins]
        return 1.0 / (1.0 + np.exp(np.clip(l2 - l1, -50, 50)))
