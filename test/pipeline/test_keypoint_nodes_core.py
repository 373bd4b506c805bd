"""The ROS-free halves of the keypoint input (tracker) and the keypoint_detector node."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.keypoints import SimulatedConfig, SimulatedDetector, load_keypoint_map
from constrained_mocap_ros.keypoints.message import keypoints_to_cdr
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.pipeline.errors import PipelineError
from constrained_mocap_ros.pipeline.keypoint_detection import FrameSetDetector, detector_source, source_keypoint_set
from constrained_mocap_ros.pipeline.keypoint_input import TopicKeypoints, keypoint_values
from constrained_mocap_ros.pipeline.node_configs import KeypointDetectorConfig, TrackerNodeConfig
from constrained_mocap_ros.sync import FrameGrouper


@pytest.fixture(scope='module')
def scene():
    model = load_model('cyclist')
    cams = list(load_rig('lab4').scaled_to(160, 120).cameras)
    kmap = load_keypoint_map(model, 'coco17')
    exact = SimulatedConfig(noise_px=0.0, dropout_rate=0.0, outlier_rate=0.0, swap_rate=0.0)
    return model, cams, SimulatedDetector(model, cams, {0: model.initial_pose}, kmap, exact)


def test_topic_keypoints_give_the_rows_of_the_messages_and_count_what_is_missing_or_refused(scene):
    model, cams, sim = scene
    kp = TopicKeypoints(model, cams, 'coco17')
    companions = {c.name: keypoints_to_cdr(sim.people(c.name, 0), 5, f'{c.name}_optical') for c in cams[:2]}
    companions[cams[2].name] = keypoints_to_cdr(np.ones((33, 3)) * 0.5, 5, 'x')  # another set's count
    rows, problems = kp.frame(companions, [cams[3].name], 5, model.initial_pose)
    assert problems == [f"/{cams[2].name}/keypoints: 33 points is not a multiple of the 17 keypoints of keypoint set "
                        "'coco17' (does the publisher use another set? see parameter keypoint_set)"]
    assert rows is not None and len(rows) == 2 * 17  # every COCO keypoint of the two usable cameras
    # The rows' lines pass through the model points they name (exact detections at this pose).
    world = model.tree.transform_points(model.initial_pose, rows.segments, rows.points)
    assert np.abs(np.cross(world, rows.lines_n) - rows.lines_m).max() < 1e-3
    empty = {cams[0].name: keypoints_to_cdr(np.zeros((0, 17, 3)), 6, 'c')}
    assert kp.frame(empty, [], 6, model.initial_pose)[0] is None
    assert dict(kp.counters) == {'keypoint_cameras_missing': 1, 'keypoint_messages_bad': 1, 'keypoint_sets_with': 1,
                                 'keypoint_messages_empty': 1, 'keypoint_sets_without': 1}
    grouper = FrameGrouper(['a'], slop_ns=0, companion_timeout_ns=10)
    values = keypoint_values('coco17', kp, grouper, problems[0], unreadable=2)
    assert values['keypoint_messages_bad'] == '3' and values['keypoint_set'] == 'coco17'
    assert keypoint_values('', kp, grouper, '') is None


def test_topic_keypoints_count_limb_and_whole_body_reinitialisations_apart(scene):
    """A limb re-fitted by the feed is a keypoint_limb_reinitialisation, not a whole-body one."""
    model, cams, sim = scene
    kp = TopicKeypoints(model, cams, 'coco17')
    kp.source.current = {cams[0].name: sim.people(cams[0].name, 0)}

    def limb_refit(result, core):
        kp.feed.counters['limb_reinitialisations'] += 1
        return 'frame 0: limb upperarm_l re-fitted'

    kp.feed.after = limb_refit
    assert kp.after(None, None) == 'frame 0: limb upperarm_l re-fitted'
    assert dict(kp.counters) == {'keypoint_limb_reinitialisations': 1}
    kp.feed.after = lambda result, core: None
    assert kp.after(None, None) is None and dict(kp.counters) == {'keypoint_limb_reinitialisations': 1}


def test_topic_keypoints_read_the_labels_from_the_tracked_model_also_without_reinitialisation(scene):
    from types import SimpleNamespace

    model, cams, sim = scene
    kp = TopicKeypoints(model, cams, 'coco17', reinit_frames=0)
    companions = {c.name: keypoints_to_cdr(sim.people(c.name, 0), 5, f'{c.name}_optical') for c in cams}
    kp.frame(companions, [], 5, model.initial_pose)
    assert kp.feed.counters['labels_from_model'] == 0  # the first set: by the cameras' consensus
    kp.after(SimpleNamespace(lost=False), None)
    kp.frame(companions, [], 6, model.initial_pose)
    assert kp.feed.counters['labels_from_model'] == 1  # after a tracked set: read from the model
    kp.after(SimpleNamespace(lost=True), None)
    kp.frame(companions, [], 7, model.initial_pose)
    assert kp.feed.counters['labels_from_model'] == 1  # after a lost one: the consensus again


def test_unknown_set_or_unmapped_model_is_an_error_naming_the_parameter(scene):
    model, cams, _ = scene
    with pytest.raises(PipelineError, match="parameter keypoint_set 'coco18'"):
        TopicKeypoints(model, cams, 'coco18')
    with pytest.raises(PipelineError, match="keypoint_set 'coco18' is not a keypoint set"):
        TrackerNodeConfig(keypoint_set='coco18')


def test_detector_runs_every_kth_set_and_counts_unusable_images(scene):
    model, cams, sim = scene
    det = FrameSetDetector(sim, every_k=3)
    due = [det.due() for _ in range(7)]
    assert due == [(0, True), (1, False), (2, False), (3, True), (4, False), (5, False), (6, True)]
    people, problems = det.detect(0, 0, {cams[0].name: np.zeros((120, 160, 3), np.uint8), cams[1].name: None})
    assert problems == []
    assert people[cams[0].name].shape == (1, 17, 3)  # the source's set (COCO-17 here)
    assert people[cams[1].name].shape == (0, 17, 3)  # unusable image: nobody
    values = det.values()
    assert values['sets_skipped'] == '4' and values['images_detected'] == '1' and values['every_k'] == '3'

    class Broken:
        keypoint_set = sim.keypoint_set

        def people(self, *args):
            raise RuntimeError('interpreter failed')

    people, problems = FrameSetDetector(Broken()).detect(4, 0, {'c': np.zeros((2, 2, 3), np.uint8)})
    assert problems == ["c: detection failed on frame set 4: RuntimeError('interpreter failed')"]
    assert people["c"].shape == (0, 17, 3)
    with pytest.raises(PipelineError, match='every_k must be >= 1'):
        FrameSetDetector(sim, every_k=0)


def test_detector_source_and_config_name_what_is_wrong(tmp_path):
    assert source_keypoint_set('blazepose', ['c']) == 'blazepose33'
    assert source_keypoint_set('simulated', ['c'], keypoint_set='coco17') == 'coco17'
    with pytest.raises(PipelineError, match="source 'nope' is not \"simulated\", a detector"):
        detector_source('nope', ['c'])
    with pytest.raises(PipelineError, match='parameter cameras is empty'):
        KeypointDetectorConfig()
    with pytest.raises(PipelineError, match='source simulated needs description_bag'):
        KeypointDetectorConfig(cameras=('c',), source='simulated')


def test_run_gives_detector_and_tracker_the_keypoint_parameters(tmp_path):
    from constrained_mocap_ros.tools.run import RunError, keypoint_detector_parameters, tracker_parameters

    args = argparse.Namespace(bag=None, source=['cam0=0', 'cam1=1'], keypoints='blazepose', keypoint_every=5, set=[],
                              record=None, record_topics=['/joint_states'], model=None, rig=None, use_sim_time=False)
    det = keypoint_detector_parameters(args, [])
    assert "cameras:=['cam0', 'cam1']" in det and 'source:=blazepose' in det and 'every_k:=5' in det and 'mode:=live' in det
    tracker = tracker_parameters(args)
    assert 'keypoint_set:=blazepose33' in tracker and 'keypoint_weight:=0.3' in tracker
    args.set = ['keypoint_weight=0.1']
    assert 'keypoint_weight:=0.3' not in tracker_parameters(args)
    args.keypoint_every = 0
    with pytest.raises(RunError, match='--keypoint-every must be >= 1'):
        keypoint_detector_parameters(args, [])
    args.keypoints = 'simulated'
    with pytest.raises(RunError, match='--keypoints simulated .* needs --bag'):
        keypoint_detector_parameters(args, [])


def test_ready_waits_for_every_keypoint_topic_to_have_a_publisher():
    # The tracker's ready (which starts a flow-controlled replay) waits until each camera's
    # keypoint subscription has matched a publisher, at most keypoint_timeout; then it is sent
    # anyway, naming the topics without one.
    from constrained_mocap_ros.pipeline.keypoint_input import KeypointPublishersWait

    class Sub:
        publishers = 0

        def get_publisher_count(self) -> int:
            return self.publishers

    now = [100.0]
    wait = KeypointPublishersWait(2.0, clock=lambda: now[0])
    assert not wait.pending()  # no keypoint input: nothing to wait for
    a, b = Sub(), Sub()
    assert wait.add('/cam0/keypoints', a) is a
    wait.add('/cam1/keypoints', b)
    assert wait.pending() and wait.without_publisher() == ['/cam0/keypoints', '/cam1/keypoints']
    a.publishers = 1
    now[0] += 1.0
    assert wait.pending() and wait.without_publisher() == ['/cam1/keypoints']
    b.publishers = 1
    assert not wait.pending() and wait.without_publisher() == []
    # A topic nobody publishes holds ready for timeout_s only.
    c = Sub()
    late = KeypointPublishersWait(2.0, clock=lambda: now[0])
    late.add('/cam2/keypoints', c)
    now[0] += 1.9
    assert late.pending()
    now[0] += 0.2
    assert not late.pending() and late.without_publisher() == ['/cam2/keypoints']
