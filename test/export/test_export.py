"""``constrained-mocap export``: every format read back by an independent reader matches the bag.

A result bag is written the way ``track`` writes it (JointState + TF + per-frame diagnostics), with
one frame reported lost and one frame slot missing; each export is read with a reader that shares
no code with the writer (numpy/csv parsing, ``ezc3d``, ``bvhio``) and compared with the model's
forward kinematics of the poses in the bag.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import BagWriter, joint_state_to_msg, string_to_msg, tf_message_from_transforms
from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, TF_TOPIC
from constrained_mocap_ros.export import ExportError, ExportOptions, export_motion, joint_centre_names, read_motion
from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.tools.export import run as run_export

T0 = 2_000_000_000
PERIOD = 10_000_000  # 100 Hz
FRAMES = 10
LOST = 3  # reported lost by the tracker
MISSING = 6  # no result at all
Y_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # written out again on purpose: x, z, -y


@pytest.fixture(scope='module')
def model():
    return load_model('cyclist')


@pytest.fixture(scope='module')
def take(model, tmp_path_factory) -> tuple[Path, dict[int, Pose]]:
    rng = np.random.default_rng(11)
    base = model.initial_pose
    path = tmp_path_factory.mktemp('export') / 'result'
    poses: dict[int, Pose] = {}
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=model.yaml_text)
        for k in range(FRAMES):
            if k == MISSING:
                continue
            stamp = T0 + k * PERIOD
            m2w = np.array(base.model2world)
            m2w[:3, 3] += [0.02 * k, 0.0, 0.01 * k]
            pose = Pose(m2w, base.theta + rng.normal(0, 0.05, model.tree.n_joints))
            poses[k] = pose
            frames = model.tree.segment_frames(pose)
            writer.write(JOINT_STATES_TOPIC, joint_state_to_msg(model.joint_names, pose.theta, stamp), stamp)
            writer.write(TF_TOPIC, tf_message_from_transforms(
                {n: frames[i] for i, n in enumerate(model.tree.segment_names)}, parent='world', stamp_ns=stamp), stamp)
            writer.write(DIAGNOSTICS_TOPIC, string_to_msg(json.dumps({'stamp_ns': stamp, 'lost': k == LOST})), stamp)
    return path, poses


def _centres_y_up_mm(model, pose: Pose) -> np.ndarray:
    return model.tree.segment_frames(pose)[:, :3, 3] @ Y_UP.T * 1000.0


def test_motion_rows_mark_lost_and_missing_frames(take, model) -> None:
    path, poses = take
    motion = read_motion(path)
    assert len(motion.poses) == FRAMES
    assert motion.rate_hz == pytest.approx(100.0)
    assert np.flatnonzero(~motion.valid).tolist() == [LOST, MISSING]
    assert motion.stamps_ns[MISSING] == T0 + MISSING * PERIOD
    names = joint_centre_names(model)
    assert len(set(names)) == len(names)
    assert {'hip_l', 'knee_r', 'shoulder_l', 'pedal_l_spindle', 'pelvis_origin'} <= set(names)


def test_trc_read_back(take, model, tmp_path) -> None:
    path, poses = take
    out = tmp_path / 'take.trc'
    export_motion(read_motion(path), 'trc', out)
    lines = out.read_text().splitlines()
    assert lines[0].startswith('PathFileType\t4\t(X/Y/Z)\ttake.trc')
    rate, _, n_frames, n_markers, units = lines[2].split('\t')[:5]
    assert (float(rate), int(n_frames), units) == (100.0, FRAMES, 'mm')
    names = [n for n in lines[3].split('\t')[2:] if n]
    assert len(names) == int(n_markers)
    data = np.genfromtxt(out, delimiter='\t', skip_header=6)
    assert data.shape == (FRAMES, 2 + 3 * len(names))
    np.testing.assert_allclose(data[:, 0], np.arange(1, FRAMES + 1))
    np.testing.assert_allclose(data[:, 1], np.arange(FRAMES) * 0.01, atol=1e-9)
    n_seg = len(model.segments)
    for k in range(FRAMES):
        xyz = data[k, 2:].reshape(-1, 3)
        if k in (LOST, MISSING):
            assert np.isnan(xyz).all()
        else:
            np.testing.assert_allclose(xyz[:n_seg], _centres_y_up_mm(model, poses[k]), atol=1e-5)
            a, _ = model.constraint_points(poses[k], model.constraints[0])
            np.testing.assert_allclose(xyz[n_seg:n_seg + len(a)], a @ Y_UP.T * 1000.0, atol=1e-5)


def test_mot_read_back(take, model, tmp_path) -> None:
    path, poses = take
    out = tmp_path / 'take.mot'
    export_motion(read_motion(path), 'mot', out)
    lines = out.read_text().splitlines()
    end = lines.index('endheader')
    assert 'inDegrees=yes' in lines[:end]
    header = lines[end + 1].split('\t')
    data = np.genfromtxt(out, delimiter='\t', skip_header=end + 2)
    col = {n: data[:, i] for i, n in enumerate(header)}
    assert f'nColumns={len(header)}' in lines[:end]
    j = model.joint_names.index
    for k in range(FRAMES):
        if k in (LOST, MISSING):
            assert np.isnan(data[k, 1:]).all()
            continue
        theta = np.degrees(poses[k].theta)
        assert col['hip_adduction_l'][k] == pytest.approx(-theta[j('hip_l_abd')], abs=1e-5)
        assert col['knee_angle_r'][k] == pytest.approx(theta[j('knee_r')], abs=1e-5)
        assert col['pedal_l_spindle'][k] == pytest.approx(theta[j('pedal_l_spindle')], abs=1e-5)
        pelvis = model.tree.segment_frames(poses[k])[0, :3, 3] @ Y_UP.T
        np.testing.assert_allclose([col['pelvis_tx'][k], col['pelvis_ty'][k], col['pelvis_tz'][k]], pelvis, atol=1e-6)


def test_c3d_read_back_with_ezc3d(take, model, tmp_path) -> None:
    import ezc3d

    path, poses = take
    out = tmp_path / 'take.c3d'
    export_motion(read_motion(path), 'c3d', out)
    c3d = ezc3d.c3d(str(out))
    params = c3d['parameters']['POINT']
    assert params['LABELS']['value'][:len(model.segments)] == joint_centre_names(model)
    assert params['RATE']['value'][0] == pytest.approx(100.0)
    assert params['UNITS']['value'][0].strip() == 'mm'
    points = c3d['data']['points']  # (4, N, T)
    assert points.shape[2] == FRAMES
    residuals = c3d['data']['meta_points']['residuals'][0]  # (N, T)
    for k in range(FRAMES):
        if k in (LOST, MISSING):
            assert np.all(residuals[:, k] < 0)
            continue
        expected = model.tree.segment_frames(poses[k])[:, :3, 3] * 1000.0  # Z up, as the lab frame
        np.testing.assert_allclose(points[:3, :len(model.segments), k].T, expected, atol=1e-2)


def test_bvh_read_back_with_bvhio(take, model, tmp_path) -> None:
    import bvhio

    path, poses = take
    motion = read_motion(path)
    out = tmp_path / 'take.bvh'
    with pytest.raises(ExportError, match='--gaps hold'):
        export_motion(motion, 'bvh', out)
    assert not out.exists()
    summary = export_motion(motion, 'bvh', out, ExportOptions(gaps='hold'))
    assert '2 lost frames held' in summary
    root = bvhio.readAsHierarchy(str(out))
    joints = {j.Name: j for j, _, _ in root.layout()}
    assert set(joints) == set(model.tree.segment_names)
    tree = model.tree
    for k in range(FRAMES):
        held = {LOST: LOST - 1, MISSING: MISSING - 1}.get(k, k)
        root.loadPose(k)
        seg2world = tree.segment_transforms(poses[held])
        for s, name in enumerate(tree.segment_names):
            # The BVH joint of the crank is its spindle (its TF origin, the axle, is off its axis).
            joint = tree.segment_joints[s]
            point = tree.points[joint[0]] if name == 'crank' else tree.origins[s]
            expected = Y_UP @ (seg2world[s, :3, :3] @ point + seg2world[s, :3, 3])
            np.testing.assert_allclose(np.array(joints[name].PositionWorld), expected, atol=1e-5)


def test_csv_read_back(take, model, tmp_path) -> None:
    path, poses = take
    out = tmp_path / 'take.csv'
    export_motion(read_motion(path), 'csv', out)
    with out.open(newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == FRAMES
    assert [r['valid'] for r in rows] == ['0' if k in (LOST, MISSING) else '1' for k in range(FRAMES)]
    assert rows[LOST]['knee_l_deg'] == ''
    k = 2
    assert float(rows[k]['knee_l_deg']) == pytest.approx(np.degrees(poses[k].theta[model.joint_names.index('knee_l')]), abs=1e-5)
    frame = model.tree.segment_frames(poses[k])[model.tree.segment_index('shank_r')]
    np.testing.assert_allclose([float(rows[k][f'shank_r_{a}_m']) for a in 'xyz'], frame[:3, 3], atol=1e-6)
    from scipy.spatial.transform import Rotation

    quat = [float(rows[k][f'shank_r_q{a}']) for a in 'xyzw']
    np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), frame[:3, :3], atol=1e-6)


def test_cli_export_and_errors(take, tmp_path, capsys) -> None:
    path, _ = take
    out = tmp_path / 'cli.trc'
    args = argparse.Namespace(result=str(path), format='trc', out=str(out), model=None, up='z', units='m', gaps='mark')
    assert run_export(args) == 0
    assert 'Z up' in capsys.readouterr().out
    assert out.read_text().splitlines()[2].split('\t')[4] == 'm'
    with pytest.raises(ExportError, match='unknown export format'):
        export_motion(read_motion(path), 'fbx', tmp_path / 'x.fbx')
    empty = tmp_path / 'empty'
    with BagWriter(empty) as writer:
        writer.write_description(T0, model_yaml=load_model('human').yaml_text)
    with pytest.raises(ExportError, match='no topic /joint_states'):
        read_motion(empty)
