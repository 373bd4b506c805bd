"""numpy <-> rosbags message conversions (ROS 2 Jazzy types, no rclpy).

Stamps are integer nanoseconds since the epoch (``builtin_interfaces/Time`` split into sec and
nanosec). Images are ``uint8`` arrays, shape (H, W, 3) in the channel order of their encoding
(``rgb8`` or ``bgr8``) or (H, W) for ``mono8``. Poses are 4x4 homogeneous matrices named
``child2parent``: a geometry_msgs/TransformStamped with ``header.frame_id = parent`` and
``child_frame_id = child`` carries the pose of the child frame in the parent frame (tf2 semantics).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt
from rosbags.typesys import Stores, get_typestore
from constrained_mocap_ros.camera import Camera, camera_info_dict
from constrained_mocap_ros.kinematics.rotations import matrix_from_quaternion, quaternion_from_matrix

from .errors import BagError

__all__ = [
    'CAMERA_INFO',
    'COMPRESSED_IMAGE',
    'IMAGE',
    'IMAGE_ENCODINGS',
    'JOINT_STATE',
    'POSE_STAMPED',
    'STRING',
    'TF_MESSAGE',
    'TRANSFORM_STAMPED',
    'JointStateRecord',
    'StampedTransform',
    'camera_info_to_msg',
    'compressed_image_to_msg',
    'header_to_msg',
    'image_from_msg',
    'image_to_msg',
    'joint_state_from_msg',
    'joint_state_to_msg',
    'pose_stamped_to_msg',
    'ns_to_time',
    'rgb_from_msg',
    'string_from_msg',
    'string_to_msg',
    'tf_message_from_transforms',
    'tf_message_to_transforms',
    'time_to_ns',
    'transform_from_msg',
    'transform_to_msg',
    'typestore',
]

IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED_IMAGE = 'sensor_msgs/msg/CompressedImage'
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'
JOINT_STATE = 'sensor_msgs/msg/JointState'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
TRANSFORM_STAMPED = 'geometry_msgs/msg/TransformStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
STRING = 'std_msgs/msg/String'

#: Supported sensor_msgs/Image encodings and their channel counts.
IMAGE_ENCODINGS: dict[str, int] = {'rgb8': 3, 'bgr8': 3, 'mono8': 1}

#: JPEG quality used when none is given (cv2.IMWRITE_JPEG_QUALITY, 0..100).
DEFAULT_JPEG_QUALITY = 90

_NS = 1_000_000_000


class JointStateRecord(NamedTuple):
    """Contents of a sensor_msgs/JointState.

    Attributes:
        stamp_ns: header stamp (ns).
        names: joint names.
        position: shape (N,), joint positions (rad or m).
        velocity: shape (N,) or (0,).
        effort: shape (N,) or (0,).
    """

    stamp_ns: int
    names: list[str]
    position: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    effort: npt.NDArray[np.float64]


class StampedTransform(NamedTuple):
    """Contents of a geometry_msgs/TransformStamped.

    Attributes:
        child2parent: shape (4, 4), pose of ``child`` in ``parent`` (m).
        parent: ``header.frame_id``.
        child: ``child_frame_id``.
        stamp_ns: header stamp (ns).
    """

    child2parent: npt.NDArray[np.float64]
    parent: str
    child: str
    stamp_ns: int


@cache
def typestore() -> Any:
    """The rosbags typestore of ROS 2 Jazzy (created once)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _t(name: str) -> Any:
    return typestore().types[name]


