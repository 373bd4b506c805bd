from __future__ import annotations

import math

import numpy as np
import pytest

from constrained_mocap_ros.eval import circle_fit_residual, fit_circle, joint_angle_errors_deg, joint_angle_rmse_deg, summarize
from constrained_mocap_ros.eval.plots import plot_constraint_distances, plot_feet_trajectories
from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.model.types import ConstraintSet, PointPair


def test_circle_fit_recovers_radius_and_residual():
    rng = np.random.default_rng(7)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    rot = exp_se3(np.array([0.3, -0.5, 0.2, 0, 0, 0]))[:3, :3]
    pts = np.stack([0.17 * np.cos(t), 0.17 * np.sin(t), np.zeros_like(t)], 1) @ rot.T + [1.0, 2.0, 0.3]
    rms, centre, radius = circle_fit_residual(pts)
    assert rms < 1e-9 and abs(radius - 0.17) < 1e-9
    np.testing.assert_allclose(centre, [1.0, 2.0, 0.3], atol=1e-9)
    noisy = pts + rng.normal(0, 0.002, pts.shape)
    rms, _, radius = circle_fit_residual(noisy)
    # Three noise axes of 2 mm: radial + out-of-plane RMS ~ 2 * sqrt(2) mm.
    assert 0.002 < rms < 0.0035 and abs(radius - 0.17) < 0.002
    assert np.isnan(circle_fit_residual(pts[:3])[0])
    # The plane normal (for drawing the fitted pedal circle) is the rotated z axis, up to sign.
    assert abs(abs(fit_circle(pts).normal @ rot[:, 2]) - 1.0) < 1e-9


def test_feet_plot_draws_the_fitted_circle(tmp_path):
    t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    path = np.stack([0.17 * np.cos(t), np.zeros_like(t), 0.3 + 0.17 * np.sin(t)], 1)[:, None, :]
    plain = plot_feet_trajectories(tmp_path / 'plain.png', ['foot'], path)
    ringed = plot_feet_trajectories(tmp_path / 'ring.png', ['foot'], path, circles=[('foot', fit_circle(path[:, 0]))])
    assert ringed.stat().st_size != plain.stat().st_size


def test_summary_numbers_for_known_offsets(model):
    truths = [Pose(np.eye(4), np.array([0.1 * i, 0.0, 0.2])) for i in range(5)]
    m2w = np.eye(4)
    m2w[:3, 3] = [0.01, 0, 0]  # 10 mm root offset: every joint centre off by 10 mm
    est = [Pose(m2w, t.theta + [0, 0, np.radians(3)]) for t in truths]
    s = summarize(model, est, truths, lost=[False, True, False, False, False])
    assert s['frames'] == 5 and s['frames_lost'] == 1
    assert abs(s['joint_angle_error_deg'] - 1.0) < 1e-9
    # Root shift of 10 mm moves every joint centre except for the elbow rotation effect.
    assert s['mpjpe_mm'] >= 10.0 - 1e-9 and s['p95_mm'] >= s['mpjpe_mm'] - 1e-9
    assert set(s['constraint_distance_mm']) == {'hand_bar'}
    np.testing.assert_allclose(joint_angle_errors_deg(est, truths), 1.0)
    # Wrap-around: 359 deg error is 1 deg.
    wrap = [Pose(np.eye(4), np.array([np.radians(359.0), 0, 0]))]
    np.testing.assert_allclose(joint_angle_errors_deg(wrap, [Pose(np.eye(4), np.zeros(3))]), 1 / 3)


def test_plots_are_written(tmp_path):
    t = np.linspace(0, 1, 50)
    traj = np.stack([np.cos(t), np.sin(t), t], 1)[:, None, :]
    p1 = plot_feet_trajectories(tmp_path / 'feet.png', ['foot'], traj, traj + 0.01, traj - 0.01)
    p2 = plot_constraint_distances(tmp_path / 'cd.png', t, {'binding': t * 3}, {'binding': t * 30})
    for p in (p1, p2):
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_foot_points_use_body_side_of_gear_constraints(model):
    from dataclasses import replace

    from constrained_mocap_ros.eval import foot_points

    segs = list(model.segments)
    segs[1] = replace(segs[1], gear=True)  # pretend the upper arm is a pedal
    pedal = ConstraintSet('foot_pedal', 'point_point', 10.0, (PointPair(2, (0.75, 0, 1.2), 1, (0.3, 0, 1.2)),))
    m = replace(model, segments=tuple(segs), constraints=(*model.constraints, pedal))
    pts = foot_points(m)
    assert [p.name for p in pts] == ['foot_pedal:forearm']


def test_fig10_circles_only_for_points_whose_true_path_is_a_circle():
    from constrained_mocap_ros.eval.plots import equal_scale_limits
    from constrained_mocap_ros.tools.eval import pedal_circles

    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 1.5, 30)
    pedal = np.stack([0.17 * np.cos(t), np.full_like(t, -0.11), 0.3 + 0.17 * np.sin(t)], 1)
    # A boot hopping for 0.3 s: a parabola, which some arc fits to a few millimetres.
    s = np.linspace(0.0, 0.3, 30)
    hop = np.stack([0.2 * s, np.full_like(s, -0.25), 0.02 + 1.2 * s - 4.9 * s**2], 1)
    truth = np.stack([pedal, hop], axis=1)
    estimate = truth + rng.normal(0.0, 0.002, truth.shape)
    circles = pedal_circles(['pedal', 'hop'], estimate, truth)
    assert [name for name, _ in circles] == ['pedal']
    assert abs(circles[0][1].radius_m - 0.17) < 0.005
    # A tracked path far from any circle gets none even on a pedal.
    assert pedal_circles(['pedal'], rng.normal(0.0, 0.3, (30, 1, 3)), pedal[:, None]) == []

    # Equal scale on every axis: the box aspect is the limits' spans (a flat axis gets a tenth of the largest).
    limits, aspect = equal_scale_limits([pedal * 1e3, np.full((1, 3), np.nan)])
    np.testing.assert_allclose(limits[:, 1] - limits[:, 0], aspect)
    spans = np.ptp(pedal * 1e3, axis=0) * 1.05
    np.testing.assert_allclose(aspect[[0, 2]], spans[[0, 2]])
    assert aspect[1] == pytest.approx(0.1 * aspect.max())


def test_joint_angle_rmse_is_wrapped():
    zero = Pose(np.eye(4), np.zeros(2))
    # A continuous joint (the crank) one turn ahead plus 2 deg, and a 4 deg error: RMSE sqrt((4 + 16) / 2).
    est = Pose(np.eye(4), np.radians([362.0, -4.0]))
    assert abs(joint_angle_rmse_deg([est], [zero]) - np.sqrt(10.0)) < 1e-9
    assert math.isnan(joint_angle_rmse_deg([], []))
