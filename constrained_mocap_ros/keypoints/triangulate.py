"""Multi-view triangulation of 2D keypoints (DLT) with outlier views rejected, and person selection.

A keypoint seen in ``V`` cameras is triangulated by the direct linear transform on undistorted
normalised coordinates (each view's two rows weighted by its confidence). Outlier views (a wrong
detection, a left/right swap in one camera, the wrong person) are rejected by consensus: every
pair of views proposes a point, and so do (``leave_one_out``) all the views together and the
views left after dropping views one at a time as Pose2Sim's triangulation does (at each step the
view whose removal leaves the smallest largest reprojection error, until the rest agree or three
are left); the proposal with the most agreeing views (ties: the smaller summed error) wins, and
the point is re-triangulated from those views. A view agrees with a point when its reprojection
error is within ``inlier_px`` or within ``inlier_m`` at the point's depth. A point needs
``min_views`` agreeing views (2 by default).

Why the larger subsets and the metric tolerance: a pair's point fits its own two views almost
exactly wherever a wrong detection lies along the other view's epipolar line, while three right
views, each some pixels off (BlazePose's surface landmarks seen from different sides), need not
all agree with any one pair's point, and in 1920 px tall images 15 px is only 3.6 cm at 4 m. On
Pose2Sim's Demo_SinglePerson (full-size BlazePose, 4 cameras) the pairs with 15 px took cam02's
detections on the torso for the left hip at frames 9-10 and its right foot for the left ankle at
frame 36 (paired with one other view, 240-630 mm from where the three other views put the joint);
the three views together agree within ``inlier_m``. Two wrong views of four (frame 64: cam02 and
cam03 on the wrong foot and on a hand for the right ankle) cannot be out-voted.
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
    'triangulate_variants',
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TriangulationConfig:
    """Options of the triangulation.

    Attributes:
        inlier_px: a view agrees with a point when its reprojection is within this (px).
        min_views: views a point needs (>= 2).
        min_confidence: detections below this confidence are not used.
        leave_one_out: also propose the point of all views and of the views left after dropping
            the worst one at a time (see the module docstring); False: view pairs only (the
            triangulation before 2026-12-23).
        inlier_m: a view also agrees when its reprojection error is within this distance at the
            point's depth (m; ``inlier_m * fx / depth`` px), so large images get the same 3D
            tolerance as small ones (15 px is 3.6 cm at 4 m in a 1920 px tall image with fx 1680,
            but 13 cm at 640x480); 0: ``inlier_px`` alone (the triangulation before 2026-12-23).
    """

    inlier_px: float = 15.0
    min_views: int = 2
    min_confidence: float = 0.2
    leave_one_out: bool = True
    inlier_m: float = 0.05

    def __post_init__(self) -> None:
        if not self.inlier_px > 0 or self.min_views < 2 or not 0 <= self.min_confidence <= 1 or not self.inlier_m >= 0:
            msg = (f'triangulation config: inlier_px > 0, min_views >= 2, min_confidence in [0, 1], inlier_m >= 0; '
                   f'got {self}')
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


def dlt_points(projections: FloatArray, xy: FloatArray, weights: FloatArray) -> FloatArray:
    """:func:`dlt_point` of many points at once: one batched SVD instead of one call per point.

    Args:
        projections: shape (V, 3, 4).
        xy: shape (N, V, 2), normalised image points (any value where the weight is 0).
        weights: shape (N, V), each view's weight per point; 0: the view is not used (its two
            zero rows leave the null space, hence the point, unchanged).

    Returns:
        shape (N, 3); NaN rows where the system is degenerate or the point lies at infinity.
    """
    w = np.asarray(weights, dtype=np.float64)
    out = np.full((w.shape[0], 3), np.nan)
    if not w.shape[0]:
        return out
    x = np.where(w[..., None] > 0, xy, 0.0)
    rows = np.concatenate([x[..., :1] * projections[None, :, 2] - projections[None, :, 0],
                           x[..., 1:] * projections[None, :, 2] - projections[None, :, 1]], axis=1)
    rows *= np.concatenate([w, w], axis=1)[..., None]
    try:
        _, _, vt = np.linalg.svd(rows, full_matrices=False)  # the same vt, without the full U
    except np.linalg.LinAlgError:  # one bad system: solve them one by one
        for i in range(w.shape[0]):
            use = w[i] > 0
            out[i] = dlt_point(projections[use], x[i, use], w[i, use])
        return out
    h = vt[:, -1]
    ok = np.abs(h[:, 3]) >= 1e-12
    out[ok] = h[ok, :3] / h[ok, 3:]
    return out


def _reprojection_px(cameras: Sequence, points: FloatArray, pixels: FloatArray,
                     config: TriangulationConfig | None = None) -> tuple[FloatArray, FloatArray]:
    """Distance (px) of each point's projection in every camera to that camera's detection.

    Args:
        cameras: the V cameras.
        points: shape (N, 3), world points (NaN rows: none).
        pixels: shape (V, N, 2), the detection each point is compared with in each camera.
        config: its ``inlier_px`` and ``inlier_m`` give the tolerances.

    Returns:
        ``(errors, tolerances)``, shape (N, V) each: errors inf for a point that is not finite,
        behind a camera or without a detection; a view agrees with a point when its error is below
        its tolerance, ``max(inlier_px, inlier_m * fx / depth)``.
    """
    cfg = config or TriangulationConfig()
    out = np.full((len(points), len(cameras)), np.inf)
    tol = np.full((len(points), len(cameras)), cfg.inlier_px)
    fin = np.isfinite(points).all(axis=1)
    if not fin.any():
        return out, tol
    for v, cam in enumerate(cameras):  # one projection per camera for all points
        d = np.linalg.norm(cam.project(points[fin]) - pixels[v, fin], axis=1)
        out[fin, v] = np.where(np.isfinite(d), d, np.inf)
        if cfg.inlier_m > 0:
            w2c = np.asarray(cam.world2camera)
            depth = points[fin] @ w2c[2, :3] + w2c[2, 3]
            with np.errstate(divide='ignore', invalid='ignore'):
                metric = np.where(depth > 0, cfg.inlier_m * float(cam.fx) / depth, 0.0)
            tol[fin, v] = np.maximum(cfg.inlier_px, metric)
    return out, tol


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

    def dlt(cands: Sequence[tuple[int, npt.NDArray[np.intp]]]) -> FloatArray:
        """The points (N, 3) of the proposals ``(keypoint, views)``, all in one batched DLT."""
        if not cands:  # no keypoint left to re-triangulate
            return np.zeros((0, 3))
        ks = np.fromiter((k for k, _ in cands), dtype=np.intp, count=len(cands))
        subs = [sub for _, sub in cands]
        rows = np.repeat(np.arange(len(cands)), [sub.size for sub in subs])
        views = np.concatenate(subs)
        weights = np.zeros((len(cands), n_views))
        weights[rows, views] = det[views, ks[rows], 2]
        return dlt_points(proj, xy[:, ks].transpose(1, 0, 2), weights)

    def reprojected(ks: list[int], xs: list[FloatArray]) -> tuple[FloatArray, FloatArray]:
        return _reprojection_px(cameras, np.reshape(xs, (-1, 3)), det[:, ks, :2], cfg)

    views_of = {k: np.flatnonzero(usable[:, k]) for k in range(n_kp)}
    best: dict[int, tuple[int, float]] = {}  # keypoint -> its best proposal's (agreeing views, -summed error)
    winners: dict[int, npt.NDArray[np.bool_]] = {}  # keypoint -> its best proposal's agreeing views (of views_of)

    def propose(cand: list[tuple[int, npt.NDArray[np.intp]]]) -> tuple[FloatArray, FloatArray]:
        """Score the proposals (keypoint, views) into ``best``; their errors and tolerances (N, V)."""
        ks = [k for k, _ in cand]
        err_all, tol_all = reprojected(ks, dlt(cand))
        # Scored for all proposals at once; each keypoint keeps its first best (ties: the earlier one).
        agree_all = (err_all < tol_all) & usable[:, ks].T
        counts = agree_all.sum(axis=1).tolist()
        sums = np.where(agree_all, err_all, 0.0).sum(axis=1).tolist()
        for i, k in enumerate(ks):
            score = (counts[i], -sums[i])
            if k not in best or score > best[k]:
                best[k] = score
                winners[k] = agree_all[i, views_of[k]]
        return err_all, tol_all

    # 1. Every pair of views proposes a point; the proposal most views agree with wins.
    cand = [(k, np.array(pair)) for k in range(n_kp) if views_of[k].size >= cfg.min_views
            for pair in combinations(views_of[k], 2)]
    if not cand:
        return Triangulation(points, inliers, errors, tuple(c.name for c in cameras))
    propose(cand)
    if cfg.leave_one_out:
        _leave_one_out(views_of, propose)
    # 2. Re-triangulated from the agreeing views; 3. once more if the agreeing views changed.
    chosen = {k: views_of[k][winners[k]] for k, score in best.items() if score[0] >= cfg.min_views}
    ks = list(chosen)
    xs = list(dlt([(k, chosen[k]) for k in ks]))
    err_all, tol_all = reprojected(ks, xs) if ks else (np.zeros((0, n_views)), np.zeros((0, n_views)))
    final: dict[int, tuple[FloatArray, FloatArray]] = {}
    redo: list[int] = []
    for j, k in enumerate(ks):
        err = err_all[j, views_of[k]]
        agree = err < tol_all[j, views_of[k]]
        if int(agree.sum()) < cfg.min_views:
            continue
        if np.array_equal(views_of[k][agree], chosen[k]):
            final[k] = (xs[j], err)
        else:
            chosen[k] = views_of[k][agree]
            redo.append(k)
    if redo:
        xs = list(dlt([(k, chosen[k]) for k in redo]))
        err_all, _ = reprojected(redo, xs)
        for j, k in enumerate(redo):
            final[k] = (xs[j], err_all[j, views_of[k]])
    for k, (x, err) in final.items():
        points[k] = x
        inliers[k, chosen[k]] = True
        errors[k, views_of[k]] = err
    return Triangulation(points, inliers, errors, tuple(c.name for c in cameras))


def triangulate_variants(cameras: Sequence, variants: Sequence[npt.ArrayLike],
                         config: TriangulationConfig | None = None) -> list[Triangulation]:
    """:func:`triangulate_keypoints` of several detection arrays of the same cameras, in one call.

    Every keypoint is triangulated on its own, so the variants (each (V, K, 3)) are stacked along
    the keypoint axis and the result is split after: the same triangulations as one call per
    variant, with one batched DLT and one projection per camera and stage for all of them (the
    mirror search of :mod:`.autoinit` tries one variant per camera).
    """
    arrays = [np.asarray(v, dtype=np.float64) for v in variants]
    if not arrays:
        return []
    n_kp = arrays[0].shape[1] if arrays[0].ndim == 3 else 0
    for a in arrays:
        if a.shape != arrays[0].shape:
            msg = f'detection variants: all must have one shape, got {arrays[0].shape} and {a.shape}'
            raise KeypointError(msg)
    joined = triangulate_keypoints(cameras, np.concatenate(arrays, axis=1), config)
    return [Triangulation(joined.points[i * n_kp:(i + 1) * n_kp], joined.inliers[i * n_kp:(i + 1) * n_kp],
                          joined.errors_px[i * n_kp:(i + 1) * n_kp], joined.cameras) for i in range(len(arrays))]


def _leave_one_out(views_of: Mapping[int, npt.NDArray[np.intp]], propose) -> None:
    """Proposals of all views and of the views left after dropping the worst one at a time.

    Every keypoint with three or more views proposes its all-view point; while a keypoint's
    current views do not all agree with its point and more than three are left, every subset
    without one of them proposes its point and the one with the smallest largest error (px, over
    its own views) is kept. All keypoints of a step are proposed together (``propose``: errors and
    tolerances per proposal and view).
    """
    current = {k: v for k, v in views_of.items() if v.size >= 3}
    if not current:
        return
    keys = list(current)
    err_all, tol_all = propose([(k, current[k]) for k in keys])
    todo = [k for i, k in enumerate(keys) if current[k].size > 3
            and not (err_all[i, current[k]] < tol_all[i, current[k]]).all()]
    while todo:
        # Every subset of a keypoint's current views without one of them (row i: without view i).
        cand = [(k, sub) for k in todo for sub in _without_one(current[k])]
        err_all, tol_all = propose(cand)
        own = np.zeros(err_all.shape, dtype=bool)  # each proposal's own views
        rows = np.repeat(np.arange(len(cand)), [sub.size for _, sub in cand])
        own[rows, np.concatenate([sub for _, sub in cand])] = True
        worst = np.where(own, err_all, -np.inf).max(axis=1)
        agreed = np.where(own, err_all < tol_all, True).all(axis=1)
        nxt = []
        start = 0
        for k in todo:
            n = current[k].size
            pick = start + int(np.argmin(worst[start:start + n]))
            current[k] = cand[pick][1]
            if current[k].size > 3 and not agreed[pick]:
                nxt.append(k)
            start += n
        todo = nxt


def _without_one(views: npt.NDArray[np.intp]) -> npt.NDArray[np.intp]:
    """shape (n, n - 1): row i is ``views`` (n,) without its i-th entry."""
    n = views.size
    return np.broadcast_to(views, (n, n))[~np.eye(n, dtype=bool)].reshape(n, n - 1)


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
