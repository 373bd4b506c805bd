"""The compiled normal-equation assembly and point-line rows agree with numpy (constrained_mocap_ros.kernels).

Tolerance: the same sums in another order, so H and g agree to 1e-9 relative to their largest
entry; whole solves from the same start agree to 1e-6 mm at every joint.
"""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.solver import PoseSolver, SolverConfig, SolverError
from constrained_mocap_ros.solver.problems import random_pose

from .conftest import SHIPPED, consistent_pose, joint_positions, observe, perturbed


@pytest.mark.parametrize('name', SHIPPED)
def test_normal_equations_agree_with_numpy(models, name):
    model = models[name]
    rng = np.random.default_rng(21)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 400, pixel_noise=0.5)
    start = perturbed(model, truth, rng)
    # Correspondences shuffled across segments: the numpy path sorts, the kernel need not.
    order = rng.permutation(len(corr))
    corr = type(corr)(corr.segments[order], corr.points[order], corr.lines_n[order], corr.lines_m[order],
                      corr.weights[order])
    out = {}
    for kernels in ('numpy', 'numba'):
        problem = PoseSolver(model, config=SolverConfig(kernels=kernels)).problem(corr)
        blocks, _, _ = problem.row_blocks(start)
        out[kernels] = problem.normal_equations(blocks)
    (h0, g0), (h1, g1) = out['numpy'], out['numba']
    assert np.abs(h0).max() > 0 and np.abs(g0).max() > 0
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-9 * np.abs(h0).max())
    np.testing.assert_allclose(g1, g0, rtol=0, atol=1e-9 * np.abs(g0).max())


@pytest.mark.parametrize('name', SHIPPED)
def test_fused_data_normal_equations_are_the_row_blocks(models, name):
    # Problem.normal_system with compiled kernels sums the point-line and point-target rows in one
    # kernel (data_normal_equations) and the relative constraint rows in another
    # (pair_normal_equations, which also gives their residuals for the cost); the row blocks and
    # normal_equations are the reference: the same operations, the constraint rows summed in
    # another order (asserted to 1e-13 relative, as numpy's einsum order of the target transform
    # is numpy's choice). Every loss, keypoint rows, soft joint limits, both
    # constraint row kinds, and a cost evaluation at the same pose.
    from constrained_mocap_ros.solver import PointTargets
    from constrained_mocap_ros.solver.problems import surface_samples

    model = models[name]
    rng = np.random.default_rng(24)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 300, pixel_noise=0.5)
    kp, _ = observe(model, truth, rng, 20, pixel_noise=3.0)
    seg, pts = surface_samples(model, rng, 40)
    targets = PointTargets(seg, pts, model.tree.transform_points(truth, seg, pts) + rng.normal(0, 0.01, (40, 3)),
                           rng.uniform(0.1, 2.0, 40))
    start = perturbed(model, truth, rng, joint_sigma=0.3)  # some joints past their limits
    cases = [dict(robust_loss=loss) for loss in ('huber', 'cauchy', 'none')]
    cases += [dict(constraint_rows='paper', joint_limits='soft', keypoint_weight=0.5), dict(use_constraints=False)]
    for extra in cases:
        for data in (dict(correspondences=corr, targets=targets), dict(targets=targets), dict(correspondences=corr, keypoints=kp)):
            problem = PoseSolver(model, config=SolverConfig(kernels='numba', **extra)).problem(**data)
            blocks, cost, rms = problem.row_blocks(start)
            hess, grad = problem.normal_equations(blocks)
            h, g, c, r = problem.normal_system(start)
            assert problem._fused_data()
            np.testing.assert_allclose(h, hess, rtol=0, atol=1e-13 * np.abs(hess).max())
            np.testing.assert_allclose(g, grad, rtol=0, atol=1e-13 * np.abs(grad).max())
            assert c == pytest.approx(cost, rel=1e-13) and r == pytest.approx(rms, rel=1e-13)
            assert problem.cost(start)[0] == pytest.approx(cost, rel=1e-13)


