"""CIELab colour densities of object (p1) and background (p2), per camera, adapted over time.

Choice (and why): the object density is kept **per segment**, the background density **locally**
in a band around the silhouette.

* Athletes and gear are multi-coloured (jacket, trousers, boots, board, bike parts). One global p1
  is the mixture of all of them and overlaps a cluttered background far more than each segment's
  own colour does; a contour sample of segment ``s`` is judged with ``p1_s`` (falling back to the
  all-segment p1 while a segment has too few visible pixels, e.g. when it is occluded).
* Only the background next to the contour matters for the decision at the contour, and a band is
  what the force search can reach; a whole-image p2 is dominated by far-away clutter.
* Light changes and hard shadows mostly change CIELab lightness L, little the chroma (a, b): L gets
  fewer bins than a and b (``l_bins``), histograms are smoothed, and both densities forget the past
  exponentially (``forgetting`` = weight of the newest frame) so slow light changes are followed.
  Shadowed background is also present in the band after a frame or two, so it becomes background.

Histograms are counted with one ``np.bincount`` over a precomputed bin-index image (one lookup
table per channel), which gives all segment histograms in one pass; cost is linear in ROI pixels.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from .silhouette import BACKGROUND_LABEL, Silhouette

__all__ = ['ColourDensities', 'DensityConfig', 'lab_bins']

FloatArray = npt.NDArray[np.float64]

#: Probability floor of a smoothed, normalised histogram bin (keeps log p finite).
DENSITY_FLOOR = 1e-6


@dataclass(frozen=True)
class DensityConfig:
    """Colour-density parameters.

    Attributes:
        density_bins: bins per chroma channel (a, b) of CIELab.
        l_bins: bins of the lightness channel L (fewer: robust to shadows / light changes).
        forgetting: weight of the newest frame's histogram in the running density, in (0, 1].
        band_px: width of the background band around the silhouette (px, at full resolution).
        boundary_px: pixels next to the contour left out of both regions (px).
        min_segment_pixels: a segment's own p1 is used once it had this many pixels.
        smoothing: Gaussian sigma of the histogram smoothing (bins).
    """

    density_bins: int = 16
    l_bins: int = 8
    forgetting: float = 0.3
    band_px: int = 20
    boundary_px: int = 2
    min_segment_pixels: int = 40
    smoothing: float = 0.8


def lab_bins(rgb: npt.NDArray[np.uint8], config: DensityConfig) -> npt.NDArray[np.int32]:
    """Histogram bin index of every pixel of an RGB image.

    Args:
        rgb: shape (H, W, 3) uint8, RGB.
        config: bins per channel.

    Returns:
        shape (H, W) int32, ``iL * a_bins * b_bins + ia * b_bins + ib``.
    """
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab)
    nb = config.density_bins
    lut_l = (np.arange(256) * config.l_bins // 256).astype(np.int32) * (nb * nb)
    lut_c = (np.arange(256) * nb // 256).astype(np.int32)
    return lut_l[lab[..., 0]] + lut_c[lab[..., 1]] * nb + lut_c[lab[..., 2]]


def _smooth(hist: FloatArray, shape: tuple[int, int, int], sigma: float) -> FloatArray:
    """Gaussian-smooth and normalise histograms; hist shape (K, nbins) -> (K, nbins)."""
    from scipy.ndimage import gaussian_filter

    h = hist.reshape((hist.shape[0], *shape))
    if sigma > 0:
        h = gaussian_filter(h, sigma=(0, sigma, sigma, sigma), mode='nearest')
    h = h.reshape(hist.shape[0], -1) + DENSITY_FLOOR
    return h / h.sum(axis=1, keepdims=True)


class ColourDensities:
    """p1 per segment and p2 of the band around the silhouette, for one camera.

    Args:
        n_segments: number of model segments.
        config: the density parameters.
    """

    def __init__(self, n_segments: int, config: DensityConfig) -> None:
        self.config = config
        self.n_segments = n_segments
        self.shape = (config.l_bins, config.density_bins, config.density_bins)
        self.n_bins = int(np.prod(self.shape))
        # Row s: segment s; row n_segments: all segments together.
        self.log_p1: FloatArray | None = None
        self.log_p2: FloatArray | None = None
        self._p1: FloatArray | None = None
        self._p2: FloatArray | None = None
        self._seg_pixels = np.zeros(n_segments + 1)
        self.updates = 0

    @property
    def ready(self) -> bool:
        """True once at least one update happened."""
        return self.log_p1 is not None

    def reset(self) -> None:
        """Forget everything (e.g. after tracking loss)."""
        self.__init__(self.n_segments, self.config)  # type: ignore[misc]

    def update(
        self,
        bins: npt.NDArray[np.int32],
        bins_origin: tuple[int, int],
        silhouette: Silhouette,
        part_segment: npt.NDArray[np.intp],
        scale: float = 1.0,
    ) -> None:
        """Blend in the histograms of the current segmentation.

        Args:
            bins: shape (H, W), bin indices of a crop of the image (from :func:`lab_bins`).
            bins_origin: ``(x, y)`` of ``bins[0, 0]`` in image pixels.
            silhouette: the silhouette at the current pose, at the same resolution as ``bins``.
            part_segment: shape (P,), segment of each part (``PartTable.part_segment``).
            scale: resolution of ``bins`` relative to full resolution (band widths scale with it).
        """
        cfg = self.config
        x0, y0, w, h = silhouette.roi
        if w == 0 or h == 0 or silhouette.area == 0:
            return
        band = max(2, int(round(cfg.band_px * scale)))
        # Extend the ROI by the band, clipped to the crop of `bins`.
        bx, by = bins_origin
        bh, bw = bins.shape
        ex0, ey0 = max(x0 - band, bx), max(y0 - band, by)
        ex1, ey1 = min(x0 + w + band, bx + bw), min(y0 + h + band, by + bh)
        if ex1 <= ex0 or ey1 <= ey0:
            return
        labels = np.full((ey1 - ey0, ex1 - ex0), BACKGROUND_LABEL, np.uint8)
        sx0, sy0 = max(x0, ex0), max(y0, ey0)
        sx1, sy1 = min(x0 + w, ex1), min(y0 + h, ey1)
        if sx1 > sx0 and sy1 > sy0:
            labels[sy0 - ey0:sy1 - ey0, sx0 - ex0:sx1 - ex0] = silhouette.labels[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0]
        crop = bins[ey0 - by:ey1 - by, ex0 - bx:ex1 - bx]
        mask = (labels != BACKGROUND_LABEL).astype(np.uint8)
        bpx = max(1, int(round(cfg.boundary_px * max(scale, 0.5))))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * bpx + 1, 2 * bpx + 1))
        inner = cv2.erode(mask, kernel) > 0
        near = cv2.dilate(mask, kernel) > 0
        # A square band: a rectangular kernel is separable, ~10x faster than an ellipse this size.
        big = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * band + 1, 2 * band + 1))
        outer = (cv2.dilate(mask, big) > 0) & ~near

        seg_lut = np.full(256, self.n_segments, np.intp)
        seg_lut[: part_segment.shape[0]] = part_segment
        seg_of = seg_lut[labels[inner]]
        fg_bins = crop[inner]
        nb = self.n_bins
        hist1 = np.bincount(seg_of * nb + fg_bins, minlength=(self.n_segments + 1) * nb).astype(np.float64)
        hist1 = hist1.reshape(self.n_segments + 1, nb)
        hist1[self.n_segments] = hist1[: self.n_segments].sum(axis=0)
        counts = hist1.sum(axis=1)
        hist2 = np.bincount(crop[outer], minlength=nb).astype(np.float64)[None, :]
        if counts[self.n_segments] < cfg.min_segment_pixels or hist2.sum() < cfg.min_segment_pixels:
            return
        new1 = _smooth(hist1, self.shape, cfg.smoothing)
        new2 = _smooth(hist2, self.shape, cfg.smoothing)
        if self._p1 is None:
            self._p1, self._p2 = new1, new2
            self._seg_pixels = counts.copy()
        else:
            a = cfg.forgetting
            # Segments not seen in this frame keep their old density.
            seen = counts >= cfg.min_segment_pixels
            self._p1[seen] = (1 - a) * self._p1[seen] + a * new1[seen]
            unseen_new = ~seen & (self._seg_pixels < cfg.min_segment_pixels) & (counts > 0)
            self._p1[unseen_new] = new1[unseen_new]
            self._p2 = (1 - a) * self._p2 + a * new2
            self._seg_pixels = np.maximum(self._seg_pixels, counts)
        log1 = np.log(self._p1)
        # Segments never seen with enough pixels use the all-segment density.
        weak = self._seg_pixels[: self.n_segments] < cfg.min_segment_pixels
        log1[: self.n_segments][weak] = log1[self.n_segments]
        self.log_p1 = log1
        self.log_p2 = np.log(self._p2[0])
        self.updates += 1

    def log_ratio(self, segments: npt.NDArray[np.intp], bins: npt.NDArray[np.int32]) -> FloatArray:
        """``log p1_s(c) - log p2(c)`` for samples of segments ``segments`` with colour bins ``bins``.

        Args:
            segments: shape (...,), segment index per sample (broadcast against ``bins``).
            bins: shape (...,), colour bin index per sample.

        Returns:
            The log ratio, same shape as ``bins``; positive = looks like the object.
        """
        return self.log_p1[segments, bins] - self.log_p2[bins]

    def pixel_probability(self, bins: npt.NDArray[np.int32]) -> FloatArray:
        """Posterior of 'object' with the all-segment p1 and equal priors, same shape as ``bins``."""
        l1 = self.log_p1[self.n_segments][bins]
        l2 = self.log_p2[bins]
        return 1.0 / (1.0 + np.exp(np.clip(l2 - l1, -50, 50)))
