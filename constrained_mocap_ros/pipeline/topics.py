"""Topics of the tracker's outputs (REP 144, absolute names); the input topics are in bag.topics.

One place for each name: the offline ``track`` writes these topics into its result bag, the
tracker node publishes them, the recorder and ``run`` record them and ``eval`` reads them.
"""
from __future__ import annotations

__all__ = [
    'ACK_TOPIC',
    'CONSTRAINT_RESIDUALS_TOPIC',
    'FRAME_DIAGNOSTICS_TOPIC',
    'JOINT_STATES_TOPIC',
    'MARKERS_TOPIC',
    'ROOT_POSE_TOPIC',
    'ROS_DIAGNOSTICS_TOPIC',
    'SEGMENT_TF_TOPIC',
    'TF_TOPIC',
]

#: sensor_msgs/JointState, every model joint (rad or m).
JOINT_STATES_TOPIC = '/joint_states'
#: tf2_msgs/TFMessage, world -> every segment frame (one message per frame set).
TF_TOPIC = '/tf'
#: geometry_msgs/TransformStamped, world -> one segment (the node publishes one per segment and
#: frame set here, since tf2_msgs may be missing; the recorder writes them as a TFMessage on /tf).
SEGMENT_TF_TOPIC = '/mocap/tf'
#: geometry_msgs/PoseStamped, model2world.
ROOT_POSE_TOPIC = '/mocap/root_pose'
#: visualization_msgs/MarkerArray of the posed model surface and skeleton.
MARKERS_TOPIC = '/mocap/markers'
#: sensor_msgs/JointState used as a named stamped vector: name = constraint set, position = mean
#: distance (m).
CONSTRAINT_RESIDUALS_TOPIC = '/mocap/constraint_residuals'
#: std_msgs/String, one JSON object per tracked frame set (FrameResult.diagnostics()).
FRAME_DIAGNOSTICS_TOPIC = '/mocap/diagnostics'
#: diagnostic_msgs/DiagnosticArray of the nodes' health.
ROS_DIAGNOSTICS_TOPIC = '/diagnostics'
#: std_msgs/Header flow-control acks of the tracker to the bag_player.
ACK_TOPIC = '/mocap/tracker/ack'
