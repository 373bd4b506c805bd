"""The tracker node publishes, for a FrameResult, exactly the bytes the offline ``track`` writes for it."""

from __future__ import annotations

import argparse
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import rclpy
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import BagWriter, typestore
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.bag.topics import (
    CONSTRAINT_RESIDUALS_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    ROOT_POSE_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)
from constrained_mocap_ros.region import Tracker
from constrained_mocap_ros.tools import track

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
FAST = {'iterations': 1, 'min_iterations': 1, 'search_samples': 2, 'workers': 0}


class Capture:
    """Stands in for an rclpy publisher: keeps what is published."""

    def __init__(self, topic: str, sink: list[tuple[str, bytes]]) -> None:
        self.topic, self.sink = topic, sink

    def publish(self, data: bytes) -> None:
        assert isinstance(data, bytes)  # serialized, as bag_player and recorder handle them
        self.sink.append((self.topic, data))


def write_bag(path: Path) -> None:
    rng = np.random.default_rng(7)
    rig = load_rig('lab4').scaled_to(80, 60)
    with BagWriter(path) as writer:
        writer.write_description(T0, model_yaml=load_model('cyclist').yaml_text, rig_yaml=rig.to_yaml())
        for k in range(3):
            for camera in rig.cameras:
                image = rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
                writer.write_camera_frame(camera, image, T0 + k * PERIOD)


def test_offline_result_bag_equals_what_the_node_publishes(tmp_path: Path, monkeypatch) -> None:
    bag = tmp_path / 'in'
    write_bag(bag)
    results = []
    process = Tracker.process

    def keep(self, images, stamp_ns):
        result = process(self, images, stamp_ns)
        results.append(result)
        return result

    monkeypatch.setattr(Tracker, 'process', keep)
    parser = argparse.ArgumentParser()
    track.add_parser(parser.add_subparsers())
    args = parser.parse_args(['track', str(bag), '--out', str(tmp_path / 'out'), '--no-progress', '--marker-every', '2',
                              *[item for key, value in FAST.items() for item in ('--set', f'{key}={value}')]])
    track.track_bag(args)
    assert len(results) == 3
    offline: list[tuple[str, bytes]] = []
    descriptions: dict[str, object] = {}
    ts = typestore()
    with Reader(tmp_path / 'out') as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in (ROBOT_DESCRIPTION_TOPIC, TF_STATIC_TOPIC):
                descriptions[conn.topic] = ts.deserialize_cdr(raw, conn.msgtype)
            elif not conn.topic.startswith(('/mocap/model', '/mocap/rig')):
                offline.append((conn.topic, bytes(raw)))

    from constrained_mocap_ros.nodes.tracker import TrackerNode

    params = ['--ros-args', '-p', f'description_bag:={bag}', '-p', 'marker_every:=2']
    for key, value in FAST.items():
        params += ['-p', f'{key}:={value}']
    context = rclpy.Context()
    rclpy.init(args=params, context=context)
    published: list[tuple[str, bytes]] = []
    try:
        monkeypatch.setattr(rclpy.node.Node, '__init__', _in_context(rclpy.node.Node.__init__, context))
        node = TrackerNode()
        try:
            for name, topic in (('pub_joints', JOINT_STATES_TOPIC), ('pub_root', ROOT_POSE_TOPIC),
                                ('pub_tf', '/mocap/tf'), ('pub_residuals', CONSTRAINT_RESIDUALS_TOPIC),
                                ('pub_frame_diag', DIAGNOSTICS_TOPIC), ('pub_markers', MARKERS_TOPIC)):
                setattr(node, name, Capture(topic, published))
            node.pub_real_tf = Capture(TF_TOPIC, published)
            for result in results:
                node._publish(result, result.stamp_ns)
                node.counters['sets_tracked'] += 1  # as the worker does after publishing
            latched: list[tuple[str, bytes]] = []
            node.pub_description = Capture(ROBOT_DESCRIPTION_TOPIC, latched)
            node.pub_tf_static = Capture('/mocap/tf_static', latched)
            node._publish_description(SimpleNamespace(model=node.model, rig=load_rig('lab4').scaled_to(80, 60)))
        finally:
            node.close()
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)

    # The latched URDF and camera transforms: what track writes (the stamp is the node's clock).
    assert latched[0] == (ROBOT_DESCRIPTION_TOPIC, bytes(ts.serialize_cdr(
        descriptions[ROBOT_DESCRIPTION_TOPIC], 'std_msgs/msg/String')))
    cameras = [ts.deserialize_cdr(raw, 'geometry_msgs/msg/TransformStamped') for _, raw in latched[1:]]
    expected = descriptions[TF_STATIC_TOPIC].transforms
    assert [(c.header.frame_id, c.child_frame_id) for c in cameras] == [
        (e.header.frame_id, e.child_frame_id) for e in expected] == [('world', f'cam{k}_optical') for k in range(4)]
    assert [c.transform for c in cameras] == [e.transform for e in expected]
    # The node publishes the segment transforms one by one on /mocap/tf (the recorder joins them
    # into the TFMessage on /tf): the same TransformStamped bytes as in the offline TFMessage.
    per_segment = [raw for topic, raw in published if topic == '/mocap/tf']
    offline_tf = [ts.deserialize_cdr(raw, 'tf2_msgs/msg/TFMessage') for topic, raw in offline if topic == TF_TOPIC]
    assert per_segment == [bytes(ts.serialize_cdr(t, t.__msgtype__)) for msg in offline_tf for t in msg.transforms]
    published = [(topic, raw) for topic, raw in published if topic != '/mocap/tf']
    assert sorted(published) == sorted(offline)
    topics = {topic for topic, _ in offline}
    assert topics == {JOINT_STATES_TOPIC, TF_TOPIC, ROOT_POSE_TOPIC, CONSTRAINT_RESIDUALS_TOPIC,
                      DIAGNOSTICS_TOPIC, MARKERS_TOPIC}
    assert sum(topic == MARKERS_TOPIC for topic, _ in offline) == 2  # frame sets 1 and 3 of 3


def _in_context(init, context):
    """``Node.__init__`` that puts every node into ``context`` (the node under test makes its own)."""

    def wrapped(self, *args, **kwargs):
        kwargs.setdefault('context', context)
        init(self, *args, **kwargs)

    return wrapped
