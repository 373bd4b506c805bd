"""Cameras: pinhole + distortion model, Plücker rays, CameraInfo records, calibration files, rigs.

Pure Python (numpy, OpenCV, PyYAML); no ROS import. Conventions are stated in
:mod:`constrained_mocap_ros.camera.pinhole` (OpenCV pixels, ROS optical frames, ``camera2world``).
"""
from __future__ import annotations

from .calibration import Calibration, calibration_to_yaml, parse_calibration, read_calibration, write_calibration
from .camera_info import camera_from_info, camera_info_dict
from .errors import CameraError
from .pinhole import DISTORTION_MODELS, Camera, Projection, check_rotation, look_at
from .resources import PACKAGE_NAME, find_package_file, package_share_dirs, resolve_url
from .rig import Rig, load_rig, parse_rig, rig_to_yaml

__all__ = [
    'DISTORTION_MODELS',
    'PACKAGE_NAME',
    'Calibration',
    'Camera',
    'CameraError',
    'Projection',
    'Rig',
    'calibration_to_yaml',
    'camera_from_info',
    'camera_info_dict',
    'check_rotation',
    'find_package_file',
    'load_rig',
    'look_at',
    'package_share_dirs',
    'parse_calibration',
    'parse_rig',
    'read_calibration',
    'resolve_url',
    'rig_to_yaml',
    'write_calibration',
]
