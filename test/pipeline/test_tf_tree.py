"""RViz-correct TF from a result bag: every frame has one parent in both ``tf_mode`` recipes, and
TF lookups at the image stamps succeed (tf_buffer.TfBuffer stands in for tf2)."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from tf_buffer import TfBuffer, parents_by_frame, robot_state_transforms, urdf_joints, urdf_links

from constrained_mocap_ros.bag import BagReader, joint_state_from_msg, tf_message_to_transforms
from constrained_mocap_ros.bag.topics import (
    JOINT_STATES_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    ROOT_POSE_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)
from constrained_mocap_ros.bag.poses import read_pose_track
from constrained_mocap_ros.model.urdf import urdf_text
from constrained_mocap_ros.pipeline import load_model_for_bag
from constrained_mocap_ros.tools import track

FRAMES = 4


def _track(bag: Path, out: Path, *sets: str) -> Path:
    parser = argparse.ArgumentParser()
    track.add_parser(parser.add_subparsers())
    # One process (workers=0): the TF layout does not depend on where the cameras are processed,
    # and each camera worker costs a process start.
    items = [a for s in ('iterations=2', 'workers=0', *sets) for a in ('--set', s)]
    track.track_bag(parser.parse_args(['track', str(bag), '--out', str(out), '--no-progress', *items]))
    return out


@pytest.fixture(scope='module')
def bags(tmp_path_factory) -> dict[str, Path]:
    from constrained_mocap_ros.synth.scene import synthesize

    folder = tmp_path_factory.mktemp('tf_tree')
    synth = synthesize('cyclist', None, FRAMES, (160, 120), folder / 'synth').path
    return {'synth': Path(synth), 'segments': _track(synth, folder / 'segments'),
            'root': _track(synth, folder / 'root', 'tf_mode=root'),
            'off': _track(synth, folder / 'off', 'publish_tf=false', 'publish_description=false')}


@pytest.fixture(scope='module')
def model_and_rig(bags):
    with BagReader(bags['synth']) as bag:
        return load_model_for_bag(bag, None), bag.rig()


def _read(path: Path) -> dict:
    out = {'tf': [], 'static': [], 'joints': [], 'root_pose': {}, 'urdf': None, 'log_equals_stamp': True}
    with BagReader(path) as bag:
        for item in bag.messages():
            if item.topic == TF_TOPIC:
                out['tf'] += tf_message_to_transforms(item.msg)
                out['log_equals_stamp'] &= all(t.stamp_ns == item.stamp_ns for t in tf_message_to_transforms(item.msg))
            elif item.topic == TF_STATIC_TOPIC:
                out['static'] += tf_message_to_transforms(item.msg)
            elif item.topic == JOINT_STATES_TOPIC:
                out['joints'].append(joint_state_from_msg(item.msg, topic=item.topic))
            elif item.topic == ROBOT_DESCRIPTION_TOPIC:
                out['urdf'] = item.msg.data
        out['topics'] = set(bag.topics)
    return out


def _image_stamps(synth: Path) -> list[int]:
    with BagReader(synth) as bag:
        cameras = bag.camera_names()
        return sorted({item.msg.header.stamp.sec * 10**9 + item.msg.header.stamp.nanosec
                       for item in bag.messages([f'/{c}/image_raw' for c in cameras])})


def _buffer(data: dict, *, robot_state_publisher: bool) -> TfBuffer:
    """What a tf2 listener holds while the bag plays (and robot_state_publisher runs on its /joint_states)."""
    buffer = TfBuffer()
    buffer.add_all(data['tf'], static=False)
    buffer.add_all(data['static'], static=True)
    if robot_state_publisher:
        joints = urdf_joints(data['urdf'])
        for state in data['joints']:
            moving, fixed = robot_state_transforms(joints, dict(zip(state.names, state.position)))
            for (parent, child), pose in moving.items():
                buffer.add(parent, child, pose, state.stamp_ns, static=False)
            for (parent, child), pose in fixed.items():
                buffer.add(parent, child, pose, 0, static=True)
    return buffer


def test_both_tf_modes_give_every_frame_exactly_one_parent(bags, model_and_rig):
    model, rig = model_and_rig
    cameras = {camera.frame_id for camera in rig.cameras}
    segments, root = _read(bags['segments']), _read(bags['root'])
    urdf = root['urdf']
    assert urdf == segments['urdf'] == urdf_text(model)
    urdf_edges = [(j.parent, j.child) for j in urdf_joints(urdf)]
    links = set(urdf_links(urdf))

    # segments: the bag's /tf and /tf_static alone (no robot_state_publisher).
    flat = parents_by_frame({(t.parent, t.child) for t in segments['tf'] + segments['static']})
    assert set(flat) == set(model.tree.segment_names) | cameras
    assert all(p == {'world'} for p in flat.values()), flat

    # root: world -> root segment from the bag, every other link from robot_state_publisher.
    rooted = parents_by_frame({(t.parent, t.child) for t in root['tf'] + root['static']} | set(urdf_edges))
    assert {t.child for t in root['tf']} == {model.tree.segment_names[0]}
    assert set(rooted) == links | cameras
    assert all(len(p) == 1 for p in rooted.values()), {f: p for f, p in rooted.items() if len(p) != 1}
    assert set().union(*rooted.values()) - set(rooted) == {'world'}  # one tree, rooted at world

    # The broken recipe (flat /tf and robot_state_publisher) gives every non-root segment two parents.
    both = parents_by_frame({(t.parent, t.child) for t in segments['tf']} | set(urdf_edges))
    assert {f for f, p in both.items() if len(p) > 1} == set(model.tree.segment_names[1:])


def test_tf_lookups_at_the_image_stamps_succeed_and_agree_between_the_modes(bags, model_and_rig):
    model, rig = model_and_rig
    segments, root = _read(bags['segments']), _read(bags['root'])
    assert segments['log_equals_stamp'] and root['log_equals_stamp']
    flat = _buffer(segments, robot_state_publisher=False)
    rooted = _buffer(root, robot_state_publisher=True)
    stamps = _image_stamps(bags['synth'])
    assert len(stamps) == FRAMES
    # world -> root and /joint_states are the whole pose (what eval and export read).
    poses = read_pose_track(bags['root'], model, joint_topic=JOINT_STATES_TOPIC, tf_topic=TF_TOPIC)
    assert sorted(poses) == stamps
    for stamp in stamps:
        # The frames the tracker's core computes (POE kinematics) for the recorded pose ...
        frames = model.tree.segment_frames(poses[stamp])
        for i, name in enumerate(model.tree.segment_names):
            # ... are what both recipes' TF gives (the URDF chain through its helper links in root mode).
            np.testing.assert_allclose(flat.lookup('world', name, stamp), frames[i], atol=1e-9)
            np.testing.assert_allclose(rooted.lookup('world', name, stamp), frames[i], atol=1e-6)
        for camera in rig.cameras:
            pelvis2camera = rooted.lookup(camera.frame_id, 'pelvis', stamp)
            np.testing.assert_allclose(pelvis2camera, np.linalg.inv(camera.camera2world) @ frames[0], atol=1e-6)


def test_publish_tf_false_leaves_out_tf_and_the_descriptions(bags):
    off = _read(bags['off'])
    assert TF_TOPIC not in off['topics'] and TF_STATIC_TOPIC not in off['topics']
    assert ROBOT_DESCRIPTION_TOPIC not in off['topics']
    assert len(off['joints']) == FRAMES and ROOT_POSE_TOPIC in off['topics']
