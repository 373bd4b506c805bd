"""``track --cameras`` and ``eval RESULT --keypoints SRC --bag BAG`` (leave-one-camera-out) on a short generated bag.

With exact keypoint files (the simulated detector without noise, dropouts, outliers or swaps) the
triangulation is the ground truth's keypoints, so the agreement numbers have a known answer: the
distances of the result's joint centres to the ground truth's, and, in the held-out camera, the
pixel distances of their projections.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC
from constrained_mocap_ros.bag.topics import JOINT_STATES_TOPIC, TF_TOPIC
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.cli import main
from constrained_mocap_ros.eval.keypoint_agreement import joint_centre_rows
from constrained_mocap_ros.eval.poses import read_pose_track
from constrained_mocap_ros.keypoints import load_keypoint_map
from constrained_mocap_ros.model import load_model
from constrained_mocap_ros.synth.scene import synthesize

FRAMES = 5


@pytest.fixture(scope='module')
def tracked(tmp_path_factory):
    """A bag, its exact keypoint files, and a result tracked with cam0-cam2 (cam3 held out)."""
    root = tmp_path_factory.mktemp('kpeval')
    bag = root / 'bag'
    synthesize('cyclist', 'lab4', FRAMES, (320, 240), bag, seed=4)
    json_dir = root / 'json'
    assert main(['keypoints', 'simulate', str(bag), '--out', str(json_dir), '--noise-px', '0', '--dropout-rate', '0',
                 '--outlier-rate', '0', '--swap-rate', '0']) == 0
    result = root / 'result'
    assert main(['track', str(bag), '--out', str(result), '--cameras', 'cam0,cam1,cam2', '--no-progress',
                 '--set', 'workers=0', '--set', 'iterations=3']) == 0
    return bag, json_dir, result


def test_track_cameras_tracks_only_those(tracked, capsys):
    from constrained_mocap_ros.pipeline import resolve_tracking_inputs

    _, _, result = tracked
    assert resolve_tracking_inputs(bag=str(result), truth_init=False).rig.names == ['cam0', 'cam1', 'cam2']


def test_bad_camera_list_is_named(tracked, tmp_path, capsys):
    bag, _, _ = tracked
    assert main(['track', str(bag), '--out', str(tmp_path / 'r'), '--cameras', 'cam0,cam9', '--no-progress']) == 1
    assert "cameras ['cam9'] not in the rig" in capsys.readouterr().err
    assert main(['track', str(bag), '--out', str(tmp_path / 'r'), '--cameras', 'cam0,cam0', '--no-progress']) == 1
    assert 'distinct comma-separated camera names' in capsys.readouterr().err


def test_agreement_with_exact_keypoints_is_the_distance_to_the_truth(tracked, tmp_path, capsys):
    bag, json_dir, result = tracked
    out = tmp_path / 'agreement'
    capsys.readouterr()
    assert main(['eval', str(result), '--keypoints', str(json_dir), '--bag', str(bag), '--out', str(out),
                 '--fast-frames', '1']) == 0
    numbers = json.loads(capsys.readouterr().out)
    assert json.loads((out / 'keypoint_agreement.json').read_text()) == numbers
    assert numbers['tracked_cameras'] == ['cam0', 'cam1', 'cam2'] and numbers['cameras'] == ['cam0', 'cam1', 'cam2', 'cam3']
    assert list(numbers['holdout']) == ['cam3']  # by default: the bag's cameras the result was not tracked with

    # The known answer: result joint centres against the ground truth's.
    model = load_model('cyclist')
    kmap = load_keypoint_map(model, 'halpe26')
    rows = joint_centre_rows(kmap, model)
    res = read_pose_track(result, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    truth = read_pose_track(bag, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    stamps = sorted(res)
    a = np.array([kmap.world_points(model, res[s])[rows] for s in stamps])
    b = np.array([kmap.world_points(model, truth[s])[rows] for s in stamps])
    dist_mm = np.linalg.norm(a - b, axis=2) * 1e3
    agreement = numbers['agreement']
    assert agreement['mean_mm'] == pytest.approx(float(dist_mm.mean()), abs=0.5)
    assert agreement['mean_mm'] > 0.0  # the tracker is not exact: the comparison is not trivially zero
    name = kmap.names[rows[0]]
    assert agreement['joints'][name]['mean_mm'] == pytest.approx(float(dist_mm[:, 0].mean()), abs=0.5)
    cam3 = load_rig('lab4').scaled_to(320, 240).camera('cam3')
    px = np.linalg.norm(cam3.project(a.reshape(-1, 3)) - cam3.project(b.reshape(-1, 3)), axis=1)
    assert numbers['holdout']['cam3']['median_px'] == pytest.approx(float(np.median(px)), abs=0.05)
    assert numbers['holdout']['cam3']['mirrored_frames'] == 0
    (fast,) = numbers['fast_frames']
    assert (out / fast['file']).is_file() and 0 < fast['frame'] < FRAMES - 1


def test_keypoints_need_the_input_bag(tracked, capsys):
    _, json_dir, result = tracked
    assert main(['eval', str(result), '--keypoints', str(json_dir)]) == 1
    assert '--keypoints needs --bag' in capsys.readouterr().err
