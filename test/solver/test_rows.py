"""Residual-row producers: point-line distances, linearisations against finite differences."""
from __future__ import annotations

import numpy as np

from constrained_mocap_ros.model.types import ConstraintSet, PointPair
from constrained_mocap_ros.solver import Correspondences, PointTargets
from constrained_mocap_ros.solver.data import clean_correspondences
from constrained_mocap_ros.solver.robust import robust_cost, robust_weights
from constrained_mocap_ros.solver.rows import (
    constraint_residuals,
    constraint_rows,
    point_line_residuals,
    point_line_rows,
    point_target_rows,
    prepare_constraints,
    relative_constraint_rows,
)
from constrained_mocap_ros.solver.problems import random_pose, surface_samples, synthetic_tree


def _setup(seed: int = 0):
    rng = np.random.default_rng(seed)
    tree = synthetic_tree(12, rng)
    pose = random_pose(tree, rng, joint_sigma=0.4)
    seg, pts = surface_samples(tree, rng, 40)
    return rng, tree, pose, seg, pts


def test_point_line_residual_norm_is_distance() -> None:
    rng, tree, pose, seg, pts = _setup()
    world = tree.transform_points(pose, seg, pts)
    centre = rng.normal(size=(40, 3)) * 3
    direction = rng.normal(size=(40, 3))
    corr, _ = clean_correspondences(Correspondences.from_rays(seg, pts, centre, direction), len(tree.segment_names))
    _, res = point_line_residuals(tree, pose, corr)
    n = direction / np.linalg.norm(direction, axis=1, keepdims=True)
    rel = world - centre
    expected = np.linalg.norm(rel - np.sum(rel * n, axis=1, keepdims=True) * n, axis=1)
    np.testing.assert_allclose(np.linalg.norm(res, axis=1), expected, rtol=1e-12, atol=1e-12)


def test_point_line_rows_linearise_the_residual() -> None:
    rng, tree, pose, seg, pts = _setup(1)
    world = tree.transform_points(pose, seg, pts)
    # Lines through points 5 cm off the model points, so the residuals are not zero.
    centre = world + rng.normal(scale=0.05, size=world.shape)
    corr, _ = clean_correspondences(
        Correspondences.from_rays(seg, pts, centre + rng.normal(size=(40, 3)), rng.normal(size=(40, 3))),
        len(tree.segment_names))
    blk = point_line_rows(tree, pose, corr)
    dense = blk.dense()
    assert dense.shape == (40, 3, tree.n_dof) and blk.robust
    # The factored rows are [n]x J with the tree's point Jacobian J.
    world = tree.transform_points(pose, corr.segments, corr.points)
    jac = tree.point_jacobian(pose, corr.segments, world)
    np.testing.assert_allclose(dense, np.cross(corr.lines_n[:, :, None], jac, axis=1), atol=1e-12)
    chi = rng.normal(scale=1e-6, size=tree.n_dof)
    _, after = point_line_residuals(tree, tree.apply_increment(pose, chi), corr)
    # Linear model: residual(chi) = b - A chi.
    predicted = blk.residual - dense @ chi
    np.testing.assert_allclose(after, predicted, atol=1e-11)
    # Rank two per correspondence ([n]x annihilates n).
    assert np.linalg.matrix_rank(dense[0]) == 2


