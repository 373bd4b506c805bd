"""Rig files: the shipped rigs, the pose forms, validation errors, scaling and YAML round trip."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.camera import CameraError, Rig, load_rig, parse_rig
from constrained_mocap_ros.kinematics import quaternion_from_matrix

REPO = Path(__file__).resolve().parents[2]


def box_corners(x: float, y: float, z: float) -> np.ndarray:
    return np.array(list(itertools.product([-x, x], [-y, y], [0.0, z])))


@pytest.mark.parametrize(
    ('name', 'count', 'target', 'box', 'radius', 'heights'),
    [
        ('lab4', 4, (0.0, 0.0, 1.0), (0.95, 0.35, 1.95), (2.9, 3.3), (1.4, 1.65)),
        ('outdoor7', 7, (0.0, 0.0, 0.9), (0.9, 0.5, 2.5), (3.7, 4.3), (1.2, 2.2)),
    ],
)
def test_shipped_rigs(name: str, count: int, target, box, radius, heights) -> None:
    rig = load_rig(name)
    assert rig.name == name and len(rig) == count and rig.world_frame == 'world'
    assert Path(rig.source) == REPO / 'config' / 'rigs' / f'{name}.yaml'
    for cam in rig:
        assert (cam.width, cam.height, cam.rate_hz) == (640, 480, 100.0)
        assert cam.distortion_model == 'plumb_bob' and cam.has_distortion
        assert cam.frame_id == f'{cam.name}_optical'
        c = cam.center
        assert radius[0] <= np.hypot(c[0], c[1]) <= radius[1]
        assert heights[0] <= c[2] <= heights[1] + 1e-9
        # Looks at the target: it projects to the principal point.
        np.testing.assert_allclose(cam.project([target], distort=False)[0], [cam.cx, cam.cy], atol=1e-6)
        # The whole athlete/gear volume is inside every image.
        assert cam.in_image(cam.project(box_corners(*box)), margin=2).all()
        # World z up appears up in the image (v decreases).
        hi, lo = cam.project([[0.0, 0.0, 1.5], [0.0, 0.0, 0.5]])
        assert hi[1] < lo[1]


def test_rig_scaled_to_and_subset() -> None:
    rig = load_rig('outdoor7')
    small = rig.scaled_to(320, 240)
    assert all((c.width, c.height) == (320, 240) for c in small)
    np.testing.assert_allclose(small.camera('cam3').fx, rig.camera('cam3').fx / 2)
    assert rig.scaled(0.5).cameras == small.cameras
    sub = rig.subset(['cam6', 'cam1'])
    assert sub.names == ['cam6', 'cam1']
    with pytest.raises(CameraError, match="no camera 'cam9'"):
        rig.camera('cam9')


@pytest.mark.parametrize('name', ['lab4', 'outdoor7'])
def test_rig_yaml_round_trip_is_exact(name: str) -> None:
    rig = load_rig(name)
    back = parse_rig(rig.to_yaml(), source='<bag>')
    assert back.cameras == rig.cameras
    assert (back.name, back.world_frame, back.description) == (rig.name, rig.world_frame, rig.description)


def test_pose_forms_agree(tmp_path: Path) -> None:
    rig = load_rig('lab4')
    cam = rig.camera('cam1')
    pose = cam.camera2world
    quat = quaternion_from_matrix(pose[:3, :3])
    text = {
        'name': 'forms',
        'defaults': {'width': 640, 'height': 480},
        'cameras': [
            {'name': 'a', 'intrinsics': {'fx': 500, 'fy': 500, 'cx': 320, 'cy': 240},
             'camera2world': {'translation': pose[:3, 3].tolist(), 'rotation_xyzw': [round(float(q), 5) for q in quat]}},
            {'name': 'b', 'intrinsics': {'fx': 500, 'fy': 500, 'cx': 320, 'cy': 240},
             'camera2world': {'matrix': pose.tolist()}},
            {'name': 'c', 'calibration_url': 'cal.yaml', 'rate_hz': 30,
             'camera2world': {'position': [-1.778, 2.539, 1.45], 'look_at': [0, 0, 1.0], 'up': [0, 0, 1]}},
        ],
    }
    (tmp_path / 'cal.yaml').write_text((REPO / 'config' / 'cameras' / 'lab4_cam1.yaml').read_text())
    path = tmp_path / 'forms.yaml'
    path.write_text(yaml.safe_dump(text))
    forms = load_rig(path)
    for c in forms:
        np.testing.assert_allclose(c.camera2world, pose, atol=2e-5)
    assert forms.camera('a').distortion_model == 'none'
    assert forms.camera('c').rate_hz == 30.0
    np.testing.assert_array_equal(forms.camera('c').K, cam.K)


def base_rig() -> dict:
    return {
        'name': 'bad',
        'world_frame': 'world',
        'defaults': {'width': 640, 'height': 480, 'rate_hz': 100.0},
        'cameras': [
            {'name': 'cam0',
             'intrinsics': {'fx': 500.0, 'fy': 500.0, 'cx': 320.0, 'cy': 240.0,
                            'distortion_model': 'plumb_bob', 'd': [0.0] * 5},
             'camera2world': {'position': [3.0, 0.0, 1.5], 'look_at': [0.0, 0.0, 1.0]}},
        ],
    }


def _set(path: list, value):
    def edit(data: dict) -> None:
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


@pytest.mark.parametrize(
    ('edit', 'fragment'),
    [
        (_set(['cameras', 0, 'intrinsics', 'fx'], -500.0), r'cameras\[0\] \(cam0\)\.intrinsics\.fx must be positive'),
        (_set(['cameras', 0, 'intrinsics', 'd'], [0.1, 0.2]), r'intrinsics\.d: distortion_model .plumb_bob. needs 5 coefficients in D, got 2'),
        (_set(['cameras', 0, 'intrinsics', 'distortion_model'], 'fisheye'), r"intrinsics\.distortion_model: unknown distortion_model 'fisheye'"),
        (_set(['cameras', 0, 'camera2world'], {'matrix': [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}),
         r'camera2world\.matrix: rotation is not orthonormal'),
        (_set(['cameras', 0, 'camera2world'], {'translation': [0, 0, 1], 'rotation_xyzw': [0, 0, 0, 2]}),
         r'rotation_xyzw must be a unit quaternion'),
        (_set(['cameras', 0, 'camera2world'], {'position': [0, 0, 1], 'lookat': [0, 0, 0]}), 'expected position'),
        (_set(['cameras', 0, 'camera2world'], {'position': [0, 0, 3], 'look_at': [0, 0, 0]}), 'parallel to up'),
        (_set(['cameras', 0, 'width'], 0), r'\.width must be a positive integer, got 0'),
        (_set(['cameras', 0, 'rate_hz'], -1), r'\.rate_hz must be a positive number, got -1'),
        (_set(['cameras', 0, 'fov'], 60), r"unknown field\(s\) \['fov'\]"),
        (_set(['cameras', 0, 'calibration_url'], 'x.yaml'), 'exactly one of intrinsics or calibration_url'),
        (lambda d: d['cameras'][0].pop('camera2world'), 'missing field camera2world'),
        (lambda d: d['cameras'].append(dict(d['cameras'][0])), r"duplicate camera name\(s\) \['cam0'\]"),
        (_set(['cameras'], []), 'field cameras must be a non-empty list'),
        (_set(['world_frame'], ''), 'field world_frame must be a non-empty string'),
        (_set(['extrinsics'], {}), r"unknown field\(s\) \['extrinsics'\]"),
    ],
)
def test_rig_validation_names_file_field_value(tmp_path: Path, edit, fragment: str) -> None:
    data = base_rig()
    edit(data)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraError, match=fragment) as exc:
        load_rig(path)
    assert str(path) in str(exc.value)


def test_rig_calibration_file_mismatch_and_missing(tmp_path: Path) -> None:
    data = base_rig()
    cam = data['cameras'][0]
    del cam['intrinsics']
    cam['calibration_url'] = 'package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml'
    cam['width'] = 800
    path = tmp_path / 'r.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraError, match='width = 800 disagrees with width 640'):
        load_rig(path)
    cam['width'] = 640
    cam['calibration_url'] = 'file:///nonexistent/cal.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraError, match=r'calibration_url: .*cannot read .*/nonexistent/cal.yaml'):
        load_rig(path)


def test_load_rig_unknown_name() -> None:
    with pytest.raises(CameraError, match='config/rigs/nowhere.yaml: file not found'):
        load_rig('nowhere')


def test_rig_rejects_duplicates_in_code() -> None:
    cam = load_rig('lab4').cameras[0]
    with pytest.raises(CameraError, match='duplicate'):
        Rig(name='x', cameras=(cam, cam))
