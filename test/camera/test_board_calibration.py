"""Checkerboard detection and intrinsic calibration on rendered images of known cameras."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from calib_boards import BoardRenderer, random_board_poses

from constrained_mocap_ros.camera import Camera, CameraError
from constrained_mocap_ros.camera.board import Board, BoardPoints, calibrate_intrinsics, detect_board, find_board, parse_board

BOARD = Board(8, 6, 0.03)
PINHOLE = Camera(name='lab', width=480, height=360, K=[[450.0, 0, 242.5], [0, 449.0, 176.0], [0, 0, 1]],
                 distortion_model='plumb_bob', D=[-0.2, 0.08, 0.001, -0.0008, 0.0])
FISHEYE = Camera(name='fish', width=640, height=480, K=[[260.0, 0, 322.5], [0, 259.0, 236.0], [0, 0, 1]],
                 distortion_model='equidistant', D=[0.05, -0.02, 0.01, -0.003])


def _views(camera: Camera, seed: int, n: int, **pose_kw) -> list[tuple[str, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    renderer = BoardRenderer(camera, BOARD)
    return [(f'view{i}', renderer.render(pose, rng=rng), pose)
            for i, pose in enumerate(random_board_poses(BOARD, rng, n, **pose_kw))]


@pytest.fixture(scope='module')
def pinhole_views() -> list[tuple[str, np.ndarray, np.ndarray]]:
    return _views(PINHOLE, 0, 12, distance=(0.45, 0.8))


def test_detected_corners_are_where_the_camera_projects_them(pinhole_views) -> None:
    for _, image, pose in pinhole_views[:4]:
        corners = detect_board(image, BOARD)
        assert corners is not None
        truth = PINHOLE.camera_to_pixels(BOARD.object_points() @ pose[:3, :3].T + pose[:3, 3]).pixels
        assert np.max(np.linalg.norm(corners - truth, axis=1)) < 0.25
    assert detect_board(np.full((360, 480), 128, np.uint8), BOARD) is None


def test_plumb_bob_calibration_recovers_k(pinhole_views) -> None:
    detections = [find_board(img, BOARD, s) for s, img, _ in pinhole_views]
    result = calibrate_intrinsics(detections, PINHOLE.size, fix_k3=True, name='lab')
    cam = result.camera
    # bounds: focal lengths within 0.5 %, principal point within 2 px, k1 within 0.01, RMS under 0.3 px
    assert cam.fx == pytest.approx(PINHOLE.fx, rel=5e-3)
    assert cam.fy == pytest.approx(PINHOLE.fy, rel=5e-3)
    assert abs(cam.cx - PINHOLE.cx) < 2.0 and abs(cam.cy - PINHOLE.cy) < 2.0
    assert abs(cam.D[0] - PINHOLE.D[0]) < 0.01
    assert result.rms_px < 0.3
    # the uncertainties are real and cover the error at 5 sigma
    assert 0 < result.std['fx'] < 5.0 and abs(cam.fx - PINHOLE.fx) < 5 * result.std['fx'] + 0.5
    assert len(result.views) == 12 and all(v.rms_px < 0.5 for v in result.views)
    assert not any('principal point' in w for w in result.warnings)
    assert 'reprojection RMS' in result.report() and 'fx = ' in result.report() and '+-' in result.report()


def test_fisheye_calibration_recovers_k() -> None:
    views = _views(FISHEYE, 1, 12, distance=(0.25, 0.5), spread=0.6)
    detections = [p for s, img, _ in views if (p := find_board(img, BOARD, s)) is not None]
    assert len(detections) >= 10
    result = calibrate_intrinsics(detections, FISHEYE.size, model='equidistant')
    cam = result.camera
    assert cam.distortion_model == 'equidistant'
    assert cam.fx == pytest.approx(FISHEYE.fx, rel=1e-2) and cam.fy == pytest.approx(FISHEYE.fy, rel=1e-2)
    assert abs(cam.cx - FISHEYE.cx) < 3.0 and abs(cam.cy - FISHEYE.cy) < 3.0
    assert result.rms_px < 0.3
    # inside the field the boards covered (40 degrees off axis) the model maps rays within a pixel
    ray = np.array([[np.sin(np.radians(40)), 0.0, np.cos(np.radians(40))]])
    assert np.linalg.norm(cam.camera_to_pixels(ray).pixels - FISHEYE.camera_to_pixels(ray).pixels) < 1.0


def test_flat_views_warn_that_the_principal_point_is_unconstrained() -> None:
    views = _views(PINHOLE, 2, 5, distance=(0.6, 0.7), max_tilt_deg=4.0, spread=0.05)
    detections = [find_board(img, BOARD, s) for s, img, _ in views]
    result = calibrate_intrinsics(detections, PINHOLE.size, fix_k3=True)
    assert any('within' in w and 'facing the camera' in w for w in result.warnings)
    assert any('only 5 views' in w for w in result.warnings)


def test_board_text_and_too_few_views_are_refused() -> None:
    assert parse_board('checkerboard:4x7:0.06') == Board(4, 7, 0.06)
    for text, fragment in [('aruco:5x7:0.04', 'expected checkerboard'), ('checkerboard:4x7:60', 'in metres'),
                           ('checkerboard:4by7:0.06', 'two integers'), ('checkerboard:1x7:0.06', 'at least 2x2')]:
        with pytest.raises(CameraError, match=fragment):
            parse_board(text)
    if hasattr(getattr(cv2, 'aruco', None), 'CharucoDetector'):
        assert parse_board('charuco:7x5:0.04:0.03') == Board(7, 5, 0.04, kind='charuco', marker_m=0.03)
        for text, fragment in [('charuco:5x7:0.04', 'expected charuco:COLSxROWS'),
                               ('charuco:5x7:0.04:0.05', 'MARKER_M < SQUARE_M'),
                               ('charuco:5x7:0.04:0.03:DICT_9X9', 'unknown ArUco dictionary')]:
            with pytest.raises(CameraError, match=fragment):
                parse_board(text)
    with pytest.raises(CameraError, match=r'found in 2 image\(s\); need at least 3'):
        calibrate_intrinsics([BoardPoints('a', BOARD.object_points(), np.zeros((48, 2)))] * 2, (480, 360))


def test_charuco_calibration_recovers_k_from_partial_views() -> None:
    if not hasattr(getattr(cv2, 'aruco', None), 'CharucoDetector'):  # OpenCV < 4.7 (the floor versions)
        with pytest.raises(CameraError, match=r'ChArUco boards need OpenCV >= 4\.7'):
            parse_board('charuco:7x5:0.04:0.03')
        return
    board = parse_board('charuco:7x5:0.04:0.03')
    rng = np.random.default_rng(6)
    renderer = BoardRenderer(PINHOLE, board)
    views, partial = [], 0
    for i, pose in enumerate(random_board_poses(board, rng, 12, distance=(0.3, 0.55), spread=0.45)):
        found = find_board(renderer.render(pose, rng=rng), board, f'view{i}')
        if found is None:
            continue
        truth = PINHOLE.camera_to_pixels(found.object_points @ pose[:3, :3].T + pose[:3, 3]).pixels
        assert np.max(np.linalg.norm(found.pixels - truth, axis=1)) < 1.0  # ids give the right points (a square is ~20 px)
        partial += len(found.pixels) < len(board.object_points())
        views.append(found)
    assert len(views) >= 9 and partial >= 1, (len(views), partial)
    result = calibrate_intrinsics(views, PINHOLE.size, fix_k3=True)
    assert result.camera.fx == pytest.approx(PINHOLE.fx, rel=5e-3)
    assert abs(result.camera.cx - PINHOLE.cx) < 2.0 and abs(result.camera.cy - PINHOLE.cy) < 2.0
    assert result.rms_px < 0.3
