"""``keypoints simulate``/``keypoints init`` and ``track --init auto`` on a short generated bag."""
from __future__ import annotations

import json
import re

import pytest

from constrained_mocap_ros.cli import main
from constrained_mocap_ros.synth.scene import synthesize

FRAMES = 8


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('kp') / 'bag'
    synthesize('cyclist', 'lab4', FRAMES, (320, 240), path, seed=5)
    return path


def test_simulated_json_folders_initialise_like_the_simulated_source(bag, tmp_path, capsys):
    out = tmp_path / 'json'
    assert main(['keypoints', 'simulate', str(bag), '--out', str(out), '--seed', '3']) == 0
    written = json.loads(capsys.readouterr().out)
    assert written['frames'] == FRAMES and written['keypoint_set'] == 'halpe26'
    assert sorted(p.name for p in out.iterdir()) == ['cam0_json', 'cam1_json', 'cam2_json', 'cam3_json']
    assert len(list((out / 'cam2_json').glob('*.json'))) == FRAMES
    pose_file = tmp_path / 'init.yaml'
    assert main(['keypoints', 'init', str(bag), '--keypoints', str(out), '--save-initial-pose', str(pose_file)]) == 0
    from_json = json.loads(capsys.readouterr().out)
    assert main(['keypoints', 'init', str(bag), '--keypoints', 'simulated', '--seed', '3']) == 0
    simulated = json.loads(capsys.readouterr().out)
    assert from_json['truth_mpjpe_mm'] < 40.0
    # The JSON files hold the same detections (rounded to 1e-4 px).
    assert from_json['truth_mpjpe_mm'] == pytest.approx(simulated['truth_mpjpe_mm'], abs=0.5)
    assert pose_file.read_text().startswith('model: cyclist')


def test_track_init_auto_starts_from_the_keypoints(bag, tmp_path, capsys):
    assert main(['track', str(bag), '--init', 'auto', '--keypoints', 'simulated', '--out', str(tmp_path / 'res'),
                 '--no-progress', '--set', 'workers=0']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['frames'] == FRAMES
    init = re.match(r'keypoints simulated: frame 0, (\d+) keypoints, reprojection ([\d.]+) px', summary['initial_pose'])
    assert init is not None, summary['initial_pose']
    assert int(init.group(1)) >= 20 and float(init.group(2)) < 5.0
    assert main(['eval', str(tmp_path / 'res'), '--truth', str(bag)]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['mpjpe_mm'] < 40.0


def test_bad_keypoint_source_is_one_line_error(bag, tmp_path, capsys):
    assert main(['track', str(bag), '--init', 'auto', '--keypoints', str(tmp_path / 'none'), '--out', str(tmp_path / 'r'),
                 '--no-progress']) == 1
    assert 'not "simulated", a detector' in capsys.readouterr().err


def test_model_scale_writes_a_loadable_personalised_model(bag, tmp_path, capsys):
    from constrained_mocap_ros.keypoints import load_keypoint_map
    from constrained_mocap_ros.model import load_model

    out = tmp_path / 'me.yaml'
    assert main(['model', 'scale', 'cyclist', '--from', str(bag), '--out', str(out), '--frames', str(FRAMES)]) == 0
    summary = json.loads(capsys.readouterr().out)
    # The synthetic subject is the generic model: every factor near 1 (2 px keypoint noise).
    assert {b['bone'] for b in summary['bones']} == {'thigh', 'shank', 'upper_arm', 'forearm', 'hip_width', 'shoulder_width'}
    assert all(0.9 < b['factor'] < 1.1 and b['frames'][0] == FRAMES for b in summary['bones'])
    me = load_model(out)
    assert me.name == 'me' and me.joint_names == load_model('cyclist').joint_names
    assert len(load_keypoint_map(me, 'halpe26')) == 26  # the keypoints: section travels with it


def test_keypoint_rows_in_the_tracker(bag, tmp_path, capsys):
    """Weight 0 with keypoints given is the tracker without them, bit for bit; from a start 0.3 m
    and 90 degrees off, keypoints bring the tracker back (the keypoint start on the frame after the
    lost first frame, or a re-initialisation after 2 lost frames) where silhouettes alone cannot."""
    import numpy as np

    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.eval.metrics import joint_position_errors_mm
    from constrained_mocap_ros.keypoints.feed import open_keypoint_feed
    from constrained_mocap_ros.kinematics import Pose
    from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    inputs = resolve_tracking_inputs(model=None, rig=None, bag=str(bag), initial_pose_file=None, truth_init=True)
    model, cams = inputs.model, list(inputs.cameras)
    feed = open_keypoint_feed('simulated', model, cams, bag_path=str(bag))
    with BagReader(bag) as reader:
        frames = [(fs.stamp_ns, dict(fs.messages)) for fs in reader.iter_frame_sets(complete_only=False)]
    truth = [feed.source.truth_at(stamp) for stamp, _ in frames]

    counts = {}

    def run(weight, start, with_rows):
        tracker = Tracker(model, cams, TrackerConfig(workers=0, keypoint_weight=weight), start)
        poses = []
        try:
            for k, (stamp, images) in enumerate(frames):
                rows = feed.rows(k, stamp, images, tracker.pose) if with_rows else None
                result = tracker.process(images, stamp, rows)
                poses.append(result.pose)
                if with_rows and weight > 0:
                    feed.after(result, tracker)
        finally:
            tracker.close()
        counts.update(tracker.counters)
        return poses

    plain = run(0.0, inputs.initial_pose, False)
    zero = run(0.0, inputs.initial_pose, True)
    assert all(np.array_equal(a.theta, b.theta) and np.array_equal(a.model2world, b.model2world) for a, b in zip(plain, zero))
    start = inputs.initial_pose.copy()
    m2w = start.model2world.copy()
    m2w[:3, :3] = matrix_from_rpy((0.0, 0.0, np.pi / 2)) @ m2w[:3, :3]
    m2w[:3, 3] += [0.3, 0.0, 0.0]
    wrong = Pose(m2w, start.theta)
    without = joint_position_errors_mm(model, run(0.0, wrong, False), truth)
    with_kp = joint_position_errors_mm(model, run(0.3, wrong, True), truth)
    assert feed.counters['reinitialisations'] + counts['keypoint_starts'] >= 1
    assert with_kp[4:].max() < 50.0 < without[4:].min()
