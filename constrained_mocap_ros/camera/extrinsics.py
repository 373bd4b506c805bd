"""Extrinsic calibration of a rig: camera poses from a board (or known points) seen by several cameras.

Observations are pixels of *object points* that are fixed in one *snapshot* frame: a checkerboard at one
moment (its corners in the board frame, :meth:`Board.object_points`) or a set of surveyed points (the
world itself). The solution:

1. ``cv2.solvePnP`` of every observation gives ``snapshot2camera`` for each (camera, snapshot) pair;
2. a breadth-first walk over the camera-snapshot graph chains these into a first ``camera2world`` per camera
   and ``snapshot2world`` per snapshot (the anchor snapshot is the world);
3. bundle adjustment (``scipy.optimize.least_squares``, sparse finite-difference Jacobian) refines every
   camera pose and every free snapshot pose together on the distorted-pixel reprojection error.

Intrinsics stay fixed (calibrate them first with ``calib intrinsics``).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from .board import pose_from_rodrigues
from .errors import CameraError
from .rig import Rig

__all__ = ['ExtrinsicsResult', 'Observation', 'calibrate_extrinsics', 'board_world_z_towards_cameras']

FloatArray = npt.NDArray[np.float64]

#: Fewest points per observation for solvePnP (4 is the minimum; 6 avoids the planar ambiguity better).
MIN_POINTS = 4

#: least_squares settings: Huber loss scale (px) so that a few bad corners do not pull the solution,
#: and stopping tolerances.
HUBER_SCALE_PX = 2.0
BA_TOLERANCE = 1e-10
BA_MAX_EVALUATIONS = 200


class Observation(NamedTuple):
    """Pixels of object points in one camera.

    Attributes:
        camera: camera name.
        snapshot: index of the frame the object points are fixed in (board at one moment; 0 for surveyed points).
        object_points: shape (N, 3), points in the snapshot frame (m).
        pixels: shape (N, 2), their distorted pixels (px).
        source: image or file the observation came from (for messages).
    """

    camera: str
    snapshot: int
    object_points: FloatArray
    pixels: FloatArray
    source: str = ''


@dataclass(frozen=True)
class ExtrinsicsResult:
    """Result of :func:`calibrate_extrinsics`.

    Attributes:
        rig: the rig with the new ``camera2world``.
        snapshot2world: snapshot index -> shape (4, 4) pose (m).
        rms_px: RMS reprojection error over all points (px).
        camera_rms_px: camera name -> RMS reprojection error of its observations (px).
        initial_rms_px: RMS before bundle adjustment (px).
    """

    rig: Rig
    snapshot2world: dict[int, FloatArray]
    rms_px: float
    camera_rms_px: dict[str, float]
    initial_rms_px: float

    def report(self) -> str:
        """Human-readable summary."""
        lines = [f'extrinsics: {len(self.rig)} camera(s), {len(self.snapshot2world)} snapshot(s), reprojection RMS '
                 f'{self.initial_rms_px:.3f} px before / {self.rms_px:.3f} px after bundle adjustment']
        for cam in self.rig.cameras:
            if cam.name in self.camera_rms_px:
                lines.append(f'  {cam.name}: RMS {self.camera_rms_px[cam.name]:.3f} px, centre '
                             f'{np.round(cam.center, 4).tolist()} m, looking along {np.round(cam.optical_axis, 3).tolist()}')
        return '\n'.join(lines)


def _block(x: FloatArray, index: int) -> FloatArray:
    """Pose number ``index`` of the bundle-adjustment vector (6 numbers each: Rodrigues, translation)."""
    return pose_from_rodrigues(x[6 * index:6 * index + 3], x[6 * index + 3:6 * index + 6])


def _vec(pose: FloatArray) -> FloatArray:
    return np.concatenate([cv2.Rodrigues(pose[:3, :3])[0].reshape(3), pose[:3, 3]])


def _solve_pnp(cam, obs: Observation) -> FloatArray:  # noqa: ANN001 - Camera
    obj, px = obs.object_points.astype(np.float64), obs.pixels.astype(np.float64)
    # undistort to normalised coordinates first so that every distortion model (fisheye too) works
    xy = cam.undistort_pixels(px)
    ok, rvec, tvec = cv2.solvePnP(obj, xy.reshape(-1, 1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        msg = f'extrinsics: solvePnP failed for camera {obs.camera!r} ({obs.source or f"snapshot {obs.snapshot}"})'
        raise CameraError(msg)
    return pose_from_rodrigues(rvec, tvec)


def calibrate_extrinsics(
    rig: Rig,
    observations: Sequence[Observation],
    *,
    anchor: int = 0,
    fixed_snapshots: Sequence[int] = (),
) -> ExtrinsicsResult:
    """Camera poses of a rig from observations of object points (see the module docstring).

    Args:
        rig: the rig; intrinsics are used as they are, extrinsics are replaced.
        observations: pixels of snapshot points per camera.
        anchor: snapshot whose frame is the world (its pose is the identity and stays fixed).
        fixed_snapshots: further snapshots whose pose is known to be the identity (surveyed world points).

    Returns:
        The rig with new extrinsics, snapshot poses and errors.

    Raises:
        CameraError: an observation of an unknown camera or with too few points, a camera no observation
            reaches from the anchor, or no observation of the anchor.
    """
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    for obs in observations:
        rig.camera(obs.camera)
        if len(obs.pixels) < MIN_POINTS or len(obs.pixels) != len(obs.object_points):
            msg = (f'extrinsics: camera {obs.camera!r} ({obs.source or f"snapshot {obs.snapshot}"}): need at least '
                   f'{MIN_POINTS} points with pixels, got {len(obs.pixels)} pixels for {len(obs.object_points)} points')
            raise CameraError(msg)
    fixed = {anchor, *fixed_snapshots}
    if not any(o.snapshot == anchor for o in observations):
        msg = f'extrinsics: no camera sees the anchor snapshot {anchor}'
        raise CameraError(msg)
    seen = {o.camera for o in observations}
    missing = [n for n in rig.names if n not in seen]
    if missing:
        msg = f'extrinsics: camera(s) {missing} have no observation (the board/points were not found in their images)'
        raise CameraError(msg)

    pnp = {(o.camera, o.snapshot): _solve_pnp(rig.camera(o.camera), o) for o in observations}
    camera2world: dict[str, FloatArray] = {}
    snapshot2world: dict[int, FloatArray] = {s: np.eye(4) for s in fixed}
    queue = deque(('s', s) for s in fixed)
    while queue:
        kind, key = queue.popleft()
        for (cam, snap), snap2cam in pnp.items():
            if kind == 's' and snap == key and cam not in camera2world:
                camera2world[cam] = snapshot2world[snap] @ np.linalg.inv(snap2cam)
                queue.append(('c', cam))
            elif kind == 'c' and cam == key and snap not in snapshot2world:
                snapshot2world[snap] = camera2world[cam] @ snap2cam
                queue.append(('s', snap))
    unreached = [n for n in rig.names if n not in camera2world]
    if unreached:
        msg = f'extrinsics: camera(s) {unreached} share no snapshot with the cameras that see snapshot {anchor}'
        raise CameraError(msg)

    cam_index = {n: i for i, n in enumerate(rig.names)}
    free_snaps = sorted(s for s in snapshot2world if s not in fixed)
    snap_index = {s: len(rig.names) + i for i, s in enumerate(free_snaps)}
    x0 = np.concatenate([_vec(np.linalg.inv(camera2world[n])) for n in rig.names]
                        + [_vec(snapshot2world[s]) for s in free_snaps])
    sizes = [len(o.pixels) for o in observations]
    cameras = [rig.camera(o.camera) for o in observations]

    def residual(x: FloatArray) -> FloatArray:
        out = []
        for obs, cam in zip(observations, cameras):
            ci = cam_index[obs.camera]
            world2cam = _block(x, ci)
            if obs.snapshot in snap_index:
                snap2world = _block(x, snap_index[obs.snapshot])
            else:
                snap2world = snapshot2world[obs.snapshot]
            snap2cam = world2cam @ snap2world
            pts = obs.object_points @ snap2cam[:3, :3].T + snap2cam[:3, 3]
            proj = cam.camera_to_pixels(pts).pixels
            out.append(np.nan_to_num(proj - obs.pixels, nan=1e3).ravel())
        return np.concatenate(out)

    sparsity = lil_matrix((2 * sum(sizes), x0.size), dtype=int)
    row = 0
    for obs, n in zip(observations, sizes):
        ci = cam_index[obs.camera]
        sparsity[row:row + 2 * n, 6 * ci:6 * ci + 6] = 1
        if obs.snapshot in snap_index:
            si = snap_index[obs.snapshot]
            sparsity[row:row + 2 * n, 6 * si:6 * si + 6] = 1
        row += 2 * n

    initial = residual(x0)
    solution = least_squares(residual, x0, jac_sparsity=sparsity, loss='huber', f_scale=HUBER_SCALE_PX,
                             x_scale='jac', ftol=BA_TOLERANCE, xtol=BA_TOLERANCE, gtol=BA_TOLERANCE,
                             max_nfev=BA_MAX_EVALUATIONS, method='trf')
    x = solution.x
    final = residual(x).reshape(-1, 2)
    new_cams = []
    for cam in rig.cameras:
        ci = cam_index[cam.name]
        new_cams.append(cam.replace(camera2world=np.linalg.inv(_block(x, ci))))
    snaps = {s: _block(x, snap_index[s]) if s in snap_index else snapshot2world[s] for s in snapshot2world}
    per_cam: dict[str, list[float]] = {}
    start = 0
    for obs, n in zip(observations, sizes):
        per_cam.setdefault(obs.camera, []).extend(np.sum(final[start:start + n] ** 2, axis=1).tolist())
        start += n
    return ExtrinsicsResult(
        rig=replace(rig, cameras=tuple(new_cams)),
        snapshot2world=snaps,
        rms_px=float(np.sqrt(np.mean(np.sum(final ** 2, axis=1)))),
        camera_rms_px={c: float(np.sqrt(np.mean(v))) for c, v in per_cam.items()},
        initial_rms_px=float(np.sqrt(np.mean(np.sum(initial.reshape(-1, 2) ** 2, axis=1)))),
    )


def board_world_z_towards_cameras(result: ExtrinsicsResult) -> ExtrinsicsResult:
    """Re-express a board-anchored result in a world whose z points from the board towards the cameras.

    The board frame has z = x × y pointing away from a camera that sees it (into the floor for a board lying
    on it); turning it by pi about x keeps x along the first row and makes z point up.
    """
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    mean_z = np.mean([c.center[2] for c in result.rig.cameras])
    if mean_z > 0:
        return result
    rig = replace(result.rig, cameras=tuple(c.replace(camera2world=flip @ c.camera2world) for c in result.rig.cameras))
    snaps = {s: flip @ p for s, p in result.snapshot2world.items()}
    return replace(result, rig=rig, snapshot2world=snaps)
