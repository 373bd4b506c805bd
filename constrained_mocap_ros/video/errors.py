"""Errors of the video layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['VideoError']


class VideoError(MocapError):
    """A video file or image folder cannot be read or does not fit its camera.

    Messages name the camera, the file or folder and the value (a size, a frame rate, an offset).
    """
