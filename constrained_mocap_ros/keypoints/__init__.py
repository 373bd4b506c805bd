"""2D keypoints: detector sets, OpenPose JSON input, model maps, simulated detections,
multi-view triangulation and the automatic initialisation of the tracker from keypoints.

Pure Python (numpy, OpenCV, PyYAML); no ROS import. Detector back-ends are optional modules
loaded by name (:func:`make_detector`).
"""
from __future__ import annotations

from .detector import DETECTORS, KeypointDetector, make_detector
from .errors import KeypointError
from .mapping import KeypointMap, keypoint_section, load_keypoint_map, parse_keypoint_map
from .openpose import KeypointDirectory, read_openpose_json, write_keypoint_directory, write_openpose_json
from .sets import KEYPOINT_SETS, KeypointSet, keypoint_set, set_for_count

__all__ = [
    'DETECTORS',
    'KEYPOINT_SETS',
    'KeypointDetector',
    'KeypointDirectory',
    'KeypointError',
    'KeypointMap',
    'KeypointSet',
    'keypoint_section',
    'keypoint_set',
    'load_keypoint_map',
    'make_detector',
    'parse_keypoint_map',
    'read_openpose_json',
    'set_for_count',
    'write_keypoint_directory',
    'write_openpose_json',
]
