"""Motions with exact ground truth: a pedalling cyclist and a jumping, turning snowboarder.

Each motion is a script giving a *desired* pose at time ``t`` (root motion and joint angles as
smooth functions of time, with seeded variation). The ground-truth pose of every frame is the
closest pose, in the least-squares sense over a few marker points per segment, that satisfies the
model's constraint sets *exactly*: the explicit (hard) solver
:func:`constrained_mocap_ros.solver.explicit.solve_explicit` used as inverse kinematics, warm-started
from the previous frame. So feet stay on the pedals, the pedals on the crank circle, the hands on
the bar, the right boot in its binding (violations ~1e-9 m), while the script decides how the
athlete moves.

Stamps are integer nanoseconds at the rig rate; :meth:`Motion.pose_at` interpolates between frames
(for jittered cameras and motion-blur sub-frames).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose, exp_se3, log_se3

from .errors import SynthError
from .render import MeshSet

if TYPE_CHECKING:
    from constrained_mocap_ros.model.types import Model

__all__ = [
    'MOTIONS',
    'Motion',
    'constrained_ik',
    'cyclist_motion',
    'make_motion',
    'rpy_to_matrix',
    'snowboard_motion',
]

FloatArray = npt.NDArray[np.float64]

#: Marker offsets (m, reference frame) added to each segment's origin to make IK targets: the
#: origin plus three points along the axes fix the segment's position and orientation.
MARKER_OFFSETS = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]])

#: Ground-truth requirement (m): every constraint pair of every frame closer than this.
GROUND_TRUTH_TOLERANCE = 1e-4


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``, shape (3, 3) (URDF convention)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _model2world(position: FloatArray, rpy: FloatArray) -> FloatArray:
    g = np.eye(4)
    g[:3, :3] = rpy_to_matrix(*rpy)
    g[:3, 3] = position
    return g


@dataclass(frozen=True)
class Motion:
    """A sampled motion with exact ground truth.

    Attributes:
        name: 'cyclist' or 'snowboard'.
        model: the model moved.
        stamps_ns: shape (N,), int64 frame stamps (ns).
        poses: the N ground-truth poses.
        phases: one label per frame (e.g. 'sitting', 'standing', 'hop', 'turn').
        meshes: the model's meshes, concatenated (for rendering).
    """

    name: str
    model: Model
    stamps_ns: npt.NDArray[np.int64]
    poses: tuple[Pose, ...]
    phases: tuple[str, ...]
    meshes: MeshSet = field(repr=False)

    def pose_at(self, stamp_ns: int) -> Pose:
        """The pose at any stamp: joint angles linear, root motion geodesic between frames (clamped)."""
        st = self.stamps_ns
        if len(st) == 1 or stamp_ns <= st[0]:
            return self.poses[0]
        if stamp_ns >= st[-1]:
            return self.poses[-1]
        k = int(np.searchsorted(st, stamp_ns, side='right') - 1)
        a = (stamp_ns - st[k]) / float(st[k + 1] - st[k])
        p0, p1 = self.poses[k], self.poses[k + 1]
        rel = p1.model2world @ np.linalg.inv(p0.model2world)
        root = exp_se3(a * log_se3(rel)) @ p0.model2world
        return Pose(root, (1 - a) * p0.theta + a * p1.theta)

    def constraint_violations(self) -> FloatArray:
        """Max constraint pair distance of each frame (m), shape (N,)."""
        out = np.zeros(len(self.poses))
        for k, pose in enumerate(self.poses):
            d = self.model.constraint_distances(pose)
            out[k] = max((float(v.max()) for v in d.values() if v.size), default=0.0)
        return out

    def max_constraint_violation(self) -> float:
        """Max over frames and pairs of the constraint distance (m)."""
        v = self.constraint_violations()
        return float(v.max()) if v.size else 0.0


def _markers(model: Model, weights: Mapping[str, float]) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """Marker points on every segment (origin + offsets) and their IK weights."""
    tree = model.tree
    segs, pts, wts = [], [], []
    for s, name in enumerate(tree.segment_names):
        w = float(weights.get(name, 1.0))
        if w <= 0:
            continue
        for off in MARKER_OFFSETS:
            segs.append(s)
            pts.append(tree.origins[s] + off)
            wts.append(w)
    return np.asarray(segs, dtype=np.intp), np.asarray(pts), np.asarray(wts)


def constrained_ik(model: Model, desired: Pose, start: Pose, weights: Mapping[str, float]) -> Pose:
    """The pose closest to ``desired`` (weighted marker distances) with every constraint exact.

    Args:
        model: the model (its enabled constraint sets are enforced as equalities).
        desired: the scripted pose.
        start: warm start (the previous frame's solution).
        weights: per-segment marker weights by name (default 1; 0 leaves a segment to the chain).

    Returns:
        The ground-truth pose.

    Raises:
        SynthError: the solver did not reach the constraints to :data:`GROUND_TRUTH_TOLERANCE`.
    """
    from constrained_mocap_ros.solver import PointTargets, SolverConfig
    from constrained_mocap_ros.solver.explicit import solve_explicit

    segs, pts, wts = _markers(model, weights)
    targets = PointTargets(segs, pts, model.tree.transform_points(desired, segs, pts), wts)
    config = SolverConfig(max_iterations=60, robust_loss='none', pose_change_tolerance=1e-9,
                          hard_constraint_tolerance=1e-10)
    res = solve_explicit(model, start, targets=targets, config=config)
    worst = max((float(v.max()) for v in res.constraint_distances_mm.values() if v.size), default=0.0) * 1e-3
    if not worst < GROUND_TRUTH_TOLERANCE:
        msg = (f'motion of {model.name!r}: inverse kinematics left a constraint violation of {worst * 1e3:.3f} mm '
               f'({res.status})')
        raise SynthError(msg)
    return res.pose


def _scripted(
    name: str,
    model: Model,
    script: Callable[[float], tuple[Pose, str]],
    weights: Mapping[str, float],
    frames: int,
    rate_hz: float,
    start_ns: int,
) -> Motion:
    if frames < 1:
        msg = f'motion {name!r}: frames must be >= 1, got {frames}'
        raise SynthError(msg)
    period_ns = 1e9 / rate_hz
    stamps = start_ns + np.round(np.arange(frames) * period_ns).astype(np.int64)
    poses, phases = [], []
    current = model.initial_pose.copy() if model.initial_pose is not None else model.tree.zero_pose()
    for k in range(frames):
        desired, phase = script(k / rate_hz)
        if k == 0:
            current = desired
        current = constrained_ik(model, desired, current, weights)
        poses.append(current)
        phases.append(phase)
    return Motion(name, model, stamps, tuple(poses), tuple(phases), MeshSet.from_segments(model.segments))


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


class _JointSetter:
    """Builds theta vectors by joint name from a base pose, ignoring names the model lacks."""

    def __init__(self, model: Model, base: Pose) -> None:
        self.index = {n: i for i, n in enumerate(model.joint_names)}
        self.base = np.asarray(base.theta, dtype=np.float64).copy()
        self.lower = model.tree.lower
        self.upper = model.tree.upper

    def theta(self, values: Mapping[str, float]) -> FloatArray:
        th = self.base.copy()
        for name, v in values.items():
            i = self.index.get(name)
            if i is not None:
                th[i] = v
        return np.clip(th, self.lower, self.upper)
