"""Topic names of the bags this package writes and reads and of the tracker's outputs (absolute names).

The one place for them: the nodes, ``track``, ``eval``, ``run`` and the recorder import these.
"""
from __future__ import annotations

__all__ = [
    'CONSTRAINT_RESIDUALS_TOPIC',
    'DEFAULT_RECORD_TOPICS',
    'DIAGNOSTICS_TOPIC',
    'GROUND_TRUTH_JOINT_STATES_TOPIC',
    'GROUND_TRUTH_TF_TOPIC',
    'JOINT_STATES_TOPIC',
    'MARKERS_TOPIC',
    'MODEL_TOPIC',
    'RIG_TOPIC',
    'ROBOT_DESCRIPTION_TOPIC',
    'ROOT_POSE_TOPIC',
    'ROS_DIAGNOSTICS_TOPIC',
    'TF_STATIC_TOPIC',
    'TF_TOPIC',
    'TRACKER_ACK_TOPIC',
    'TRACKER_OUTPUTS',
    'TRACKER_TF_STATIC_TOPIC',
    'TRACKER_TF_TOPIC',
    'camera_info_topic',
    'image_topic',
    'keypoints_topic',
]

#: std_msgs/String with the model YAML, written once (latched QoS).
MODEL_TOPIC = '/mocap/model'
#: std_msgs/String with the self-contained rig YAML (camera.rig_to_yaml), written once (latched QoS).
RIG_TOPIC = '/mocap/rig'
#: sensor_msgs/JointState with every joint of the model (ground truth of synthetic bags).
GROUND_TRUTH_JOINT_STATES_TOPIC = '/ground_truth/joint_states'
#: tf2_msgs/TFMessage with world -> segment poses (ground truth of synthetic bags).
GROUND_TRUTH_TF_TOPIC = '/ground_truth/tf'
#: sensor_msgs/JointState with every model joint: the tracker's result (node and ``track``).
JOINT_STATES_TOPIC = '/joint_states'
#: tf2_msgs/TFMessage with the tracked poses (``tf_mode`` segments: world -> every segment; root:
#: world -> root segment): ``track``'s result bag, the recorder's output.
TF_TOPIC = '/tf'
#: tf2_msgs/TFMessage, latched: world -> <camera>_optical of every rig camera.
TF_STATIC_TOPIC = '/tf_static'
#: std_msgs/String, latched: the model's URDF (as robot_state_publisher publishes it).
ROBOT_DESCRIPTION_TOPIC = '/robot_description'
#: std_msgs/String, one JSON object per tracked frame set (``FrameResult.diagnostics()``).
DIAGNOSTICS_TOPIC = '/mocap/diagnostics'
#: geometry_msgs/PoseStamped model2world of the tracker node.
ROOT_POSE_TOPIC = '/mocap/root_pose'
#: geometry_msgs/TransformStamped world -> segment of the tracker node (one per segment and set).
TRACKER_TF_TOPIC = '/mocap/tf'
#: geometry_msgs/TransformStamped world -> <camera>_optical of the tracker node (latched; the
#: recorder writes them as one tf2_msgs/TFMessage on /tf_static).
TRACKER_TF_STATIC_TOPIC = '/mocap/tf_static'
#: visualization_msgs/MarkerArray of the posed model.
MARKERS_TOPIC = '/mocap/markers'
#: sensor_msgs/JointState used as a named vector of constraint distances (m).
CONSTRAINT_RESIDUALS_TOPIC = '/mocap/constraint_residuals'
#: diagnostic_msgs/DiagnosticArray of the nodes.
ROS_DIAGNOSTICS_TOPIC = '/diagnostics'
#: std_msgs/Header flow-control acks of the tracker for the bag player.
TRACKER_ACK_TOPIC = '/mocap/tracker/ack'
#: The tracker's streaming outputs (``wait_for_outputs`` candidates: a recorder misses none of them).
TRACKER_OUTPUTS = (
    JOINT_STATES_TOPIC,
    ROOT_POSE_TOPIC,
    TRACKER_TF_TOPIC,
    CONSTRAINT_RESIDUALS_TOPIC,
    DIAGNOSTICS_TOPIC,
    ROS_DIAGNOSTICS_TOPIC,
    MARKERS_TOPIC,
)
#: Recorded by default (``run``, the launch file): the streaming outputs and the latched
#: descriptions (model and rig from the player, URDF and camera transforms from the tracker), so
#: the bag replays in RViz/Foxglove and ``eval``/``export`` find the model in it.
DEFAULT_RECORD_TOPICS = (
    *TRACKER_OUTPUTS,
    MODEL_TOPIC,
    RIG_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    TRACKER_TF_STATIC_TOPIC,
)


def image_topic(camera_name: str, *, compressed: bool = False) -> str:
    """``/<camera>/image_raw`` (sensor_msgs/Image) or, image_transport style,
    ``/<camera>/image_raw/compressed`` (sensor_msgs/CompressedImage)."""
    return f'/{camera_name}/image_raw/compressed' if compressed else f'/{camera_name}/image_raw'


def camera_info_topic(camera_name: str) -> str:
    """``/<camera>/camera_info``."""
    return f'/{camera_name}/camera_info'


def keypoints_topic(camera_name: str) -> str:
    """``/<camera>/keypoints``: one camera's 2D keypoints (geometry_msgs/PolygonStamped, see
    :mod:`constrained_mocap_ros.keypoints.message`)."""
    return f'/{camera_name}/keypoints'
