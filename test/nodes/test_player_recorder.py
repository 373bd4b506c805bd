"""bag_player -> recorder round trip over DDS on loopback (separate processes)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from node_procs import stop_node

from constrained_mocap_ros.msgconv import FIRST_ELEMENT_HEADER, HEADER, message_stamp_ns

TS = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000
PERIOD = 33_333_333


def _header(stamp: int, frame_id: str):
    time_cls = TS.types['builtin_interfaces/msg/Time']
    return TS.types['std_msgs/msg/Header'](
        stamp=time_cls(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=frame_id
    )


def write_bag(path: Path, frames: int, *, storage: StoragePlugin) -> dict[str, list[bytes]]:
    """Write a 2-camera image bag plus TransformStamped on /mocap/tf; return raw bytes per topic."""
    rng = np.random.default_rng(3)
    image = TS.types['sensor_msgs/msg/Image']
    tfs = TS.types['geometry_msgs/msg/TransformStamped']
    tf = TS.types['geometry_msgs/msg/Transform']
    vec = TS.types['geometry_msgs/msg/Vector3']
    quat = TS.types['geometry_msgs/msg/Quaternion']
    raws: dict[str, list[bytes]] = {}
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {
            f'/cam{i}/image_raw': writer.add_connection(f'/cam{i}/image_raw', 'sensor_msgs/msg/Image', typestore=TS)
            for i in range(2)
        }
        tf_conn = writer.add_connection('/mocap/tf', 'geometry_msgs/msg/TransformStamped', typestore=TS)
        for k in range(frames):
            # Header stamps deliberately differ from the bag receive times.
            stamp = T0 + k * PERIOD + 12345
            for i, (topic, conn) in enumerate(conns.items()):
                data = rng.integers(0, 256, 32 * 24 * 3, dtype=np.uint8)
                msg = image(
                    header=_header(stamp, f'cam{i}_optical'), height=24, width=32, encoding='rgb8',
                    is_bigendian=0, step=96, data=data,
                )
                raw = bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/Image'))
                raws.setdefault(topic, []).append(raw)
                writer.write(conn, 10**9 + k * PERIOD + i, raw)
            for j, child in enumerate(('pelvis', 'thigh_l')):
                msg = tfs(
                    header=_header(stamp, 'world'), child_frame_id=child,
                    transform=tf(translation=vec(x=float(k), y=float(j), z=0.5), rotation=quat(x=0.0, y=0.0, z=0.0, w=1.0)),
                )
                writer.write(tf_conn, 10**9 + k * PERIOD + 10 + j, bytes(TS.serialize_cdr(msg, 'geometry_msgs/msg/TransformStamped')))
    return raws


def read_bag(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
        types = {c.topic: c.msgtype for c in reader.connections}
    out['__types__'] = types  # type: ignore[assignment]
    return out


def node(name: str, *params: str) -> list[str]:
    args = [sys.executable, '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


def wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def test_play_and_record_keeps_messages_stamps_and_converts_tf(tmp_path: Path, ros_env: dict[str, str]):
    src = tmp_path / 'src'
    raws = write_bag(src, 15, storage=StoragePlugin.SQLITE3)
    out = tmp_path / 'out'
    recorder = subprocess.Popen(
        node('recorder', f'output:={out}', 'topics:=[/cam0/image_raw, /cam1/image_raw, /mocap/tf]'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        player = subprocess.run(
            node('bag_player', f'bag:={src}', 'rate:=4.0', 'wait_for_subscribers:=1',
                 'flow_topics:=[/cam0/image_raw, /cam1/image_raw, /mocap/tf]'),
            env=ros_env, capture_output=True, text=True, timeout=60, check=False,
        )
        assert player.returncode == 0, player.stdout + player.stderr
        assert 'played 60 messages' in player.stdout + player.stderr
        time.sleep(1.0)  # let the last reliable samples arrive
    finally:
        log = stop_node(recorder, timeout=20)
    assert recorder.returncode == 0, log
    got = read_bag(out)
    # Raw bytes (header stamps included) are identical and in order.
    for topic, expected in raws.items():
        assert got[topic] == expected, topic
    assert got['__types__']['/tf'] == 'tf2_msgs/msg/TFMessage'
    # Bag times are the header stamps (recorder log_time: header), not the arrival times.
    with Reader(out) as reader:
        for conn, log_ns, raw in reader.messages():
            assert log_ns == message_stamp_ns(raw, FIRST_ELEMENT_HEADER if conn.topic == '/tf' else HEADER), conn.topic
    tf_msgs = [TS.deserialize_cdr(raw, 'tf2_msgs/msg/TFMessage') for raw in got['/tf']]
    assert len(tf_msgs) == 15
    for k, msg in enumerate(tf_msgs):
        assert [t.child_frame_id for t in msg.transforms] == ['pelvis', 'thigh_l']
        assert all(t.header.stamp.sec * 10**9 + t.header.stamp.nanosec == T0 + k * PERIOD + 12345 for t in msg.transforms)
        assert msg.transforms[0].transform.translation.x == float(k)


def test_player_topic_selection_remap_and_start_offset(tmp_path: Path, ros_env: dict[str, str]):
    src = tmp_path / 'src'
    raws = write_bag(src, 10, storage=StoragePlugin.MCAP)
    out = tmp_path / 'out'
    recorder = subprocess.Popen(
        node('recorder', f'output:={out}', 'topics:=[/left/image_raw]', 'storage:=sqlite3'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        player = subprocess.run(
            node('bag_player', f'bag:={src}', 'rate:=10.0', 'wait_for_subscribers:=1', 'topics:=[/cam1/image_raw]',
                 "remap:=['/cam1/image_raw:=/left/image_raw']", f'start_offset:={5 * PERIOD / 1e9 - 1e-4}'),
            env=ros_env, capture_output=True, text=True, timeout=60, check=False,
        )
        assert player.returncode == 0, player.stdout + player.stderr
        time.sleep(1.0)
    finally:
        log = stop_node(recorder, sig=signal.SIGTERM, timeout=20)
    assert recorder.returncode == 0, log
    got = read_bag(out)
    assert set(got) == {'/left/image_raw', '__types__'}
    assert got['/left/image_raw'] == raws['/cam1/image_raw'][5:]


def test_player_reports_a_missing_bag_clearly(tmp_path: Path, ros_env: dict[str, str]):
    player = subprocess.run(
        node('bag_player', f'bag:={tmp_path / "nope"}'), env=ros_env, capture_output=True, text=True, timeout=30,
        check=False,
    )
    assert player.returncode == 1
    assert 'cannot open bag' in player.stderr + player.stdout


def test_player_start_paused_resume_clock_and_qos_override(tmp_path: Path, ros_env: dict[str, str]):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Bool

    src = tmp_path / 'src'
    write_bag(src, 5, storage=StoragePlugin.MCAP)
    overrides = tmp_path / 'qos.yaml'
    overrides.write_text('/cam0/image_raw: {reliability: best_effort, depth: 3}\n', encoding='utf-8')
    out = tmp_path / 'out'
    recorder = subprocess.Popen(
        node('recorder', f'output:={out}', 'topics:=[/cam0/image_raw, /cam1/image_raw, /clock]'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    player = subprocess.Popen(
        node('bag_player', f'bag:={src}', 'start_paused:=true', 'clock:=true', f'qos_overrides:={overrides}',
             'wait_for_subscribers:=1', 'rate:=5.0'),
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = rclpy.create_node('pause_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        pause = probe.create_publisher(Bool, '/bag_player/pause', 10)
        deadline = time.monotonic() + 60
        while pause.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert player.poll() is None, 'the player did not wait while paused'
        # The recorder subscribes to a topic once it has seen its publisher; resume only when it
        # has all three (a fixed sleep lost /clock on a loaded machine).
        wanted = ('/cam0/image_raw', '/cam1/image_raw', '/clock')
        while (any(probe.count_subscribers(t) < 1 for t in wanted) and time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)
        assert all(probe.count_subscribers(t) >= 1 for t in wanted), 'the recorder did not subscribe'
        pause.publish(Bool(data=False))
        log, _ = player.communicate(timeout=60)
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        if player.poll() is None:
            player.kill()
        time.sleep(0.5)
        rec_log = stop_node(recorder, timeout=20)
    assert player.returncode == 0, log
    assert 'resumed' in log
    assert recorder.returncode == 0, rec_log
    with Reader(out) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        clock = [TS.deserialize_cdr(raw, 'rosgraph_msgs/msg/Clock').clock for c, _, raw in reader.messages()
                 if c.topic == '/clock']
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert qos['/cam0/image_raw'][0].reliability.name == 'BEST_EFFORT'
    assert qos['/cam1/image_raw'][0].reliability.name == 'RELIABLE'
    assert counts['/cam1/image_raw'] == 5
    clock_ns = [c.sec * 10**9 + c.nanosec for c in clock]
    assert clock_ns == sorted(clock_ns) and clock_ns[0] >= 10**9
