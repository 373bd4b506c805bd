"""Small test videos and image folders written with OpenCV (for the ingest and pose tests)."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

FPS = 25.0
SIZE = (80, 60)  # W, H of the test videos and of the test rig


def frame_image(k: int, size: tuple[int, int] = SIZE) -> np.ndarray:
    """BGR frame whose mean brightness encodes its index (survives MJPG compression)."""
    w, h = size
    img = np.full((h, w, 3), 20 + 20 * k, np.uint8)
    cv2.rectangle(img, (5 + 3 * k, 5), (25 + 3 * k, 30), (255, 255, 255), -1)
    return img


def frame_index(rgb: np.ndarray) -> int:
    """Inverse of :func:`frame_image` (brightness outside the white box)."""
    return round((float(np.median(rgb[40:, :, 0])) - 20) / 20)


def write_video(path: Path, n: int, *, size: tuple[int, int] = SIZE, fps: float = FPS) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), fps, size)
    assert writer.isOpened()
    for k in range(n):
        writer.write(frame_image(k, size))
    writer.release()
    return path


def write_folder(path: Path, n: int) -> Path:
    path.mkdir()
    for k in range(n):
        cv2.imwrite(str(path / f'img_{k:04d}.png'), frame_image(k))
    return path
