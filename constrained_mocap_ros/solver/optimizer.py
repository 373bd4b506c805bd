"""The soft-constrained pose optimiser: assemble rows, regularise, solve, apply (paper sections 2.3, 3.2).

Every iteration stacks the point-line rows (eq. 6-7), the point-target rows, the soft constraint
rows in both directions (eq. 18, 19) and, if asked, soft joint-limit rows into ``A chi = b`` with
cost weights ``W`` (data weights times robust IRLS weights; constraint set weights), solves the
damped normal equations ``(A^T W A + lambda D) chi = A^T W b``, bounds ``|chi|`` by a trust radius,
applies the increment (Rodrigues for the root twist, :meth:`KinematicTree.apply_increment`) and
re-transforms the model. The row producers live in :mod:`.rows`; nothing here knows what a row means.

Cost (what the adaptive damping compares before and after a step)::

    E(pose) = N * sum_i w_i rho(d_i)  +  K * sum_j c_j rho_k(e_j)  +  sum_pairs w_k |P_a - P_b|^2
              (+ soft joint-limit rows)

with ``d_i`` the point-line or point-target distance (m), ``rho`` the robust loss, ``N`` the data
normalisation (``1 / sum_i w_i`` for 'mean'), ``w_k`` the constraint set's weight; ``e_j`` the
point-line distance of a detected 2D keypoint's model point to its viewing ray, ``c_j`` its
confidence, ``rho_k`` the keypoint loss and ``K = keypoint_weight / sum_j c_j`` (no keypoint term at
weight 0). Its gradient is
that of both the paper's two-direction rows and the 'relative' rows, so both have E's minimum as
their fixed point.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels
from constrained_mocap_ros.kinematics import KinematicTree, Pose

from .config import SolverConfig
from .data import Correspondences, PointTargets, clean_correspondences, clean_targets
from .damped import bounded, damped_solve
from .errors import SolverError
from .results import SolveResult, StepInfo
from .robust import LOSS_CODES, robust_cost, robust_weights
from .rows import (
    ConstraintArrays,
    RowBlock,
    constraint_residuals,
    constraint_rows,
    joint_limit_rows,
    point_line_residuals,
    point_line_rows,
    point_target_residuals,
    point_target_rows,
    prepare_constraints,
    relative_constraint_rows,
    segment_twist_map,
)

__all__ = ['PoseSolver', 'SolveResult', 'StepInfo', 'resolve_model', 'solve', 'step']

FloatArray = npt.NDArray[np.float64]

# Relative floor of the Levenberg-Marquardt scaling diag(A^T W A): keeps a pose parameter that no
# row observes (an occluded limb without constraints) damped instead of singular.
DIAGONAL_FLOOR = 1e-9


def resolve_model(model_or_tree: object, constraints: Sequence | None) -> tuple[KinematicTree, tuple]:
    """The tree and constraint sets of a :class:`~constrained_mocap_ros.model.types.Model` or a tree.

    Args:
        model_or_tree: a Model (its ``tree`` and ``constraints``) or a KinematicTree.
        constraints: constraint sets replacing the model's (required to have any with a bare tree).
    """
    if isinstance(model_or_tree, KinematicTree):
        tree = model_or_tree
        sets = tuple(constraints or ())
    else:
        tree = getattr(model_or_tree, 'tree', None)
        if not isinstance(tree, KinematicTree):
            msg = f'expected a Model or KinematicTree, got {type(model_or_tree).__name__}'
            raise SolverError(msg)
        sets = tuple(constraints) if constraints is not None else tuple(getattr(model_or_tree, 'constraints', ()))
    names = [c.name for c in sets]
    if len(set(names)) != len(names):
        msg = f'duplicate constraint set names in {names}'
        raise SolverError(msg)
    return tree, sets


def check_pose(tree: KinematicTree, pose: Pose) -> None:
    """Raise SolverError unless ``pose`` fits ``tree`` and is finite."""
    m2w = np.asarray(pose.model2world)
    theta = np.asarray(pose.theta)
    if m2w.shape != (4, 4) or theta.shape != (tree.n_joints,):
        msg = (f'pose: model2world shape {m2w.shape} (want (4, 4)), theta shape {theta.shape} '
               f'(want ({tree.n_joints},))')
        raise SolverError(msg)
    if not (np.isfinite(m2w).all() and np.isfinite(theta).all()):
        raise SolverError('pose: model2world or theta contains NaN or inf')


class Problem:
    """One frame's cleaned data and constraint rows, with cost evaluation and row assembly.

    Shared by the soft optimiser and the explicit solver; built by :meth:`PoseSolver.problem`.
    """

    def __init__(
        self,
        tree: KinematicTree,
        config: SolverConfig,
        corr: Correspondences | None,
        targets: PointTargets | None,
        cons: ConstraintArrays,
        keypoints: Correspondences | None = None,
    ) -> None:
        self.tree = tree
        self.config = config
        self.n_dropped = 0
        self.corr = None
        self.targets = None
        # Sorted by segment once, so the per-segment accumulation of the normal equations slices
        # (the compiled accumulation indexes by segment and needs no order).
        if corr is not None and len(corr):
            self.corr, dropped = clean_correspondences(corr, len(tree.segment_names), config.kernels)
            if not compiled(config.kernels):
                self.corr = self.corr.subset(np.argsort(self.corr.segments, kind='stable'))
            self.n_dropped += dropped
        if targets is not None and len(targets):
            self.targets, dropped = clean_targets(targets, len(tree.segment_names), config.kernels)
            if np.any(self.targets.segments[1:] < self.targets.segments[:-1]):  # (the tracker's prior is sorted)
                self.targets = self.targets.subset(np.argsort(self.targets.segments, kind='stable'))
            self.n_dropped += dropped
        self.cons = cons
        self._kernel_args: tuple[tuple, tuple] | None = None
        self._pair_args: tuple | None = None
        self._data_weights: FloatArray | None = None
        n_lines = len(self.corr) if self.corr is not None else 0
        n_targets = len(self.targets) if self.targets is not None else 0
        self.n_data = n_lines + n_targets
        w_lines = self.corr.weights if self.corr is not None else np.zeros(0)
        w_targets = self.targets.weights if self.targets is not None else np.zeros(0)
        self.data_equations = 2 * np.count_nonzero(w_lines) + 3 * np.count_nonzero(w_targets)
        total = float(w_lines.sum() + w_targets.sum())
        self.data_scale = 1.0 / total if (config.data_normalization == 'mean' and total > 0) else 1.0
        # Keypoint rows: their own confidence-weighted mean times keypoint_weight; none at weight 0,
        # so that the problem is then exactly the one without keypoints.
        self.keypoints = None
        self.keypoint_scale = 0.0
        if keypoints is not None and len(keypoints) and config.keypoint_weight > 0:
            kp, dropped = clean_correspondences(keypoints, len(tree.segment_names), config.kernels)
            self.n_dropped += dropped
            kp_total = float(kp.weights.sum())
            if kp_total > 0:
                self.keypoints = kp.subset(np.argsort(kp.segments, kind='stable'))
                self.keypoint_scale = config.keypoint_weight / kp_total
                self.data_equations += 2 * int(np.count_nonzero(kp.weights))

    # ------------------------------------------------------------------ evaluation
    def data_distances(self, pose: Pose) -> tuple[list, FloatArray]:
        """Per data block: (world points, residual vectors); and all distances (m) stacked."""
        parts = []
        if self.corr is not None:
            parts.append(point_line_residuals(self.tree, pose, self.corr, self.config.kernels))
        if self.targets is not None:
            parts.append(point_target_residuals(self.tree, pose, self.targets))
        kernels = self.config.kernels
        dist = np.concatenate([_row_norms(r, kernels) for _, r in parts]) if parts else np.zeros(0)
        return parts, dist

    def data_weights(self) -> FloatArray:
        """User weights of all data items, stacked like :meth:`data_distances` (made once: a step
        evaluates the cost two or three times)."""
        if self._data_weights is None:
            w = []
            if self.corr is not None:
                w.append(self.corr.weights)
            if self.targets is not None:
                w.append(self.targets.weights)
            self._data_weights = np.concatenate(w) if w else np.zeros(0)
        return self._data_weights

    def data_cost(self, dist: FloatArray) -> float:
        """Normalised robust data cost of the stacked distances (m) of :meth:`data_distances`."""
        cfg = self.config
        return self.data_scale * float(np.dot(self.data_weights(), robust_cost(dist, cfg.robust_loss, cfg.robust_scale)))

    def keypoint_cost(self, pose: Pose) -> float:
        """``keypoint_weight`` times the confidence-weighted mean robust keypoint cost at ``pose``."""
        if self.keypoints is None:
            return 0.0
        _, res = point_line_residuals(self.tree, pose, self.keypoints)
        return self._keypoint_cost(np.linalg.norm(res, axis=1))

    def _keypoint_cost(self, dist: FloatArray) -> float:
        """:meth:`keypoint_cost` of the keypoint rows' point-line distances (m)."""
        cfg = self.config
        rho = robust_cost(dist, cfg.keypoint_robust_loss, cfg.keypoint_robust_scale)
        return self.keypoint_scale * float(np.dot(self.keypoints.weights, rho))

    def limit_cost(self, pose: Pose) -> float:
        """Soft joint-limit cost ``w sum excess^2`` at ``pose`` (0 unless ``joint_limits == 'soft'``)."""
        if self.config.joint_limits != 'soft':
            return 0.0
        theta = np.asarray(pose.theta)
        excess = theta - np.clip(theta, self.tree.lower, self.tree.upper)
        return self.config.joint_limit_weight * float(np.dot(excess, excess))

    def constraint_cost(self, pose: Pose) -> float:
        """Constraint energy ``sum w |P_a - P_b|^2`` plus the soft joint-limit cost at ``pose``."""
        cost = self.limit_cost(pose)
        if len(self.cons):
            if compiled(self.config.kernels):
                c = numba_kernels().pair_residuals(self.tree.segment_transforms(pose), *self._pair_kernel_args()[:4])
            else:
                c = constraint_residuals(self.tree, pose, self.cons)
            cost += float(np.dot(self.cons.weights, np.einsum('ij,ij->i', c, c)))
        return cost

    def cost(self, pose: Pose) -> tuple[float, float]:
        """Total cost and RMS data distance (m) at ``pose``."""
        if self._fused_data():
            lines, targets = self._data_kernel_args()
            dist = numba_kernels().data_distances(self.tree.segment_transforms(pose), *lines[:4], *targets[:3])
        else:
            _, dist = self.data_distances(pose)
        rms = float(np.sqrt(np.mean(dist**2))) if dist.size else float('nan')
        return self.data_cost(dist) + self.keypoint_cost(pose) + self.constraint_cost(pose), rms

    # ------------------------------------------------------------------ rows
    def row_blocks(self, pose: Pose, *, soft_constraints: bool = True) -> tuple[list[RowBlock], float, float]:
        """All row blocks at ``pose`` with their final weights (robust IRLS weights folded in).

        Args:
            pose: the current pose.
            soft_constraints: include the constraint rows (the explicit solver leaves them out).

        Returns:
            blocks, the cost at ``pose`` and the RMS data distance (m).
        """
        cfg = self.config
        parts, dist = self.data_distances(pose)
        cost = self.data_cost(dist)
        rms = float(np.sqrt(np.mean(dist**2))) if dist.size else float('nan')
        robust = robust_weights(dist, cfg.robust_loss, cfg.robust_scale) * self.data_scale
        blocks: list[RowBlock] = []
        offset = 0
        tmap = segment_twist_map(self.tree, pose) if parts else None
        if self.corr is not None:
            world, res = parts[0]
            blk = point_line_rows(self.tree, pose, self.corr, world_points=world, twist_map=tmap, residual=res,
                                  kernels=self.config.kernels)
            k = len(self.corr)
            blocks.append(blk._replace(weights=blk.weights * robust[offset:offset + k]))
            offset += k
        if self.targets is not None:
            world, _ = parts[-1]
            blk = point_target_rows(self.tree, pose, self.targets, world_points=world, twist_map=tmap)
            k = len(self.targets)
            blocks.append(blk._replace(weights=blk.weights * robust[offset:offset + k]))
        if self.keypoints is not None:
            kp = self.keypoints
            world, res = point_line_residuals(self.tree, pose, kp)
            if tmap is None:
                tmap = segment_twist_map(self.tree, pose)
            blk = point_line_rows(self.tree, pose, kp, world_points=world, twist_map=tmap, residual=res)
            kp_dist = np.linalg.norm(res, axis=1)
            robust_kp = robust_weights(kp_dist, cfg.keypoint_robust_loss, cfg.keypoint_robust_scale)
            blocks.append(blk._replace(name='keypoints', weights=blk.weights * robust_kp * self.keypoint_scale))
            cost += self._keypoint_cost(kp_dist)  # keypoint_cost(pose) from the residuals at hand
        if soft_constraints and len(self.cons):
            rows = constraint_rows if cfg.constraint_rows == 'paper' else relative_constraint_rows
            blocks.append(rows(self.tree, pose, self.cons))
        if cfg.joint_limits == 'soft':
            limits = joint_limit_rows(self.tree, pose, cfg.joint_limit_weight)
            if limits is not None:
                blocks.append(limits)
        cost += self.constraint_cost(pose) if soft_constraints else self.limit_cost(pose)
        return blocks, cost, rms

    def fused_step(self) -> bool:
        """Whether a step on this problem runs as one compiled call (``_fused_step``): compiled
        kernels with ``config.fused_step``, adaptive damping, no soft joint-limit rows, no 'paper'
        constraint rows, a tree with joints and at least one data row (keypoint rows go along).
        Elsewhere the step is composed in Python (each piece still compiled where :meth:`_fused_data`)."""
        cfg = self.config
        return (cfg.fused_step and cfg.damping_mode == 'adaptive'
                and cfg.joint_limits != 'soft' and not (len(self.cons) and cfg.constraint_rows == 'paper')
                and self.tree.n_joints > 0 and self._fused_data())

    def _fused_data(self) -> bool:
        """Whether :meth:`normal_system` and :meth:`cost` take the data rows through the compiled
        data kernels (compiled kernels and at least one point-line or point-target row)."""
        return compiled(self.config.kernels) and (self.corr is not None or self.targets is not None)

    def _pair_kernel_args(self) -> tuple:
        """The constraint pairs as the pair kernels take them: sides a and b, weights (made once)."""
        if self._pair_args is None:
            c = self.cons
            self._pair_args = tuple(np.ascontiguousarray(a, dt) for a, dt in (
                (c.segments_a, np.int64), (c.points_a, np.float64), (np.where(c.moving_b, c.segments_b, -1), np.int64),
                (c.points_b, np.float64), (c.weights, np.float64)))
        return self._pair_args

    def _data_kernel_args(self) -> tuple[tuple, tuple]:
        """The point-line and point-target arrays as the data kernels take them (made once)."""
        if self._kernel_args is None:
            c, t = self.corr, self.targets
            if c is None:
                lines = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
            else:
                lines = tuple(np.ascontiguousarray(a, dt) for a, dt in (
                    (c.segments, np.int64), (c.points, np.float64), (c.lines_n, np.float64), (c.lines_m, np.float64),
                    (c.weights, np.float64)))
            if t is None:
                targets = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
            else:
                targets = tuple(np.ascontiguousarray(a, dt) for a, dt in (
                    (t.segments, np.int64), (t.points, np.float64), (t.targets, np.float64), (t.weights, np.float64)))
            self._kernel_args = (lines, targets)
        return self._kernel_args

    def _keypoint_kernel_args(self) -> tuple:
        """The keypoint rows as the fused step takes them (zero rows without keypoints)."""
        kp = self.keypoints
        if kp is None:
            return _NO_LINES
        return tuple(np.ascontiguousarray(a, dt) for a, dt in (
            (kp.segments, np.int64), (kp.points, np.float64), (kp.lines_n, np.float64), (kp.lines_m, np.float64),
            (kp.weights, np.float64)))

    def normal_system(self, pose: Pose, *, soft_constraints: bool = True) -> tuple[FloatArray, FloatArray, float, float]:
        """``H``, ``g`` (:meth:`normal_equations` of :meth:`row_blocks`), the cost and the RMS data
        distance (m) at ``pose``.

        With compiled kernels the point-line and point-target blocks go through one call of
        :func:`constrained_mocap_ros.kernels.numba_impl.data_normal_equations` (residuals, robust
        weights, rows and their per-segment sums; no row arrays), and the relative constraint
        rows' residuals give their cost: the same operations in the same order as the blocks, so
        the same numbers (test/solver/test_kernels.py).
        """
        if not self._fused_data():
            blocks, cost, rms = self.row_blocks(pose, soft_constraints=soft_constraints)
            hess, grad = self.normal_equations(blocks)
            return hess, grad, cost, rms
        cfg = self.config
        tmap = segment_twist_map(self.tree, pose)
        lines, targets = self._data_kernel_args()
        dist, hess, grad = numba_kernels().data_normal_equations(
            self.tree.segment_transforms(pose), tmap, *lines, *targets, LOSS_CODES[cfg.robust_loss],
            float(cfg.robust_scale), float(self.data_scale))
        cost = self.data_cost(dist)
        rms = float(np.sqrt(np.mean(dist**2))) if dist.size else float('nan')
        blocks: list[RowBlock] = []
        if self.keypoints is not None:
            kp = self.keypoints
            world, res = point_line_residuals(self.tree, pose, kp)
            blk = point_line_rows(self.tree, pose, kp, world_points=world, twist_map=tmap, residual=res)
            kp_dist = np.linalg.norm(res, axis=1)
            robust_kp = robust_weights(kp_dist, cfg.keypoint_robust_loss, cfg.keypoint_robust_scale)
            blocks.append(blk._replace(name='keypoints', weights=blk.weights * robust_kp * self.keypoint_scale))
            cost += self._keypoint_cost(kp_dist)
        cons_residual = None
        if soft_constraints and len(self.cons):
            if cfg.constraint_rows == 'paper':
                blocks.append(constraint_rows(self.tree, pose, self.cons))
            else:
                # The relative rows straight into H and g (numba_impl.pair_normal_equations: the
                # rows of relative_constraint_rows, summed in another order); c = P_a - P_b.
                cons_residual = numba_kernels().pair_normal_equations(
                    self.tree.segment_transforms(pose), tmap, *self._pair_kernel_args(), hess, grad)
        if cfg.joint_limits == 'soft':
            limits = joint_limit_rows(self.tree, pose, cfg.joint_limit_weight)
            if limits is not None:
                blocks.append(limits)
        if not soft_constraints:
            cost += self.limit_cost(pose)
        elif cons_residual is not None:
            c = self.limit_cost(pose)
            c += float(np.dot(self.cons.weights, np.einsum('ij,ij->i', cons_residual, cons_residual)))
            cost += c
        else:
            cost += self.constraint_cost(pose)
        hess, grad = self.normal_equations(blocks, start=(hess, grad))
        return hess, grad, cost, rms

    def normal_equations(self, blocks: Sequence[RowBlock],
                         start: tuple[FloatArray, FloatArray] | None = None) -> tuple[FloatArray, FloatArray]:
        """``H = A^T W A`` (D, D) and ``g = A^T W b`` (D,) of the stacked blocks.

        Factored blocks (rows through segment twists) are accumulated per segment as 6 x 6
        matrices and mapped once: ``H += T_s^T (sum_i w_i L_i^T L_i) T_s`` — O(k) work instead of
        O(k D^2), the same numbers. With compiled kernels (``config.kernels``) the factored blocks
        are accumulated by :func:`constrained_mocap_ros.kernels.numba_impl.segment_normal_equations`.

        Args:
            blocks: the row blocks.
            start: ``(H, g)`` of blocks already summed, added to in place (default zeros).
        """
        dof = self.tree.n_dof
        if start is None:
            hess = np.zeros((dof, dof))
            grad = np.zeros(dof)
        else:
            hess, grad = start
        use_kernel = compiled(self.config.kernels)
        for blk in blocks:
            k, r, cols = blk.jacobian.shape
            if k == 0:
                continue
            if blk.twist_map is not None and use_kernel:
                # The kernel weights the rows itself: no weighted copies of the block here.
                h, g = numba_kernels().segment_normal_equations(
                    np.ascontiguousarray(blk.jacobian, dtype=np.float64), np.ascontiguousarray(blk.residual, dtype=np.float64),
                    np.ascontiguousarray(blk.weights, dtype=np.float64), np.ascontiguousarray(blk.segments, dtype=np.int64),
                    np.ascontiguousarray(blk.twist_map, dtype=np.float64))
                hess += h
                grad += g
                continue
            sw = np.sqrt(blk.weights)
            rows = blk.jacobian * sw[:, None, None]
            rhs = blk.residual * sw[:, None]
            if blk.twist_map is None:
                a = rows.reshape(k * r, cols)
                hess += a.T @ a
                grad += a.T @ rhs.reshape(k * r)
                continue
            # Per segment: sum_i L_i^T L_i and sum_i L_i^T b_i (6 x 6, 6), then all segments'
            # T_s^T (.) T_s at once as one product of the stacked twist maps.
            nseg = blk.twist_map.shape[0]
            rows_t = np.swapaxes(rows, 1, 2)
            seg_h = np.zeros((nseg, 6, 6))
            seg_g = np.zeros((nseg, 6))
            np.add.at(seg_h, blk.segments, rows_t @ rows)
            np.add.at(seg_g, blk.segments, (rows_t @ rhs[:, :, None])[:, :, 0])
            tmap = blk.twist_map.reshape(nseg * 6, dof)
            hess += tmap.T @ (seg_h @ blk.twist_map).reshape(nseg * 6, dof)
            grad += tmap.T @ seg_g.reshape(nseg * 6)
        return hess, grad

    def apply(self, pose: Pose, chi: FloatArray) -> Pose:
        """``pose`` moved by ``chi``, clamped to the joint limits in 'clamp' mode."""
        return self.tree.apply_increment(pose, chi, clamp_limits=self.config.joint_limits == 'clamp')


