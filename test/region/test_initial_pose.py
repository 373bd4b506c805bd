"""Initial-pose files: round trips, the rpy convention of kinematics.rotations, located errors."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from constrained_mocap_ros.eval.metrics import joint_centres
from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy
from constrained_mocap_ros.region import RegionError, parse_initial_pose, read_initial_pose, write_initial_pose


def test_initial_pose_file_round_trip(tmp_path, model):
    pose = Pose(exp_se3(np.array([0.1, -0.2, 0.3, 1.0, 2.0, 0.5])), np.array([0.1, -0.2, 0.3]))
    path = tmp_path / 'init.yaml'
    write_initial_pose(path, model, pose)
    back = read_initial_pose(path, model)
    np.testing.assert_allclose(back.model2world, pose.model2world, atol=1e-12)
    np.testing.assert_allclose(back.theta, pose.theta)
    q = parse_initial_pose('root:\n  position: [1, 2, 3]\n  quaternion_xyzw: [0, 0, 1, 0]\njoints:\n  elbow: 0.5\n', model)
    np.testing.assert_allclose(q.model2world[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(q.theta, [0, 0, 0.5])
    with pytest.raises(RegionError, match='joints.knee'):
        parse_initial_pose('joints: {knee: 1}', model, source='f.yaml')
    with pytest.raises(RegionError, match='for .other'):
        parse_initial_pose('model: other', model)
    with pytest.raises(RegionError, match='root.position'):
        parse_initial_pose('root: {position: [1, 2]}', model)
    assert joint_centres(model, pose).shape == (2, 3)


def test_rpy_is_fixed_axis_roll_pitch_yaw(tmp_path, model):
    roll, pitch, yaw = 0.3, -0.4, 1.2
    pose = parse_initial_pose(f'root:\n  rpy: [{roll}, {pitch}, {yaw}]\n', model)
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(pose.model2world[:3, :3], rz @ ry @ rx, atol=1e-12)
    path = tmp_path / 'init.yaml'
    write_initial_pose(path, model, pose)
    data = yaml.safe_load(path.read_text(encoding='utf-8'))
    assert list(data) == ['model', 'root', 'joints'] and list(data['root']) == ['position', 'rpy']
    np.testing.assert_allclose(data['root']['rpy'], [roll, pitch, yaw], atol=1e-12)
    np.testing.assert_allclose(matrix_from_rpy(data['root']['rpy']), pose.model2world[:3, :3], atol=1e-12)


def test_a_zero_quaternion_is_an_error_naming_the_field(model):
    with pytest.raises(RegionError, match=r'f\.yaml: root\.quaternion_xyzw: zero quaternion'):
        parse_initial_pose('root: {quaternion_xyzw: [0, 0, 0, 0]}', model, source='f.yaml')
