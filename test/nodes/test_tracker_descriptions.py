"""tracker over DDS without model/rig parameters: it waits for the latched /mocap/model and /mocap/rig.

A probe node in this process plays camera, publishes the descriptions and listens to the
tracker's acks, /diagnostics and /joint_states; the tracker runs as its own process.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header, String

from constrained_mocap_ros.bag import BagWriter, camera_info_to_msg, image_to_msg, typestore
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.nodes.bag_player import ACK_QOS
from constrained_mocap_ros.nodes.tracker import DESCRIPTION_QOS

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
CAMERAS = ('cam0', 'cam1')
ACK = '/mocap/tracker/ack'
# Fast core settings: the test is about the node plumbing, not accuracy.
# A fast core in one process (workers:=0: no camera worker to start; the worker path is covered
# by test_pipeline's replay and test_tracker_in_process, both against the offline track).
FAST = ['iterations:=1', 'min_iterations:=1', 'pyramid_levels:=1', 'search_samples:=2', 'workers:=0']
TIMEOUT_S = 60.0


def node_cmd(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


class Log:
    """Collects a process's merged output in a thread (a full pipe must not block it)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    @property
    def text(self) -> str:
        return ''.join(self.lines)

    def stop(self, timeout: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._thread.join(timeout=5.0)
        return code


def start(cmd: list[str], env: dict[str, str]) -> Log:
    return Log(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))


