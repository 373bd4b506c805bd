"""Triangulation of one point seen by several calibrated cameras (midpoint of the viewing rays)."""
from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .errors import CameraError
from .pinhole import Camera

__all__ = ['TriangulatedPoint', 'triangulate_point']

#: Smallest eigenvalue of the normal matrix below which the rays are taken as parallel (1/m^2).
PARALLEL_RAYS_TOL = 1e-9


class TriangulatedPoint(NamedTuple):
    """Result of :func:`triangulate_point`.

    Attributes:
        point: shape (3,), world point (m).
        reprojection_px: camera name -> distance between the given pixel and the point's
            projection (px).
        ray_distance_m: camera name -> distance of the point from that camera's viewing ray (m).
    """

    point: npt.NDArray[np.float64]
    reprojection_px: dict[str, float]
    ray_distance_m: dict[str, float]


def triangulate_point(cameras: Mapping[str, Camera], pixels: Mapping[str, npt.ArrayLike]) -> TriangulatedPoint:
    """The world point closest (least squares) to the viewing rays of one pixel per camera.

    Minimises ``sum_c |(I - d_c d_c^T)(X - o_c)|^2`` over ``X`` (``o_c`` camera centre, ``d_c``
    the unit ray of the undistorted pixel), a linear 3x3 solve.

    Args:
        cameras: camera name -> camera.
        pixels: camera name -> ``(u, v)`` (px, distorted, OpenCV convention), at least two.

    Returns:
        The point with per-view reprojection errors.

    Raises:
        CameraError: fewer than two views, an unknown camera, or (nearly) parallel rays.
    """
    if len(pixels) < 2:
        msg = f'triangulation needs a pixel in at least two cameras, got {sorted(pixels)}'
        raise CameraError(msg)
    unknown = sorted(set(pixels) - set(cameras))
    if unknown:
        msg = f'triangulation: no camera {unknown} (cameras: {sorted(cameras)})'
        raise CameraError(msg)
    normal = np.zeros((3, 3))
    rhs = np.zeros(3)
    rays = {}
    for name, px in pixels.items():
        origin, direction = cameras[name].pixel_rays(np.asarray(px, dtype=np.float64).reshape(1, 2))
        proj = np.eye(3) - np.outer(direction[0], direction[0])
        normal += proj
        rhs += proj @ origin[0]
        rays[name] = (origin[0], direction[0])
    if np.linalg.eigvalsh(normal)[0] < PARALLEL_RAYS_TOL:
        msg = f'triangulation: the rays of {sorted(pixels)} are parallel'
        raise CameraError(msg)
    point = np.linalg.solve(normal, rhs)
    reproj = {}
    dist = {}
    for name, px in pixels.items():
        uv = cameras[name].project(point.reshape(1, 3))[0]
        reproj[name] = float(np.linalg.norm(uv - np.asarray(px, dtype=np.float64)))
        origin, direction = rays[name]
        dist[name] = float(np.linalg.norm(np.cross(point - origin, direction)))
    return TriangulatedPoint(point, reproj, dist)
