"""Manual initialisation for a user without ground truth: one clicked point and a heading.

The user marks one body landmark in two or more camera images (pixel ``u, v`` per camera); its
triangulation (:func:`constrained_mocap_ros.camera.triangulation.triangulate`) places the
model, and a heading turns it about the world's vertical axis (REP 103: z up). Landmarks:

* ``floor``: the floor point right below the pelvis, between the feet. The model is placed with
  its lowest point (the soles, standing) at the point's height and the pelvis above it.
* ``pelvis``: the root segment's origin (for the human model: the middle between the hip joints).

The heading is the direction the athlete faces (the model's +x axis), counter-clockwise from the
world +x axis, or "towards camera C" (the horizontal direction from the point to C's centre).
Joint angles start from the model's ``initial_pose`` (or zero); single joints can be set.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.camera.triangulation import Triangulation, triangulate
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy
from constrained_mocap_ros.model.types import Model

from .errors import PoseInitError

__all__ = ['LANDMARKS', 'ManualInit', 'heading_towards', 'manual_initial_pose', 'place_model']

#: Landmark name -> what the user marks in the images.
LANDMARKS: dict[str, str] = {
    'floor': 'the floor point right below the pelvis, between the feet',
    'pelvis': "the root segment's origin (between the hip joints)",
}


class ManualInit(NamedTuple):
    """A manual initial pose and how it was made.

    Attributes:
        pose: the pose (model2world and joint angles).
        landmark: the landmark name.
        triangulated: the landmark's triangulation (point, reprojections, errors in ``cameras`` order).
        cameras: names of the views, in the order of ``triangulated``'s arrays.
        heading_rad: heading used (rad, counter-clockwise from world +x).
    """

    pose: Pose
    landmark: str
    triangulated: Triangulation
    cameras: tuple[str, ...]
    heading_rad: float

    @property
    def reprojection_px(self) -> dict[str, float]:
        """Camera name -> distance between the given pixel and the landmark's reprojection (px)."""
        return {name: float(e) for name, e in zip(self.cameras, self.triangulated.errors)}


def heading_towards(point_world: npt.ArrayLike, camera: Camera) -> float:
    """Heading (rad) of the horizontal direction from ``point_world`` (m) to ``camera``'s centre.

    Raises:
        PoseInitError: the camera is straight above the point.
    """
    delta = camera.center - np.asarray(point_world, dtype=np.float64)
    if math.hypot(delta[0], delta[1]) < 1e-6:
        msg = f'camera {camera.name} is straight above the point: no horizontal direction towards it'
        raise PoseInitError(msg)
    return math.atan2(delta[1], delta[0])


def _landmark_world(model: Model, pose: Pose, landmark: str) -> npt.NDArray[np.float64]:
    """World position (m) of ``landmark`` of the posed model."""
    from constrained_mocap_ros.region.silhouette import build_part_table

    root = np.array(model.tree.segment_frames(pose)[0][:3, 3], dtype=np.float64)
    if landmark == 'floor':
        # The athlete's lowest point (the soles), gear left out: a board or pedal is no floor.
        motions = model.tree.segment_transforms(pose)
        lowest = float(build_part_table(model, include_gear=False).posed_vertices(motions)[:, 2].min())
        return np.array([root[0], root[1], lowest])
    return root


def place_model(model: Model, point_world: npt.ArrayLike, heading_rad: float, *, landmark: str = 'floor',
                joints_rad: Mapping[str, float] | None = None) -> Pose:
    """The model with ``landmark`` at ``point_world`` (m), facing ``heading_rad`` (rad).

    Args:
        model: the model.
        point_world: shape (3,), where the landmark is (m, world frame).
        heading_rad: direction the model's +x axis faces, counter-clockwise from world +x (rad).
        landmark: one of :data:`LANDMARKS`.
        joints_rad: joint name -> angle (rad) over the model's initial pose.

    Raises:
        PoseInitError: unknown landmark or joint.
    """
    if landmark not in LANDMARKS:
        msg = f'unknown landmark {landmark!r}; expected one of {sorted(LANDMARKS)}'
        raise PoseInitError(msg)
    base = model.initial_pose or model.tree.zero_pose()
    theta = np.array(base.theta, dtype=np.float64).copy()
    names = list(model.joint_names)
    for name, value in (joints_rad or {}).items():
        if name not in names:
            msg = f'joint {name!r} not in model {model.name!r}'
            raise PoseInitError(msg)
        theta[names.index(name)] = float(value)
    model2world = np.eye(4)
    model2world[:3, :3] = matrix_from_rpy([0.0, 0.0, heading_rad])
    at_origin = _landmark_world(model, Pose(model2world, theta), landmark)
    model2world[:3, 3] = np.asarray(point_world, dtype=np.float64) - at_origin
    return Pose(model2world, theta)


def manual_initial_pose(
    model: Model, cameras: Mapping[str, Camera], pixels: Mapping[str, npt.ArrayLike], *,
    heading_deg: float | None = None, facing: str | None = None, landmark: str = 'floor',
    joints_rad: Mapping[str, float] | None = None,
) -> ManualInit:
    """Initial pose from a landmark clicked in two or more views and a heading.

    Args:
        model: the model.
        cameras: camera name -> camera of the images the pixels were read in.
        pixels: camera name -> ``(u, v)`` of the landmark (px).
        heading_deg: heading (deg, counter-clockwise from world +x); or
        facing: name of the camera the athlete faces (exactly one of the two).
        landmark: one of :data:`LANDMARKS`.
        joints_rad: joint angles (rad) over the model's initial pose.

    Raises:
        PoseInitError: both or neither heading given, unknown camera, landmark or joint.
        CameraError: fewer than two views or parallel rays.
    """
    if (heading_deg is None) == (facing is None):
        msg = 'give exactly one of a heading (deg) or the camera the athlete faces'
        raise PoseInitError(msg)
    unknown = sorted(set(pixels) - set(cameras))
    if unknown:
        msg = f'point(s) in camera(s) {unknown} not in the rig (cameras: {sorted(cameras)})'
        raise PoseInitError(msg)
    names = tuple(pixels)
    tri = triangulate([cameras[n] for n in names], [pixels[n] for n in names])
    if facing is not None:
        if facing not in cameras:
            msg = f'facing: no camera {facing!r} (cameras: {sorted(cameras)})'
            raise PoseInitError(msg)
        heading = heading_towards(tri.point, cameras[facing])
    else:
        heading = math.radians(float(heading_deg))
    pose = place_model(model, tri.point, heading, landmark=landmark, joints_rad=joints_rad)
    return ManualInit(pose, landmark, tri, names, heading)
