"""tracker node over DDS: a camera stopping mid-run and malformed input are survived and reported."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import BagWriter, camera_info_to_msg, image_to_msg, typestore
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from node_procs import stop_node

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
FRAMES = 10
# Fast core settings: the test is about the node plumbing, not accuracy.
# A fast core in one process (workers:=0: no camera worker to start; the worker path is covered
# by test_pipeline's replay and test_tracker_in_process, both against the offline track).
FAST = ['iterations:=1', 'min_iterations:=1', 'pyramid_levels:=1', 'search_samples:=2', 'workers:=0']


def node(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


def write_faulty_bag(path: Path) -> None:
    """4 cameras at 80x60; cam3 stops after frame 4; one bad frame of each kind on cam0..cam2."""
    rng = np.random.default_rng(11)
    model = load_model('cyclist')
    rig = load_rig('lab4').scaled_to(80, 60)
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=model.yaml_text, rig_yaml=rig.to_yaml())
        for k in range(FRAMES):
            stamp = T0 + k * PERIOD
            for cam in rig.cameras:
                if cam.name == 'cam3' and k > 4:
                    continue  # camera stopped mid-run
                image = rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
                msg = image_to_msg(image, stamp, f'{cam.name}_optical')
                info = camera_info_to_msg(cam, stamp)
                if cam.name == 'cam0' and k == 2:
                    msg = dataclasses.replace(msg, encoding='rgb16')  # wrong encoding
                if cam.name == 'cam1' and k == 3:
                    small = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
                    msg = image_to_msg(small, stamp, f'{cam.name}_optical')  # size != CameraInfo
                if cam.name == 'cam2' and k == 6:
                    k_nan = np.array(info.k, dtype=np.float64)
                    k_nan[0] = np.nan
                    info = dataclasses.replace(info, k=k_nan)  # NaN calibration
                writer.write(f'/{cam.name}/camera_info', info, stamp, )
                writer.write(f'/{cam.name}/image_raw', msg, stamp)
                if cam.name == 'cam1' and k == 5:
                    # A stale re-send of an older frame: out-of-order stamp.
                    old = image_to_msg(image, stamp - 2 * PERIOD, f'{cam.name}_optical')
                    writer.write(f'/{cam.name}/image_raw', old, stamp + 1)


def test_camera_stop_and_malformed_input_are_survived_and_reported(tmp_path: Path, ros_env: dict[str, str]):
    bag = tmp_path / 'faulty'
    write_faulty_bag(bag)
    out = tmp_path / 'out'
    procs = {}
    procs['recorder'] = subprocess.Popen(
        node('recorder', f'output:={out}',
             'topics:=[/joint_states, /diagnostics, /mocap/tf, /mocap/markers, /mocap/root_pose, /mocap/diagnostics]'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    procs['tracker'] = subprocess.Popen(
        node('tracker', f'description_bag:={bag}', 'partial_timeout:=1.0', 'wait_for_output_subscribers:=1',
             "wait_for_outputs:=['/joint_states', '/diagnostics', '/mocap/tf', '/mocap/markers', '/mocap/root_pose', "
             "'/mocap/diagnostics']",
             'image_reliability:=reliable', 'diagnostics_period:=0.2', 'stale_timeout:=0.5', *FAST),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    logs = {}
    try:
        player = subprocess.Popen(
            node('bag_player', f'bag:={bag}', 'ack_topic:=/mocap/tracker/ack', 'wait_for_subscribers:=1',
                 'subscriber_timeout:=60.0', 'reliable:=true', 'ack_timeout:=20.0'),
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        deadline = time.monotonic() + 120
        while player.poll() is None and time.monotonic() < deadline:
            if procs['tracker'].poll() is not None:  # fail fast, showing why the tracker stopped
                player.kill()
                raise AssertionError(procs['tracker'].communicate()[0])
            time.sleep(0.1)
        if player.poll() is None:
            player.kill()
        player.stdout, player.stderr = player.communicate()
        assert player.returncode == 0, player.stdout + player.stderr
        assert '0 ack timeouts' in player.stderr, player.stderr
        time.sleep(1.0)  # a few more diagnostics periods: cam3 is now stale
        assert procs['tracker'].poll() is None, 'tracker died'
    finally:
        for name in ('tracker', 'recorder'):
            logs[name] = stop_node(procs[name], timeout=30)
    assert procs['tracker'].returncode == 0, logs['tracker']
    assert procs['recorder'].returncode == 0, logs['recorder']
    tracker_log = logs['tracker']
    # Malformed input is logged ...
    assert "encoding 'rgb16' not supported" in tracker_log
    assert 'does not match CameraInfo' in tracker_log
    assert 'NaN' in tracker_log
    assert 'not after the previous' in tracker_log
    assert 'tracking with the others' in tracker_log

    ts = typestore()
    joint_states, diagnostics, markers, roots, frames = [], [], [], [], []
    with Reader(out) as reader:
        for conn, _, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == '/joint_states':
                joint_states.append(msg)
            elif conn.topic == '/diagnostics':
                diagnostics.append(msg)
            elif conn.topic == '/mocap/markers':
                markers.append(msg)
            elif conn.topic == '/mocap/root_pose':
                roots.append(msg)
            elif conn.topic == '/mocap/diagnostics':
                frames.append(json.loads(msg.data))
    # ... survived: every frame set was tracked, stamps in order ...
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in joint_states]
    assert stamps == [T0 + k * PERIOD for k in range(FRAMES)]
    assert len(joint_states[0].name) == len(load_model('cyclist').joint_names)
    assert len(markers) == len(roots) == FRAMES
    assert markers[0].markers[0].points and markers[0].markers[0].header.frame_id == 'world'
    q = roots[0].pose.orientation
    assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-9
    # ... and counted in the diagnostics, which also say cam3 stopped.
    last = {s.name: s for s in diagnostics[-1].status}
    pipeline = {kv.key: kv.value for kv in last['tracker: pipeline'].values}
    assert pipeline['sets_tracked'] == str(FRAMES)
    # cam3 stopped after frame 4: at least those 5 sets are partial. On a loaded machine a
    # camera's image can also come after the partial timeout; that set is then tracked
    # without it (by design) and counted too, so the count may be higher, never lower.
    assert int(pipeline['sets_partial']) >= FRAMES - 5
    assert 'cam3' in last['tracker: pipeline'].message
    cam3 = last['tracker: camera cam3']
    assert cam3.level == 1 and 'no image for' in cam3.message
    assert int({kv.key: kv.value for kv in cam3.values}['missing_in_sets']) >= FRAMES - 5
    values = {name: {kv.key: kv.value for kv in last[f'tracker: camera {name}'].values} for name in ('cam0', 'cam1', 'cam2')}
    assert values['cam0']['malformed/encoding'] == '1'
    assert values['cam1']['malformed/size_mismatch'] == '1'
    assert values['cam1']['out_of_order'] == '1'
    assert int(values['cam2']['malformed/camera_info']) >= 1
    assert last['tracker: camera cam0'].level == 1
    # The skipped images are also in the per-frame /mocap/diagnostics, each in the record of the set
    # it belonged to (decode kinds) or, arriving between sets, of the next one (out_of_order), as
    # the offline track writes them.
    by_stamp = {f['stamp_ns']: f for f in frames}
    assert sorted(by_stamp) == stamps
    assert by_stamp[T0 + 2 * PERIOD]['skipped_images']['cam0'] == {'encoding': 1}
    assert 'cam0: 1 image skipped (encoding)' in by_stamp[T0 + 2 * PERIOD]['reasons']
    assert by_stamp[T0 + 3 * PERIOD]['skipped_images']['cam1'] == {'size_mismatch': 1}
    totals: dict[str, dict[str, int]] = {}
    for f in frames:
        for cam, kinds in f['skipped_images'].items():
            for kind, n in kinds.items():
                totals.setdefault(cam, {}).setdefault(kind, 0)
                totals[cam][kind] += n
    assert totals['cam0'] == {'encoding': 1}
    assert totals['cam1'] == {'out_of_order': 1, 'size_mismatch': 1}
    assert set(totals) <= {'cam0', 'cam1', 'cam2'}  # cam2: bad_calibration while its CameraInfo had NaN