@pytest.mark.parametrize('name', SHIPPED)
def test_point_line_residuals_and_rows_agree_with_numpy(models, name):
    from constrained_mocap_ros.solver.rows import point_line_residuals, point_line_rows

    model = models[name]
    rng = np.random.default_rng(22)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 300, pixel_noise=0.5)
    pose = perturbed(model, truth, rng)
    got, want = {}, {}
    for kernels, out in (('numba', got), ('numpy', want)):
        world, res = point_line_residuals(model.tree, pose, corr, kernels)
        blk = point_line_rows(model.tree, pose, corr, world_points=world, residual=res, kernels=kernels)
        out.update(world=world, res=res, rows=blk.jacobian, b=blk.residual)
    assert want['rows'].shape == (len(corr), 3, 6)
    for key in got:  # the same products and sums (m, 1e-12 m)
        np.testing.assert_allclose(got[key], want[key], rtol=0, atol=1e-12, err_msg=key)


def test_solves_agree_between_kernels(models):
    model = models[SHIPPED[0]]
    rng = np.random.default_rng(5)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 300, pixel_noise=0.3)
    start = random_pose(model.tree, rng, around=truth, joint_sigma=0.05, rotation_sigma=0.02, translation_sigma=0.02)
    poses = [PoseSolver(model, config=SolverConfig(kernels=k, max_iterations=10)).solve(start, corr).pose
             for k in ('numpy', 'numba')]
    diff = np.linalg.norm(joint_positions(model, poses[0]) - joint_positions(model, poses[1]), axis=1)
    assert diff.max() * 1e3 < 1e-6


def test_the_damped_solve_with_joint_limits_agrees_with_numpy():
    # The clamped Levenberg-Marquardt solve: unknowns whose step leaves the joint range are put on
    # the limit and the rest solved again; the compiled one takes the same passes.
    from constrained_mocap_ros.solver.damped import damped_solve

    rng = np.random.default_rng(7)
    dof = 37
    clamped_any = False
    for trial in range(20):
        a = rng.normal(size=(3 * dof, dof))
        hess = a.T @ a
        grad = rng.normal(size=dof)
        damping = np.abs(rng.normal(size=dof)) * 1e-3
        theta = rng.uniform(-1, 1, dof - 6)
        half = rng.uniform(0.0, 0.2, dof - 6) if trial % 2 else np.full(dof - 6, 10.0)
        limits = (theta, theta - half, theta + half)
        for lim in (limits, None):
            ref = damped_solve(hess, grad, damping, lim)
            got = damped_solve(hess, grad, damping, lim, 'numba')
            assert ref is not None and got is not None
            np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
        free = damped_solve(hess, grad, damping, None)
        if np.any(np.abs(free[6:]) > half):
            clamped_any = True
            new = theta + damped_solve(hess, grad, damping, limits, 'numba')[6:]
            assert np.all(new >= limits[1] - 1e-12) and np.all(new <= limits[2] + 1e-12)
    assert clamped_any  # some trials put joints on their limits
    # A singular system is refused by both.
    hess = np.zeros((dof, dof))
    assert damped_solve(hess, np.ones(dof), np.zeros(dof), None) is None
    assert damped_solve(hess, np.ones(dof), np.zeros(dof), None, 'numba') is None


def test_unknown_kernels_name_is_an_error():
    with pytest.raises(SolverError, match='kernels'):
        SolverConfig(kernels='gpu')


