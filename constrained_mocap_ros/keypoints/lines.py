"""Detected 2D keypoints as point-line correspondences of the solver (DESIGN.md sec. 7).

A keypoint ``u`` seen by camera ``c`` with confidence ``w`` back-projects to the Plücker line
``(n, m)`` of its viewing ray (:meth:`~constrained_mocap_ros.camera.Camera.plucker_lines`, with the
camera's undistortion); the model point the keypoint map names gets the point-line row of paper
eq. 5-7 with weight ``w`` (``keypoints=`` of :meth:`~constrained_mocap_ros.solver.PoseSolver.step`).
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.solver import Correspondences

from .mapping import KeypointMap

__all__ = ['keypoint_correspondences', 'tracked_person']

FloatArray = npt.NDArray[np.float64]


def keypoint_correspondences(cameras: Sequence, detections: Mapping[str, npt.ArrayLike], keypoint_map: KeypointMap,
                             *, min_confidence: float = 0.2) -> Correspondences:
    """Point-line correspondences of one person's keypoints in several cameras.

    Args:
        cameras: the cameras.
        detections: camera name -> (K, 3) ``(u px, v px, confidence)`` in the map's set order
            (NaN u, v: not found); cameras left out contribute nothing.
        keypoint_map: the model points of the set.
        min_confidence: detections below this confidence are left out.

    Returns:
        One correspondence per usable detection of a mapped keypoint; weights = confidences.
    """
    parts = []
    for cam in cameras:
        det = detections.get(cam.name)
        if det is None:
            continue
        kp = np.asarray(det, dtype=np.float64)[keypoint_map.indices]
        ok = np.isfinite(kp).all(axis=1) & (kp[:, 2] >= min_confidence)
        if not ok.any():
            continue
        n, m = cam.plucker_lines(kp[ok, :2])
        parts.append(Correspondences(keypoint_map.segments[ok], keypoint_map.points[ok], n, m, kp[ok, 2]))
    return Correspondences.concatenate(parts)


def tracked_person(model, pose, cameras: Sequence, people: Mapping[str, npt.ArrayLike], keypoint_map: KeypointMap,
                   *, max_median_px: float = 80.0) -> dict[str, FloatArray]:
    """Per camera, the detected person that is the tracked one, left/right as the model has it.

    The model's mapped points at ``pose`` are projected into each camera; of the camera's people
    (P, K, 3), as given and left/right mirrored, the one whose median distance to those
    projections is smallest is kept if it is below ``max_median_px`` (else the camera gives none).

    Returns:
        camera name -> (K, 3) detections.
    """
    perm = keypoint_map.keypoint_set.swap_permutation()
    world = keypoint_map.world_points(model, pose)
    out: dict[str, FloatArray] = {}
    for cam in cameras:
        cand = np.asarray(people.get(cam.name, np.zeros((0, len(perm), 3))), dtype=np.float64)
        if cand.shape[0] == 0:
            continue
        proj = cam.project(world)
        best, best_d = None, np.inf
        for person in cand:
            for version in (person, person[perm]):
                det = version[keypoint_map.indices]
                ok = np.isfinite(det[:, :2]).all(axis=1) & np.isfinite(proj).all(axis=1) & (det[:, 2] > 0)
                if np.count_nonzero(ok) < 3:
                    continue
                d = float(np.median(np.linalg.norm(det[ok, :2] - proj[ok], axis=1)))
                if d < best_d:
                    best, best_d = version, d
        if best is not None and best_d <= max_median_px:
            out[cam.name] = best
    return out
