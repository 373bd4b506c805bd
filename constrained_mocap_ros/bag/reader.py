"""Reading rosbag2 bags (mcap or sqlite3, directories or single files) with rosbags."""
from __future__ import annotations

from collections.abc import Collection, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from rosbags.interfaces import Connection, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from constrained_mocap_ros.camera import CameraError, Rig, parse_rig

from .errors import BagError
from .messages import CAMERA_INFO, COMPRESSED_IMAGE, IMAGE, STRING, rgb_from_msg, time_to_ns, typestore
from .topics import MODEL_TOPIC, RIG_TOPIC, camera_info_topic, image_topic

__all__ = [
    'BagMessage',
    'BagReader',
    'FrameSet',
    'RawMessage',
    'iter_frame_sets',
    'read_bag_description',
    'read_bag_rig',
]

#: iter_frame_sets: frame sets held back waiting for missing cameras before the oldest is given up.
MAX_PENDING_FRAME_SETS = 32


class BagMessage(NamedTuple):
    """A deserialised message of a bag.

    Attributes:
        topic: topic name.
        msgtype: e.g. ``sensor_msgs/msg/Image``.
        stamp_ns: bag (log) time (ns).
        msg: the rosbags message object.
    """

    topic: str
    msgtype: str
    stamp_ns: int
    msg: Any


class RawMessage(NamedTuple):
    """A serialised (CDR) message of a bag, e.g. for ``rclpy.serialization.deserialize_message``.

    Attributes:
        topic: topic name.
        msgtype: e.g. ``sensor_msgs/msg/Image``.
        stamp_ns: bag (log) time (ns).
        data: CDR bytes.
    """

    topic: str
    msgtype: str
    stamp_ns: int
    data: bytes


class FrameSet(NamedTuple):
    """Images of several cameras with equal (or, with a slop, close) header stamps.

    Attributes:
        stamp_ns: the common header stamp (ns); with a slop, the newest image stamp.
        images: camera name -> (header stamp (ns), RGB uint8 array (H, W, 3)).
        camera_infos: camera name -> latest sensor_msgs/CameraInfo seen for it (rosbags message).
        missing: cameras without an image at this stamp (empty for a complete set).
    """

    stamp_ns: int
    images: dict[str, tuple[int, npt.NDArray[np.uint8]]]
    camera_infos: dict[str, Any]
    missing: tuple[str, ...]


