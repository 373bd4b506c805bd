"""keypoint_detector: 2D keypoints of the cameras' images in their own process, off the tracker's hot path.

Subscribes ``<camera>/image_raw`` (``compressed``: ``<camera>/image_raw/compressed``) of every
camera in ``cameras``, groups the images into frame sets (:class:`~constrained_mocap_ros.sync.FrameGrouper`,
``slop``/``partial_timeout`` as the tracker's) and publishes, for every image of every set, one
``/<camera>/keypoints`` (geometry_msgs/PolygonStamped, :mod:`constrained_mocap_ros.keypoints.message`:
``x, y`` = u, v px, ``z`` = confidence, ``P x K`` points, header = the image's stamp and
``<camera>_optical``): the people the ``source`` finds on every ``every_k``-th set, no points on the
others (so the tracker, which holds a set for its keypoints up to its ``keypoint_timeout``, does not
wait for them). The detection runs on a worker thread; in ``mode: live`` only the newest due set
waits for it (an older waiting one is answered empty and counted ``sets_busy``), in ``replay``
every due set is detected in order.

An image that cannot be decoded is logged (throttled), counted (``images_unusable``) and answered
with an empty message; a failing detection likewise (``detector_failures``). /diagnostics
(diagnostic_msgs/DiagnosticArray) carries the counters, the keypoint set and the detection time
per image (median, p95); WARN with the last problem when images were unusable or detections failed.

Parameters: :class:`~constrained_mocap_ros.pipeline.node_configs.KeypointDetectorConfig`.
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image

from constrained_mocap_ros.bag.topics import ROS_DIAGNOSTICS_TOPIC, image_topic, keypoints_topic
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.keypoints.message import keypoints_to_cdr
from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns
from constrained_mocap_ros.nodes.common import NodeError, closing_logger, declare_config, exit_with, run_node
from constrained_mocap_ros.pipeline import diagnostics as diag
from constrained_mocap_ros.pipeline.keypoint_detection import FrameSetDetector, decode_image, detector_source
from constrained_mocap_ros.pipeline.node_configs import KeypointDetectorConfig
from constrained_mocap_ros.pipeline.results import serialized
from constrained_mocap_ros.sync import FrameGrouper, FrameSet

__all__ = ['KeypointDetectorNode', 'main']


class KeypointDetectorNode(Node):
    """The keypoint_detector node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('keypoint_detector')
        cfg = self.cfg = declare_config(self, KeypointDetectorConfig)
        try:
            source = detector_source(cfg.source, cfg.cameras, description_bag=cfg.description_bag,
                                     keypoint_set=cfg.keypoint_set)
            self.detector = FrameSetDetector(source, cfg.every_k)
            set_name = self.detector.keypoint_set.name
        except MocapError as err:
            raise NodeError(f'keypoint_detector: {err}' if not str(err).startswith('keypoint_detector') else str(err)) from err
        self._lock = threading.Lock()
        self._grouper: FrameGrouper[str] = FrameGrouper(
            cfg.cameras, slop_ns=int(round(cfg.slop * 1e9)), queue_size=cfg.queue_size,
            partial_timeout_ns=int(round(cfg.partial_timeout * 1e9)) if cfg.partial_timeout > 0 else None)
        self._due: collections.deque[tuple[int, FrameSet[str]]] = collections.deque()
        self._cv = threading.Condition()
        self._stop = threading.Event()
        self._last_problem = ''
        self._log_times: dict[str, float] = {}
        qos = (QoSProfile(depth=max(10, cfg.queue_size), reliability=ReliabilityPolicy.RELIABLE)
               if cfg.image_reliability == 'reliable' else qos_profile_sensor_data)
        # The keypoints are small: reliable, deep enough for a replay burst.
        kp_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._pubs = {name: self.create_publisher(PolygonStamped, keypoints_topic(name), kp_qos) for name in cfg.cameras}
        for name in cfg.cameras:
            self.create_subscription(CompressedImage if cfg.compressed else Image,
                                     image_topic(name, compressed=cfg.compressed), self._image_callback(name), qos,
                                     raw=True)
        self.pub_diag = self.create_publisher(DiagnosticArray, ROS_DIAGNOSTICS_TOPIC, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        timers = MutuallyExclusiveCallbackGroup()
        self.create_timer(cfg.diagnostics_period, self._publish_diagnostics, clock=steady, callback_group=timers)
        if cfg.partial_timeout > 0:
            self.create_timer(max(0.005, cfg.partial_timeout / 4), self._poll, clock=steady, callback_group=timers)
        self._worker = threading.Thread(target=self._work_loop, name='keypoint_detector', daemon=True)
        self._worker.start()
        self.get_logger().info(
            f'detecting {set_name} keypoints ({cfg.source}) of cameras {list(cfg.cameras)} on every '
            f'{cfg.every_k}. frame set (mode {cfg.mode}); publishing /<camera>/keypoints')

    # ------------------------------------------------------------------ input
    def _throttled(self, key: str, period: float = 2.0) -> bool:
        now = time.monotonic()
        if now - self._log_times.get(key, -1e9) >= period:
            self._log_times[key] = now
            return True
        return False

    def _image_callback(self, name: str) -> Any:
        def on_image(raw: bytes) -> None:
            try:
                stamp = header_stamp_ns(raw)
            except MsgconvError as err:
                self._problem(f'{name}/unreadable', f'{image_topic(name, compressed=self.cfg.compressed)}: '
                              f'dropped an unreadable image message: {err}')
                return
            with self._lock:
                _, sets = self._grouper.add(name, stamp, raw, now_ns=time.monotonic_ns())
            self._take(sets)

        return on_image

    def _poll(self) -> None:
        with self._lock:
            sets = self._grouper.poll(time.monotonic_ns())
        self._take(sets)

    def _take(self, sets: list[FrameSet[str]]) -> None:
        for frame_set in sets:
            index, due = self.detector.due()
            if not due:
                self._answer_empty(frame_set)
                continue
            with self._cv:
                if self.cfg.mode == 'live':
                    while self._due:  # busy: the newer set replaces the waiting one
                        _, old = self._due.popleft()
                        self.detector.counters['sets_busy'] += 1
                        self._answer_empty(old)
                self._due.append((index, frame_set))
                self._cv.notify()

    def _answer_empty(self, frame_set: FrameSet[str]) -> None:
        for name, stamp in frame_set.stamps.items():
            self._pubs[name].publish(keypoints_to_cdr(self._nobody(), stamp, f'{name}_optical'))

    def _nobody(self) -> Any:
        import numpy as np

        return np.zeros((0, len(self.detector.keypoint_set), 3))

    def _problem(self, key: str, text: str) -> None:
        self._last_problem = text
        if self._throttled(key):
            self.get_logger().error(text)

    # ------------------------------------------------------------------ worker
    def _work_loop(self) -> None:
        while not self._stop.is_set():
            with self._cv:
                while not self._due and not self._stop.is_set():
                    self._cv.wait(timeout=0.1)
                if self._stop.is_set():
                    return
                index, frame_set = self._due.popleft()
            try:
                self._detect(index, frame_set)
            except Exception as err:  # noqa: BLE001 - survive anything one frame set does
                if self._stop.is_set() or not self.context.ok():
                    return
                self.detector.counters['detector_failures'] += 1
                self._problem('set', f'frame set {frame_set.stamp_ns}: {err!r}')

    def _detect(self, index: int, frame_set: FrameSet[str]) -> None:
        images = {}
        for name, raw in frame_set.messages.items():
            topic = image_topic(name, compressed=self.cfg.compressed)
            try:
                images[name] = decode_image(raw, compressed=self.cfg.compressed, topic=topic)
            except MocapError as err:
                self.detector.counters['images_unusable'] += 1
                self._problem(f'{name}/image', f'{err}; answered with no keypoints')
                images[name] = None
        people, problems = self.detector.detect(index, frame_set.stamp_ns, images)
        for problem in problems:
            self._problem(f'detect/{problem.partition(":")[0]}', problem)
        for name, found in people.items():
            self._pubs[name].publish(keypoints_to_cdr(found, frame_set.stamps[name], f'{name}_optical'))

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        values = self.detector.values()
        values['waiting_sets'] = str(len(self._due))
        values['last_problem'] = self._last_problem or 'none'
        c = self.detector.counters
        bad = c.get('images_unusable', 0) + c.get('detector_failures', 0)
        level = diag.WARN if bad else diag.OK
        message = (f'{c.get("images_unusable", 0)} images unusable, {c.get("detector_failures", 0)} detections failed: '
                   f'{self._last_problem}') if bad else 'ok'
        status = diag.diagnostic_status(level, 'keypoint_detector', message, 'constrained_mocap_ros', values)
        self.pub_diag.publish(serialized(diag.diagnostic_array(self.get_clock().now().nanoseconds, [status])))

    def close(self) -> None:
        """Stop the worker and log the totals."""
        self._stop.set()
        with self._cv:
            self._cv.notify_all()
        self._worker.join(timeout=10.0)
        closing_logger(self).info(f'keypoint_detector totals: {dict(self.detector.counters)}, '
                                  f'ms per image median {self.detector.values()["ms_per_image_median"]}')


def main(args: list[str] | None = None) -> None:
    """Console entry point ``keypoint_detector``."""
    exit_with(run_node(KeypointDetectorNode, args))


if __name__ == '__main__':
    main()
