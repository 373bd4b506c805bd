"""Region forces on the silhouette contour (paper sec. 2.4.2) as point-line correspondences.

For every visible contour sample ``q`` with surface point ``x`` (reference point on segment
``s``), the colour evidence ``log p1_s - log p2`` is sampled at ``2 K`` positions along the outward
normal, ``t_k = (k + 1/2) step`` for ``k = -K .. K - 1`` (px). The paper's rule shifts ``q``
outward when ``p1(q) > p2(q)`` and inward otherwise; we make that decision, and the step length,
robust by a 1-D two-region split of the samples: the shift is the boundary position ``t`` that
maximises ``sum_{t_k < t} log(p1/p2) - sum_{t_k > t} log(p1/p2)`` (object inside, background
outside). If the pixel at the contour looks like the object the best split lies outward, otherwise
inward, so the direction is the paper's; the magnitude is where the evidence changes sign rather
than a fixed step, which lets the forces cancel at the true contour.
Near the split (up to a sample either way) the boundary is placed where the two samples next to it
cross halfway between the two sides' levels (``split_level`` 'mid'; each level the mean of that
side's samples without that pair), not where they cross 0 ('zero', the parabola through the split
scores): a lens blurs the object's and the background's colours into each other over the pixels at
the edge, and when one side's colour is more distinct than the other's (a head against a pale
fence, a boot on snow), the evidence is not symmetric about 0 and its zero crossing lies toward the
less distinct side, so at the true contour the samples were pushed a third of a pixel out (or in).
With ``split_level`` 'luma' (the default) the pair's crossing is read from the image's linear-light
luminance instead, where it is distinct enough (``luma_contrast``): the lens blurs radiance, and the
camera's gamma then bends the blurred edge, so in display values (and in the colour bins read from
them) a bright segment's edge lies outside its contour and a dark one's inside (the synthetic
snowboarder at 320x240 at the true pose: the halfway crossing of the display luminance +0.25 px
for the head, -0.16 px for the pelvis; of the linear luminance +0.08 / +0.08 px). The bright skin
and the dark trousers then read as a stretched body: head, arms and torso a few mm high.
Each shifted point ``q' = q + t n`` back-projects to a Plücker line ``(n, m)`` through the camera;
``(s, x, n, m, weight)`` is one point-line correspondence (paper eq. 5-7), emitted as the solver's
:class:`~constrained_mocap_ros.solver.data.Correspondences` (:func:`contour_correspondences`).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.solver.data import Correspondences

from .densities import ColourDensities
from .errors import RegionError
from constrained_mocap_ros.kernels import compiled, numba_kernels
from .silhouette import Silhouette, _projection_args

__all__ = ['DISPLAY_GAMMA', 'SPLIT_LEVELS', 'ContourForces', 'ForceConfig', 'contour_correspondences', 'contour_forces',
           'contour_rows', 'linear_luminance']

FloatArray = npt.NDArray[np.float64]

#: Undistortion criteria for the back-projection of shifted points. The camera module uses 100
#: iterations to 1e-14 for exact round trips (~1.0 ms per 300 points); 10 iterations agree with
#: it to ~1e-9 px on the shipped plumb_bob rigs at ~0.16 ms (measured), far below a pixel force.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 1e-9)
#: Where the force split puts the sub-pixel edge (``ForceConfig.split_level``).
SPLIT_LEVELS = ('luma', 'mid', 'zero')
#: The display gamma :func:`linear_luminance` undoes (sRGB's power-law approximation; the synthetic
#: renderer's ``synth.render.GAMMA``).
DISPLAY_GAMMA = 2.2
#: Rec. 709 / sRGB luminance weights of linear R, G, B.
_LUMA_WEIGHTS = np.array([0.2126, 0.7152, 0.0722], np.float32)
_LINEAR_LUT = ((np.arange(256, dtype=np.float64) / 255.0) ** DISPLAY_GAMMA).astype(np.float32)
#: No luminance (the kernels take a float32 2-D array; a shape unlike the bins' means none).
_NO_LUMA = np.zeros((0, 0), np.float32)


def linear_luminance(rgb: npt.NDArray[np.uint8], kernels: str = 'numpy') -> npt.NDArray[np.float32]:
    """Linear-light luminance of an RGB image, shape (H, W, 3) uint8 -> (H, W) float32 in [0, 1].

    Each channel through the inverse display gamma (:data:`DISPLAY_GAMMA`), then the Rec. 709 weights:
    the radiance the lens blurred, up to the camera's gain. ``kernels``: as ``ForceConfig.kernels``;
    compiled, one loop over the pixels (the same float32 bits, ~4x faster on a VGA crop).
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        msg = f'linear_luminance: expected an (H, W, 3) uint8 RGB image, got shape {img.shape} {img.dtype}'
        raise RegionError(msg)
    if compiled(kernels):
        return numba_kernels().linear_luminance(img, _LINEAR_LUT, _LUMA_WEIGHTS)
    return _LINEAR_LUT[img] @ _LUMA_WEIGHTS


