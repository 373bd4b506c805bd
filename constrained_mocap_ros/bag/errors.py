"""Errors of the bag layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['BagError']


class BagError(MocapError):
    """A rosbag2 file or a message in it is malformed, or a message cannot be built."""
