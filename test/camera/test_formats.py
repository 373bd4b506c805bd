"""CameraInfo records and camera_calibration_parsers YAML: round trips and validation."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.camera import (
    Camera,
    CameraError,
    camera_from_info,
    camera_info_dict,
    look_at,
    read_calibration,
    resolve_url,
    write_calibration,
)

D_MODELS = {
    'none': [],
    'plumb_bob': [-0.11, 0.07, 0.0006, -0.0004, -0.012],
    'rational_polynomial': [0.35, -0.21, 0.0005, -0.0003, 0.04, 0.42, -0.18, 0.05],
}


def make_camera(model: str) -> Camera:
    rng = np.random.default_rng(7)
    fx, fy = rng.uniform(400, 600, 2)
    return Camera(
        name='side_cam',
        width=640,
        height=480,
        K=[[fx, 0.0, 319.5 + rng.normal()], [0.0, fy, 239.5 + rng.normal()], [0.0, 0.0, 1.0]],
        distortion_model=model,
        D=D_MODELS[model],
        camera2world=look_at((0.3, -3.0, 1.4), (0.0, 0.0, 1.0)),
        rate_hz=100.0,
    )


@pytest.mark.parametrize('model', sorted(D_MODELS))
def test_camera_info_round_trip(model: str) -> None:
    cam = make_camera(model)
    info = camera_info_dict(cam)
    assert len(info['k']) == 9 and len(info['r']) == 9 and len(info['p']) == 12
    assert info['header']['frame_id'] == 'side_cam_optical'
    assert (info['width'], info['height']) == (640, 480)
    np.testing.assert_array_equal(np.reshape(info['p'], (3, 4))[:, :3], cam.K)
    back = camera_from_info(info, camera2world=cam.camera2world)
    assert back.name == 'side_cam'
    if model == 'none':
        # Written as plumb_bob with zero coefficients, as ROS drivers do; same projection.
        assert info['distortion_model'] == 'plumb_bob' and info['d'] == [0.0] * 5
        pts = np.random.default_rng(0).uniform(-1, 1, (50, 3))
        np.testing.assert_allclose(back.project(pts), cam.project(pts), atol=1e-12, equal_nan=True)
    else:
        assert back == cam


def test_camera_info_from_message_object() -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    cam = make_camera('rational_polynomial')
    rec = camera_info_dict(cam)
    msg = ts.types['sensor_msgs/msg/CameraInfo'](
        header=ts.types['std_msgs/msg/Header'](
            stamp=ts.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id=rec['header']['frame_id']),
        height=rec['height'], width=rec['width'], distortion_model=rec['distortion_model'],
        d=np.array(rec['d']), k=np.array(rec['k']), r=np.array(rec['r']), p=np.array(rec['p']),
        binning_x=0, binning_y=0,
        roi=ts.types['sensor_msgs/msg/RegionOfInterest'](**rec['roi']),
    )
    assert camera_from_info(msg, camera2world=cam.camera2world) == cam


@pytest.mark.parametrize(
    ('field', 'value', 'fragment'),
    [
        ('k', [1.0] * 8, 'field k must have 9 values'),
        ('d', [0.1, 0.2], "needs 5 coefficients"),
        ('distortion_model', 'kannala_brandt', "field distortion_model 'kannala_brandt' unknown"),
        ('binning_x', 2, 'binning'),
        ('roi', {'x_offset': 10, 'y_offset': 0, 'height': 100, 'width': 100, 'do_rectify': False}, 'roi'),
    ],
)
def test_camera_info_invalid(field: str, value: object, fragment: str) -> None:
    info = camera_info_dict(make_camera('plumb_bob'))
    info[field] = value
    with pytest.raises(CameraError, match=fragment) as exc:
        camera_from_info(info, source='/side_cam/camera_info')
    assert '/side_cam/camera_info' in str(exc.value)


@pytest.mark.parametrize('model', sorted(D_MODELS))
def test_calibration_yaml_round_trip_file_url(tmp_path: Path, model: str) -> None:
    cam = make_camera(model)
    url = f'file://{tmp_path}/calib/${{NAME}}.yaml'
    path = write_calibration(url.replace('${NAME}', cam.name), cam)
    assert path == tmp_path / 'calib' / 'side_cam.yaml'
    data = yaml.safe_load(path.read_text())
    # The camera_calibration_parsers layout, key for key.
    assert list(data) == [
        'image_width', 'image_height', 'camera_name', 'camera_matrix', 'distortion_model',
        'distortion_coefficients', 'rectification_matrix', 'projection_matrix',
    ]
    assert data['camera_matrix']['rows'] == 3 and data['projection_matrix']['cols'] == 4
    calib = read_calibration(url, camera_name=cam.name)
    assert calib.source == str(path)
    back = calib.to_camera(camera2world=cam.camera2world)
    if model == 'none':
        assert back.distortion_model == 'plumb_bob' and not back.has_distortion
        np.testing.assert_array_equal(back.K, cam.K)
    else:
        assert back == cam
    np.testing.assert_array_equal(calib.R, np.eye(3))
    np.testing.assert_array_equal(calib.P[:, :3], cam.K)


def test_read_ros_written_calibration(tmp_path: Path) -> None:
    """A file as camera_calibration writes it (block style lists, its own spacing)."""
    text = """image_width: 1280
