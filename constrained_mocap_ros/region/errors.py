"""Errors of the region-based tracker."""
from __future__ import annotations

from typing import Sequence

from constrained_mocap_ros.errors import MocapError

__all__ = ['CameraWorkerError', 'RegionError']


class RegionError(MocapError):
    """A tracker configuration, initial-pose file or frame set is malformed."""


class CameraWorkerError(RegionError):
    """A camera worker process failed (died, timed out, or raised).

    Attributes:
        names: the failed worker's cameras.
    """

    def __init__(self, message: str, names: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.names = tuple(names)