@dataclass(frozen=True)
class ForceConfig:
    """Force parameters.

    Attributes:
        search_samples: K, samples on each side of the contour along the normal.
        sample_step_px: distance between samples (px, at the level's resolution).
        min_evidence: mean |log p1/p2| below which a sample gets the minimum weight.
        min_weight: weight of an undecided sample (keeps it from pulling, keeps it in the count).
        kernels: ``TrackerConfig.kernels``: the split and the back-projection run compiled
            (:mod:`constrained_mocap_ros.kernels.numba_impl`) unless it resolves to ``'numpy'`` (the reference below).
        split_level: ``TrackerConfig.split_level``: the sub-pixel boundary where the evidence
            crosses halfway between the two sides' levels ('mid') or where it crosses 0 ('zero');
            'luma': where the linear luminance does, as 'mid' where it cannot tell (no luminance
            given, or ``luma_contrast`` not met).
        luma_contrast: ``TrackerConfig.luma_contrast``: the two sides' luminance levels must differ
            by this times the brighter one for 'luma' to place the edge.
    """

    search_samples: int = 6
    sample_step_px: float = 1.0
    min_evidence: float = 0.5
    min_weight: float = 0.1
    kernels: str = 'numpy'
    split_level: str = 'luma'
    luma_contrast: float = 0.3


@dataclass(frozen=True)
class ContourForces:
    """Forces on one silhouette.

    Attributes:
        points: shape (N, 2), contour samples q (px).
        shifted: shape (N, 2), shifted points q' (px).
        shift: shape (N,), signed shift along the outward normal (px; > 0 outward).
        weights: shape (N,), weights in [min_weight, 1].
        segments: shape (N,), segment index.
        ref_points: shape (N, 3), reference-configuration surface points (m).
        evidence: shape (N,), log-ratio at the contour sample pair nearest q (mean of k=-1, 0).
    """

    points: FloatArray
    shifted: FloatArray
    shift: FloatArray
    weights: FloatArray
    segments: npt.NDArray[np.intp]
    ref_points: FloatArray
    evidence: FloatArray

    @property
    def n(self) -> int:
        """Number of forces."""
        return int(self.points.shape[0])


