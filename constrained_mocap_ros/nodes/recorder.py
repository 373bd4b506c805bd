"""recorder: record selected topics into a rosbag2 with rosbags, flushing safely on shutdown.

Each topic is subscribed *raw* (serialized bytes, nothing deserialised) once a
publisher of it is discovered, with a QoS adapted to the publishers like
``ros2 bag record`` does (reliable / transient-local only if every publisher offers
it); the offered profiles go into the bag's metadata. TF-like topics (the tracker's
geometry_msgs/TransformStamped streams) are written as tf2_msgs/TFMessage on ``/tf``,
one TFMessage per header stamp, so bag viewers show the skeleton; the latched camera
transforms (``tf_static_topics``) likewise as one latched TFMessage on ``/tf_static``.

Bag times (``log_time``): with ``header`` (default) a message's bag time is its header stamp
(the frame-set stamp for the tracker's outputs), so ``ros2 bag play`` of the recording next to
the image bag keeps the body in step with the images. Latched topics, messages without a
header (std_msgs/String) and ``node_clock_topics`` (/diagnostics, stamped by a node's clock)
get the bag time of the last header-stamped message; those arriving before the first one are
written with it. ``receive`` stamps every message with the recorder's clock on arrival, as
``ros2 bag record`` does.

Every received message is handed to the writer in its callback; SIGINT/SIGTERM end the
spin and :meth:`Recorder.close` writes the pending TF group and closes the bag.

Parameters (declared from :class:`~constrained_mocap_ros.pipeline.node_configs.RecorderConfig`):
    output (str): Bag directory to create (must not exist). Required.
    storage (str): ``mcap`` or ``sqlite3``. Default ``mcap``.
    topics (str[]): Topics to record, ``name`` or ``name:pkg/msg/Type``. Required.
    tf_topics (str[]): Topics of TransformStamped written to ``/tf`` as TFMessage
        instead of themselves. Default ``['/mocap/tf']``.
    tf_output (str): Topic of the TFMessages in the bag. Default ``/tf``.
    tf_static_topics (str[]), tf_static_output (str): the same for the latched camera
        transforms. Default ``['/mocap/tf_static']`` -> ``/tf_static``.
    log_time (str): ``header`` or ``receive`` (see above). Default ``header``.
    node_clock_topics (str[]): Topics whose header stamps are a node's clock. Default ``['/diagnostics']``.
    discovery_period (float, s): How often to look for publishers of missing topics.
    flush_period (float, s): Checkpoint interval: the bag is made durable (MCAP chunk written and
        flushed / sqlite3 committed, metadata.yaml rewritten) at least this often while messages
        come. A recorder killed with SIGKILL loses at most about this much; its sqlite3 bag opens
        as it is, its MCAP bag after ``constrained-mocap reindex BAG`` (bag.crash_safe; checkpoints
        do not fsync, so a power cut can lose more). Default 1.0.
    receive_log (str): File appended to without buffering (it survives SIGKILL): ``R receive_ns topic n crc32``
        per received message (system clock, the n-th of its topic, CRC-32 of its serialized bytes),
        ``C done_ns durable`` per checkpoint (messages durable in the bag) and ``L ns topic total``
        per transport loss; tells delivery from recording. Default '' (none).
    diagnostics_period (float, s): Period of the ``recorder`` status on /diagnostics (published once
        messages were lost in transport). Default 1.0.

Messages lost in transport: a publisher's history overwrote them before this process took them
(a recorder starved of CPU for longer than the publisher's depth covers). The middleware reports
them (the subscription's ``message_lost`` event); they are counted per topic, logged, written to
the receive_log, and reported on /diagnostics (a WARN ``recorder`` status every ``diagnostics_period``
once something was lost; nothing before) and in the closing summary, never silent.
"""

from __future__ import annotations

import os
import queue
import threading
import time
import zlib
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from constrained_mocap_ros.bag.topics import ROS_DIAGNOSTICS_TOPIC
from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns, message_stamp_ns, stamp_layout
from constrained_mocap_ros.nodes.common import (
    NodeError,
    closing_logger,
    declare_config,
    exit_with,
    message_class,
    qos_to_rosbags,
    run_node,
)
from constrained_mocap_ros.pipeline import diagnostics as diag
from constrained_mocap_ros.pipeline.node_configs import RecorderConfig
from constrained_mocap_ros.pipeline.results import serialized

__all__ = ['Recorder', 'main']

TF_TYPE = 'geometry_msgs/msg/TransformStamped'
TFMESSAGE_TYPE = 'tf2_msgs/msg/TFMessage'


