"""The tracker's per-iteration pose step: :class:`~constrained_mocap_ros.solver.PoseSolver`, one step at a time.

The region tracker recomputes its correspondences between steps, so it calls the solver's
``step`` (paper eq. 6, 18, 19: point-line rows, soft point-point constraint rows, robust weights,
Levenberg-Marquardt damping) once per iteration. :class:`PoseStepper` carries the adaptive damping
from one step to the next within a frame and starts each frame afresh.

Where rows enter the solve: the tracker passes every iteration's point-line correspondences (the
contour modality's :class:`~constrained_mocap_ros.solver.data.Correspondences`; another modality's
rows are concatenated with them) and point targets (the temporal prior) to :meth:`PoseStepper.step`.
"""
from __future__ import annotations

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model
from constrained_mocap_ros.solver import Correspondences, PointTargets, PoseSolver, SolverConfig, StepInfo

__all__ = ['PoseStepper']


class PoseStepper:
    """One solver step per call, with the damping carried between the steps of a frame.

    Args:
        model: the model (its tree and constraint sets).
        config: the solver settings (:meth:`TrackerConfig.solver_config`).
    """

    #: What solves the steps (reported in the ``track`` summary).
    backend = 'solver'

    def __init__(self, model: Model, config: SolverConfig) -> None:
        self.solver = PoseSolver(model, config=config)
        self.damping = config.damping
        self._lam = config.damping
        #: The last step's report (status, accepted, residuals), None before the first step.
        self.last_info: StepInfo | None = None

    def reset(self) -> None:
        """Forget the adaptive damping (start of a frame)."""
        self._lam = self.damping

    def step(self, pose: Pose, correspondences: Correspondences, targets: PointTargets | None = None,
             keypoints: Correspondences | None = None) -> Pose:
        """One step from ``pose``; returns the new pose (``pose`` itself if the step was rejected).

        Args:
            pose: current pose.
            correspondences: point-line rows of all cameras.
            targets: point targets (the temporal prior toward the predicted pose), or None.
            keypoints: point-line rows of detected 2D keypoints (the solver's keypoint rows), or None.
        """
        new, info = self.solver.step(pose, correspondences, targets=targets, damping=self._lam, keypoints=keypoints)
        self._lam = info.damping
        self.last_info = info
        return new
