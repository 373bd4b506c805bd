"""Pose recovery from point-line correspondences for every shipped model."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.solver import PoseSolver, SolverConfig

from .conftest import SHIPPED, consistent_pose, joint_positions, observe, perturbed


def test_every_shipped_model_is_tested() -> None:
    assert {'human', 'cyclist', 'snowboarder'} <= set(SHIPPED)


@pytest.mark.parametrize('name', SHIPPED)
def test_exact_recovery_from_noiseless_lines(models, name: str) -> None:
    model = models[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    truth = consistent_pose(model, rng)
    corr, cam = observe(model, truth, rng, 1500)
    assert len(np.unique(cam)) == 4
    start = perturbed(model, truth, rng)
    result = PoseSolver(model).solve(start, corr)
    assert result.converged, result.status
    np.testing.assert_allclose(result.pose.theta, truth.theta, atol=1e-6)
    np.testing.assert_allclose(result.pose.model2world, truth.model2world, atol=1e-6)
    assert result.data_residual_rms < 1e-7
    # The truth satisfies the constraints, so the soft solution does too.
    assert result.max_constraint_distance_mm < 1e-3


@pytest.mark.parametrize('name', SHIPPED)
def test_pixel_noise_gives_bounded_error(models, name: str) -> None:
    model = models[name]
    rng = np.random.default_rng(7 + sum(map(ord, name)))
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 3000, pixel_noise=1.0)
    result = PoseSolver(model).solve(perturbed(model, truth, rng), corr)
    assert result.converged, result.status
    error_mm = 1e3 * np.linalg.norm(joint_positions(model, result.pose) - joint_positions(model, truth), axis=1)
    # 1 px at 4 m with f = 600 px is ~7 mm per ray; thousands of rays average it down.
    assert error_mm.max() < 10.0
    assert 1e-3 < result.data_residual_rms < 0.02


def test_robust_loss_resists_outliers(models) -> None:
    model = models['snowboarder']
    rng = np.random.default_rng(11)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 3000, pixel_noise=0.5, outlier_fraction=0.15, outlier_px=150.0)
    start = perturbed(model, truth, rng)
    errors = {}
    for loss in ('none', 'huber', 'cauchy'):
        result = PoseSolver(model, config=SolverConfig(robust_loss=loss, robust_scale=0.01)).solve(start, corr)
        assert np.all(np.isfinite(result.pose.theta))
        errors[loss] = 1e3 * np.abs(joint_positions(model, result.pose) - joint_positions(model, truth)).max()
    assert errors['huber'] < 0.5 * errors['none']
    assert errors['cauchy'] < 0.5 * errors['none']
    assert errors['cauchy'] < 10.0


def test_step_api_matches_solve(models) -> None:
    model = models['human']
    rng = np.random.default_rng(3)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 800)
    solver = PoseSolver(model)
    pose, damping = perturbed(model, truth, rng), None
    costs = []
    for _ in range(30):
        pose, info = solver.step(pose, corr, damping=damping)
        damping = info.damping
        costs.append(info.cost)
        assert info.accepted
        if info.converged:
            break
    assert info.converged
    assert all(b <= a for a, b in zip(costs, costs[1:]))
    np.testing.assert_allclose(pose.theta, truth.theta, atol=1e-6)


def test_fixed_damping_mode_converges(models) -> None:
    model = models['human']
    rng = np.random.default_rng(4)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 800)
    cfg = SolverConfig(damping_mode='fixed', damping=1e-6, max_iterations=50)
    result = PoseSolver(model, config=cfg).solve(perturbed(model, truth, rng), corr)
    assert result.converged, result.status
    np.testing.assert_allclose(result.pose.theta, truth.theta, atol=1e-6)
