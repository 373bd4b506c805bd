"""The bookkeeping of one frame set inside :meth:`.tracker.Tracker.process`: its settings and
running totals (:class:`FrameRun`), the outcome of its refinement (:class:`Refined`) and its
estimate as the result reports it (:class:`Estimate`)."""
from __future__ import annotations

from dataclasses import dataclass

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import ConstraintSet
from constrained_mocap_ros.solver import Correspondences

from .forces import ContourForces, ForceConfig

__all__ = ['Estimate', 'FrameRun', 'Refined']


@dataclass(frozen=True)
class FrameRun:
    """One frame set's settings and bookkeeping, shared by the steps of :meth:`Tracker.process`.

    Attributes:
        stamp_ns: the frame set's stamp (ns).
        t_start: ``time.perf_counter()`` at the start of the frame (s).
        recovering: the frame runs on the recovery path.
        levels: pyramid levels of the frame.
        finest: the finest level refined (``TrackerConfig.finest_level``); the refinement runs
            over levels ``finest .. finest + levels - 1``.
        search_scale: search-range multiplier of the frame.
        force_cfg: the contour-force settings of the frame.
        constraint_sets: the enabled constraint sets.
        missing: cameras without a usable image.
        reasons: reasons for bad cameras / frames (grows while the frame is tracked).
        timings: time per stage (ms; grows while the frame is tracked).
        keypoints: point-line rows of the frame's detected 2D keypoints, or None.
        keypoint_start: the frame started from its keypoints (:meth:`Tracker._keypoint_start`),
            not from the prediction: the pose before it is no velocity reference.
        prior_scale: multiplier of the temporal prior's weight (``gap_prior_factor`` per level
            added after a gap).
    """

    stamp_ns: int
    t_start: float
    recovering: bool
    levels: int
    search_scale: float
    force_cfg: ForceConfig
    constraint_sets: tuple[ConstraintSet, ...]
    missing: tuple[str, ...]
    reasons: list[str]
    timings: dict[str, float]
    keypoints: Correspondences | None = None
    finest: int = 0
    keypoint_start: bool = False
    prior_scale: float = 1.0


@dataclass(frozen=True)
class Refined:
    """The outcome of the refinement iterations over some pyramid levels.

    Attributes:
        pose: the refined pose.
        iterations: solver iterations run.
        converged: the epsilon criterion was met at the last level.
        forces: the contour forces by camera at the last iteration.
    """

    pose: Pose
    iterations: int
    converged: bool
    forces: dict[str, ContourForces]


@dataclass(frozen=True)
class Estimate:
    """A frame's estimate, as the result reports it.

    Attributes:
        pose: the estimated pose.
        converged: the epsilon criterion was met at the finest level.
        iterations: total solver iterations.
        residual_px: mean |shift| of the final contour forces (px).
        confidence: in [0, 1].
        lost: confidence below the threshold (or no usable camera).
        cameras_used: names of the cameras that contributed.
        n_correspondences: contour samples at the last iteration.
        levels: pyramid levels the frame was refined over (0: not refined).
        keypoints_agree: the frame's keypoint rows fit the estimate (median point-line distance
            below ``keypoint_reset_m``).
    """

    pose: Pose
    converged: bool = False
    iterations: int = 0
    residual_px: float = 0.0
    confidence: float = 0.0
    lost: bool = True
    cameras_used: tuple[str, ...] = ()
    n_correspondences: int = 0
    levels: int = 0
    keypoints_agree: bool = False