def contour_forces(
    silhouette: Silhouette,
    bins: npt.NDArray[np.int32],
    bins_origin: tuple[int, int],
    densities: ColourDensities,
    config: ForceConfig,
    luma: npt.NDArray[np.float32] | None = None,
) -> ContourForces:
    """Compute the shift of every contour sample.

    Args:
        silhouette: silhouette at the current pose (same resolution as ``bins``).
        bins: shape (H, W), colour bin indices of the crop (:func:`~.densities.lab_bins`).
        bins_origin: ``(x, y)`` of ``bins[0, 0]`` in image pixels.
        densities: the camera's colour densities (must be :attr:`~ColourDensities.ready`).
        config: the force parameters.
        luma: shape (H, W), the crop's :func:`linear_luminance`, used with ``split_level`` 'luma'
            (None: that split works as 'mid').

    Returns:
        The forces (possibly empty).
    """
    q = silhouette.points
    nrm = silhouette.normals
    k = config.search_samples
    step = config.sample_step_px
    if compiled(config.kernels):
        shift, weights, evidence, shifted = numba_kernels().force_split(
            np.ascontiguousarray(q, np.float64), np.ascontiguousarray(nrm, np.float64),
            np.ascontiguousarray(silhouette.segments, np.int64), *_split_args(bins, bins_origin, densities, config, luma))
        return ContourForces(points=q, shifted=shifted, shift=shift, weights=weights, segments=silhouette.segments,
                             ref_points=silhouette.ref_points, evidence=evidence)
    luma_arr, luma_contrast = _luma_args(config, luma, bins)
    t = (np.arange(-k, k) + 0.5) * step  # (2K,)
    pos = q[:, None, :] + t[None, :, None] * nrm[:, None, :]  # (N, 2K, 2)
    ix = np.round(pos[..., 0]).astype(np.intp) - bins_origin[0]
    iy = np.round(pos[..., 1]).astype(np.intp) - bins_origin[1]
    h, w = bins.shape
    inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
    b = bins[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
    seg = np.broadcast_to(silhouette.segments[:, None], b.shape)
    s = densities.clipped_log_ratio(seg, b)
    s = np.where(inside, s, 0.0)
    # score_j for a boundary before sample j (j = 0..2K): sum_{k<j} s_k - sum_{k>=j} s_k.
    csum = np.concatenate([np.zeros((s.shape[0], 1)), np.cumsum(s, axis=1)], axis=1)
    score = 2.0 * csum - csum[:, -1:]
    # Ties (flat evidence) resolve to the smallest shift: prefer j nearest K.
    boundary = np.arange(2 * k + 1) * step - k * step  # (2K+1,)
    score = score - 1e-6 * np.abs(boundary)[None, :]
    best = np.argmax(score, axis=1)
    shift = boundary[best]
    # Sub-pixel: parabola through the split scores around the best split (interior splits only);
    # integer shifts quantise the forces to whole pixels (~6 mm at 3 m for VGA) so they never cancel.
    rows = np.arange(score.shape[0])
    inner = (best > 0) & (best < 2 * k)
    if inner.any() and config.split_level != 'zero':
        r, b = rows[inner], best[inner]
        # The two sides' levels: their samples' means without the pair at the split (the
        # blurred edge's mixed pixels), unless that leaves a side none.
        hi = np.where(b >= 2, b - 1, b)
        lo = np.where(2 * k - b >= 2, b + 1, b)
        level = 0.5 * (csum[r, hi] / hi + (csum[r, -1] - csum[r, lo]) / (2 * k - lo))
        above, below = s[r, b - 1] - level, s[r, b] - level
        ok = above - below > 1e-9
        delta = np.where(ok, 0.5 * (above + below) / np.where(ok, above - below, 1.0), 0.0)
        if luma_contrast > 0:
            # The same crossing in linear light, where the two sides' luminance differs enough and
            # the pair falls from the object's level to the background's (all samples in the crop).
            y = luma_arr[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)].astype(np.float64)
            ycs = np.concatenate([np.zeros((y.shape[0], 1)), np.cumsum(y, axis=1)], axis=1)
            y_in = ycs[r, hi] / hi
            y_out = (ycs[r, -1] - ycs[r, lo]) / (2 * k - lo)
            c = y_in - y_out
            usable = np.all(inside[r], axis=1) & (np.abs(c) > luma_contrast * np.maximum(np.abs(y_in), np.abs(y_out)))
            c = np.where(usable, c, 1.0)
            a0, a1 = (y[r, b - 1] - y_out) / c, (y[r, b] - y_out) / c
            usable &= a0 - a1 > 1e-6
            delta = np.where(usable, (a0 - 0.5) / np.where(usable, a0 - a1, 1.0) - 0.5, delta)
        # Up to a sample either way: with one side's evidence far the larger, the zero split
        # lands more than half a sample off the halfway crossing.
        shift[inner] += np.clip(delta, -1.0, 1.0) * step
    elif inner.any():
        r, b = rows[inner], best[inner]
        sm, s0, sp = score[r, b - 1], score[r, b], score[r, b + 1]
        den = sm - 2.0 * s0 + sp
        delta = np.where(den < -1e-9, 0.5 * (sm - sp) / np.where(den < -1e-9, den, -1.0), 0.0)
        shift[inner] += np.clip(delta, -0.5, 0.5) * step
    evidence_mag = np.mean(np.abs(s), axis=1)
    weights = np.clip(evidence_mag / max(config.min_evidence, 1e-9), config.min_weight, 1.0)
    shifted = q + shift[:, None] * nrm
    return ContourForces(
        points=q,
        shifted=shifted,
        shift=shift,
        weights=weights,
        segments=silhouette.segments,
        ref_points=silhouette.ref_points,
        evidence=0.5 * (s[:, k - 1] + s[:, k]) if s.shape[0] else np.zeros(0),
    )


