"""BagWriter / BagReader round trips in mcap and sqlite3, read back with rosbags and the mcap package."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag import (
    BagError,
    BagReader,
    BagWriter,
    GROUND_TRUTH_JOINT_STATES_TOPIC,
    GROUND_TRUTH_TF_TOPIC,
    MODEL_TOPIC,
    RIG_TOPIC,
    camera_info_to_msg,
    camera_info_topic,
    image_to_msg,
    iter_frame_sets,
    joint_state_from_msg,
    joint_state_to_msg,
    read_bag_description,
    read_bag_rig,
    rgb_from_msg,
    string_to_msg,
    tf_message_from_transforms,
    tf_message_to_transforms,
    time_to_ns,
    typestore,
)
from constrained_mocap_ros.camera import camera_from_info, load_rig

PERIOD_NS = 10_000_000  # 100 fps
T0 = 1_700_000_000_000_000_000
JOINTS = ['crank', 'hip_l', 'knee_l']
MODEL_YAML = 'name: test_model\nsegments: [frame, crank]\n'


def small_rig():
    return load_rig('lab4').scaled_to(64, 48)


def frames(rng: np.random.Generator, rig, n: int) -> list[dict[str, np.ndarray]]:
    return [{c.name: rng.integers(0, 256, (c.height, c.width, 3), dtype=np.uint8) for c in rig} for _ in range(n)]


def write_sample(path: Path, storage: str, rng: np.random.Generator, *, n: int = 4, compressed: bool = False):
    """A bag like the synthesiser's: description, per-camera images + infos, ground truth."""
    rig = small_rig()
    imgs = frames(rng, rig, n)
    joint_values = rng.normal(size=(n, len(JOINTS)))
    with BagWriter(path, storage=storage) as bag:
        bag.write_description(T0, model_yaml=MODEL_YAML, rig_yaml=rig.to_yaml())
        for i in range(n):
            stamp = T0 + i * PERIOD_NS
            for cam in rig:
                bag.write_camera_frame(cam, imgs[i][cam.name], stamp, compressed=compressed)
            bag.write(GROUND_TRUTH_JOINT_STATES_TOPIC, joint_state_to_msg(JOINTS, joint_values[i], stamp), stamp)
            pose = np.eye(4)
            pose[:3, 3] = (0.0, 0.0, 0.01 * i)
            tf = tf_message_from_transforms({'pelvis': pose}, parent='world', stamp_ns=stamp)
            bag.write(GROUND_TRUTH_TF_TOPIC, tf, stamp)
    return rig, imgs, joint_values


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_with_rosbags_reader(tmp_path: Path, storage: str) -> None:
    rng = np.random.default_rng(20)
    path = tmp_path / 'bag'
    rig, imgs, joints = write_sample(path, storage, rng)
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == storage
    assert meta['version'] == 9
    # Independent read-back with rosbags' own reader.
    ts = typestore()
    with Reader(path) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics['/cam0/image_raw'] == 'sensor_msgs/msg/Image'
        assert topics['/cam0/camera_info'] == 'sensor_msgs/msg/CameraInfo'
        assert topics[GROUND_TRUTH_TF_TOPIC] == 'tf2_msgs/msg/TFMessage'
        assert topics[MODEL_TOPIC] == 'std_msgs/msg/String'
        seen = 0
        stamps = []
        for conn, stamp, data in reader.messages():
            msg = ts.deserialize_cdr(data, conn.msgtype)
            stamps.append(stamp)
            if conn.topic == '/cam2/image_raw':
                i = (time_to_ns(msg.header.stamp) - T0) // PERIOD_NS
                np.testing.assert_array_equal(rgb_from_msg(msg), imgs[i]['cam2'])
                seen += 1
        assert seen == 4 and stamps == sorted(stamps)
    # And with ours.
    with BagReader(path) as bag:
        assert bag.message_count == 2 + 4 * (len(rig) * 2 + 2)
        assert bag.message_counts()['/cam1/camera_info'] == 4
        assert bag.camera_names() == rig.names
        assert bag.start_ns == T0
        states = [joint_state_from_msg(m.msg) for m in bag.messages([GROUND_TRUTH_JOINT_STATES_TOPIC])]
        np.testing.assert_array_equal(np.stack([s.position for s in states]), joints)
        assert [s.names for s in states] == [JOINTS] * 4
        tfs = [tf_message_to_transforms(m.msg)[0] for m in bag.messages([GROUND_TRUTH_TF_TOPIC])]
        np.testing.assert_allclose([t.child2parent[2, 3] for t in tfs], [0.0, 0.01, 0.02, 0.03])
        info = next(bag.messages(['/cam3/camera_info'])).msg
        assert camera_from_info(info, camera2world=rig.camera('cam3').camera2world) == rig.camera('cam3')
        window = list(bag.messages(['/cam0/image_raw'], start_ns=T0 + PERIOD_NS, stop_ns=T0 + 3 * PERIOD_NS))
        assert [m.stamp_ns for m in window] == [T0 + PERIOD_NS, T0 + 2 * PERIOD_NS]
        raw = next(bag.raw_messages(['/cam0/image_raw']))
        assert isinstance(raw.data, bytes) and raw.msgtype == 'sensor_msgs/msg/Image'


