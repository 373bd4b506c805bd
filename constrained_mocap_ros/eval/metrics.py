"""Accuracy metrics of a tracking run against ground truth (DESIGN.md sec. 6).

All inputs are per-frame poses of the same model, matched by stamp. Distances in the returned
numbers are millimetres, angles degrees.

* MPJPE: mean over frames and body joints of the distance between estimated and true joint
  centres; a joint centre is the origin of a non-gear, non-root segment's frame (its first joint
  point), so multi-DOF joints (hip, shoulder) count once.
* joint-angle error: mean over frames and joints of the wrapped ``|theta - theta_true|``.
* constraint distance: mean over frames of the mean pair distance, per constraint set name.
* circle-fit residual: the foot points of the model's constraint sets (the side on a body segment)
  are fitted, per point, by a plane (SVD) and a circle in it (algebraic fit); the residual is the
  RMS of the in-plane radial and the out-of-plane deviation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .errors import EvalError

__all__ = [
    'TrajectoryPoint',
    'Circle',
    'circle_fit_residual',
    'fit_circle',
    'constraint_distance_series',
    'foot_points',
    'foot_segment_points',
    'joint_angle_errors_deg',
    'joint_angle_rmse_deg',
    'joint_centres',
    'joint_position_errors_mm',
    'summarize',
    'trajectories',
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrajectoryPoint:
    """A model point whose world trajectory is evaluated (e.g. a foot on a pedal).

    Attributes:
        name: label, ``<constraint set>:<segment>``.
        segment: segment index.
        point: shape (3,), reference-configuration coordinates (m).
    """

    name: str
    segment: int
    point: tuple[float, float, float]


def joint_centres(model: Model, pose: Pose) -> FloatArray:
    """World joint centres of the body, shape (J, 3) (m): origins of non-gear, non-root segments."""
    frames = model.tree.segment_frames(pose)
    idx = [s for s, seg in enumerate(model.segments) if s > 0 and not seg.gear]
    if not idx:
        idx = list(range(len(model.segments)))
    return frames[idx, :3, 3]


def joint_position_errors_mm(model: Model, estimates: Sequence[Pose], truths: Sequence[Pose]) -> FloatArray:
    """Per-frame mean joint-position error (mm), shape (F,)."""
    out = [np.mean(np.linalg.norm(joint_centres(model, e) - joint_centres(model, t), axis=1)) * 1e3
           for e, t in zip(estimates, truths)]
    return np.array(out, dtype=np.float64)


def _wrapped_angle_differences(estimates: Sequence[Pose], truths: Sequence[Pose]) -> FloatArray:
    """``theta - theta_true`` wrapped to (-pi, pi], shape (F, n) (rad).

    Wrapping compares every joint modulo 2 pi, so a continuous joint (the crank, a wheel) that has
    turned once more than the truth is not an error.
    """
    if not estimates:
        return np.zeros((0, 0))
    diff = np.array([np.asarray(e.theta) - np.asarray(t.theta) for e, t in zip(estimates, truths)], dtype=np.float64)
    return np.angle(np.exp(1j * diff))


def joint_angle_errors_deg(estimates: Sequence[Pose], truths: Sequence[Pose]) -> FloatArray:
    """Per-frame mean wrapped joint-angle error (deg), shape (F,)."""
    d = _wrapped_angle_differences(estimates, truths)
    return np.degrees(np.mean(np.abs(d), axis=1)) if d.size else np.zeros(d.shape[0])


def joint_angle_rmse_deg(estimates: Sequence[Pose], truths: Sequence[Pose]) -> float:
    """Root-mean-square wrapped joint-angle error over all frames and joints (deg; nan without frames)."""
    d = _wrapped_angle_differences(estimates, truths)
    return float(np.degrees(np.sqrt(np.mean(d**2)))) if d.size else float('nan')


def constraint_distance_series(model: Model, poses: Sequence[Pose]) -> dict[str, FloatArray]:
    """Per-frame mean pair distance (mm) of every constraint set, shape (F,) each."""
    series: dict[str, list[float]] = {c.name: [] for c in model.constraints}
    for pose in poses:
        for name, d in model.constraint_distances(pose).items():
            series[name].append(float(np.mean(d)) * 1e3 if d.size else 0.0)
    return {k: np.array(v) for k, v in series.items()}


def foot_points(model: Model) -> list[TrajectoryPoint]:
    """Body-side points of the constraint sets that tie the body to gear (feet on pedals/bindings).

    Hands on a fixed handlebar do not move on a circle and are left out: only sets whose other side
    is a moving segment (``segment_b >= 0``) count. Falls back to segments named like 'foot'.
    """
    pts: list[TrajectoryPoint] = []
    for cset in model.constraints:
        found = []
        for p in cset.pairs:
            for seg, pt, other in ((p.segment_a, p.point_a, p.segment_b), (p.segment_b, p.point_b, p.segment_a)):
                if seg >= 0 and other >= 0 and not model.segments[seg].gear and model.segments[other].gear:
                    found.append((f'{cset.name}:{model.segments[seg].name}', seg, tuple(pt)))
        # Several points of one set (a boot held at three points) get distinct names: they are
        # metric keys and plot labels.
        for k, (name, seg, pt) in enumerate(found):
            pts.append(TrajectoryPoint(f'{name}#{k}' if len(found) > 1 else name, seg, pt))
    if not pts:
        pts = foot_segment_points(model)
    return pts


def foot_segment_points(model: Model) -> list[TrajectoryPoint]:
    """Origins (ankles) of the segments named like 'foot' or 'boot', for the Fig. 10 plot."""
    return [TrajectoryPoint(seg.name, s, tuple(model.tree.origins[s]))
            for s, seg in enumerate(model.segments)
            if 'foot' in seg.name.lower() or 'boot' in seg.name.lower()]


def trajectories(model: Model, poses: Sequence[Pose], points: Sequence[TrajectoryPoint]) -> FloatArray:
    """World positions of ``points`` over frames, shape (F, K, 3) (m)."""
    if not points or not poses:
        return np.zeros((len(poses), len(points), 3))
    seg = np.array([p.segment for p in points], dtype=np.intp)
    ref = np.array([p.point for p in points], dtype=np.float64)
    return np.stack([model.tree.transform_points(pose, seg, ref) for pose in poses])


class Circle(NamedTuple):
    """A circle in 3D fitted to a trajectory.

    Attributes:
        rms_m: RMS distance of the points from the circle (m), in and out of its plane.
        centre: shape (3,), centre (m).
        normal: shape (3,), unit normal of the circle's plane.
        radius_m: radius (m).
    """

    rms_m: float
    centre: FloatArray
    normal: FloatArray
    radius_m: float


def fit_circle(points: npt.ArrayLike) -> Circle:
    """Fit a circle in 3D: plane by SVD, circle by the algebraic (Kasa) fit in the plane.

    Args:
        points: shape (F, 3), a trajectory (m).

    Returns:
        The circle; NaN fields for fewer than 4 finite points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] < 4:
        nan3 = np.full(3, np.nan)
        return Circle(float('nan'), nan3, nan3.copy(), float('nan'))
    mean = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - mean, full_matrices=False)
    e1, e2, normal = vt[0], vt[1], vt[2]
    x = (p - mean) @ e1
    y = (p - mean) @ e2
    z = (p - mean) @ normal
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = float(np.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0)))
    radial = np.hypot(x - cx, y - cy) - r
    rms = float(np.sqrt(np.mean(radial**2 + z**2)))
    return Circle(rms, mean + cx * e1 + cy * e2, normal, r)


