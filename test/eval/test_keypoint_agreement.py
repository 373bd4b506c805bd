"""Keypoint agreement of a tracking result (real footage, no ground truth): known offsets give known numbers."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.eval.errors import EvalError
from constrained_mocap_ros.eval.keypoint_agreement import (
    agreement_3d,
    fast_frames,
    holdout_px,
    joint_centre_rows,
    keypoint_track,
)
from constrained_mocap_ros.keypoints import load_keypoint_map
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.synth.motions import make_motion


def test_per_joint_distances_and_fraction_within():
    frames = 20
    ref = np.zeros((frames, 3, 3))
    ref[:, 1, 0] = 1.0
    ref[:, 2, 1] = 1.0
    model = ref.copy()
    model[:, 0, 0] += 0.02  # joint a: 20 mm off in every frame
    model[:2, 1, 2] += 0.15  # joint b: 150 mm off in 2 of 20 frames, exact otherwise
    ref[5:10, 2] = np.nan  # joint c: not triangulated in 5 frames (they do not count)
    model[15, 2] = np.nan  # ... and not tracked in one frame (counts as not within)
    out = agreement_3d(model, ref, ['a', 'b', 'c'], within_m=0.1)
    a, b, c = (out['joints'][n] for n in 'abc')
    assert a['frames'] == 20 and a['mean_mm'] == pytest.approx(20.0) and a['within'] == 1.0
    assert b['mean_mm'] == pytest.approx(15.0) and b['within'] == pytest.approx(0.9) and b['max_mm'] == pytest.approx(150.0)
    assert b['median_mm'] == pytest.approx(0.0)
    assert c['frames'] == 15 and c['missing'] == 1 and c['within'] == pytest.approx(14 / 15) and c['mean_mm'] == pytest.approx(0.0)
    # Overall: mean of every counted distance (20 x 20 + 2 x 150 + 20 x 0 ... over 20 + 20 + 14).
    assert out['mean_mm'] == pytest.approx((20 * 20 + 2 * 150) / 54)
    assert out['worst_within'] == pytest.approx(0.9)
    with pytest.raises(EvalError, match=r'shape \(F, 3'):
        agreement_3d(model[:, :2], ref[:, :2], ['a', 'b', 'c'])


def test_held_out_camera_pixels_and_mirrored_frames():
    frames = 10
    det = np.zeros((frames, 2, 3))
    det[:, 0, :2] = (100.0, 200.0)
    det[:, 1, :2] = (300.0, 200.0)
    det[..., 2] = 0.9
    proj = det[..., :2].copy()
    proj[:, 0, 0] += 3.0  # left joint 3 px off
    proj[:, 1, 1] += np.arange(frames)  # right joint 0..9 px off
    det[3, 1, 2] = 0.05  # below the confidence: not counted
    det[7] = det[7, ::-1]  # one frame labelled mirrored
    out = holdout_px(proj, det, ['left', 'right'], swap=np.array([1, 0]), min_confidence=0.2)
    left, right = out['joints']['left'], out['joints']['right']
    assert left['frames'] == 10 and left['median_px'] == pytest.approx(3.0)  # frame 7 is 200 px off, one of ten
    assert right['frames'] == 9
    assert out['mirrored_frames'] == 1
    assert out['p95_px'] > 100  # the mirrored frame shows in the tail, it is not repaired


def test_fast_frames_pick_the_speed_peaks_apart():
    t = np.arange(30) / 60.0
    p = np.zeros((30, 2, 3))
    p[:, 0, 0] = 0.01 * np.arange(30)  # 0.6 m/s steady
    p[12:, 1, 2] = 0.2  # a 0.2 m jump between frames 11 and 12: 6 m/s at frames 11 and 12
    p[25:, 1, 2] = 0.3  # 0.1 m jump: 3 m/s at 24 and 25
    picked = fast_frames(p, t, 3, spacing=5)
    assert picked[0] in (11, 12) and picked[1] in (24, 25)
    assert all(abs(a - b) >= 5 for a in picked for b in picked if a != b)
    assert fast_frames(p[:2], t[:2]) == []


@pytest.fixture(scope='module')
def scene():
    motion = make_motion('cyclist', frames=6, seed=2)
    rig = load_rig('lab4').scaled_to(320, 240)
    return motion.model, list(rig), dict(zip((int(s) for s in motion.stamps_ns), motion.poses))


def _people(model, cams, pose, kmap):
    points = np.full((len(kmap.keypoint_set), 3), np.nan)
    points[kmap.indices] = kmap.world_points(model, pose)
    people = {}
    for cam in cams:
        det = np.zeros((len(kmap.keypoint_set), 3))
        det[:, :2] = np.nan
        ok = np.isfinite(points).all(axis=1)
        det[ok, :2] = cam.project(points[ok])
        det[ok, 2] = 0.9
        people[cam.name] = det[None]
    return people


def test_exact_detections_agree_and_a_shifted_result_is_off_by_the_shift(scene):
    model, cams, truth = scene
    kmap = load_keypoint_map(model, 'halpe26')
    rows = joint_centre_rows(kmap, model)
    assert {kmap.names[r] for r in rows} >= {'left_knee', 'right_elbow', 'left_ankle', 'right_shoulder'}
    assert 'nose' not in {kmap.names[r] for r in rows}  # an offset landmark, not a joint centre
    frames = []
    for k, (stamp, pose) in enumerate(sorted(truth.items())):
        people = _people(model, cams, pose, kmap)
        if k == 2:  # one camera reports garbage for the whole body: an outlier view, rejected
            people[cams[1].name] = people[cams[1].name] + np.array([60.0, -40.0, 0.0])
        frames.append((k, stamp, people))
    exact = keypoint_track(model, truth, frames, cams, kmap)
    out = agreement_3d(exact.model_points, exact.reference, exact.names)
    assert out['mean_mm'] < 1.0 and out['worst_within'] == 1.0
    assert exact.mirrored_frames == 0
    shift = np.eye(4)
    shift[:3, 3] = (0.05, 0.0, 0.0)
    moved = {s: Pose(shift @ p.model2world, p.theta) for s, p in truth.items()}
    del moved[sorted(moved)[4]]  # a frame without a tracked pose
    off = keypoint_track(model, moved, frames, cams, kmap)
    out = agreement_3d(off.model_points, off.reference, off.names, within_m=0.1)
    assert out['mean_mm'] == pytest.approx(50.0, abs=1.0)
    assert out['worst_within'] == pytest.approx(5 / 6)
    # The model (tracked without camera 0) projected into camera 0 against its own detections.
    proj = cams[0].project(exact.model_points.reshape(-1, 3)).reshape(*exact.model_points.shape[:2], 2)
    held = holdout_px(proj, exact.detections[:, 0], exact.names, swap=exact.swap)
    assert held['median_px'] < 0.1 and held['mirrored_frames'] == 0
