"""Errors of the tracker initialisation."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['PoseInitError']


class PoseInitError(MocapError):
    """An initial pose cannot be built: bad pixel points, an unknown landmark, camera or joint."""
