"""Offered QoS profiles recorded in rosbag2 metadata (rosbags ``Qos`` records).

The profiles mirror rclpy's presets so that a player can offer what the recorder saw:
``SENSOR_DATA_QOS`` is rclpy's ``qos_profile_sensor_data`` (best effort, keep last 5, volatile),
``RELIABLE_QOS`` the default publisher profile (reliable, keep last 10, volatile) and
``LATCHED_QOS`` a static-description profile (reliable, keep last 1, transient local), what a
late-joining subscriber needs for the model and rig descriptions.
"""
from __future__ import annotations

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from .messages import CAMERA_INFO, COMPRESSED_IMAGE, IMAGE

__all__ = ['INFINITE', 'LATCHED_QOS', 'RELIABLE_QOS', 'SENSOR_DATA_QOS', 'default_qos', 'make_qos']

#: rmw's "infinite" duration as ros2 bag writes it for deadline/lifespan/lease duration.
INFINITE = QosTime(sec=9223372036, nsec=854775807)

#: Topics whose profile is the latched one (static descriptions written once).
LATCHED_TOPICS = frozenset({'/mocap/model', '/mocap/rig', '/tf_static', '/robot_description'})


def make_qos(*, reliable: bool, depth: int, transient_local: bool = False) -> Qos:
    """A keep-last QoS profile with automatic liveliness and infinite durations.

    Args:
        reliable: RELIABLE if True, else BEST_EFFORT.
        depth: history depth.
        transient_local: TRANSIENT_LOCAL durability if True, else VOLATILE.
    """
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=INFINITE,
        lifespan=INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=INFINITE,
        avoid_ros_namespace_conventions=False,
    )


SENSOR_DATA_QOS = make_qos(reliable=False, depth=5)
RELIABLE_QOS = make_qos(reliable=True, depth=10)
LATCHED_QOS = make_qos(reliable=True, depth=1, transient_local=True)


def default_qos(topic: str, msgtype: str) -> Qos:
    """The profile a topic is recorded with unless the caller gives one.

    Images, compressed images and camera infos: sensor data (what camera drivers offer);
    the static description topics: latched; everything else: reliable.
    """
    if topic in LATCHED_TOPICS:
        return LATCHED_QOS
    if msgtype in {IMAGE, COMPRESSED_IMAGE, CAMERA_INFO}:
        return SENSOR_DATA_QOS
    return RELIABLE_QOS
