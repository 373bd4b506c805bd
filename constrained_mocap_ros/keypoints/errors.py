"""Errors of the keypoints layer."""

from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['KeypointError']


class KeypointError(MocapError):
    """A keypoint detector, its model files or a keypoint file is missing or malformed."""
