"""The fisheye (equidistant) camera model against cv2.fisheye, and ray round trips at wide angles."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, CameraError, camera_from_info, camera_info_dict, look_at

FISHEYE_D = [0.08, -0.03, 0.012, -0.004]


def fisheye_camera() -> Camera:
    return Camera(name='fish', width=1280, height=960, K=[[360.0, 0, 641.3], [0, 359.2, 478.9], [0, 0, 1]],
                  distortion_model='equidistant', D=FISHEYE_D, camera2world=look_at((2.0, -1.0, 1.2), (0, 0, 1)))


def wide_points(cam: Camera, rng: np.random.Generator, n: int = 400, max_angle_deg: float = 80.0) -> np.ndarray:
    """World points up to ``max_angle_deg`` off the optical axis, 0.5..5 m away."""
    angle = np.radians(rng.uniform(0, max_angle_deg, n))
    azimuth = rng.uniform(0, 2 * np.pi, n)
    dist = rng.uniform(0.5, 5.0, n)
    dirs = np.stack([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth), np.cos(angle)], axis=1)
    pc = dirs * dist[:, None]
    return pc @ cam.camera2world[:3, :3].T + cam.camera2world[:3, 3]


def test_fisheye_projection_agrees_with_cv2_fisheye() -> None:
    rng = np.random.default_rng(3)
    cam = fisheye_camera()
    pts = wide_points(cam, rng)
    rvec, _ = cv2.Rodrigues(cam.world2camera[:3, :3])
    ref, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), rvec, cam.world2camera[:3, 3], cam.K, cam.D)
    np.testing.assert_allclose(cam.project(pts), ref.reshape(-1, 2), atol=1e-8)
    # at 80 degrees off axis a pinhole would be far outside; the fisheye keeps it near the image
    assert np.max(np.abs(cam.project(pts, distort=False) - cam.project(pts))) > 500.0
    # the optical axis maps to the principal point
    np.testing.assert_allclose(cam.project(cam.center[None] + cam.optical_axis[None]), [[cam.cx, cam.cy]])


def test_fisheye_pixel_rays_round_trip_at_wide_angles() -> None:
    rng = np.random.default_rng(4)
    cam = fisheye_camera()
    pts = wide_points(cam, rng, max_angle_deg=75.0)
    pixels = cam.project(pts)
    origins, dirs = cam.pixel_rays(pixels)
    expected = (pts - cam.center) / np.linalg.norm(pts - cam.center, axis=1, keepdims=True)
    np.testing.assert_allclose(dirs, expected, atol=1e-9)
    np.testing.assert_allclose(cam.project(origins + 2.0 * dirs), pixels, atol=1e-6)


def test_fisheye_needs_four_coefficients_and_survives_camera_info() -> None:
    with pytest.raises(CameraError, match=r"'equidistant' needs 4 coefficients"):
        Camera(name='fish', width=64, height=48, K=np.eye(3), distortion_model='equidistant', D=[0.1, 0.0, 0.0])
    cam = fisheye_camera()
    info = camera_info_dict(cam)
    assert info['distortion_model'] == 'equidistant' and len(info['d']) == 4
    back = camera_from_info(info, name='fish', camera2world=cam.camera2world)
    np.testing.assert_array_equal(back.D, cam.D)
    assert back.distortion_model == 'equidistant'
