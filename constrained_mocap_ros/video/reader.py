"""Frames of a video file or an image folder, each with its video time.

Video time (ns) of a frame is measured from the source's first frame:

* a video file: the container's presentation timestamp of the decoded frame
  (``cv2.CAP_PROP_POS_MSEC`` read after ``read()``) minus that of the first frame; a frame whose
  container time is missing or not after the previous frame's falls back to
  ``index / fps`` (counted in :attr:`FrameReader.stamp_fallbacks`), so times always increase;
* an image folder (files sorted by name) or a glob pattern: ``index / fps`` with the frame rate
  the caller gives.

Images are BGR ``uint8`` arrays of shape (H, W, 3), as OpenCV decodes them (grey images are
expanded to three channels).
"""
from __future__ import annotations

import glob
import math
import os
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from .errors import VideoError

__all__ = ['IMAGE_SUFFIXES', 'FrameReader', 'SourceInfo', 'VideoFrame', 'open_frames', 'video_time_ns']

#: File name endings of the images an image folder may hold (case-insensitive).
IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.ppm', '.pgm')

_NS_PER_S = 1_000_000_000
_NS_PER_MS = 1_000_000

Image = npt.NDArray[np.uint8]


def video_time_ns(index: int, fps: float) -> int:
    """Video time of frame ``index`` at ``fps`` frames per second (ns, rounded)."""
    return round(index * _NS_PER_S / fps)


class SourceInfo(NamedTuple):
    """What a frame source delivers.

    Attributes:
        path: the file, folder or glob pattern.
        kind: ``'video'`` or ``'folder'``.
        width: frame width (px), of the first decoded frame.
        height: frame height (px).
        fps: frame rate (Hz): the container's for a video, the caller's for a folder.
        frame_count: frames in the source (a folder's file count; the container's count for a
            video, which may be approximate), or None when unknown.
    """

    path: str
    kind: str
    width: int
    height: int
    fps: float
    frame_count: int | None


class VideoFrame(NamedTuple):
    """One decoded frame.

    Attributes:
        index: frame number in the source (0 = first frame of the file or folder).
        time_ns: video time (ns since the source's first frame; see the module docstring).
        image: shape (H, W, 3), uint8, BGR.
    """

    index: int
    time_ns: int
    image: Image


