"""Errors of the kinematics layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['KinematicsError']


class KinematicsError(MocapError):
    """A kinematic tree or pose is malformed."""
