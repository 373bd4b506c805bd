"""Errors of the model layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['ModelError']


class ModelError(MocapError):
    """A model file is malformed, or a model cannot be found, analysed or exported.

    Messages name the file, the field path inside it (e.g. ``joints[3].axis``) and the value.
    """
