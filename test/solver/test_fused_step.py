"""The solver step as one compiled call (``SolverConfig.fused_step``) is the step composed in Python.

``kernels.numba_step.lm_step`` runs the sequence of ``optimizer._step`` (normal equations, cost,
damped solve, increment, cost again, the damping schedule) in one call. Its sines are libm's and its
small products plain loops, so it agrees to round-off: the same accept / reject decisions, damping
and attempt counts, the cost before the step within 1e-9 and after it within 1e-7 (relative). The
increment is that round-off through the damped system: with image rows, within 1e-7 of its largest
entry and the new pose within 1e-8 (rad, m; measured: 6.5e-9 and 1.2e-9); with 30 point targets
alone, whose joints are barely determined at lambda 1e-4, the pose within 1e-6 (measured 3.0e-7).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from constrained_mocap_ros.solver import PointTargets, PoseSolver, SolverConfig
from constrained_mocap_ros.solver.problems import surface_samples

from .conftest import SHIPPED, consistent_pose, joint_positions, observe, perturbed


def _steps(model, config, data, start, lam):
    """``(pose, info)`` of one step from ``start``, fused and composed, and whether the fused ran."""
    out = {}
    for fused in (True, False):
        solver = PoseSolver(model, config=dataclasses.replace(config, fused_step=fused))
        out[fused] = solver.step(start, damping=lam, **data)
        if fused:
            ran = solver.problem(**data).fused_step()
    return out[True], out[False], ran


def _assert_same_step(fused, composed, *, well_posed=True):
    (p1, i1), (p0, i0) = fused, composed
    assert (i1.accepted, i1.converged, i1.attempts, i1.status) == (i0.accepted, i0.converged, i0.attempts, i0.status)
    assert i1.damping == pytest.approx(i0.damping, rel=1e-12)
    assert i1.cost == pytest.approx(i0.cost, rel=1e-9)
    assert i1.cost_after == pytest.approx(i0.cost_after, rel=1e-7)
    assert i1.data_residual_rms == pytest.approx(i0.data_residual_rms, rel=1e-9)
    pose_tol = 1e-8 if well_posed else 1e-6
    if well_posed:
        np.testing.assert_allclose(i1.chi, i0.chi, rtol=0, atol=1e-7 * max(np.abs(i0.chi).max(), 1e-12))
    np.testing.assert_allclose(p1.model2world, p0.model2world, rtol=0, atol=pose_tol)
    np.testing.assert_allclose(p1.theta, p0.theta, rtol=0, atol=pose_tol)


@pytest.mark.parametrize('name', SHIPPED)
def test_the_fused_step_is_the_composed_step(models, name):
    # Every robust loss, with and without targets, constraints and joint limits; a start far
    # enough off that some joints land on their limits (the clamped solve), and small damping
    # (accepted) as well as large (the cost test of a tiny step).
    model = models[name]
    rng = np.random.default_rng(31)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 300, pixel_noise=0.5)
    seg, pts = surface_samples(model, rng, 30)
    targets = PointTargets(seg, pts, model.tree.transform_points(truth, seg, pts) + rng.normal(0, 0.01, (30, 3)),
                           rng.uniform(0.1, 2.0, 30))
    # Keypoint rows (their own loss and weight), drawn apart so the other draws stay as they were.
    keypoints, _ = observe(model, truth, np.random.default_rng(131), 40, pixel_noise=3.0)
    clamped = 0
    for joint_sigma in (0.05, 0.4):
        start = perturbed(model, truth, rng, joint_sigma=joint_sigma)
        for extra in (dict(robust_loss='huber'), dict(robust_loss='cauchy', keypoint_robust_loss='huber'),
                      dict(robust_loss='none'), dict(use_constraints=False), dict(joint_limits='none')):
            config = SolverConfig(kernels='numba', keypoint_weight=0.3, **extra)
            for data in (dict(correspondences=corr, targets=targets), dict(correspondences=corr), dict(targets=targets),
                         dict(correspondences=corr, keypoints=keypoints)):
                for lam in (1e-4, 1e3):
                    fused, composed, ran = _steps(model, config, data, start, lam)
                    assert ran
                    _assert_same_step(fused, composed, well_posed='correspondences' in data)
                    new = fused[0]
                    hit = np.isclose(new.theta, model.tree.lower) | np.isclose(new.theta, model.tree.upper)
                    clamped += int(config.joint_limits == 'clamp' and hit.any())
    assert clamped > 0  # the clamped solve was exercised


def test_a_step_no_damping_can_save_is_rejected_alike(models):
    # At the minimum of fixed data no step lowers the cost: lambda grows past max_damping and
    # the pose stays; both paths give up after the same attempts.
    model = models[SHIPPED[0]]
    rng = np.random.default_rng(32)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 200, pixel_noise=0.0)
    config = SolverConfig(kernels='numba', max_damping=1.0, cost_tolerance=1e-300, pose_change_tolerance=1e-300)
    pose = PoseSolver(model, config=config).solve(truth, corr).pose
    fused, composed, ran = _steps(model, config, dict(correspondences=corr), pose, 1e-4)
    assert ran
    _assert_same_step(fused, composed)
    (new, info) = fused
    assert not info.accepted and info.attempts == 5 and info.status == 'no step lowers the cost (damping above 1)'
    assert new is pose and not info.chi.any() and info.damping == 1.0


def test_whole_solves_agree_and_the_fused_step_is_taken_only_where_it_applies(models):
    model = models[SHIPPED[0]]
    rng = np.random.default_rng(33)
    truth = consistent_pose(model, rng)
    corr, _ = observe(model, truth, rng, 300, pixel_noise=0.3)
    kp, _ = observe(model, truth, rng, 20, pixel_noise=3.0)
    start = perturbed(model, truth, rng)
    poses = [PoseSolver(model, config=SolverConfig(kernels='numba', max_iterations=10, fused_step=f)).solve(start, corr).pose
             for f in (True, False)]
    diff = np.linalg.norm(joint_positions(model, poses[0]) - joint_positions(model, poses[1]), axis=1)
    assert diff.max() * 1e3 < 1e-6  # mm
    # Where the fused kernel does not apply, the composed step runs (and needs no flag).
    for config, data in ((SolverConfig(kernels='numpy'), dict(correspondences=corr)),
                         (SolverConfig(kernels='numba', fused_step=False), dict(correspondences=corr)),
                         (SolverConfig(kernels='numba', damping_mode='fixed'), dict(correspondences=corr)),
                         (SolverConfig(kernels='numba', joint_limits='soft'), dict(correspondences=corr)),
                         (SolverConfig(kernels='numba', constraint_rows='paper'), dict(correspondences=corr))):
        assert not PoseSolver(model, config=config).problem(**data).fused_step(), config
    assert PoseSolver(model, config=SolverConfig(kernels='numba')).problem(corr).fused_step()
    # Keypoint rows go along in the fused step, and whole solves with them agree too.
    config = SolverConfig(kernels='numba', keypoint_weight=0.5, max_iterations=10)
    assert PoseSolver(model, config=config).problem(corr, keypoints=kp).fused_step()
    poses = [PoseSolver(model, config=dataclasses.replace(config, fused_step=f)).solve(start, corr, keypoints=kp).pose
             for f in (True, False)]
    diff = np.linalg.norm(joint_positions(model, poses[0]) - joint_positions(model, poses[1]), axis=1)
    assert diff.max() * 1e3 < 1e-6  # mm
