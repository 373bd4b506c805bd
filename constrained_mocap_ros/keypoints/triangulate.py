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


def _reprojection_px(cameras: Sequence, points: FloatArray, pixels: FloatArray) -> FloatArray:
    """Distance (px) of each point's projection in every camera to that camera's detection.

    Args:
        cameras: the V cameras.
        points: shape (N, 3), world points (NaN rows: none).
        pixels: shape (V, N, 2), the detection each point is compared with in each camera.

    Returns:
        shape (N, V); inf for a point that is not finite, behind a camera or without a detection.
    """
    out = np.full((len(points), len(cameras)), np.inf)
    fin = np.isfinite(points).all(axis=1)
    if not fin.any():
        return out
    for v, cam in enumerate(cameras):  # one projection per camera for all points
        d = np.linalg.norm(cam.project(points[fin]) - pixels[v, fin], axis=1)
        out[fin, v] = np.where(np.isfinite(d), d, np.inf)
    return out


def triangulate_keypoints(
    cameras: Sequence,
    detections: npt.ArrayLike,
    config: TriangulationConfig | None = None,
) -> Triangulation:
    """Triangulate one person's keypoints seen by several cameras.

    Every keypoint's pair proposals, then its consensus points, are projected into the cameras
    together (one projection per camera and stage, not per point and view).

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

    def dlt(k: int, sub: npt.NDArray[np.intp]) -> FloatArray:
        return dlt_point(proj[sub], xy[sub, k], det[sub, k, 2])

    def reprojected(ks: list[int], xs: list[FloatArray]) -> FloatArray:
        return _reprojection_px(cameras, np.reshape(xs, (-1, 3)), det[:, ks, :2])

    views_of = {k: np.flatnonzero(usable[:, k]) for k in range(n_kp)}
    # 1. Every pair of views proposes a point; the proposal most views agree with wins.
    cand = [(k, np.array(pair)) for k in range(n_kp) if views_of[k].size >= cfg.min_views
            for pair in combinations(views_of[k], 2)]
    if not cand:
        return Triangulation(points, inliers, errors, tuple(c.name for c in cameras))
    err_all = reprojected([k for k, _ in cand], [dlt(k, sub) for k, sub in cand])
    best: dict[int, tuple[tuple[int, float], npt.NDArray[np.bool_]]] = {}
    for i, (k, _) in enumerate(cand):
        err = err_all[i, views_of[k]]
        agree = err < cfg.inlier_px
        score = (int(agree.sum()), -float(np.sum(err[agree])))
        if k not in best or score > best[k][0]:
            best[k] = (score, agree)
    # 2. Re-triangulated from the agreeing views; 3. once more if the agreeing views changed.
    chosen = {k: views_of[k][agree] for k, (score, agree) in best.items() if score[0] >= cfg.min_views}
    ks = list(chosen)
    xs = [dlt(k, chosen[k]) for k in ks]
    err_all = reprojected(ks, xs) if ks else np.zeros((0, n_views))
    final: dict[int, tuple[FloatArray, FloatArray]] = {}
    redo: list[int] = []
    for j, k in enumerate(ks):
        err = err_all[j, views_of[k]]
        agree = err < cfg.inlier_px
        if int(agree.sum()) < cfg.min_views:
            continue
        if np.array_equal(views_of[k][agree], chosen[k]):
            final[k] = (xs[j], err)
        else:
            chosen[k] = views_of[k][agree]
            redo.append(k)
    if redo:
        xs = [dlt(k, chosen[k]) for k in redo]
        err_all = reprojected(redo, xs)
        for j, k in enumerate(redo):
            final[k] = (xs[j], err_all[j, views_of[k]])
    for k, (x, err) in final.items():
        points[k] = x
        inliers[k, chosen[k]] = True
        errors[k, views_of[k]] = err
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
