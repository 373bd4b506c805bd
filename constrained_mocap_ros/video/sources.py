"""Frame sources of one camera each: a V4L2 device, a video file or an image folder (no ROS import).

What ``camera_ingest`` publishes and what the tracker node reads itself with ``sources`` (its
in-process source, :mod:`constrained_mocap_ros.pipeline.video_source`): :class:`FrameSource` gives
BGR (or grey) uint8 frames and, for files and folders, their video time (:mod:`.reader`).
"""
from __future__ import annotations

import glob
import os
from typing import Any

import cv2
import numpy as np

from .errors import VideoError
from .reader import IMAGE_SUFFIXES, open_frames, video_time_ns

__all__ = ['FrameSource', 'open_source']


class FrameSource:
    """Frames (BGR uint8) from a V4L2 device, a video file or a list of image files.

    Args:
        spec: The source text (see the module docstring).
        where: Names the camera in error messages.

    Raises:
        VideoError: The source cannot be opened.
    """

    def __init__(self, spec: str, *, where: str, preload: bool = False, fps: float = 30.0) -> None:
        self.spec = spec
        self._cache: list[np.ndarray] | None = None
        self.where = where
        self.files: list[str] | None = None
        self.capture: Any = None
        self.video: Any = None
        self.index = 0
        self.kind = ''
        self.fps = float(fps)
        #: Video time (ns) of the last frame read from a file or folder.
        self.time_ns = 0
        text = spec.strip()
        if text.isdigit() or text.startswith('/dev/video'):
            self.kind = 'device'
            device: int | str = int(text) if text.isdigit() else text
            self.capture = cv2.VideoCapture(device, cv2.CAP_V4L2)
            if not self.capture.isOpened():
                msg = f'{where}: cannot open V4L2 device {text!r} (missing, busy or no permission)'
                raise VideoError(msg)
        elif os.path.isdir(text) or any(ch in text for ch in '*?['):
            self.kind = 'folder'
            pattern = os.path.join(text, '*') if os.path.isdir(text) else text
            self.files = sorted(f for f in glob.glob(pattern) if f.lower().endswith(IMAGE_SUFFIXES))
            if not self.files:
                msg = f'{where}: no image files ({", ".join(IMAGE_SUFFIXES)}) in {text!r}'
                raise VideoError(msg)
            if preload:
                self._cache = [self._imread(path) for path in self.files]
        else:
            self.kind = 'video'
            if not os.path.isfile(text):
                msg = f'{where}: source {text!r} is neither a device, a folder, a glob nor an existing video file'
                raise VideoError(msg)
            self.video = open_frames(text, where=where)
            self.fps = self.video.info.fps

    def read(self) -> np.ndarray | None:
        """Return the next frame (BGR or gray uint8), or None at the end / on a read failure."""
        if self.files is not None:
            if self.index >= len(self.files):
                return None
            path = self.files[self.index]
            self.index += 1
            self.time_ns = video_time_ns(self.index - 1, self.fps)
            if self._cache is not None:
                return self._cache[self.index - 1]
            return self._imread(path)
        if self.video is not None:
            frame = self.video.read()
            if frame is None:
                return None
            self.time_ns = frame.time_ns
            return frame.image
        ok, frame = self.capture.read()
        return frame if ok else None

    def skip(self) -> bool:
        """Go past the next frame without using it; False at the end / on a read failure.

        An image folder's file is not even read (its video time still advances); a video's frame is
        read past (its container time sets the next one's); a device's frame is grabbed, not decoded.
        """
        if self.files is not None:
            if self.index >= len(self.files):
                return False
            self.index += 1
            self.time_ns = video_time_ns(self.index - 1, self.fps)
            return True
        if self.video is not None:
            frame = self.video.read()
            if frame is None:
                return False
            self.time_ns = frame.time_ns
            return True
        return bool(self.capture.grab())

    def _imread(self, path: str) -> np.ndarray:
        frame = cv2.imread(path, cv2.IMREAD_COLOR)
        if frame is None:
            msg = f'{self.where}: cannot read image file {path!r}'
            raise VideoError(msg)
        return frame

    def rewind(self) -> None:
        """Start again at the first frame (files and folders)."""
        if self.files is not None:
            self.index = 0
        elif self.video is not None:
            self.video.rewind()

    def close(self) -> None:
        """Release the device or file."""
        if self.capture is not None:
            self.capture.release()
        if self.video is not None:
            self.video.close()


def open_source(spec: str, *, where: str, preload: bool = False, fps: float = 30.0) -> FrameSource:
    """Open one source (see :class:`FrameSource`); ``fps`` stamps image folders."""
    return FrameSource(spec, where=where, preload=preload, fps=fps)