def ns_to_time(stamp_ns: int) -> Any:
    """builtin_interfaces/Time of a stamp.

    Args:
        stamp_ns: non-negative stamp (ns).

    Raises:
        BagError: negative or non-integer stamp.
    """
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, (int, np.integer)) or stamp_ns < 0:
        msg = f'stamp must be a non-negative integer number of ns, got {stamp_ns!r}'
        raise BagError(msg)
    sec, nanosec = divmod(int(stamp_ns), _NS)
    return _t('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def time_to_ns(stamp: Any) -> int:
    """Stamp in ns of a builtin_interfaces/Time (or anything with sec and nanosec)."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def header_to_msg(stamp_ns: int, frame_id: str) -> Any:
    """std_msgs/Header."""
    return _t('std_msgs/msg/Header')(stamp=ns_to_time(stamp_ns), frame_id=frame_id)


# ------------------------------------------------------------------------------------------------
# Images


def image_to_msg(image: npt.ArrayLike, stamp_ns: int, frame_id: str, *, encoding: str = 'rgb8') -> Any:
    """sensor_msgs/Image of an array.

    Args:
        image: uint8, shape (H, W, 3) in the channel order of ``encoding``, or (H, W) for mono8.
        stamp_ns: header stamp (ns).
        frame_id: header frame (the camera's optical frame).
        encoding: ``rgb8``, ``bgr8`` or ``mono8``.

    Returns:
        The message (``step = W * channels``, little-endian flag 0).

    Raises:
        BagError: unsupported encoding, dtype or shape.
    """
    if encoding not in IMAGE_ENCODINGS:
        msg = f'image encoding {encoding!r} not supported, expected one of {sorted(IMAGE_ENCODINGS)}'
        raise BagError(msg)
    arr = np.asarray(image)
    channels = IMAGE_ENCODINGS[encoding]
    expected = 2 if channels == 1 else 3
    if arr.dtype != np.uint8 or arr.ndim != expected or (channels > 1 and arr.shape[2] != channels):
        msg = (
            f'image for encoding {encoding!r} must be uint8 of shape '
            f'{"(H, W)" if channels == 1 else f"(H, W, {channels})"}, got {arr.dtype} {arr.shape}'
        )
        raise BagError(msg)
    height, width = arr.shape[:2]
    return _t(IMAGE)(
        header=header_to_msg(stamp_ns, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=width * channels,
        data=np.ascontiguousarray(arr).reshape(-1),
    )


def image_from_msg(msg: Any, *, topic: str = '<image>') -> npt.NDArray[np.uint8]:
    """Array of a sensor_msgs/Image, in its own encoding (no copy when rows are unpadded).

    Args:
        msg: the message.
        topic: names the topic in error messages.

    Returns:
        uint8, shape (H, W, 3) for rgb8/bgr8, (H, W) for mono8.

    Raises:
        BagError: unsupported encoding or inconsistent height/width/step/data size.
    """
    encoding = msg.encoding
    if encoding not in IMAGE_ENCODINGS:
        text = f'{topic}: field encoding {encoding!r} not supported, expected one of {sorted(IMAGE_ENCODINGS)}'
        raise BagError(text)
    channels = IMAGE_ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        text = f'{topic}: fields height/width must be positive, got {height}x{width}'
        raise BagError(text)
    if step < width * channels:
        text = f'{topic}: field step {step} < width * channels = {width} * {channels}'
        raise BagError(text)
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if data.size != step * height:
        text = f'{topic}: field data has {data.size} bytes, expected step * height = {step} * {height}'
        raise BagError(text)
    rows = data.reshape(height, step)[:, : width * channels]
    return rows.reshape(height, width) if channels == 1 else rows.reshape(height, width, channels)


def compressed_image_to_msg(
    image_rgb: npt.ArrayLike,
    stamp_ns: int,
    frame_id: str,
    *,
    fmt: str = 'jpeg',
    quality: int = DEFAULT_JPEG_QUALITY,
) -> Any:
    """sensor_msgs/CompressedImage (JPEG or PNG) as image_transport's compressed plugin writes it.

    Args:
        image_rgb: uint8, shape (H, W, 3) RGB, or (H, W) mono.
        stamp_ns: header stamp (ns).
        frame_id: header frame.
        fmt: ``jpeg`` or ``png``.
        quality: JPEG quality 1..100.

    Returns:
        The message; ``format`` is e.g. ``rgb8; jpeg compressed bgr8``.

    Raises:
        BagError: bad array or format, or encoding failure.
    """
    arr = np.asarray(image_rgb)
    if arr.dtype != np.uint8 or not (arr.ndim == 2 or arr.ndim == 3 and arr.shape[2] == 3):
        msg = f'compressed image must be uint8 (H, W, 3) RGB or (H, W) mono, got {arr.dtype} {arr.shape}'
        raise BagError(msg)
    if fmt not in {'jpeg', 'png'}:
        msg = f'compressed image format {fmt!r} not supported, expected jpeg or png'
        raise BagError(msg)
    if arr.ndim == 3:
        src, desc = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR), f'rgb8; {fmt} compressed bgr8'
    else:
        src, desc = arr, f'mono8; {fmt} compressed mono8'
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == 'jpeg' else []
    ok, buf = cv2.imencode('.jpg' if fmt == 'jpeg' else '.png', src, params)
    if not ok:
        msg = f'cv2.imencode failed for a {arr.shape} image as {fmt}'
        raise BagError(msg)
    return _t(COMPRESSED_IMAGE)(header=header_to_msg(stamp_ns, frame_id), format=desc, data=buf.reshape(-1))


def rgb_from_msg(msg: Any, *, topic: str = '<image>') -> npt.NDArray[np.uint8]:
    """RGB array of a sensor_msgs/Image or sensor_msgs/CompressedImage.

    Args:
        msg: an Image (rgb8, bgr8, mono8) or a CompressedImage (JPEG/PNG).
        topic: names the topic in error messages.

    Returns:
        uint8, shape (H, W, 3), RGB (a new array unless the message is rgb8).

    Raises:
        BagError: unsupported or inconsistent message.
    """
    if msg.__msgtype__ == COMPRESSED_IMAGE:
        buf = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
        decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
        if decoded is None:
            text = f'{topic}: field data ({buf.size} bytes, format {msg.format!r}) could not be decoded'
            raise BagError(text)
        return cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
    if msg.__msgtype__ != IMAGE:
        text = f'{topic}: expected {IMAGE} or {COMPRESSED_IMAGE}, got {msg.__msgtype__}'
        raise BagError(text)
    arr = image_from_msg(msg, topic=topic)
    if msg.encoding == 'rgb8':
        return arr
    if msg.encoding == 'bgr8':
        return cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGR2RGB)
    return cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_GRAY2RGB)


# ------------------------------------------------------------------------------------------------
# CameraInfo, JointState, String


def camera_info_to_msg(camera: Camera, stamp_ns: int) -> Any:
    """sensor_msgs/CameraInfo of a camera (see camera.camera_info_dict)."""
    rec = camera_info_dict(camera)
    return _t(CAMERA_INFO)(
        header=header_to_msg(stamp_ns, rec['header']['frame_id']),
        height=rec['height'],
        width=rec['width'],
        distortion_model=rec['distortion_model'],
        d=np.asarray(rec['d'], dtype=np.float64),
        k=np.asarray(rec['k'], dtype=np.float64),
        r=np.asarray(rec['r'], dtype=np.float64),
        p=np.asarray(rec['p'], dtype=np.float64),
        binning_x=rec['binning_x'],
        binning_y=rec['binning_y'],
        roi=_t('sensor_msgs/msg/RegionOfInterest')(**rec['roi']),
    )


def joint_state_to_msg(
    names: Sequence[str],
    positions: npt.ArrayLike,
    stamp_ns: int,
    *,
    velocities: npt.ArrayLike | None = None,
    efforts: npt.ArrayLike | None = None,
    frame_id: str = '',
) -> Any:
    """sensor_msgs/JointState.

    Args:
        names: joint names, length N.
        positions: shape (N,), positions (rad for revolute, m for prismatic joints).
        stamp_ns: header stamp (ns).
        velocities: shape (N,) or None (empty).
        efforts: shape (N,) or None (empty).
        frame_id: header frame (usually empty).

    Raises:
        BagError: lengths disagree.
    """
    names = [str(n) for n in names]
    pos = np.asarray(positions, dtype=np.float64).reshape(-1)
    vel = np.zeros(0) if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(-1)
    eff = np.zeros(0) if efforts is None else np.asarray(efforts, dtype=np.float64).reshape(-1)
    for label, arr in (('position', pos), ('velocity', vel), ('effort', eff)):
        if arr.size not in ({len(names)} if label == 'position' else {0, len(names)}):
            msg = f'JointState field {label} has {arr.size} values for {len(names)} joint names'
            raise BagError(msg)
    return _t(JOINT_STATE)(header=header_to_msg(stamp_ns, frame_id), name=names, position=pos, velocity=vel, effort=eff)


def joint_state_from_msg(msg: Any, *, topic: str = '<joint_states>') -> JointStateRecord:
    """Contents of a sensor_msgs/JointState.

    Raises:
        BagError: the lengths of name and position/velocity/effort disagree.
    """
    names = list(msg.name)
    pos = np.asarray(msg.position, dtype=np.float64)
    vel = np.asarray(msg.velocity, dtype=np.float64)
    eff = np.asarray(msg.effort, dtype=np.float64)
    for label, arr in (('position', pos), ('velocity', vel), ('effort', eff)):
        if arr.size not in {0, len(names)}:
            text = f'{topic}: field {label} has {arr.size} values for {len(names)} names'
            raise BagError(text)
    return JointStateRecord(time_to_ns(msg.header.stamp), names, pos, vel, eff)


def string_to_msg(text: str) -> Any:
    """std_msgs/String."""
    return _t(STRING)(data=str(text))


def string_from_msg(msg: Any) -> str:
    """Text of a std_msgs/String."""
    return str(msg.data)


# ------------------------------------------------------------------------------------------------
# Transforms


def _rigid_parts(poses: Sequence[npt.ArrayLike], whats: Sequence[str]) -> tuple[npt.NDArray[np.float64],
                                                                                npt.NDArray[np.float64]]:
    """Translations (n, 3) and quaternions (n, 4; kinematics.rotations, ``w >= 0``) of checked rigid
    4x4 transforms, in one pass for all of them (a TF message carries one per segment: one at a
    time, the checks and scipy's conversion took 1.6 ms a set for 18 segments, 2026-12-25).

    Raises:
        BagError: one of them is not a finite rigid 4x4 transform (its ``whats`` entry names it).
    """
    arrays = [np.asarray(p, dtype=np.float64) for p in poses]
    for what, a in zip(whats, arrays):
        if a.shape != (4, 4):
            msg = f'{what}: expected a finite 4x4 matrix, got shape {a.shape}'
            raise BagError(msg)
    if not arrays:
        return np.zeros((0, 3)), np.zeros((0, 4))
    pose = np.stack(arrays)
    finite = np.all(np.isfinite(pose.reshape(-1, 16)), axis=1)
    if not finite.all():
        msg = f'{whats[int(np.argmin(finite))]}: expected a finite 4x4 matrix, got shape (4, 4)'
        raise BagError(msg)
    rot = pose[:, :3, :3]
    off = np.max(np.abs(np.swapaxes(rot, 1, 2) @ rot - np.eye(3)), axis=(1, 2))
    bad = (off > 1e-6) | (np.linalg.det(rot) < 0)
    if bad.any():
        i = int(np.argmax(bad))
        msg = f'{whats[i]}: rotation is not orthonormal: {rot[i].tolist()!r}'
        raise BagError(msg)
    return pose[:, :3, 3], quaternion_from_matrix(rot)


def _rigid(child2parent: npt.ArrayLike, what: str, vector_type: str) -> tuple[Any, Any]:
    """Translation (a ``vector_type`` message: Vector3 or Point) and Quaternion message of a checked
    rigid 4x4 transform (:func:`_rigid_parts`).

    Raises:
        BagError: not a finite rigid 4x4 transform (``what`` names it).
    """
    (t,), (q,) = _rigid_parts([child2parent], [what])
    return _vector_quaternion(t, q, vector_type)


def _vector_quaternion(t: npt.NDArray[np.float64], q: npt.NDArray[np.float64], vector_type: str) -> tuple[Any, Any]:
    """The ``vector_type`` and Quaternion messages of a translation and an ``(x, y, z, w)`` quaternion."""
    return (_t(vector_type)(x=float(t[0]), y=float(t[1]), z=float(t[2])),
            _t('geometry_msgs/msg/Quaternion')(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def transform_to_msg(child2parent: npt.ArrayLike, parent: str, child: str, stamp_ns: int) -> Any:
    """geometry_msgs/TransformStamped of a pose.

    Args:
        child2parent: shape (4, 4), pose of ``child`` in ``parent`` (m).
        parent: header.frame_id.
        child: child_frame_id.
        stamp_ns: header stamp (ns).

    Raises:
        BagError: not a finite rigid 4x4 transform.
    """
    (t,), (q,) = _rigid_parts([child2parent], [f'transform {parent} -> {child}'])
    return _transform_stamped(t, q, parent, child, stamp_ns)


def _transform_stamped(t: npt.NDArray[np.float64], q: npt.NDArray[np.float64], parent: str, child: str,
                       stamp_ns: int) -> Any:
    """geometry_msgs/TransformStamped of a checked translation and quaternion."""
    translation, rotation = _vector_quaternion(t, q, 'geometry_msgs/msg/Vector3')
    return _t(TRANSFORM_STAMPED)(header=header_to_msg(stamp_ns, parent), child_frame_id=child,
                                 transform=_t('geometry_msgs/msg/Transform')(translation=translation, rotation=rotation))


def pose_stamped_to_msg(pose2frame: npt.ArrayLike, frame_id: str, stamp_ns: int) -> Any:
    """geometry_msgs/PoseStamped of a pose.

    Args:
        pose2frame: shape (4, 4), the pose in ``frame_id`` (m).
        frame_id: header.frame_id.
        stamp_ns: header stamp (ns).

    Raises:
        BagError: not a finite rigid 4x4 transform.
    """
    position, orientation = _rigid(pose2frame, f'pose in {frame_id}', 'geometry_msgs/msg/Point')
    return _t(POSE_STAMPED)(
        header=header_to_msg(stamp_ns, frame_id),
        pose=_t('geometry_msgs/msg/Pose')(position=position, orientation=orientation),
    )


def transform_from_msg(msg: Any) -> StampedTransform:
    """Pose of a geometry_msgs/TransformStamped.

    Raises:
        BagError: the quaternion is zero or not finite.
    """
    q = msg.transform.rotation
    quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    norm = np.linalg.norm(quat)
    if not np.isfinite(norm) or norm < 1e-9:
        text = f'transform {msg.header.frame_id} -> {msg.child_frame_id}: invalid quaternion {quat.tolist()}'
        raise BagError(text)
    pose = np.eye(4)
    pose[:3, :3] = matrix_from_quaternion(quat / norm)
    t = msg.transform.translation
    pose[:3, 3] = (t.x, t.y, t.z)
    return StampedTransform(pose, msg.header.frame_id, msg.child_frame_id, time_to_ns(msg.header.stamp))


def tf_message_from_transforms(
    transforms: Iterable[Any] | Mapping[str, npt.ArrayLike],
    *,
    parent: str | None = None,
    stamp_ns: int | None = None,
) -> Any:
    """tf2_msgs/TFMessage.

    Args:
        transforms: TransformStamped messages, or a mapping ``child -> child2parent (4, 4)`` that
            needs ``parent`` and ``stamp_ns`` (every child in the same parent frame).
        parent: parent frame for the mapping form.
        stamp_ns: stamp for the mapping form (ns).

    Raises:
        BagError: mapping form without parent or stamp.
    """
    if isinstance(transforms, Mapping):
        if parent is None or stamp_ns is None:
            msg = 'tf_message_from_transforms: a child -> pose mapping needs parent and stamp_ns'
            raise BagError(msg)
        children = list(transforms)
        translations, quats = _rigid_parts([transforms[c] for c in children],
                                           [f'transform {parent} -> {c}' for c in children])
        items = [_transform_stamped(t, q, parent, child, stamp_ns) for child, t, q in zip(children, translations, quats)]
    else:
        items = list(transforms)
    return _t(TF_MESSAGE)(transforms=items)


def tf_message_to_transforms(msg: Any) -> list[StampedTransform]:
    """Poses of a tf2_msgs/TFMessage, in message order."""
    return [transform_from_msg(t) for t in msg.transforms]