class ReceiveLog:
    """The ``receive_log`` file: lines appended with one ``write`` each (O_APPEND, no user-space buffer)."""

    def __init__(self, path: str) -> None:
        try:
            self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as err:
            msg = f'recorder: parameter receive_log {path!r}: cannot open: {err.strerror}'
            raise NodeError(msg) from err

    def line(self, text: str) -> None:
        os.write(self._fd, (text + '\n').encode())

    def close(self) -> None:
        os.close(self._fd)


class _BagThread:
    """Owns the rosbags Writer in one thread (sqlite3 objects are bound to their thread).

    Callbacks only enqueue; the unbounded queue never drops, and :meth:`close` writes
    everything enqueued before it.
    """

    def __init__(self, path: Path, plugin: Any, typestore: Any, writer_error: type[Exception],
                 flush_period: float = 1.0, receive_log: ReceiveLog | None = None) -> None:
        from rosbags.rosbag2 import Writer

        from constrained_mocap_ros.bag.crash_safe import checkpoint, prepare

        self._queue: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self._typestore = typestore
        self._conns: dict[str, Any] = {}
        self._error: BaseException | None = None
        #: Messages durable in the bag at the last checkpoint (read by the diagnostics).
        self.durable = 0
        opened = threading.Event()

        def run() -> None:
            try:
                writer = Writer(path, version=9, storage_plugin=plugin)
                writer.open()
                prepare(writer)
            except (writer_error, OSError) as err:
                self._error = err
                opened.set()
                return
            opened.set()
            last_checkpoint = time.monotonic()
            dirty = False

            def make_durable() -> None:
                nonlocal last_checkpoint, dirty
                checkpoint(writer)  # a kill -9 from here on loses only what comes after (bag.crash_safe)
                last_checkpoint, dirty = time.monotonic(), False
                self.durable = sum(writer.counts.values())
                if receive_log is not None:
                    receive_log.line(f'C {time.time_ns()} {self.durable}')

            try:
                while True:
                    # Wake when the next checkpoint is due, not a whole period after the last message:
                    # a stream that stops right after a checkpoint is durable flush_period later.
                    due = last_checkpoint + flush_period - time.monotonic() if dirty else flush_period
                    try:
                        item = self._queue.get(timeout=max(due, 0.0))
                    except queue.Empty:
                        item = ('idle',)
                    if dirty and time.monotonic() - last_checkpoint >= flush_period:
                        make_durable()
                    if item[0] == 'idle':
                        continue
                    dirty = True
                    if item[0] == 'close':
                        break
                    if item[0] == 'add':
                        _, topic, msgtype, offered = item
                        self._conns[topic] = writer.add_connection(
                            topic, msgtype, typestore=self._typestore, offered_qos_profiles=offered
                        )
                        # At once, while the subscription is still being made: the metadata names the
                        # topic, and the first checkpoint's one-time work is done before messages come.
                        make_durable()
                    else:
                        _, topic, stamp, raw = item
                        writer.write(self._conns[topic], stamp, raw)
            finally:
                writer.close()

        self._thread = threading.Thread(target=run, name='bag_writer', daemon=False)
        self._thread.start()
        opened.wait()
        if self._error is not None:
            msg = f'recorder: cannot create bag {str(path)!r}: {self._error}'
            raise NodeError(msg) from self._error

    def add_connection(self, topic: str, msgtype: str, offered: list[Any]) -> None:
        # Not waited for: the topic is subscribed at once (a volatile topic's messages before the
        # subscription are lost); its messages queue behind the connection.
        self._queue.put(('add', topic, msgtype, offered))

    def write(self, topic: str, stamp_ns: int, raw: bytes) -> None:
        self._queue.put(('write', topic, stamp_ns, raw))

    def close(self) -> None:
        self._queue.put(('close',))
        self._thread.join()


