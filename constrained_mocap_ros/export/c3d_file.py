"""C3D (biomechanics labs' binary format) through the ``c3d`` library (pure Python, MIT).

Points: the joint centres and constraint points of :func:`.trc.trc_markers`, labelled, at the
take's rate, in millimetres (``POINT:UNITS`` = mm) unless ``units='m'``; Z up (the lab
convention of C3D files, ``POINT:X_SCREEN``/``Y_SCREEN`` = +X/+Z) unless ``up='y'``. A point in a lost
frame is written invalid the way C3D marks it: residual -1 (readers such as ezc3d then give NaN).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .errors import ExportError
from .motion import MotionTrack
from .options import ExportOptions
from .trc import trc_markers

__all__ = ['write_c3d']

#: C3D point labels are at most this long in the classic parameter section.
LABEL_LENGTH = 30


def write_c3d(motion: MotionTrack, path: Path, options: ExportOptions) -> str:
    """Write ``path``; returns a one-line summary."""
    try:
        import c3d
    except ImportError as err:  # an optional extra in a ROS install
        msg = "C3D export needs the 'c3d' package (pip install c3d)"
        raise ExportError(msg) from err
    up = options.up or 'z'
    units = options.units or 'mm'
    names, pos = trc_markers(motion, up)
    long = [n for n in names if len(n) > LABEL_LENGTH]
    if long:
        msg = f'{path}: C3D point labels longer than {LABEL_LENGTH} characters: {long}'
        raise ExportError(msg)
    pos = pos * (1000.0 if units == 'mm' else 1.0)
    writer = c3d.Writer(point_rate=float(motion.rate_hz), analog_rate=0.0, point_scale=-1.0,
                        point_units=f'{units:<4}')
    writer.set_point_labels(names)
    writer.set_screen_axis('+X', '+Z' if up == 'z' else '+Y')
    frames = []
    for t in range(pos.shape[0]):
        points = np.zeros((pos.shape[1], 5), dtype=np.float32)
        ok = np.all(np.isfinite(pos[t]), axis=1)
        points[ok, :3] = pos[t][ok]
        points[~ok, 3] = -1.0
        frames.append((points, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    with path.open('wb') as fh, warnings.catch_warnings():
        warnings.filterwarnings('ignore', message='No analog data')  # points only, by design
        writer.write(fh)
    gaps = int((~motion.valid).sum())
    return f'{len(names)} points, {pos.shape[0]} frames at {motion.rate_hz:.6g} Hz, {units}, {up.upper()} up, {gaps} gap frames invalid (residual -1)'
