"""End to end on short generated bags: synth -> track (with / without constraints) -> eval."""
from __future__ import annotations

import json

import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.cli import main
from constrained_mocap_ros.eval.poses import read_diagnostics
from constrained_mocap_ros.synth.scene import synthesize

FRAMES = 12


@pytest.fixture(scope='module')
def cyclist_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp('cyclist')
    bag = root / 'bag'
    synthesize('cyclist', 'lab4', FRAMES, (320, 240), bag, seed=3)
    assert main(['track', str(bag), '--out', str(root / 'with'), '--no-progress']) == 0
    assert main(['track', str(bag), '--no-constraints', '--out', str(root / 'without'), '--no-progress']) == 0
    out = root / 'eval'
    assert main(['eval', str(root / 'with'), '--truth', str(bag), '--compare', str(root / 'without'),
                 '--out', str(out)]) == 0
    return root, json.loads((out / 'metrics.json').read_text())


def test_tracking_with_constraints_stays_near_truth_and_keeps_constraints(cyclist_runs):
    root, metrics = cyclist_runs
    assert metrics['frames'] == FRAMES and metrics['frames_lost'] == 0
    # Stated bound: 15 mm mean joint-position error at 320x240 (1 px ~ 12 mm at the athlete).
    assert metrics['mpjpe_mm'] < 15.0
    assert metrics['joint_angle_error_deg'] < 10.0
    for name, mm in metrics['constraint_distance_mm'].items():
        assert mm < 2.0, name
    assert (root / 'eval' / 'feet_trajectories.png').stat().st_size > 1000
    assert (root / 'eval' / 'constraint_distance.png').stat().st_size > 1000
    diag = read_diagnostics(root / 'with', '/mocap/diagnostics')
    assert len(diag) == FRAMES
    first = diag[min(diag)]
    assert {'confidence', 'iterations', 'data_residual_px', 'constraint_distances_mm', 'lost'} <= set(first)


def test_switching_constraints_off_increases_foot_pedal_distance(cyclist_runs):
    _, metrics = cyclist_runs
    with_c = metrics['constraint_distance_mm']['right_foot_on_pedal']
    without = metrics['compare']['constraint_distance_mm']['right_foot_on_pedal']
    assert without > with_c + 2.0 and without > 5 * with_c
    assert metrics['compare']['mpjpe_mm'] > metrics['mpjpe_mm']


def test_dropped_camera_frames_are_counted_not_fatal(tmp_path, capsys):
    bag = tmp_path / 'bag'
    synthesize('cyclist', 'lab4', 6, (160, 120), bag, seed=4, drop_rate=0.25)
    assert main(['track', str(bag), '--out', str(tmp_path / 'res'), '--no-progress']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['frames'] == 6
    assert summary['counters']['missing_camera'] > 0
    # Every rig camera is tracked, in exactly one group (worker processes first, then this one).
    tracked = [name for group in summary['camera_groups'] for name in group]
    assert sorted(tracked) == sorted(load_rig('lab4').names)
    diag = read_diagnostics(tmp_path / 'res', '/mocap/diagnostics')
    assert any(d['cameras_missing'] for d in diag.values())