def test_factored_normal_equations_equal_the_dense_ones() -> None:
    from constrained_mocap_ros.solver import PoseSolver

    rng, tree, pose, seg, pts = _setup(5)
    corr = Correspondences.from_rays(seg, pts, rng.normal(size=(40, 3)) * 3, rng.normal(size=(40, 3)),
                                     rng.uniform(0.5, 2.0, 40))
    problem = PoseSolver(tree).problem(corr)
    blocks, _, _ = problem.row_blocks(pose)
    hess, grad = problem.normal_equations(blocks)
    dense = [b._replace(jacobian=b.dense(), segments=None, twist_map=None) for b in blocks]
    hess_d, grad_d = problem.normal_equations(dense)
    np.testing.assert_allclose(hess, hess_d, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(grad, grad_d, rtol=1e-10, atol=1e-12)


def test_point_target_rows_linearise_the_residual() -> None:
    rng, tree, pose, seg, pts = _setup(2)
    targets = PointTargets(seg, pts, rng.normal(size=(40, 3)))
    blk = point_target_rows(tree, pose, targets)
    chi = rng.normal(scale=1e-6, size=tree.n_dof)
    after = targets.targets - tree.transform_points(tree.apply_increment(pose, chi), seg, pts)
    np.testing.assert_allclose(after, blk.residual - blk.dense() @ chi, atol=1e-11)


def _constraints(tree) -> list[ConstraintSet]:
    return [
        ConstraintSet('pp', 'point_point', 3.0, (PointPair(2, (0.1, 0.2, 0.3), 4, (0.0, -0.1, 0.2)),
                                                PointPair(6, (0.0, 0.0, 0.1), 8, (0.1, 0.0, 0.0)))),
        ConstraintSet('pw', 'point_world', 5.0, (PointPair(10, (0.0, 0.1, 0.0), -1, (1.0, 2.0, 0.5)),)),
    ]


def test_constraint_rows_both_directions_eq_18_19() -> None:
    _, tree, pose, _, _ = _setup(3)
    cons = prepare_constraints(_constraints(tree), len(tree.segment_names))
    blk = constraint_rows(tree, pose, cons)
    c = constraint_residuals(tree, pose, cons)
    # Rows: side a of each pair (3), then side b of the point-point pairs (2).
    assert blk.jacobian.shape == (5, 3, tree.n_dof) and not blk.robust
    np.testing.assert_allclose(blk.residual[:3], -c)
    np.testing.assert_allclose(blk.residual[3:], c[:2])
    np.testing.assert_allclose(blk.weights, [3.0, 3.0, 5.0, 3.0, 3.0])


def test_paper_and_relative_constraint_rows_share_cost_and_gradient() -> None:
    rng, tree, pose, _, _ = _setup(4)
    cons = prepare_constraints(_constraints(tree), len(tree.segment_names), weights={'pw': 2.0}, scale=10.0)
    np.testing.assert_allclose(cons.weights, [30.0, 30.0, 20.0])

    def cost_grad(blk):
        w = np.repeat(blk.weights, 3)
        a = blk.jacobian.reshape(-1, tree.n_dof)
        b = blk.residual.reshape(-1)
        return float(np.dot(w, b * b)), a.T @ (w * b)

    paper = cost_grad(constraint_rows(tree, pose, cons))
    relative = cost_grad(relative_constraint_rows(tree, pose, cons))
    # Same gradient (fixed point); the paper's two directions count a point-point pair twice at chi = 0.
    np.testing.assert_allclose(paper[1], relative[1], rtol=1e-9, atol=1e-12)
    c = constraint_residuals(tree, pose, cons)
    np.testing.assert_allclose(relative[0], energy_of(cons, c), rtol=1e-12)
    np.testing.assert_allclose(paper[0], energy_of(cons, c) + float(np.dot(cons.weights[:2], np.sum(c[:2] ** 2, axis=1))),
                               rtol=1e-12)
    # And the gradient is the true one of E = sum_pairs w |P_a - P_b|^2.
    def energy(p):
        c = constraint_residuals(tree, p, cons)
        return float(np.dot(cons.weights, np.sum(c * c, axis=1)))
    eps = 1e-6
    num = np.array([(energy(tree.apply_increment(pose, eps * e)) - energy(tree.apply_increment(pose, -eps * e)))
                    / (2 * eps) for e in np.eye(tree.n_dof)])
    # dE/dchi = -2 A^T W b for residuals b - A chi.
    np.testing.assert_allclose(-2.0 * relative[1], num, rtol=1e-5, atol=1e-6)


def energy_of(cons, c) -> float:
    return float(np.dot(cons.weights, np.sum(c * c, axis=1)))


def test_robust_weights_and_costs() -> None:
    d = np.array([0.0, 0.005, 0.01, 0.02, 0.1])
    np.testing.assert_allclose(robust_weights(d, 'none', 0.01), 1.0)
    np.testing.assert_allclose(robust_weights(d, 'huber', 0.01), [1, 1, 1, 0.5, 0.1])
    np.testing.assert_allclose(robust_weights(d, 'cauchy', 0.01), 1 / (1 + (d / 0.01) ** 2))
    for loss in ('none', 'huber', 'cauchy'):
        # rho(d) ~ d^2 for small d, and w = rho'(d) / (2 d).
        np.testing.assert_allclose(robust_cost(np.array([1e-5]), loss, 0.01), 1e-10, rtol=1e-5)
        eps = 1e-7
        deriv = (robust_cost(d[1:] + eps, loss, 0.01) - robust_cost(d[1:] - eps, loss, 0.01)) / (2 * eps)
        np.testing.assert_allclose(deriv / (2 * d[1:]), robust_weights(d[1:], loss, 0.01), rtol=1e-5)


def test_line_residual_vectors_are_the_cross_product_minus_the_moment():
    from constrained_mocap_ros.solver.rows import line_residual_vectors

    rng = np.random.default_rng(5)
    for n in (0, 1, 50):
        world, lines_n, lines_m = (rng.normal(size=(n, 3)) for _ in range(3))
        np.testing.assert_array_equal(line_residual_vectors(world, lines_n, lines_m), np.cross(world, lines_n) - lines_m)
