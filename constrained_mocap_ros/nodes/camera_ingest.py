"""camera_ingest: publish V4L2 devices, video files or image folders as ROS camera topics.

One node serves one or many cameras. With many, frames are read in lockstep: on each
tick one frame is read from every source and all are published with the same stamp,
so the tracker's synchronizer groups them exactly.

Publishes, per camera ``<name>``: ``/<name>/image_raw`` (sensor_msgs/Image,
sensor-data QoS), optionally ``/<name>/image_raw/compressed`` (JPEG
sensor_msgs/CompressedImage), and ``/<name>/camera_info`` from a
camera_calibration_parsers YAML (``file://``, ``package://`` URL or path), adjusted for
the region of interest and the resize. Messages are built with the bag layer's
converters and published as serialized bytes (no per-pixel Python work).

Parameters (declared from :class:`~constrained_mocap_ros.pipeline.node_configs.CameraIngestConfig`):
    cameras (str[]): Camera names. Required.
    sources (str[]): One per camera: a V4L2 index (``0``) or device (``/dev/video0``),
        a video file, an image folder (sorted *.png/*.jpg/...) or a glob pattern.
    camera_info_urls (str[]): One per camera (or empty): calibration YAML URLs;
        ``''`` = no CameraInfo for that camera.
    frame_ids (str[]): One per camera (or empty = ``<name>_optical``).
    rate (float, Hz, > 0): Publishing rate (the lockstep tick), and the frame rate of image
        folders. Default 30.
    encoding (str): ``rgb8``, ``bgr8`` or ``mono8``. Default ``rgb8``.
    roi (int[4]): ``[x, y, width, height]`` crop applied first; zeros = full image.
    resize (int[2]): ``[width, height]`` after the crop; zeros = no resize.
    compressed (bool): Also publish JPEG CompressedImage. Default false.
    jpeg_quality (int, 1..100): Default 90.
    loop (bool): At the end of a file/folder start again; else stop. Default false.
    exit_at_eof (bool): Exit when the sources ended (and loop is off). Default true.
    ack_topic (str): The tracker's frame-set answers; when set, exit at the end of the sources
        only once the tracker answered the last set published (or after ``drain_timeout`` s,
        default 10, logged). Default '' (exit at once); ``run --source`` sets it.
    preload (bool): Decode image-folder frames once at start (keeps file decoding out of
        benchmarks). Default false.
    reliable (bool): Publish images reliable instead of with sensor-data (best-effort)
        QoS: large images over UDP lose fragments under load when best effort.

Stamps: when every source is a file or folder, a frame set is stamped by *video time*
(:mod:`constrained_mocap_ros.video`: the first source's container timestamps, or index / rate
for a folder) after the node clock at the first set, whatever the publishing rate; a looped
source continues one frame period after its last frame. With a device, by the node clock.

A source that cannot be opened (or a calibration that cannot be read) is a start-up
error: logged with the camera, the source and the reason, reported on /diagnostics,
and the node exits with status 1. A device that stops delivering frames while running
is reported (log + /diagnostics WARN) and retried on every tick.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from typing import Any

import cv2
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Header

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.nodes.bag_player import ACK_QOS
from constrained_mocap_ros.nodes.common import NodeError, declare_config, exit_with, run_node, time_to_ns
from constrained_mocap_ros.pipeline import diagnostics as diag
from constrained_mocap_ros.pipeline.node_configs import CameraIngestConfig
from constrained_mocap_ros.pipeline.results import serialized
from constrained_mocap_ros.video import video_time_ns
from constrained_mocap_ros.video.sources import FrameSource, open_source

__all__ = ['CameraIngest', 'FrameSource', 'main', 'open_source']

IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.ppm', '.pgm')


def adjust_camera(camera: Any, roi: tuple[int, int, int, int], size: tuple[int, int]) -> Any:
    """The camera model of the cropped then resized image (:meth:`Camera.cropped`, :meth:`Camera.resized`).

    Args:
        camera: The calibrated camera of the full image.
        roi: ``(x, y, w, h)`` crop (px), zeros = none.
        size: ``(w, h)`` after the crop (px), zeros = none.
    """
    if any(roi):
        camera = camera.cropped(*roi)
    if any(size):
        camera = camera.resized(*size)
    return camera


class CameraIngest(Node):
    """The camera_ingest node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__('camera_ingest')
        from constrained_mocap_ros.bag.messages import (
            camera_info_to_msg,
            compressed_image_to_msg,
            image_to_msg,
            typestore,
        )
        from constrained_mocap_ros.bag.topics import camera_info_topic, image_topic
        from constrained_mocap_ros.camera import read_calibration

        self._image_to_msg = image_to_msg
        self._compressed_to_msg = compressed_image_to_msg
        self._info_to_msg = camera_info_to_msg
        self._ts = typestore()

        cfg = declare_config(self, CameraIngestConfig)
        self.config = cfg
        if not cfg.cameras:
            raise NodeError('camera_ingest: parameter cameras is empty')
        names, sources, urls = list(cfg.cameras), list(cfg.sources), list(cfg.camera_info_urls)
        frame_ids = list(cfg.frame_ids)
        roi, size, preload = tuple(cfg.roi), tuple(cfg.resize), cfg.preload
        self.rate, self.encoding, self.compressed, self.quality = cfg.rate, cfg.encoding, cfg.compressed, cfg.jpeg_quality
        self.loop, self.exit_at_eof = cfg.loop, cfg.exit_at_eof
        self.roi: tuple[int, int, int, int] = roi  # type: ignore[assignment]
        self.size: tuple[int, int] = size  # type: ignore[assignment]
        self.names = names
        self.frame_ids = frame_ids or [f'{n}_optical' for n in names]
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sources: list[FrameSource] = []
        self.cameras: list[Any] = []
        try:
            for i, (name, spec) in enumerate(zip(names, sources, strict=True)):
                self.sources.append(open_source(spec, where=f'camera {name}', preload=preload, fps=float(self.rate)))
                url = urls[i] if urls else ''
                if url:
                    calib = read_calibration(url, camera_name=name)
                    cam = calib.to_camera(name=name)
                    cam = adjust_camera(cam, self.roi, self.size)
                    self.cameras.append(dataclasses.replace(cam, frame_id=self.frame_ids[i]))
                else:
                    self.cameras.append(None)
        except MocapError as err:
            self._report(diag.ERROR, str(err))
            for src in self.sources:
                src.close()
            raise NodeError(f'camera_ingest: {err}') from err
        qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE) if cfg.reliable else qos_profile_sensor_data
        self.pub_image = [self.create_publisher(Image, image_topic(n), qos) for n in names]
        self.pub_compressed = (
            [self.create_publisher(CompressedImage, image_topic(n, compressed=True), qos_profile_sensor_data) for n in names]
            if self.compressed
            else []
        )
        # CameraInfo has the images' QoS: with reliable images a subscriber sees every set's info too.
        self.pub_info = [self.create_publisher(CameraInfo, camera_info_topic(n), qos) for n in names]
        self.frames = 0
        # Video-time stamps (files and folders only): node clock at the first set + video time.
        self._video_time = all(src.kind != 'device' for src in self.sources)
        self._stamp_base_ns: int | None = None
        self._read_ms: collections.deque[float] = collections.deque(maxlen=100)
        self._publish_ms: collections.deque[float] = collections.deque(maxlen=100)
        self.read_failures = [0] * len(names)
        self.done = threading.Event()
        # close() runs on SIGINT while an executor thread may be inside _tick: releasing a video
        # capture under a running read() crashed the process (double free in FFmpeg).
        self._sources_lock = threading.Lock()
        self.exit_status = 0
        self._waiting_since: float | None = time.monotonic() if cfg.wait_for_subscribers > 0 else None
        # The end of the sources: the stamp of the last set published, the newest the tracker answered.
        self._last_stamp_ns: int | None = None
        self._answered_ns = -1
        self._draining_since: float | None = None
        if cfg.ack_topic:
            self.create_subscription(Header, cfg.ack_topic, self._on_ack, ACK_QOS)
        self.create_timer(1.0 / float(self.rate), self._tick)
        # Own callback group: a saturated frame timer must not starve the diagnostics.
        self.create_timer(
            1.0, self._diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME),
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        self.get_logger().info(
            f'publishing {names} from {[s.kind for s in self.sources]} at {self.rate} Hz ({self.encoding})'
        )

    def _report(self, level: int, message: str, values: dict[str, str] | None = None) -> None:
        status = diag.diagnostic_status(level, 'camera_ingest', message, ','.join(getattr(self, 'names', [])),
                                        values or {})
        array = diag.diagnostic_array(self.get_clock().now().nanoseconds, [status])
        self.pub_diag.publish(serialized(array))
        if level >= diag.ERROR:
            self.get_logger().error(message)

    def _convert(self, frame: np.ndarray) -> np.ndarray:
        if any(self.roi):
            x, y, w, h = self.roi
            frame = frame[y : y + h, x : x + w]
        if any(self.size):
            frame = cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
        if frame.ndim == 2:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        if self.encoding == 'rgb8':
            return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        if self.encoding == 'mono8':
            return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        return frame

    def _subscribers_missing(self) -> bool:
        """True while ``wait_for_subscribers`` is not met on every image topic (and not timed out)."""
        if self._waiting_since is None:
            return False
        need = self.config.wait_for_subscribers
        # Image topics, and the CameraInfo topics of calibrated cameras (their info is published).
        pubs = [*self.pub_image, *(p for p, cam in zip(self.pub_info, self.cameras) if cam is not None)]
        have = min(p.get_subscription_count() for p in pubs)
        waited = time.monotonic() - self._waiting_since
        if have >= need or waited >= self.config.subscriber_timeout:
            if have < need:
                self.get_logger().warning(f'{have} of {need} subscribers after {waited:.1f} s; publishing anyway')
            else:
                self.get_logger().info(f'{have} subscriber(s) on every image topic after {waited:.1f} s; publishing')
            self._waiting_since = None
            return False
        return True

    def _on_ack(self, msg: Header) -> None:
        if msg.frame_id in ('done', 'dropped'):
            self._answered_ns = max(self._answered_ns, time_to_ns(msg.stamp))

    def _tick(self) -> None:
        with self._sources_lock:
            if self._draining_since is not None:
                self._drain()
            elif not self.done.is_set() and not self._subscribers_missing():
                self._tick_locked()

    def _drain(self) -> None:
        """After the sources ended: exit once the tracker answered the last set, or on the timeout."""
        waited = time.monotonic() - self._draining_since
        if self._answered_ns >= self._last_stamp_ns:
            self.get_logger().info(f'the tracker answered the last frame set after {waited:.1f} s; exiting')
            self.done.set()
        elif waited >= self.config.drain_timeout:
            self.get_logger().warning(f'no answer on {self.config.ack_topic} to the last frame set after '
                                      f'{waited:.1f} s (drain_timeout); exiting')
            self.done.set()

    def _tick_locked(self) -> None:
        t_read = time.perf_counter()
        frames = [src.read() for src in self.sources]
        ended = [i for i, f in enumerate(frames) if f is None]
        if ended:
            files = [i for i in ended if self.sources[i].kind != 'device']
            devices = [i for i in ended if self.sources[i].kind == 'device']
            for i in devices:
                self.read_failures[i] += 1
                self.get_logger().warning(f'camera {self.names[i]}: device {self.sources[i].spec!r} gave no frame')
            if files:
                if self.loop:
                    first = self.sources[0]
                    if self._stamp_base_ns is not None:
                        self._stamp_base_ns += first.time_ns + video_time_ns(1, first.fps)
                    for src in self.sources:
                        src.rewind()
                    frames = [src.read() for src in self.sources]
                    if any(f is None for f in frames):
                        return
                else:
                    self.get_logger().info(f'end of {[self.names[i] for i in files]} after {self.frames} frame sets')
                    if self.exit_at_eof:
                        if self.config.ack_topic and self._last_stamp_ns is not None:
                            self._draining_since = time.monotonic()
                            self._drain()
                        else:
                            self.done.set()
                    return
            else:
                return  # lockstep: skip this tick rather than publish an incomplete set
        t_stamp = time.perf_counter()
        stamp_msg = self.get_clock().now().to_msg()
        stamp = stamp_msg.sec * 1_000_000_000 + stamp_msg.nanosec
        if self._video_time:
            if self._stamp_base_ns is None:
                self._stamp_base_ns = stamp
            stamp = self._stamp_base_ns + self.sources[0].time_ns
        for i, frame in enumerate(frames):
            image = self._convert(frame)
            msg = self._image_to_msg(image, stamp, self.frame_ids[i], encoding=self.encoding)
            self.pub_image[i].publish(bytes(self._ts.serialize_cdr(msg, 'sensor_msgs/msg/Image')))
            if self.pub_compressed:
                rgb = image if self.encoding != 'bgr8' else cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
                cmsg = self._compressed_to_msg(rgb, stamp, self.frame_ids[i], quality=int(self.quality))
                self.pub_compressed[i].publish(bytes(self._ts.serialize_cdr(cmsg, 'sensor_msgs/msg/CompressedImage')))
            if self.cameras[i] is not None:
                info = self._info_to_msg(self.cameras[i], stamp)
                self.pub_info[i].publish(bytes(self._ts.serialize_cdr(info, 'sensor_msgs/msg/CameraInfo')))
        self.frames += 1
        self._last_stamp_ns = stamp
        done = time.perf_counter()
        self._read_ms.append((t_stamp - t_read) * 1e3)
        self._publish_ms.append((done - t_stamp) * 1e3)

    def _diagnostics(self) -> None:
        bad = [self.names[i] for i, n in enumerate(self.read_failures) if n]
        level = diag.WARN if bad else diag.OK
        message = f'devices without frames: {bad}' if bad else 'ok'
        read = np.mean(self._read_ms) if self._read_ms else float('nan')
        publish = np.mean(self._publish_ms) if self._publish_ms else float('nan')
        # publish_ms = stamp -> last camera published: the ingest's share of the end-to-end latency.
        self._report(level, message, {'frames': str(self.frames), 'rate_hz': str(self.rate),
                                      'read_ms': f'{read:.2f}', 'publish_ms': f'{publish:.2f}'})

    def close(self) -> None:
        """Release the sources (after a running tick has finished)."""
        with self._sources_lock:
            self.done.set()
            for src in self.sources:
                src.close()


def main(args: list[str] | None = None) -> None:
    """Console entry point ``camera_ingest``."""
    exit_with(run_node(CameraIngest, args))


if __name__ == '__main__':
    main()