image_height: 720
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [ 1000.5, 0. , 640.2, 0. , 1001.0, 360.7, 0., 0., 1. ]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data:
    - 0.1
    - -0.2
    - 0.001
    - 0.002
    - 0.0
    - 0.05
    - 0.01
    - 0.0
rectification_matrix:
  rows: 3
  cols: 3
  data: [1., 0., 0., 0., 1., 0., 0., 0., 1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [990., 0., 640., 0., 0., 991., 360., 0., 0., 0., 1., 0.]
"""
    (tmp_path / 'ost.yaml').write_text(text)
    calib = read_calibration('ost.yaml', base_dir=tmp_path)
    assert (calib.width, calib.height, calib.camera_name) == (1280, 720, 'narrow_stereo')
    assert calib.K[0, 2] == 640.2 and calib.D.shape == (8,) and calib.P[0, 0] == 990.0
    assert calib.to_camera().distortion_model == 'rational_polynomial'


@pytest.mark.parametrize(
    ('edit', 'fragment'),
    [
        (lambda d: d.pop('camera_matrix'), "missing field 'camera_matrix'"),
        (lambda d: d.update(image_width=-3), "field 'image_width' must be a positive integer"),
        (lambda d: d.update(distortion_model='kannala'), "unknown model 'kannala'"),
        (lambda d: d['distortion_coefficients'].update(data=[0.1, 0.2, 0.3], cols=3), 'needs 5'),
        (lambda d: d['camera_matrix'].update(rows=2), 'rows x cols = 2 x 3'),
        (lambda d: d['camera_matrix']['data'].__setitem__(0, -5.0), 'focal lengths must be positive'),
    ],
)
def test_calibration_validation_names_file_and_field(tmp_path: Path, edit, fragment: str) -> None:
    path = write_calibration(tmp_path / 'c.yaml', make_camera('plumb_bob'))
    data = yaml.safe_load(path.read_text())
    edit(data)
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraError, match=fragment) as exc:
        read_calibration(path)
    assert str(path) in str(exc.value)


def test_resolve_url_forms(tmp_path: Path) -> None:
    assert resolve_url('file:///tmp/a%20b.yaml') == Path('/tmp/a b.yaml')
    assert resolve_url('rel/x.yaml', base_dir=tmp_path) == tmp_path / 'rel' / 'x.yaml'
    lab = resolve_url('package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml')
    assert lab.is_file() and lab.name == 'lab4_cam0.yaml'
    with pytest.raises(CameraError, match='file not found'):
        resolve_url('package://constrained_mocap_ros/config/cameras/missing.yaml')
    with pytest.raises(CameraError, match="unsupported scheme 'http'"):
        resolve_url('http://example.com/c.yaml')
    with pytest.raises(CameraError, match='cannot read'):
        read_calibration(tmp_path / 'nope.yaml')
