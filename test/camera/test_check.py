"""calib check drawing and triangulation of picked points on a synthetic rig."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import CameraError, load_rig
from constrained_mocap_ros.camera.check import CheckStyle, check_sheet, draw_check, triangulate_picks
from constrained_mocap_ros.camera.triangulation import triangulate


def test_triangulation_of_exact_pixels_is_exact_and_noise_shows_as_error() -> None:
    rig = load_rig('lab4')
    point = np.array([0.2, -0.1, 1.3])
    pixels = [cam.project(point[None])[0] for cam in rig]
    exact = triangulate(list(rig), pixels)
    np.testing.assert_allclose(exact.point, point, atol=1e-9)
    assert np.max(exact.errors) < 1e-6
    moved = [pixels[0] + [6.0, 0.0], *pixels[1:]]
    noisy = triangulate(list(rig), moved)
    assert 1.0 < noisy.errors[0] < 6.0 and np.all(noisy.errors[1:] > 0.1)
    with pytest.raises(CameraError, match='at least 2 views'):
        triangulate([rig.cameras[0]], pixels[:1])


def test_picks_need_two_known_cameras() -> None:
    rig = load_rig('lab4')
    with pytest.raises(CameraError, match=r"point P1: needs pixels in at least two cameras, got \['cam0'\]"):
        triangulate_picks(rig, [{'cam0': (300.0, 200.0)}])
    with pytest.raises(CameraError, match=r"no camera 'cam9'"):
        triangulate_picks(rig, [{'cam0': (300.0, 200.0), 'cam9': (1.0, 2.0)}])


def test_draw_check_marks_the_origin_the_grid_and_the_other_cameras() -> None:
    rig = load_rig('lab4')
    cam = rig.camera('cam0')
    blank = np.zeros((cam.height, cam.width, 3), np.uint8)
    point = np.array([0.0, 0.3, 1.0])
    picks = triangulate_picks(rig, [{c.name: tuple(c.project(point[None])[0]) for c in rig.cameras[:3]}])
    drawn = draw_check(blank, cam, rig, points=picks, style=CheckStyle(grid_half_size_m=1.0))
    assert drawn.shape == blank.shape and not np.array_equal(drawn, blank)
    u, v = np.round(cam.project([[0.0, 0.0, 0.0]])[0]).astype(int)
    assert drawn[v - 3:v + 4, u - 3:u + 4].any()  # the axes start at the projected origin
    assert cam.in_image(cam.project([[-1.0, -1.0, 0.0]]))[0]
    corner = np.round(cam.project([[-1.0, -1.0, 0.0]])[0]).astype(int)
    assert drawn[corner[1] - 2:corner[1] + 3, corner[0] - 2:corner[0] + 3].any()  # a grid corner
    far = np.round(cam.project([[0.0, 0.0, 1.8]])[0]).astype(int)
    assert not drawn[far[1] - 2:far[1] + 3, far[0] - 2:far[0] + 3].any()  # nothing drawn in empty space
    sheet = check_sheet([drawn, drawn], height=240)
    assert sheet.shape[1] == 2 * 320 and sheet.shape[0] > 240
    with pytest.raises(CameraError, match=r"image is 320x240 but the calibration is 640x480.*--video-size"):
        draw_check(np.zeros((240, 320, 3), np.uint8), cam, rig)
