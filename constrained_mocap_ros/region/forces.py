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
from constrained_mocap_ros.kernels import compiled, numba_kernels
from .silhouette import Silhouette, _projection_args

__all__ = ['SPLIT_LEVELS', 'ContourForces', 'ForceConfig', 'contour_correspondences', 'contour_forces', 'contour_rows']

FloatArray = npt.NDArray[np.float64]

#: Undistortion criteria for the back-projection of shifted points. The camera module uses 100
#: iterations to 1e-14 for exact round trips (~1.0 ms per 300 points); 10 iterations agree with
#: it to ~1e-9 px on the shipped plumb_bob rigs at ~0.16 ms (measured), far below a pixel force.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 1e-9)
#: Where the force split puts the sub-pixel edge (``ForceConfig.split_level``).
SPLIT_LEVELS = ('mid', 'zero')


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
            crosses halfway between the two sides' levels ('mid') or where it crosses 0 ('zero').
    """

    search_samples: int = 6
    sample_step_px: float = 1.0
    min_evidence: float = 0.5
    min_weight: float = 0.1
    kernels: str = 'numpy'
    split_level: str = 'mid'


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
) -> ContourForces:
    """Compute the shift of every contour sample.

    Args:
        silhouette: silhouette at the current pose (same resolution as ``bins``).
        bins: shape (H, W), colour bin indices of the crop (:func:`~.densities.lab_bins`).
        bins_origin: ``(x, y)`` of ``bins[0, 0]`` in image pixels.
        densities: the camera's colour densities (must be :attr:`~ColourDensities.ready`).
        config: the force parameters.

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
            np.ascontiguousarray(silhouette.segments, np.int64), bins, int(bins_origin[0]), int(bins_origin[1]),
            *densities.ratio_lookup_args(), int(k), float(step), float(config.min_evidence), float(config.min_weight),
            config.split_level == 'mid')
        return ContourForces(points=q, shifted=shifted, shift=shift, weights=weights, segments=silhouette.segments,
                             ref_points=silhouette.ref_points, evidence=evidence)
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
    if inner.any() and config.split_level == 'mid':
        r, b = rows[inner], best[inner]
        # The two sides' levels: their samples' means without the pair at the split (the
        # blurred edge's mixed pixels), unless that leaves a side none.
        hi = np.where(b >= 2, b - 1, b)
        lo = np.where(2 * k - b >= 2, b + 1, b)
        level = 0.5 * (csum[r, hi] / hi + (csum[r, -1] - csum[r, lo]) / (2 * k - lo))
        lo, hi = s[r, b - 1] - level, s[r, b] - level
        ok = lo - hi > 1e-9
        delta = np.where(ok, 0.5 * (lo + hi) / np.where(ok, lo - hi, 1.0), 0.0)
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
) -> tuple[ContourForces, Correspondences]:
    """:func:`contour_forces` and :func:`contour_correspondences` of one camera.

    Compiled (``config.kernels``) and for a distortion model the kernels know (none, plumb_bob,
    rational_polynomial): one call of :func:`.kernels.numba_impl.force_lines` (the split, OpenCV's
    undistortion iteration with :data:`UNDISTORT_CRITERIA` and the lines; the same numbers as the
    two calls, without their per-call array handling). Otherwise the two functions.
    """
    args = _projection_args(camera) if compiled(config.kernels) else None
    if args is None or silhouette.points.shape[0] == 0:
        fc = contour_forces(silhouette, bins, bins_origin, densities, config)
        return fc, contour_correspondences(fc, camera, config.kernels)
    _, fx, fy, cx, cy, dist, model = args
    c2w = camera.camera2world
    shift, weights, evidence, shifted, n, m = numba_kernels().force_lines(
        np.ascontiguousarray(silhouette.points, np.float64), np.ascontiguousarray(silhouette.normals, np.float64),
        np.ascontiguousarray(silhouette.segments, np.int64), bins, int(bins_origin[0]), int(bins_origin[1]),
        *densities.ratio_lookup_args(), int(config.search_samples), float(config.sample_step_px),
        float(config.min_evidence), float(config.min_weight), config.split_level == 'mid',
        fx, fy, cx, cy, dist, model,
        int(UNDISTORT_CRITERIA[1]), float(UNDISTORT_CRITERIA[2]),
        np.ascontiguousarray(c2w[:3, :3]), np.ascontiguousarray(c2w[:3, 3]))
    fc = ContourForces(points=silhouette.points, shifted=shifted, shift=shift, weights=weights,
                       segments=silhouette.segments, ref_points=silhouette.ref_points, evidence=evidence)
    # Kernel output (float64, weights in [min_weight, 1]) and the silhouette's arrays: no checks.
    return fc, Correspondences.unchecked(silhouette.segments, silhouette.ref_points, n, m, weights)