def _row_norms(rows: FloatArray, kernels: str) -> FloatArray:
    """``np.linalg.norm(rows, axis=1)`` of (N, 3) residuals; compiled: the same sums in one loop
    (:func:`constrained_mocap_ros.kernels.numba_impl.row_norms`, bit-equal; numpy's reduction along a
    3-long axis was ~0.1 ms per call here, several calls per step)."""
    if compiled(kernels):
        return numba_kernels().row_norms(np.ascontiguousarray(rows, np.float64))
    return np.linalg.norm(rows, axis=1)


def _limits(problem: Problem, pose: Pose) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    if problem.config.joint_limits != 'clamp' or problem.tree.n_joints == 0:
        return None
    return np.asarray(pose.theta, dtype=np.float64), problem.tree.lower, problem.tree.upper


def _step(problem: Problem, pose: Pose, lam: float) -> tuple[Pose, StepInfo]:
    """One accepted (or given-up) damped Gauss-Newton step on ``problem``."""
    cfg = problem.config
    if problem.fused_step():
        return _fused_step(problem, pose, lam)
    dof = problem.tree.n_dof
    hess, grad, cost, rms = problem.normal_system(pose)
    diag = np.diag(hess).copy()
    common = dict(cost=cost, data_residual_rms=rms, n_data=problem.n_data, n_dropped=problem.n_dropped)
    zero = np.zeros(dof)
    if cfg.damping_mode == 'fixed':
        limits = _limits(problem, pose)
        chi = damped_solve(hess, grad, np.full(dof, cfg.damping + DIAGONAL_FLOOR * max(diag.max(), 1.0)), limits,
                            cfg.kernels)
        if chi is None:
            return pose, StepInfo(zero, 0.0, False, False, lam, cost_after=cost, attempts=1,
                                  status='linear solve failed', **common)
        chi = bounded(chi, cfg.max_step)
        norm = float(np.linalg.norm(chi))
        return problem.apply(pose, chi), StepInfo(
            chi, norm, True, norm < cfg.pose_change_tolerance, lam, cost_after=float('nan'), attempts=1,
            status='step', **common)
    scale = np.maximum(diag, DIAGONAL_FLOOR * max(diag.max(), 1e-300))
    limits = _limits(problem, pose)
    attempts = 0
    while True:
        attempts += 1
        chi = damped_solve(hess, grad, lam * scale, limits, cfg.kernels)
        if chi is None:
            lam *= cfg.damping_factor
        else:
            chi = bounded(chi, cfg.max_step)
            norm = float(np.linalg.norm(chi))
            new_pose = problem.apply(pose, chi)
            if norm < cfg.pose_change_tolerance:
                # Below the threshold the cost comparison is round-off; take the step and stop.
                cost_after, _ = problem.cost(new_pose)
                return new_pose, StepInfo(chi, norm, True, True, max(lam / cfg.damping_factor, cfg.min_damping),
                                          cost_after=cost_after, attempts=attempts, status='converged', **common)
            cost_after, _ = problem.cost(new_pose)
            if np.isfinite(cost_after) and cost_after <= cost:
                flat = cost - cost_after <= cfg.cost_tolerance * cost
                return new_pose, StepInfo(chi, norm, True, flat, max(lam / cfg.damping_factor, cfg.min_damping),
                                          cost_after=cost_after, attempts=attempts,
                                          status='converged (cost change)' if flat else 'step', **common)
            lam *= cfg.damping_factor
        if lam > cfg.max_damping:
            return pose, StepInfo(zero, 0.0, False, False, cfg.max_damping, cost_after=cost, attempts=attempts,
                                  status=f'no step lowers the cost (damping above {cfg.max_damping:g})', **common)