def _luma_args(config: ForceConfig, luma: npt.NDArray[np.float32] | None,
               bins: npt.NDArray[np.int32]) -> tuple[npt.NDArray[np.float32], float]:
    """The luminance and its contrast threshold as the split takes them (none: ``(_NO_LUMA, 0.0)``)."""
    if config.split_level != 'luma' or luma is None:
        return _NO_LUMA, 0.0
    if luma.shape != bins.shape:
        msg = f'contour forces: luma has shape {luma.shape}, the bins {bins.shape}'
        raise RegionError(msg)
    return np.ascontiguousarray(luma, np.float32), float(config.luma_contrast)


def contour_correspondences(forces: ContourForces, camera: Camera, kernels: str = 'numpy') -> Correspondences:
    """The solver's point-line rows of one camera's forces (paper eq. 5-7).

    Each shifted point ``q'`` back-projects to the Plücker line ``(n, m)`` of its viewing ray
    (:meth:`Camera.plucker_lines` with :data:`UNDISTORT_CRITERIA`); the row asks the surface point
    (segment ``s``, reference point ``x``) to lie on it, with the force's weight.

    Args:
        forces: the camera's contour forces.
        camera: the camera at the forces' resolution.
        kernels: ``TrackerConfig.kernels``; compiled: OpenCV's undistortion, then
            :func:`.kernels.numba_impl.plucker_from_normalised` for the lines.

    Returns:
        One correspondence per force.
    """
    if compiled(kernels):
        xy = camera.undistort_pixels(forces.shifted, criteria=UNDISTORT_CRITERIA)
        c2w = camera.camera2world
        n, m = numba_kernels().plucker_from_normalised(
            np.ascontiguousarray(xy), np.ascontiguousarray(c2w[:3, :3]), np.ascontiguousarray(c2w[:3, 3]))
    else:
        n, m = camera.plucker_lines(forces.shifted, criteria=UNDISTORT_CRITERIA)
    return Correspondences(forces.segments, forces.ref_points, n, m, forces.weights)


def contour_rows(
    silhouette: Silhouette,
    bins: npt.NDArray[np.int32],
    bins_origin: tuple[int, int],
    densities: ColourDensities,
    config: ForceConfig,
    camera: Camera,
    luma: npt.NDArray[np.float32] | None = None,
) -> tuple[ContourForces, Correspondences]:
    """:func:`contour_forces` and :func:`contour_correspondences` of one camera.

    Compiled (``config.kernels``) and for a distortion model the kernels know (none, plumb_bob,
    rational_polynomial): one call of :func:`.kernels.numba_impl.force_lines` (the split, OpenCV's
    undistortion iteration with :data:`UNDISTORT_CRITERIA` and the lines; the same numbers as the
    two calls, without their per-call array handling). Otherwise the two functions. ``luma``: as
    :func:`contour_forces`.
    """
    args = _projection_args(camera) if compiled(config.kernels) else None
    if args is None or silhouette.points.shape[0] == 0:
        fc = contour_forces(silhouette, bins, bins_origin, densities, config, luma)
        return fc, contour_correspondences(fc, camera, config.kernels)
    shift, weights, evidence, shifted, n, m = numba_kernels().force_lines(
        np.ascontiguousarray(silhouette.points, np.float64), np.ascontiguousarray(silhouette.normals, np.float64),
        np.ascontiguousarray(silhouette.segments, np.int64),
        *_split_args(bins, bins_origin, densities, config, luma), *args[1:], *_line_args(camera))
    return _kernel_rows(silhouette, silhouette.points, shift, weights, evidence, shifted, n, m)


