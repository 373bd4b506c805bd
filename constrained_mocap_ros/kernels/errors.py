"""Errors of the kernel selection."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['KernelError']


class KernelError(MocapError):
    """An unknown ``kernels`` value, or ``kernels = numba`` where numba cannot be imported."""
