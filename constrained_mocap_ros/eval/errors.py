"""Errors of the evaluation layer."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['EvalError']


class EvalError(MocapError):
    """A result or ground-truth bag cannot be evaluated."""
