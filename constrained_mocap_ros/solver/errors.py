"""Errors of the pose solver."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['SolverError']


class SolverError(MocapError):
    """Solver input or configuration is malformed (shapes, negative weights, unknown names, bad options)."""
