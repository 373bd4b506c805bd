"""What the soft-constrained solver returns: one linearised step (:class:`StepInfo`) and an
iterated solve (:class:`SolveResult`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose

__all__ = ['SolveResult', 'StepInfo']

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class StepInfo:
    """What one linearised step did.

    Attributes:
        chi: shape (6 + n,), the increment applied (zeros if the step was rejected).
        step_norm: ``|chi|`` (rad / m mixed).
        accepted: whether the pose changed.
        converged: ``step_norm`` is below ``pose_change_tolerance``, or the accepted step lowered the
            cost by less than ``cost_tolerance`` times the cost.
        damping: the lambda to pass to the next step.
        cost: the cost before the step.
        cost_after: the cost after the step (NaN in 'fixed' damping mode, where it is not evaluated).
        data_residual_rms: RMS point-line / point-target distance before the step (m).
        n_data: number of usable data items (correspondences + targets).
        n_dropped: items dropped as non-finite or degenerate.
        attempts: linear solves tried (more than one when adaptive damping rejected a step).
        status: one line for logs.
    """

    chi: FloatArray
    step_norm: float
    accepted: bool
    converged: bool
    damping: float
    cost: float
    cost_after: float
    data_residual_rms: float
    n_data: int
    n_dropped: int
    attempts: int
    status: str


@dataclass(frozen=True)
class SolveResult:
    """Result of an iterated solve.

    Attributes:
        pose: the final pose (never NaN: the input pose when nothing could be done).
        converged: ``|chi|`` fell below the tolerance (and, for the explicit solver, the constraints
            hold to ``hard_constraint_tolerance``).
        iterations: linearised steps taken.
        data_residual_rms: RMS point-line / point-target distance at ``pose`` (m), NaN without data.
        constraint_distances_mm: per constraint set name (all sets the solver knows, used or not),
            the distance between the two sides of every pair at ``pose`` (mm), shape (k,).
        status: one line saying why it stopped.
        cost: the cost at ``pose``.
        n_data: usable data items.
        n_dropped: data items dropped as non-finite or degenerate.
    """

    pose: Pose
    converged: bool
    iterations: int
    data_residual_rms: float
    constraint_distances_mm: dict[str, FloatArray] = field(repr=False)
    status: str
    cost: float = float('nan')
    n_data: int = 0
    n_dropped: int = 0

    @property
    def max_constraint_distance_mm(self) -> float:
        """Largest pair distance over all sets (mm), 0 without constraints."""
        values = [d.max() for d in self.constraint_distances_mm.values() if d.size]
        return float(max(values)) if values else 0.0
