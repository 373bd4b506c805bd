"""Solver options: one frozen dataclass whose field names are the YAML keys and ROS parameter names."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from constrained_mocap_ros.kernels import KERNELS

from .errors import SolverError

__all__ = ['CONSTRAINT_ROWS', 'DAMPING_MODES', 'DATA_NORMALIZATIONS', 'JOINT_LIMIT_MODES', 'ROBUST_LOSSES', 'SolverConfig']

#: Robust losses on the point-line / point-target distance.
ROBUST_LOSSES = ('huber', 'cauchy', 'none')
#: 'adaptive': Levenberg-Marquardt (lambda shrinks after a step that lowers the cost, grows and the step
#: is retried after one that raises it); 'fixed': one Tikhonov-damped step per call, always taken.
DAMPING_MODES = ('adaptive', 'fixed')
#: 'clamp': joint angles are clipped to their limits after every increment; 'soft': violated limits
#: add penalty rows; 'none': limits are ignored.
JOINT_LIMIT_MODES = ('clamp', 'soft', 'none')
#: 'mean': data weights are divided by their sum, so constraint weights mean the same whatever the
#: number of correspondences; 'sum': plain sum over correspondences (the paper's stacked system).
DATA_NORMALIZATIONS = ('mean', 'sum')
#: 'paper': eq. 18 and 19, each side pulled onto the other with the other held fixed;
#: 'relative': ``(J_a - J_b) chi = P_b - P_a`` (both sides move), the exact Gauss-Newton rows of the same cost.
CONSTRAINT_ROWS = ('paper', 'relative')


@dataclass(frozen=True)
class SolverConfig:
    """Options of :class:`~constrained_mocap_ros.solver.PoseSolver` and of the explicit solver.

    Weights are cost weights: a row block with weight ``w`` adds ``w * |residual|^2`` to the cost and
    ``w * J^T J`` to the normal equations ``(A^T W A + lambda D) chi = A^T W b``.

    Attributes:
        max_iterations: iteration cap of ``solve``.
        pose_change_tolerance: convergence threshold on the increment norm ``|chi|`` (rad for the
            rotation and joint parts, m for the translation part).
        cost_tolerance: also converged when an accepted step lowers the cost by less than this
            fraction of it (a flat valley: weakly observed parameters drifting without gain).
        damping: initial Levenberg-Marquardt lambda (dimensionless, multiplies ``diag(A^T W A)``) in
            'adaptive' mode; the fixed Tikhonov weight (multiplies the identity) in 'fixed' mode.
        damping_mode: one of :data:`DAMPING_MODES`.
        damping_factor: factor by which the adaptive lambda grows after a rejected step and shrinks
            after an accepted one.
        max_damping: adaptive lambda above which the step is given up (the pose is a minimum for the
            given data, or the problem is hopeless).
        min_damping: lower bound of the adaptive lambda.
        max_step: trust-region radius: an increment longer than this (rad / m) is scaled down to it.
        robust_loss: one of :data:`ROBUST_LOSSES` (iteratively reweighted least squares).
        robust_scale: distance (m) at which the robust loss starts to down-weight a correspondence.
        joint_limits: one of :data:`JOINT_LIMIT_MODES`.
        joint_limit_weight: cost weight of a soft joint-limit row (per rad^2).
        use_constraints: master switch of the soft constraint rows.
        enabled_constraints: names of the constraint sets to use; None uses each set's own
            ``enabled`` flag.
        constraint_weight_scale: factor on every constraint set's own weight.
        constraint_rows: one of :data:`CONSTRAINT_ROWS` (same cost and fixed point, different
            convergence).
        data_normalization: one of :data:`DATA_NORMALIZATIONS`.
        min_data_equations: fewer independent data equations than this (2 per point-line
            correspondence, 3 per point target) gives a non-converged result without moving the pose.
        keypoint_weight: weight of the keypoint rows (point-line rows of detected 2D keypoints,
            ``keypoints=`` of solve/step) relative to the data rows: their confidence-weighted mean
            robust cost counts this many times the data rows' (0: keypoints ignored, the solve is
            exactly the one without them).
        keypoint_robust_loss: robust loss of the keypoint rows, one of :data:`ROBUST_LOSSES`.
        keypoint_robust_scale: distance (m) at which the keypoint rows' loss down-weights (a
            detector's landmark is centimetres from the model's point even when it is right).
        hard_constraint_tolerance: explicit solver only: the constraints count as satisfied when every
            pair is closer than this (m).
        rank_tolerance: explicit solver only: singular values of the constraint Jacobian below this
            times the largest count as zero (redundant constraints).
        kernels: the normal-equation assembly of the point rows as a compiled kernel ('numba'),
            numpy ('numpy', the reference) or numba when it imports ('auto');
            see :mod:`constrained_mocap_ros.kernels`.
        fused_step: with compiled kernels, a whole Levenberg-Marquardt step as one compiled call
            (the same sequence, equal to round-off; ~0.2 instead of ~0.6 ms a step at 7 x VGA)
            where the step allows it (adaptive damping, no soft joint-limit rows, relative constraint
            rows; keypoint rows go along); False composes it in Python from the compiled pieces.
    """

    max_iterations: int = 30
    pose_change_tolerance: float = 1e-8
    cost_tolerance: float = 1e-10
    damping: float = 1e-4
    damping_mode: str = 'adaptive'
    damping_factor: float = 10.0
    max_damping: float = 1e8
    min_damping: float = 1e-12
    max_step: float = 0.5
    robust_loss: str = 'huber'
    robust_scale: float = 0.02
    joint_limits: str = 'clamp'
    joint_limit_weight: float = 1e3
    use_constraints: bool = True
    enabled_constraints: tuple[str, ...] | None = None
    constraint_weight_scale: float = 1.0
    constraint_rows: str = 'relative'
    data_normalization: str = 'mean'
    min_data_equations: int = 6
    keypoint_weight: float = 0.0
    keypoint_robust_loss: str = 'cauchy'
    keypoint_robust_scale: float = 0.05
    hard_constraint_tolerance: float = 1e-9
    rank_tolerance: float = 1e-9
    kernels: str = 'numpy'
    fused_step: bool = True

    def __post_init__(self) -> None:
        choices = {
            'damping_mode': DAMPING_MODES,
            'robust_loss': ROBUST_LOSSES,
            'keypoint_robust_loss': ROBUST_LOSSES,
            'joint_limits': JOINT_LIMIT_MODES,
            'data_normalization': DATA_NORMALIZATIONS,
            'constraint_rows': CONSTRAINT_ROWS,
            'kernels': KERNELS,
        }
        for name, allowed in choices.items():
            value = getattr(self, name)
            if value not in allowed:
                msg = f'SolverConfig.{name}: {value!r} is not one of {", ".join(allowed)}'
                raise SolverError(msg)
        positive = (
            'pose_change_tolerance', 'cost_tolerance', 'damping_factor', 'max_damping', 'min_damping', 'max_step',
            'robust_scale', 'keypoint_robust_scale', 'hard_constraint_tolerance', 'rank_tolerance',
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and value == value):
                msg = f'SolverConfig.{name}: {value!r} must be a positive number'
                raise SolverError(msg)
        for name in ('damping', 'joint_limit_weight', 'constraint_weight_scale', 'keypoint_weight'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0):
                msg = f'SolverConfig.{name}: {value!r} must be a non-negative number'
                raise SolverError(msg)
        for name in ('max_iterations', 'min_data_equations'):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < (1 if name == 'max_iterations' else 0):
                msg = f'SolverConfig.{name}: {value!r} must be a positive integer'
                raise SolverError(msg)
        if self.damping_factor <= 1.0:
            msg = f'SolverConfig.damping_factor: {self.damping_factor!r} must be > 1'
            raise SolverError(msg)
        if self.enabled_constraints is not None:
            names = self.enabled_constraints
            if isinstance(names, str) or not all(isinstance(n, str) for n in names):
                msg = f'SolverConfig.enabled_constraints: {names!r} must be a list of set names or None'
                raise SolverError(msg)
            object.__setattr__(self, 'enabled_constraints', tuple(names))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, where: str = 'solver config') -> SolverConfig:
        """Build from a mapping (a YAML section or ROS parameters); unknown keys are an error.

        Args:
            values: field name -> value.
            where: names the file / section for error messages.

        Raises:
            SolverError: unknown key or invalid value.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            msg = f'{where}: unknown solver option(s) {", ".join(unknown)} (known: {", ".join(sorted(known))})'
            raise SolverError(msg)
        try:
            return cls(**dict(values))
        except SolverError as err:
            raise SolverError(f'{where}: {err}') from err

    def to_dict(self) -> dict[str, Any]:
        """Field name -> value (tuples as lists), for YAML and parameter declaration."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out
