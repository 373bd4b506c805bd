"""Topic names of the bags this package writes and reads (REP 144, absolute names)."""
from __future__ import annotations

__all__ = [
    'DIAGNOSTICS_TOPIC',
    'GROUND_TRUTH_JOINT_STATES_TOPIC',
    'GROUND_TRUTH_TF_TOPIC',
    'JOINT_STATES_TOPIC',
    'MODEL_TOPIC',
    'RIG_TOPIC',
    'TF_TOPIC',
    'camera_info_topic',
    'image_topic',
]

#: std_msgs/String with the model YAML, written once (latched QoS).
MODEL_TOPIC = '/mocap/model'
#: std_msgs/String with the self-contained rig YAML (camera.rig_to_yaml), written once (latched QoS).
RIG_TOPIC = '/mocap/rig'
#: sensor_msgs/JointState with every joint of the model (ground truth of synthetic bags).
GROUND_TRUTH_JOINT_STATES_TOPIC = '/ground_truth/joint_states'
#: tf2_msgs/TFMessage with world -> segment poses (ground truth of synthetic bags).
GROUND_TRUTH_TF_TOPIC = '/ground_truth/tf'

#: sensor_msgs/JointState with every joint of the model (tracking result).
JOINT_STATES_TOPIC = '/joint_states'
#: tf2_msgs/TFMessage with world -> segment poses (tracking result).
TF_TOPIC = '/tf'
#: std_msgs/String, one JSON record per tracked frame (confidence, lost, reasons, timings).
DIAGNOSTICS_TOPIC = '/mocap/diagnostics'


def image_topic(camera_name: str, *, compressed: bool = False) -> str:
    """``/<camera>/image_raw`` (sensor_msgs/Image) or, image_transport style,
    ``/<camera>/image_raw/compressed`` (sensor_msgs/CompressedImage)."""
    return f'/{camera_name}/image_raw/compressed' if compressed else f'/{camera_name}/image_raw'


def camera_info_topic(camera_name: str) -> str:
    """``/<camera>/camera_info``."""
    return f'/{camera_name}/camera_info'