def test_mcap_package_reads_the_bag(tmp_path: Path) -> None:
    rng = np.random.default_rng(21)
    path = tmp_path / 'bag'
    _, imgs, _ = write_sample(path, 'mcap', rng, compressed=True)
    files = list(path.glob('*.mcap'))
    assert len(files) == 1
    ts = typestore()
    count = 0
    with files[0].open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        assert {c.topic for c in summary.channels.values()} >= {'/cam0/image_raw/compressed', RIG_TOPIC}
        for schema, channel, message in reader.iter_messages(topics=['/cam1/image_raw/compressed']):
            assert schema.name == 'sensor_msgs/msg/CompressedImage'
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            msg = ts.deserialize_cdr(message.data, schema.name)
            i = (message.log_time - T0) // PERIOD_NS
            assert time_to_ns(msg.header.stamp) == message.log_time
            assert np.abs(rgb_from_msg(msg).astype(int) - imgs[i]['cam1']).mean() < 60  # JPEG of noise
            count += 1
    assert count == 4


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_qos_profiles_recorded(tmp_path: Path, storage: str) -> None:
    path = tmp_path / 'bag'
    write_sample(path, storage, np.random.default_rng(22), n=1)
    with BagReader(path) as bag:
        for topic in ('/cam0/image_raw', '/cam0/camera_info'):
            (qos,) = bag.qos_profiles(topic)
            assert qos.reliability == QosReliability.BEST_EFFORT and qos.depth == 5
            assert qos.durability == QosDurability.VOLATILE
        for topic in (GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC):
            (qos,) = bag.qos_profiles(topic)
            assert qos.reliability == QosReliability.RELIABLE and qos.durability == QosDurability.VOLATILE
        for topic in (MODEL_TOPIC, RIG_TOPIC):
            (qos,) = bag.qos_profiles(topic)
            assert qos.reliability == QosReliability.RELIABLE
            assert qos.durability == QosDurability.TRANSIENT_LOCAL and qos.depth == 1
        with pytest.raises(BagError, match='no topic /nope'):
            bag.qos_profiles('/nope')
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    recorded = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'] for t in meta['topics_with_message_count']}
    assert recorded['/cam0/image_raw'][0]['reliability'] == 'best_effort'
    assert recorded[RIG_TOPIC][0]['durability'] == 'transient_local'


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_description_and_rig_stored_in_bag(tmp_path: Path, storage: str) -> None:
    path = tmp_path / 'bag'
    rig, _, _ = write_sample(path, storage, np.random.default_rng(23), n=1)
    model_yaml, rig_yaml = read_bag_description(path)
    assert model_yaml == MODEL_YAML
    assert read_bag_rig(path).cameras == rig.cameras
    assert rig_yaml == rig.to_yaml()
    empty = tmp_path / 'empty'
    with BagWriter(empty, storage=storage) as bag:
        bag.write('/chatter', string_to_msg('hi'), 5)
    assert read_bag_description(empty) == (None, None)
    assert read_bag_rig(empty) is None


@pytest.mark.parametrize('compressed', [False, True])
def test_frame_sets_exact_stamps(tmp_path: Path, compressed: bool) -> None:
    rng = np.random.default_rng(24)
    path = tmp_path / 'bag'
    rig, imgs, _ = write_sample(path, 'mcap', rng, n=5, compressed=compressed)
    sets = list(iter_frame_sets(path))
    assert [s.stamp_ns for s in sets] == [T0 + i * PERIOD_NS for i in range(5)]
    for i, fs in enumerate(sets):
        assert list(fs.messages) == rig.names and not fs.missing
        assert sorted(fs.camera_infos) == sorted(rig.names)
        for name, rgb in fs.messages.items():
            assert fs.stamps[name] == fs.stamp_ns and rgb.shape == (48, 64, 3)
            if not compressed:
                np.testing.assert_array_equal(rgb, imgs[i][name])
    with BagReader(path) as bag:
        sub = list(bag.iter_frame_sets(['cam3', 'cam1']))
        assert len(sub) == 5 and list(sub[0].messages) == ['cam3', 'cam1']
        with pytest.raises(BagError, match="camera 'cam9' has no image topic"):
            list(bag.iter_frame_sets(['cam9']))


