"""``keypoints simulate``/``keypoints init`` and ``track --init auto`` on a short generated bag."""
from __future__ import annotations

import json

import pytest

from constrained_mocap_ros.cli import main
from constrained_mocap_ros.synth.scene import synthesize

FRAMES = 4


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
    assert summary['initial_pose']['keypoints'] == 'simulated'
    assert summary['initial_pose']['keypoints_used'] >= 20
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
