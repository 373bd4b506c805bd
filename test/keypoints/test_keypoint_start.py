"""The tracker's keypoint start (region/tracker.py): after a gap in the frame sets, a frame starts
from its keypoints when they disagree with the stale prediction; the rays' intersections it fits."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from constrained_mocap_ros.solver.rays import ray_intersections
from constrained_mocap_ros.solver import Correspondences


def _rays(point, centres):
    n = point[None] - np.asarray(centres, dtype=np.float64)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.cross(np.asarray(centres, dtype=np.float64), n)


def test_ray_intersections_meet_at_the_point_and_drop_an_outlier_ray():
    point = np.array([0.2, -0.1, 1.0])
    n, m = _rays(point, [[3, 0, 1.5], [0, 3, 1.5], [-3, 0, 1.2]])
    n_out, m_out = _rays(point + [0.0, 0.0, 0.4], [[0, -3, 1.0]])  # a wrong detection, 0.4 m off
    # A second model point seen by two parallel rays only: no intersection.
    n_par, m_par = _rays(np.array([0.0, 0.0, 1.0]), [[3, 0, 1.0], [4, 0, 1.0]])
    rows = Correspondences(
        segments=np.array([2, 2, 2, 2, 5, 5]), points=np.array([[0.0, 0.1, 0.0]] * 4 + [[0.0, 0.0, 0.3]] * 2),
        lines_n=np.concatenate([n, n_out, n_par]), lines_m=np.concatenate([m, m_out, m_par]), weights=np.ones(6))
    segments, points, world = ray_intersections(rows)
    assert segments.tolist() == [2] and np.allclose(points, [[0.0, 0.1, 0.0]])
    assert np.linalg.norm(world[0] - point) < 1e-9


@pytest.fixture(scope='module')
def slow_rig_bag(tmp_path_factory):
    """A cyclist take from lab4 at 10 Hz, 320x240: 0.3 s (126 crank degrees at 70 rpm) in 3 frames."""
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.camera.rig import Rig
    from constrained_mocap_ros.synth.scene import synthesize

    rig = load_rig('lab4')
    rig = Rig(rig.name, [replace(c, rate_hz=10.0) for c in rig.cameras])
    path = tmp_path_factory.mktemp('gap') / 'bag'
    synthesize('cyclist', rig, 4, (320, 240), path, seed=1)
    return path


def test_after_a_gap_with_a_camera_gone_the_fused_tracker_starts_from_the_keypoints(slow_rig_bag):
    """Frame 0 tracked, frames 1-2 never delivered (as the frame grouper drops the sets of a rig
    whose camera stopped) and frame 3 without cam3: the constant-velocity prediction is frame 0's
    pose. Measured (2026-12-23): silhouettes alone 40 mm at frame 3, fused without the keypoint
    start 22 mm, with it 10 mm (the start itself 19 mm from the prediction's 44)."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.eval.metrics import joint_position_errors_mm
    from constrained_mocap_ros.keypoints.feed import open_keypoint_feed
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    inputs = resolve_tracking_inputs(model=None, rig=None, bag=str(slow_rig_bag), initial_pose_file=None, truth_init=True)
    model, cams = inputs.model, list(inputs.cameras)
    with BagReader(slow_rig_bag) as reader:
        frames = [(fs.stamp_ns, dict(fs.messages)) for fs in reader.iter_frame_sets(complete_only=False)]
    stamp, images = frames[3]
    frames = [frames[0], (stamp, {k: v for k, v in images.items() if k != 'cam3'})]

    def run(weight):
        feed = open_keypoint_feed('simulated', model, cams, bag_path=str(slow_rig_bag))
        with Tracker(model, cams, TrackerConfig(workers=0, keypoint_weight=weight), inputs.initial_pose) as tracker:
            for k, (stamp, images) in zip((0, 3), frames):
                result = tracker.process(images, stamp, feed.rows(k, stamp, images, tracker.pose) if weight else None)
            error = joint_position_errors_mm(model, [result.pose], [feed.source.truth_at(stamp)])[0]
            return error, result, dict(tracker.counters)

    silhouettes, sil_result, sil_counts = run(0.0)
    fused, result, counts = run(0.1)
    assert sil_counts['keypoint_starts'] == 0
    assert counts['keypoint_starts'] == 1 and result.cameras_missing == ('cam3',)
    assert any(r.startswith('started from the keypoints') for r in result.reasons), result.reasons
    assert not result.lost and fused < 15.0 and fused < 0.5 * silhouettes, (fused, silhouettes)
