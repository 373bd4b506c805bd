"""Errors of the region-based tracker."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['RegionError']


class RegionError(MocapError):
    """A tracker configuration, initial-pose file or frame set is malformed."""
