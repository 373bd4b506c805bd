"""Triangulating a world point from its pixels in several calibrated cameras."""
from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .errors import CameraError
from .pinhole import Camera

__all__ = ['Triangulation', 'triangulate']

FloatArray = npt.NDArray[np.float64]


class Triangulation(NamedTuple):
    """A triangulated point.

    Attributes:
        point: shape (3,), the world point (m) minimising the reprojection error.
        reprojected: shape (N, 2), its (distorted) pixels in each view (px).
        errors: shape (N,), distance between given and reprojected pixel in each view (px).
    """

    point: FloatArray
    reprojected: FloatArray
    errors: FloatArray


def triangulate(cameras: Sequence[Camera], pixels: npt.ArrayLike) -> Triangulation:
    """World point seen at ``pixels[i]`` by ``cameras[i]``: linear (DLT) start, refined on pixel error.

    The DLT runs on undistorted normalised coordinates (rows ``x P3 - P1``, ``y P3 - P2`` of each view);
    Gauss-Newton then minimises the sum of squared distorted-pixel errors (scipy least_squares).

    Args:
        cameras: N >= 2 cameras.
        pixels: shape (N, 2), distorted pixel coordinates (px), one per camera.

    Returns:
        The point, its reprojections and per-view errors.

    Raises:
        CameraError: fewer than two views, or the views do not fix a point in front of the cameras.
    """
    from scipy.optimize import least_squares

    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(cameras) != px.shape[0] or px.shape[0] < 2:
        msg = f'triangulate: need one pixel per camera and at least 2 views, got {len(cameras)} cameras, {px.shape[0]} pixels'
        raise CameraError(msg)
    rows = []
    for cam, uv in zip(cameras, px):
        x, y = cam.undistort_pixels(uv[None])[0]
        proj = cam.world2camera[:3]
        rows.append(x * proj[2] - proj[0])
        rows.append(y * proj[2] - proj[1])
    _, _, vt = np.linalg.svd(np.asarray(rows))
    hom = vt[-1]
    if abs(hom[3]) < 1e-12:
        msg = f'triangulate: the rays of {[c.name for c in cameras]} are parallel (point at infinity)'
        raise CameraError(msg)
    start = hom[:3] / hom[3]

    def residual(point: FloatArray) -> FloatArray:
        return np.concatenate([cam.project(point[None])[0] - uv for cam, uv in zip(cameras, px)])

    if np.all(np.isfinite(residual(start))):
        start = least_squares(residual, start, method='lm').x
    reprojected = np.stack([cam.project(start[None])[0] for cam in cameras])
    if not np.all(np.isfinite(reprojected)):
        behind = [c.name for c, r in zip(cameras, reprojected) if not np.all(np.isfinite(r))]
        msg = f'triangulate: the point {start.tolist()} is behind camera(s) {behind}'
        raise CameraError(msg)
    return Triangulation(start, reprojected, np.linalg.norm(reprojected - px, axis=1))
