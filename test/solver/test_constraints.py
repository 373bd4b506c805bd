"""Soft constraints: weight versus residual, image ambiguity, run-time switching, row variants."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Joint, KinematicTree, Pose
from constrained_mocap_ros.model.types import ConstraintSet, PointPair
from constrained_mocap_ros.solver import Correspondences, PoseSolver, SolverConfig, SolverError
from constrained_mocap_ros.solver.planar import solve_pedal, theta2_closed_form
from constrained_mocap_ros.solver.problems import PinholeView, random_pose, synthetic_correspondences

from .conftest import observe, perturbed


def test_constraint_distance_shrinks_as_weight_grows(models) -> None:
    model = models['snowboarder']
    rng = np.random.default_rng(21)
    # A pose that breaks the binding: the images pull the boot out of it.
    base = model.initial_pose
    truth = random_pose(model.tree, rng, around=base, joint_sigma=0.08, rotation_sigma=0.02, translation_sigma=0.02)
    # Data pulling against a stiff constraint is a large-residual problem: Gauss-Newton converges
    # linearly there, so allow more iterations than the default.
    solver = PoseSolver(model, config=SolverConfig(max_iterations=200))
    assert solver.constraint_distances_mm(truth)['right_boot_binding'].max() > 20.0
    corr, _ = observe(model, truth, rng, 2000, pixel_noise=0.5)
    start = perturbed(model, truth, rng, joint_sigma=0.02)
    distances = []
    for weight in (0.1, 1.0, 10.0, 100.0, 1000.0):
        result = solver.solve(start, corr, constraint_weights={'right_boot_binding': weight})
        assert result.converged, result.status
        distances.append(result.constraint_distances_mm['right_boot_binding'].max())
    assert all(b < a for a, b in zip(distances, distances[1:]))
    # Far into the stiff regime the distance falls like 1 / weight.
    assert distances[-1] < 0.2 * distances[-2]
    assert distances[-1] < 1.0


def test_pedal_constraint_residual_falls_like_one_over_weight() -> None:
    t1 = 0.4
    gaps = [solve_pedal(t1, float(theta2_closed_form(t1)) + 0.1, constraint_weight=w, foot_pull=(0.0, 5.0),
                        pull_weight=1.0).pedal_distance for w in (10.0, 100.0, 1000.0, 10000.0)]
    ratios = np.array(gaps[:-1]) / np.array(gaps[1:])
    np.testing.assert_allclose(ratios, 10.0, rtol=0.1)


def _ambiguous_scene():
    """A base seen by three cameras and an arm seen by one camera only, which cannot tell the arm
    rotated by +alpha (away from it) from -alpha (towards it). A point-world constraint (a hand on a
    known bar) holds the arm's tip where it really is."""
    tree = KinematicTree(['base', 'arm'], [-1, 0], [Joint('swing', 1, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), -2.0, 2.0)])
    rng = np.random.default_rng(5)
    base_pts = rng.uniform(-0.2, 0.2, size=(300, 3)) - np.array([0.0, 0.0, 0.3])
    arm_pts = np.column_stack([rng.uniform(0.1, 0.6, 300), rng.normal(scale=0.01, size=(300, 2))])
    truth = Pose(np.eye(4), np.array([0.6]))
    tip = (0.6, 0.0, 0.0)
    tip_world = tuple(tree.transform_points(truth, [1], [tip])[0])
    cset = ConstraintSet('hand_on_bar', 'point_world', 100.0, (PointPair(1, tip, -1, tip_world),))

    def look(position):
        z = -np.asarray(position, dtype=np.float64)
        z /= np.linalg.norm(z)
        x = np.cross(z, (0.0, 0.0, 1.0))
        x /= np.linalg.norm(x)
        out = np.eye(4)
        out[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        out[:3, 3] = position
        return PinholeView(out, focal_px=800.0)

    # Camera 0 looks along +y from far away: the arm's swing about z is (almost) pure depth for it.
    views = [look((0.0, -12.0, 0.0)), look((6.0, 3.0, 1.0)), look((-6.0, 3.0, 1.0))]
    base_corr, _ = synthetic_correspondences(tree, truth, np.zeros(300, np.intp), base_pts, views, rng)
    arm_corr, _ = synthetic_correspondences(tree, truth, np.ones(300, np.intp), arm_pts, views[:1], rng)
    return tree, cset, truth, Correspondences.concatenate([base_corr, arm_corr])


def test_constraints_resolve_an_image_ambiguity() -> None:
    tree, cset, truth, corr = _ambiguous_scene()
    mirror = Pose(np.eye(4), np.array([-0.6]))
    free = PoseSolver(tree, constraints=[cset], config=SolverConfig(use_constraints=False)).solve(mirror, corr)
    held = PoseSolver(tree, constraints=[cset]).solve(mirror, corr)
    assert free.converged and held.converged
    # Without constraints the solver settles in the mirrored pose, which the images barely penalise...
    assert free.pose.theta[0] < -0.4
    assert free.data_residual_rms < 0.01
    assert free.constraint_distances_mm['hand_on_bar'][0] > 300.0
    # ...with the constraint it finds the real one.
    np.testing.assert_allclose(held.pose.theta, truth.theta, atol=1e-6)
    assert held.constraint_distances_mm['hand_on_bar'][0] < 1e-3


def test_constraint_sets_switch_at_run_time(models) -> None:
    model = models['cyclist']
    rng = np.random.default_rng(8)
    truth = random_pose(model.tree, rng, around=model.initial_pose, joint_sigma=0.08, rotation_sigma=0.02,
                        translation_sigma=0.02)
    corr, _ = observe(model, truth, rng, 1500)
    start = perturbed(model, truth, rng, joint_sigma=0.02)
    solver = PoseSolver(model)
    all_on = solver.solve(start, corr)
    off = PoseSolver(model, config=SolverConfig(use_constraints=False)).solve(start, corr)
    only_hands = solver.solve(start, corr, enabled_constraints=['hands_on_bar'])
    zero_weight = solver.solve(start, corr, constraint_weights={n: 0.0 for n in
                                                                ('hands_on_bar', 'right_foot_on_pedal', 'pedal_axle_on_bike')})
    # The data come from a pose off the constraints: each switched-on set is pulled closer.
    off_mm = off.constraint_distances_mm
    for name, on_mm in all_on.constraint_distances_mm.items():
        assert on_mm.max() < 0.5 * off_mm[name].max(), name
    assert only_hands.constraint_distances_mm['hands_on_bar'].max() < 0.5 * off_mm['hands_on_bar'].max()
    np.testing.assert_allclose(only_hands.constraint_distances_mm['right_foot_on_pedal'],
                               off_mm['right_foot_on_pedal'], rtol=0.2)
    np.testing.assert_allclose(zero_weight.pose.theta, off.pose.theta, atol=1e-6)
    with pytest.raises(SolverError, match='no constraint set named'):
        solver.solve(start, corr, enabled_constraints=['handlebar'])
    with pytest.raises(SolverError, match='no enabled constraint set'):
        solver.solve(start, corr, enabled_constraints=['hands_on_bar'], constraint_weights={'right_foot_on_pedal': 1.0})
    with pytest.raises(SolverError, match='enabled_constraints'):
        PoseSolver(model, config=SolverConfig(enabled_constraints=('nope',)))


def test_paper_rows_reach_the_same_fixed_point_more_slowly() -> None:
    t1 = 0.4
    expected = float(theta2_closed_form(t1))
    cfg = dict(robust_loss='none', joint_limits='none', min_data_equations=3, max_iterations=200)
    paper = solve_pedal(t1, expected + 0.1, constraint_weight=1.0, config=SolverConfig(constraint_rows='paper', **cfg))
    exact = solve_pedal(t1, expected + 0.1, constraint_weight=1.0, config=SolverConfig(constraint_rows='relative', **cfg))
    assert paper.converged and exact.converged
    assert abs(paper.theta2 - expected) < 1e-6 and abs(exact.theta2 - expected) < 1e-9
    assert exact.iterations < paper.iterations
