"""Results where users use them: TRC, MOT, C3D, BVH and CSV files from a result bag.

One :class:`~.motion.MotionTrack` (read from a bag with :func:`read_motion`) and one writer per
format in :data:`EXPORT_FORMATS`, each a :class:`MotionWriter`; gaps (lost frames) are marked as
each format expects, never filled silently.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Protocol

from .bvh import write_bvh
from .c3d_file import write_c3d
from .errors import ExportError
from .mot import OPENSIM_COORDINATES, write_mot
from .motion import MotionTrack, joint_centre_names, read_motion
from .options import ExportOptions
from .table import write_csv
from .trc import write_trc

__all__ = [
    'EXPORT_FORMATS',
    'ExportError',
    'ExportOptions',
    'MotionTrack',
    'MotionWriter',
    'OPENSIM_COORDINATES',
    'export_motion',
    'joint_centre_names',
    'read_motion',
]


class MotionWriter(Protocol):
    """Writes one take to one file and returns a one-line summary (axes, units, gaps)."""

    def __call__(self, motion: MotionTrack, path: Path, options: ExportOptions) -> str: ...


#: Format name (also the file suffix) -> writer.
EXPORT_FORMATS: dict[str, MotionWriter] = {
    'trc': write_trc,
    'mot': write_mot,
    'c3d': write_c3d,
    'bvh': write_bvh,
    'csv': write_csv,
}


def export_motion(motion: MotionTrack, fmt: str, path: str | Path, options: ExportOptions | None = None) -> str:
    """Write ``motion`` as ``fmt`` to ``path`` (written beside it under a temporary name, renamed when
    complete, so a failed export leaves no partial file).

    Raises:
        ExportError: unknown format or option, or the format cannot hold the take.
    """
    if fmt not in EXPORT_FORMATS:
        msg = f'unknown export format {fmt!r} (known: {", ".join(EXPORT_FORMATS)})'
        raise ExportError(msg)
    options = options or ExportOptions()
    if options.up not in (None, 'y', 'z') or options.units not in (None, 'm', 'mm') or options.gaps not in ('mark', 'hold'):
        msg = f'export options: up must be y|z, units m|mm, gaps mark|hold (got {options})'
        raise ExportError(msg)
    path = Path(path)
    try:
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=f'.{path.name}.') as tmp:
            partial = Path(tmp) / path.name
            summary = EXPORT_FORMATS[fmt](motion, partial, options)
            partial.replace(path)
    except OSError as err:
        msg = f'{path}: cannot write: {err}'
        raise ExportError(msg) from err
    return summary
