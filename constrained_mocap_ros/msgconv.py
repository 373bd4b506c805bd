"""rclpy-free helpers for serialized (CDR) ROS 2 messages and stamps.

rosbag2 stores messages as CDR with the 4-byte encapsulation header that rclpy's
serialized messages also carry, so bag bytes can be published as they are. These
helpers read what the nodes need from those bytes without deserialising.
"""

from __future__ import annotations

import struct

from constrained_mocap_ros.errors import MocapError

__all__ = [
    'HEADER_FIRST_TYPES',
    'MsgconvError',
    'header_stamp_ns',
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


def sec_nsec_to_ns(sec: int, nanosec: int) -> int:
    """Return ``sec * 1e9 + nanosec`` as an integer (ns)."""
    return int(sec) * 1_000_000_000 + int(nanosec)


def ns_to_sec_nsec(stamp_ns: int) -> tuple[int, int]:
    """Split a stamp (ns) into builtin_interfaces/Time ``(sec, nanosec)``, nanosec in [0, 1e9)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nanosec