def test_frame_sets_with_drops_and_late_images(tmp_path: Path) -> None:
    """A software-synchronised rig: dropped frames and images logged out of order."""
    rng = np.random.default_rng(25)
    rig = small_rig()
    path = tmp_path / 'bag'
    dropped = {(1, 'cam2'), (3, 'cam0')}
    with BagWriter(path) as bag:
        for i in range(5):
            stamp = T0 + i * PERIOD_NS
            for j, cam in enumerate(rig):
                if (i, cam.name) in dropped:
                    continue
                img = rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
                # Log (receive) time jitters, header stamps stay on the frame clock.
                bag.write_camera_frame(cam, img, stamp, log_ns=stamp + int(rng.integers(0, 3_000_000)) + j)
        # cam2's frame 1 arrives only after frame 2 completed: too late, dropped.
        late = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        bag.write_camera_frame(rig.camera('cam2'), late, T0 + PERIOD_NS, log_ns=T0 + 2 * PERIOD_NS + 5_000_000)
    complete = list(iter_frame_sets(path))
    assert [(s.stamp_ns - T0) // PERIOD_NS for s in complete] == [0, 2, 4]
    partial = list(iter_frame_sets(path, complete_only=False))
    assert [(s.stamp_ns - T0) // PERIOD_NS for s in partial] == [0, 1, 2, 3, 4]
    assert partial[1].missing == ('cam2',) and 'cam2' not in partial[1].messages
    assert partial[3].missing == ('cam0',) and len(partial[3].messages) == 3


def test_frame_sets_with_a_slop_group_jittered_stamps(tmp_path: Path) -> None:
    """Software synchronisation: each camera stamps its image itself, a few ms off the frame clock."""
    rng = np.random.default_rng(26)
    rig = small_rig()
    path = tmp_path / 'bag'
    jitter = {0: [-1_500_000, 0, 2_000_000, 500_000], 1: [1_000_000, -2_000_000, 0, 1_500_000],
              2: [0, 3_000_000, -1_000_000, 0]}
    with BagWriter(path) as bag:
        for i, offsets in jitter.items():
            for cam, offset in zip(rig, offsets):
                if (i, cam.name) == (2, 'cam1'):
                    continue  # dropped
                img = rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
                stamp = T0 + i * PERIOD_NS + offset
                bag.write_camera_frame(cam, img, stamp, log_ns=stamp)
    # Exact synchronisation: only frame 2's cam0 and cam3 share a stamp, every other image is alone.
    assert len(list(iter_frame_sets(path, complete_only=False))) == 10
    sets = list(iter_frame_sets(path, complete_only=False, slop_ns=5_000_000))
    assert [len(s.messages) for s in sets] == [4, 4, 3] and sets[2].missing == ('cam1',)
    for i, fs in enumerate(sets):
        own = fs.stamps
        expected = {cam.name: T0 + i * PERIOD_NS + o for cam, o in zip(rig, jitter[i]) if cam.name in own}
        assert own == expected and fs.stamp_ns == max(expected.values())  # stamped like the node's sets
    assert [s.stamp_ns for s in iter_frame_sets(path, slop_ns=5_000_000)] == [sets[0].stamp_ns, sets[1].stamp_ns]


def test_camera_info_logged_after_image_is_attached(tmp_path: Path) -> None:
    rig = small_rig().subset(['cam0', 'cam1'])
    path = tmp_path / 'bag'
    with BagWriter(path) as bag:
        for cam in rig:
            bag.write_camera_frame(cam, np.zeros((48, 64, 3), np.uint8), T0, camera_info=False)
        for cam in rig:
            bag.write(camera_info_topic(cam.name), camera_info_to_msg(cam, T0), T0 + 1)
    (fs,) = list(iter_frame_sets(path, ['cam0', 'cam1']))
    assert sorted(fs.camera_infos) == ['cam0', 'cam1']


def test_writer_errors(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    with pytest.raises(BagError, match="storage 'rosbag1' not supported"):
        BagWriter(path, storage='rosbag1')
    cam = small_rig().cameras[0]
    with BagWriter(path) as bag:
        bag.write('/x', string_to_msg('a'), 0)
        with pytest.raises(BagError, match='topic /x has type std_msgs/msg/String'):
            bag.write('/x', image_to_msg(np.zeros((2, 2, 3), np.uint8), 0, 'f'), 1)
        with pytest.raises(BagError, match='stamp must be a non-negative int'):
            bag.write('/x', string_to_msg('a'), -5)
        with pytest.raises(BagError, match=r'image shape \(10, 10, 3\) does not match the camera size 64x48'):
            bag.write_camera_frame(cam, np.zeros((10, 10, 3), np.uint8), 0)
    with pytest.raises(BagError, match='exists already'):
        BagWriter(path)
    with pytest.raises(BagError, match='cannot open'):
        BagReader(tmp_path / 'missing')
    with BagReader(path) as bag, pytest.raises(BagError, match=r"no topic\(s\) \['/y'\]"):
        list(bag.messages(['/y']))


def test_complete_bag_appears_only_when_written_to_the_end(tmp_path):
    import pytest

    from constrained_mocap_ros.bag import BagReader, complete_bag
    from constrained_mocap_ros.bag.messages import string_to_msg

    out = tmp_path / 'result'
    with pytest.raises(RuntimeError, match='stopped'):
        with complete_bag(out) as writer:
            writer.write('/note', string_to_msg('first'), 1)
            raise RuntimeError('stopped half way')
    assert list(tmp_path.iterdir()) == []  # neither the bag nor its partial copy
    with complete_bag(out) as writer:
        writer.write('/note', string_to_msg('first'), 1)
    assert [p.name for p in tmp_path.iterdir()] == ['result']
    with BagReader(out) as bag:
        assert bag.message_count == 1
