"""The posed model as a visualization_msgs/MarkerArray (rosbags message, no rclpy).

Two markers per frame set: ``model`` (id 0), a SPHERE_LIST of a fixed subsample of the model's
surface vertices in their segment colours, and ``skeleton`` (id 1), a white LINE_LIST from each
segment origin to its parent's.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ['MarkerGeometry', 'marker_geometry', 'model_markers']

MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'
#: Surface vertices shown per segment (a seeded random subsample of larger ones).
VERTICES_PER_SEGMENT = 150
#: Sphere diameter of the surface points and width of the skeleton lines (m).
SURFACE_POINT_M = 0.02
SKELETON_LINE_M = 0.01


class MarkerGeometry(NamedTuple):
    """The model points a MarkerArray shows, fixed once per model.

    Attributes:
        segments: shape (N,), segment index of each point.
        vertices: shape (N, 3), points in their segment frame (m), reference configuration.
        colors: N std_msgs/ColorRGBA (rosbags), the segment colours.
    """

    segments: npt.NDArray[np.int64]
    vertices: npt.NDArray[np.float64]
    colors: list[Any]


def _types() -> Any:
    from constrained_mocap_ros.bag import typestore

    return typestore().types


def marker_geometry(model: Any, *, per_segment: int = VERTICES_PER_SEGMENT) -> MarkerGeometry:
    """A seeded subsample of ``per_segment`` surface vertices per segment of ``model``."""
    color_type = _types()['std_msgs/msg/ColorRGBA']
    rng = np.random.default_rng(0)
    segs, verts, colors = [], [], []
    for index, segment in enumerate(model.segments):
        v = np.concatenate([part.vertices for part in segment.parts]) if segment.parts else np.zeros((0, 3))
        if v.shape[0] > per_segment:
            v = v[rng.choice(v.shape[0], per_segment, replace=False)]
        segs.append(np.full(v.shape[0], index))
        verts.append(v)
        r, g, b = (c / 255.0 for c in segment.color)
        colors.extend([color_type(r=r, g=g, b=b, a=1.0)] * v.shape[0])
    return MarkerGeometry(np.concatenate(segs), np.concatenate(verts), colors)


def _marker(header: Any, ns: str, marker_id: int, kind: int, width: float, points: list[Any],
            colors: list[Any], color: tuple[float, float, float, float]) -> Any:
    t = _types()
    empty = np.zeros(0, dtype=np.uint8)
    return t['visualization_msgs/msg/Marker'](
        header=header, ns=ns, id=marker_id, type=kind, action=t['visualization_msgs/msg/Marker'].ADD,
        pose=t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
        scale=t['geometry_msgs/msg/Vector3'](x=width, y=width, z=width),
        color=t['std_msgs/msg/ColorRGBA'](r=color[0], g=color[1], b=color[2], a=color[3]),
        lifetime=t['builtin_interfaces/msg/Duration'](sec=0, nanosec=0),
        frame_locked=False, points=points, colors=colors, texture_resource='',
        texture=t['sensor_msgs/msg/CompressedImage'](
            header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id=''),
            format='', data=empty),
        uv_coordinates=[], text='', mesh_resource='',
        mesh_file=t['visualization_msgs/msg/MeshFile'](filename='', data=empty),
        mesh_use_embedded_materials=False,
    )


def model_markers(geometry: MarkerGeometry, model: Any, result: Any, header: Any) -> Any:
    """The MarkerArray of one frame set's result.

    Args:
        geometry: :func:`marker_geometry` of ``model``.
        model: the tracked model.
        result: the frame set's :class:`~constrained_mocap_ros.region.FrameResult`.
        header: std_msgs/Header (rosbags) of every marker: the frame-set stamp and the world frame.
    """
    t = _types()
    point = t['geometry_msgs/msg/Point']
    marker_type = t['visualization_msgs/msg/Marker']
    world = model.tree.transform_points(result.pose, geometry.segments, geometry.vertices)
    surface = _marker(header, 'model', 0, marker_type.SPHERE_LIST, SURFACE_POINT_M,
                      [point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in world], geometry.colors,
                      (0.0, 0.0, 0.0, 0.0))
    origins = result.segment_frames[:, :3, 3]
    bone_points = []
    for child, parent in enumerate(getattr(model.tree, 'parents', [])):
        if parent >= 0:
            for p in (origins[parent], origins[child]):
                bone_points.append(point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
    bones = _marker(header, 'skeleton', 1, marker_type.LINE_LIST, SKELETON_LINE_M, bone_points, [],
                    (1.0, 1.0, 1.0, 1.0))
    return t[MARKER_ARRAY](markers=[surface, bones])
