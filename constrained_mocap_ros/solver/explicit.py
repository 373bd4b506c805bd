"""Explicitly (hard) constrained pose solve: the constraint sets as equalities (feasible null-space LM).

The comparison the paper draws in section 3.2 ("a deviation of less than 5 mm to an explicitly
modeled constrained kinematic chain"), and an inverse-kinematics solver for exact closed-chain
ground truth: give point targets instead of (or with) point-line correspondences.

Method (a projected Gauss-Newton / Levenberg-Marquardt on the constraint manifold):

1. *Projection* onto ``c(pose) = P_a - P_b = 0`` (both sides move, ``dc = (J_a - J_b) chi``): Newton
   steps with the minimum-norm solution of ``C chi = -c`` (SVD; redundant, rank-deficient
   constraints are fine), each bounded by ``max_step``, until every pair is closer than
   ``hard_constraint_tolerance`` (default 1e-9 m). Quadratic convergence.
2. *Data step* at a feasible pose: the data rows (the soft solver's producers, robust weights
   included) restricted to the null space ``N`` of ``C``: ``(N^T H N + lambda D) z = N^T g``,
   ``chi = N z``, bounded by ``max_step``; then project again (1). The step is kept if the data cost
   went down (lambda shrinks), else retried with a larger lambda.
3. Stop when ``|chi| < pose_change_tolerance`` at a feasible pose, or when a step lowers the data
   cost by less than ``cost_tolerance`` times it.

Every accepted iterate satisfies the constraints, so the result does too, whatever the data.

Joint limits (``respect_limits=True``): a joint that leaves its range becomes an equality
``theta_j = limit`` (an active set); a pinned joint is released when the step computed without its
pin would move it back into its range.

Part of the pose only (``free_dofs``): every step lies in the span of the free unknowns (root
twist 0-5, joint ``j`` at ``6 + j``), the rest of the pose stays as given; e.g. one limb re-fitted
to keypoints with the body kept (:mod:`constrained_mocap_ros.keypoints.limbs`).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Pose

from .config import SolverConfig
from .data import Correspondences, PointTargets
from .errors import SolverError
from .optimizer import DIAGONAL_FLOOR, PoseSolver, Problem, check_pose
from .results import SolveResult
from .rows import constraint_jacobian

__all__ = ['solve_explicit']

FloatArray = npt.NDArray[np.float64]

#: Newton iterations allowed for one projection onto the constraints (from a far start: the first).
PROJECTION_ITERATIONS = 100
#: A projection stops as stalled after this many Newton steps that do not halve the violation.
STALL_ITERATIONS = 4
#: ... or at once when the Newton step is shorter than this (rad / m): inconsistent constraints
#: (world points rounded in a model file) reach their least-squares floor and then only round-off moves.
NEGLIGIBLE_STEP = 1e-12


class _Equalities:
    """The hard constraints: active constraint pairs plus pinned joint limits."""

    def __init__(self, problem: Problem, respect_limits: bool, start: Pose, free: npt.NDArray[np.bool_]) -> None:
        self.problem = problem
        self.tree = problem.tree
        self.respect_limits = respect_limits
        self.pinned = np.full(self.tree.n_joints, np.nan)
        #: (6 + n, m): the free unknowns' columns of the identity; every step is basis @ z.
        self.basis = np.eye(self.tree.n_dof)[:, free]
        self.free = free
        self.all_free = bool(free.all())
        self.free_joints = free[6:]
        self.update_limits(start)

    def update_limits(self, pose: Pose) -> None:
        """Pin every joint outside its range at the limit it crossed."""
        if not self.respect_limits:
            return
        th = np.asarray(pose.theta)
        low, high = th < self.tree.lower - 1e-12, th > self.tree.upper + 1e-12
        new = np.isnan(self.pinned) & (low | high) & self.free_joints  # a held joint stays as it is
        self.pinned[new & low] = self.tree.lower[new & low]
        self.pinned[new & high] = self.tree.upper[new & high]

    def evaluate(self, pose: Pose) -> tuple[FloatArray, FloatArray]:
        """Stacked violations (m / rad) and their Jacobian (rows, 6 + n)."""
        dof = self.tree.n_dof
        rows, jac = [np.zeros(0)], [np.zeros((0, dof))]
        cons = self.problem.cons
        if len(cons):
            c, cj = constraint_jacobian(self.tree, pose, cons)
            rows.append(c.reshape(-1))
            jac.append(cj.reshape(-1, dof))
        idx = np.flatnonzero(~np.isnan(self.pinned))
        if idx.size:
            rows.append(np.asarray(pose.theta)[idx] - self.pinned[idx])
            lj = np.zeros((idx.size, dof))
            lj[np.arange(idx.size), 6 + idx] = 1.0
            jac.append(lj)
        return np.concatenate(rows), np.concatenate(jac)

    def worst(self, c: FloatArray) -> float:
        """Largest violation: pair distance (m) for constraint pairs, |angle| (rad) for pinned limits."""
        if c.size == 0:
            return 0.0
        k = 3 * len(self.problem.cons)
        pairs = np.linalg.norm(c[:k].reshape(-1, 3), axis=1) if k else np.zeros(0)
        return float(max(pairs.max(initial=0.0), np.abs(c[k:]).max(initial=0.0)))

    def free_columns(self, jac: FloatArray) -> FloatArray:
        """The Jacobian's columns of the free unknowns (``jac @ basis``)."""
        return jac if self.all_free else jac[:, self.free]

    def step_from_free(self, z: FloatArray) -> FloatArray:
        """The full increment ``basis @ z`` of a step ``z`` in the free unknowns."""
        if self.all_free:
            return z
        chi = np.zeros(self.tree.n_dof)
        chi[self.free] = z
        return chi

    def null_space(self, jac: FloatArray, rank_tolerance: float, *,
                   full: bool = True) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        """SVD pieces of the Jacobian: U, s, V^T (all rows with ``full``, else the first min(shape))
        and its numerical rank."""
        u, s, vt = np.linalg.svd(jac, full_matrices=full)
        rank = int(np.count_nonzero(s > rank_tolerance * s[0])) if s.size and s[0] > 0 else 0
        return u, s, vt, rank

    def project(self, pose: Pose, cfg: SolverConfig, iterations: int) -> tuple[Pose, float, bool]:
        """Minimum-norm Newton projection onto the equalities; returns (pose, worst violation, ok)."""
        worst = 0.0
        best, stalled = float('inf'), 0
        self.update_limits(pose)
        for _ in range(iterations):
            c, jac = self.evaluate(pose)
            worst = self.worst(c)
            if worst <= cfg.hard_constraint_tolerance:
                return pose, worst, True
            # Inconsistent constraints (e.g. rounded world points) converge to a least-squares
            # residual instead of zero: stop once Newton no longer halves the violation.
            stalled = stalled + 1 if worst > 0.5 * best else 0
            best = min(best, worst)
            if stalled >= STALL_ITERATIONS:
                return pose, worst, False
            u, s, vt, rank = self.null_space(self.free_columns(jac), cfg.rank_tolerance, full=False)
            if rank == 0:
                return pose, worst, False
            chi = self.step_from_free(-vt[:rank].T @ ((u[:, :rank].T @ c) / s[:rank]))
            norm = float(np.linalg.norm(chi))
            # At a least-squares floor the step only shuffles round-off (1e-15): nothing left to gain.
            if not np.isfinite(norm) or norm < NEGLIGIBLE_STEP:
                return pose, worst, False
            if norm > cfg.max_step:
                chi *= cfg.max_step / norm
            pose = self.tree.apply_increment(pose, chi)
            self.update_limits(pose)
        worst = self.worst(self.evaluate(pose)[0])
        return pose, worst, worst <= cfg.hard_constraint_tolerance


