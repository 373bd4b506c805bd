"""Least-squares intersection of point-line rows: one world point per model point seen by 2+ cameras.

Used by the tracker's keypoint start (region.tracker), which fits the model to these points.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .data import Correspondences

__all__ = ['RAY_MIN_ANGLE_EIG', 'RAY_OUTLIER_M', 'ray_intersections']

FloatArray = npt.NDArray[np.float64]

#: Ray intersection of the keypoint start: a ray farther than this from its point is an outlier
#: (m), and rays whose spread of directions leaves the smallest eigenvalue of the intersection's
#: normal matrix below this (per unit weight; sin^2 of the angle between two rays) are parallel.
RAY_OUTLIER_M = 0.1
RAY_MIN_ANGLE_EIG = 0.01


def ray_intersections(rows: Correspondences,
                      outlier_m: float = RAY_OUTLIER_M) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """The least-squares intersection of each model point's rays (point-line rows of 2+ cameras).

    Rows of the same model point (segment and point) are intersected (weighted by their weights);
    the rays farther than ``outlier_m`` from the intersection are dropped and the rest intersected
    again, until all are within. Points with fewer than two rays left, or rays (nearly) parallel,
    are left out.

    Returns:
        ``(segments, points, world)``: per intersected model point its segment, its point (model
        coordinates) and the intersection (world, m).
    """
    keys = np.concatenate([rows.segments[:, None].astype(np.float64), rows.points], axis=1)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    norm = np.linalg.norm(rows.lines_n, axis=1, keepdims=True)
    n, m = rows.lines_n / norm, rows.lines_m / norm
    nm = np.cross(n, m)
    proj = np.eye(3)[None] - n[:, :, None] * n[:, None, :]
    segs, pts, world = [], [], []
    for g in range(int(group.max()) + 1 if group.size else 0):
        use = np.flatnonzero((group == g) & (rows.weights > 0))
        while use.size >= 2:
            w = rows.weights[use]
            a = np.einsum('i,ijk->jk', w, proj[use])
            if np.linalg.eigvalsh(a)[0] < RAY_MIN_ANGLE_EIG * w.sum():
                break
            p = np.linalg.solve(a, w @ nm[use])
            keep = np.linalg.norm(np.cross(p, n[use]) - m[use], axis=1) <= outlier_m
            if keep.all():
                segs.append(int(rows.segments[use[0]]))
                pts.append(rows.points[use[0]])
                world.append(p)
                break
            use = use[keep]
    if not segs:
        return np.zeros(0, np.intp), np.zeros((0, 3)), np.zeros((0, 3))
    return np.array(segs, dtype=np.intp), np.array(pts), np.array(world)