class FrameReader:
    """Sequential frames of a video file, an image folder or a glob pattern of images.

    Args:
        path: a video file (anything OpenCV's FFmpeg back-end opens), a folder of images
            (:data:`IMAGE_SUFFIXES`, sorted by name) or a glob pattern.
        fps: frame rate (Hz) of an image folder (required there); for a video it is used only
            when the container states none.
        where: names the camera in error messages (e.g. ``'camera cam01'``).

    Raises:
        VideoError: the source does not exist, cannot be decoded, holds no frame, or has no
            frame rate.
    """

    def __init__(self, path: str | Path, *, fps: float | None = None, where: str = '') -> None:
        text = str(path)
        self.where = f'{where}: ' if where else ''
        self.path = text
        self._capture: Any = None
        self._files: list[str] | None = None
        self._next = 0
        self._first_ms: float | None = None
        self._last_ns = -1
        self._pending: Image | None = None
        #: Frames whose container time was missing or not increasing and got ``index / fps``.
        self.stamp_fallbacks = 0
        if os.path.isdir(text) or any(ch in text for ch in '*?['):
            kind = 'folder'
            pattern = os.path.join(text, '*') if os.path.isdir(text) else text
            self._files = sorted(f for f in glob.glob(pattern) if f.lower().endswith(IMAGE_SUFFIXES))
            if not self._files:
                msg = f'{self.where}no image files ({", ".join(IMAGE_SUFFIXES)}) in {text!r}'
                raise VideoError(msg)
            if fps is None:
                msg = f'{self.where}image folder {text!r} needs a frame rate (fps) to stamp its frames'
                raise VideoError(msg)
            rate = float(fps)
            count: int | None = len(self._files)
            first = self._imread(self._files[0])
        else:
            kind = 'video'
            if not os.path.isfile(text):
                msg = f'{self.where}video {text!r} does not exist (nor is it an image folder or a glob pattern)'
                raise VideoError(msg)
            self._capture = cv2.VideoCapture(text)
            if not self._capture.isOpened():
                msg = f'{self.where}OpenCV cannot open video {text!r} (unsupported codec or container?)'
                raise VideoError(msg)
            rate = float(self._capture.get(cv2.CAP_PROP_FPS) or 0.0)
            if not (math.isfinite(rate) and rate > 0):
                if fps is None:
                    msg = f'{self.where}video {text!r} states no frame rate; give one (fps)'
                    raise VideoError(msg)
                rate = float(fps)
            frames = int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            count = frames if frames > 0 else None
            ok, first = self._capture.read()
            if not ok or first is None:
                msg = f'{self.where}video {text!r} has no decodable frame'
                raise VideoError(msg)
            first = self._bgr(first)
            self._pending = first
        if not (math.isfinite(rate) and rate > 0):
            msg = f'{self.where}{text!r}: frame rate must be positive, got {fps!r}'
            raise VideoError(msg)
        height, width = first.shape[:2]
        self.info = SourceInfo(text, kind, int(width), int(height), rate, count)

    # -- reading --------------------------------------------------------------------------------

    @staticmethod
    def _bgr(image: Image) -> Image:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image

    def _imread(self, path: str) -> Image:
        image = cv2.imread(path, cv2.IMREAD_COLOR)
        if image is None:
            msg = f'{self.where}cannot read image file {path!r}'
            raise VideoError(msg)
        return image

    def _time_ns(self, index: int, container_ms: float | None) -> int:
        """Video time of frame ``index``; container time when usable, else ``index / fps``."""
        stamp = -1
        if container_ms is not None and math.isfinite(container_ms) and container_ms >= 0:
            if self._first_ms is None:
                self._first_ms = container_ms
            stamp = round((container_ms - self._first_ms) * _NS_PER_MS)
        if stamp <= self._last_ns:
            fallback = video_time_ns(index, self.info.fps)
            stamp = fallback if fallback > self._last_ns else self._last_ns + video_time_ns(1, self.info.fps)
            if self._files is None:
                self.stamp_fallbacks += 1
        self._last_ns = stamp
        return stamp

    def read(self) -> VideoFrame | None:
        """The next frame, or None at the end of the source."""
        index = self._next
        if self._files is not None:
            if index >= len(self._files):
                return None
            image = self._imread(self._files[index])
            self._next += 1
            return VideoFrame(index, self._time_ns(index, None), self._bgr(image))
        if self._pending is not None:
            image, self._pending = self._pending, None
        else:
            ok, image = self._capture.read()
            if not ok or image is None:
                return None
            image = self._bgr(image)
        self._next += 1
        return VideoFrame(index, self._time_ns(index, float(self._capture.get(cv2.CAP_PROP_POS_MSEC))), image)

    def skip(self, count: int) -> int:
        """Read past ``count`` frames (their times still set the time origin); returns how many."""
        done = 0
        while done < count and self.read() is not None:
            done += 1
        return done

    def rewind(self) -> None:
        """Start again at the first frame (video times start again at 0)."""
        self._next = 0
        self._first_ms = None
        self._last_ns = -1
        if self._capture is not None:
            self._pending = None
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, 0)

    def __iter__(self) -> Iterator[VideoFrame]:
        """Frames until the end of the source."""
        while (frame := self.read()) is not None:
            yield frame

    # -- lifecycle ------------------------------------------------------------------------------

    def close(self) -> None:
        """Release the video file."""
        if self._capture is not None:
            self._capture.release()
            self._capture = None

    def __enter__(self) -> FrameReader:
        """Use as a context manager."""
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        """Close on leaving the context."""
        self.close()


def open_frames(path: str | Path, *, fps: float | None = None, where: str = '') -> FrameReader:
    """Open a video file, image folder or glob pattern (see :class:`FrameReader`)."""
    return FrameReader(path, fps=fps, where=where)
