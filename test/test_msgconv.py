"""Header stamps read straight from serialized (CDR) messages: every image the nodes pace, record
or group passes through :func:`header_stamp_ns`, so it is checked against the real serializer."""
from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores.ros2_jazzy import (
    builtin_interfaces__msg__Time as Time,
    sensor_msgs__msg__CameraInfo as CameraInfo,
    sensor_msgs__msg__CompressedImage as CompressedImage,
    sensor_msgs__msg__Image as Image,
    sensor_msgs__msg__RegionOfInterest as RegionOfInterest,
    std_msgs__msg__Header as Header,
)

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.msgconv import (
    HEADER_FIRST_TYPES,
    MsgconvError,
    header_stamp_ns,
    ns_to_sec_nsec,
    sec_nsec_to_ns,
)

STORE = get_typestore(Stores.ROS2_JAZZY)
STAMP = (1_700_000_123, 456_789_012)
STAMP_NS = 1_700_000_123_456_789_012


def _header(sec: int = STAMP[0], nanosec: int = STAMP[1], frame_id: str = 'cam0_optical') -> Header:
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def _image(encoding: str, height: int, width: int, channels: int, dtype: type, header: Header) -> Image:
    data = np.arange(height * width * channels, dtype=dtype).view(np.uint8)
    step = width * channels * np.dtype(dtype).itemsize
    return Image(header=header, height=height, width=width, encoding=encoding, is_bigendian=0, step=step,
                 data=data)


IMAGES = [
    ('rgb8', 240, 320, 3, np.uint8),
    ('bgr8', 3, 5, 3, np.uint8),
    ('mono8', 1, 1, 1, np.uint8),
    ('mono16', 7, 3, 1, np.uint16),
    ('32FC1', 2, 9, 1, np.float32),
    ('rgb8', 0, 0, 3, np.uint8),  # an empty image still has its header
]


@pytest.mark.parametrize('little_endian', [True, False], ids=['cdr-le', 'cdr-be'])
@pytest.mark.parametrize(('encoding', 'height', 'width', 'channels', 'dtype'), IMAGES)
def test_stamp_of_raw_images_of_every_encoding_and_size(encoding, height, width, channels, dtype, little_endian):
    msg = _image(encoding, height, width, channels, dtype, _header())
    raw = STORE.serialize_cdr(msg, Image.__msgtype__, little_endian=little_endian)
    assert header_stamp_ns(raw) == STAMP_NS
    assert header_stamp_ns(bytes(raw)) == STAMP_NS


@pytest.mark.parametrize('little_endian', [True, False], ids=['cdr-le', 'cdr-be'])
@pytest.mark.parametrize('fmt', ['jpeg', 'png', 'rgb8; jpeg compressed bgr8'])
def test_stamp_of_compressed_images(fmt, little_endian):
    payload = np.frombuffer(b'\xff\xd8\xff\xe0' + bytes(range(256)) * 3, dtype=np.uint8)
    msg = CompressedImage(header=_header(frame_id=''), format=fmt, data=payload)
    raw = STORE.serialize_cdr(msg, CompressedImage.__msgtype__, little_endian=little_endian)
    assert header_stamp_ns(raw) == STAMP_NS