def _fused_step(problem: Problem, pose: Pose, lam: float) -> tuple[Pose, StepInfo]:
    """:func:`_step` as one compiled call (:func:`constrained_mocap_ros.kernels.numba_impl.lm_step`:
    the same sequence, equal to round-off); only where :meth:`Problem.fused_step` says it applies."""
    cfg = problem.config
    tree = problem.tree
    lines, targets = problem._data_kernel_args()
    keypoints = problem._keypoint_kernel_args()
    pairs = problem._pair_kernel_args() if len(problem.cons) else _NO_PAIRS
    kern = numba_kernels()
    m2w, theta, chi, status, damping, cost, cost_after, rms, attempts, norm = kern.lm_step(
        np.ascontiguousarray(pose.model2world, np.float64), np.ascontiguousarray(pose.theta, np.float64),
        *tree.step_kernel_args(), *lines, *targets, *keypoints, *pairs, LOSS_CODES[cfg.robust_loss],
        float(cfg.robust_scale), float(problem.data_scale), LOSS_CODES[cfg.keypoint_robust_loss],
        float(cfg.keypoint_robust_scale), float(problem.keypoint_scale), float(lam), float(cfg.damping_factor),
        float(cfg.min_damping), float(cfg.max_damping), float(cfg.max_step), float(cfg.pose_change_tolerance), float(cfg.cost_tolerance), DIAGONAL_FLOOR,
        cfg.joint_limits == 'clamp', tree.lower, tree.upper)
    common = dict(cost=cost, data_residual_rms=rms, n_data=problem.n_data, n_dropped=problem.n_dropped)
    name = kern.STEP_STATUS[status]
    if name == 'rejected':
        return pose, StepInfo(chi, 0.0, False, False, damping, cost_after=cost, attempts=attempts,
                              status=f'no step lowers the cost (damping above {cfg.max_damping:g})', **common)
    return Pose(m2w, theta), StepInfo(chi, norm, True, name != 'step', damping, cost_after=cost_after,
                                      attempts=attempts, status=name, **common)


