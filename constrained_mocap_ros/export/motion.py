"""A tracked take as the exporters see it: one row per frame, gaps marked, never filled.

:func:`read_motion` reads a result bag (``track`` or ``run --record``): the poses from
``/joint_states`` + ``/tf``, the per-frame ``lost`` flag from ``/mocap/diagnostics`` and the model
from ``/mocap/model``. Frames the tracker reported lost, and frame slots with no result at all
(a stamp step of more than 1.5 frame periods), become gaps: ``MotionTrack.valid`` is False there
and ``poses`` holds None. Each exporter marks a gap the way its format expects.

Names: a *joint centre* is the origin of a segment frame (the point its joints turn about); it is
named after the common prefix of its joints (``hip_l_flex``, ``hip_l_abd``, ``hip_l_rot`` ->
``hip_l``), or ``<segment>_origin`` for a segment without joints (the root, rigid gear).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .errors import ExportError

__all__ = ['MotionTrack', 'joint_centre_names', 'read_motion', 'Y_UP_FROM_Z_UP']

FloatArray = npt.NDArray[np.float64]

#: Rotation taking the package's world (REP 103: x forward, y left, z up) to a Y-up world
#: (x forward, y up, z right), the convention of OpenSim, Pose2Sim's TRC files and BVH.
Y_UP_FROM_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

#: A stamp step above this many median frame periods leaves gap rows for the frames in between.
GAP_PERIODS = 1.5


def joint_centre_names(model: Model) -> list[str]:
    """One unique name per segment, in segment order (see the module docstring)."""
    tree = model.tree
    names = []
    for s, seg in enumerate(model.segments):
        joints = [tree.joint_names[k] for k in tree.segment_joints[s]]
        name = os.path.commonprefix(joints).rstrip('_') if joints else ''
        if len(joints) == 1:
            name = joints[0]
        names.append(name or f'{seg.name}_origin')
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            names[i] = f'{n}_{model.segments[i].name}'
        seen[n] = i
    return names


@dataclass(frozen=True)
class MotionTrack:
    """A tracked take, one row per frame slot.

    Attributes:
        model: the tracked model.
        stamps_ns: shape (T,), int64, the row stamps (ns); gap rows between results are stamped on
            the median frame period.
        poses: T poses, None in a gap row.
        rate_hz: the median frame rate (Hz).
        source: where the take was read from (for file headers).
    """

    model: Model
    stamps_ns: npt.NDArray[np.int64]
    poses: tuple[Pose | None, ...]
    rate_hz: float
    source: str = ''

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """shape (T,), False in gap rows."""
        return np.array([p is not None for p in self.poses], dtype=bool)

    @property
    def times_s(self) -> FloatArray:
        """shape (T,), seconds from the first row."""
        return (self.stamps_ns - self.stamps_ns[0]) * 1e-9

    def segment_frames(self) -> FloatArray:
        """Segment frames to world, shape (T, S, 4, 4); NaN in gap rows."""
        tree = self.model.tree
        out = np.full((len(self.poses), len(tree.segment_names), 4, 4), np.nan)
        for t, pose in enumerate(self.poses):
            if pose is not None:
                out[t] = tree.segment_frames(pose)
        return out

    def joint_centres(self) -> FloatArray:
        """Joint centres in the world (m), shape (T, S, 3), one per segment; NaN in gap rows."""
        return self.segment_frames()[:, :, :3, 3]

    def joint_angles(self) -> FloatArray:
        """Joint angles (rad), shape (T, n), the model's joint order; NaN in gap rows."""
        out = np.full((len(self.poses), self.model.tree.n_joints), np.nan)
        for t, pose in enumerate(self.poses):
            if pose is not None:
                out[t] = pose.theta
        return out

    def constraint_points(self) -> tuple[list[str], FloatArray]:
        """The body-side points of every constraint set in the world (m).

        Returns:
            names ``<set>_<i>`` and positions, shape (T, P, 3), NaN in gap rows.
        """
        names: list[str] = []
        for cset in self.model.constraints:
            names += [f'{cset.name}_{i + 1}' for i in range(len(cset.pairs))]
        out = np.full((len(self.poses), len(names), 3), np.nan)
        for t, pose in enumerate(self.poses):
            if pose is None:
                continue
            pts = [self.model.constraint_points(pose, cset)[0] for cset in self.model.constraints]
            if pts:
                out[t] = np.concatenate(pts, axis=0)
        return names, out


def _rows(stamps: list[int]) -> tuple[npt.NDArray[np.int64], float]:
    """Row stamps: the result stamps plus gap rows where a step exceeds GAP_PERIODS; the rate (Hz)."""
    ordered = np.array(sorted(stamps), dtype=np.int64)
    if len(ordered) < 2:
        return ordered, 0.0
    period = float(np.median(np.diff(ordered)))
    rows = [int(ordered[0])]
    for prev, cur in zip(ordered[:-1], ordered[1:]):
        missing = int(round((cur - prev) / period)) - 1 if cur - prev > GAP_PERIODS * period else 0
        rows += [int(prev + k * period) for k in range(1, missing + 1)]
        rows.append(int(cur))
    return np.array(rows, dtype=np.int64), 1e9 / period


def read_motion(path: str | Path, model: Model | None = None) -> MotionTrack:
    """Read a result bag into a :class:`MotionTrack`.

    Args:
        path: result bag (``/joint_states``, ``/tf``, optionally ``/mocap/diagnostics``).
        model: the tracked model; default the one stored on ``/mocap/model``.

    Raises:
        ExportError: no model, no poses, or a topic missing (names the bag and topic).
    """
    from constrained_mocap_ros.bag import BagError, BagReader
    from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC
    from constrained_mocap_ros.eval.errors import EvalError
    from constrained_mocap_ros.eval.poses import read_diagnostics, read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text

    path = Path(path)
    try:
        if model is None:
            with BagReader(path) as bag:
                text, _ = bag.description()
            if text is None:
                msg = f'bag {path}: no model on /mocap/model; pass the model'
                raise ExportError(msg)
            model = load_model_text(text, source=f'{path}:/mocap/model')
        poses = read_pose_track(path, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
        diagnostics = read_diagnostics(path, DIAGNOSTICS_TOPIC)
    except (BagError, EvalError) as err:
        raise ExportError(str(err)) from err
    if not poses:
        msg = f'bag {path}: no pose on {JOINT_STATES_TOPIC} + {TF_TOPIC}'
        raise ExportError(msg)
    lost = {s for s, d in diagnostics.items() if d.get('lost')}
    stamps, rate = _rows(list(poses))
    rows = tuple(None if (int(s) not in poses or int(s) in lost) else poses[int(s)] for s in stamps)
    return MotionTrack(model, stamps, rows, rate, source=str(path))
