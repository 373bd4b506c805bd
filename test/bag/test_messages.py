"""numpy <-> message conversions, through a CDR serialise/deserialise round trip."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.bag import (
    BagError,
    camera_info_to_msg,
    compressed_image_to_msg,
    image_from_msg,
    image_to_msg,
    joint_state_from_msg,
    joint_state_to_msg,
    ns_to_time,
    rgb_from_msg,
    string_from_msg,
    string_to_msg,
    tf_message_from_transforms,
    tf_message_to_transforms,
    time_to_ns,
    transform_to_msg,
    typestore,
)
from constrained_mocap_ros.camera import camera_from_info, load_rig
from constrained_mocap_ros.kinematics import exp_se3


def cdr_round_trip(msg):
    ts = typestore()
    return ts.deserialize_cdr(ts.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def test_stamps() -> None:
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_734_567_890_123_456_789):
        t = ns_to_time(ns)
        assert 0 <= t.nanosec < 1_000_000_000 and time_to_ns(t) == ns
    with pytest.raises(BagError, match='non-negative integer'):
        ns_to_time(-1)
    with pytest.raises(BagError, match='non-negative integer'):
        ns_to_time(1.5)


@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8', 'mono8'])
def test_image_round_trip(encoding: str) -> None:
    rng = np.random.default_rng(10)
    shape = (37, 53) if encoding == 'mono8' else (37, 53, 3)
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    msg = cdr_round_trip(image_to_msg(img, 12_345, 'cam0_optical', encoding=encoding))
    assert (msg.height, msg.width, msg.encoding, msg.header.frame_id) == (37, 53, encoding, 'cam0_optical')
    assert time_to_ns(msg.header.stamp) == 12_345
    np.testing.assert_array_equal(image_from_msg(msg), img)
    rgb = rgb_from_msg(msg)
    assert rgb.shape == (37, 53, 3)
    if encoding == 'rgb8':
        np.testing.assert_array_equal(rgb, img)
    elif encoding == 'bgr8':
        np.testing.assert_array_equal(rgb, img[:, :, ::-1])
    else:
        np.testing.assert_array_equal(rgb, np.repeat(img[:, :, None], 3, axis=2))


def test_image_with_padded_rows() -> None:
    rng = np.random.default_rng(11)
    img = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    msg = image_to_msg(img, 0, 'f')
    padded = np.zeros((5, 7 * 3 + 3), np.uint8)
    padded[:, :21] = img.reshape(5, 21)
    msg = type(msg)(header=msg.header, height=5, width=7, encoding='rgb8', is_bigendian=0, step=24,
                    data=padded.reshape(-1))
    np.testing.assert_array_equal(image_from_msg(msg), img)


@pytest.mark.parametrize(
    ('changes', 'fragment'),
    [
        ({'encoding': 'yuv422'}, "/cam0/image_raw: field encoding 'yuv422' not supported"),
        ({'step': 10}, '/cam0/image_raw: field step 10 < width'),
        ({'height': 4}, '/cam0/image_raw: field data has 60 bytes, expected step'),
        ({'width': 0}, 'height/width must be positive'),
    ],
)
def test_image_validation_names_topic_and_field(changes: dict, fragment: str) -> None:
    msg = image_to_msg(np.zeros((2, 10, 3), np.uint8), 0, 'f')
    fields = {k: getattr(msg, k) for k in ('header', 'height', 'width', 'encoding', 'is_bigendian', 'step', 'data')}
    fields.update(changes)
    with pytest.raises(BagError, match=fragment):
        rgb_from_msg(type(msg)(**fields), topic='/cam0/image_raw')


def test_image_to_msg_rejects_bad_arrays() -> None:
    with pytest.raises(BagError, match='uint8 of shape'):
        image_to_msg(np.zeros((4, 4, 3), np.float32), 0, 'f')
    with pytest.raises(BagError, match='uint8 of shape'):
        image_to_msg(np.zeros((4, 4), np.uint8), 0, 'f', encoding='rgb8')
    with pytest.raises(BagError, match="encoding 'rgba8' not supported"):
        image_to_msg(np.zeros((4, 4, 3), np.uint8), 0, 'f', encoding='rgba8')


def test_compressed_image_round_trip() -> None:
    # A smooth image: JPEG keeps it to within a few grey levels, and R and B are not swapped.
    yy, xx = np.mgrid[0:48, 0:64]
    img = np.stack([xx * 4, yy * 5, np.full_like(xx, 40)], axis=2).astype(np.uint8)
    msg = cdr_round_trip(compressed_image_to_msg(img, 7, 'cam1_optical', quality=95))
    assert msg.format == 'rgb8; jpeg compressed bgr8'
    assert msg.data.size < img.size
    out = rgb_from_msg(msg, topic='/cam1/image_raw/compressed')
    assert out.shape == img.shape
    assert np.abs(out.astype(int) - img).mean() < 2.0
    png = rgb_from_msg(compressed_image_to_msg(img, 7, 'f', fmt='png'))
    np.testing.assert_array_equal(png, img)
    broken = type(msg)(header=msg.header, format=msg.format, data=msg.data[:10])
    with pytest.raises(BagError, match='/cam1/image_raw/compressed: field data .* could not be decoded'):
        rgb_from_msg(broken, topic='/cam1/image_raw/compressed')


def test_camera_info_message_round_trip() -> None:
    cam = load_rig('outdoor7').camera('cam4')
    msg = cdr_round_trip(camera_info_to_msg(cam, 99))
    assert msg.header.frame_id == 'cam4_optical' and time_to_ns(msg.header.stamp) == 99
    assert camera_from_info(msg, camera2world=cam.camera2world) == cam


def test_joint_state_round_trip() -> None:
    rng = np.random.default_rng(12)
    names = ['hip_l', 'knee_l', 'crank']
    pos, vel = rng.normal(size=3), rng.normal(size=3)
    rec = joint_state_from_msg(cdr_round_trip(joint_state_to_msg(names, pos, 5, velocities=vel)))
    assert rec.names == names and rec.stamp_ns == 5
    np.testing.assert_array_equal(rec.position, pos)
    np.testing.assert_array_equal(rec.velocity, vel)
    assert rec.effort.size == 0
    with pytest.raises(BagError, match='field position has 2 values for 3 joint names'):
        joint_state_to_msg(names, pos[:2], 5)


def test_tf_round_trip() -> None:
    rng = np.random.default_rng(13)
    poses = {f'seg{i}': exp_se3(rng.normal(size=6)) for i in range(5)}
    msg = cdr_round_trip(tf_message_from_transforms(poses, parent='world', stamp_ns=42))
    back = tf_message_to_transforms(msg)
    assert [t.child for t in back] == list(poses)
    for t in back:
        assert (t.parent, t.stamp_ns) == ('world', 42)
        np.testing.assert_allclose(t.child2parent, poses[t.child], atol=1e-12)
    single = transform_to_msg(poses['seg0'], 'world', 'seg0', 1)
    assert tf_message_from_transforms([single]).transforms[0].child_frame_id == 'seg0'
    with pytest.raises(BagError, match='not orthonormal'):
        transform_to_msg(np.diag([1.0, 2.0, 1.0, 1.0]), 'world', 'x', 0)
    with pytest.raises(BagError, match='needs parent and stamp_ns'):
        tf_message_from_transforms(poses)
    # The mapping form converts all poses at once: the same messages as one by one, and a bad
    # pose among them is named.
    one_by_one = tf_message_from_transforms([transform_to_msg(p, 'world', c, 42) for c, p in poses.items()])
    assert tf_message_from_transforms(poses, parent='world', stamp_ns=42) == one_by_one
    bad = {**poses, 'seg3': np.diag([1.0, 1.0, -1.0, 1.0])}
    with pytest.raises(BagError, match='world -> seg3: rotation is not orthonormal'):
        tf_message_from_transforms(bad, parent='world', stamp_ns=42)
    bad['seg3'] = np.full((4, 4), np.nan)
    with pytest.raises(BagError, match='world -> seg3: expected a finite'):
        tf_message_from_transforms(bad, parent='world', stamp_ns=42)
    with pytest.raises(BagError, match='world -> seg1: expected a finite 4x4 matrix, got shape \\(3, 3\\)'):
        tf_message_from_transforms({**poses, 'seg1': np.eye(3)}, parent='world', stamp_ns=42)
    assert tf_message_from_transforms({}, parent='world', stamp_ns=42).transforms == []


def test_string_round_trip() -> None:
    text = 'name: cyclist\nsegments: [pelvis, thigh_l]\n# ünïcode\n'
    assert string_from_msg(cdr_round_trip(string_to_msg(text))) == text
