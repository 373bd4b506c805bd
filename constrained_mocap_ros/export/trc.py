"""OpenSim / Pose2Sim TRC: joint-centre and constraint-point trajectories.

Layout of OpenSim's marker files (``PathFileType 4 (X/Y/Z)``): a header line, the rate/count
line, the marker-name line (each name over its three columns) and the ``X1 Y1 Z1 ...`` line, an
empty line, then ``Frame# Time x y z ...`` rows, tab separated. A marker that is missing in a
frame (a lost frame here) has empty X, Y and Z cells, which OpenSim reads as NaN.
Default: Y up (OpenSim's ground frame), millimetres.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .motion import Y_UP_FROM_Z_UP, MotionTrack, joint_centre_names
from .options import ExportOptions

__all__ = ['trc_markers', 'write_trc']


def trc_markers(motion: MotionTrack, up: str) -> tuple[list[str], np.ndarray]:
    """Marker names and positions (m), shape (T, M, 3), in the requested up axis; NaN in gaps."""
    names = joint_centre_names(motion.model)
    positions = motion.joint_centres()
    cnames, cpoints = motion.constraint_points()
    names += cnames
    positions = np.concatenate([positions, cpoints], axis=1)
    if up == 'y':
        positions = positions @ Y_UP_FROM_Z_UP.T
    return names, positions


def write_trc(motion: MotionTrack, path: Path, options: ExportOptions) -> str:
    """Write ``path``; returns a one-line summary (axes, units, gaps)."""
    up = options.up or 'y'
    units = options.units or 'mm'
    names, pos = trc_markers(motion, up)
    pos = pos * (1000.0 if units == 'mm' else 1.0)
    n_frames, n_markers = pos.shape[:2]
    rate = motion.rate_hz
    lines = [
        f'PathFileType\t4\t(X/Y/Z)\t{path.name}',
        'DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames',
        f'{rate:.6g}\t{rate:.6g}\t{n_frames}\t{n_markers}\t{units}\t{rate:.6g}\t1\t{n_frames}',
        'Frame#\tTime\t' + '\t\t\t'.join(names) + '\t\t',
        '\t\t' + '\t'.join(f'X{i}\tY{i}\tZ{i}' for i in range(1, n_markers + 1)),
        '',
    ]
    times = motion.times_s
    for t in range(n_frames):
        cells = ['' if not np.isfinite(v) else f'{v:.6f}' for v in pos[t].reshape(-1)]
        lines.append(f'{t + 1}\t{times[t]:.6f}\t' + '\t'.join(cells))
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    gaps = int((~motion.valid).sum())
    return f'{n_markers} markers, {n_frames} frames at {rate:.6g} Hz, {units}, {up.upper()} up, {gaps} gap frames left empty'
