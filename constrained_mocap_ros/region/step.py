"""One linearised pose step from point-line correspondences and point-point constraints.

This is the region tracker's adapter to the solver: :class:`PoseStepper` uses
``constrained_mocap_ros.solver.PoseSolver.step`` (the solver engineer's per-iteration API, with
robust weights and adaptive LM damping) when it is importable, and otherwise :func:`solve_step`,
this file's compact normal-equation solve of the same system (paper eq. 6, 18, 19):

* point-line rows (eq. 6): ``sqrt(w) (X'(chi) x n - m) = 0``, linearised with the tree's point
  Jacobian, ``d(X x n) = -[n]_x dX``;
* point-point rows (eq. 18/19): ``sqrt(w_c) (P^a(chi) - P^b(chi)) = 0`` for every pair of an
  enabled constraint set (``P^b`` fixed for point-to-world sets); stacking both one-sided sets of
  the paper with the other side frozen is, to first order, this one row block with ``J_a - J_b``;
* Levenberg-Marquardt damping ``lambda * (diag(H) + 1)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose, hat3
from constrained_mocap_ros.model.types import ConstraintSet, Model

__all__ = ['Correspondences', 'PoseStepper', 'StepResult', 'solve_step']

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Correspondences:
    """Point-line correspondences of all cameras.

    Attributes:
        segments: shape (N,), segment index.
        ref_points: shape (N, 3), reference-configuration points (m).
        n: shape (N, 3), unit line directions (world).
        m: shape (N, 3), line moments ``c x n`` (m).
        weights: shape (N,), non-negative weights.
    """

    segments: npt.NDArray[np.intp]
    ref_points: FloatArray
    n: FloatArray
    m: FloatArray
    weights: FloatArray


@dataclass(frozen=True)
class StepResult:
    """Result of one step.

    Attributes:
        increment: shape (6 + n,), pose increment (root twist [omega, v], then joint angles).
        data_rms: RMS point-line distance before the step (m).
        constraint_rms: RMS point-point distance before the step (m), 0 without constraints.
    """

    increment: FloatArray
    data_rms: float
    constraint_rms: float


def solve_step(
    model: Model,
    pose: Pose,
    corr: Correspondences,
    constraint_sets: Sequence[ConstraintSet],
    *,
    constraint_weight_scale: float = 1.0,
    damping: float = 1e-3,
    data_weight: float = 1.0,
) -> StepResult:
    """Solve the damped normal equations of one Gauss-Newton step.

    Args:
        model: the model (its tree).
        pose: the current pose.
        corr: the image correspondences.
        constraint_sets: the enabled constraint sets.
        constraint_weight_scale: multiplies every set's weight.
        damping: LM damping lambda.
        data_weight: multiplies every correspondence weight (normalises the image term).

    Returns:
        The increment and the residuals before it.
    """
    tree = model.tree
    dof = tree.n_dof
    hess = np.zeros((dof, dof))
    grad = np.zeros(dof)
    data_rms = 0.0
    if corr.segments.shape[0]:
        x = tree.transform_points(pose, corr.segments, corr.ref_points)
        r = np.cross(x, corr.n) - corr.m  # (N, 3)
        jx = tree.point_jacobian(pose, corr.segments, x)  # (N, 3, D)
        a = np.einsum('nij,njd->nid', -hat3(corr.n), jx)  # d(X x n) = -[n]_x dX
        sw = np.sqrt(np.maximum(corr.weights, 0.0) * data_weight)
        a = (a * sw[:, None, None]).reshape(-1, dof)
        rw = (r * sw[:, None]).reshape(-1)
        hess += a.T @ a
        grad += a.T @ rw
        data_rms = float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
    csq, ccount = 0.0, 0
    for cset in constraint_sets:
        if not cset.pairs:
            continue
        pa, pb = model.constraint_points(pose, cset)
        seg_a = np.array([p.segment_a for p in cset.pairs], dtype=np.intp)
        seg_b = np.array([p.segment_b for p in cset.pairs], dtype=np.intp)
        ja = tree.point_jacobian(pose, seg_a, pa)
        moving = seg_b >= 0
        if moving.any():
            jb = np.zeros_like(ja)
            jb[moving] = tree.point_jacobian(pose, seg_b[moving], pb[moving])
            ja = ja - jb
        r = pa - pb
        w = np.sqrt(cset.weight * constraint_weight_scale)
        a = (w * ja).reshape(-1, dof)
        hess += a.T @ a
        grad += a.T @ (w * r).reshape(-1)
        csq += float(np.sum(r * r))
        ccount += r.shape[0]
    hess += damping * (np.diag(np.diag(hess)) + np.eye(dof))
    try:
        inc = -np.linalg.solve(hess, grad)
    except np.linalg.LinAlgError:
        inc = -np.linalg.lstsq(hess, grad, rcond=None)[0]
    return StepResult(inc, data_rms, float(np.sqrt(csq / ccount)) if ccount else 0.0)


class PoseStepper:
    """One pose step per call, through the project solver when available (else :func:`solve_step`).

    Args:
        model: the model.
        constraint_sets: the enabled constraint sets (empty: no constraints).
        constraint_weight_scale: multiplies every set's weight.
        damping: initial LM lambda.
        robust_scale: distance (m) at which the solver's Huber loss starts to down-weight.
        max_step: trust radius of one increment (rad / m).
        backend: 'auto' (solver if importable), 'solver' or 'local'.
        damping_mode: the solver's 'adaptive' (LM with a cost check per step) or 'fixed'
            (Tikhonov, one linear solve, no cost re-evaluation: cheaper per step).
    """

    def __init__(
        self,
        model: Model,
        constraint_sets: Sequence[ConstraintSet],
        *,
        constraint_weight_scale: float = 1.0,
        damping: float = 1e-3,
        robust_scale: float = 0.02,
        max_step: float = 0.2,
        backend: str = 'auto',
        damping_mode: str = 'adaptive',
    ) -> None:
        self.model = model
        self.constraint_sets = tuple(constraint_sets)
        self.constraint_weight_scale = constraint_weight_scale
        self.damping = damping
        self._solver = None
        self._lam = damping
        if backend in ('auto', 'solver'):
            try:
                from constrained_mocap_ros.solver.config import SolverConfig
                from constrained_mocap_ros.solver.data import Correspondences as SolverCorrespondences
                from constrained_mocap_ros.solver.data import PointTargets
                from constrained_mocap_ros.solver.optimizer import PoseSolver
            except ImportError:
                if backend == 'solver':
                    raise
            else:
                names = tuple(c.name for c in self.constraint_sets)
                cfg = SolverConfig(
                    damping=damping,
                    robust_scale=robust_scale,
                    max_step=max_step,
                    use_constraints=bool(names),
                    enabled_constraints=names if names else None,
                    constraint_weight_scale=constraint_weight_scale,
                    data_normalization='mean',
                    joint_limits='clamp',
                    damping_mode=damping_mode,
                )
                self._solver = PoseSolver(model, config=cfg)
                self._corr_cls = SolverCorrespondences
                self._targets_cls = PointTargets
        self.backend = 'solver' if self._solver is not None else 'local'
        self.last_status = ''
        self.last_accepted = True

    def reset(self) -> None:
        """Forget the adaptive damping (start of a frame)."""
        self._lam = self.damping

    def step(self, pose: Pose, corr: Correspondences, prior: tuple | None = None) -> tuple[Pose, float]:
        """One step; returns the new pose and the RMS point-line distance before it (m).

        Args:
            pose: current pose.
            corr: image correspondences.
            prior: optional ``(segments, ref_points, world_targets, weights)`` point targets (a
                temporal prior toward the predicted pose), solver backend only.
        """
        if self._solver is not None:
            sc = self._corr_cls(corr.segments, corr.ref_points, corr.n, corr.m, corr.weights)
            targets = self._targets_cls(*prior) if prior is not None else None
            new, info = self._solver.step(pose, sc, targets=targets, damping=self._lam)
            self._lam = info.damping
            self.last_status = str(info.status)
            self.last_accepted = bool(info.accepted)
            return new, float(info.data_residual_rms)
        total = float(np.sum(corr.weights)) or 1.0
        res = solve_step(self.model, pose, corr, self.constraint_sets,
                         constraint_weight_scale=self.constraint_weight_scale,
                         damping=self.damping, data_weight=1.0 / total)
        return self.model.tree.apply_increment(pose, res.increment, clamp_limits=True), res.data_rms
