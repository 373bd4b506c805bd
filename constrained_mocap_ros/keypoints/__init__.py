"""2D keypoints: detector sets, OpenPose JSON input, model maps, simulated detections,
multi-view triangulation, the automatic initialisation, keypoint rows for the tracker and subject
scaling (DESIGN.md sec. 7).

Pure Python (numpy, OpenCV, PyYAML); no ROS import. Detector back-ends are optional modules
loaded by name (:func:`make_detector`).
"""
from __future__ import annotations

from .autoinit import InitConfig, InitResult, initial_pose_for_bag, initial_pose_from_keypoints, open_keypoint_source
from .detector import DETECTORS, KeypointDetector, make_detector
from .errors import KeypointError
from .feed import KeypointFeed, open_keypoint_feed
from .lines import keypoint_correspondences, tracked_person
from .mapping import KeypointMap, keypoint_section, load_keypoint_map, parse_keypoint_map
from .openpose import KeypointDirectory, read_openpose_json, write_keypoint_directory, write_openpose_json
from .scaling import BoneScale, scale_factors, scaled_model_document, write_scaled_model
from .sets import KEYPOINT_SETS, KeypointSet, keypoint_set, set_for_count
from .simulated import SimulatedConfig, SimulatedDetector
from .source import DetectorSource, ImageGatedSource, KeypointSource
from .triangulate import Triangulation, TriangulationConfig, capture_centre, triangulate_keypoints

__all__ = [
    'DETECTORS',
    'KEYPOINT_SETS',
    'BoneScale',
    'DetectorSource',
    'ImageGatedSource',
    'InitConfig',
    'InitResult',
    'KeypointDetector',
    'KeypointDirectory',
    'KeypointError',
    'KeypointFeed',
    'KeypointMap',
    'KeypointSet',
    'KeypointSource',
    'SimulatedConfig',
    'SimulatedDetector',
    'Triangulation',
    'TriangulationConfig',
    'capture_centre',
    'initial_pose_for_bag',
    'initial_pose_from_keypoints',
    'keypoint_correspondences',
    'keypoint_section',
    'keypoint_set',
    'load_keypoint_map',
    'make_detector',
    'open_keypoint_feed',
    'open_keypoint_source',
    'parse_keypoint_map',
    'read_openpose_json',
    'scale_factors',
    'scaled_model_document',
    'set_for_count',
    'tracked_person',
    'triangulate_keypoints',
    'write_keypoint_directory',
    'write_openpose_json',
    'write_scaled_model',
]
