"""The tracker's result of one frame set (:class:`FrameResult`) and its per-frame diagnostics.

Its own module: the nodes, the offline ``track`` and the evaluation read results without the
tracker's machinery.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose

__all__ = ['FrameResult']

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FrameResult:
    """Result of one frame set.

    Attributes:
        stamp_ns: stamp of the frame set (ns).
        pose: the estimated pose.
        joint_names: the model's joint names.
        joint_angles: shape (n,), rad.
        segment_frames: shape (S, 4, 4), segment frame to world (for TF).
        converged: the epsilon criterion was met at the finest level.
        iterations: total solver iterations over all levels.
        data_residual_px: mean |shift| of the contour forces at the last iteration (px, full res).
        constraint_distances_mm: mean distance per constraint set name (mm) at the estimate.
        confidence: in [0, 1].
        lost: confidence below the threshold (or no usable camera).
        recovering: the frame was processed on the recovery path.
        levels: pyramid levels the frame was refined over (one more on the recovery path; after
            a gap of more than ``gap_level_ms`` one more, and one per doubling of the gap, up to
            ``gap_max_levels``).
        cameras_used: names of cameras that contributed.
        cameras_missing: names of cameras without a (usable) image.
        reasons: human-readable reasons for bad cameras / frames.
        n_correspondences: point-line correspondences at the last iteration.
        timings_ms: time per stage (ms).
    """

    stamp_ns: int
    pose: Pose
    joint_names: tuple[str, ...]
    joint_angles: FloatArray
    segment_frames: FloatArray
    converged: bool
    iterations: int
    data_residual_px: float
    constraint_distances_mm: dict[str, float]
    confidence: float
    lost: bool
    recovering: bool = False
    levels: int = 1
    cameras_used: tuple[str, ...] = ()
    cameras_missing: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()
    n_correspondences: int = 0
    timings_ms: dict[str, float] = field(default_factory=dict)

    def diagnostics(self) -> dict[str, Any]:
        """JSON-serialisable per-frame diagnostics (what the track command writes)."""
        return {
            'stamp_ns': int(self.stamp_ns),
            'converged': bool(self.converged),
            'iterations': int(self.iterations),
            'data_residual_px': round(float(self.data_residual_px), 4),
            'constraint_distances_mm': {k: round(float(v), 3) for k, v in self.constraint_distances_mm.items()},
            'confidence': round(float(self.confidence), 4),
            'lost': bool(self.lost),
            'recovering': bool(self.recovering),
            'levels': int(self.levels),
            'cameras_used': list(self.cameras_used),
            'cameras_missing': list(self.cameras_missing),
            'reasons': list(self.reasons),
            'n_correspondences': int(self.n_correspondences),
            'timings_ms': {k: round(float(v), 3) for k, v in self.timings_ms.items()},
        }
