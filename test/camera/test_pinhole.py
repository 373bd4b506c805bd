"""Camera projection against OpenCV, back-projection round trips, Plücker lines, resizing."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, CameraError, look_at

D_MODELS = {
    'none': [],
    'plumb_bob': [-0.11, 0.07, 0.0006, -0.0004, -0.012],
    'rational_polynomial': [0.35, -0.21, 0.0005, -0.0003, 0.04, 0.42, -0.18, 0.05],
}


def make_camera(model: str = 'plumb_bob', position=(2.5, 1.7, 1.5)) -> Camera:
    return Camera(
        name='cam0',
        width=640,
        height=480,
        K=[[471.3, 0.0, 321.7], [0.0, 469.8, 238.4], [0.0, 0.0, 1.0]],
        distortion_model=model,
        D=D_MODELS[model],
        camera2world=look_at(position, (0.0, 0.0, 1.0)),
    )


def points_in_view(camera: Camera, rng: np.random.Generator, n: int = 500) -> np.ndarray:
    """World points whose ideal projection lies inside the image, at depths 1..6 m."""
    u = rng.uniform(0, camera.width - 1, n)
    v = rng.uniform(0, camera.height - 1, n)
    z = rng.uniform(1.0, 6.0, n)
    xc = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], axis=1)
    return xc @ camera.camera2world[:3, :3].T + camera.camera2world[:3, 3]


@pytest.mark.parametrize('model', sorted(D_MODELS))
def test_project_agrees_with_cv2(model: str) -> None:
    rng = np.random.default_rng(1)
    cam = make_camera(model)
    pts = points_in_view(cam, rng)
    rvec, _ = cv2.Rodrigues(cam.world2camera[:3, :3])
    ref, _ = cv2.projectPoints(pts, rvec, cam.world2camera[:3, 3], cam.K, cam.D)
    pixels = cam.project(pts)
    assert pixels.shape == (len(pts), 2)
    np.testing.assert_allclose(pixels, ref.reshape(-1, 2), atol=1e-9)
    if model != 'none':
        # Distortion is not negligible: the ideal pinhole projection is elsewhere.
        assert np.max(np.abs(cam.project(pts, distort=False) - pixels)) > 1.0


def test_depth_and_in_front_mask() -> None:
    cam = make_camera()
    ahead = cam.center + 2.0 * cam.optical_axis
    behind = cam.center - 2.0 * cam.optical_axis
    proj = cam.project_with_depth(np.stack([ahead, behind]))
    np.testing.assert_allclose(proj.depth, [2.0, -2.0], atol=1e-12)
    assert proj.in_front.tolist() == [True, False]
    assert np.all(np.isfinite(proj.pixels[0])) and np.all(np.isnan(proj.pixels[1]))
    # The optical axis projects to the principal point.
    np.testing.assert_allclose(proj.pixels[0], [cam.cx, cam.cy], atol=1e-9)
    assert cam.in_image(proj.pixels).tolist() == [True, False]
    np.testing.assert_allclose(cam.world_to_camera(ahead[None]), [[0.0, 0.0, 2.0]], atol=1e-12)


def test_optical_frame_convention() -> None:
    """x right, y down: a point right of the axis (as seen) has u > cx, one above has v < cy."""
    cam = Camera('c', 640, 480, np.diag([500.0, 500.0, 1.0]) + [[0, 0, 320], [0, 0, 240], [0, 0, 0]],
                 camera2world=look_at((3.0, 0.0, 1.0), (0.0, 0.0, 1.0)))
    # Camera at +x looking towards -x: world +y is to the viewer's right, +z is up.
    right, up = cam.project([[0.0, 0.5, 1.0], [0.0, 0.0, 1.5]])
    assert right[0] > 320 and abs(right[1] - 240) < 1e-9
    assert up[1] < 240 and abs(up[0] - 320) < 1e-9
    assert cam.frame_id == 'c_optical'


@pytest.mark.parametrize('model', sorted(D_MODELS))
def test_ray_round_trip(model: str) -> None:
    rng = np.random.default_rng(2)
    cam = make_camera(model)
    pts = points_in_view(cam, rng)
    origins, dirs = cam.pixel_rays(cam.project(pts))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(origins, np.broadcast_to(cam.center, origins.shape), atol=1e-12)
    # The ray passes through the original point, in front of the camera.
    offset = pts - origins
    dist = np.linalg.norm(np.cross(offset, dirs), axis=1)
    assert dist.max() < 1e-7
    assert np.all(np.einsum('ij,ij->i', offset, dirs) > 0)


def test_plucker_lines_contain_points() -> None:
    rng = np.random.default_rng(3)
    cam = make_camera('plumb_bob')
    pts = points_in_view(cam, rng, n=200)
    n, m = cam.plucker_lines(cam.project(pts))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(m, np.cross(cam.center, n), atol=1e-12)
    # Paper eq. 5: x x n - m = 0 for points on the line.
    assert np.abs(np.cross(pts, n) - m).max() < 1e-7
    # A point 0.1 m off the line along a perpendicular is 0.1 m away.
    perp = np.cross(n, [0.0, 0.0, 1.0])
    perp /= np.linalg.norm(perp, axis=1, keepdims=True)
    off = pts + 0.1 * perp
    np.testing.assert_allclose(np.linalg.norm(np.cross(off, n) - m, axis=1), 0.1, atol=1e-7)


def test_resized_matches_cv2_resize_pixel_centres() -> None:
    cam = make_camera('plumb_bob')
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    pts = points_in_view(cam, np.random.default_rng(4), n=100)
    # cv2.resize maps pixel centres u' = (u + 0.5) * s - 0.5.
    np.testing.assert_allclose(half.project(pts), (cam.project(pts) + 0.5) * 0.5 - 0.5, atol=1e-9)
    odd = cam.resized(400, 300)
    sx, sy = 400 / 640, 300 / 480
    expect = (cam.project(pts) + 0.5) * [sx, sy] - 0.5
    np.testing.assert_allclose(odd.project(pts), expect, atol=1e-9)
    np.testing.assert_array_equal(odd.D, cam.D)
    np.testing.assert_array_equal(odd.camera2world, cam.camera2world)


def test_cropped_shifts_the_principal_point_as_slicing_shifts_pixels() -> None:
    cam = make_camera('rational_polynomial')
    crop = cam.cropped(100, 40, 320, 240)
    assert (crop.width, crop.height) == (320, 240)
    pts = points_in_view(cam, np.random.default_rng(6), n=100)
    # image[40:280, 100:420]: pixel (u, v) of the full image is (u - 100, v - 40) of the crop.
    np.testing.assert_allclose(crop.project(pts), cam.project(pts) - [100, 40], atol=1e-9)
    np.testing.assert_array_equal(crop.D, cam.D)
    np.testing.assert_array_equal(crop.camera2world, cam.camera2world)
    # Crop then resize, as camera_ingest's roi and resize parameters do.
    both = cam.cropped(100, 40, 320, 240).resized(160, 120)
    np.testing.assert_allclose(both.project(pts), (cam.project(pts) - [100, 40] + 0.5) * 0.5 - 0.5, atol=1e-9)
    for bad in ((-1, 0, 10, 10), (0, 0, 0, 10), (600, 0, 41, 10), (0, 400, 10, 81)):
        with pytest.raises(CameraError, match='is not inside the 640x480 image'):
            cam.cropped(*bad)


def test_world2camera_inverse_and_immutability() -> None:
    cam = make_camera()
    np.testing.assert_allclose(cam.world2camera @ cam.camera2world, np.eye(4), atol=1e-12)
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0
    assert cam == make_camera()
    assert cam != make_camera(position=(2.5, 1.7, 1.6))


@pytest.mark.parametrize(
    ('changes', 'fragment'),
    [
        ({'K': [[-400.0, 0, 320], [0, 400, 240], [0, 0, 1]]}, 'focal lengths'),
        ({'K': [[400.0, 1.0, 320], [0, 400, 240], [0, 0, 1]]}, 'no skew'),
        ({'D': [0.1, 0.0, 0.0]}, 'needs 5 coefficients'),
        ({'distortion_model': 'fisheye'}, "unknown distortion_model 'fisheye'"),
        ({'width': 0}, 'width must be a positive integer'),
        ({'name': '0cam'}, 'ROS name token'),
        ({'camera2world': np.diag([1.0, 1.0, 2.0, 1.0])}, 'not orthonormal'),
        ({'camera2world': np.diag([1.0, 1.0, -1.0, 1.0])}, 'reflection'),
        ({'rate_hz': 0.0}, 'rate_hz must be positive'),
    ],
)
def test_invalid_camera_raises(changes: dict, fragment: str) -> None:
    with pytest.raises(CameraError, match=fragment):
        make_camera().replace(**changes)


def test_look_at_degenerate() -> None:
    with pytest.raises(CameraError, match='parallel'):
        look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