def reprojected_contour_rows(
    silhouette: Silhouette,
    seg2world: npt.NDArray[np.float64],
    bins: npt.NDArray[np.int32],
    bins_origin: tuple[int, int],
    densities: ColourDensities,
    config: ForceConfig,
    camera: Camera,
    luma: npt.NDArray[np.float32] | None = None,
) -> tuple[ContourForces, Correspondences] | None:
    """:func:`contour_rows` of a rendered silhouette's contour samples re-posed by ``seg2world``
    (their reference points moved with their segments and projected; normals kept), as one call of
    :func:`.kernels.numba_impl.reprojected_force_lines`: the same numbers as re-projecting the
    points and calling :func:`contour_rows`, without the calls between. None where that does not
    run (``config.kernels`` numpy, a distortion model the kernels do not know, no samples): the
    caller re-projects and calls :func:`contour_rows`.
    """
    args = _projection_args(camera) if compiled(config.kernels) else None
    if args is None or silhouette.points.shape[0] == 0:
        return None
    points, shift, weights, evidence, shifted, n, m = numba_kernels().reprojected_force_lines(
        np.ascontiguousarray(seg2world, np.float64), np.ascontiguousarray(silhouette.segments, np.int64),
        np.ascontiguousarray(silhouette.ref_points, np.float64), *args, np.ascontiguousarray(silhouette.normals, np.float64),
        *_split_args(bins, bins_origin, densities, config, luma), *_line_args(camera))
    return _kernel_rows(silhouette, points, shift, weights, evidence, shifted, n, m)


def _split_args(bins: npt.NDArray[np.int32], bins_origin: tuple[int, int], densities: ColourDensities,
                config: ForceConfig, luma: npt.NDArray[np.float32] | None) -> tuple:
    """``bins .. luma_contrast``: the split's arguments of the compiled force calls (:func:`.kernels.numba_impl.force_split`)."""
    return (bins, int(bins_origin[0]), int(bins_origin[1]), *densities.ratio_lookup_args(), int(config.search_samples),
            float(config.sample_step_px), float(config.min_evidence), float(config.min_weight),
            config.split_level != 'zero', *_luma_args(config, luma, bins))


def _line_args(camera: Camera) -> tuple:
    """``max_count, eps, rot, centre``: the undistortion criteria and the camera-to-world rotation and
    centre the compiled force calls make the lines with."""
    c2w = camera.camera2world
    return (int(UNDISTORT_CRITERIA[1]), float(UNDISTORT_CRITERIA[2]), np.ascontiguousarray(c2w[:3, :3]),
            np.ascontiguousarray(c2w[:3, 3]))


def _kernel_rows(silhouette: Silhouette, points: FloatArray, shift: FloatArray, weights: FloatArray,
                 evidence: FloatArray, shifted: FloatArray, n: FloatArray, m: FloatArray
                 ) -> tuple[ContourForces, Correspondences]:
    """A compiled force call's output as the forces and rows of ``silhouette``'s samples (at ``points``)."""
    fc = ContourForces(points=points, shifted=shifted, shift=shift, weights=weights, segments=silhouette.segments,
                       ref_points=silhouette.ref_points, evidence=evidence)
    # Kernel output (float64, weights in [min_weight, 1]) and the silhouette's arrays: no checks.
    return fc, Correspondences.unchecked(silhouette.segments, silhouette.ref_points, n, m, weights)
