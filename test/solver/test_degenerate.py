"""Degenerate and malformed input: clear non-converged results or SolverError, never a NaN pose."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import ConstraintSet
from constrained_mocap_ros.solver import (
    Correspondences,
    PointTargets,
    PoseSolver,
    SolverConfig,
    SolverError,
    solve,
    solve_explicit,
)
from constrained_mocap_ros.solver.problems import ring_views

from .conftest import consistent_pose, joint_positions, observe, perturbed


def _finite(pose: Pose) -> bool:
    return bool(np.isfinite(pose.model2world).all() and np.isfinite(pose.theta).all())


def test_too_few_correspondences_is_a_clear_non_converged_result(models) -> None:
    model = models['human']
    rng = np.random.default_rng(0)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 2)
    start = perturbed(model, truth, rng)
    result = PoseSolver(model).solve(start, corr)
    assert not result.converged and result.iterations == 0
    assert 'too few correspondences' in result.status
    np.testing.assert_array_equal(result.pose.theta, start.theta)
    empty = PoseSolver(model).solve(start, None)
    assert not empty.converged and np.isnan(empty.data_residual_rms)
    pose, info = PoseSolver(model).step(start, corr)
    assert not info.accepted and 'too few' in info.status and pose is start


def test_non_finite_rows_are_dropped_and_counted(models) -> None:
    model = models['human']
    rng = np.random.default_rng(1)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 1000)
    n, m, pts = corr.lines_n.copy(), corr.lines_m.copy(), corr.points.copy()
    n[:40] = np.nan
    m[40:60, 1] = np.inf
    pts[60:80, 2] = np.nan
    n[80:90] = 0.0  # no direction: not a line
    bad = Correspondences(corr.segments, pts, n, m)
    result = PoseSolver(model).solve(perturbed(model, truth, rng), bad)
    assert result.converged, result.status
    assert result.n_dropped == 90 and result.n_data == 910
    np.testing.assert_allclose(result.pose.theta, truth.theta, atol=1e-6)
    targets = PointTargets([1, 2], [[0, 0, 0], [0, 0, np.nan]], [[0, 0, 0], [0, 0, 0]])
    assert PoseSolver(model).problem(targets=targets).n_dropped == 1


def test_unnormalised_directions_are_the_same_lines(models) -> None:
    model = models['human']
    rng = np.random.default_rng(2)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 600)
    scale = rng.uniform(0.5, 3.0, size=(len(corr), 1))
    scaled = Correspondences(corr.segments, corr.points, corr.lines_n * scale, corr.lines_m * scale)
    start = perturbed(model, truth, rng)
    a = PoseSolver(model).solve(start, corr)
    b = PoseSolver(model).solve(start, scaled)
    np.testing.assert_allclose(a.pose.theta, b.pose.theta, atol=1e-9)


def test_all_points_in_one_camera_stays_bounded(models) -> None:
    model = models['human']
    rng = np.random.default_rng(3)
    truth = consistent_pose(model, rng)
    centre = joint_positions(model, truth).mean(axis=0)
    one = ring_views(1, target=centre, radius=4.0, height=centre[2] + 0.5)
    corr, cam = observe(model, truth, rng, 1500, views=one, pixel_noise=1.0)
    assert np.all(cam == 0)
    result = PoseSolver(model).solve(perturbed(model, truth, rng), corr)
    assert _finite(result.pose)
    error_mm = 1e3 * np.linalg.norm(joint_positions(model, result.pose) - joint_positions(model, truth), axis=1)
    # Depth is poorly observed by one camera, but the solve must not wander off.
    assert error_mm.max() < 200.0
    assert result.data_residual_rms < 0.01


def test_steps_are_bounded_by_the_trust_radius(models) -> None:
    model = models['human']
    rng = np.random.default_rng(4)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 800)
    far = Pose(truth.model2world.copy(), truth.theta + rng.normal(scale=1.0, size=truth.theta.shape))
    far.model2world[:3, 3] += (2.0, -1.0, 0.5)
    cfg = SolverConfig(max_step=0.2, max_iterations=5)
    solver = PoseSolver(model, config=cfg)
    pose = far
    for _ in range(5):
        pose, info = solver.step(pose, corr)
        assert info.step_norm <= 0.2 + 1e-12
        assert _finite(pose)
    assert np.all(pose.theta >= model.tree.lower - 1e-12) and np.all(pose.theta <= model.tree.upper + 1e-12)


def test_constraint_set_without_data(models) -> None:
    model = models['snowboarder']
    rng = np.random.default_rng(5)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 2000)
    # The right foot and shank are occluded in every camera: only the binding says where they are.
    hidden = [model.tree.segment_index(n) for n in model.tree.segment_names if n.endswith('_r') and
              any(k in n for k in ('foot', 'shank', 'shin', 'calf', 'lower_leg'))]
    assert hidden
    visible = corr.subset(~np.isin(corr.segments, hidden))
    start = perturbed(model, truth, rng, joint_sigma=0.03)
    result = PoseSolver(model).solve(start, visible)
    assert result.converged, result.status
    assert result.constraint_distances_mm['right_boot_binding'].max() < 1e-3
    foot = model.tree.segment_index('foot_r')
    assert np.linalg.norm(joint_positions(model, result.pose)[foot] - joint_positions(model, truth)[foot]) < 1e-5
    # A set with no pairs is harmless.
    empty = ConstraintSet('nothing', 'point_point', 10.0, ())
    res = PoseSolver(model, constraints=(*model.constraints, empty)).solve(start, visible)
    assert res.converged and res.constraint_distances_mm['nothing'].shape == (0,)


def test_bad_input_raises_solver_error(models) -> None:
    model = models['human']
    tree = model.tree
    ok = Pose(np.eye(4), np.zeros(tree.n_joints))
    with pytest.raises(SolverError, match=r'Correspondences.points: expected shape \(3, 3\)'):
        Correspondences([0, 1, 2], np.zeros((2, 3)), np.ones((3, 3)), np.zeros((3, 3)))
    with pytest.raises(SolverError, match='weights must be >= 0'):
        Correspondences([0], np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 3)), [-1.0])
    with pytest.raises(SolverError, match='integer array'):
        PointTargets([0.5], np.zeros((1, 3)), np.zeros((1, 3)))
    bad_seg = PointTargets([99], np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(SolverError, match='segment index 99 out of range'):
        solve(model, ok, targets=bad_seg)
    with pytest.raises(SolverError, match='theta shape'):
        solve(model, Pose(np.eye(4), np.zeros(3)), targets=bad_seg)
    nan_pose = Pose(np.full((4, 4), np.nan), np.zeros(tree.n_joints))
    with pytest.raises(SolverError, match='NaN'):
        solve_explicit(model, nan_pose)
    with pytest.raises(SolverError, match='Model or KinematicTree'):
        PoseSolver('human')
    assert issubclass(SolverError, MocapError)


def test_config_validation_names_the_field() -> None:
    with pytest.raises(SolverError, match='SolverConfig.robust_loss'):
        SolverConfig(robust_loss='tukey')
    with pytest.raises(SolverError, match='SolverConfig.max_step'):
        SolverConfig(max_step=0.0)
    with pytest.raises(SolverError, match='SolverConfig.max_iterations'):
        SolverConfig(max_iterations=0)
    with pytest.raises(SolverError, match='SolverConfig.damping_factor'):
        SolverConfig(damping_factor=1.0)
    with pytest.raises(SolverError, match=r'tracker.yaml: unknown solver option\(s\) max_iter'):
        SolverConfig.from_dict({'max_iter': 3}, where='tracker.yaml')
    cfg = SolverConfig.from_dict({'enabled_constraints': ['a', 'b'], 'robust_loss': 'cauchy'})
    assert cfg.enabled_constraints == ('a', 'b')
    assert SolverConfig.from_dict(cfg.to_dict()) == cfg
    assert {f.name for f in dataclasses.fields(SolverConfig)} == set(cfg.to_dict())
