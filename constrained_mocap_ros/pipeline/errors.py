"""Error class of the pipeline package."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['PipelineError']


class PipelineError(MocapError):
    """A bad node parameter, or tracking inputs (model, rig, cameras, initial pose) that do not fit."""
