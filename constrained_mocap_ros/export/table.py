"""CSV for spreadsheets: joint angles and segment poses, one row per frame.

Columns: ``frame``, ``time_s``, ``stamp_ns``, ``valid`` (0 in a lost frame), every joint angle in
degrees (``<joint>_deg``), then each segment's pose in the package's world (z up):
``<segment>_x_m``, ``_y_m``, ``_z_m`` and its orientation as a unit quaternion
``_qx``, ``_qy``, ``_qz``, ``_qw``. A lost frame has empty cells (``valid`` = 0).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from constrained_mocap_ros.kinematics.rotations import quaternion_from_matrix

from .motion import MotionTrack
from .options import ExportOptions

__all__ = ['write_csv']


def write_csv(motion: MotionTrack, path: Path, options: ExportOptions) -> str:
    """Write ``path``; returns a one-line summary."""
    model = motion.model
    angles = np.degrees(motion.joint_angles())
    frames = motion.segment_frames()
    header = ['frame', 'time_s', 'stamp_ns', 'valid'] + [f'{j}_deg' for j in model.joint_names]
    for seg in model.tree.segment_names:
        header += [f'{seg}_{k}' for k in ('x_m', 'y_m', 'z_m', 'qx', 'qy', 'qz', 'qw')]
    valid = motion.valid
    with path.open('w', newline='', encoding='utf-8') as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for t, stamp in enumerate(motion.stamps_ns):
            row: list[str] = [str(t + 1), f'{motion.times_s[t]:.6f}', str(int(stamp)), str(int(valid[t]))]
            if valid[t]:
                quat = quaternion_from_matrix(frames[t, :, :3, :3])
                row += [f'{v:.6f}' for v in angles[t]]
                for s in range(frames.shape[1]):
                    row += [f'{v:.6f}' for v in frames[t, s, :3, 3]] + [f'{v:.8f}' for v in quat[s]]
            else:
                row += [''] * (len(header) - 4)
            writer.writerow(row)
    return f'{len(header)} columns, {len(valid)} rows, degrees and metres, Z up, {int((~valid).sum())} lost rows empty'
