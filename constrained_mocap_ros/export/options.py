"""What every exporter is told: axes, units, what to do with gaps."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ['ExportOptions']


@dataclass(frozen=True)
class ExportOptions:
    """Options of one export.

    Attributes:
        up: ``'z'`` keeps the package's world (REP 103, z up); ``'y'`` turns it to Y up
            (x forward, y up, z right: OpenSim, Pose2Sim TRC, BVH). None: the format's default.
        units: ``'m'`` or ``'mm'`` for positions. None: the format's default.
        gaps: ``'mark'`` writes each gap the way the format marks a missing value; ``'hold'``
            repeats the last valid frame (BVH has no missing-value mark, so it needs ``hold``
            or refuses a take with gaps).
    """

    up: str | None = None
    units: str | None = None
    gaps: str = 'mark'
