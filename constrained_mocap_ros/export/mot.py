"""OpenSim motion (``.mot``): joint angles in degrees, one column per coordinate.

Columns: ``time``, the pelvis (root) as OpenSim's ``pelvis_tilt``, ``pelvis_list``,
``pelvis_rotation`` (body-fixed Z-X-Y Euler angles in OpenSim's Y-up ground, degrees) and
``pelvis_tx``, ``pelvis_ty``, ``pelvis_tz`` (m, Y up), then every model joint. A model joint that
is one OpenSim coordinate of the Rajagopal/gait full-body models gets that coordinate's name and
sign (:data:`OPENSIM_COORDINATES`, e.g. ``hip_l_abd`` -> ``hip_adduction_l`` negated); the others
(neck, wrist deviation, gear such as the pedal crank) keep the model's name. Lost frames are
written as ``NaN`` (OpenSim's Storage reads it as a missing value).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .motion import Y_UP_FROM_Z_UP, MotionTrack
from .options import ExportOptions

__all__ = ['OPENSIM_COORDINATES', 'mot_columns', 'write_mot']

#: Model joint name pattern (``{s}`` = side, l or r) -> (OpenSim coordinate, sign). The signs
#: follow the human model's comments (e.g. ``hip_l_abd`` positive = leg outward, OpenSim's
#: ``hip_adduction_l`` positive = leg inward) and OpenSim's axes in its Y-up ground.
OPENSIM_COORDINATES: dict[str, tuple[str, float]] = {
    'hip_{s}_flex': ('hip_flexion_{s}', 1.0),
    'hip_{s}_abd': ('hip_adduction_{s}', -1.0),
    'hip_{s}_rot': ('hip_rotation_{s}', 1.0),
    'knee_{s}': ('knee_angle_{s}', 1.0),
    'ankle_{s}_flex': ('ankle_angle_{s}', 1.0),
    'ankle_{s}_inv': ('subtalar_angle_{s}', 1.0),
    'shoulder_{s}_flex': ('arm_flex_{s}', 1.0),
    'shoulder_{s}_abd': ('arm_add_{s}', -1.0),
    'elbow_{s}': ('elbow_flex_{s}', 1.0),
    'wrist_{s}_flex': ('wrist_flex_{s}', 1.0),
    'lumbar_flex': ('lumbar_extension', -1.0),
    'lumbar_bend': ('lumbar_bending', -1.0),
    'lumbar_rot': ('lumbar_rotation', 1.0),
}


def _opensim_name(joint: str) -> tuple[str, float]:
    for pattern, (target, sign) in OPENSIM_COORDINATES.items():
        for side in ('l', 'r'):
            if pattern.format(s=side) == joint:
                return target.format(s=side), sign
    return joint, 1.0


def mot_columns(motion: MotionTrack) -> tuple[list[str], np.ndarray]:
    """Column names (without ``time``) and values, shape (T, C): degrees, metres; NaN in gaps."""
    frames = motion.segment_frames()
    rot = np.einsum('ij,tjk,lk->til', Y_UP_FROM_Z_UP, frames[:, 0, :3, :3], Y_UP_FROM_Z_UP)
    pos = frames[:, 0, :3, 3] @ Y_UP_FROM_Z_UP.T
    pelvis = np.full((len(frames), 3), np.nan)
    ok = motion.valid
    if ok.any():
        pelvis[ok] = np.degrees(Rotation.from_matrix(rot[ok]).as_euler('ZXY'))
    names = ['pelvis_tilt', 'pelvis_list', 'pelvis_rotation', 'pelvis_tx', 'pelvis_ty', 'pelvis_tz']
    columns = [pelvis, pos]
    angles = np.degrees(motion.joint_angles())
    for j, joint in enumerate(motion.model.joint_names):
        name, sign = _opensim_name(joint)
        names.append(name)
        columns.append(sign * angles[:, j:j + 1])
    return names, np.concatenate(columns, axis=1)


def write_mot(motion: MotionTrack, path: Path, options: ExportOptions) -> str:
    """Write ``path``; returns a one-line summary."""
    names, values = mot_columns(motion)
    times = motion.times_s
    lines = [
        path.stem,
        'version=1',
        f'nRows={len(times)}',
        f'nColumns={len(names) + 1}',
        'inDegrees=yes',
        'endheader',
        'time\t' + '\t'.join(names),
    ]
    for t in range(len(times)):
        lines.append(f'{times[t]:.6f}\t' + '\t'.join('NaN' if not np.isfinite(v) else f'{v:.6f}' for v in values[t]))
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    renamed = sum(1 for j in motion.model.joint_names if _opensim_name(j)[0] != j)
    gaps = int((~motion.valid).sum())
    return (f'{len(names)} coordinates ({renamed} with OpenSim names), {len(times)} rows, degrees, '
            f'Y up, {gaps} gap rows as NaN')