def circle_fit_residual(points: npt.ArrayLike) -> tuple[float, FloatArray, float]:
    """``(rms_residual_m, centre (3,), radius_m)`` of :func:`fit_circle`."""
    c = fit_circle(points)
    return c.rms_m, c.centre, c.radius_m


def summarize(
    model: Model,
    estimates: Sequence[Pose],
    truths: Sequence[Pose],
    *,
    lost: Sequence[bool] | None = None,
    missing: int = 0,
) -> dict[str, object]:
    """The metrics dictionary written to ``metrics.json``.

    Args:
        model: the model.
        estimates: estimated poses, matched frame by frame with ``truths``.
        truths: ground-truth poses.
        lost: per-frame lost flags from the tracker diagnostics.
        missing: frame sets the tracker was given (ground truth and images at the stamp) that
            have no result at all; they count as lost.

    Returns:
        Keys ``frames`` (evaluated), ``mpjpe_mm``, ``p95_mm``, ``joint_angle_error_deg``,
        ``constraint_distance_mm`` (by set), ``constraint_distance_truth_mm``,
        ``circle_fit_residual_mm`` (by foot point, and ``mean``), ``frames_lost`` (reported lost
        plus missing) and ``frames_missing``.
    """
    if missing < 0:
        msg = f'summarize: missing = {missing} frames is negative'
        raise EvalError(msg)
    errs = joint_position_errors_mm(model, estimates, truths)
    per_joint = (np.concatenate([
        np.linalg.norm(joint_centres(model, e) - joint_centres(model, t), axis=1) * 1e3
        for e, t in zip(estimates, truths)]) if estimates else np.zeros(0))
    ang = joint_angle_errors_deg(estimates, truths)
    cd = constraint_distance_series(model, estimates)
    cd_truth = constraint_distance_series(model, truths)
    feet = foot_points(model)
    traj = trajectories(model, estimates, feet)
    circle = {}
    for k, fp in enumerate(feet):
        circle[fp.name] = circle_fit_residual(traj[:, k])[0] * 1e3
    finite = [v for v in circle.values() if np.isfinite(v)]
    circle['mean'] = float(np.mean(finite)) if finite else float('nan')
    nan = float('nan')
    return {
        'frames': len(estimates),
        'mpjpe_mm': float(np.mean(errs)) if errs.size else nan,
        'p95_mm': float(np.percentile(per_joint, 95)) if per_joint.size else nan,
        'max_frame_mpjpe_mm': float(np.max(errs)) if errs.size else nan,
        'joint_angle_error_deg': float(np.mean(ang)) if ang.size else nan,
        'constraint_distance_mm': {k: float(np.mean(v)) if v.size else nan for k, v in cd.items()},
        'constraint_distance_truth_mm': {k: float(np.mean(v)) if v.size else nan for k, v in cd_truth.items()},
        'circle_fit_residual_mm': circle,
        'frames_lost': (int(np.sum(lost)) if lost is not None else 0) + int(missing),
        'frames_missing': int(missing),
    }
