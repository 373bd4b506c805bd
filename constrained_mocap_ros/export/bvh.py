"""BVH (Biovision hierarchy) for Blender and animation tools.

HIERARCHY: one JOINT per model segment (gear too), parents as in the model, OFFSET = the segment
origin relative to its parent's in the reference configuration, in metres (Blender's importer
at scale 1 then gives the model's bone lengths), Y up (BVH's and Blender importer's default);
the root has ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every other joint
``Zrotation Xrotation Yrotation`` (local rotation ``Rz Rx Ry``, degrees). A leaf segment ends in an
``End Site`` at its surface point farthest from its origin.

BVH has no mark for a missing frame: a take with lost frames is refused unless
``gaps='hold'``, which repeats the last tracked pose (the first tracked one before it) and says
how many frames it held.

A BVH joint sits at the segment's TF origin where that lies on the segment's joint axes (the
model files' default), else at its first joint's point (the cyclist's crank: the TF origin is the
axle centre, the BVH joint the pedal spindle it turns about); a segment whose joints share no
point is refused.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import ExportError
from .motion import Y_UP_FROM_Z_UP, MotionTrack
from .options import ExportOptions

__all__ = ['write_bvh']

#: Largest distance (m) of a segment origin from its joints' axes that BVH's rigid offsets allow.
ORIGIN_ON_AXIS_TOLERANCE = 1e-6


def _pivot_points(motion: MotionTrack) -> np.ndarray:
    """Reference-configuration BVH joint location of every segment, shape (S, 3) (m, z up).

    The segment's TF origin where it lies on all of the segment's joint axes (or the segment has
    no joint); else the first joint's point, where every joint of the segment passes through it.

    Raises:
        ExportError: a segment's joints do not share a point (BVH rotates each joint about one point).
    """
    tree = motion.model.tree
    pivots = tree.origins.copy()

    def on_axes(point: np.ndarray, joints: tuple[int, ...]) -> bool:
        for k in joints:
            d = point - tree.points[k]
            if np.linalg.norm(d - np.dot(d, tree.axes[k]) * tree.axes[k]) > ORIGIN_ON_AXIS_TOLERANCE:
                return False
        return True

    for s, joints in enumerate(tree.segment_joints):
        if not joints or on_axes(pivots[s], joints):
            continue
        if not on_axes(tree.points[joints[0]], joints):
            msg = (f'model {motion.model.name}: the joints of segment {tree.segment_names[s]!r} '
                   f'({", ".join(tree.joint_names[k] for k in joints)}) do not share a point; '
                   'BVH rotates each joint about one point')
            raise ExportError(msg)
        pivots[s] = tree.points[joints[0]]
    return pivots


def _end_site(motion: MotionTrack, s: int, pivot: np.ndarray) -> np.ndarray:
    seg = motion.model.segments[s]
    verts = np.concatenate([m.vertices for m in seg.parts], axis=0) if seg.parts else pivot[None]
    far = verts[np.argmax(np.linalg.norm(verts - pivot, axis=1))]
    return Y_UP_FROM_Z_UP @ (far - pivot)


def _hierarchy(motion: MotionTrack, pivots: np.ndarray) -> tuple[list[str], list[int]]:
    """The HIERARCHY lines and the segments in the order they appear (the MOTION column order)."""
    tree = motion.model.tree
    order: list[int] = []
    children: dict[int, list[int]] = {s: [] for s in range(len(tree.segment_names))}
    for s, p in enumerate(tree.parents):
        if p >= 0:
            children[p].append(s)
    lines = ['HIERARCHY']

    def emit(s: int, depth: int) -> None:
        pad = '  ' * depth
        name = tree.segment_names[s]
        order.append(s)
        if s == 0:
            lines.append(f'ROOT {name}')
            offset = np.zeros(3)
            channels = 'CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation'
        else:
            lines.append(f'{pad}JOINT {name}')
            offset = Y_UP_FROM_Z_UP @ (pivots[s] - pivots[tree.parents[s]])
            channels = 'CHANNELS 3 Zrotation Xrotation Yrotation'
        lines.append(f'{pad}{{')
        lines.append(f'{pad}  OFFSET ' + ' '.join(f'{v:.6f}' for v in offset))
        lines.append(f'{pad}  {channels}')
        for c in children[s]:
            emit(c, depth + 1)
        if not children[s]:
            end = _end_site(motion, s, pivots[s])
            lines.extend([f'{pad}  End Site', f'{pad}  {{', f'{pad}    OFFSET ' + ' '.join(f'{v:.6f}' for v in end),
                          f'{pad}  }}'])
        lines.append(f'{pad}}}')

    emit(0, 0)
    return lines, order


def _held_rows(motion: MotionTrack, gaps: str, path: Path) -> tuple[np.ndarray, int]:
    valid = motion.valid
    if not valid.any():
        msg = f'{path}: the take has no tracked frame'
        raise ExportError(msg)
    if valid.all():
        return np.arange(len(valid)), 0
    if gaps != 'hold':
        lost = np.flatnonzero(~valid) + 1
        msg = (f'{path}: BVH has no mark for a missing frame and {len(lost)} frames were lost '
               f'(frames {lost[:10].tolist()}{" ..." if len(lost) > 10 else ""}); '
               'export with gaps=hold (--gaps hold) to repeat the last tracked pose, or use trc/c3d/mot/csv')
        raise ExportError(msg)
    idx = np.where(valid, np.arange(len(valid)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.flatnonzero(valid)[0])
    return idx, int((~valid).sum())


def write_bvh(motion: MotionTrack, path: Path, options: ExportOptions) -> str:
    """Write ``path``; returns a one-line summary."""
    if (options.up or 'y') != 'y' or (options.units or 'm') != 'm':
        msg = f'{path}: BVH is written Y up in metres (got up={options.up}, units={options.units})'
        raise ExportError(msg)
    pivots = _pivot_points(motion)
    tree = motion.model.tree
    rows, held = _held_rows(motion, options.gaps, path)
    poses = [motion.poses[r] for r in rows]
    frames = np.stack([tree.segment_transforms(p) for p in poses])  # reference -> world
    c = Y_UP_FROM_Z_UP
    rot = np.einsum('ij,tsjk,lk->tsil', c, frames[:, :, :3, :3], c)
    parents = np.array(tree.parents)
    local = rot.copy()
    local[:, 1:] = np.einsum('tsji,tsjk->tsik', rot[:, parents[1:]], rot[:, 1:])
    n_t, n_s = local.shape[:2]
    euler = np.degrees(Rotation.from_matrix(local.reshape(-1, 3, 3)).as_euler('ZXY')).reshape(n_t, n_s, 3)
    root_pos = (frames[:, 0, :3, :3] @ pivots[0] + frames[:, 0, :3, 3]) @ c.T
    lines, order = _hierarchy(motion, pivots)
    lines += ['MOTION', f'Frames: {n_t}', f'Frame Time: {1.0 / motion.rate_hz:.8f}']
    for t in range(n_t):
        values = np.concatenate([root_pos[t], euler[t, order].reshape(-1)])  # depth-first order
        lines.append(' '.join(f'{v:.6f}' for v in values))
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return f'{n_s} joints, {n_t} frames at {motion.rate_hz:.6g} Hz, metres, Y up, {held} lost frames held'
