"""Reading rosbag2 bags (mcap or sqlite3, directories or single files) with rosbags."""
from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

from rosbags.interfaces import Connection, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from constrained_mocap_ros.camera import CameraError, Rig, parse_rig
from constrained_mocap_ros.sync import DEFAULT_PARTIAL_TIMEOUT_S, DEFAULT_QUEUE_SIZE, FrameGrouper, FrameSet, SyncError

from .errors import BagError
from .messages import CAMERA_INFO, COMPRESSED_IMAGE, IMAGE, STRING, rgb_from_msg, time_to_ns, typestore
from .topics import MODEL_TOPIC, RIG_TOPIC, camera_info_topic, image_topic

__all__ = [
    'BagMessage',
    'BagReader',
    'RawMessage',
    'iter_frame_sets',
    'read_bag_description',
    'read_bag_rig',
]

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
        queue_size: int = DEFAULT_QUEUE_SIZE,
        slop_ns: int = 0,
        partial_timeout_ns: int = round(DEFAULT_PARTIAL_TIMEOUT_S * 1e9),
        skipped: dict[str, dict[str, int]] | None = None,
    ) -> Iterator[FrameSet[str]]:
        """Group the cameras' images into frame sets as the tracker node groups them.

        The images go, in bag (receive) time order and with the bag time as the clock, through
        the node's :class:`~constrained_mocap_ros.sync.FrameGrouper`: message_filters'
        approximate-time policy (a set's stamps spread less than ``slop_ns``; 0 = equal stamps,
        a hardware-triggered rig), an image not after its camera's previous stamp is dropped,
        and with ``complete_only=False`` the node's partial sets (a frame whose missing image
        can no longer come, or that waited ``partial_timeout_ns`` of bag time; at the end of
        the bag every image still waiting). Images are decoded only for the sets yielded.

        Args:
            cameras: camera names (default: the rig's cameras stored in the bag if any, else
                :meth:`camera_names`).
            complete_only: yield only sets with every camera; otherwise also partial sets (their
                ``missing`` names the absent cameras).
            queue_size: images kept per camera while waiting (message_filters' queue_size).
            slop_ns: largest stamp spread in a set (ns, exclusive), >= 0.
            partial_timeout_ns: with ``complete_only=False``, bag time (ns) an image waits for
                the other cameras before its set is yielded without them.

        Yields:
            :class:`~constrained_mocap_ros.sync.FrameSet` in stamp order: ``stamps`` and
            ``messages`` (RGB uint8 arrays (H, W, 3)) per present camera, ``stamp_ns`` the
            newest image stamp, ``camera_infos`` the latest CameraInfo of each camera.

            skipped: when given, bad images are skipped and counted here, camera -> kind ->
                count, as the tracker node counts them, instead of raising: ``out_of_order`` (a
                stamp not after the camera's previous one: also a duplicate), ``encoding`` (an
                unsupported encoding) and ``undecodable`` (e.g. a corrupt JPEG); a set keeps its
                other cameras' images (it may be left with none). An image is counted before
                the set it belonged to (or, out of order, the next set) is yielded.

        Raises:
            BagError: a camera has no image topic, an image is malformed (without
                ``skipped``), or a grouping setting is invalid.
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
        try:
            grouper: FrameGrouper[str] = FrameGrouper(
                cameras, slop_ns=slop_ns, queue_size=queue_size,
                partial_timeout_ns=None if complete_only else partial_timeout_ns,
            )
        except SyncError as err:
            msg = f'bag {self.path}: frame sets: {err}'
            raise BagError(msg) from err
        infos: dict[str, Any] = {}

        def decoded(fs: FrameSet[str]) -> FrameSet[str]:
            images = {}
            for cam, (topic, msg) in fs.messages.items():
                try:
                    images[cam] = rgb_from_msg(msg, topic=topic)
                except BagError as err:
                    if skipped is None:
                        raise
                    # The node's kinds (nodes/tracker.py _decode): an encoding it does not take, or bytes it cannot decode.
                    kind = 'encoding' if 'encoding' in str(err) else 'undecodable'
                    counts = skipped.setdefault(cam, {})
                    counts[kind] = counts.get(kind, 0) + 1
            return replace(fs, messages=images, camera_infos={c: infos[c] for c in cameras if c in infos})

        # Sets wait until every camera with a camera_info topic has sent one (a recorder may
        # log an image before its camera_info) or the next image arrives.
        ready: list[FrameSet[str]] = []
        info_cams = set(info_topics.values())
        for item in self.messages([*image_topics, *info_topics]):
            if item.topic in info_topics:
                infos[info_topics[item.topic]] = item.msg
                if ready and info_cams <= infos.keys():
                    yield from (decoded(fs) for fs in ready)
                    ready.clear()
                continue
            yield from (decoded(fs) for fs in ready)
            ready.clear()
            cam = image_topics[item.topic]
            order, sets = grouper.add(cam, time_to_ns(item.msg.header.stamp), (item.topic, item.msg), now_ns=item.stamp_ns)
            if order == 'late' and skipped is not None:
                counts = skipped.setdefault(cam, {})
                counts['out_of_order'] = counts.get('out_of_order', 0) + 1
            ready.extend(sets)
            if ready and info_cams <= infos.keys():
                yield from (decoded(fs) for fs in ready)
                ready.clear()
        yield from (decoded(fs) for fs in [*ready, *grouper.finish()])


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
    queue_size: int = DEFAULT_QUEUE_SIZE,
    slop_ns: int = 0,
    partial_timeout_ns: int = round(DEFAULT_PARTIAL_TIMEOUT_S * 1e9),
) -> Iterator[FrameSet[str]]:
    """Frame sets of a bag; see :meth:`BagReader.iter_frame_sets`."""
    with BagReader(path) as bag:
        yield from bag.iter_frame_sets(cameras, complete_only=complete_only, queue_size=queue_size,
                                       slop_ns=slop_ns, partial_timeout_ns=partial_timeout_ns)
