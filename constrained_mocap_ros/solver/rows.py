"""Residual-row producers: each turns data or a constraint into linearised rows ``A chi ~ b``.

A producer only produces rows (STYLE.md item 5); :mod:`.optimizer` assembles, weights, regularises and
solves them. Rows come in :class:`RowBlock` groups of ``r`` rows per item (3 per point-line
correspondence, 3 per point pair, 1 per joint limit), linear in the ``6 + n`` pose increments
``chi = [omega, v, dtheta_1..dtheta_n]`` of :meth:`KinematicTree.apply_increment`: the linearised
residual of an item is ``b_i - A_i chi``, and ``|b_i|`` is its current residual (a distance in m).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kernels import compiled, numba_kernels
from constrained_mocap_ros.kinematics import KinematicTree, Pose

from .data import Correspondences, PointTargets
from .errors import SolverError

__all__ = [
    'ConstraintArrays',
    'RowBlock',
    'constraint_jacobian',
    'constraint_residuals',
    'constraint_rows',
    'relative_constraint_rows',
    'joint_limit_rows',
    'point_line_residuals',
    'point_line_rows',
    'point_target_residuals',
    'point_target_rows',
    'prepare_constraints',
]

FloatArray = npt.NDArray[np.float64]


class RowBlock(NamedTuple):
    """``k`` items of ``r`` linearised rows each.

    Rows on model points may come factored through the segment twists: every point of segment ``s``
    moves as ``dX = G(X) T_s chi`` with ``G(X) = [-[X]x, I]`` (3 x 6) and ``T_s`` (6 x (6 + n)) the
    world twists of the root and of the joints on the path to ``s`` (:func:`segment_twist_map`).
    Then ``jacobian`` holds the rows in twist coordinates, shape (k, r, 6), and ``A_i =
    jacobian_i @ twist_map[segments_i]``; the optimiser can accumulate ``A^T W A`` as one 6 x 6
    matrix per segment instead of a (k r) x (6 + n) product (see :meth:`dense` for the plain form).

    Attributes:
        name: what produced the rows ('point_line', 'point_target', 'constraints', 'joint_limits').
        jacobian: shape (k, r, 6 + n), ``A``; or (k, r, 6) when factored.
        residual: shape (k, r), ``b`` (m, or rad for joint limits).
        weights: shape (k,), cost weight of each item.
        robust: whether the robust loss applies to the items (data rows) or not (constraint rows).
        segments: factored form only: shape (k,), segment of each item.
        twist_map: factored form only: shape (S, 6, 6 + n).
    """

    name: str
    jacobian: FloatArray
    residual: FloatArray
    weights: FloatArray
    robust: bool
    segments: npt.NDArray[np.intp] | None = None
    twist_map: FloatArray | None = None

    def dense(self) -> FloatArray:
        """The rows ``A``, shape (k, r, 6 + n), whichever form the block is in."""
        if self.twist_map is None:
            return self.jacobian
        return np.einsum('kri,kij->krj', self.jacobian, self.twist_map[self.segments])


def segment_twist_map(tree: KinematicTree, pose: Pose) -> FloatArray:
    """``T_s`` of every segment at ``pose``, shape (S, 6, 6 + n).

    Columns: the root twist ``[omega, v]`` (identity), then joint j's current world twist
    ``(omega_j', -omega_j' x q_j')`` where joint j moves segment s, zero elsewhere; so that
    ``[-[X]x, I] T_s`` is the point Jacobian of :meth:`KinematicTree.point_jacobian`.
    """
    nseg = len(tree.segment_names)
    out = np.zeros((nseg, 6, tree.n_dof))
    out[:, :, :6] = np.eye(6)
    if tree.n_joints:
        twists = tree.world_joint_twists(pose)  # (n, 6)
        np.multiply(tree.affects[:, None, :], twists.T[None, :, :], out=out[:, :, 6:])
    return out


def point_twist_jacobian(world_points: FloatArray) -> FloatArray:
    """``G(X) = [-[X]x, I]``: the motion of points under a world twist, (P, 3) -> (P, 3, 6)."""
    p = world_points.shape[0]
    out = np.zeros((p, 3, 6))
    x, y, z = world_points[:, 0], world_points[:, 1], world_points[:, 2]
    # -[X]x: omega -> omega x X.
    out[:, 0, 1], out[:, 0, 2] = z, -y
    out[:, 1, 0], out[:, 1, 2] = -z, x
    out[:, 2, 0], out[:, 2, 1] = y, -x
    out[:, 0, 3] = out[:, 1, 4] = out[:, 2, 5] = 1.0
    return out


def _cross_columns(n: FloatArray, jac: FloatArray) -> FloatArray:
    """``n_i x J_i[:, k]`` for every column k: n (P, 3), jac (P, 3, D) -> (P, 3, D), i.e. ``[n]x J``."""
    out = np.empty_like(jac)
    n0, n1, n2 = n[:, 0, None], n[:, 1, None], n[:, 2, None]
    out[:, 0] = n1 * jac[:, 2] - n2 * jac[:, 1]
    out[:, 1] = n2 * jac[:, 0] - n0 * jac[:, 2]
    out[:, 2] = n0 * jac[:, 1] - n1 * jac[:, 0]
    return out


# ------------------------------------------------------------------------------------ data rows
def point_line_residuals(tree: KinematicTree, pose: Pose, corr: Correspondences,
                         kernels: str = 'numpy') -> tuple[FloatArray, FloatArray]:
    """World points and point-line residual vectors ``X' x n - m`` (eq. 5).

    Args:
        kernels: ``SolverConfig.kernels``; compiled: one loop
            (:func:`constrained_mocap_ros.kernels.numba_impl.point_line_residuals`, equal to round-off).

    Returns:
        world points (P, 3) in m, residual vectors (P, 3); for unit ``n`` the residual's norm is the
        point-line distance (m).
    """
    if compiled(kernels):
        return numba_kernels().point_line_residuals(
            tree.segment_transforms(pose), np.ascontiguousarray(corr.segments, np.int64),
            np.ascontiguousarray(corr.points, np.float64), np.ascontiguousarray(corr.lines_n, np.float64),
            np.ascontiguousarray(corr.lines_m, np.float64))
    world = tree.transform_points(pose, corr.segments, corr.points)
    return world, line_residual_vectors(world, corr.lines_n, corr.lines_m)


def line_residual_vectors(world: FloatArray, lines_n: FloatArray, lines_m: FloatArray) -> FloatArray:
    """``np.cross(world, lines_n) - lines_m`` of (P, 3) arrays, the same products and differences
    in the same order (bit-equal), without ``np.cross``'s axis handling (~40 us a call, four calls
    per solver step with keypoint rows)."""
    out = np.empty(np.broadcast_shapes(world.shape, lines_n.shape))
    x, y, z = world[:, 0], world[:, 1], world[:, 2]
    a, b, c = lines_n[:, 0], lines_n[:, 1], lines_n[:, 2]
    np.subtract(y * c, z * b, out=out[:, 0])
    np.subtract(z * a, x * c, out=out[:, 1])
    np.subtract(x * b, y * a, out=out[:, 2])
    out -= lines_m
    return out


def point_line_rows(
    tree: KinematicTree,
    pose: Pose,
    corr: Correspondences,
    *,
    world_points: FloatArray | None = None,
    twist_map: FloatArray | None = None,
    residual: FloatArray | None = None,
    kernels: str = 'numpy',
) -> RowBlock:
    """Linearised point-line rows (eq. 6-7): ``[n]x J(X') chi = X' x n - m``, three per correspondence.

    With the model at the current pose, ``X'(chi) ~ X' + J chi`` and
    ``(X' + J chi) x n - m = b - [n]x J chi`` with ``b = X' x n - m``; the three rows have rank two.

    Args:
        tree: the kinematic tree.
        pose: the current pose.
        corr: the correspondences (unit ``n``; see :func:`.data.clean_correspondences`).
        world_points: the points at ``pose`` if already computed, shape (P, 3).
        twist_map: :func:`segment_twist_map` at ``pose`` if already computed.
        residual: the residuals ``X' x n - m`` at ``pose`` if already computed (with ``world_points``).
        kernels: ``SolverConfig.kernels``; compiled: the rows in one loop
            (:func:`constrained_mocap_ros.kernels.numba_impl.point_line_jacobian`, equal to round-off).

    Returns:
        The rows in the factored form ``[n]x G(X') T_s`` (see :class:`RowBlock`).
    """
    if world_points is None:
        world_points = tree.transform_points(pose, corr.segments, corr.points)
        residual = None
    if twist_map is None:
        twist_map = segment_twist_map(tree, pose)
    if residual is None:
        residual = line_residual_vectors(world_points, corr.lines_n, corr.lines_m)
    if compiled(kernels):
        rows = numba_kernels().point_line_jacobian(np.ascontiguousarray(world_points, np.float64),
                                                   np.ascontiguousarray(corr.lines_n, np.float64))
    else:
        rows = _cross_columns(corr.lines_n, point_twist_jacobian(world_points))
    return RowBlock('point_line', rows, residual, corr.weights, True, corr.segments, twist_map)


def point_target_residuals(tree: KinematicTree, pose: Pose, targets: PointTargets) -> tuple[FloatArray, FloatArray]:
    """World points and residual vectors ``T - X'`` (m) of point targets."""
    world = tree.transform_points(pose, targets.segments, targets.points)
    return world, targets.targets - world


def point_target_rows(
    tree: KinematicTree,
    pose: Pose,
    targets: PointTargets,
    *,
    world_points: FloatArray | None = None,
    twist_map: FloatArray | None = None,
) -> RowBlock:
    """Linearised point-target rows ``J(X') chi = T - X'``, three per target (factored form)."""
    if world_points is None:
        world_points = tree.transform_points(pose, targets.segments, targets.points)
    if twist_map is None:
        twist_map = segment_twist_map(tree, pose)
    return RowBlock('point_target', point_twist_jacobian(world_points), targets.targets - world_points,
                    targets.weights, True, targets.segments, twist_map)


# ------------------------------------------------------------------------------ constraint rows
class ConstraintArrays(NamedTuple):
    """The enabled point pairs of all constraint sets, stacked.

    Attributes:
        names: names of the sets, in order.
        set_index: shape (k,), index into ``names`` of each pair.
        segments_a: shape (k,), segment of side a.
        points_a: shape (k, 3), reference coordinates of side a (m).
        segments_b: shape (k,), segment of side b, -1 for a world point.
        points_b: shape (k, 3), reference coordinates of side b, or its world position (m).
        weights: shape (k,), cost weight of each pair (set weight times the scale).
    """

    names: tuple[str, ...]
    set_index: npt.NDArray[np.intp]
    segments_a: npt.NDArray[np.intp]
    points_a: FloatArray
    segments_b: npt.NDArray[np.intp]
    points_b: FloatArray
    weights: FloatArray

    @property
    def moving_b(self) -> npt.NDArray[np.bool_]:
        """Pairs whose side b is on a segment (point-point), not fixed in the world."""
        return self.segments_b >= 0

    def __len__(self) -> int:
        return int(self.set_index.shape[0])


def prepare_constraints(
    constraint_sets: Sequence,
    n_segments: int,
    *,
    weights: Mapping[str, float] | None = None,
    scale: float = 1.0,
) -> ConstraintArrays:
    """Stack constraint sets (:class:`~constrained_mocap_ros.model.types.ConstraintSet`) for row production.

    Args:
        constraint_sets: the sets to use (already filtered to the enabled ones).
        n_segments: number of segments of the tree (index check).
        weights: per-set weight overrides by name.
        scale: factor on every weight.

    Raises:
        SolverError: unknown kind, bad segment index, negative weight, or an override naming no set.
    """
    weights = dict(weights or {})
    known = {c.name for c in constraint_sets}
    for name in weights:
        if name not in known:
            msg = f'constraint weight override: no enabled constraint set named {name!r} (have: {", ".join(sorted(known)) or "none"})'
            raise SolverError(msg)
    names, set_index, seg_a, pts_a, seg_b, pts_b, w = [], [], [], [], [], [], []
    for cset in constraint_sets:
        if cset.kind not in ('point_point', 'point_world'):
            msg = f'constraint set {cset.name!r}: kind {cset.kind!r} is not supported by the solver'
            raise SolverError(msg)
        weight = float(weights.get(cset.name, cset.weight)) * scale
        if not weight >= 0:
            msg = f'constraint set {cset.name!r}: weight {weight!r} must be >= 0'
            raise SolverError(msg)
        index = len(names)
        names.append(cset.name)
        for pair in cset.pairs:
            b = int(pair.segment_b) if cset.kind == 'point_point' else -1
            if not 0 <= pair.segment_a < n_segments or not -1 <= b < n_segments:
                msg = (f'constraint set {cset.name!r}: segment index {pair.segment_a} / {pair.segment_b} '
                       f'out of range (the tree has {n_segments} segments)')
                raise SolverError(msg)
            set_index.append(index)
            seg_a.append(int(pair.segment_a))
            pts_a.append(pair.point_a)
            seg_b.append(b)
            pts_b.append(pair.point_b)
            w.append(weight)
    return ConstraintArrays(
        tuple(names),
        np.array(set_index, dtype=np.intp),
        np.array(seg_a, dtype=np.intp),
        np.array(pts_a, dtype=np.float64).reshape(-1, 3),
        np.array(seg_b, dtype=np.intp),
        np.array(pts_b, dtype=np.float64).reshape(-1, 3),
        np.array(w, dtype=np.float64),
    )


def constraint_points(tree: KinematicTree, pose: Pose, cons: ConstraintArrays) -> tuple[FloatArray, FloatArray]:
    """World positions of sides a and b of every pair (eq. 16, 17): two (k, 3) arrays (m)."""
    moving = cons.moving_b
    segs = np.concatenate([cons.segments_a, cons.segments_b[moving]])
    pts = np.concatenate([cons.points_a, cons.points_b[moving]])
    world = tree.transform_points(pose, segs, pts)
    k = len(cons)
    world_b = cons.points_b.copy()
    world_b[moving] = world[k:]
    return world[:k], world_b


def constraint_residuals(tree: KinematicTree, pose: Pose, cons: ConstraintArrays) -> FloatArray:
    """``P_a - P_b`` of every pair (eq. 15), shape (k, 3), m."""
    a, b = constraint_points(tree, pose, cons)
    return a - b


def _side_jacobians(
    tree: KinematicTree, pose: Pose, cons: ConstraintArrays
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    moving = cons.moving_b
    a, b = constraint_points(tree, pose, cons)
    segs = np.concatenate([cons.segments_a, cons.segments_b[moving]])
    jac = tree.point_jacobian(pose, segs, np.concatenate([a, b[moving]]))
    k = len(cons)
    return a, b, jac[:k], jac[k:]


def constraint_rows(tree: KinematicTree, pose: Pose, cons: ConstraintArrays) -> RowBlock:
    """Soft constraint rows, both directions with the other side held fixed (eq. 18, 19).

    Side a moves onto the current side b: ``J_a chi = P_b - P_a``; for point-point pairs side b also
    moves onto the current side a: ``J_b chi = P_a - P_b``. Each row block has its pair's weight.
    Their gradient is that of the energy ``sum_pairs w |P_a - P_b|^2`` (both directions together
    give ``2 w (J_a - J_b)^T (P_a - P_b)``), which is what the optimiser evaluates as their cost.
    """
    a, b, jac_a, jac_b = _side_jacobians(tree, pose, cons)
    moving = cons.moving_b
    jacobian = np.concatenate([jac_a, jac_b])
    residual = np.concatenate([b - a, (a - b)[moving]])
    weights = np.concatenate([cons.weights, cons.weights[moving]])
    return RowBlock('constraints', jacobian, residual, weights, False)


def relative_constraint_rows(tree: KinematicTree, pose: Pose, cons: ConstraintArrays) -> RowBlock:
    """Constraint rows with both sides moving: ``(J_a - J_b) chi = P_b - P_a``, one block per pair.

    The exact Gauss-Newton rows of the constraint energy ``sum_pairs w |P_a - P_b|^2``. The paper's
    rows (:func:`constraint_rows`) have the same gradient, hence the same fixed point, but the
    Hessian ``w (J_a^T J_a + J_b^T J_b)`` instead of ``w (J_a - J_b)^T (J_a - J_b)``: they resist
    motions that move both sides together (a root translation, a shared parent joint) and, for
    sides on independent branches, ask each side to move all the way onto the other (the pair
    swaps and the distance does not shrink), so strongly weighted constraints converge slowly.
    """
    c, jac = constraint_jacobian(tree, pose, cons)
    return RowBlock('constraints', jac, -c, cons.weights, False)


def constraint_jacobian(tree: KinematicTree, pose: Pose, cons: ConstraintArrays) -> tuple[FloatArray, FloatArray]:
    """Exact linearisation of the hard constraints ``c(chi) = P_a - P_b = 0`` (both sides move).

    Returns:
        ``c`` shape (k, 3) (m) and ``dc/dchi = J_a - J_b`` shape (k, 3, 6 + n).
    """
    a, b, jac_a, jac_b = _side_jacobians(tree, pose, cons)
    jac = jac_a.copy()
    jac[cons.moving_b] -= jac_b
    return a - b, jac


# ------------------------------------------------------------------------------ joint limits
def joint_limit_rows(tree: KinematicTree, pose: Pose, weight: float) -> RowBlock | None:
    """Soft limit rows ``dtheta_j = limit_j - theta_j`` for joints outside their limits, or None."""
    theta = np.asarray(pose.theta, dtype=np.float64)
    target = np.clip(theta, tree.lower, tree.upper)
    bad = np.flatnonzero(target != theta)
    if bad.size == 0:
        return None
    jac = np.zeros((bad.size, 1, tree.n_dof))
    jac[np.arange(bad.size), 0, 6 + bad] = 1.0
    residual = (target - theta)[bad, None]
    return RowBlock('joint_limits', jac, residual, np.full(bad.size, float(weight)), False)
