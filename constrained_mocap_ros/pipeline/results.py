"""One frame set's tracking result as the output messages (rosbags messages, no rclpy).

:func:`frame_messages` is the one place a :class:`~constrained_mocap_ros.region.FrameResult`
becomes messages: the offline ``track`` writes them into its result bag
(``BagWriter.write_all``), the tracker node publishes their serialized bytes
(:func:`serialized`). Every message carries the frame-set stamp and the world frame:

* :data:`~.topics.JOINT_STATES_TOPIC`: sensor_msgs/JointState, every model joint;
* :data:`~.topics.TF_TOPIC`: tf2_msgs/TFMessage; ``tf_mode`` (:data:`TF_MODES`) ``segments``:
  world -> every segment frame, a flat tree for TF viewers (robot_state_publisher must not run
  next to it: the URDF would give every segment a second parent); ``root``: world -> the root
  segment only, and robot_state_publisher with the URDF (model/urdf.py) adds every other link
  from /joint_states; absent with ``publish_tf`` false;
* :data:`~.topics.ROOT_POSE_TOPIC`: geometry_msgs/PoseStamped, model2world;
* :data:`~.topics.CONSTRAINT_RESIDUALS_TOPIC`: sensor_msgs/JointState, name = constraint set,
  position = mean distance (m);
* :data:`~.topics.DIAGNOSTICS_TOPIC`: std_msgs/String, ``json.dumps(result.diagnostics())`` plus
  ``skipped_images``: the images skipped since the previous frame set's record, ``{camera: {kind:
  count}}`` (:class:`SkippedImages`: out_of_order, a duplicate too; encoding; undecodable; the node
  also unreadable, size_mismatch, bad_calibration), each also a ``reasons`` entry;
* :data:`~.topics.MARKERS_TOPIC`: visualization_msgs/MarkerArray (only when asked for).

:func:`description_messages` are the latched messages of a run, written/published once: the
URDF on :data:`~.topics.ROBOT_DESCRIPTION_TOPIC` (std_msgs/String, as robot_state_publisher
publishes it) and the rig cameras on :data:`~.topics.TF_STATIC_TOPIC` (world -> ``frame_id``
of each camera, its ``camera2world``).
"""
from __future__ import annotations

import collections
import json
from collections.abc import Mapping
from typing import Any, NamedTuple

from .errors import PipelineError
from .markers import MarkerGeometry, model_markers
from constrained_mocap_ros.bag.topics import (
    CONSTRAINT_RESIDUALS_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    ROOT_POSE_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)

__all__ = ['TF_MODES', 'DescriptionMessages', 'FrameMessages', 'SkippedImages', 'description_messages', 'frame_messages',
           'serialized']

#: What /tf carries: ``segments`` (world -> every segment) or ``root`` (world -> root segment).
TF_MODES = ('segments', 'root')


class SkippedImages:
    """Images skipped per camera and kind, each reported once in the next frame set's record.

    The offline ``track`` counts into :attr:`totals` (the bag reader's ``skipped``); the tracker
    node sets its cumulative per-camera counters with :meth:`set_totals`. :meth:`take` gives what
    was skipped since the previous take (the ``skipped_images`` of :func:`frame_messages`).
    """

    def __init__(self) -> None:
        #: camera -> kind -> images skipped so far (the bag reader's ``skipped``).
        self.totals: dict[str, dict[str, int]] = {}
        self._taken: dict[str, collections.Counter] = {}

    def set_totals(self, totals: Mapping[str, Mapping[str, int]]) -> None:
        """Replace the counts with cumulative ones (camera -> kind -> count)."""
        for camera, counts in totals.items():
            self.totals[camera] = {k: int(v) for k, v in counts.items() if v}

    def take(self) -> dict[str, dict[str, int]]:
        """``{camera: {kind: count}}`` skipped since the previous call (only non-zero counts)."""
        out = {}
        for camera in sorted(self.totals):
            total = collections.Counter(self.totals[camera])
            new = total - self._taken.get(camera, collections.Counter())
            if new:
                out[camera] = dict(sorted(new.items()))
            self._taken[camera] = total
        return out

    @staticmethod
    def merged(takes: list[Mapping[str, Mapping[str, int]]]) -> dict[str, dict[str, int]]:
        """Several :meth:`take` results as one (e.g. those of frame sets dropped before publishing)."""
        out: dict[str, collections.Counter] = {}
        for take in takes:
            for camera, counts in take.items():
                out.setdefault(camera, collections.Counter()).update(counts)
        return {camera: dict(sorted(out[camera].items())) for camera in sorted(out)}

    def by_kind(self, kinds: tuple[str, ...] = ()) -> dict[str, int]:
        """Totals per kind over all cameras (``kinds`` listed first, also when 0)."""
        out = dict.fromkeys(kinds, 0)
        for counts in self.totals.values():
            for kind, n in counts.items():
                out[kind] = out.get(kind, 0) + n
        return out


