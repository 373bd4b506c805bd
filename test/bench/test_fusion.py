"""`constrained-mocap bench fusion`: the modes side by side per perturbation, the wrong start and its recovery."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from constrained_mocap_ros.bench.fusion import recovery, wrong_start_pose
from constrained_mocap_ros.cli import main
from constrained_mocap_ros.eval.metrics import joint_centres
from constrained_mocap_ros.keypoints import ImageGatedSource
from constrained_mocap_ros.model import load_model


def test_recovery_is_the_first_frame_held_within_the_threshold():
    errors = [400.0, 90.0, 15.0, 30.0, 12.0, 11.0, 10.0, 10.0]
    r = recovery(errors, 20.0, hold=3)
    assert r == {'threshold_mm': 20.0, 'first_below': 2, 'recovered_at': 4, 'stays_below_from': 4}
    never = recovery([100.0, 100.0, 5.0], 20.0, hold=3)
    assert never['first_below'] == 2 and never['recovered_at'] == 2 and never['stays_below_from'] == 2
    assert recovery([100.0, 5.0, 100.0], 20.0, hold=2)['recovered_at'] is None
    assert recovery([100.0, 5.0, 100.0], 20.0, hold=2)['stays_below_from'] is None


def test_wrong_start_is_moved_and_turned_about_the_body():
    model = load_model('cyclist')
    pose = model.initial_pose or model.tree.zero_pose()
    wrong = wrong_start_pose(model, pose, 0.3, 90.0)
    a, b = joint_centres(model, pose), joint_centres(model, wrong)
    assert np.allclose(b.mean(axis=0) - a.mean(axis=0), [0.3, 0.0, 0.0])
    # Turned 90 degrees about z: horizontal offsets from the centroid rotate, heights stay.
    da, db = a - a.mean(axis=0), b - b.mean(axis=0)
    assert np.allclose(db[:, 2], da[:, 2])
    assert np.allclose(db[:, :2], np.stack([-da[:, 1], da[:, 0]], axis=1))
    assert np.array_equal(wrong.theta, pose.theta)


def test_image_gated_source_sees_nobody_without_the_image():
    class Everywhere:
        keypoint_set = type('S', (), {'__len__': lambda self: 26})()

        def people(self, camera, frame, stamp_ns=0, image=None):
            return np.ones((1, 26, 3))

    gated = ImageGatedSource(Everywhere())
    assert gated.people('cam0', 0, 0, None).shape == (0, 26, 3)
    assert gated.people('cam0', 0, 0, object()).shape == (1, 26, 3)


def test_bench_fusion_reports_every_mode_per_perturbation(tmp_path, capsys):
    out = tmp_path / 'fusion.json'
    code = main(['bench', 'fusion', '--scene', 'cyclist', '--resolution', '96x72', '--frames', '4',
                 '--perturb', 'none', 'missing-camera', '--wrong-start-perturb', 'none', 'missing-camera', '--hold', '2', '--set', 'workers=0', '--json', str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding='utf-8'))
    assert result['rig'] == 'lab4' and result['modes'] == ['silhouettes', 'keypoints', 'fused']
    assert [c['perturb'] for c in result['cases']] == ['none', 'missing-camera']
    for case in result['cases']:
        assert set(case['modes']) == {'silhouettes', 'keypoints', 'fused'}
        for numbers in case['modes'].values():
            assert numbers['frames'] == 4 and len(numbers['mpjpe_per_frame_mm']) == 4
            assert math.isfinite(numbers['mpjpe_mm']) and math.isfinite(numbers['joint_angle_rmse_deg'])
        wrong = case['wrong_start']['fused']
        assert wrong['start'] == {'offset_m': 0.3, 'turn_deg': 90.0}
        rec = wrong['recovery']
        assert rec['threshold_mm'] == pytest.approx(2 * case['modes']['fused']['mpjpe_mm'])
        # The wrong start is far off in the first frame's error.
        assert wrong['mpjpe_per_frame_mm'][0] > case['modes']['fused']['mpjpe_per_frame_mm'][0]
    gone = result['cases'][1]['perturbation']['missing_camera']
    assert gone['frames'] == [1, 2] and result['cases'][1]['images'] == 4 * 4 - 2
    # Frames 1-2 have no image from that camera: the tracker counts it, the detector saw nothing there.
    sil = result['cases'][1]['modes']['silhouettes']
    assert sil['tracker_counters']['missing_camera'] == 2
    assert 'missing_camera' not in result['cases'][0]['modes']['silhouettes']['tracker_counters']
    printed = capsys.readouterr().out
    assert 'missing-camera' in printed and 'MPJPE' in printed and 'recovered at frame' in printed


def test_bench_fusion_rejects_bad_options():
    with pytest.raises(SystemExit, match='--perturb'):
        main(['bench', 'fusion', '--frames', '3', '--perturb', 'fog'])
    with pytest.raises(SystemExit, match='--keypoint-weight'):
        main(['bench', 'fusion', '--frames', '3', '--keypoint-weight', '0'])
    with pytest.raises(SystemExit, match='keypoint_weight'):
        main(['bench', 'fusion', '--frames', '3', '--set', 'keypoint_weight=0.5'])
