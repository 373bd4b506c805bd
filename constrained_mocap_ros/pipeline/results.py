"""One frame set's tracking result as the output messages (rosbags messages, no rclpy).

:func:`frame_messages` is the one place a :class:`~constrained_mocap_ros.region.FrameResult`
becomes messages: the offline ``track`` writes them into its result bag
(``BagWriter.write_all``), the tracker node publishes their serialized bytes
(:func:`serialized`). Every message carries the frame-set stamp and the world frame:

* :data:`~.topics.JOINT_STATES_TOPIC`: sensor_msgs/JointState, every model joint;
* :data:`~.topics.TF_TOPIC`: tf2_msgs/TFMessage, world -> every segment frame;
* :data:`~.topics.ROOT_POSE_TOPIC`: geometry_msgs/PoseStamped, model2world;
* :data:`~.topics.CONSTRAINT_RESIDUALS_TOPIC`: sensor_msgs/JointState, name = constraint set,
  position = mean distance (m);
* :data:`~.topics.DIAGNOSTICS_TOPIC`: std_msgs/String, ``json.dumps(result.diagnostics())``;
* :data:`~.topics.MARKERS_TOPIC`: visualization_msgs/MarkerArray (only when asked for).
"""
from __future__ import annotations

import json
from typing import Any, NamedTuple

from .markers import MarkerGeometry, model_markers
from constrained_mocap_ros.bag.topics import (
    CONSTRAINT_RESIDUALS_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    ROOT_POSE_TOPIC,
    TF_TOPIC,
)

__all__ = ['FrameMessages', 'frame_messages', 'serialized']


class FrameMessages(NamedTuple):
    """The output messages of one frame set (rosbags messages).

    Attributes:
        joint_states: sensor_msgs/JointState.
        tf: tf2_msgs/TFMessage (its ``transforms`` are the per-segment TransformStamped).
        root_pose: geometry_msgs/PoseStamped.
        constraint_residuals: sensor_msgs/JointState.
        frame_diagnostics: std_msgs/String.
        markers: visualization_msgs/MarkerArray, or None.
    """

    joint_states: Any
    tf: Any
    root_pose: Any
    constraint_residuals: Any
    frame_diagnostics: Any
    markers: Any = None

    def by_topic(self) -> list[tuple[str, Any]]:
        """``(topic, message)`` pairs in this order, without absent markers."""
        pairs = [(JOINT_STATES_TOPIC, self.joint_states), (TF_TOPIC, self.tf), (ROOT_POSE_TOPIC, self.root_pose),
                 (CONSTRAINT_RESIDUALS_TOPIC, self.constraint_residuals),
                 (DIAGNOSTICS_TOPIC, self.frame_diagnostics)]
        if self.markers is not None:
            pairs.append((MARKERS_TOPIC, self.markers))
        return pairs


def frame_messages(result: Any, model: Any, *, world_frame: str, markers: MarkerGeometry | None = None) -> FrameMessages:
    """The output messages of one frame set (see the module docstring).

    Args:
        result: the frame set's FrameResult.
        model: the tracked model (segment names; with ``markers`` its geometry).
        world_frame: header frame of every message and parent of every transform.
        markers: :func:`~.markers.marker_geometry` of ``model`` to include the MarkerArray, or None.
    """
    from constrained_mocap_ros.bag import (
        header_to_msg,
        joint_state_to_msg,
        pose_stamped_to_msg,
        string_to_msg,
        tf_message_from_transforms,
    )

    stamp = int(result.stamp_ns)
    names = model.tree.segment_names
    tf = tf_message_from_transforms({name: result.segment_frames[i] for i, name in enumerate(names)},
                                    parent=world_frame, stamp_ns=stamp)
    residuals = result.constraint_distances_mm
    return FrameMessages(
        joint_states=joint_state_to_msg(result.joint_names, result.joint_angles, stamp, frame_id=world_frame),
        tf=tf,
        root_pose=pose_stamped_to_msg(result.pose.model2world, world_frame, stamp),
        constraint_residuals=joint_state_to_msg(list(residuals), [float(v) / 1e3 for v in residuals.values()],
                                                stamp, frame_id=world_frame),
        frame_diagnostics=string_to_msg(json.dumps(result.diagnostics())),
        markers=None if markers is None else model_markers(markers, model, result, header_to_msg(stamp, world_frame)),
    )


def serialized(msg: Any) -> bytes:
    """CDR bytes of a rosbags message (what rclpy publishers take and rosbag2 stores)."""
    from constrained_mocap_ros.bag import typestore

    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))