class BagReader:
    """Time-ordered access to a rosbag2 bag.

    Use as a context manager::

        with BagReader(path) as bag:
            for topic, msgtype, stamp_ns, msg in bag.messages(['/cam0/camera_info']):
                ...

    Args:
        path: bag directory (with metadata.yaml) or a single ``.mcap`` / ``.db3`` file.

    Raises:
        BagError: the path does not exist or is not a bag.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        try:
            self._reader = Reader(self.path)
        except Exception as err:  # rosbags raises ReaderError and others for non-bags
            msg = f'bag {self.path}: cannot open: {err}'
            raise BagError(msg) from err
        self._store: Any = typestore()
        self._own_store = False

    # -- lifecycle -----------------------------------------------------------------------------

    def open(self) -> BagReader:
        """Open the storage and read the metadata."""
        try:
            self._reader.open()
        except Exception as err:
            msg = f'bag {self.path}: cannot open: {err}'
            raise BagError(msg) from err
        return self

    def close(self) -> None:
        """Close the storage."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagReader:
        """Open on entering the context."""
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close on leaving the context."""
        self.close()

    # -- metadata -------------------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type, sorted by topic."""
        return {c.topic: c.msgtype for c in sorted(self._reader.connections, key=lambda c: c.topic)}

    @property
    def start_ns(self) -> int:
        """Time of the first message (ns)."""
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """Time just after the last message (ns), as rosbags reports it."""
        return int(self._reader.end_time)

    @property
    def message_count(self) -> int:
        """Total number of messages."""
        return int(self._reader.message_count)

    def message_counts(self) -> dict[str, int]:
        """Topic -> number of messages."""
        counts: dict[str, int] = {}
        for conn in self._reader.connections:
            counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
        return counts

    def qos_profiles(self, topic: str) -> list[Qos]:
        """Offered QoS profiles recorded for a topic (empty if none were recorded).

        Raises:
            BagError: no such topic.
        """
        conns = [c for c in self._reader.connections if c.topic == topic]
        if not conns:
            msg = f'bag {self.path}: no topic {topic} (topics: {sorted(self.topics)})'
            raise BagError(msg)
        return [q for c in conns for q in getattr(c.ext, 'offered_qos_profiles', [])]

    def camera_names(self) -> list[str]:
        """Cameras with an image topic ``/<cam>/image_raw`` or ``/<cam>/image_raw/compressed``."""
        names = set()
        for topic, msgtype in self.topics.items():
            parts = topic.strip('/').split('/')
            if msgtype == IMAGE and len(parts) == 2 and parts[1] == 'image_raw':
                names.add(parts[0])
            if msgtype == COMPRESSED_IMAGE and len(parts) == 3 and parts[1:] == ['image_raw', 'compressed']:
                names.add(parts[0])
        return sorted(names)

    # -- messages ------------------------------------------------------------------------------

    def _connections(self, topics: Collection[str] | None) -> list[Connection]:
        conns = list(self._reader.connections)
        if topics is None:
            return conns
        wanted = set(topics)
        unknown = wanted - {c.topic for c in conns}
        if unknown:
            msg = f'bag {self.path}: no topic(s) {sorted(unknown)} (topics: {sorted(self.topics)})'
            raise BagError(msg)
        return [c for c in conns if c.topic in wanted]

    def _ensure_type(self, conn: Connection) -> None:
        if conn.msgtype in self._store.types:
            return
        # A type outside ROS 2 Jazzy's standard set: learn it from the bag's own definition.
        if not self._own_store:
            self._store = get_typestore(Stores.ROS2_JAZZY)
            self._own_store = True
        try:
            if conn.msgdef.format == MessageDefinitionFormat.IDL:
                types = get_types_from_idl(conn.msgdef.data)
            else:
                types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
            self._store.register(types)
        except Exception as err:
            msg = f'bag {self.path}: topic {conn.topic}: cannot parse the definition of {conn.msgtype}: {err}'
            raise BagError(msg) from err

    def raw_messages(
        self,
        topics: Collection[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Serialised messages in bag-time order.

        Args:
            topics: topics to read (all if None).
            start_ns: first bag time included (ns).
            stop_ns: first bag time excluded (ns).

        Raises:
            BagError: an unknown topic is requested.
        """
        conns = self._connections(topics)
        if not conns:
            return
        for conn, stamp, data in self._reader.messages(connections=conns, start=start_ns, stop=stop_ns):
            yield RawMessage(conn.topic, conn.msgtype, int(stamp), bytes(data))

    def messages(
        self,
        topics: Collection[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Deserialised messages in bag-time order.

        Args:
            topics: topics to read (all if None).
            start_ns: first bag time included (ns).
            stop_ns: first bag time excluded (ns).

        Raises:
            BagError: an unknown topic is requested, or a message cannot be deserialised.
        """
        conns = self._connections(topics)
        if not conns:
            return
        for conn in conns:
            self._ensure_type(conn)
        for conn, stamp, data in self._reader.messages(connections=conns, start=start_ns, stop=stop_ns):
            try:
                msg = self._store.deserialize_cdr(data, conn.msgtype)
            except Exception as err:
                text = f'bag {self.path}: topic {conn.topic}: cannot deserialise {conn.msgtype} at {stamp} ns: {err}'
                raise BagError(text) from err
            yield BagMessage(conn.topic, conn.msgtype, int(stamp), msg)

    # -- descriptions and frame sets ------------------------------------------------------------

    def description(self) -> tuple[str | None, str | None]:
        """``(model_yaml, rig_yaml)`` stored on ``/mocap/model`` and ``/mocap/rig`` (None if absent)."""
        found: dict[str, str] = {}
        topics = [t for t in (MODEL_TOPIC, RIG_TOPIC) if self.topics.get(t) == STRING]
        if topics:
            for item in self.messages(topics):
                found.setdefault(item.topic, str(item.msg.data))
                if len(found) == len(topics):
                    break
        return found.get(MODEL_TOPIC), found.get(RIG_TOPIC)

    def rig(self) -> Rig | None:
        """The rig stored on ``/mocap/rig`` (None if absent).

        Raises:
            BagError: the stored rig is invalid.
        """
        _, rig_yaml = self.description()
        if rig_yaml is None:
            return None
        try:
            return parse_rig(rig_yaml, source=f'{self.path}:{RIG_TOPIC}')
        except CameraError as err:
            msg = f'bag {self.path}: {err}'
            raise BagError(msg) from err

    def iter_frame_sets(
        self,
        cameras: list[str] | None = None,
        *,
        complete_only: bool = True,
        max_pending: int = MAX_PENDING_FRAME_SETS,
        slop_ns: int = 0,
    ) -> Iterator[FrameSet]:
        """Group the cameras' images by header stamp: equal stamps, or stamps closer than ``slop_ns``.

        Images are decoded only for the frame sets yielded. An image whose stamp is not newer
        than the last frame set yielded is dropped (it arrived too late).

        Args:
            cameras: camera names (default: the rig's cameras stored in the bag if any, else
                :meth:`camera_names`).
            complete_only: yield only sets with every camera; otherwise also partial sets (their
                ``missing`` names the absent cameras).
            max_pending: incomplete sets waiting for late images before the oldest is given up.
            slop_ns: 0 = exact synchronisation (a hardware-triggered rig). Otherwise a software-
                synchronised rig: an image joins the waiting set of the nearest first stamp less
                than ``slop_ns`` away that has no image of its camera yet, and a set's
                ``stamp_ns`` is its newest image stamp (as the tracker node's synchroniser
                stamps a set); each image keeps its own stamp in ``images``.

        Yields:
            Frame sets in stamp order.

        Raises:
            BagError: a camera has no image topic, or an image is malformed.
        """
        if cameras is None:
            rig = self.rig()
            present = set(self.camera_names())
            cameras = [n for n in rig.names if n in present] if rig is not None else sorted(present)
        topics = self.topics
        image_topics: dict[str, str] = {}
        info_topics: dict[str, str] = {}
        for name in cameras:
            raw, comp = image_topic(name), image_topic(name, compressed=True)
            if topics.get(raw) in {IMAGE, COMPRESSED_IMAGE}:
                image_topics[raw] = name
            elif topics.get(comp) == COMPRESSED_IMAGE:
                image_topics[comp] = name
            else:
                msg = f'bag {self.path}: camera {name!r} has no image topic {raw} or {comp}'
                raise BagError(msg)
            if topics.get(camera_info_topic(name)) == CAMERA_INFO:
                info_topics[camera_info_topic(name)] = name
        if not cameras:
            return
        infos: dict[str, Any] = {}
        pending: dict[int, dict[str, tuple[str, Any]]] = {}
        last_yielded = -1

        def make(stamp: int) -> FrameSet:
            group = pending.pop(stamp)
            images = {}
            for cam in cameras:
                if cam in group:
                    topic, msg, own = group[cam]
                    images[cam] = (own, rgb_from_msg(msg, topic=topic))
            missing = tuple(c for c in cameras if c not in group)
            newest = max(own for _, _, own in group.values())
            return FrameSet(newest, images, {c: infos[c] for c in cameras if c in infos}, missing)

        def set_of(cam: str, stamp: int) -> int:
            """Key (first stamp) of the waiting set the image joins; a new key if none fits."""
            if slop_ns > 0:
                fits = [k for k, g in pending.items() if abs(stamp - k) < slop_ns and cam not in g]
                if fits:
                    return min(fits, key=lambda k: (abs(stamp - k), k))
            return stamp

        # A complete set waits until every camera with a camera_info topic has sent one (a
        # recorder may log an image before its camera_info) or the next image arrives.
        ready: list[int] = []
        info_cams = set(info_topics.values())

        for item in self.messages([*image_topics, *info_topics]):
            if item.topic in info_topics:
                infos[info_topics[item.topic]] = item.msg
                if ready and info_cams <= infos.keys():
                    yield make(ready.pop())
                continue
            if ready:
                yield make(ready.pop())
            cam = image_topics[item.topic]
            stamp = time_to_ns(item.msg.header.stamp)
            if stamp <= last_yielded:
                continue
            key = set_of(cam, stamp)
            group = pending.setdefault(key, {})
            group[cam] = (item.topic, item.msg, stamp)
            stamp = key
            if len(group) == len(cameras):
                for older in sorted(s for s in pending if s < stamp):
                    if complete_only:
                        del pending[older]
                    else:
                        yield make(older)
                last_yielded = stamp
                if info_cams <= infos.keys():
                    yield make(stamp)
                else:
                    ready.append(stamp)
            elif len(pending) > max_pending:
                oldest = min(pending)
                last_yielded = oldest
                if complete_only:
                    del pending[oldest]
                else:
                    yield make(oldest)
        if ready:
            yield make(ready.pop())
        # Sets still pending now are incomplete.
        for stamp in sorted(pending):
            if complete_only:
                del pending[stamp]
            else:
                yield make(stamp)


def read_bag_description(path: Path | str) -> tuple[str | None, str | None]:
    """``(model_yaml, rig_yaml)`` stored in a bag (None where absent)."""
    with BagReader(path) as bag:
        return bag.description()


def read_bag_rig(path: Path | str) -> Rig | None:
    """The rig stored in a bag (None if absent)."""
    with BagReader(path) as bag:
        return bag.rig()


def iter_frame_sets(
    path: Path | str,
    cameras: list[str] | None = None,
    *,
    complete_only: bool = True,
    max_pending: int = MAX_PENDING_FRAME_SETS,
    slop_ns: int = 0,
) -> Iterator[FrameSet]:
    """Frame sets of a bag; see :meth:`BagReader.iter_frame_sets`."""
    with BagReader(path) as bag:
        yield from bag.iter_frame_sets(cameras, complete_only=complete_only, max_pending=max_pending,
                                       slop_ns=slop_ns)
