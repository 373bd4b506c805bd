"""Keypoint rows in the solve: point-line rows of detected keypoints, confidence-weighted and robust."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.keypoints import load_keypoint_map
from constrained_mocap_ros.keypoints.lines import keypoint_correspondences, tracked_person
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model import load_model
from constrained_mocap_ros.solver import PoseSolver, SolverConfig
from constrained_mocap_ros.solver.problems import ring_views, surface_samples, synthetic_correspondences


@pytest.fixture(scope='module')
def scene():
    model = load_model('human')
    rng = np.random.default_rng(4)
    truth = model.initial_pose.copy()
    theta = truth.theta + rng.normal(0.0, 0.2, truth.theta.shape)
    truth = Pose(truth.model2world, np.clip(theta, model.tree.lower, model.tree.upper))
    cams = list(load_rig('lab4').scaled_to(640, 480))
    kmap = load_keypoint_map(model, 'halpe26')
    return model, truth, cams, kmap


def _detections(model, pose, cams, kmap, rng=None, noise_px=0.0):
    out = {}
    for cam in cams:
        det = np.full((len(kmap.keypoint_set), 3), np.nan)
        px = cam.project(kmap.world_points(model, pose))
        if rng is not None:
            px = px + rng.normal(0.0, noise_px, px.shape)
        det[kmap.indices, :2] = px
        det[kmap.indices, 2] = 0.9
        out[cam.name] = det
    return out


def _start(model, truth):
    m2w = truth.model2world.copy()
    m2w[:3, 3] += [0.05, -0.04, 0.03]
    return Pose(m2w, truth.theta + 0.1)


def test_keypoint_lines_pass_through_the_true_model_points(scene):
    model, truth, cams, kmap = scene
    corr = keypoint_correspondences(cams, _detections(model, truth, cams, kmap), kmap)
    assert len(corr) == len(cams) * len(kmap)
    world = model.tree.transform_points(truth, corr.segments, corr.points)
    assert np.abs(np.cross(world, corr.lines_n) - corr.lines_m).max() < 1e-9
    assert np.allclose(corr.weights, 0.9)
    det = _detections(model, truth, cams, kmap)
    det['cam0'][:, 2] = 0.1  # below min_confidence
    assert len(keypoint_correspondences(cams, det, kmap)) == (len(cams) - 1) * len(kmap)


def test_keypoint_weight_zero_is_exactly_the_solve_without_keypoints(scene):
    model, truth, cams, kmap = scene
    rng = np.random.default_rng(1)
    seg, pts = surface_samples(model, rng, 400)
    corr, _ = synthetic_correspondences(model.tree, truth, seg, pts, ring_views(4, target=(0, 0, 1)), rng, pixel_noise=1.0)
    wrong = _detections(model, _start(model, truth), cams, kmap)  # keypoints that would pull elsewhere
    kp = keypoint_correspondences(cams, wrong, kmap)
    solver = PoseSolver(model, config=SolverConfig(keypoint_weight=0.0))
    start = _start(model, truth)
    a, info_a = solver.step(start, corr)
    b, info_b = solver.step(start, corr, keypoints=kp)
    assert np.array_equal(a.model2world, b.model2world) and np.array_equal(a.theta, b.theta)
    assert info_a.cost == info_b.cost and info_a.damping == info_b.damping
    ra = solver.solve(start, corr)
    rb = solver.solve(start, corr, keypoints=kp)
    assert np.array_equal(ra.pose.theta, rb.pose.theta) and ra.iterations == rb.iterations
    weighted = PoseSolver(model, config=SolverConfig(keypoint_weight=1.0)).step(start, corr, keypoints=kp)[0]
    assert not np.array_equal(weighted.theta, a.theta)


def test_keypoint_rows_alone_recover_the_observed_points(scene):
    model, truth, cams, kmap = scene
    kp = keypoint_correspondences(cams, _detections(model, truth, cams, kmap), kmap)
    solver = PoseSolver(model, config=SolverConfig(keypoint_weight=1.0, max_iterations=60, use_constraints=False))
    res = solver.solve(_start(model, truth), keypoints=kp)
    err = np.linalg.norm(kmap.world_points(model, res.pose) - kmap.world_points(model, truth), axis=1)
    assert err.max() < 1e-3, dict(zip(kmap.names, np.round(err * 1e3, 2)))


def test_robust_loss_and_confidence_limit_a_wrong_keypoint(scene):
    model, truth, cams, kmap = scene
    rng = np.random.default_rng(2)
    seg, pts = surface_samples(model, rng, 600)
    corr, _ = synthetic_correspondences(model.tree, truth, seg, pts, ring_views(4, target=(0, 0, 1)), rng)
    det = _detections(model, truth, cams, kmap)
    knee = list(kmap.keypoint_set.names).index('left_knee')
    for name in ('cam0', 'cam1'):
        det[name][knee, :2] += 60.0  # two cameras put the left knee 60 px off
    kp = keypoint_correspondences(cams, det, kmap)
    index = kmap.names.index('left_knee')

    def knee_error_mm(loss, confidence=0.9):
        d = {k: v.copy() for k, v in det.items()}
        for name in ('cam0', 'cam1'):
            d[name][knee, 2] = confidence
        cfg = SolverConfig(keypoint_weight=1.0, keypoint_robust_loss=loss, max_iterations=40)
        res = PoseSolver(model, config=cfg).solve(_start(model, truth), corr, keypoints=keypoint_correspondences(cams, d, kmap))
        return float(np.linalg.norm(kmap.world_points(model, res.pose)[index] - kmap.world_points(model, truth)[index]) * 1e3)

    plain = knee_error_mm('none')
    robust = knee_error_mm('cauchy')
    low_confidence = knee_error_mm('none', confidence=0.2)
    assert len(kp) == len(cams) * len(kmap)
    assert robust < 0.5 * plain
    assert low_confidence < plain


def test_tracked_person_picks_the_tracked_one_and_unmirrors_it(scene):
    model, truth, cams, kmap = scene
    det = _detections(model, truth, cams, kmap)
    moved = truth.model2world.copy()
    moved[:3, 3] += [0.0, 1.2, 0.0]
    other = _detections(model, Pose(moved, truth.theta), cams, kmap)
    perm = kmap.keypoint_set.swap_permutation()
    people = {c.name: np.stack([other[c.name], det[c.name]]) for c in cams}
    people['cam1'] = people['cam1'][:, perm]  # mirrored in one camera
    people['cam2'] = other['cam2'][None]  # only the other person in view
    chosen = tracked_person(
        model, _start(model, truth), cams, people, kmap)
    assert sorted(chosen) == ['cam0', 'cam1', 'cam3']
    for name in ('cam0', 'cam1', 'cam3'):
        assert np.array_equal(chosen[name], det[name], equal_nan=True)


class _Frames:
    """A keypoint source of fixed detections per camera (the feed's ``source``)."""

    def __init__(self, people):
        self.by_camera = people

    def people(self, name, frame, stamp_ns, image):
        return self.by_camera[name]


def _rows_equal(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ('segments', 'points', 'lines_n', 'lines_m', 'weights'))


def test_while_tracking_the_model_reads_a_mirrored_camera_and_gives_the_consensus_rows(scene):
    from types import SimpleNamespace

    from constrained_mocap_ros.keypoints.feed import KeypointFeed

    model, truth, cams, kmap = scene
    det = _detections(model, truth, cams, kmap, np.random.default_rng(5), 1.0)
    perm = kmap.keypoint_set.swap_permutation()
    people = {c.name: det[c.name][None] for c in cams}
    people['cam1'] = people['cam1'][:, perm]  # this camera reports the person mirrored
    consensus = KeypointFeed(_Frames(people), kmap, model, cams)
    tracking = KeypointFeed(_Frames(people), kmap, model, cams)
    tracking.after(SimpleNamespace(lost=False), None)  # its last frame was tracked
    by_consensus = consensus.rows(0, 0, None, truth)
    by_model = tracking.rows(0, 0, None, truth)
    assert consensus.counters['labels_from_model'] == 0 and tracking.counters['labels_from_model'] == 1
    assert consensus.counters['mirrored_cameras'] == tracking.counters['mirrored_cameras'] == 1
    assert _rows_equal(by_model, by_consensus)
    # After a lost frame the model is not trusted: the consensus again.
    tracking.after(SimpleNamespace(lost=True, pose=truth), None)
    assert _rows_equal(tracking.rows(1, 0, None, truth), by_consensus)
    assert tracking.counters['labels_from_model'] == 1 and tracking.counters['mirrored_cameras'] == 2


def test_a_camera_the_model_cannot_read_leaves_the_labels_to_the_consensus(scene):
    from constrained_mocap_ros.keypoints.feed import KeypointFeed

    model, truth, cams, kmap = scene
    det = _detections(model, truth, cams, kmap)
    decide = KeypointFeed(_Frames({}), kmap, model, cams)._model_labels(truth)
    stacked = np.stack([det[c.name] for c in cams])
    perm = kmap.keypoint_set.swap_permutation()
    mirrored = stacked.copy()
    mirrored[2] = stacked[2, perm]
    assert decide(stacked).tolist() == [False] * 4 and decide(mirrored).tolist() == [False, False, True, False]
    # Every keypoint of cam0 at one pixel: as given and mirrored fit the model equally badly.
    blurred = stacked.copy()
    blurred[0, kmap.indices, :2] = [320.0, 240.0]
    assert decide(blurred) is None