def test_row_cleaning_agrees_with_numpy_on_bad_rows(models):
    # NaN / inf in each field, a zero and a tiny direction, non-unit directions: the same rows
    # dropped and the same normalised lines, bit for bit; the residual norms likewise.
    from constrained_mocap_ros.kernels import numba_kernels
    from constrained_mocap_ros.solver.data import clean_correspondences

    model = models[SHIPPED[0]]
    rng = np.random.default_rng(23)
    corr, _ = observe(model, consistent_pose(model, rng), rng, 200, pixel_noise=0.5)
    n, m, p, w = corr.lines_n * 3.0, corr.lines_m * 3.0, corr.points.copy(), corr.weights.copy()
    p[0, 1] = np.nan
    n[1, 2] = np.inf
    m[2, 0] = -np.inf
    w[3] = np.nan
    n[4] = 0.0
    n[5] = 1e-13
    bad = type(corr)(corr.segments, p, n, m, w)
    n_seg = len(model.tree.segment_names)
    got, dropped = clean_correspondences(bad, n_seg, 'numba')
    want, dropped_ref = clean_correspondences(bad, n_seg, 'numpy')
    assert dropped == dropped_ref == 6
    for name in ('segments', 'points', 'lines_n', 'lines_m', 'weights'):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    r = rng.normal(0, 0.01, (500, 3))
    np.testing.assert_array_equal(numba_kernels().row_norms(r), np.linalg.norm(r, axis=1))
    # Unit directions are kept as they are (no normalising copy), in both paths.
    unit, _ = clean_correspondences(corr, n_seg, 'numba')
    assert unit.lines_n is corr.lines_n and clean_correspondences(corr, n_seg, 'numpy')[0].lines_n is corr.lines_n
    # A segment index out of range is the same error, naming the first bad index.
    seg = corr.segments.copy()
    seg[[7, 9]] = [n_seg, -1]
    wrong = type(corr)(seg, corr.points, corr.lines_n, corr.lines_m, corr.weights)
    for kernels in ('numba', 'numpy'):
        with pytest.raises(SolverError, match=rf'Correspondences.segments: segment index {n_seg} out of range'):
            clean_correspondences(wrong, n_seg, kernels)


def test_target_cleaning_agrees_with_numpy_on_bad_rows(models):
    from constrained_mocap_ros.solver import PointTargets
    from constrained_mocap_ros.solver.data import clean_targets

    n_seg = len(models[SHIPPED[0]].tree.segment_names)
    rng = np.random.default_rng(25)
    seg = rng.integers(0, n_seg, 50)
    pts, tgt, w = rng.normal(size=(50, 3)), rng.normal(size=(50, 3)), rng.uniform(0.1, 1.0, 50)
    pts[0, 2], tgt[1, 0], w[2] = np.nan, np.inf, np.nan
    targets = PointTargets(seg, pts, tgt, w)
    (got, dropped), (want, dropped_ref) = (clean_targets(targets, n_seg, k) for k in ('numba', 'numpy'))
    assert dropped == dropped_ref == 3
    for name in ('segments', 'points', 'targets', 'weights'):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    seg[4] = n_seg + 2
    for kernels in ('numba', 'numpy'):
        with pytest.raises(SolverError, match=rf'PointTargets.segments: segment index {n_seg + 2} out of range'):
            clean_targets(PointTargets(seg, pts, tgt, w), n_seg, kernels)


@pytest.mark.parametrize('name', SHIPPED)
def test_forward_kinematics_kernel_agrees_with_numpy(models, name):
    """Once the kernels are loaded, the tree's forward kinematics is the compiled loop: the same
    motions as the numpy batches (the same fused products as numpy's BLAS: bit-equal on x86-64
    with FMA, round-off elsewhere)."""
    from constrained_mocap_ros.kernels import compiled, loaded_kernels
    from constrained_mocap_ros.kinematics import exp_se3

    assert compiled('numba') and loaded_kernels() is not None
    tree = models[name].tree
    rng = np.random.default_rng(8)
    for _ in range(5):
        m2w = exp_se3(rng.normal(size=6))
        theta = rng.normal(size=tree.n_joints)
        tree.kernels = 'numpy'
        want = tree._forward_uncached(m2w, theta)
        tree.kernels = 'auto'
        got = tree._forward_uncached(m2w, theta)
        for g, w in zip(got, want):
            assert g.shape == w.shape
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-12)
