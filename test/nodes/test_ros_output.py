"""``run --bag --record`` in ``tf_mode: root``: the recorded bag replays in RViz with robot_state_publisher.

The recording carries bag times equal to the header stamps, the latched URDF and camera
transforms, the markers and the model; TF lookups at the image stamps succeed (tf_buffer.TfBuffer
stands in for tf2, robot_state_publisher is emulated from the recorded URDF).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tf_buffer import TfBuffer, parents_by_frame, robot_state_transforms, urdf_joints, urdf_links

from constrained_mocap_ros.bag import BagReader, joint_state_from_msg, tf_message_to_transforms
from constrained_mocap_ros.bag.poses import read_pose_track
from constrained_mocap_ros.bag.topics import (
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    MODEL_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    ROOT_POSE_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)
from constrained_mocap_ros.msgconv import sec_nsec_to_ns
from constrained_mocap_ros.pipeline import load_model_for_bag

FRAMES = 4


def _stamp(msg) -> int:
    return sec_nsec_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)


def test_recorded_root_mode_bag_replays_in_step_with_one_parent_per_frame(tmp_path: Path, run_python):
    bag = tmp_path / 'synth'
    run_python(['-m', 'constrained_mocap_ros', 'synth', '--frames', str(FRAMES), '--resolution', '160x120',
                '--out', str(bag), '--json'], timeout=120)
    out = tmp_path / 'recorded'
    # --set KEY=VALUE as on track (iterations=3 used to end in an rcl traceback and an empty bag).
    done = run_python(['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(out),
                       '--set', 'iterations=2', '--set', 'workers=0', '--set', 'tf_mode=root', '--set', 'slop=0',
                       '--timeout', '150'], timeout=200)
    summary = json.loads(done.stdout)
    assert summary['statuses'] == {'bag_player': 0, 'tracker': 0, 'recorder': 0}
    assert f'{FRAMES}/{FRAMES}' in done.stderr  # the progress bar reached the end
    recorded = summary['recorded']
    assert recorded[JOINT_STATES_TOPIC] == recorded[TF_TOPIC] == FRAMES
    assert recorded[TF_STATIC_TOPIC] == recorded[ROBOT_DESCRIPTION_TOPIC] == recorded[MODEL_TOPIC] == 1
    assert recorded[MARKERS_TOPIC] == FRAMES  # marker_every 1

    with BagReader(bag) as reader:
        model = load_model_for_bag(reader, None)
        rig = reader.rig()
        start, end = reader.start_ns, reader.end_ns
        image_stamps = sorted({_stamp(item.msg) for item in reader.messages([f'/{n}/image_raw' for n in rig.names])})
    buffer = TfBuffer()
    urdf, states, log_times = None, [], []
    with BagReader(out) as reader:
        for item in reader.messages():
            log_times.append(item.stamp_ns)
            if item.topic in (JOINT_STATES_TOPIC, ROOT_POSE_TOPIC):
                assert item.stamp_ns == _stamp(item.msg), item.topic
            if item.topic == MARKERS_TOPIC:
                assert item.stamp_ns == _stamp(item.msg.markers[0]), item.topic
            if item.topic == JOINT_STATES_TOPIC:
                states.append(joint_state_from_msg(item.msg))
            elif item.topic in (TF_TOPIC, TF_STATIC_TOPIC):
                transforms = tf_message_to_transforms(item.msg)
                if item.topic == TF_TOPIC:
                    assert [t.child for t in transforms] == [model.tree.segment_names[0]]
                    assert all(t.stamp_ns == item.stamp_ns for t in transforms)
                buffer.add_all(transforms, static=item.topic == TF_STATIC_TOPIC)
            elif item.topic == ROBOT_DESCRIPTION_TOPIC:
                urdf = item.msg.data
    # Every bag time is a stamp of the image bag's time line: played next to it, they stay in step.
    assert start <= min(log_times) and max(log_times) <= end, (start, min(log_times), max(log_times), end)

    # robot_state_publisher on the recorded URDF and /joint_states: one tree, one parent per frame.
    joints = urdf_joints(urdf)
    edges = buffer.edges | {(j.parent, j.child) for j in joints}
    parents = parents_by_frame(edges)
    assert set(parents) == set(urdf_links(urdf)) | {c.frame_id for c in rig.cameras}
    assert all(len(p) == 1 for p in parents.values())
    for state in states:
        moving, fixed = robot_state_transforms(joints, dict(zip(state.names, state.position)))
        for (parent, child), pose in moving.items():
            buffer.add(parent, child, pose, state.stamp_ns, static=False)
        for (parent, child), pose in fixed.items():
            buffer.add(parent, child, pose, 0, static=True)
    poses = read_pose_track(out, model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    assert sorted(poses) == image_stamps
    for stamp in image_stamps:
        frames = model.tree.segment_frames(poses[stamp])
        for camera in rig.cameras:
            for i, name in enumerate(model.tree.segment_names):
                expected = np.linalg.inv(camera.camera2world) @ frames[i]
                np.testing.assert_allclose(buffer.lookup(camera.frame_id, name, stamp), expected, atol=1e-6)


def test_a_bad_set_item_fails_before_any_node_starts(tmp_path: Path, run_python):
    bag = tmp_path / 'synth'
    run_python(['-m', 'constrained_mocap_ros', 'synth', '--frames', '1', '--resolution', '80x60',
                '--out', str(bag), '--json'], timeout=120)
    for item, text in (('iteration=3', "unknown parameter 'iteration'"),
                       ('iterations=three', 'parameter iterations takes integer values'),
                       ('tf_mode=both', "tracker parameter tf_mode = 'both': expected one of")):
        done = run_python(['-m', 'constrained_mocap_ros', 'run', '--bag', str(bag), '--record', str(tmp_path / 'o'),
                           '--set', item], timeout=60, check=False)
        assert done.returncode != 0
        assert text in done.stderr, done.stderr
        assert '[run] started' not in done.stderr and 'Traceback' not in done.stderr
        assert not (tmp_path / 'o').exists()
