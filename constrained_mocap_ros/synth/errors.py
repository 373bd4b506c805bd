"""Errors of the synthetic-data layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['SynthError']


class SynthError(MocapError):
    """A synthetic scene, motion or render request is malformed (bad name, size or option)."""
