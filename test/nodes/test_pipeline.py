"""bag_player -> tracker -> recorder (via ``constrained-mocap run``) equals the offline ``track`` and the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from constrained_mocap_ros.bag import BagReader
from constrained_mocap_ros.eval.metrics import joint_position_errors_mm
from constrained_mocap_ros.bag.poses import read_pose_track
from constrained_mocap_ros.pipeline import load_model_for_bag

FRAMES = 8
# Per-frame mean joint-position error bound (mm) on this small (160x120), 8-frame bag. The core
# publishes no bound of its own yet; this one separates tracking (tens of mm here) from a lost or
# diverged track (hundreds of mm). The node's numbers are checked exactly against the offline run.
BOUND_MM = 100.0


def test_replayed_pipeline_matches_offline_track_and_ground_truth(tmp_path: Path, run_python, repo_root: Path):
    bag = tmp_path / 'synth'
    run_python(['-m', 'constrained_mocap_ros', 'synth', '--frames', str(FRAMES), '--resolution', '160x120',
                '--out', str(bag), '--json'], timeout=120)
    offline = tmp_path / 'offline'
    # The launcher's tracker reads config/tracker.yaml: the offline run gets the same file.
    config = repo_root / 'config' / 'tracker.yaml'
    run_python(['-m', 'constrained_mocap_ros', 'track', str(bag), '--out', str(offline), '--no-progress',
                '--config', str(config)], timeout=120)
    live = tmp_path / 'live'
    done = run_python(['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(live), '--rate', '2',
                       '--timeout', '150'], timeout=180)
    summary = json.loads(done.stdout)
    assert summary['statuses'] == {'bag_player': 0, 'tracker': 0, 'recorder': 0}
    assert summary['recorded']['/joint_states'] == FRAMES
    assert summary['recorded']['/tf'] == FRAMES

    with BagReader(bag) as reader:
        model = load_model_for_bag(reader, None)
    truth = read_pose_track(bag, model, joint_topic='/ground_truth/joint_states', tf_topic='/ground_truth/tf')
    ours = read_pose_track(live, model, joint_topic='/joint_states', tf_topic='/tf')
    theirs = read_pose_track(offline, model, joint_topic='/joint_states', tf_topic='/tf')
    assert sorted(ours) == sorted(theirs) == sorted(truth)[: len(ours)]
    assert len(ours) == FRAMES
    for stamp in ours:
        # Same core, same frames, same order: the same numbers.
        np.testing.assert_allclose(ours[stamp].theta, theirs[stamp].theta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours[stamp].model2world, theirs[stamp].model2world, rtol=0, atol=1e-9)
    stamps = sorted(ours)
    errors = joint_position_errors_mm(model, [ours[s] for s in stamps], [truth[s] for s in stamps])
    assert float(np.max(errors)) < BOUND_MM, errors


def test_use_sim_time_follows_the_players_clock(tmp_path: Path, run_python):
    bag = tmp_path / 'synth'
    run_python(['-m', 'constrained_mocap_ros', 'synth', '--frames', '3', '--resolution', '80x60', '--out', str(bag),
                '--json'], timeout=120)
    out = tmp_path / 'sim'
    run_python(['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(out), '--use-sim-time',
                '--set', 'diagnostics_period:=0.05', '--set', 'workers:=0', '--record-topics', '/joint_states', '/diagnostics', '/clock',
                '--timeout', '100'], timeout=150)
    from rosbags.rosbag2 import Reader

    from constrained_mocap_ros.bag import typestore

    ts = typestore()
    with Reader(bag) as reader:
        start, end = reader.start_time, reader.end_time
    clock, diag_stamps, joints = [], [], 0
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == '/clock':
                clock.append(msg.clock.sec * 10**9 + msg.clock.nanosec)
            elif conn.topic == '/diagnostics':
                diag_stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            else:
                joints += 1
    assert joints == 3
    assert clock and min(clock) >= start and max(clock) <= end
    # The tracker's clock is the bag's: its diagnostics carry bag-time stamps, not wall time.
    assert diag_stamps and all(s <= end for s in diag_stamps)
    assert any(s >= start for s in diag_stamps)


def test_live_form_ingests_folders_and_tracks_until_the_sources_end(tmp_path: Path, run_python):
    """``run --source``: camera_ingest -> tracker (live) -> recorder; exits when the folders end."""
    import cv2

    bag = tmp_path / 'synth'
    run_python(['-m', 'constrained_mocap_ros', 'synth', '--frames', '6', '--resolution', '80x60', '--out', str(bag),
                '--json'], timeout=120)
    with BagReader(bag) as reader:
        rig = reader.rig()
        sources = []
        for name in rig.names:
            (tmp_path / name).mkdir()
            sources.append(f'{name}={tmp_path / name}')
        for k, fs in enumerate(reader.iter_frame_sets(rig.names)):
            for name, image in fs.messages.items():
                cv2.imwrite(str(tmp_path / name / f'{k:03d}.png'), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    rig_file = tmp_path / 'rig.yaml'
    rig_file.write_text(rig.to_yaml(), encoding='utf-8')
    out = tmp_path / 'live'
    logs = tmp_path / 'logs'
    args = ['-m', 'constrained_mocap_ros', 'run', '--record', str(out), '--model', 'cyclist', '--rig', str(rig_file),
            '--fps', '5', '--timeout', '120', '--log-dir', str(logs),
            '--record-topics', '/joint_states', '/diagnostics', f'/{rig.names[0]}/image_raw']
    for item in sources:
        args += ['--source', item]
    done = run_python(args, timeout=150)
    summary = json.loads(done.stdout)
    assert summary['statuses'] == {'camera_ingest': 0, 'tracker': 0, 'recorder': 0}
    # Live mode may drop sets when the tracker is behind (they are counted); some are tracked.
    assert summary['recorded']['/joint_states'] >= 1
    assert summary['recorded']['/diagnostics'] >= 1
    # The sources' end does not cut the tracker off mid-set: camera_ingest exits once the tracker
    # answered the last set, so the newest image the recorder saw was tracked.
    assert 'the tracker answered the last frame set' in (logs / 'camera_ingest.log').read_text()
    from rosbags.highlevel import AnyReader

    from constrained_mocap_ros.msgconv import header_stamp_ns

    with AnyReader([out]) as reader:
        stamps = {topic: [header_stamp_ns(raw) for _, _, raw in
                          reader.messages(connections=[c for c in reader.connections if c.topic == topic])]
                  for topic in ('/joint_states', f'/{rig.names[0]}/image_raw')}
    assert stamps[f'/{rig.names[0]}/image_raw'] and max(stamps['/joint_states']) >= max(stamps[f'/{rig.names[0]}/image_raw'])


def _write_bag_with_a_black_frame(path: Path, frames: int, black: int) -> list[int]:
    """Cyclist on lab4 at 80x60: noise images, ground truth = the model's initial pose, and at
    frame ``black`` every camera all black (the core has no usable image: it reports the frame lost)."""
    from constrained_mocap_ros.bag import (
        GROUND_TRUTH_JOINT_STATES_TOPIC,
        GROUND_TRUTH_TF_TOPIC,
        BagWriter,
        joint_state_to_msg,
        tf_message_from_transforms,
    )
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.model.loader import load_model

    rng = np.random.default_rng(23)
    model = load_model('cyclist')
    rig = load_rig('lab4').scaled_to(80, 60)
    pose = model.initial_pose or model.tree.zero_pose()
    seg_frames = model.tree.segment_frames(pose)
    t0, period = 1_000_000_000, 10_000_000
    stamps = [t0 + k * period for k in range(frames)]
    with BagWriter(path) as writer:
        writer.write_description(t0, model_yaml=model.yaml_text, rig_yaml=rig.to_yaml())
        for k, stamp in enumerate(stamps):
            writer.write(GROUND_TRUTH_JOINT_STATES_TOPIC, joint_state_to_msg(model.joint_names, pose.theta, stamp), stamp)
            writer.write(GROUND_TRUTH_TF_TOPIC, tf_message_from_transforms(
                {name: seg_frames[i] for i, name in enumerate(model.tree.segment_names)}, parent='world',
                stamp_ns=stamp), stamp)
            for camera in rig.cameras:
                image = rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
                writer.write_camera_frame(camera, np.zeros_like(image) if k == black else image, stamp)
    return stamps


def test_frames_the_node_reports_lost_reach_eval_as_from_the_offline_track(tmp_path: Path, run_python):
    """The tracker node publishes the per-frame JSON on /mocap/diagnostics, ``run`` records it and
    ``eval`` counts the lost frame of a replayed result bag as it does for the offline one."""
    import argparse

    from constrained_mocap_ros.eval.poses import read_diagnostics
    from constrained_mocap_ros.tools.eval import evaluate

    bag = tmp_path / 'black'
    stamps = _write_bag_with_a_black_frame(bag, 4, black=2)
    # Fast core; nothing but the black frame is lost (confidence is never below 0).
    fast = ['iterations=1', 'min_iterations=1', 'pyramid_levels=1', 'search_samples=2', 'limb_search=false', 'workers=0',
            'confidence_threshold=0.0']
    live = tmp_path / 'live'
    run_args = ['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(live), '--timeout', '100']
    for item in fast:
        run_args += ['--set', item.replace('=', ':=')]
    summary = json.loads(run_python(run_args, timeout=150).stdout)
    assert summary['statuses'] == {'bag_player': 0, 'tracker': 0, 'recorder': 0}
    assert summary['recorded']['/mocap/diagnostics'] == 4
    offline = tmp_path / 'offline'
    track_args = ['-m', 'constrained_mocap_ros', 'track', str(bag), '--out', str(offline), '--no-progress']
    for item in fast:
        track_args += ['--set', item]
    run_python(track_args, timeout=120)

    diag = read_diagnostics(live, '/mocap/diagnostics')
    assert sorted(diag) == stamps
    assert [s for s in stamps if diag[s]['lost']] == [stamps[2]]
    assert 'no usable camera image' in diag[stamps[2]]['reasons']
    assert set(diag[stamps[0]]) == set(read_diagnostics(offline, '/mocap/diagnostics')[stamps[0]])
    m = evaluate(argparse.Namespace(result=str(live), truth=str(bag), out=None, compare=str(offline), model=None))
    assert (m['frames'], m['frames_missing'], m['frames_lost']) == (4, 0, 1)
    assert (m['compare']['frames'], m['compare']['frames_missing'], m['compare']['frames_lost']) == (4, 0, 1)
