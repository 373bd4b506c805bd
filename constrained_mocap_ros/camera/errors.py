"""Errors of the camera layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['CameraError']


class CameraError(MocapError):
    """A camera, calibration file or rig description is malformed."""
