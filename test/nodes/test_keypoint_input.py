"""The tracker's /<camera>/keypoints input over DDS: keypoints from the detector node bring a wrong
start back; keypoints that never come or are malformed are counted and never stall the frame sets."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import BagWriter, camera_info_to_msg, image_to_msg, typestore
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.keypoints.message import keypoints_to_msg
from constrained_mocap_ros.model.loader import load_model
from node_procs import stop_node, wait_for_receipts

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
FRAMES = 6
# Mean joint-position error bound (mm) of a frame on this small (160x120) bag, as in test_pipeline:
# it separates tracking (tens of mm) from a track left at the wrong start (about 200 mm here).
BOUND_MM = 100.0
FAST = ['iterations:=1', 'min_iterations:=1', 'pyramid_levels:=1', 'search_samples:=2', 'workers:=0']


def node(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


def write_bag_with_keypoints(path: Path) -> None:
    """4 cameras at 80x60 with /<cam>/keypoints (COCO-17: the model's keypoints at its initial pose,
    projected) next to noise images: cam0 and cam3 every frame, cam1 every frame but frame 2 has 33
    points (BlazePose's count, not a multiple of 17), cam2 none."""
    from constrained_mocap_ros.keypoints import SimulatedConfig, SimulatedDetector, load_keypoint_map

    rng = np.random.default_rng(4)
    model = load_model('cyclist')
    rig = load_rig('lab4').scaled_to(80, 60)
    kmap = load_keypoint_map(model, 'coco17')
    exact = SimulatedConfig(noise_px=0.5, dropout_rate=0.0, outlier_rate=0.0, swap_rate=0.0)
    detector = SimulatedDetector(model, list(rig.cameras), {0: model.initial_pose}, kmap, exact)
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=model.yaml_text, rig_yaml=rig.to_yaml())
        for k in range(FRAMES):
            stamp = T0 + k * PERIOD
            for cam in rig.cameras:
                image = rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
                writer.write(f'/{cam.name}/camera_info', camera_info_to_msg(cam, stamp), stamp)
                writer.write(f'/{cam.name}/image_raw', image_to_msg(image, stamp, f'{cam.name}_optical'), stamp)
            for cam in ('cam0', 'cam1', 'cam3'):
                person = detector.people(cam, k)
                if cam == 'cam1' and k == 2:
                    person = np.ones((33, 3)) * 0.5
                writer.write(f'/{cam}/keypoints', keypoints_to_msg(person, stamp, f'{cam}_optical'), stamp + 1)


def _totals(log: str) -> dict[str, str]:
    line = re.search(r'keypoint totals: (\{.*\})', log)
    assert line is not None, log
    return ast.literal_eval(line.group(1))


