"""``--set KEY=VALUE`` means the same on ``track`` and ``run``; run records what a viewer needs."""
from __future__ import annotations

import argparse

import pytest

from constrained_mocap_ros.bag.topics import MARKERS_TOPIC, MODEL_TOPIC, ROBOT_DESCRIPTION_TOPIC, TRACKER_TF_STATIC_TOPIC
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.pipeline import PipelineError
from constrained_mocap_ros.pipeline.launch_arguments import launch_parameters
from constrained_mocap_ros.pipeline.parameters import parse_overrides
from constrained_mocap_ros.tools import run as run_tool
from constrained_mocap_ros.tools import track


def _run_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    run_tool.add_parser(parser.add_subparsers())
    return parser.parse_args(['run', '--source', 'cam0=0', *argv])


def test_key_value_and_ros_syntax_mean_the_same():
    assert parse_overrides(['iterations=3', 'slop:=0.01', 'cameras=[cam0, cam1]']) == {
        'iterations': 3, 'slop': 0.01, 'cameras': ['cam0', 'cam1']}
    with pytest.raises(PipelineError, match="--set 'iterations': expected KEY=VALUE"):
        parse_overrides(['iterations'])
    with pytest.raises(PipelineError, match="unknown parameter 'iteration'"):
        parse_overrides(['iteration=3'], known=['iterations'])


def test_run_passes_set_items_to_the_tracker_in_their_ros_types():
    params = run_tool.tracker_parameters(_run_args(
        '--set', 'iterations=3', '--set', 'slop=0', '--set', 'tf_mode:=root', '--set', 'model=1',
        '--set', 'use_constraints=false'))
    # Last and winning: ROS refuses `slop:=0` for a double and reads `model:=1` as an integer.
    assert params[-5:] == ['iterations:=3', 'slop:=0.0', 'tf_mode:=root', "model:='1'", 'use_constraints:=false']
    assert run_tool.tracker_slop_s([], ['slop=0.02']) == 0.02
    assert run_tool.tracker_slop_s([], ['slop:=0.03']) == 0.03


@pytest.mark.parametrize(('item', 'text'), [
    ('iteration=3', "unknown parameter 'iteration'"),
    ('iterations=2.5', 'parameter iterations takes integer values'),
    ('tf_mode=both', "tf_mode = 'both': expected one of"),
    ('epsilon=-1', 'epsilon'),
])
def test_run_refuses_a_bad_set_item_before_starting_anything(item, text):
    with pytest.raises(MocapError, match=text):
        run_tool.tracker_parameters(_run_args('--set', item))


def test_track_takes_the_core_and_the_output_parameters_of_the_node():
    core, node = track.track_overrides(['iterations=3', 'tf_mode=root', 'slop=0', 'publish_tf=false'])
    assert core == {'iterations': 3}
    assert node == {'tf_mode': 'root', 'slop': 0.0, 'publish_tf': False}
    with pytest.raises(PipelineError, match='--set mode: a tracker node parameter that the offline track does not use'):
        track.track_overrides(['mode=live'])
    with pytest.raises(PipelineError, match='--set itrations: unknown parameter'):
        track.track_overrides(['itrations=3'])
    with pytest.raises(MocapError, match="tf_mode = 'flat'"):
        track.track_overrides(['tf_mode=flat'])


def test_run_and_the_launch_file_record_the_markers_model_and_descriptions():
    for topic in (MARKERS_TOPIC, MODEL_TOPIC, ROBOT_DESCRIPTION_TOPIC, TRACKER_TF_STATIC_TOPIC):
        assert topic in run_tool.DEFAULT_RECORD_TOPICS
    # The launch file builds its nodes' parameters with pipeline.launch_arguments (test/package/test_launch.py
    # runs it on stand-ins): a recording launch records the same topics and waits for the same outputs as run.
    params = launch_parameters({'bag': '/data/bag', 'record': '/data/out'})
    assert tuple(params['recorder']['topics']) == run_tool.DEFAULT_RECORD_TOPICS
    assert tuple(params['tracker']['wait_for_outputs']) == run_tool.TRACKER_OUTPUTS
    assert params['tracker']['wait_for_output_subscribers'] == 1
