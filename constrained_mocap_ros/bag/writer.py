"""Writing rosbag2 bags (mcap or sqlite3) with rosbags, no ROS install needed."""
from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy.typing as npt
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from constrained_mocap_ros.camera import Camera

from .errors import BagError
from .messages import (
    DEFAULT_JPEG_QUALITY,
    STRING,
    camera_info_to_msg,
    compressed_image_to_msg,
    image_to_msg,
    string_to_msg,
    typestore,
)
from .qos import LATCHED_QOS, default_qos
from .topics import MODEL_TOPIC, RIG_TOPIC, camera_info_topic, image_topic

__all__ = ['STORAGES', 'BagWriter', 'complete_bag']

#: Storage plugins by their rosbag2 names.
STORAGES: dict[str, StoragePlugin] = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}

#: rosbag2 metadata version written (9 is what ROS 2 Jazzy writes).
BAG_VERSION: Literal[9] = 9


class BagWriter:
    """A rosbag2 writer that registers topics on first use, with their offered QoS.

    Use as a context manager::

        with BagWriter(tmp_path / 'bag') as bag:
            bag.write('/cam0/image_raw', image_to_msg(rgb, stamp, 'cam0_optical'), stamp)

    Args:
        path: bag directory to create (must not exist).
        storage: ``'mcap'`` (default) or ``'sqlite3'``.

    Raises:
        BagError: unknown storage or existing path.
    """

    def __init__(self, path: Path | str, *, storage: str = 'mcap') -> None:
        if storage not in STORAGES:
            msg = f'bag {path}: storage {storage!r} not supported, expected one of {sorted(STORAGES)}'
            raise BagError(msg)
        self.path = Path(path)
        self.storage = storage
        try:
            self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        except WriterError as err:
            msg = f'bag {path}: {err}'
            raise BagError(msg) from err
        self._connections: dict[str, Connection] = {}
        self._open = False
        self.message_count = 0

    # -- lifecycle -----------------------------------------------------------------------------

    def open(self) -> BagWriter:
        """Create the bag directory and storage file."""
        try:
            self._writer.open()
        except WriterError as err:
            msg = f'bag {self.path}: {err}'
            raise BagError(msg) from err
        self._open = True
        return self

    def close(self) -> None:
        """Write the metadata and close the storage."""
        if self._open:
            self._open = False
            self._writer.close()

    def __enter__(self) -> BagWriter:
        """Open on entering the context."""
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close (also after an exception, so that what was written stays readable)."""
        self.close()

    # -- topics and messages ------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics and their message types."""
        return {topic: conn.msgtype for topic, conn in self._connections.items()}

    def add_topic(self, topic: str, msgtype: str, *, qos: Qos | None = None) -> Connection:
        """Register a topic (done automatically by :meth:`write`); idempotent.

        Args:
            topic: absolute topic name.
            msgtype: e.g. ``sensor_msgs/msg/Image``.
            qos: offered QoS recorded in the metadata; see qos.default_qos when None.

        Raises:
            BagError: bag not open, unknown type, or the topic exists with another type.
        """
        conn = self._connections.get(topic)
        if conn is not None:
            if conn.msgtype != msgtype:
                msg = f'bag {self.path}: topic {topic} has type {conn.msgtype}, cannot write {msgtype}'
                raise BagError(msg)
            return conn
        if not self._open:
            msg = f'bag {self.path}: not open (use BagWriter as a context manager)'
            raise BagError(msg)
        if msgtype not in typestore().types:
            msg = f'bag {self.path}: topic {topic}: unknown message type {msgtype!r}'
            raise BagError(msg)
        profile = default_qos(topic, msgtype) if qos is None else qos
        conn = self._writer.add_connection(topic, msgtype, typestore=typestore(), offered_qos_profiles=[profile])
        self._connections[topic] = conn
        return conn

    def write(self, topic: str, msg: Any, stamp_ns: int, *, qos: Qos | None = None) -> None:
        """Serialise (CDR) and write one message.

        Args:
            topic: absolute topic name; registered on first use with ``msg``'s type.
            msg: a rosbags message object (see bag.messages).
            stamp_ns: bag (receive/log) time (ns); usually the header stamp.
            qos: offered QoS when the topic is new.

        Raises:
            BagError: bag not open, negative stamp, or a type clash on the topic.
        """
        if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int) or stamp_ns < 0:
            msg_ = f'bag {self.path}: topic {topic}: stamp must be a non-negative int (ns), got {stamp_ns!r}'
            raise BagError(msg_)
        conn = self.add_topic(topic, msg.__msgtype__, qos=qos)
        data = typestore().serialize_cdr(msg, msg.__msgtype__)
        self._writer.write(conn, stamp_ns, data)
        self.message_count += 1

    def write_all(self, messages: Iterable[tuple[str, Any]], stamp_ns: int) -> None:
        """Write ``(topic, message)`` pairs at one bag time, e.g. ``pipeline.frame_messages(...).by_topic()``.

        Args:
            messages: topic and rosbags message pairs, written in order.
            stamp_ns: bag time (ns) of every one.

        Raises:
            BagError: as :meth:`write`.
        """
        for topic, msg in messages:
            self.write(topic, msg, stamp_ns)

    # -- conveniences ---------------------------------------------------------------------------

    def write_description(self, stamp_ns: int, *, model_yaml: str | None = None, rig_yaml: str | None = None) -> None:
        """Store the model and rig descriptions on ``/mocap/model`` and ``/mocap/rig``.

        Written once (latched QoS) as std_msgs/String; bag.reader.read_bag_description reads them.

        Args:
            stamp_ns: stamp (ns), normally the first stamp of the bag.
            model_yaml: model YAML text (skipped if None).
            rig_yaml: rig YAML text, e.g. ``rig.to_yaml()`` (skipped if None).
        """
        for topic, text in ((MODEL_TOPIC, model_yaml), (RIG_TOPIC, rig_yaml)):
            if text is not None:
                self.add_topic(topic, STRING, qos=LATCHED_QOS)
                self.write(topic, string_to_msg(text), stamp_ns)

    def write_camera_frame(
        self,
        camera: Camera,
        image_rgb: npt.ArrayLike,
        stamp_ns: int,
        *,
        compressed: bool = False,
        jpeg_quality: int = DEFAULT_JPEG_QUALITY,
        log_ns: int | None = None,
        camera_info: bool = True,
    ) -> None:
        """Write one camera image (``/<cam>/image_raw`` or ``/<cam>/image_raw/compressed``) and
        its ``/<cam>/camera_info`` with the same header stamp.

        Args:
            camera: the camera (name, frame_id and intrinsics; image size must match).
            image_rgb: uint8, shape (H, W, 3), RGB.
            stamp_ns: header stamp (ns).
            compressed: write a JPEG sensor_msgs/CompressedImage instead of an rgb8 Image.
            jpeg_quality: JPEG quality 1..100.
            log_ns: bag time (ns); ``stamp_ns`` by default.
            camera_info: also write the CameraInfo.

        Raises:
            BagError: image size differs from the camera's.
        """
        shape = getattr(image_rgb, 'shape', None)
        if shape is None or tuple(shape[:2]) != (camera.height, camera.width):
            msg = (
                f'bag {self.path}: camera {camera.name}: image shape {shape} does not match the '
                f'camera size {camera.width}x{camera.height}'
            )
            raise BagError(msg)
        when = stamp_ns if log_ns is None else log_ns
        if compressed:
            img = compressed_image_to_msg(image_rgb, stamp_ns, camera.frame_id, quality=jpeg_quality)
        else:
            img = image_to_msg(image_rgb, stamp_ns, camera.frame_id, encoding='rgb8')
        self.write(image_topic(camera.name, compressed=compressed), img, when)
        if camera_info:
            self.write(camera_info_topic(camera.name), camera_info_to_msg(camera, stamp_ns), when)


@contextmanager
def complete_bag(path: Path | str, *, storage: str = 'mcap') -> Iterator[BagWriter]:
    """A :class:`BagWriter` whose bag appears at ``path`` only when complete.

    It is written under a temporary name beside ``path`` and renamed when the block ends without an
    error; on an error (or an interrupt) the partial bag is removed, so a failed run leaves nothing
    at ``path`` that would block the rerun.
    """
    path = Path(path)
    partial = path.with_name(f'.{path.name}.partial-{os.getpid()}')
    try:
        with BagWriter(partial, storage=storage) as writer:
            yield writer
        partial.rename(path)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