class FrameMessages(NamedTuple):
    """The output messages of one frame set (rosbags messages).

    Attributes:
        joint_states: sensor_msgs/JointState.
        tf: tf2_msgs/TFMessage (its ``transforms`` are the TransformStamped), or None.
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
        """``(topic, message)`` pairs in this order, without the absent ones (markers, tf)."""
        pairs = [(JOINT_STATES_TOPIC, self.joint_states), (TF_TOPIC, self.tf), (ROOT_POSE_TOPIC, self.root_pose),
                 (CONSTRAINT_RESIDUALS_TOPIC, self.constraint_residuals),
                 (DIAGNOSTICS_TOPIC, self.frame_diagnostics), (MARKERS_TOPIC, self.markers)]
        return [(topic, msg) for topic, msg in pairs if msg is not None]


class DescriptionMessages(NamedTuple):
    """The latched messages of a run (rosbags messages).

    Attributes:
        robot_description: std_msgs/String with the URDF.
        tf_static: tf2_msgs/TFMessage, world -> every rig camera's optical frame.
    """

    robot_description: Any
    tf_static: Any

    def by_topic(self) -> list[tuple[str, Any]]:
        """``(topic, message)`` pairs."""
        return [(ROBOT_DESCRIPTION_TOPIC, self.robot_description), (TF_STATIC_TOPIC, self.tf_static)]


def description_messages(model: Any, rig: Any, *, world_frame: str, stamp_ns: int) -> DescriptionMessages:
    """The URDF and the camera transforms of a run (see the module docstring).

    Args:
        model: the tracked model; its URDF has primitive visuals (no mesh files to ship).
        rig: the rig; each camera's ``camera2world`` (4, 4) becomes world -> ``frame_id``.
        world_frame: parent of the camera transforms (the frame of the tracked poses).
        stamp_ns: stamp of the camera transforms (ns), normally the run's first stamp.
    """
    from constrained_mocap_ros.bag import string_to_msg, tf_message_from_transforms
    from constrained_mocap_ros.model.urdf import urdf_text

    cameras = {camera.frame_id: camera.camera2world for camera in rig.cameras}
    return DescriptionMessages(
        robot_description=string_to_msg(urdf_text(model)),
        tf_static=tf_message_from_transforms(cameras, parent=world_frame, stamp_ns=int(stamp_ns)),
    )


def frame_messages(
    result: Any,
    model: Any,
    *,
    world_frame: str,
    markers: MarkerGeometry | None = None,
    tf_mode: str = 'segments',
    publish_tf: bool = True,
    skipped_images: Mapping[str, Mapping[str, int]] | None = None,
) -> FrameMessages:
    """The output messages of one frame set (see the module docstring).

    Args:
        result: the frame set's FrameResult.
        model: the tracked model (segment names; with ``markers`` its geometry).
        world_frame: header frame of every message and parent of every transform.
        markers: :func:`~.markers.marker_geometry` of ``model`` to include the MarkerArray, or None.
        tf_mode: one of :data:`TF_MODES`.
        publish_tf: False leaves ``tf`` None.
        skipped_images: images skipped since the previous frame set, ``{camera: {kind: count}}``
            (:meth:`SkippedImages.take`); in the per-frame diagnostics and its reasons.

    Raises:
        PipelineError: an unknown ``tf_mode``.
    """
    from constrained_mocap_ros.bag import (
        header_to_msg,
        joint_state_to_msg,
        pose_stamped_to_msg,
        string_to_msg,
        tf_message_from_transforms,
    )

    if tf_mode not in TF_MODES:
        msg = f'tf_mode {tf_mode!r}: expected one of {TF_MODES}'
        raise PipelineError(msg)
    stamp = int(result.stamp_ns)
    names = model.tree.segment_names[:1] if tf_mode == 'root' else model.tree.segment_names
    tf = None
    if publish_tf:
        tf = tf_message_from_transforms({name: result.segment_frames[i] for i, name in enumerate(names)},
                                        parent=world_frame, stamp_ns=stamp)
    residuals = result.constraint_distances_mm
    record = result.diagnostics()
    skipped = {cam: {k: int(n) for k, n in sorted(kinds.items()) if n} for cam, kinds in sorted((skipped_images or {}).items())}
    record['skipped_images'] = {cam: kinds for cam, kinds in skipped.items() if kinds}
    record['reasons'] = [*record['reasons'], *(
        f'{cam}: {n} image{"s" if n > 1 else ""} skipped ({kind})'
        for cam, kinds in record['skipped_images'].items() for kind, n in kinds.items())]
    return FrameMessages(
        joint_states=joint_state_to_msg(result.joint_names, result.joint_angles, stamp, frame_id=world_frame),
        tf=tf,
        root_pose=pose_stamped_to_msg(result.pose.model2world, world_frame, stamp),
        constraint_residuals=joint_state_to_msg(list(residuals), [float(v) / 1e3 for v in residuals.values()],
                                                stamp, frame_id=world_frame),
        frame_diagnostics=string_to_msg(json.dumps(record)),
        markers=None if markers is None else model_markers(markers, model, result, header_to_msg(stamp, world_frame)),
    )


def serialized(msg: Any) -> bytes:
    """CDR bytes of a rosbags message (what rclpy publishers take and rosbag2 stores)."""
    from constrained_mocap_ros.bag import typestore

    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))
