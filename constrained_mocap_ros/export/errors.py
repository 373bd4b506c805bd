"""Errors of the export package."""
from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['ExportError']


class ExportError(MocapError):
    """A result cannot be exported: no poses, a gap the format cannot mark, an unwritable file."""
