"""Simulated detections, triangulation with outlier views, person selection and the model fit."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.eval.metrics import joint_centres
from constrained_mocap_ros.keypoints import KeypointError, load_keypoint_map
from constrained_mocap_ros.keypoints.autoinit import initial_pose_from_keypoints
from constrained_mocap_ros.keypoints.simulated import SimulatedConfig, SimulatedDetector
from constrained_mocap_ros.keypoints.triangulate import (
    capture_centre,
    dlt_point,
    dlt_points,
    triangulate_keypoints,
    triangulate_variants,
)
from constrained_mocap_ros.synth.motions import make_motion


@pytest.fixture(scope='module')
def cyclist():
    motion = make_motion('cyclist', frames=40, seed=3)
    rig = load_rig('lab4').scaled_to(320, 240)
    truth = dict(zip((int(s) for s in motion.stamps_ns), motion.poses))
    return motion.model, list(rig), truth


def _mpjpe_mm(model, a, b):
    return float(np.mean(np.linalg.norm(joint_centres(model, a) - joint_centres(model, b), axis=1)) * 1e3)


def test_simulated_detector_rates_and_seeding(cyclist):
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, 'halpe26')
    stamp = min(truth)
    clean = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(noise_px=0, dropout_rate=0, outlier_rate=0, swap_rate=0))
    exact = clean.people('cam0', 0, stamp)
    assert exact.shape == (1, 26, 3)
    px = cams[0].project(kmap.world_points(model, truth[stamp]))
    seen = cams[0].in_image(px)
    assert np.allclose(exact[0, kmap.indices[seen], :2], px[seen])
    noisy = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(noise_px=2.0, dropout_rate=0.2, outlier_rate=0.1, swap_rate=0.0, seed=5))
    frames = np.stack([noisy.people(c.name, k, stamp)[0] for k in range(30) for c in cams])
    assert np.array_equal(noisy.people('cam1', 7, stamp), noisy.people('cam1', 7, stamp), equal_nan=True)
    found = np.isfinite(frames[:, :, 0])
    assert 0.7 < found.mean() < 0.85  # about 20 % dropped
    ref = np.stack([clean.people(c.name, k, stamp)[0] for k in range(30) for c in cams])
    err = np.linalg.norm(frames[:, :, :2] - ref[:, :, :2], axis=2)[found]
    inlier = err < 10
    assert 0.05 < 1 - inlier.mean() < 0.15  # about 10 % outliers
    assert 1.8 < np.sqrt(np.mean(err[inlier] ** 2) / 2) < 2.2  # 2 px per coordinate
    swapping = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(noise_px=0, dropout_rate=0, outlier_rate=0, swap_rate=1.0))
    perm = kmap.keypoint_set.swap_permutation()
    assert np.array_equal(swapping.people('cam0', 0, stamp)[0], exact[0, perm], equal_nan=True)
    two = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(distractor_offset_m=(0.0, 2.5, 0.0)))
    assert two.people('cam0', 0, stamp).shape[0] in (1, 2)


def test_batched_dlt_gives_each_points_own_dlt(cyclist):
    """The triangulation solves all its proposals in one batched DLT; each must be the point's own
    DLT over just its views (unused views weight 0 and any value, NaN included)."""
    _, cams, _ = cyclist
    rng = np.random.default_rng(4)
    proj = np.stack([np.asarray(c.world2camera)[:3, :4] for c in cams])
    world = rng.uniform([-0.5, -0.5, 0.2], [0.5, 0.5, 1.8], size=(50, 3))
    cam_pts = np.einsum('vij,nj->nvi', proj[:, :, :3], world) + proj[None, :, :, 3]
    xy = cam_pts[..., :2] / cam_pts[..., 2:] + rng.normal(0, 1e-3, size=(50, len(cams), 2))
    weights = rng.uniform(0.2, 1.0, size=(50, len(cams))) * (rng.uniform(size=(50, len(cams))) < 0.6)
    weights[:, :2] = np.maximum(weights[:, :2], 0.5)  # at least two views each
    xy[weights == 0] = np.nan
    batched = dlt_points(proj, xy, weights)
    for i in range(50):
        use = weights[i] > 0
        np.testing.assert_allclose(batched[i], dlt_point(proj[use], xy[i, use], weights[i, use]), atol=1e-9)
    assert np.abs(batched - world).max() < 0.05  # and near the true points (1e-3 noise)
    assert dlt_points(proj, xy[:0], weights[:0]).shape == (0, 3)


def test_triangulation_rejects_an_outlier_view(cyclist):
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, 'coco17')
    pose = truth[min(truth)]
    points = kmap.world_points(model, pose)
    det = np.zeros((len(cams), 17, 3))
    for v, cam in enumerate(cams):
        det[v, kmap.indices, :2] = cam.project(points)
        det[v, kmap.indices, 2] = 1.0
    det[2, 13, :2] += 40.0  # one camera wrong on the left knee
    tri = triangulate_keypoints(cams, det)
    assert np.allclose(tri.points[kmap.indices], points, atol=1e-6)
    assert not tri.inliers[13, 2] and tri.inliers[13].sum() == 3
    assert tri.errors_px[13, 2] == pytest.approx(40 * np.sqrt(2), rel=0.05)
    det[:, 0, :2] = np.nan  # nose seen nowhere
    det[1:, 1, :2] = np.nan  # left eye in one camera only
    tri = triangulate_keypoints(cams, det)
    assert not tri.valid[0] and not tri.valid[1] and tri.valid[2:].all()
    centre = capture_centre(cams)
    assert np.linalg.norm(centre[:2] - points[:, :2].mean(axis=0)) < 1.0


def test_variants_triangulated_together_equal_one_triangulation_each(cyclist):
    """The mirror search triangulates one variant per camera in one call: each must be exactly
    the triangulation of that variant alone (points, inliers, errors), outlier views included."""
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, 'halpe26')
    stamp = sorted(truth)[5]
    sim = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(noise_px=1.5, dropout_rate=0.1, outlier_rate=0.1,
                                                                      swap_rate=0))
    det = np.stack([sim.people(c.name, 5, stamp)[0] for c in cams])
    perm = kmap.keypoint_set.swap_permutation()
    variants = [det]
    for v in range(len(cams)):
        trial = det.copy()
        trial[v] = det[v, perm]
        variants.append(trial)
    together = triangulate_variants(cams, variants)
    assert len(together) == len(variants)
    for variant, tri in zip(variants, together):
        alone = triangulate_keypoints(cams, variant)
        np.testing.assert_array_equal(tri.points, alone.points)
        np.testing.assert_array_equal(tri.inliers, alone.inliers)
        np.testing.assert_array_equal(tri.errors_px, alone.errors_px)
    assert together[0].valid.sum() >= 20 and not np.array_equal(together[1].inliers, together[0].inliers)
    with pytest.raises(KeypointError, match='one shape'):
        triangulate_variants(cams, [det, det[:, :5]])


def test_a_keypoint_no_view_pair_can_place_leaves_the_frame_untriangulated_not_failed(cyclist):
    """A keypoint whose only two views meet behind a camera (a detector's confusion) agrees with no
    view: nothing is triangulated, and the triangulation says so instead of failing."""
    _, cams, _ = cyclist
    first, second = cams[0], cams[1]
    behind = np.asarray(first.center) - 2.0 * np.asarray(first.optical_axis)
    det = np.full((len(cams), 1, 3), np.nan)
    for v, cam in enumerate((first, second)):
        w2c = np.asarray(cam.world2camera)
        pc = w2c[:3, :3] @ behind + w2c[:3, 3]
        det[v, 0] = [cam.fx * pc[0] / pc[2] + cam.cx, cam.fy * pc[1] / pc[2] + cam.cy, 1.0]
    tri = triangulate_keypoints(cams, det)
    assert not tri.valid.any() and not tri.inliers.any()
    assert [t.valid.any() for t in triangulate_variants(cams, [det, det])] == [False, False]


def test_large_images_keep_three_right_views_and_reject_the_wrong_one(cyclist):
    """At 2560x1920 (fx ~1850) right detections 10 px off per coordinate often miss 15 px at a pair's
    point; all views together and leave-one-view-out proposals, with the 5 cm tolerance at the
    point's depth, keep the three right views of every keypoint, never the one 300 px off. The
    pairs with 15 px alone (the triangulation before) kept only two views for several keypoints."""
    from constrained_mocap_ros.keypoints.triangulate import TriangulationConfig

    model, _, truth = cyclist
    cams = list(load_rig('lab4').scaled_to(2560, 1920))
    kmap = load_keypoint_map(model, 'coco17')
    points = kmap.world_points(model, truth[min(truth)])
    rng = np.random.default_rng(0)
    det = np.zeros((len(cams), 17, 3))
    det[..., 2] = 1.0
    for v, cam in enumerate(cams):
        det[v, kmap.indices, :2] = cam.project(points) + rng.normal(0.0, 10.0, (len(points), 2))
    wrong = np.arange(17) % len(cams)
    det[wrong, np.arange(17), :2] += 300.0
    new = triangulate_keypoints(cams, det)
    assert (new.inliers.sum(axis=1) == 3).all() and not new.inliers[np.arange(17), wrong].any()
    assert np.linalg.norm(new.points[kmap.indices] - points, axis=1).max() < 0.05
    old = triangulate_keypoints(cams, det, TriangulationConfig(leave_one_out=False, inlier_m=0.0))
    assert np.count_nonzero(old.inliers.sum(axis=1) == 2) >= 5 and not old.inliers[np.arange(17), wrong].any()
    # At 320x240 the 5 cm are fewer pixels than inlier_px: the tolerance is the pixel one there.
    small = list(load_rig('lab4').scaled_to(320, 240))
    det_small = np.zeros((len(small), 17, 3))
    det_small[..., 2] = 1.0
    for v, cam in enumerate(small):
        det_small[v, kmap.indices, :2] = cam.project(points) + rng.normal(0.0, 2.0, (len(points), 2))
    a = triangulate_keypoints(small, det_small)
    b = triangulate_keypoints(small, det_small, TriangulationConfig(inlier_m=0.0))
    assert np.array_equal(a.inliers, b.inliers) and np.array_equal(a.points, b.points, equal_nan=True)


@pytest.mark.parametrize(('set_name', 'rates', 'limit_mm'), [
    ('halpe26', dict(noise_px=0.0, dropout_rate=0.0, outlier_rate=0.0, swap_rate=0.0), 1.0),
    ('halpe26', dict(noise_px=2.0, dropout_rate=0.05, outlier_rate=0.05, swap_rate=0.0), 40.0),
    ('coco17', dict(noise_px=0.0, dropout_rate=0.0, outlier_rate=0.0, swap_rate=0.0), 1.0),
])
def test_initial_pose_from_simulated_keypoints(cyclist, set_name, rates, limit_mm):
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, set_name)
    stamp = sorted(truth)[25]
    sim = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(seed=2, **rates))
    res = initial_pose_from_keypoints(model, cams, {c.name: sim.people(c.name, 25, stamp) for c in cams}, kmap)
    assert _mpjpe_mm(model, res.pose, truth[stamp]) < limit_mm
    assert res.constraint_distance_mm < 1.0
    assert not res.swapped_cameras and not res.mirrored_labels
    assert all(direct < mirrored for direct, mirrored in res.views_left_right.values())


def test_initial_pose_repairs_swapped_cameras_and_ignores_a_second_person(cyclist):
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, 'halpe26')
    stamp = sorted(truth)[10]
    sim = SimulatedDetector(model, cams, truth, kmap, SimulatedConfig(noise_px=1.0, dropout_rate=0, outlier_rate=0, swap_rate=0,
                                                                      distractor_offset_m=(0.3, 1.5, 0.0)))
    people = {c.name: sim.people(c.name, 10, stamp) for c in cams}
    assert sum(p.shape[0] == 2 for p in people.values()) >= 2  # the other person is in view of most cameras
    perm = kmap.keypoint_set.swap_permutation()
    people['cam1'] = people['cam1'][:, perm]  # one camera reports both people mirrored
    res = initial_pose_from_keypoints(model, cams, people, kmap)
    assert res.swapped_cameras == ('cam1',)
    assert _mpjpe_mm(model, res.pose, truth[stamp]) < 20.0
    # Every camera mirrored is a mirrored body: the model fit still puts left on the left.
    mirrored = {name: p[:, perm] for name, p in people.items()}
    mirrored['cam1'] = people['cam1']
    res = initial_pose_from_keypoints(model, cams, mirrored, kmap)
    assert res.mirrored_labels
    assert _mpjpe_mm(model, res.pose, truth[stamp]) < 20.0


def test_too_few_keypoints_is_a_clear_error(cyclist):
    model, cams, truth = cyclist
    kmap = load_keypoint_map(model, 'coco17')
    people = {c.name: np.zeros((0, 17, 3)) for c in cams}
    people['cam0'] = np.full((1, 17, 3), 50.0)
    with pytest.raises(KeypointError, match='0 mapped keypoints triangulated from 4 cameras, need 8'):
        initial_pose_from_keypoints(model, cams, people, kmap, frame=3)
