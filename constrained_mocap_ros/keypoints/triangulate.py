"""Multi-view triangulation of 2D keypoints (DLT) with outlier views rejected, and person selection.

A keypoint seen in ``V`` cameras is triangulated by the direct linear transform on undistorted
normalised coordinates (each view's two rows weighted by its confidence). Outlier views (a wrong
detection, a left/right swap in one camera, the wrong person) are rejected by consensus: every
pair of views proposes a point, the proposal with the most views reprojecting within
``inlier_px`` (ties: the smaller summed error) wins, and the point is re-triangulated from those
views. A point needs ``min_views`` agreeing views (2 by default).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from .errors import KeypointError

__all__ = [
    'Triangulation',
    'TriangulationConfig',
    'capture_centre',
    'dlt_point',
    'select_people',
    'triangulate_keypoints',
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TriangulationConfig:
    """Options of the triangulation.

    Attributes:
        inlier_px: a view agrees with a point when its reprojection is within this (px).
        min_views: views a point needs (>= 2).
        min_confidence: detections below this confidence are not used.
    """

    inlier_px: float = 15.0
    min_views: int = 2
    min_confidence: float = 0.2

    def __post_init__(self) -> None:
        if not self.inlier_px > 0 or self.min_views < 2 or not 0 <= self.min_confidence <= 1:
            msg = f'triangulation config: inlier_px > 0, min_views >= 2, min_confidence in [0, 1]; got {self}'
            raise KeypointError(msg)


@dataclass(frozen=True)
class Triangulation:
    """Triangulated keypoints of one frame set.

    Attributes:
        points: shape (K, 3), world points (m); NaN where fewer than ``min_views`` views agree.
        inliers: shape (K, V), the views each point was triangulated from.
        errors_px: shape (K, V), reprojection error of every view's detection (px), NaN where the
            view has none.
        cameras: the V camera names, column order of ``inliers`` and ``errors_px``.
    """

    points: FloatArray
    inliers: npt.NDArray[np.bool_]
    errors_px: FloatArray
    cameras: tuple[str, ...]

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """shape (K,): the keypoints that were triangulated."""
        return np.isfinite(self.points).all(axis=1)

    def mean_error_px(self) -> float:
        """Mean reprojection error over the inlier views of the valid points (px)."""
        e = self.errors_px[self.inliers]
        return float(np.mean(e)) if e.size else float('nan')


def _projections(cameras: Sequence) -> FloatArray:
    """Normalised projection matrices ``[R | t]`` (world -> optical), shape (V, 3, 4)."""
    return np.stack([np.asarray(c.world2camera)[:3, :4] for c in cameras])


def dlt_point(projections: FloatArray, xy: FloatArray, weights: FloatArray | None = None) -> FloatArray:
    """The DLT point of normalised image points ``xy`` (V, 2) under ``projections`` (V, 3, 4).

    Returns:
        shape (3,), the world point (m); NaN if the system is degenerate or the point lies at infinity.
    """
    w = np.ones(xy.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    rows = np.concatenate([xy[:, :1] * projections[:, 2] - projections[:, 0],
                           xy[:, 1:] * projections[:, 2] - projections[:, 1]]) * np.concatenate([w, w])[:, None]
    try:
        _, _, vt = np.linalg.svd(rows)
    except np.linalg.LinAlgError:
        return np.full(3, np.nan)
    h = vt[-1]
    if abs(h[3]) < 1e-12:
        return np.full(3, np.nan)
    return h[:3] / h[3]


def _reprojection_px(cameras: Sequence, point: FloatArray, pixels: FloatArray) -> FloatArray:
    """Distance (px) of each view's detection to the point's projection, shape (V,); inf behind a camera."""
    out = np.full(len(cameras), np.inf)
    if not np.isfinite(point).all():
        return out
    for v, cam in enumerate(cameras):
        px = cam.project(point[None])[0]
        if np.isfinite(px).all():
            out[v] = float(np.linalg.norm(px - pixels[v]))
    return out


def _dlt_points(projections: FloatArray, xy: FloatArray, weights: FloatArray, subsets: npt.NDArray[np.intp]) -> FloatArray:
    """:func:`dlt_point` of every view subset at once: ``subsets`` (S, n) view indices -> points (S, 3)."""
    p = projections[subsets]  # (S, n, 3, 4)
    pts = xy[subsets]  # (S, n, 2)
    w = weights[subsets]  # (S, n)
    rows = np.concatenate([pts[:, :, :1] * p[:, :, 2] - p[:, :, 0], pts[:, :, 1:] * p[:, :, 2] - p[:, :, 1]], axis=1)
    rows = rows * np.concatenate([w, w], axis=1)[:, :, None]
    try:
        _, _, vt = np.linalg.svd(rows)
    except np.linalg.LinAlgError:  # one degenerate subset: each on its own
        return np.stack([dlt_point(projections[sub], xy[sub], weights[sub]) for sub in subsets])
    h = vt[:, -1]
    out = np.full((len(subsets), 3), np.nan)
    ok = np.abs(h[:, 3]) >= 1e-12
    out[ok] = h[ok, :3] / h[ok, 3:]
    return out


def _reprojection_many_px(cameras: Sequence, points: FloatArray, pixels: FloatArray) -> FloatArray:
    """:func:`_reprojection_px` of many points at once: shape (N, V); one projection call per camera."""
    out = np.full((points.shape[0], len(cameras)), np.inf)
    fin = np.isfinite(points).all(axis=1)
    if not fin.any():
        return out
    for v, cam in enumerate(cameras):
        px = cam.project(points[fin])
        d = np.linalg.norm(px - pixels[v], axis=1)
        d[~np.isfinite(px).all(axis=1)] = np.inf
        out[fin, v] = d
    return out


def triangulate_keypoints(
    cameras: Sequence,
    detections: npt.ArrayLike,
    config: TriangulationConfig | None = None,
) -> Triangulation:
    """Triangulate one person's keypoints seen by several cameras.

    Args:
        cameras: the V cameras.
        detections: shape (V, K, 3), ``(u px, v px, confidence)`` per camera (NaN u, v: not seen).
        config: options.

    Returns:
        The points with their inlier views and per-view reprojection errors.
    """
    cfg = config or TriangulationConfig()
    det = np.asarray(detections, dtype=np.float64)
    n_views, n_kp = det.shape[0], det.shape[1]
    if det.shape != (len(cameras), n_kp, 3):
        msg = f'detections: expected shape ({len(cameras)}, K, 3), got {det.shape}'
        raise KeypointError(msg)
    proj = _projections(cameras)
    usable = np.isfinite(det[:, :, :2]).all(axis=2) & (det[:, :, 2] >= cfg.min_confidence)
    xy = np.full((n_views, n_kp, 2), np.nan)
    for v, cam in enumerate(cameras):
        ok = usable[v]
        if ok.any():
            xy[v, ok] = cam.undistort_pixels(det[v, ok, :2])
    points = np.full((n_kp, 3), np.nan)
    inliers = np.zeros((n_kp, n_views), dtype=bool)
    errors = np.full((n_kp, n_views), np.nan)
    for k in range(n_kp):
        views = np.flatnonzero(usable[:, k])
        if views.size < cfg.min_views:
            continue
        best = None
        # Every view pair's DLT point and its reprojection into every view, batched (the same
        # numbers as one pair at a time, without a projection call per pair and view).
        pairs = np.array(list(combinations(views, 2)), dtype=np.intp)
        seen = [cameras[v] for v in views]
        pair_errors = _reprojection_many_px(seen, _dlt_points(proj, xy[:, k], det[:, k, 2], pairs), det[views, k, :2])
        for err in pair_errors:
            agree = err < cfg.inlier_px
            score = (int(agree.sum()), -float(np.sum(err[agree])))
            if best is None or score > best[0]:
                best = (score, agree)
        if best is None or best[0][0] < cfg.min_views:
            continue
        chosen = views[best[1]]
        x = dlt_point(proj[chosen], xy[chosen, k], det[chosen, k, 2])
        err = _reprojection_px([cameras[v] for v in views], x, det[views, k, :2])
        agree = err < cfg.inlier_px
        if int(agree.sum()) < cfg.min_views:
            continue
        if not np.array_equal(views[agree], chosen):
            chosen = views[agree]
            x = dlt_point(proj[chosen], xy[chosen, k], det[chosen, k, 2])
            err = _reprojection_px([cameras[v] for v in views], x, det[views, k, :2])
        points[k] = x
        inliers[k, chosen] = True
        errors[k, views] = err
    return Triangulation(points, inliers, errors, tuple(c.name for c in cameras))


def capture_centre(cameras: Sequence) -> FloatArray:
    """The point nearest every camera's optical axis (least squares), shape (3,) (m): the capture volume's centre."""
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for cam in cameras:
        d = np.asarray(cam.optical_axis)
        p = np.eye(3) - np.outer(d, d)
        a += p
        b += p @ np.asarray(cam.center)
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return np.mean([c.center for c in cameras], axis=0)


def _ray_distance(cam, pixels: FloatArray, point: FloatArray) -> float:
    """Median distance (m) from ``point`` to the viewing rays of the finite ``pixels`` (N, 2)."""
    ok = np.isfinite(pixels).all(axis=1)
    if not ok.any():
        return float('inf')
    n, m = cam.plucker_lines(pixels[ok])
    return float(np.median(np.linalg.norm(np.cross(point, n) - m, axis=1)))


def select_people(
    cameras: Sequence,
    people: Mapping[str, FloatArray],
    target: npt.ArrayLike,
    n_keypoints: int,
) -> FloatArray:
    """Per camera, the detected person whose keypoint rays pass nearest ``target`` (m, world).

    Args:
        cameras: the V cameras.
        people: camera name -> (P, K, 3) detections.
        target: the point the wanted person is near (the capture centre, or a given point).
        n_keypoints: K.

    Returns:
        shape (V, K, 3): the chosen person per camera (all NaN where the camera saw nobody).
    """
    point = np.asarray(target, dtype=np.float64)
    out = np.full((len(cameras), n_keypoints, 3), np.nan)
    out[:, :, 2] = 0.0
    for v, cam in enumerate(cameras):
        cand = np.asarray(people.get(cam.name, np.zeros((0, n_keypoints, 3))), dtype=np.float64)
        if cand.shape[0] == 0:
            continue
        dist = [_ray_distance(cam, p[:, :2], point) for p in cand]
        out[v] = cand[int(np.argmin(dist))]
    return out