#: The constraint pairs of a problem without any (the step kernel's arguments).
_NO_PAIRS = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
_NO_LINES = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))


class PoseSolver:
    """Soft-constrained pose solver for one model (or tree) and one configuration.

    Args:
        model_or_tree: a :class:`~constrained_mocap_ros.model.types.Model` or a
            :class:`~constrained_mocap_ros.kinematics.KinematicTree`.
        config: options; defaults to ``SolverConfig()``.
        constraints: constraint sets replacing the model's (needed to have any with a bare tree).

    Raises:
        SolverError: ``config.enabled_constraints`` names an unknown set.
    """

    def __init__(
        self,
        model_or_tree: object,
        *,
        config: SolverConfig | None = None,
        constraints: Sequence | None = None,
    ) -> None:
        self.tree, self.constraint_sets = resolve_model(model_or_tree, constraints)
        self.config = config if config is not None else SolverConfig()
        self._by_name = {c.name: c for c in self.constraint_sets}
        if self.config.enabled_constraints is not None:
            self._check_names(self.config.enabled_constraints, 'SolverConfig.enabled_constraints')
        self._all = prepare_constraints(self.constraint_sets, len(self.tree.segment_names))
        self._default_cons: tuple[tuple[str, ...], ConstraintArrays] | None = None  # problem() without overrides

    def _check_names(self, names: Sequence[str], where: str) -> None:
        for name in names:
            if name not in self._by_name:
                msg = f'{where}: no constraint set named {name!r} (have: {", ".join(self._by_name) or "none"})'
                raise SolverError(msg)

    def active_constraint_sets(self, enabled_constraints: Sequence[str] | None = None) -> tuple:
        """The constraint sets a solve uses: per-call names, else the config's, else each set's flag."""
        if not self.config.use_constraints:
            return ()
        if enabled_constraints is not None:
            if isinstance(enabled_constraints, str):
                enabled_constraints = (enabled_constraints,)
            self._check_names(enabled_constraints, 'enabled_constraints')
            names = set(enabled_constraints)
        elif self.config.enabled_constraints is not None:
            names = set(self.config.enabled_constraints)
        else:
            names = {c.name for c in self.constraint_sets if c.enabled}
        return tuple(c for c in self.constraint_sets if c.name in names)

    def problem(
        self,
        correspondences: Correspondences | None = None,
        *,
        targets: PointTargets | None = None,
        constraint_weights: Mapping[str, float] | None = None,
        enabled_constraints: Sequence[str] | None = None,
        keypoints: Correspondences | None = None,
    ) -> Problem:
        """Clean the data and stack the active constraint sets (done once per frame by ``solve``)."""
        active = self.active_constraint_sets(enabled_constraints)
        if constraint_weights is None and enabled_constraints is None:
            # The tracker's steps: the same sets every call; their stacked arrays are made once
            # (the sets are the solver's own, fixed at construction; keyed by which are active).
            key = tuple(c.name for c in active)
            if self._default_cons is None or self._default_cons[0] != key:
                self._default_cons = (key, prepare_constraints(active, len(self.tree.segment_names),
                                                               scale=self.config.constraint_weight_scale))
            cons = self._default_cons[1]
        else:
            cons = prepare_constraints(active, len(self.tree.segment_names), weights=constraint_weights,
                                       scale=self.config.constraint_weight_scale)
        return Problem(self.tree, self.config, correspondences, targets, cons, keypoints)

    def constraint_distances_mm(self, pose: Pose) -> dict[str, FloatArray]:
        """Pair distances (mm) of every constraint set at ``pose``, by set name."""
        if not len(self._all):
            return {name: np.zeros(0) for name in self._by_name}
        d = np.linalg.norm(constraint_residuals(self.tree, pose, self._all), axis=1) * 1e3
        return {name: d[self._all.set_index == i] for i, name in enumerate(self._all.names)}

    def step(
        self,
        pose: Pose,
        correspondences: Correspondences | None = None,
        *,
        targets: PointTargets | None = None,
        constraint_weights: Mapping[str, float] | None = None,
        enabled_constraints: Sequence[str] | None = None,
        damping: float | None = None,
        keypoints: Correspondences | None = None,
    ) -> tuple[Pose, StepInfo]:
        """One linearised step for the given correspondences (the tracker recomputes them between steps).

        Args:
            pose: the current pose.
            correspondences: point-line data.
            targets: point-target data.
            constraint_weights: per-set weight overrides by name.
            enabled_constraints: per-call list of constraint sets to use.
            damping: lambda from the previous step's ``info.damping``; defaults to ``config.damping``.
            keypoints: point-line rows of detected 2D keypoints (weights: detection confidences),
                used with ``config.keypoint_weight`` and the keypoint robust loss.

        Returns:
            The new pose (the input pose if the step was rejected or impossible) and the step's info.

        Raises:
            SolverError: malformed pose or data.
        """
        check_pose(self.tree, pose)
        problem = self.problem(correspondences, targets=targets, constraint_weights=constraint_weights,
                               enabled_constraints=enabled_constraints, keypoints=keypoints)
        lam = self.config.damping if damping is None else float(damping)
        if problem.data_equations < self.config.min_data_equations:
            cost, rms = problem.cost(pose)
            return pose, StepInfo(np.zeros(self.tree.n_dof), 0.0, False, False, lam, cost, cost, rms,
                                  problem.n_data, problem.n_dropped, 0, _too_few(problem, self.config))
        return _step(problem, pose, lam)

    def solve(
        self,
        pose: Pose,
        correspondences: Correspondences | None = None,
        *,
        targets: PointTargets | None = None,
        constraint_weights: Mapping[str, float] | None = None,
        enabled_constraints: Sequence[str] | None = None,
        max_iterations: int | None = None,
        keypoints: Correspondences | None = None,
    ) -> SolveResult:
        """Iterate :meth:`step` on fixed data until ``|chi| < pose_change_tolerance`` or the cap.

        Returns:
            The result; ``converged`` is False (and the pose unchanged) with too few data equations.

        Raises:
            SolverError: malformed pose or data, unknown constraint names.
        """
        check_pose(self.tree, pose)
        cfg = self.config
        problem = self.problem(correspondences, targets=targets, constraint_weights=constraint_weights,
                               enabled_constraints=enabled_constraints, keypoints=keypoints)
        if problem.data_equations < cfg.min_data_equations:
            return self._result(problem, pose, False, 0, _too_few(problem, cfg))
        cap = cfg.max_iterations if max_iterations is None else int(max_iterations)
        lam = cfg.damping
        status = f'iteration cap ({cap}) reached'
        converged = False
        iterations = 0
        for iterations in range(1, cap + 1):  # noqa: B007 (iterations is reported)
            pose, info = _step(problem, pose, lam)
            lam = info.damping
            if info.converged:
                converged = True
                if info.step_norm < cfg.pose_change_tolerance:
                    status = f'converged: |chi| = {info.step_norm:.2e} < {cfg.pose_change_tolerance:g}'
                else:
                    status = f'converged: relative cost change below {cfg.cost_tolerance:g}'
                break
            if not info.accepted:
                status = info.status
                break
        return self._result(problem, pose, converged, iterations, status)

    def _result(self, problem: Problem, pose: Pose, converged: bool, iterations: int, status: str) -> SolveResult:
        cost, rms = problem.cost(pose)
        return SolveResult(pose, converged, iterations, rms, self.constraint_distances_mm(pose), status,
                           cost, problem.n_data, problem.n_dropped)