def test_missing_and_malformed_keypoints_are_counted_and_every_set_is_tracked(tmp_path: Path, ros_env: dict[str, str]):
    bag = tmp_path / 'kp'
    write_bag_with_keypoints(bag)
    out = tmp_path / 'out'
    procs = {
        'recorder': subprocess.Popen(node('recorder', f'output:={out}', 'topics:=[/joint_states, /diagnostics]'),
                                     env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
        'tracker': subprocess.Popen(
            node('tracker', f'description_bag:={bag}', 'keypoint_set:=coco17', 'keypoint_timeout:=0.3',
                 'keypoint_weight:=0.3', 'keypoint_reinit_frames:=0', 'wait_for_output_subscribers:=1', "wait_for_outputs:=['/joint_states', '/diagnostics']",
                 'image_reliability:=reliable', 'partial_timeout:=3.0', 'diagnostics_period:=0.2', *FAST),
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
    }
    logs = {}
    player = None
    try:
        player = subprocess.Popen(
            node('bag_player', f'bag:={bag}', 'ack_topic:=/mocap/tracker/ack', 'wait_for_subscribers:=1',
                 'subscriber_timeout:=60.0', 'reliable:=true', 'ack_timeout:=30.0'),
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 180
        while player.poll() is None and time.monotonic() < deadline:
            if procs['tracker'].poll() is not None:
                raise AssertionError(procs['tracker'].communicate()[0])
            time.sleep(0.1)
        logs['player'] = stop_node(player, timeout=10)
        assert player.returncode == 0, logs['player']
        assert '0 ack timeouts' in logs['player'], logs['player']
        time.sleep(1.0)  # diagnostics after the last set
        assert procs['tracker'].poll() is None, 'tracker died'
    finally:
        if player is not None and player.poll() is None:
            stop_node(player)
        for name in ('tracker', 'recorder'):
            logs[name] = stop_node(procs[name], timeout=30)
    assert procs['tracker'].returncode == 0, logs['tracker']
    log = logs['tracker']
    # The malformed message is logged naming its topic and the set ...
    assert '/cam1/keypoints: 33 points is not a multiple of the 17 keypoints of keypoint set' in log, log
    totals = _totals(log)
    # ... and counted; cam2 never sent keypoints: each of its images counted missing, no set stalled.
    assert totals['keypoint_messages_bad'] == '1'
    assert totals['keypoint_cameras_missing'] == str(FRAMES)
    assert totals['keypoint_sets_with'] == str(FRAMES)
    assert totals['keypoint_messages_received'] == str(3 * FRAMES)
    ts = typestore()
    joint_states, diagnostics = [], []
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            (joint_states if conn.topic == '/joint_states' else diagnostics).append(msg)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in joint_states]
    assert stamps == [T0 + k * PERIOD for k in range(FRAMES)]
    status = {s.name: s for s in diagnostics[-1].status}['tracker: pipeline']
    values = {kv.key: kv.value for kv in status.values}
    assert values['keypoint_messages_bad'] == '1' and values['keypoint_set'] == 'coco17'
    assert '33 points is not a multiple' in values['keypoint_last_problem']
    assert status.level >= 1 and '1 keypoint messages refused' in status.message


def test_detector_node_keypoints_bring_a_wrong_start_back(tmp_path: Path, run_python):
    """run --keypoints simulated (the keypoint_detector node publishing the bag's ground truth with
    noise, dropouts, outliers and swaps) from a start 0.3 m and 90 degrees off: the tracked joints
    come back to the truth; the same core without keypoints (offline track, as test_pipeline shows
    equal to the node) stays off."""
    from constrained_mocap_ros.bag import BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.eval.metrics import joint_position_errors_mm
    from constrained_mocap_ros.kinematics import Pose
    from constrained_mocap_ros.kinematics.rotations import matrix_from_rpy
    from constrained_mocap_ros.pipeline import load_model_for_bag
    from constrained_mocap_ros.region.initial_pose import write_initial_pose
    from constrained_mocap_ros.synth.scene import synthesize

    frames = 6
    bag = tmp_path / 'synth'
    synthesize('cyclist', 'lab4', frames, (160, 120), bag, seed=5)
    with BagReader(bag) as reader:
        model = load_model_for_bag(reader, None)
    truth = read_pose_track(bag, model, joint_topic='/ground_truth/joint_states', tf_topic='/ground_truth/tf')
    start = truth[min(truth)]
    m2w = start.model2world.copy()
    m2w[:3, :3] = matrix_from_rpy((0.0, 0.0, np.pi / 2)) @ m2w[:3, :3]
    m2w[:3, 3] += [0.3, 0.0, 0.0]
    wrong = tmp_path / 'wrong.yaml'
    write_initial_pose(wrong, model, Pose(m2w, start.theta))
    live = tmp_path / 'live'
    logs = tmp_path / 'logs'
    done = run_python(['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(live), '--keypoints',
                       'simulated', '--set', f'initial_pose_file={wrong}', '--set', 'workers=0', '--no-progress',
                       '--timeout', '400', '--log-dir', str(logs)], timeout=450)
    summary = json.loads(done.stdout)
    assert summary['statuses'] == {'bag_player': 0, 'tracker': 0, 'keypoint_detector': 0, 'recorder': 0}
    assert summary['recorded']['/joint_states'] == frames
    totals = _totals((logs / 'tracker.log').read_text())
    assert totals['keypoint_set'] == 'halpe26' and totals['keypoint_sets_with'] == str(frames)
    offline = tmp_path / 'offline'
    run_python(['-m', 'constrained_mocap_ros', 'track', str(bag), '--out', str(offline), '--no-progress',
                '--initial-pose', str(wrong), '--set', 'workers=0'], timeout=300)
    ours = read_pose_track(live, model, joint_topic='/joint_states', tf_topic='/tf')
    without = read_pose_track(offline, model, joint_topic='/joint_states', tf_topic='/tf')
    stamps = sorted(truth)
    with_kp = joint_position_errors_mm(model, [ours[s] for s in stamps], [truth[s] for s in stamps])
    silhouettes = joint_position_errors_mm(model, [without[s] for s in stamps], [truth[s] for s in stamps])
    assert with_kp[3:].max() < BOUND_MM < silhouettes[3:].min(), (with_kp, silhouettes)


def test_detector_node_answers_every_image_and_counts_an_unusable_one(tmp_path: Path, ros_env: dict[str, str]):
    """keypoint_detector with an OpenPose JSON folder as source: an image in an encoding it cannot
    read is logged, counted and on /diagnostics; the node goes on with the other images and sets."""
    from constrained_mocap_ros.keypoints import SimulatedConfig, SimulatedDetector, load_keypoint_map, write_keypoint_directory

    model = load_model('cyclist')
    rig = load_rig('lab4').scaled_to(80, 60).subset(['cam0', 'cam1'])
    kmap = load_keypoint_map(model, 'halpe26')
    sim = SimulatedDetector(model, list(rig.cameras), {0: model.initial_pose}, kmap, SimulatedConfig(seed=2))
    folder = tmp_path / 'json'
    write_keypoint_directory(folder, {c.name: {k: sim.people(c.name, k) for k in range(FRAMES)} for c in rig.cameras})
    bag = tmp_path / 'bag'
    rng = np.random.default_rng(1)
    with BagWriter(bag) as writer:
        for k in range(FRAMES):
            stamp = T0 + k * PERIOD
            for cam in rig.cameras:
                msg = image_to_msg(rng.integers(0, 256, (60, 80, 3), dtype=np.uint8), stamp, f'{cam.name}_optical')
                if cam.name == 'cam0' and k == 2:
                    import dataclasses

                    msg = dataclasses.replace(msg, encoding='rgb16')
                writer.write(f'/{cam.name}/image_raw', msg, stamp)
    out = tmp_path / 'out'
    receipts = tmp_path / 'receipts.log'
    procs = {
        'recorder': subprocess.Popen(node('recorder', f'output:={out}', 'topics:=[/diagnostics]', f'receive_log:={receipts}'),
                                     env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
        'keypoint_detector': subprocess.Popen(
            node('keypoint_detector', "cameras:=['cam0', 'cam1']", f'source:={folder}', 'every_k:=1', 'mode:=replay',
                 'image_reliability:=reliable', 'diagnostics_period:=0.2'),
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
    }
    logs = {}
    player = None
    try:
        # The player waits for the detector only: play once the recorder takes the detector's
        # diagnostics, or a slow recorder start misses all of them (CI, 2026-12-24).
        wait_for_receipts(receipts, {'/diagnostics': 1}, timeout=120, procs=list(procs.values()))
        player = subprocess.Popen(
            node('bag_player', f'bag:={bag}', 'wait_for_subscribers:=1', 'subscriber_timeout:=60.0', 'reliable:=true',
                 'rate:=0.5'),
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 120
        while player.poll() is None and time.monotonic() < deadline:
            if procs['keypoint_detector'].poll() is not None:
                raise AssertionError(procs['keypoint_detector'].communicate()[0])
            time.sleep(0.1)
        logs['player'] = stop_node(player, timeout=10)
        assert player.returncode == 0, logs['player']
        time.sleep(2.0)  # the last sets are detected
        played = wait_for_receipts(receipts, {}, timeout=0).get('/diagnostics', 0)
        wait_for_receipts(receipts, {'/diagnostics': played + 3}, timeout=60, procs=list(procs.values()))
        assert procs['keypoint_detector'].poll() is None, 'keypoint_detector died'
    finally:
        if player is not None and player.poll() is None:
            stop_node(player)
        for name in ('keypoint_detector', 'recorder'):
            logs[name] = stop_node(procs[name], timeout=30)
    log = logs['keypoint_detector']
    assert procs['keypoint_detector'].returncode == 0, log
    assert "/cam0/image_raw: field encoding 'rgb16' not supported" in log and 'answered with no keypoints' in log, log
    totals = ast.literal_eval(re.search(r'keypoint_detector totals: (\{.*?\})', log).group(1))
    # Every set detected, the one unusable image answered with nobody. (Without flow control the
    # first set can be published before DDS has matched the detector: at most that one is missing.)
    n = totals['sets_received']
    assert n >= FRAMES - 1
    assert totals == {'sets_received': n, 'sets_detected': n, 'images_unusable': 1, 'images_detected': 2 * n - 1}
    ts = typestore()
    with Reader(out) as reader:
        statuses = [s for _, _, raw in reader.messages() for s in ts.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray').status]
    last = statuses[-1]
    values = {kv.key: kv.value for kv in last.values}
    assert last.name == 'keypoint_detector' and last.level == 1 and 'rgb16' in last.message
    assert values['images_unusable'] == '1' and values['keypoint_set'] == 'halpe26'
