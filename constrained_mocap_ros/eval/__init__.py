"""Evaluation: accuracy metrics against ground truth, pose tracks from bags, the paper's plots."""
from __future__ import annotations

from .errors import EvalError
from .metrics import (
    Circle,
    TrajectoryPoint,
    circle_fit_residual,
    constraint_distance_series,
    fit_circle,
    foot_points,
    joint_angle_errors_deg,
    joint_angle_rmse_deg,
    joint_centres,
    joint_position_errors_mm,
    summarize,
    trajectories,
)
from .poses import pose_from_frames, read_diagnostics, read_frame_stamps, read_pose_track

__all__ = [
    'Circle',
    'EvalError',
    'TrajectoryPoint',
    'circle_fit_residual',
    'constraint_distance_series',
    'fit_circle',
    'foot_points',
    'joint_angle_errors_deg',
    'joint_angle_rmse_deg',
    'joint_centres',
    'joint_position_errors_mm',
    'pose_from_frames',
    'read_diagnostics',
    'read_frame_stamps',
    'read_pose_track',
    'summarize',
    'trajectories',
]
