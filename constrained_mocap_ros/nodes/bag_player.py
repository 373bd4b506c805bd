"""bag_player: replay a rosbag2 (mcap or sqlite3) through rclpy with its original stamps.

Messages are published as the serialized bytes stored in the bag (rclpy publishers
accept ``bytes``), so header stamps and payloads are untouched and nothing is
deserialised. Timing follows the bag's receive timestamps divided by ``rate``.

*Leading latched messages*: every message on a topic offered transient local (latched, e.g.
the bag's ``/mocap/model`` and ``/mocap/rig``) that comes before the first frame-set message
(without flow topics: the latched messages at the very start) is published at once, before
the player waits for subscribers, ``ready`` or ``~/pause``; their publishers keep all of them
for late subscribers. A consumer that needs these descriptions before it can subscribe to the
images or send ``ready`` (a tracker without model/rig parameters) so gets them; the waits
would otherwise stall each other until ``subscriber_timeout``.

Parameters (``--ros-args -p name:=value``; the ``ros2 bag play`` option in brackets), declared
from :class:`~constrained_mocap_ros.pipeline.node_configs.BagPlayerConfig`:
    bag (str): Bag directory (or the .mcap/.db3 file's directory). Required.
    rate (float, > 0): Playback speed factor [--rate]. Default 1.0.
    loop (bool): Start again at the end [--loop]. Default false.
    start_offset (float, s, >= 0): Skip this much of the bag's start [--start-offset].
    start_paused (bool): Wait for ``false`` on ``~/pause`` (std_msgs/Bool) before
        playing [--start-paused]; ``true`` there pauses again.
    topics (str[]): Topics to play; empty = all [--topics].
    remap (str[]): ``from:=to`` topic remappings [--remap]; ``--ros-args -r`` works too.
    clock (bool): Publish rosgraph_msgs/Clock on /clock with the bag time [--clock].
    qos_overrides (str): YAML ``{topic: {reliability, durability, history, depth}}``
        [--qos-profile-overrides-path]; other topics use the bag's offered profiles.
    reliable (bool): Offer reliable QoS on every topic, whatever the bag recorded
        (lossless replay into reliable subscribers; the launcher uses it).
    wait_for_subscribers (int, >= 0): Before playing, wait until every flow topic has
        this many matched subscriptions (``subscriber_timeout`` s at most).
    clock_subscribers (int, >= 0): With ``clock``, also wait for this many /clock
        subscriptions (e.g. the sim-time nodes plus a recorder of /clock), so a short bag's
        clock is not over before they have discovered it.
    ack_topic (str): Flow control: a std_msgs/Header topic on which the consumer
        (the tracker) acknowledges each frame set by its stamp. Empty = none. With it
        the player also waits for a first (``frame_id: ready``) message before playing.
    ack_window (int, >= 1): Frame sets in flight before the player waits for an ack. The
        player groups the flow stamps it publishes as the tracker does
        (:class:`~constrained_mocap_ros.sync.FrameGrouper` with ``flow_slop``); a set is in flight
        from the image that completes it (a set missing an image: from the image that completes
        the next one) until it is acknowledged, so an image a set still needs never waits. Default 2: the player publishes (and the
        tracker decodes) the next set while the tracker tracks one; a tracker in replay mode
        queues them, never drops.
    ack_timeout (float, s): Give up waiting for one ack (logged, counted) after this.
    max_ack_timeouts (int, >= 0): After this many ack timeouts in a row the consumer is taken
        for gone: playback stops with an error and exit status 1 (at most this x ack_timeout s of
        waiting, not forever). Default 3; 0 = never stop.
    flow_topics (str[]): Topics whose header stamps define frame sets; empty = every
        sensor_msgs/Image and CompressedImage topic played.
    flow_slop (float, s, >= 0): The tracker's ``slop``, for grouping the flow stamps into its
        frame sets (a software-synchronised rig stamps each camera's image itself); the launcher
        gives it. Default 0: a frame set is one exact stamp.
    exit_when_done (bool): Exit after the last message (and the last ack). Default true.
    progress_file (str): After each ack write the count of acknowledged frame sets into this
        file (``constrained-mocap run`` shows it as a progress bar). Default '' (none).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Header

from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns
from constrained_mocap_ros.sync import DEFAULT_QUEUE_SIZE, FrameGrouper
from constrained_mocap_ros.nodes.common import (
    NodeError,
    declare_config,
    exit_with,
    message_class,
    ns_to_time,
    qos_from_dict,
    qos_from_rosbags,
    run_node,
    time_to_ns,
)
from constrained_mocap_ros.pipeline.node_configs import BagPlayerConfig
from constrained_mocap_ros.safe_yaml import load_yaml_file

__all__ = ['BagPlayer', 'FrameSetsInFlight', 'main']

_IMAGE_TYPES = ('sensor_msgs/msg/Image', 'sensor_msgs/msg/CompressedImage')
# Ack topic QoS: reliable + transient local, so a 'ready' sent before the player
# joined still arrives.
ACK_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class FrameSetsInFlight:
    """The tracker's frame sets the player has published and not seen acknowledged.

    The flow stamps go, in publishing order, through the tracker's grouping
    (:class:`~constrained_mocap_ros.sync.FrameGrouper` with its slop; partial sets only when a
    newer set completes, as the tracker makes them in replay). Not thread-safe.

    Args:
        keys: The flow topics (one input each).
        slop_ns: The tracker's slop (ns), >= 0.
    """

    #: No timeout: the player's clock says nothing about when the tracker's timeouts fire.
    _NEVER_NS = 2**62

    def __init__(self, keys: list[str], slop_ns: int) -> None:
        self._keys = list(keys)
        self._slop_ns = int(slop_ns)
        self.stamps: set[int] = set()
        self._grouper = self._new_grouper()

    def _new_grouper(self) -> FrameGrouper[str] | None:
        if not self._keys:
            return None  # no flow topics: nothing is paced
        return FrameGrouper(self._keys, slop_ns=self._slop_ns, queue_size=DEFAULT_QUEUE_SIZE,
                            partial_timeout_ns=self._NEVER_NS)

    def __len__(self) -> int:
        """Sets in flight."""
        return len(self.stamps)

    def restart(self) -> None:
        """A new pass over the bag: nothing in flight, nothing grouped."""
        self.stamps.clear()
        self._grouper = self._new_grouper()

    def sent(self, key: str, stamp_ns: int) -> None:
        """A flow message was published; the sets it makes are in flight."""
        if self._grouper is None:
            return
        _, sets = self._grouper.add(key, stamp_ns, None, now_ns=0)
        self.stamps.update(fs.stamp_ns for fs in sets)

    def finish(self) -> None:
        """The last flow message was published: the sets still incomplete are in flight too."""
        if self._grouper is not None:
            self.stamps.update(fs.stamp_ns for fs in self._grouper.finish())

    def acked(self, stamp_ns: int) -> None:
        """The tracker acknowledged the set stamped ``stamp_ns``: it and every older set are done."""
        self.stamps = {s for s in self.stamps if s > stamp_ns}


class PlaybackStalled(NodeError):
    """The consumer stopped acknowledging frame sets (``max_ack_timeouts`` in a row)."""


class BagPlayer(Node):
    """The bag_player node; playback runs in its own thread (see module docstring)."""

    def __init__(self) -> None:
        super().__init__('bag_player')
        cfg = declare_config(self, BagPlayerConfig)
        self.config = cfg
        p = dataclasses.asdict(cfg)
        self.params = p
        if not p['bag']:
            raise NodeError('bag_player: parameter bag is empty; pass --ros-args -p bag:=PATH')
        from rosbags.rosbag2 import Reader, ReaderError

        path = Path(p['bag'])
        if path.is_file():
            path = path.parent
        try:
            self._reader = Reader(path)
            self._reader.open()
        except (ReaderError, OSError) as err:
            msg = f'bag_player: cannot open bag {str(path)!r}: {err}'
            raise NodeError(msg) from err
        remaps = {}
        for item in p['remap']:
            src, sep, dst = item.partition(':=')
            if not sep or not src or not dst:
                msg = f'bag_player: parameter remap entry {item!r} is not from:=to'
                raise NodeError(msg)
            remaps[src] = dst
        overrides = self._load_overrides(p['qos_overrides'])
        wanted = set(p['topics'])
        unknown = wanted - {c.topic for c in self._reader.connections}
        if unknown:
            msg = f'bag_player: topics {sorted(unknown)} are not in bag {str(path)!r}'
            raise NodeError(msg)
        self._connections = []
        for conn in self._reader.connections:
            if wanted and conn.topic not in wanted:
                continue
            try:
                message_class(conn.msgtype)
            except NodeError as err:
                if wanted:
                    raise
                # E.g. tf2_msgs/TFMessage without its Python package: play the rest.
                self.get_logger().warning(f'not playing {conn.topic}: {err}')
                continue
            self._connections.append(conn)
        self._pubs: dict[str, Any] = {}
        self._pub_of_conn: dict[int, Any] = {}
        self._flow_conns: set[int] = set()
        flow = set(p['flow_topics'])
        profiles: dict[str, tuple[Any, QoSProfile]] = {}  # out topic -> (message type, QoS)
        topic_of_conn: dict[int, str] = {}
        for conn in self._connections:
            out_topic = remaps.get(conn.topic, conn.topic)
            if out_topic not in profiles:
                qos = overrides.get(conn.topic) or qos_from_rosbags(conn.ext.offered_qos_profiles)
                if p['reliable']:
                    qos.reliability = ReliabilityPolicy.RELIABLE
                profiles[out_topic] = (message_class(conn.msgtype), qos)
            topic_of_conn[conn.id] = out_topic
            if (conn.topic in flow) if flow else conn.msgtype in _IMAGE_TYPES:
                self._flow_conns.add(conn.id)
        self._start_ns = self._reader.start_time + int(float(p['start_offset']) * 1e9)
        latched = {c.id for c in self._connections if profiles[topic_of_conn[c.id]][1].durability
                   == DurabilityPolicy.TRANSIENT_LOCAL}
        #: The leading latched messages as (position in the first pass, connection, raw bytes).
        self._leading = self._leading_latched(latched)
        for out_topic, (cls, qos) in profiles.items():
            kept = sum(1 for _, c, _ in self._leading if topic_of_conn[c.id] == out_topic)
            qos.depth = max(qos.depth, kept)  # a late subscriber gets every one of them
            self._pubs[out_topic] = self.create_publisher(cls, out_topic, qos)
        for conn_id, out_topic in topic_of_conn.items():
            self._pub_of_conn[conn_id] = self._pubs[out_topic]
        self._clock_pub = self.create_publisher(Clock, '/clock', 10) if p['clock'] else None
        self._paused = threading.Event()
        if p['start_paused']:
            self._paused.set()
        self.create_subscription(Bool, '~/pause', self._on_pause, 10)
        self._ack_lock = threading.Condition()
        self._in_flight = FrameSetsInFlight(
            sorted({c.topic for c in self._connections if c.id in self._flow_conns}),
            round(float(p['flow_slop']) * 1e9),
        )
        self._ready = not p['ack_topic']
        if p['ack_topic']:
            self.create_subscription(Header, p['ack_topic'], self._on_ack, ACK_QOS)
        self.published = 0
        self.acknowledged = 0
        self._warn_progress = True  # warn once about an unwritable progress_file
        self.ack_timeouts = 0
        self._ack_timeouts_in_a_row = 0
        self.done = threading.Event()
        self.exit_status = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play_guarded, name='bag_player', daemon=True)
        self._thread.start()

    def _leading_latched(self, latched: set[int]) -> list[tuple[int, Any, bytes]]:
        """Messages of ``latched`` connections before the first flow message (see module docstring).

        Without flow connections only the latched messages at the very start count.

        Returns:
            ``(position in the first pass, connection, raw CDR bytes)`` per message, in bag order.
        """
        out = []
        if not latched:
            return out
        messages = self._reader.messages(connections=self._connections, start=self._start_ns)
        for index, (conn, _, raw) in enumerate(messages):
            if conn.id in self._flow_conns or (not self._flow_conns and conn.id not in latched):
                break
            if conn.id in latched:
                out.append((index, conn, bytes(raw)))
        return out

    # ------------------------------------------------------------------ callbacks
    def _load_overrides(self, filename: str) -> dict[str, QoSProfile]:
        if not filename:
            return {}
        data = load_yaml_file(filename, what='bag_player qos_overrides', error=NodeError) or {}
        if not isinstance(data, dict):
            msg = f'bag_player: qos_overrides {filename!r} is not a mapping of topic -> profile'
            raise NodeError(msg)
        return {str(t): qos_from_dict(e or {}, where=f'{filename}: {t}') for t, e in data.items()}

    def _on_pause(self, msg: Bool) -> None:
        if msg.data:
            self._paused.set()
        else:
            self._paused.clear()
        self.get_logger().info('paused' if msg.data else 'resumed')

    def _on_ack(self, msg: Header) -> None:
        with self._ack_lock:
            self._ready = True  # a consumer that acknowledges is ready
            if msg.frame_id != 'ready':
                stamp = time_to_ns(msg.stamp)
                self._in_flight.acked(stamp)
                self.acknowledged += 1
                self._ack_timeouts_in_a_row = 0
            self._ack_lock.notify_all()
        if msg.frame_id != 'ready' and self.config.progress_file:
            self._write_progress(self.acknowledged)

    def _write_progress(self, count: int) -> None:
        """Replace ``progress_file`` with ``count`` (atomically: a reader never sees half a number)."""
        path = Path(self.config.progress_file)
        tmp = path.with_name(f'{path.name}.tmp')
        try:
            tmp.write_text(f'{count}\n', encoding='utf-8')
            tmp.replace(path)
        except OSError as err:
            if self._warn_progress:
                self.get_logger().warning(f'cannot write progress_file {str(path)!r}: {err}')
                self._warn_progress = False

    # ------------------------------------------------------------------ playback
    def _play_guarded(self) -> None:
        try:
            self._play()
        except PlaybackStalled as err:
            self.get_logger().error(str(err))
            self.exit_status = 1
        except Exception as err:  # noqa: BLE001 - the thread must report, not vanish
            if self._stop.is_set() or not self.context.ok():
                return  # interrupted (SIGINT/SIGTERM): publishing fails, that is no error
            self.get_logger().fatal(f'playback failed: {err!r}')
            self.exit_status = 1
        finally:
            if self.exit_status or self.params['exit_when_done']:
                self.done.set()

    def _wait_start(self) -> None:
        p = self.params
        deadline = time.monotonic() + float(p['subscriber_timeout'])
        need = int(p['wait_for_subscribers'])
        flow_pubs = {id(self._pub_of_conn[c]): self._pub_of_conn[c] for c in self._flow_conns}.values()
        clock_need = int(p['clock_subscribers']) if self._clock_pub is not None else 0
        while (need or clock_need) and not self._stop.is_set():
            counts = [pub.get_subscription_count() for pub in flow_pubs]
            clock_count = self._clock_pub.get_subscription_count() if clock_need else 0
            if all(n >= need for n in counts) and clock_count >= clock_need:
                break
            if time.monotonic() > deadline:
                self.get_logger().warning(f'playing without {need} subscribers on every flow topic: {counts}')
                break
            time.sleep(0.02)
        with self._ack_lock:
            while not self._ready and not self._stop.is_set():
                if not self._ack_lock.wait(timeout=max(0.0, deadline - time.monotonic())) and (
                    time.monotonic() > deadline
                ):
                    self.get_logger().warning(f'no ready message on {p["ack_topic"]}; playing anyway')
                    break
        if self._paused.is_set():
            self.get_logger().info('start paused: publish false on ~/pause to play')

    def _wait_window(self, topic: str, stamp: int) -> None:
        """Block while ``ack_window`` frame sets are in flight, then count this flow message (flow control)."""
        p = self.params
        if not p['ack_topic']:
            return
        with self._ack_lock:
            deadline = time.monotonic() + float(p['ack_timeout'])
            while len(self._in_flight) >= int(p['ack_window']) and not self._stop.is_set():
                left = deadline - time.monotonic()
                if left <= 0:
                    self.ack_timeouts += 1
                    self._ack_timeouts_in_a_row += 1
                    limit = int(p['max_ack_timeouts'])
                    if limit and self._ack_timeouts_in_a_row >= limit:
                        msg = (f'no ack on {p["ack_topic"]} for {limit} x {p["ack_timeout"]} s: the consumer '
                               f'is gone; stopped before the end of the bag after {self.published} messages')
                        raise PlaybackStalled(msg)
                    self.get_logger().warning(
                        f'no ack for frame sets {sorted(self._in_flight.stamps)} within {p["ack_timeout"]} s; going on'
                    )
                    self._in_flight.stamps.clear()
                    break
                self._ack_lock.wait(timeout=left)
            self._in_flight.sent(topic, stamp)

    def _drain(self) -> None:
        p = self.params
        if p['ack_topic']:
            deadline = time.monotonic() + float(p['ack_timeout'])
            with self._ack_lock:
                self._in_flight.finish()
                while self._in_flight and time.monotonic() < deadline and not self._stop.is_set():
                    self._ack_lock.wait(timeout=0.05)
                if self._in_flight:
                    self.ack_timeouts += 1
                    self.get_logger().warning(f'frame sets {sorted(self._in_flight.stamps)} never acknowledged')
        for pub in self._pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5.0))

    def _play(self) -> None:
        p = self.params
        rate = float(p['rate'])
        # The descriptions first: a consumer may need them before it subscribes or says ready.
        for _, conn, raw in self._leading:
            self._pub_of_conn[conn.id].publish(raw)
            self.published += 1
        if self._leading:
            topics = sorted({c.topic for _, c, _ in self._leading})
            self.get_logger().info(f'published {len(self._leading)} leading latched messages on {topics}')
        skip = {index for index, _, _ in self._leading}  # already published (first pass only)
        self._wait_start()
        start = self._start_ns
        while not self._stop.is_set():
            with self._ack_lock:
                self._in_flight.restart()
            wall0: float | None = None
            bag0 = start
            messages = self._reader.messages(connections=self._connections, start=start)
            for index, (conn, bag_ns, raw) in enumerate(messages):
                if self._stop.is_set():
                    return
                if index in skip:
                    continue
                pause_began = None
                while self._paused.is_set() and not self._stop.is_set():
                    pause_began = pause_began or time.monotonic()
                    time.sleep(0.02)
                if wall0 is None:
                    wall0 = time.monotonic()
                if pause_began is not None:
                    wall0 += time.monotonic() - pause_began
                delay = wall0 + (bag_ns - bag0) / 1e9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if conn.id in self._flow_conns:
                    try:
                        stamp = header_stamp_ns(raw)
                    except MsgconvError as err:
                        self.get_logger().warning(f'{conn.topic}: {err}; not paced')
                    else:
                        waited = time.monotonic()
                        self._wait_window(conn.topic, stamp)
                        # Time spent waiting for the consumer shifts the schedule.
                        wall0 += time.monotonic() - waited
                if self._clock_pub is not None:
                    self._clock_pub.publish(Clock(clock=ns_to_time(bag_ns)))
                self._pub_of_conn[conn.id].publish(bytes(raw))
                self.published += 1
            skip = set()
            if not p['loop']:
                break
        self._drain()
        self.get_logger().info(f'played {self.published} messages ({self.ack_timeouts} ack timeouts)')

    def close(self) -> None:
        """Stop playback and close the bag."""
        self._stop.set()
        with self._ack_lock:
            self._ack_lock.notify_all()
        self._thread.join(timeout=2.0)
        self._reader.close()


def main(args: list[str] | None = None) -> None:
    """Console entry point ``bag_player``."""
    exit_with(run_node(BagPlayer, args))


if __name__ == '__main__':
    main()