class Probe:
    """Camera publisher + listener of the tracker's outputs, in a private rclpy context."""

    def __init__(self, tracker: Log, rig) -> None:
        self.tracker = tracker
        self.rig = rig
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('description_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        reliable = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        self.images = {c: self.node.create_publisher(Image, f'/{c}/image_raw', reliable) for c in CAMERAS}
        self.infos = {c: self.node.create_publisher(CameraInfo, f'/{c}/camera_info', reliable) for c in CAMERAS}
        self.model_pub = self.node.create_publisher(String, '/mocap/model', DESCRIPTION_QOS)
        self.rig_pub = self.node.create_publisher(String, '/mocap/rig', DESCRIPTION_QOS)
        self.acks: list[tuple[str, int]] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.joint_stamps: list[int] = []
        self.node.create_subscription(Header, ACK, self._on_ack, ACK_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.node.create_subscription(JointState, '/joint_states', self._on_joints, 20)
        self.ts = typestore()
        self.rng = np.random.default_rng(17)

    def _on_ack(self, msg: Header) -> None:
        self.acks.append((msg.frame_id, msg.stamp.sec * 10**9 + msg.stamp.nanosec))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.diagnostics += [s for s in msg.status if s.name == 'tracker: pipeline']

    def _on_joints(self, msg: JointState) -> None:
        self.joint_stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)

    def spin_until(self, predicate: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while not predicate():
            assert self.tracker.proc.poll() is None, f'tracker exited while {what}:\n{self.tracker.text}'
            assert time.monotonic() < deadline, f'never {what}:\n{self.tracker.text}'
            self.executor.spin_once(timeout_sec=0.05)

    def last_diag(self, predicate: Callable[[DiagnosticStatus], bool]) -> Callable[[], bool]:
        return lambda: bool(self.diagnostics) and predicate(self.diagnostics[-1])

    def publish_frame(self, k: int) -> int:
        stamp = T0 + k * PERIOD
        for cam in CAMERAS:
            camera = self.rig.camera(cam)
            image = self.rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
            self.infos[cam].publish(bytes(self.ts.serialize_cdr(camera_info_to_msg(camera, stamp), 'sensor_msgs/msg/CameraInfo')))
            self.images[cam].publish(bytes(self.ts.serialize_cdr(image_to_msg(image, stamp, f'{cam}_optical'), 'sensor_msgs/msg/Image')))
        return stamp

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_tracker_waits_for_descriptions_survives_a_bad_one_and_then_tracks(ros_env: dict[str, str]):
    model = load_model('cyclist')
    rig = load_rig('lab4').scaled_to(80, 60)
    tracker = start(node_cmd(
        'tracker', f"cameras:=[{', '.join(CAMERAS)}]", 'partial_timeout:=0.0', 'image_reliability:=reliable',
        # No image comes while the two later sets are tracked: a loaded machine (or a first solve that
        # loads the numba kernels) would make the cameras stale, which this test does not look at.
        'diagnostics_period:=0.1', 'stale_timeout:=60.0', *FAST), ros_env)
    probe = Probe(tracker, rig)
    try:
        # Camera names are a parameter: the tracker subscribes to the images at once ...
        probe.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in probe.images.values())
                         and probe.model_pub.get_subscription_count() >= 1 and probe.rig_pub.get_subscription_count() >= 1,
                         'subscribed to the images and descriptions')
        # ... but has nothing to track with: every frame set is dropped, acknowledged and counted.
        early = [probe.publish_frame(k) for k in range(3)]
        probe.spin_until(lambda: [s for w, s in probe.acks if w == 'dropped'] == early, 'acknowledged the early sets')
        waiting = probe.last_diag(lambda d: values(d)['sets_dropped_waiting'] == '3')
        probe.spin_until(waiting, 'reported 3 sets dropped while waiting')
        status = probe.diagnostics[-1]
        assert status.level == DiagnosticStatus.WARN
        assert 'waiting for /mocap/model and /mocap/rig' in status.message
        assert values(status)['sets_tracked'] == '0'
        assert ('ready', 0) not in probe.acks

        # A model the loader rejects: reported with the topic and the loader's message; the node runs on.
        probe.model_pub.publish(String(data='segments: [torso'))
        rejected = probe.last_diag(lambda d: d.level == DiagnosticStatus.ERROR)
        probe.spin_until(rejected, 'reported the bad model')
        status = probe.diagnostics[-1]
        assert 'model on /mocap/model rejected' in status.message and 'not valid YAML' in status.message
        assert 'not valid YAML' in values(status)['model']
        # A valid rig alone is not enough.
        probe.rig_pub.publish(String(data=rig.to_yaml()))
        probe.spin_until(probe.last_diag(lambda d: 'waiting for /mocap/model;' in d.message
                                         and values(d)['rig'].startswith(f'{rig.name} (/mocap/rig)')),
                         'took the rig and still waited for the model')
        assert ('ready', 0) not in probe.acks

        # The valid model: the core is built, 'ready' is sent and frame sets are tracked.
        probe.model_pub.publish(String(data=model.yaml_text))
        probe.spin_until(lambda: ('ready', 0) in probe.acks, 'sent ready')
        later = [probe.publish_frame(k) for k in range(10, 12)]
        probe.spin_until(lambda: [s for w, s in probe.acks if w == 'done'] == later, 'tracked the later sets')
        probe.spin_until(lambda: probe.joint_stamps == later, 'published the joint states')
        probe.spin_until(probe.last_diag(lambda d: values(d)['sets_tracked'] == '2'), 'counted the tracked sets')
        status = probe.diagnostics[-1]
        assert status.level != DiagnosticStatus.ERROR and 'waiting' not in status.message
        assert values(status)['sets_dropped_waiting'] == '3'
        assert values(status)['model'] == 'cyclist (/mocap/model)'
    finally:
        probe.close()
        code = tracker.stop()
    log = tracker.text
    assert code == 0, log
    assert 'dropped: waiting for /mocap/model and /mocap/rig' in log
    assert 'model on /mocap/model rejected: /mocap/model: not valid YAML' in log
    assert "tracking model 'cyclist' (/mocap/model)" in log


