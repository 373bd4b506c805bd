"""The tracker node's per-camera input checks (pipeline.camera_input), without ROS."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from constrained_mocap_ros.bag.messages import image_to_msg, typestore
from constrained_mocap_ros.pipeline.camera_input import camera_info_problem, decode_camera_image
from constrained_mocap_ros.pipeline.diagnostics import CameraStats

IMAGE = 'sensor_msgs/msg/Image'
K = [100.0, 0, 32, 0, 100.0, 24, 0, 0, 1]
P = [100.0, 0, 32, 0, 0, 100.0, 24, 0, 0, 0, 1, 0]
CAMERA = SimpleNamespace(width=64, height=48)


def _raw(image: np.ndarray, encoding: str = 'rgb8') -> bytes:
    return typestore().serialize_cdr(image_to_msg(image, 1, 'cam0_optical', encoding=encoding), IMAGE)


def _usable_stats() -> CameraStats:
    stats = CameraStats()
    stats.info_problem, stats.info_size = '', (64, 48)
    return stats


def test_camera_info_problems_are_named():
    assert camera_info_problem(K, [0.0] * 5, P, 64, 48, CAMERA) == ''
    assert camera_info_problem(K, [0.0] * 5, P, 64, 48, None) == ''
    assert 'NaN/inf' in camera_info_problem(K, [np.nan] + [0.0] * 4, P, 64, 48, CAMERA)
    bad_fx = [0.0] + K[1:]
    assert 'k[0]=0.0' in camera_info_problem(bad_fx, [0.0] * 5, P, 64, 48, CAMERA)
    assert camera_info_problem(K, [0.0] * 5, P, 32, 24, CAMERA) == 'CameraInfo size 32x24 != rig camera 64x48'


def test_a_good_image_decodes_to_rgb():
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    stats = _usable_stats()
    rgb, problem = decode_camera_image(_raw(image), typestore(), IMAGE, CAMERA, stats, '/cam0/image_raw')
    assert problem == '' and np.array_equal(rgb, image)
    assert sum(stats.malformed.values()) == 0


def test_unusable_images_are_counted_by_kind_and_never_raise():
    image = np.zeros((48, 64, 3), np.uint8)
    stats = _usable_stats()
    rgb, problem = decode_camera_image(_raw(np.zeros((24, 32, 3), np.uint8)), typestore(), IMAGE, CAMERA, stats, '/cam0/image_raw')
    assert rgb is None and problem.startswith('size_mismatch: image 32x24')
    rgb, problem = decode_camera_image(b'\x00\x01\x00\x00garbage', typestore(), IMAGE, CAMERA, stats, '/cam0/image_raw')
    assert rgb is None and problem.startswith('undecodable:')
    stats.info_problem = 'CameraInfo has NaN/inf in k, d or p'
    rgb, problem = decode_camera_image(_raw(image), typestore(), IMAGE, CAMERA, stats, '/cam0/image_raw')
    assert rgb is None and problem == ''  # the CameraInfo check already said why
    assert dict(stats.malformed) == {'size_mismatch': 1, 'undecodable': 1, 'bad_calibration': 1}
    assert stats.skipped_images() == {'size_mismatch': 1, 'undecodable': 1, 'bad_calibration': 1}
