"""Pixel-valued tracker settings scaled to each camera's focal length.

The tracker's settings in pixels (contour sample spacing, background band, crop margin, the
density's boundary, minimum pixel count and chroma bins, the normal search's length) were tuned
on the shipped rigs at 640x480, whose focal lengths are 454-467 px. A camera with another focal
length (a smaller image, a longer lens) sees the same body part over proportionally more or fewer
pixels, so a setting fixed in pixels means something else there: at 320x240 the 5 px contour
spacing gave each segment half the samples (the hands and feet fell below ``limb_min_samples``), the
2 px density boundary eroded thin limbs to nothing and the 40-pixel minimum made most segments use
the pooled colour density. Here each such setting is read as "at the reference focal length" and
multiplied by the camera's *pixel scale* ``fx / reference_focal_px``, so a segment gets the same
share of its pixels in the densities at any resolution. The contour spacing of a camera smaller
than the reference shrinks with the square of the scale (:func:`scaled_spacing_px`): there a
segment gets more samples than at the reference, because each one is coarser on the body.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

from .densities import DensityConfig

__all__ = [
    'MIN_CHROMA_BINS',
    'MIN_PIXEL_SCALE',
    'MIN_SEARCH_SAMPLES',
    'MIN_SPACING_PX',
    'PIXEL_SCALE_STEP',
    'camera_pixel_scale',
    'prior_weight_factor',
    'scaled_density_config',
    'scaled_px',
    'scaled_search_samples',
    'scaled_spacing_px',
]

#: The pixel scale is not taken below this (a 80x60 image still samples whole pixels sensibly).
MIN_PIXEL_SCALE = 0.125
#: A camera's chroma (a, b) bins are never fewer than this.
MIN_CHROMA_BINS = 4
#: Contour samples are never closer than this (px): closer samples repeat the same pixels.
MIN_SPACING_PX = 1.0
#: The normal search never has fewer samples than this on each side of the contour: a search of K
#: samples shifts a sample at most K px, and the frame confidence (``confidence_agreement_px``, 2.5 px)
#: needs shifts beyond its tolerance to tell a disagreeing sample.
MIN_SEARCH_SAMPLES = 3
#: The pixel scale is rounded to a multiple of this: cameras of one rig whose focal lengths differ
#: by a few pixels keep the same settings, and the shipped rigs at 640x480 (fx 454-467 px) get
#: exactly the values they were tuned with (unrounded, the 1-2 % changed the sample positions and
#: a 60-frame VGA cyclist took 4.9 instead of 4.5 mm).
PIXEL_SCALE_STEP = 1.0 / 16.0


def camera_pixel_scale(fx: float, reference_focal_px: float) -> float:
    """``fx / reference_focal_px`` rounded to :data:`PIXEL_SCALE_STEP` (at least :data:`MIN_PIXEL_SCALE`); 1 when off.

    Args:
        fx: the camera's focal length at full resolution (px).
        reference_focal_px: the focal length the pixel settings are given at (px; 0: no scaling).
    """
    if reference_focal_px <= 0:
        return 1.0
    return max(MIN_PIXEL_SCALE, round(float(fx) / float(reference_focal_px) / PIXEL_SCALE_STEP) * PIXEL_SCALE_STEP)


def scaled_px(value: float, scale: float, minimum: float) -> float:
    """A length given at the reference focal length, in a camera of pixel scale ``scale`` (px, >= ``minimum``)."""
    return max(float(minimum), float(value) * float(scale))


def scaled_density_config(config: DensityConfig, scale: float) -> DensityConfig:
    """The colour-density settings of a camera of pixel scale ``scale``.

    The band and the boundary are lengths (scale), the minimum segment pixels an area (scale squared).
    The chroma bins per axis scale with the focal length too (at least :data:`MIN_CHROMA_BINS`), so
    an (a, b) bin holds as many of a segment's pixels as at the reference: a 320x240 camera sees
    each segment with a quarter of the pixels and gets 8 x 8 instead of 16 x 16 chroma bins (L keeps
    its ``l_bins``: only L is sharp in a 4:2:0 JPEG). Measured at 320x240 JPEG 90 (MPJPE, 0 lost):
    cyclist seed 99, 300 frames 8.00 -> 7.39 mm; snowboarder seed 99, 300 frames 9.13 -> 9.05 mm.
    Coarser bins are not better where the pixels are enough: at 640x480 8 bins merge the lab
    wall's beige with skin (cyclist seed 7 at the true pose: head shifted +1.23 px outward
    instead of +0.32, forearms +1.0 instead of +0.3-0.6; 100 tracked frames 6.5 -> 8.4 mm).
    """
    if scale == 1.0:
        return config
    return replace(
        config,
        density_bins=max(MIN_CHROMA_BINS, int(round(config.density_bins * scale))),
        band_px=int(round(scaled_px(config.band_px, scale, 2))),
        boundary_px=int(round(scaled_px(config.boundary_px, scale, 1))),
        min_segment_pixels=int(round(scaled_px(config.min_segment_pixels, scale * scale, 8))),
    )


def scaled_search_samples(search_samples: int, scale: float) -> int:
    """The normal search's samples on each side of the contour in a camera of pixel scale ``scale``.

    ``search_samples`` is given at the reference focal length (1 px steps there); the search then
    spans the same distance on the body at any image size, rounded half up, at least
    :data:`MIN_SEARCH_SAMPLES`. Unscaled, the 5 px of VGA reach across a thin limb at 320x240
    (a forearm is ~6 px wide there), and the split sees the background on its far side.
    """
    return max(MIN_SEARCH_SAMPLES, int(math.floor(search_samples * float(scale) + 0.5)))


def scaled_spacing_px(spacing_px: float, scale: float) -> float:
    """The contour sample spacing of a camera of pixel scale ``scale`` (px, at least :data:`MIN_SPACING_PX`).

    ``spacing_px`` is given at the reference focal length. At or above it the spacing scales with
    the image (a segment gets the same number of samples at any larger size). Below it, it shrinks
    with the square of the scale, so a segment gets ``1 / scale`` times the samples it gets at the
    reference: each sample's shift is read from whole pixels, ``1 / scale`` times coarser on the
    body, and more samples average that down (the contour term is the rows' weighted mean, so more
    rows do not outweigh the prior or the constraints). At 320x240 (scale 0.5) 5 px become 1.25 px
    instead of 2.5 px. Measured there (300 frames, JPEG 90, seed 99, MPJPE, 0 lost): snowboarder
    8.99 -> 8.60 mm, cyclist 7.51 -> 6.99 mm; 1.0 px (``contour_spacing_px`` 4 with this rule)
    was no better (8.71, 6.97 mm): closer samples read the same pixels.
    """
    s = float(scale)
    return max(MIN_SPACING_PX, float(spacing_px) * s * min(s, 1.0))


def prior_weight_factor(scales: Sequence[float]) -> float:
    """What the temporal prior's weight (``TrackerConfig.prior_weight``) is multiplied by on a rig
    whose cameras have the pixel scales ``scales``: ``1 / mean(scales)`` below the reference, 1 at or
    above it.

    The contour rows' point-line distances (m) are read from whole-pixel samples, ``1 / scale``
    times coarser on the body in a smaller image, so their noise in metres grows as much, and the
    prior that holds the weakly seen freedoms must weigh as much more against them (the image term
    is a robust, Huber, mean: linear in the distance beyond its scale). At 320x240 (scale 0.5) the
    prior is twice its reference weight: the cyclist's right foot (a dark shoe on the dark floor,
    behind the bike frame) drifted off over frames 310-345 of the 1500-frame JPEG 90 take with the
    'luma' split at the reference weight 0.05 (frame 345 lost; also at 0.07), and held at 0.1;
    at 640x480 0.1 cost the cyclist (raw, 300 frames) 3.28 -> 3.60 mm.
    """
    values = [float(v) for v in scales]
    if not values:
        return 1.0
    return 1.0 / min(1.0, sum(values) / len(values))
