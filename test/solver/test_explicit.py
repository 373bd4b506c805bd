"""The explicit (hard) constrained solve: constraints to 1e-9 m, IK targets, limits, soft vs hard."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import ConstraintSet, PointPair
from constrained_mocap_ros.solver import PointTargets, PoseSolver, SolverConfig, solve_explicit
from constrained_mocap_ros.solver.problems import random_pose, surface_samples

from .conftest import SHIPPED, consistent_pose, joint_positions, observe, perturbed


def _consistent_sets(model) -> tuple[ConstraintSet, ...]:
    """The model's sets with every world point moved onto its model point at the initial pose.

    Shipped world points are rounded in the YAML (e.g. two hand points 0.04999995 m apart held on
    grips 0.05 m apart), so they may have no exact solution; these copies always have one.
    """
    out = []
    base = model.initial_pose
    for cset in model.constraints:
        if cset.kind == 'point_world':
            pairs = tuple(
                dataclasses.replace(p, point_b=tuple(model.tree.transform_points(base, [p.segment_a], [p.point_a])[0]))
                for p in cset.pairs)
            cset = dataclasses.replace(cset, pairs=pairs)
        out.append(cset)
    return tuple(out)


@pytest.mark.parametrize('name', [n for n in SHIPPED if n != 'human'])
def test_explicit_solve_holds_constraints_to_1e_9(models, name: str) -> None:
    model = models[name]
    sets = _consistent_sets(model)
    rng = np.random.default_rng(sum(map(ord, name)))
    # Noisy lines from a pose that does not satisfy the constraints: the data pull against them.
    wish = random_pose(model.tree, rng, around=model.initial_pose, joint_sigma=0.1, rotation_sigma=0.02,
                       translation_sigma=0.02)
    corr, _ = observe(model, wish, rng, 1500, pixel_noise=1.0)
    # A large-residual problem (data against constraints): Gauss-Newton converges linearly.
    cfg = SolverConfig(max_iterations=150)
    result = solve_explicit(model, perturbed(model, wish, rng, joint_sigma=0.02), corr, constraints=sets, config=cfg)
    assert result.converged, result.status
    for dist in result.constraint_distances_mm.values():
        assert dist.max() * 1e-3 < 1e-9
    soft = PoseSolver(model, constraints=sets).solve(result.pose, corr)
    assert soft.max_constraint_distance_mm > 1e-6  # the soft solution gives a little


def test_inconsistent_constraints_are_reported() -> None:
    from constrained_mocap_ros.solver.problems import synthetic_tree

    tree = synthetic_tree(8, np.random.default_rng(0))
    # Two points 0.1 m apart on one segment held at world points 0.2 m apart.
    cset = ConstraintSet('stretch', 'point_world', 1.0, (PointPair(1, (0.0, 0.0, 0.0), -1, (0.0, 0.0, 0.0)),
                                                         PointPair(1, (0.1, 0.0, 0.0), -1, (0.2, 0.0, 0.0))))
    targets = PointTargets([0, 0, 0], [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    result = solve_explicit(tree, tree.zero_pose(), targets=targets, constraints=[cset])
    assert not result.converged
    assert 'cannot be met exactly' in result.status
    np.testing.assert_allclose(result.constraint_distances_mm['stretch'], [50.0, 50.0], atol=1e-3)
    assert np.isfinite(result.pose.theta).all()


def test_inverse_kinematics_from_point_targets(models) -> None:
    model = models['snowboarder']
    rng = np.random.default_rng(9)
    wish = random_pose(model.tree, rng, around=model.initial_pose, joint_sigma=0.15)
    seg, pts = surface_samples(model, rng, 400)
    targets = PointTargets(seg, pts, model.tree.transform_points(wish, seg, pts))
    result = solve_explicit(model, model.initial_pose, targets=targets, config=SolverConfig(robust_loss='none'))
    assert result.converged, result.status
    assert result.max_constraint_distance_mm * 1e-3 < 1e-9
    # The closed-chain pose nearest the wish (in the targets' least-squares sense).
    assert result.data_residual_rms < 0.05
    unconstrained = solve_explicit(model, model.initial_pose, targets=targets, enabled_constraints=[])
    assert unconstrained.data_residual_rms < 1e-9


def test_explicit_solve_respects_joint_limits(models) -> None:
    model = models['human']
    tree = model.tree
    rng = np.random.default_rng(10)
    wish = random_pose(tree, rng, around=model.initial_pose, joint_sigma=0.1)
    # Ask for angles beyond the limits of a few joints.
    theta = wish.theta.copy()
    beyond = [tree.joint_names.index(n) for n in tree.joint_names if 'knee' in n or 'elbow' in n]
    theta[beyond] = tree.lower[beyond] - 0.3
    wish = Pose(wish.model2world, theta)
    seg, pts = surface_samples(model, rng, 400)
    targets = PointTargets(seg, pts, tree.transform_points(wish, seg, pts))
    held = solve_explicit(model, model.initial_pose, targets=targets)
    assert held.converged, held.status
    assert np.all(held.pose.theta >= tree.lower - 1e-9) and np.all(held.pose.theta <= tree.upper + 1e-9)
    np.testing.assert_allclose(held.pose.theta[beyond], tree.lower[beyond], atol=1e-9)
    free = solve_explicit(model, model.initial_pose, targets=targets, respect_limits=False)
    np.testing.assert_allclose(free.pose.theta[beyond], theta[beyond], atol=1e-6)


@pytest.mark.parametrize('name', ['cyclist', 'snowboarder'])
def test_soft_solution_is_within_5_mm_of_the_explicit_one(models, name: str) -> None:
    model = models[name]
    rng = np.random.default_rng(30 + len(name))
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 3000, pixel_noise=1.0)
    start = perturbed(model, truth, rng)
    soft = PoseSolver(model).solve(start, corr)
    hard = solve_explicit(model, start, corr)
    assert soft.converged, soft.status
    seg, pts = surface_samples(model, rng, 2000)
    gap_mm = 1e3 * np.linalg.norm(model.tree.transform_points(soft.pose, seg, pts)
                                  - model.tree.transform_points(hard.pose, seg, pts), axis=1)
    joints_mm = 1e3 * np.linalg.norm(joint_positions(model, soft.pose) - joint_positions(model, hard.pose), axis=1)
    assert gap_mm.max() < 5.0 and joints_mm.max() < 5.0