def test_stamp_of_camera_info_and_extreme_stamps():
    for sec, nanosec in [(0, 0), (0, 999_999_999), (2**31 - 1, 999_999_999), (-1, 500_000_000)]:
        info = CameraInfo(header=_header(sec, nanosec), height=480, width=640, distortion_model='plumb_bob',
                          d=np.zeros(5), k=np.eye(3).ravel(), r=np.eye(3).ravel(), p=np.zeros(12),
                          binning_x=0, binning_y=0,
                          roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
        for little_endian in (True, False):
            raw = STORE.serialize_cdr(info, CameraInfo.__msgtype__, little_endian=little_endian)
            assert header_stamp_ns(raw) == sec * 1_000_000_000 + nanosec


def test_every_header_first_type_starts_with_a_header():
    for typename in HEADER_FIRST_TYPES:
        if typename == 'std_msgs/msg/Header':
            continue
        first_name, (_, first_type) = STORE.fielddefs[typename][1][0]
        assert (first_name, first_type) == ('header', 'std_msgs/msg/Header'), typename


@pytest.mark.parametrize('length', [0, 4, 11])
def test_too_short_bytes_are_an_error_naming_the_length(length):
    raw = bytes(STORE.serialize_cdr(_header(), Header.__msgtype__))[:length]
    with pytest.raises(MsgconvError, match=f'{length} bytes is too short'):
        header_stamp_ns(raw)


def test_twelve_bytes_are_enough():
    raw = bytes(STORE.serialize_cdr(_header(), Header.__msgtype__))[:12]
    assert header_stamp_ns(raw) == STAMP_NS
    assert header_stamp_ns(memoryview(raw)) == STAMP_NS


@pytest.mark.parametrize('encapsulation', [b'\x00\x02', b'\x00\x03', b'\x01\x00', b'\xff\xd8'])
def test_bytes_that_are_not_plain_cdr_are_an_error_naming_the_encapsulation(encapsulation):
    raw = encapsulation + bytes(STORE.serialize_cdr(_header(), Header.__msgtype__))[2:]
    with pytest.raises(MsgconvError, match=f'encapsulation {encapsulation.hex()}') as info:
        header_stamp_ns(raw)
    assert isinstance(info.value, MocapError)


def test_image_pixels_are_not_taken_for_a_message():
    # Raw pixel bytes (a common mix-up: Image.data instead of the serialized message).
    pixels = np.full(320 * 240 * 3, 200, dtype=np.uint8).tobytes()
    with pytest.raises(MsgconvError, match='encapsulation c8c8'):
        header_stamp_ns(pixels)


def test_sec_nsec_round_trip():
    rng = np.random.default_rng(7)
    stamps = [0, 1, 999_999_999, 1_000_000_000, -1, -1_000_000_001, STAMP_NS,
              *(int(s) for s in rng.integers(-(2**62), 2**62, size=50))]
    for stamp in stamps:
        sec, nanosec = ns_to_sec_nsec(stamp)
        assert 0 <= nanosec < 1_000_000_000
        assert sec_nsec_to_ns(sec, nanosec) == stamp
        assert isinstance(sec, int) and isinstance(nanosec, int)
    assert ns_to_sec_nsec(-1) == (-1, 999_999_999)
    assert sec_nsec_to_ns(np.int32(3), np.uint32(5)) == 3_000_000_005


def test_stamp_layouts_and_stamps_of_header_first_and_sequence_types():
    from constrained_mocap_ros.bag import tf_message_from_transforms
    from constrained_mocap_ros.msgconv import FIRST_ELEMENT_HEADER, HEADER, message_stamp_ns, stamp_layout

    assert stamp_layout('sensor_msgs/msg/JointState', STORE.fielddefs) == HEADER
    assert stamp_layout('diagnostic_msgs/msg/DiagnosticArray', STORE.fielddefs) == HEADER
    assert stamp_layout('tf2_msgs/msg/TFMessage', STORE.fielddefs) == FIRST_ELEMENT_HEADER
    assert stamp_layout('visualization_msgs/msg/MarkerArray', STORE.fielddefs) == FIRST_ELEMENT_HEADER
    assert stamp_layout('std_msgs/msg/String', STORE.fielddefs) is None
    tf = tf_message_from_transforms({'pelvis': np.eye(4), 'torso': np.eye(4)}, parent='world', stamp_ns=STAMP_NS)
    for little_endian in (True, False):
        raw = STORE.serialize_cdr(tf, tf.__msgtype__, little_endian=little_endian)
        assert message_stamp_ns(raw, FIRST_ELEMENT_HEADER) == STAMP_NS
    empty = tf_message_from_transforms([])
    assert message_stamp_ns(STORE.serialize_cdr(empty, empty.__msgtype__), FIRST_ELEMENT_HEADER) is None
    assert message_stamp_ns(b'\x00\x01\x00\x00abc', None) is None