def _too_few(problem: Problem, cfg: SolverConfig) -> str:
    return (f'too few correspondences: {problem.data_equations} data equations from {problem.n_data} usable items '
            f'({problem.n_dropped} dropped as non-finite), need {cfg.min_data_equations}')


def solve(
    model_or_tree: object,
    pose: Pose,
    correspondences: Correspondences | None = None,
    *,
    targets: PointTargets | None = None,
    constraints: Sequence | None = None,
    config: SolverConfig | None = None,
    constraint_weights: Mapping[str, float] | None = None,
    enabled_constraints: Sequence[str] | None = None,
) -> SolveResult:
    """Soft-constrained solve: ``PoseSolver(model_or_tree, config=..., constraints=...).solve(...)``."""
    solver = PoseSolver(model_or_tree, config=config, constraints=constraints)
    return solver.solve(pose, correspondences, targets=targets, constraint_weights=constraint_weights,
                        enabled_constraints=enabled_constraints)


def step(
    model_or_tree: object,
    pose: Pose,
    correspondences: Correspondences | None = None,
    *,
    targets: PointTargets | None = None,
    constraints: Sequence | None = None,
    config: SolverConfig | None = None,
    constraint_weights: Mapping[str, float] | None = None,
    enabled_constraints: Sequence[str] | None = None,
    damping: float | None = None,
) -> tuple[Pose, StepInfo]:
    """One linearised step: ``PoseSolver(...).step(...)`` (build the solver once in a loop instead)."""
    solver = PoseSolver(model_or_tree, config=config, constraints=constraints)
    return solver.step(pose, correspondences, targets=targets, constraint_weights=constraint_weights,
                       enabled_constraints=enabled_constraints, damping=damping)
