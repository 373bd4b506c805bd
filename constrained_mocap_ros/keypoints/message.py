"""2D keypoints on a ROS topic: ``/<camera>/keypoints`` as geometry_msgs/PolygonStamped (no rclpy).

Only the common_interfaces message packages are available (no custom .msg builds), so the
keypoints of one image travel as a stamped list of 3-vectors:

* ``header.stamp``: the stamp of the image the keypoints were detected in (copied, not the
  detection time), so the tracker groups them with that image's frame set;
* ``header.frame_id``: the image's frame (``<camera>_optical``);
* ``polygon.points``: ``P x K`` geometry_msgs/Point32, person after person, each person's
  ``K`` keypoints in the order of its keypoint set: ``x = u`` (px, column), ``y = v`` (px,
  row), ``z = confidence`` in 0..1. A keypoint not found has ``z = 0`` (``x, y`` NaN or 0,
  as OpenPose writes it);
* no points: the image was seen and nobody was detected in it, or the detector did not run on
  it (``every_k``); either way the frame set need not wait for more.

The keypoint set is not in the message: publisher and subscriber name it by parameter
(``keypoint_set`` of the tracker; the detector node logs and reports the set it publishes), and
a point count that is not a multiple of the set's ``K`` is refused. Arrays here are
``(P, K, 3)`` rows ``(u, v, confidence)`` with NaN ``u, v`` (confidence 0) where a keypoint was
not found, as every other keypoint source of :mod:`constrained_mocap_ros.keypoints` gives them.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import KeypointError
from .sets import KeypointSet, people_array

__all__ = ['KEYPOINTS_MSGTYPE', 'keypoints_from_cdr', 'keypoints_from_msg', 'keypoints_to_cdr', 'keypoints_to_msg']

#: The message type of ``/<camera>/keypoints``.
KEYPOINTS_MSGTYPE = 'geometry_msgs/msg/PolygonStamped'

FloatArray = npt.NDArray[np.float64]


def keypoints_to_msg(people: npt.ArrayLike, stamp_ns: int, frame_id: str) -> Any:
    """The PolygonStamped (rosbags message) of ``people`` (P, K, 3) or one person (K, 3).

    Raises:
        KeypointError: not shape (P, K, 3) / (K, 3).
    """
    from constrained_mocap_ros.bag.messages import header_to_msg, typestore

    arr, gone = people_array(people, f'keypoints of {frame_id!r}')
    flat, missing = arr.reshape(-1, 3), gone.reshape(-1)
    flat[missing, :2] = np.nan
    flat[missing, 2] = 0.0
    types = typestore().types
    point, polygon, stamped = (types[f'geometry_msgs/msg/{t}'] for t in ('Point32', 'Polygon', 'PolygonStamped'))
    points = [point(x=float(u), y=float(v), z=float(c)) for u, v, c in flat]
    return stamped(header=header_to_msg(int(stamp_ns), frame_id), polygon=polygon(points=points))


def keypoints_from_msg(msg: Any, keypoint_set: KeypointSet, *, topic: str = '<keypoints>') -> FloatArray:
    """People (P, K, 3) of a PolygonStamped in ``keypoint_set``'s order; (0, K, 3) for an empty one.

    Raises:
        KeypointError: naming ``topic``: a point count that is not a multiple of the set's size,
            a confidence outside 0..1 or not finite, or a found keypoint (confidence > 0) with a
            position that is not finite.
    """
    k = len(keypoint_set)
    points = msg.polygon.points
    if len(points) % k:
        msg_ = (f'{topic}: {len(points)} points is not a multiple of the {k} keypoints of keypoint set '
                f'{keypoint_set.name!r} (does the publisher use another set? see parameter keypoint_set)')
        raise KeypointError(msg_)
    flat = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64).reshape(-1, 3)
    conf = flat[:, 2]
    bad = ~np.isfinite(conf) | (conf < 0) | (conf > 1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        msg_ = (f'{topic}: point {i} (person {i // k}, keypoint {keypoint_set.names[i % k]}): confidence z = '
                f'{float(conf[i])!r} is not in 0..1')
        raise KeypointError(msg_)
    found = conf > 0
    bad = found & ~np.isfinite(flat[:, :2]).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        msg_ = (f'{topic}: point {i} (person {i // k}, keypoint {keypoint_set.names[i % k]}): position '
                f'({float(flat[i, 0])!r}, {float(flat[i, 1])!r}) is not finite but its confidence is {conf[i]:.3f}')
        raise KeypointError(msg_)
    flat[~found, :2] = np.nan
    return flat.reshape(-1, k, 3)


def keypoints_to_cdr(people: npt.ArrayLike, stamp_ns: int, frame_id: str) -> bytes:
    """Serialized (CDR) bytes of :func:`keypoints_to_msg` (what rclpy publishes and bags store)."""
    from constrained_mocap_ros.bag.messages import typestore

    return bytes(typestore().serialize_cdr(keypoints_to_msg(people, stamp_ns, frame_id), KEYPOINTS_MSGTYPE))


def keypoints_from_cdr(raw: bytes | memoryview, keypoint_set: KeypointSet, *, topic: str = '<keypoints>') -> FloatArray:
    """:func:`keypoints_from_msg` of serialized bytes.

    Raises:
        KeypointError: bytes that are not a PolygonStamped, or a message :func:`keypoints_from_msg` refuses.
    """
    from constrained_mocap_ros.bag.messages import typestore

    try:
        msg = typestore().deserialize_cdr(bytes(raw), KEYPOINTS_MSGTYPE)
    except Exception as err:  # noqa: BLE001 - rosbags raises several kinds for bad bytes
        msg_ = f'{topic}: not a {KEYPOINTS_MSGTYPE}: {err!r}'
        raise KeypointError(msg_) from err
    return keypoints_from_msg(msg, keypoint_set, topic=topic)
