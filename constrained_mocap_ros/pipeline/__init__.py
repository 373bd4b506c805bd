"""The ROS-free half of the tracking pipeline, shared by the offline tools and the nodes.

* :mod:`.inputs`: model, rig, cameras and initial pose of a run (:func:`resolve_tracking_inputs`),
  and the model and rig a tracker node waits for on its topics (:class:`DescriptionInputs`);
* :mod:`.results`: a FrameResult as the output messages (:func:`frame_messages`), which ``track``
  writes and the tracker node publishes as serialized bytes, and the latched URDF and camera
  transforms of a run (:func:`description_messages`);
* :mod:`.markers`, :mod:`.diagnostics`: MarkerArray and DiagnosticArray content;
* :mod:`.camera_input`: the tracker node's CameraInfo and image checks and its core adapter;
* :mod:`.set_worker`: the tracker node's decode and core threads (newest set first when live),
  :mod:`.live`: its named effort steps, :mod:`.video_source`: its in-process source;
* :mod:`.node_configs`: the four nodes' parameter dataclasses; :mod:`.parameters`: config
  dataclasses as ROS parameters and parameter files;
* :mod:`.topics`: the output topic names.

Everything here builds rosbags messages; nothing imports rclpy.
"""
from __future__ import annotations

from .errors import PipelineError
from .inputs import DescriptionInputs, TrackingInputs, load_model_for_bag, resolve_tracking_inputs
from .node_configs import BagPlayerConfig, CameraIngestConfig, RecorderConfig, TrackerNodeConfig, default_parameter_files
from .results import (
    TF_MODES,
    DescriptionMessages,
    FrameMessages,
    SkippedImages,
    description_messages,
    frame_messages,
    serialized,
)

__all__ = [
    'BagPlayerConfig',
    'CameraIngestConfig',
    'DescriptionInputs',
    'DescriptionMessages',
    'FrameMessages',
    'PipelineError',
    'RecorderConfig',
    'SkippedImages',
    'TrackerNodeConfig',
    'TrackingInputs',
    'TF_MODES',
    'default_parameter_files',
    'description_messages',
    'frame_messages',
    'load_model_for_bag',
    'resolve_tracking_inputs',
    'serialized',
]
