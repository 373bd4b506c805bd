"""Rendering checkerboard images through a calibrated camera (test helper for the calibration tests)."""
from __future__ import annotations

import cv2
import numpy as np

from constrained_mocap_ros.camera import Camera
from constrained_mocap_ros.camera.board import Board

#: Texture resolution (px per square) and render supersampling.
TEXTURE_PX = 24
SUPERSAMPLE = 1


def board_texture(board: Board) -> tuple[np.ndarray, np.ndarray]:
    """Board texture with a one-square white margin, and the texture->board-plane homography.

    Returns:
        ``(image, texture2board)``: uint8 image; 3x3 map from texture pixels to board (x, y) in metres
        (checkerboard: origin at the first inner corner; charuco: OpenCV's frame, origin at the top-left
        outer corner).
    """
    if board.kind == 'charuco':
        s = TEXTURE_PX
        size = ((board.cols + 2) * s, (board.rows + 2) * s)
        img = board.aruco_board().generateImage(size, marginSize=s)
        scale = board.square_m / s
        # texture pixel centre u -> board x = (u + 0.5 - margin) * scale
        return img, np.array([[scale, 0, (0.5 - s) * scale], [0, scale, (0.5 - s) * scale], [0, 0, 1]])
    n_x, n_y = board.cols + 1, board.rows + 1  # squares
    s = TEXTURE_PX
    img = np.full(((n_y + 2) * s, (n_x + 2) * s), 255, np.uint8)
    for j in range(n_y):
        for i in range(n_x):
            if (i + j) % 2 == 0:
                img[(j + 1) * s:(j + 2) * s, (i + 1) * s:(i + 2) * s] = 0
    # texture pixel centre (u, v) -> board point; the first inner corner is at texture (2 s - 0.5, 2 s - 0.5)
    scale = board.square_m / s
    texture2board = np.array([[scale, 0, -(2 * s - 0.5) * scale], [0, scale, -(2 * s - 0.5) * scale], [0, 0, 1]])
    return img, texture2board


class BoardRenderer:
    """Renders a board through one camera (with its distortion); the undistortion map is computed once.

    Args:
        camera: the camera (its extrinsics are ignored).
        board: the board.
    """

    def __init__(self, camera: Camera, board: Board) -> None:
        self.camera, self.board = camera, board
        self.texture, self.texture2board = board_texture(board)
        ss = SUPERSAMPLE
        self.k_ss = np.array(camera.K)
        self.k_ss[:2] *= ss
        self.k_ss[0, 2] = (camera.cx + 0.5) * ss - 0.5
        self.k_ss[1, 2] = (camera.cy + 0.5) * ss - 0.5
        width, height = camera.width * ss, camera.height * ss
        # distorted super-sampled pixel -> undistorted normalised coordinates -> ideal super-sampled pixel
        us, vs = np.meshgrid(np.arange(width), np.arange(height))
        px = np.stack([(us.ravel() + 0.5) / ss - 0.5, (vs.ravel() + 0.5) / ss - 0.5], axis=1)
        xy = camera.undistort_pixels(px)
        self.ideal = np.stack([self.k_ss[0, 0] * xy[:, 0] + self.k_ss[0, 2], self.k_ss[1, 1] * xy[:, 1] + self.k_ss[1, 2],
                               np.ones(len(xy))], axis=1)
        self.shape = (height, width)

    def render(self, board2camera: np.ndarray, *, rng: np.random.Generator | None = None, noise: float = 2.0) -> np.ndarray:
        """Image of the board at ``board2camera`` (4x4, m): grey background, Gaussian noise if ``rng``.

        The board is printed on one side: seen from behind (its z axis pointing at the camera) only the
        background shows.

        Returns:
            shape (height, width), uint8.
        """
        normal_towards_board = float(board2camera[:3, 2] @ board2camera[:3, 3])
        texture = self.texture if normal_towards_board > 0 else np.full_like(self.texture, 128)
        plane2pixel = self.k_ss @ np.column_stack([board2camera[:3, 0], board2camera[:3, 1], board2camera[:3, 3]])
        pixel2texture = np.linalg.inv(plane2pixel @ self.texture2board)
        hom = self.ideal @ pixel2texture.T
        with np.errstate(divide='ignore', invalid='ignore'):
            map_xy = (hom[:, :2] / hom[:, 2:]).astype(np.float32).reshape(*self.shape, 2)
        map_xy[~np.isfinite(map_xy)] = -1.0
        big = cv2.remap(texture, map_xy[..., 0], map_xy[..., 1], cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=128)
        img = cv2.resize(big, (self.camera.width, self.camera.height), interpolation=cv2.INTER_AREA).astype(np.float64)
        if rng is not None:
            img += rng.normal(0.0, noise, img.shape)
        return np.clip(img, 0, 255).astype(np.uint8)


def random_board_poses(board: Board, rng: np.random.Generator, n: int, *, distance: tuple[float, float],
                       max_tilt_deg: float = 40.0, spread: float = 0.25) -> list[np.ndarray]:
    """``n`` board2camera poses: board centre ahead at ``distance`` (m), tilted up to ``max_tilt_deg``."""
    from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy

    poses = []
    centre = np.mean(board.object_points(), axis=0)
    for _ in range(n):
        z = rng.uniform(*distance)
        rot = matrix_from_rpy(np.radians([rng.uniform(-max_tilt_deg, max_tilt_deg),
                                          rng.uniform(-max_tilt_deg, max_tilt_deg), rng.uniform(-20, 20)]))
        target = np.array([rng.uniform(-spread, spread) * z, rng.uniform(-spread, spread) * z * 0.75, z])
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = target - rot @ centre
        poses.append(pose)
    return poses