def test_a_tracker_started_after_the_player_published_gets_the_latched_descriptions(tmp_path: Path,
                                                                                    ros_env: dict[str, str]):
    rig = load_rig('lab4').scaled_to(80, 60)
    bag = tmp_path / 'descriptions'
    with BagWriter(bag) as writer:
        writer.write_description(T0, model_yaml=load_model('cyclist').yaml_text, rig_yaml=rig.to_yaml())
    # The player publishes both descriptions at once and then idles (it keeps its publishers).
    player = start(node_cmd('bag_player', f'bag:={bag}', 'exit_when_done:=false'), ros_env)
    tracker = None
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while 'played 2 messages' not in player.text:
            assert player.proc.poll() is None and time.monotonic() < deadline, player.text
            time.sleep(0.05)
        # Only now the tracker (no model/rig parameters, every rig camera) joins.
        tracker = start(node_cmd('tracker', 'diagnostics_period:=0.1', *FAST), ros_env)
        probe = Probe(tracker, rig)
        try:
            probe.spin_until(lambda: ('ready', 0) in probe.acks, 'built the core from the latched descriptions')
            # A status published before the core was built ('waiting') may arrive after the ack
            # (DDS orders each topic, not the two): the tracker's statuses must come to name the rig.
            probe.spin_until(probe.last_diag(lambda d: values(d)['rig'] == f'{rig.name} (/mocap/rig)'),
                             'reported the rig from /mocap/rig in /diagnostics')
        finally:
            probe.close()
    finally:
        codes = {'player': player.stop()}
        if tracker is not None:
            codes['tracker'] = tracker.stop()
    assert codes == {'player': 0, 'tracker': 0}, player.text + (tracker.text if tracker else '')
    assert f"with cameras {list(rig.names)}" in tracker.text, tracker.text


def test_a_waiting_tracker_and_a_flow_controlled_player_do_not_stall_each_other(tmp_path: Path,
                                                                                ros_env: dict[str, str]):
    """No model/rig/description_bag/cameras: the tracker needs /mocap/rig before it subscribes to the
    images and both descriptions before it sends ready; the player publishes the bag's leading latched
    descriptions before it waits for those, so all frame sets are tracked without any wait timing out."""
    from rosbags.rosbag2 import Reader

    rng = np.random.default_rng(29)
    rig = load_rig('lab4').scaled_to(80, 60)
    bag = tmp_path / 'replay'
    stamps = [T0 + k * PERIOD for k in range(3)]
    with BagWriter(bag) as writer:
        writer.write_description(T0, model_yaml=load_model('cyclist').yaml_text, rig_yaml=rig.to_yaml())
        for stamp in stamps:
            for camera in rig.cameras:
                writer.write_camera_frame(camera, rng.integers(0, 256, (camera.height, camera.width, 3), np.uint8), stamp)
    out = tmp_path / 'out'
    recorder = start(node_cmd('recorder', f'output:={out}', 'topics:=[/joint_states]'), ros_env)
    tracker = start(node_cmd('tracker', 'wait_for_output_subscribers:=1', 'image_reliability:=reliable',
                             'partial_timeout:=3.0', *FAST), ros_env)
    player = start(node_cmd('bag_player', f'bag:={bag}', f'ack_topic:={ACK}', 'wait_for_subscribers:=1',
                            'subscriber_timeout:=60.0', 'ack_timeout:=30.0', 'reliable:=true'), ros_env)
    codes = {}
    try:
        deadline = time.monotonic() + 3 * TIMEOUT_S
        while player.proc.poll() is None:
            assert tracker.proc.poll() is None, tracker.text
            assert time.monotonic() < deadline, player.text + tracker.text
            time.sleep(0.1)
        codes['player'] = player.stop()
        time.sleep(0.5)  # the last joint states are in flight on a reliable topic
    finally:
        codes.update(tracker=tracker.stop(), recorder=recorder.stop())
        codes.setdefault('player', player.stop())
    assert codes == {'player': 0, 'tracker': 0, 'recorder': 0}, player.text + tracker.text + recorder.text
    # Neither the subscriber wait nor the wait for 'ready' ran into subscriber_timeout.
    assert 'playing without' not in player.text and 'no ready message' not in player.text, player.text
    assert '(0 ack timeouts)' in player.text, player.text
    assert 'published 2 leading latched messages' in player.text, player.text
    assert "tracking model 'cyclist' (/mocap/model)" in tracker.text, tracker.text
    assert 'dropped: waiting' not in tracker.text, tracker.text
    ts = typestore()
    with Reader(out) as reader:
        got = [ts.deserialize_cdr(raw, c.msgtype).header.stamp for c, _, raw in reader.messages()]
    assert [s.sec * 10**9 + s.nanosec for s in got] == stamps
