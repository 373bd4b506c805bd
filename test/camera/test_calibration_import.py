"""Calibration formats: the Qualisys importer against the numbers of a real file, and the image-size rule."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, CameraError, look_at
from constrained_mocap_ros.camera.formats import fit_camera_to_size, import_calibration

DATA = Path(__file__).parent / 'data' / 'pose2sim_demo'
QCA = DATA / 'Calib.qca.txt'


def test_qca_matches_the_reference_numbers_of_the_file() -> None:
    rig = import_calibration(QCA, 'qca')
    assert rig.names == ['cam01', 'cam02', 'cam03', 'cam04']
    cam = rig.camera('cam01')
    assert (cam.width, cam.height) == (1088, 1920)
    # focalLengthU / 64, centerPointU / 64 - fov_video.left (left = top = 0 here)
    assert cam.fx == pytest.approx(107599.671875 / 64)
    assert cam.fy == pytest.approx(107588.828125 / 64)
    assert cam.cx == pytest.approx(34110.316406 / 64)
    assert cam.cy == pytest.approx(60680.792969 / 64)
    assert cam.distortion_model == 'plumb_bob'
    # distortion coefficients as they stand (not / 64 as Pose2Sim does; see the qca module docstring)
    np.testing.assert_allclose(cam.D, [-0.046183, 0.139983, 0.000608, 0.00069, 0.0])
    # x, y, z is the camera centre in mm; the optical axis is -(r31, r32, r33).
    np.testing.assert_allclose(cam.center, [1.4602323709212087, -1.9091590482454608, 1.8965058524092062])
    np.testing.assert_allclose(cam.optical_axis, [-0.7104002579937896, 0.5907342212870501, -0.3825762057979294])
    # Pose2Sim: world2camera = Rx(pi) @ M, M the r_ij read row by row.
    m = np.array([[0.5536380477336265, 0.8046719867383512, 0.2144479094331626],
                  [-0.4345300743838753, 0.05946489349975602, 0.8986921279821063],
                  [0.7104002579937896, -0.5907342212870501, 0.3825762057979294]])
    np.testing.assert_allclose(cam.world2camera[:3, :3], np.diag([1.0, -1.0, -1.0]) @ m)


def test_qca_cameras_look_at_the_capture_volume() -> None:
    rig = import_calibration(QCA, 'qca')
    for cam in rig:
        to_origin = -cam.center / np.linalg.norm(cam.center)
        angle = np.degrees(np.arccos(np.clip(cam.optical_axis @ to_origin, -1, 1)))
        assert angle < 25.0, (cam.name, angle)
        # the world origin (on the treadmill) projects inside every image
        assert cam.in_image(cam.project([[0.0, 0.0, 0.0]]))[0]


def test_qca_missing_file_and_missing_field_are_named(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match=r'nothere\.qca\.txt: no such file'):
        import_calibration(tmp_path / 'nothere.qca.txt', 'qca')
    broken = tmp_path / 'broken.qca.txt'
    broken.write_text(QCA.read_text().replace('focalLengthU="107599.671875" ', '', 1))
    with pytest.raises(CameraError, match=r'broken\.qca\.txt.*serial cam01.*intrinsic.*focalLengthU'):
        import_calibration(broken, 'qca')
    with pytest.raises(CameraError, match=r'unknown calibration format .*known'):
        import_calibration(QCA, 'nope')


def _camera() -> Camera:
    return Camera(name='cam', width=1088, height=1920, K=[[1680.0, 0, 533.0], [0, 1680.0, 948.0], [0, 0, 1]],
                  distortion_model='plumb_bob', D=[-0.05, 0.1, 0.0, 0.0, 0.0],
                  camera2world=look_at((3, 0, 1.5), (0, 0, 1)))


def test_uniform_scale_is_applied_and_other_mismatches_are_refused() -> None:
    cam = _camera()
    assert fit_camera_to_size(cam, 1088, 1920).camera == cam
    half = fit_camera_to_size(cam, 544, 960).camera
    assert half.fx == pytest.approx(840.0)
    assert half.cx == pytest.approx((533.0 + 0.5) * 0.5 - 0.5)
    with pytest.raises(CameraError, match=r"'cam'.*1080x1920.*1088x1920.*not a uniform scale.*--size-rule cam="):
        fit_camera_to_size(cam, 1080, 1920)
    with pytest.raises(CameraError, match=r'swapped.*rotated by 90 degrees'):
        fit_camera_to_size(cam, 1920, 1088)
    with pytest.raises(CameraError, match=r'unknown size rule'):
        fit_camera_to_size(cam, 1080, 1920, 'squash')


def test_size_rules_move_the_principal_point_or_scale_one_axis() -> None:
    cam = _camera()
    crop = fit_camera_to_size(cam, 1080, 1920, 'crop').camera
    assert (crop.cx, crop.cy, crop.fx) == (529.0, 948.0, 1680.0)
    corner = fit_camera_to_size(cam, 1080, 1920, 'crop:0,0').camera
    assert (corner.cx, corner.fx) == (533.0, 1680.0)
    stretch = fit_camera_to_size(cam, 1080, 1920, 'stretch').camera
    assert stretch.fx == pytest.approx(1680.0 * 1080 / 1088)
    assert stretch.fy == 1680.0
    # a world point lands on the same scene pixel: cropping shifts it by the offset
    point = [[0.1, 0.2, 1.1]]
    np.testing.assert_allclose(crop.project(point), cam.project(point) - [4.0, 0.0])


def test_import_fits_sizes_and_names_unknown_cameras() -> None:
    rig = import_calibration(QCA, 'qca', image_sizes={'cam01': (544, 960)}, rate_hz=60.0)
    assert rig.camera('cam01').size == (544, 960)
    assert rig.camera('cam02').size == (1088, 1920)
    assert all(c.rate_hz == 60.0 for c in rig)
    with pytest.raises(CameraError, match=r'Calib\.qca\.txt.*cam01.*1080x1920.*not a uniform scale'):
        import_calibration(QCA, 'qca', image_sizes={'cam01': (1080, 1920)})
    with pytest.raises(CameraError, match=r"unknown camera\(s\) \['cam9'\]"):
        import_calibration(QCA, 'qca', image_sizes={'cam9': (1088, 1920)})


def test_crops_must_lie_inside_the_calibrated_image() -> None:
    cam = _camera()
    with pytest.raises(CameraError, match=r'even difference'):
        fit_camera_to_size(cam, 1081, 1920, 'crop')
    with pytest.raises(CameraError, match=r"size rule 'crop:10,0'.*not inside"):
        fit_camera_to_size(cam, 1080, 1920, 'crop:10,0')
    with pytest.raises(CameraError, match=r'not inside'):
        fit_camera_to_size(cam, 1100, 1920, 'crop')  # a padded video
