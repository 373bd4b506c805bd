"""resolve_tracking_inputs: model, rig, cameras and initial pose, as track and the tracker node take them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import (
    GROUND_TRUTH_JOINT_STATES_TOPIC,
    GROUND_TRUTH_TF_TOPIC,
    BagWriter,
    joint_state_to_msg,
    tf_message_from_transforms,
)
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.pipeline import DescriptionInputs, PipelineError, resolve_tracking_inputs
from constrained_mocap_ros.region import write_initial_pose

T0 = 1_000_000_000


@pytest.fixture(scope='module')
def model():
    return load_model('cyclist')


def truth_pose(model):
    pose = model.initial_pose or model.tree.zero_pose()
    theta = np.array(pose.theta, dtype=np.float64)
    theta[0] += 0.1  # differs from the model's initial pose
    return type(pose)(np.array(pose.model2world), theta)


def write_bag(path: Path, model, *, rig: bool = True, truth: bool = True) -> Path:
    lab4 = load_rig('lab4')
    pose = truth_pose(model)
    frames = model.tree.segment_frames(pose)
    with BagWriter(path) as writer:
        writer.write_description(T0, model_yaml=model.yaml_text, rig_yaml=lab4.to_yaml() if rig else None)
        if truth:
            for stamp in (T0 + 20, T0 + 10):  # the earliest stamp is the initial pose, not the first written
                writer.write(GROUND_TRUTH_JOINT_STATES_TOPIC, joint_state_to_msg(model.joint_names, pose.theta, stamp), stamp)
                writer.write(GROUND_TRUTH_TF_TOPIC, tf_message_from_transforms(
                    {name: frames[i] for i, name in enumerate(model.tree.segment_names)}, parent='world',
                    stamp_ns=stamp), stamp)
    return path


def test_the_bag_gives_model_rig_and_the_first_ground_truth_pose(tmp_path: Path, model) -> None:
    inputs = resolve_tracking_inputs(bag=write_bag(tmp_path / 'bag', model))
    assert inputs.model.name == 'cyclist' and inputs.rig.name == 'lab4'
    assert [c.name for c in inputs.cameras] == list(load_rig('lab4').names)
    assert inputs.initial_pose_source.startswith('first ground-truth frame')
    np.testing.assert_allclose(inputs.initial_pose.theta, truth_pose(model).theta, atol=1e-12)
    no_truth = resolve_tracking_inputs(bag=tmp_path / 'bag', truth_init=False)
    assert no_truth.initial_pose_source == 'model initial_pose'
    assert no_truth.initial_pose is no_truth.model.initial_pose


def test_an_initial_pose_file_wins_and_cameras_keep_the_given_order(tmp_path: Path, model) -> None:
    bag = write_bag(tmp_path / 'bag', model)
    pose_file = tmp_path / 'start.yaml'
    start = model.tree.zero_pose()
    write_initial_pose(pose_file, model, start)
    inputs = resolve_tracking_inputs(model='cyclist', rig='lab4', bag=bag, cameras=['cam2', 'cam0'],
                                     initial_pose_file=pose_file)
    assert [c.name for c in inputs.cameras] == ['cam2', 'cam0']
    assert inputs.initial_pose_source == f'initial-pose file {pose_file}'
    np.testing.assert_allclose(inputs.initial_pose.theta, start.theta, atol=1e-9)
    # Loaded objects (the node's, from /mocap/model and /mocap/rig) are taken as they are.
    again = resolve_tracking_inputs(model=inputs.model, rig=inputs.rig)
    assert again.model is inputs.model and again.initial_pose_source == 'model initial_pose'


def test_what_is_missing_is_named(tmp_path: Path, model) -> None:
    with pytest.raises(PipelineError, match=r'no rig stored on /mocap/rig; give a rig'):
        resolve_tracking_inputs(bag=write_bag(tmp_path / 'no_rig', model, rig=False))
    with pytest.raises(PipelineError, match='no model given and no bag'):
        resolve_tracking_inputs(rig='lab4')
    with pytest.raises(PipelineError, match=r"cameras \['cam9'\] not in the rig"):
        resolve_tracking_inputs(model=model, rig='lab4', cameras=['cam0', 'cam9'])


def test_a_node_waiting_for_its_descriptions_names_what_is_missing_and_why_one_was_refused(model) -> None:
    # The tracker node without model and rig parameters: what it logs and reports on /diagnostics.
    waiting = DescriptionInputs(None, None, {'model': '/mocap/model', 'rig': '/mocap/rig'})
    assert not waiting.complete and not waiting.failed
    assert waiting.waiting_text() == 'waiting for /mocap/model and /mocap/rig'
    assert waiting.summary() == {'model': 'waiting (/mocap/model)', 'rig': 'waiting (/mocap/rig)'}

    assert not waiting.receive('rig', 'cameras: [unclosed', '/mocap/rig')
    assert waiting.failed
    assert waiting.errors['rig'].startswith('rig on /mocap/rig rejected: ')
    assert waiting.waiting_text().startswith('waiting for /mocap/model and /mocap/rig; rig on /mocap/rig rejected: ')
    assert waiting.summary()['rig'] == waiting.errors['rig']

    assert waiting.is_new('model', model.yaml_text)
    assert not waiting.is_new('model', model.yaml_text)  # a looping player's repeat
    assert waiting.receive('model', model.yaml_text, '/mocap/model')
    lab4 = load_rig('lab4')
    assert waiting.receive('rig', lab4.to_yaml(), '/mocap/rig')
    assert waiting.complete and not waiting.failed  # the valid rig clears the refusal
    assert waiting.waiting_text() == 'model and rig received'
    assert waiting.summary() == {'model': f'{model.name} (/mocap/model)', 'rig': f'{lab4.name} (/mocap/rig)'}