class Recorder(Node):
    """The recorder node (see module docstring)."""

    #: Its callbacks only hand messages to the bag thread, so one events-executor thread serves them:
    #: a tenth of the MultiThreadedExecutor's CPU, which on a starved machine made its callbacks late.
    EXECUTOR = 'events'

    def __init__(self) -> None:
        super().__init__('recorder')
        cfg = declare_config(self, RecorderConfig)
        self.output = cfg.output
        storage = cfg.storage
        topics = list(cfg.topics)
        #: TransformStamped topic -> the TFMessage topic it is written to.
        self.tf_outputs = {**{t: cfg.tf_output for t in cfg.tf_topics},
                           **{t: cfg.tf_static_output for t in cfg.tf_static_topics}}
        self.tf_output = cfg.tf_output
        self._static_outputs = {cfg.tf_static_output}
        self.log_time = cfg.log_time
        self._node_clock_topics = set(cfg.node_clock_topics)
        period = cfg.discovery_period
        self._flush_period = cfg.flush_period
        if not self.output:
            raise NodeError('recorder: parameter output is empty; pass --ros-args -p output:=DIR')
        if not topics:
            raise NodeError('recorder: parameter topics is empty')
        from rosbags.rosbag2 import StoragePlugin, WriterError
        from rosbags.typesys import Stores, get_typestore

        plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._wanted: dict[str, str | None] = {}
        for item in topics:
            name, _, msgtype = item.partition(':')
            self._wanted[name] = msgtype or None
        self._receive_log = ReceiveLog(cfg.receive_log) if cfg.receive_log else None
        self._received: dict[str, int] = {}
        self._writer = _BagThread(Path(self.output), plugins[storage], self._typestore, WriterError,
                                  flush_period=cfg.flush_period, receive_log=self._receive_log)
        self._lock = threading.Lock()
        self._connections: dict[str, Any] = {}
        self._subs: dict[str, Any] = {}
        #: Per TFMessage topic: the group being collected, (header stamp, receive time, transforms).
        self._tf_pending: dict[str, tuple[int, int, list[Any]]] = {}
        #: Per recorded topic whose header stamp is its bag time: the stamp layout (msgconv.stamp_layout).
        self._stamped: dict[str, str] = {}
        #: The last header stamp written (ns), the bag time of unstamped and latched messages.
        self._last_stamp: int | None = None
        #: (bag topic, bytes) received before the first header stamp.
        self._held: list[tuple[str, bytes]] = []
        self._closed = False
        #: Messages received per recorded topic.
        self.counts: dict[str, int] = {}
        #: Messages the middleware reported lost before this process took them, per topic.
        self.lost: dict[str, int] = {}
        self._pub_diag = self.create_publisher(DiagnosticArray, ROS_DIAGNOSTICS_TOPIC, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(period), self._discover, clock=steady)
        self.create_timer(cfg.diagnostics_period, self._publish_diagnostics, clock=steady)
        self._discover()

    # ------------------------------------------------------------------ discovery
    def _discover(self) -> None:
        for topic, given in self._wanted.items():
            if topic in self._subs:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = given or infos[0].topic_type
            qos = QoSProfile(
                depth=max([i.qos_profile.depth for i in infos] + [100]),
                history=HistoryPolicy.KEEP_LAST,
                reliability=ReliabilityPolicy.RELIABLE
                if all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
                else DurabilityPolicy.VOLATILE,
            )
            try:
                cls = message_class(msgtype)
            except NodeError as err:
                self.get_logger().error(f'{topic}: {err}; not recorded')
                self._subs[topic] = None
                continue
            offered = [qos_to_rosbags(i.qos_profile) for i in infos]
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            with self._lock:
                if topic in self.tf_outputs and msgtype == TF_TYPE:
                    output = self.tf_outputs[topic]
                    if output not in self._connections:
                        self._writer.add_connection(output, TFMESSAGE_TYPE, offered)
                        self._connections[output] = output
                    if not latched:
                        self._stamped[output] = 'tf'
                    callback = self._tf_callback(topic, output)
                else:
                    self._writer.add_connection(topic, msgtype, offered)
                    self._connections[topic] = topic
                    layout = stamp_layout(msgtype, self._typestore.fielddefs)
                    if layout is not None and not latched and topic not in self._node_clock_topics:
                        self._stamped[topic] = layout
                    callback = self._callback(topic)
            self.counts[topic] = 0
            self.lost[topic] = 0
            events = SubscriptionEventCallbacks(message_lost=self._lost_callback(topic))
            self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True, event_callbacks=events)
            self.get_logger().info(f'recording {topic} ({msgtype})')

    @property
    def subscribed(self) -> bool:
        """Whether every wanted topic has a subscription."""
        return all(topic in self._subs for topic in self._wanted)

    # ------------------------------------------------------------------ writing
    def _log_receive(self, topic: str, raw: bytes) -> None:
        """The ``receive_log`` line of a message of ``topic`` arriving now (caller holds the lock)."""
        if self._receive_log is not None:
            n = self._received[topic] = self._received.get(topic, 0) + 1
            self._receive_log.line(f'R {time.time_ns()} {topic} {n} {zlib.crc32(raw)}')

    def _lost_callback(self, topic: str) -> Any:
        def lost(info: Any) -> None:
            change = int(info.total_count_change)
            if change <= 0:
                return
            with self._lock:
                self.lost[topic] = self.lost.get(topic, 0) + change
                total = self.lost[topic]
                if self._receive_log is not None and not self._closed:
                    self._receive_log.line(f'L {time.time_ns()} {topic} {total}')
            self.get_logger().warning(
                f'{topic}: {change} messages lost in transport before the recorder took them ({total} so far); '
                'the publisher\'s history overwrote them while this process was behind')

        return lost

    def _publish_diagnostics(self) -> None:
        with self._lock:
            if self._closed:
                return
            counts, lost = dict(self.counts), dict(self.lost)
        values = {'durable': str(self._writer.durable), 'flush_period_s': str(self._flush_period)}
        for topic in counts:
            values[f'received {topic}'] = str(counts[topic])
            values[f'lost {topic}'] = str(lost.get(topic, 0))
        total_lost = sum(lost.values())
        if not total_lost:
            # Nothing to report: the recorder's own status would be recorded amid the topics it records
            # (a latched burst, a node's diagnostics); it appears once something was lost.
            return
        worst = ', '.join(f'{t}: {n}' for t, n in lost.items() if n)
        message = f'{total_lost} messages lost in transport ({worst})'
        status = diag.diagnostic_status(diag.WARN, 'recorder', message, 'constrained_mocap_ros', values)
        self._pub_diag.publish(serialized(diag.diagnostic_array(self.get_clock().now().nanoseconds, [status])))

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _log_time(self, topic: str, raw: bytes, stamp_ns: int | None = None) -> int | None:
        """Bag time of a message on bag topic ``topic`` (see the module docstring); None = hold it.

        ``stamp_ns``: its header stamp when the caller read it already. Caller holds the lock.
        """
        if self.log_time == 'receive':
            return self._now_ns()
        layout = self._stamped.get(topic)
        if stamp_ns is None and layout is not None and layout != 'tf':
            try:
                stamp_ns = message_stamp_ns(raw, layout)
            except MsgconvError:
                stamp_ns = None
        if layout is not None and stamp_ns is not None:
            self._last_stamp = stamp_ns
            return stamp_ns
        return self._last_stamp

    def _write(self, topic: str, raw: bytes, log_ns: int | None) -> None:
        """Write (or, without a bag time yet, hold) one message; caller holds the lock.

        The latched camera transforms come in one burst before any result: a message of another
        topic ends it, so their TFMessage is written first.
        """
        if topic not in self._static_outputs:
            for output in [o for o in self._tf_pending if o in self._static_outputs]:
                self._flush_tf(output)
        if log_ns is None:
            self._held.append((topic, raw))
            return
        for held_topic, held_raw in self._held:
            self._writer.write(held_topic, log_ns, held_raw)
        self._held.clear()
        self._writer.write(topic, log_ns, raw)

    def _callback(self, topic: str) -> Any:
        def write(raw: bytes) -> None:
            with self._lock:
                if self._closed:
                    return
                self._log_receive(topic, raw)
                conn = self._connections[topic]
                self._write(conn, raw, self._log_time(conn, raw))
                self.counts[topic] += 1

        return write

    def _tf_callback(self, topic: str, output: str) -> Any:
        def collect(raw: bytes) -> None:
            try:
                stamp = header_stamp_ns(raw)
                transform = self._typestore.deserialize_cdr(raw, TF_TYPE)
            except (MsgconvError, Exception) as err:  # noqa: BLE001 - a bad message must not stop recording
                self.get_logger().warning(f'{topic}: cannot read TransformStamped: {err}')
                return
            with self._lock:
                if self._closed:
                    return
                self._log_receive(topic, raw)
                self.counts[topic] += 1
                pending = self._tf_pending.get(output)
                if pending is not None and pending[0] != stamp:
                    self._flush_tf(output)
                    pending = None
                if pending is None:
                    pending = self._tf_pending[output] = (stamp, self._now_ns(), [])
                pending[2].append(transform)

        return collect

    def _flush_tf(self, output: str) -> None:
        """Write the pending TF group of ``output`` as one TFMessage (caller holds the lock)."""
        pending = self._tf_pending.pop(output, None)
        if pending is None:
            return
        stamp, received_ns, transforms = pending
        cls = self._typestore.types[TFMESSAGE_TYPE]
        raw = self._typestore.serialize_cdr(cls(transforms=transforms), TFMESSAGE_TYPE)
        log_ns = received_ns if self.log_time == 'receive' else self._log_time(output, raw, stamp)
        self._write(self._connections[output], raw, log_ns)

    def close(self) -> None:
        """Write what is pending and close the bag (idempotent)."""
        with self._lock:
            if self._closed:
                return
            for output in list(self._tf_pending):
                self._flush_tf(output)
            for topic, raw in self._held:  # no header stamp ever arrived: the time of arrival is all there is
                self._writer.write(topic, self._now_ns(), raw)
            self._held.clear()
            self._closed = True
            self._writer.close()
            if self._receive_log is not None:
                self._receive_log.close()
        total = sum(self.counts.values())
        log = closing_logger(self)
        log.info(f'wrote {total} messages to {self.output}: {self.counts}')
        if any(self.lost.values()):
            log.warning(f'lost in transport before the recorder took them: {self.lost}')


def main(args: list[str] | None = None) -> None:
    """Console entry point ``recorder``."""
    exit_with(run_node(Recorder, args))


if __name__ == '__main__':
    main()
