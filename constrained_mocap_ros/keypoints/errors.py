"""Errors of the keypoint layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['KeypointError']


class KeypointError(MocapError):
    """Keypoint input is malformed or cannot be used: a JSON file, a keypoint map, a detector name.

    Messages name the file, the field (e.g. ``keypoints.left_knee.segment``) and the value.
    """