def solve_explicit(
    model_or_tree: object,
    pose: Pose,
    correspondences: Correspondences | None = None,
    *,
    targets: PointTargets | None = None,
    constraints: Sequence | None = None,
    config: SolverConfig | None = None,
    enabled_constraints: Sequence[str] | None = None,
    respect_limits: bool = True,
    free_dofs: npt.ArrayLike | None = None,
) -> SolveResult:
    """Minimise the data term subject to the active constraint sets holding exactly.

    Args:
        model_or_tree: a Model or a KinematicTree.
        pose: the starting pose (need not satisfy the constraints).
        correspondences: point-line data (as for the soft solver).
        targets: point-target data ``(segment, reference point, world target, weight)``: inverse
            kinematics; directions the targets leave free stay close to ``pose``.
        constraints: constraint sets replacing the model's.
        config: solver options; uses max_iterations, pose_change_tolerance, damping (initial LM
            lambda of the reduced problem), damping_factor, max_damping, max_step, the robust loss,
            hard_constraint_tolerance, rank_tolerance, use_constraints / enabled_constraints. Set
            weights are irrelevant here.
        enabled_constraints: per-call list of the constraint sets to enforce.
        respect_limits: keep joint angles inside their limits (active set), else ignore limits.
        free_dofs: shape (6 + n,) bools, the unknowns the solve may change (root twist, then the
            joints); the others keep their values of ``pose``. None: all.

    Returns:
        A :class:`~constrained_mocap_ros.solver.SolveResult`: ``converged`` means ``|chi|`` fell below
        ``pose_change_tolerance`` at a pose where every active pair is closer than
        ``hard_constraint_tolerance``; ``cost`` is the data cost alone. If the constraints cannot be
        met exactly (a world point out of reach, or world points rounded in a model file) the
        solve continues on the least-squares constraint set, and the result is not converged and
        says so in ``status``.

    Raises:
        SolverError: malformed pose or data, unknown constraint names.
    """
    solver = PoseSolver(model_or_tree, config=config, constraints=constraints)
    cfg = solver.config
    tree = solver.tree
    check_pose(tree, pose)
    problem = solver.problem(correspondences, targets=targets, enabled_constraints=enabled_constraints)
    free = np.ones(tree.n_dof, dtype=bool) if free_dofs is None else np.asarray(free_dofs, dtype=bool)
    if free.shape != (tree.n_dof,) or not free.any():
        msg = f'free_dofs: expected {tree.n_dof} bools with at least one True, got shape {free.shape}'
        raise SolverError(msg)
    eq = _Equalities(problem, respect_limits, pose, free)

    def data_cost(current: Pose) -> float:
        _, dist = problem.data_distances(current)
        return problem.data_cost(dist)

    def result(current: Pose, converged: bool, iterations: int, status: str) -> SolveResult:
        _, dist = problem.data_distances(current)
        rms = float(np.sqrt(np.mean(dist**2))) if dist.size else float('nan')
        return SolveResult(current, converged, iterations, rms, solver.constraint_distances_mm(current), status,
                           problem.data_cost(dist), problem.n_data, problem.n_dropped)

    if problem.data_equations == 0 and not len(problem.cons):
        return result(pose, False, 0, 'nothing to solve: no usable data and no active constraints')

    current, worst, feasible = eq.project(pose, cfg, PROJECTION_ITERATIONS)
    # Without an exact solution, iterate on the least-squares constraint set the projection found.
    limit = cfg.hard_constraint_tolerance if feasible else 1.5 * worst
    inconsistent = '' if feasible else (
        f'; constraints cannot be met exactly: best violation {worst:.3e} m > {cfg.hard_constraint_tolerance:g} m')
    cost = data_cost(current)
    lam = cfg.damping
    def reduced_system(hess, grad):
        """Null space of the current equalities and the reduced normal equations, or None if none."""
        _, jac = eq.evaluate(current)
        if jac.shape[0]:
            _, _, vt, rank = eq.null_space(eq.free_columns(jac), cfg.rank_tolerance)
            null = eq.basis @ vt[rank:].T if not eq.all_free else vt[rank:].T
        else:
            null = eq.basis
        if null.shape[1] == 0:
            return None
        h_z = null.T @ hess @ null
        diag = np.diag(h_z).copy()
        return null, h_z, null.T @ grad, np.maximum(diag, DIAGONAL_FLOOR * max(diag.max(), 1.0))

    def reduced_step(system, lam):
        null, h_z, g_z, scale = system
        try:
            z = np.linalg.solve(h_z + lam * np.diag(scale), g_z)
        except np.linalg.LinAlgError:
            return None
        return null @ z if np.all(np.isfinite(z)) else None

    for iteration in range(1, cfg.max_iterations + 1):
        blocks, _, _ = problem.row_blocks(current, soft_constraints=False)
        hess, grad = problem.normal_equations(blocks)
        # Release a pinned limit if the step without that pin moves the joint back into its range.
        for j in np.flatnonzero(~np.isnan(eq.pinned)):
            held = eq.pinned[j]
            eq.pinned[j] = np.nan
            system = reduced_system(hess, grad)
            chi = reduced_step(system, lam) if system is not None else None
            inward = chi is not None and (chi[6 + j] > 0 if held <= tree.lower[j] else chi[6 + j] < 0)
            if not inward:
                eq.pinned[j] = held
        system = reduced_system(hess, grad)
        if system is None:
            return result(current, feasible, iteration, 'converged: the constraints fix the pose completely' + inconsistent)
        null, h_z, g_z, scale = system
        while True:
            try:
                z = np.linalg.solve(h_z + lam * np.diag(scale), g_z)
            except np.linalg.LinAlgError:
                z = None
            if z is not None and np.all(np.isfinite(z)):
                chi = null @ z
                norm = float(np.linalg.norm(chi))
                if norm > cfg.max_step:
                    chi *= cfg.max_step / norm
                    norm = cfg.max_step
                if norm < cfg.pose_change_tolerance:
                    return result(current, feasible, iteration,
                                  f'converged: |chi| = {norm:.2e}, constraints within {worst:.1e} m' + inconsistent)
                pinned = eq.pinned.copy()
                trial, worst_trial, _ = eq.project(tree.apply_increment(current, chi), cfg, PROJECTION_ITERATIONS)
                trial_cost = data_cost(trial) if worst_trial <= limit else float('inf')
                if not trial_cost <= cost:
                    eq.pinned = pinned  # limits crossed by a rejected trial stay free
                if trial_cost <= cost:
                    flat = cost - trial_cost <= cfg.cost_tolerance * cost
                    current, cost, worst = trial, trial_cost, worst_trial
                    lam = max(lam / cfg.damping_factor, cfg.min_damping)
                    if flat:
                        return result(current, feasible, iteration,
                                      f'converged: relative cost change below {cfg.cost_tolerance:g}, '
                                      f'constraints within {worst:.1e} m' + inconsistent)
                    break
            lam *= cfg.damping_factor
            if lam > cfg.max_damping:
                return result(current, feasible, iteration,
                              f'converged: no feasible step lowers the data cost, constraints within {worst:.1e} m'
                              + inconsistent)
    return result(current, False, cfg.max_iterations,
                  f'iteration cap ({cfg.max_iterations}) reached; constraints within {worst:.1e} m' + inconsistent)
