"""Errors of constrained_mocap_ros.

Every subpackage has its own ``errors.py`` with one class derived from
:class:`MocapError`; the ``constrained-mocap`` command turns any :class:`MocapError`
into a one-line message and exit status 1.
"""

from __future__ import annotations

__all__ = ['MocapError']


class MocapError(Exception):
    """Base class of every error this package raises."""
