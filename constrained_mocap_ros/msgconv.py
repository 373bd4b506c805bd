"""rclpy-free helpers for serialized (CDR) ROS 2 messages and stamps.

rosbag2 stores messages as CDR with the 4-byte encapsulation header that rclpy's
serialized messages also carry, so bag bytes can be published as they are. These
helpers read what the nodes need from those bytes without deserialising.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

from constrained_mocap_ros.errors import MocapError

__all__ = [
    'FIRST_ELEMENT_HEADER',
    'HEADER',
    'HEADER_FIRST_TYPES',
    'MsgconvError',
    'header_stamp_ns',
    'message_stamp_ns',
    'stamp_layout',
    'ns_to_sec_nsec',
    'sec_nsec_to_ns',
]

# Message types whose first field is std_msgs/Header (the stamp sits right after
# the encapsulation header): the ones the player paces on.
HEADER_FIRST_TYPES = frozenset(
    {
        'sensor_msgs/msg/Image',
        'sensor_msgs/msg/CompressedImage',
        'sensor_msgs/msg/CameraInfo',
        'sensor_msgs/msg/JointState',
        'geometry_msgs/msg/PolygonStamped',
        'geometry_msgs/msg/PoseStamped',
        'geometry_msgs/msg/TransformStamped',
        'std_msgs/msg/Header',
    }
)

_CDR_BE = (0x00, 0x00)
_CDR_LE = (0x00, 0x01)


class MsgconvError(MocapError):
    """Serialized bytes that are not a CDR message of the expected layout."""


def header_stamp_ns(raw: bytes | memoryview) -> int:
    """Return the header stamp of a serialized header-first message.

    Args:
        raw: CDR bytes with encapsulation header of a message whose first field is a
            std_msgs/Header (see :data:`HEADER_FIRST_TYPES`).

    Returns:
        The stamp (ns).

    Raises:
        MsgconvError: The bytes are too short or not CDR.
    """
    if len(raw) < 12:
        msg = f'serialized message of {len(raw)} bytes is too short for a header stamp'
        raise MsgconvError(msg)
    kind = (raw[0], raw[1])
    if kind == _CDR_LE:
        sec, nsec = struct.unpack_from('<iI', raw, 4)
    elif kind == _CDR_BE:
        sec, nsec = struct.unpack_from('>iI', raw, 4)
    else:
        msg = f'serialized message has encapsulation {bytes(raw[:2]).hex()}, expected CDR (0000/0001)'
        raise MsgconvError(msg)
    return sec_nsec_to_ns(sec, nsec)


#: :func:`stamp_layout` values: the first field is a std_msgs/Header; the first field is a
#: sequence of header-first messages (tf2_msgs/TFMessage, visualization_msgs/MarkerArray).
HEADER, FIRST_ELEMENT_HEADER = 'header', 'first_element_header'


def _first_field(fielddefs: Mapping[str, Any], msgtype: str) -> tuple[Any, Any] | None:
    fields = fielddefs.get(msgtype, ((), ()))[1]
    return fields[0][1] if fields else None


def stamp_layout(msgtype: str, fielddefs: Mapping[str, Any]) -> str | None:
    """Where the header stamp of ``msgtype`` sits: :data:`HEADER`, :data:`FIRST_ELEMENT_HEADER` or None.

    Args:
        msgtype: ``pkg/msg/Name``.
        fielddefs: a rosbags typestore's ``fielddefs``.
    """
    if msgtype == 'std_msgs/msg/Header':
        return HEADER
    first = _first_field(fielddefs, msgtype)
    if first is None:
        return None
    kind, detail = first
    if getattr(kind, 'name', '') == 'NAME' and detail == 'std_msgs/msg/Header':
        return HEADER
    if getattr(kind, 'name', '') == 'SEQUENCE' and getattr(detail[0][0], 'name', '') == 'NAME':
        element = _first_field(fielddefs, detail[0][1])
        if element is not None and getattr(element[0], 'name', '') == 'NAME' and element[1] == 'std_msgs/msg/Header':
            return FIRST_ELEMENT_HEADER
    return None


def message_stamp_ns(raw: bytes | memoryview, layout: str | None) -> int | None:
    """The header stamp (ns) of serialized bytes of a type with :func:`stamp_layout` ``layout``.

    Returns:
        The stamp, or None for a type without a header or an empty sequence.

    Raises:
        MsgconvError: as :func:`header_stamp_ns`.
    """
    if layout == HEADER:
        return header_stamp_ns(raw)
    if layout != FIRST_ELEMENT_HEADER:
        return None
    if len(raw) < 8:
        msg = f'serialized message of {len(raw)} bytes is too short for a sequence length'
        raise MsgconvError(msg)
    # CDR: uint32 element count right after the encapsulation header, then the first element's
    # header stamp (int32 sec, uint32 nanosec), 4-byte aligned as it is.
    count = struct.unpack_from('>I' if (raw[0], raw[1]) == _CDR_BE else '<I', raw, 4)[0]
    return header_stamp_ns(bytes(raw[:4]) + bytes(raw[8:])) if count else None


def sec_nsec_to_ns(sec: int, nanosec: int) -> int:
    """Return ``sec * 1e9 + nanosec`` as an integer (ns)."""
    return int(sec) * 1_000_000_000 + int(nanosec)


def ns_to_sec_nsec(stamp_ns: int) -> tuple[int, int]:
    """Split a stamp (ns) into builtin_interfaces/Time ``(sec, nanosec)``, nanosec in [0, 1e9)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nanosec
