"""tracker: synchronised multi-camera tracking node around the pure-Python tracker core.

Data flow (callbacks never block):

* image callbacks get *raw* CDR bytes, read only the header stamp, reject out-of-order
  stamps and add the bytes to the approximate-time synchronizer
  (:mod:`constrained_mocap_ros.sync`, message_filters semantics; with
  ``partial_timeout`` > 0 a late or missing camera yields a partial set after that
  wait or when the other cameras' queues fill, and a stopped camera is not waited for
  again until it sends; tracked with the cameras present and reported);
* emitted frame sets go to the decode and core threads of
  :class:`~constrained_mocap_ros.pipeline.set_worker.SetWorker`: a work queue (``mode: replay``:
  unbounded, the bag_player paces itself on the acks, so nothing is lost; ``mode: live``:
  ``work_queue_size`` sets, default 1: only the newest complete set waits, the oldest is
  dropped and counted when full), a decode thread that decodes and validates the images
  (:meth:`TrackerNode._decode_set`: encoding, image vs CameraInfo size, NaN calibration) and a
  one-set slot to the core thread (live: a newer decoded set replaces a waiting one, counted as
  dropped; replay: it waits);
* the core thread runs the core through :func:`run_core` and publishes (:meth:`TrackerNode._process`).
  In live mode it degrades in the named steps of :mod:`constrained_mocap_ros.pipeline.live` when
  it does not keep up with the input's frame period and steps back up when it does (logged;
  counters ``effort_step_down`` / ``effort_step_up`` and ``sets_at_<step>`` on /diagnostics);
* a stop (SIGINT, SIGTERM) ends the spin but keeps the context up: the set being tracked is
  published first (up to ``stop_timeout`` s; a second signal stops at once), the sets still
  waiting are dropped, acknowledged and counted (:class:`~constrained_mocap_ros.nodes.common.StopSignals`).

Outputs: ``/joint_states`` (sensor_msgs/JointState, every model joint),
``/mocap/root_pose`` (geometry_msgs/PoseStamped, model2world), with ``publish_tf`` ``tf_topic``
(geometry_msgs/TransformStamped, one message per transform and frame set; ``tf_mode``
``segments``: world -> each segment, ``root``: world -> the root segment for
robot_state_publisher; the recorder writes them as tf2_msgs/TFMessage on /tf, since
tf2_msgs cannot be imported here; where it can, the node also publishes /tf), with
``publish_description`` once model and rig are known the URDF on ``/robot_description``
(std_msgs/String) and the cameras on ``tf_static_topic`` (TransformStamped world ->
``<camera>_optical``; and /tf_static where tf2_msgs is installed), all latched, and without
``description_bag`` the model and rig that ``model``/``rig`` gave on ``/mocap/model`` and
``/mocap/rig`` (latched, as a replayed bag's player does: a live recording then describes itself,
as ``track``'s result bag does), ``/mocap/markers`` (visualization_msgs/MarkerArray of the posed
model), ``/mocap/constraint_residuals`` (sensor_msgs/JointState used as a named,
stamped vector: ``name`` = constraint set, ``position`` = mean distance in m),
``/mocap/diagnostics`` (std_msgs/String, one JSON object per tracked frame set: the core's
``FrameResult.diagnostics()`` and the images skipped since the previous set (``skipped_images``,
pipeline.SkippedImages), exactly what the offline ``track`` writes to its result bag, so
``eval`` reads the frames the tracker reported lost from either kind of result bag),
``/diagnostics`` (diagnostic_msgs/DiagnosticArray) and the flow-control acks on
``ack_topic`` (std_msgs/Header, stamp = frame-set stamp; ``frame_id`` ``ready`` once at
start, then ``done`` or ``dropped``).

Model and rig come from the parameters ``model``/``rig`` or ``description_bag``; what they
leave open comes from ``/mocap/model`` and ``/mocap/rig`` (std_msgs/String, latched QoS, as
bag_player replays them): until both have arrived and the core is built, frame sets are
dropped, counted (``sets_dropped_waiting``) and acknowledged as ``dropped``, ``ready`` is not
sent, and /diagnostics says "waiting for /mocap/model and /mocap/rig". A description the
loader rejects is logged and reported on /diagnostics (ERROR, naming the topic and the
loader's message); the node keeps waiting for a valid one. Once tracking, a different
description is ignored (logged).

Parameters: the tracker core's :class:`~constrained_mocap_ros.region.TrackerConfig`
fields (one source of truth: declared from the dataclass, validated by it on change;
a change rebuilds the core from the current pose) plus
:class:`~constrained_mocap_ros.pipeline.node_configs.TrackerNodeConfig`.

This module is wiring only. The ROS-free parts live in :mod:`constrained_mocap_ros.pipeline`: the
image and CameraInfo checks and the core adapter (:mod:`~constrained_mocap_ros.pipeline.camera_input`),
model/rig/initial pose (:func:`~constrained_mocap_ros.pipeline.resolve_tracking_inputs`, as the
offline ``track``; those from the topics: :class:`~constrained_mocap_ros.pipeline.DescriptionInputs`),
the output messages (:func:`~constrained_mocap_ros.pipeline.frame_messages`, published as
serialized bytes; the offline ``track`` writes the same messages), the DiagnosticArray
(:mod:`~constrained_mocap_ros.pipeline.diagnostics`) and the MarkerArray (:mod:`~constrained_mocap_ros.pipeline.markers`).
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TransformStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState
from std_msgs.msg import Header, String
from visualization_msgs.msg import MarkerArray

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns
from constrained_mocap_ros.nodes.bag_player import ACK_QOS
from constrained_mocap_ros.nodes.common import (NodeError, closing_logger, declare_config, declare_parameters, exit_with,
                                                finish_on_stop, ns_to_time, run_node)
from constrained_mocap_ros.pipeline import diagnostics as diag
from constrained_mocap_ros.pipeline.camera_input import build_core, camera_info_problem, close_core, decode_camera_image, run_core
from constrained_mocap_ros.pipeline.inputs import DescriptionInputs
from constrained_mocap_ros.pipeline.keypoint_input import KeypointPublishersWait, keypoint_values
from constrained_mocap_ros.pipeline.live import EFFORT_STEPS, EffortLadder, KeepUp
from constrained_mocap_ros.pipeline.node_configs import NO_OUTPUT_STATUS, TrackerNodeConfig
from constrained_mocap_ros.pipeline.results import SkippedImages, description_messages, frame_messages, serialized
from constrained_mocap_ros.pipeline.set_worker import SetWorker, Throttle
from constrained_mocap_ros.region import TrackerConfig
from constrained_mocap_ros.bag.topics import (CONSTRAINT_RESIDUALS_TOPIC, DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC,
                                              MARKERS_TOPIC, ROBOT_DESCRIPTION_TOPIC, ROOT_POSE_TOPIC,
                                              ROS_DIAGNOSTICS_TOPIC, TF_STATIC_TOPIC, TF_TOPIC)
from constrained_mocap_ros.sync import FrameGrouper, FrameSet

__all__ = ['TrackerNode', 'TrackerNodeConfig', 'build_core', 'main', 'run_core']

#: QoS of the /mocap/model and /mocap/rig subscriptions: latched (reliable, transient local, last
#: message), as bag writers record them and bag_player offers them, so a late tracker still gets them.
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: QoS of the camera TransformStamped on ``tf_static_topic``: latched, deep enough for every camera.
STATIC_TF_QOS = QoSProfile(depth=64, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ---------------------------------------------------------------------------------- the node
class TrackerNode(Node):
    """The tracker node (see module docstring)."""

    #: Its callbacks group images and hand sets to the decode and core threads; one events-executor
    #: thread serves them and the timers. bench-nodes, 7 x VGA at 30 Hz, transport, back to back at
    #: load 3-6 (2026-12-23): 10.85 sets/s tracked, 14 ms receive -> publish, the ingest at its full
    #: 30 Hz, against 7.58 sets/s, 50 ms and an ingest held to 13 Hz with the MultiThreadedExecutor.
    EXECUTOR = 'events'
    #: A stop (SIGINT/SIGTERM) lets the set in progress be published first (nodes.common.StopSignals).
    FINISH_ON_STOP = True

    def __init__(self) -> None:
        super().__init__('tracker')
        self._throttle = Throttle()
        self.node_cfg = declare_config(self, TrackerNodeConfig)
        try:
            self.core_values = self._declare_core_params()
        except (ParameterException, MocapError) as err:
            # Wrong type (e.g. `slop: 0` for a double: write 0.0) or out of range: one clear line.
            msg = f'tracker: bad parameter: {err}'
            raise NodeError(msg) from err
        from constrained_mocap_ros.bag import typestore

        self._typestore = typestore()
        cfg = self.node_cfg
        # Filled in by _build once model and rig are known: at start-up from the parameters, or
        # later from /mocap/model and /mocap/rig. Until then frame sets are dropped (and counted).
        self.model: Any = None
        self.cameras: list[Any] = []
        self._calibrated: list[Any] = []  # the rig cameras as calibrated (self.cameras: as tracked)
        self.initial_pose: Any = None
        self.core: Any = None
        self._camera_by_name: dict[str, Any] = {}
        self._marker_cache: Any = None
        # Cameras come from the parameter, else from the rig: subscriptions wait for it.
        self.camera_names: tuple[str, ...] = tuple(cfg.cameras)
        self.sync: FrameGrouper[str] | None = None
        self.cam_stats: dict[str, diag.CameraStats] = {}
        #: Images skipped per camera (decode thread), each reported in the /mocap/diagnostics of the
        #: set decoded next: ``(stamp, SkippedImages.take())`` per decoded set, taken when it is published.
        self._skipped = SkippedImages()
        self._skipped_sets: collections.deque[tuple[int, dict[str, dict[str, int]]]] = collections.deque()
        self._sync_lock = threading.Lock()
        inputs, model, rig, sources = self._load_inputs()
        self.descriptions = DescriptionInputs(model, rig, sources)
        self.counters = collections.Counter()
        self.effort = KeepUp(EffortLadder(floor=EFFORT_STEPS.index(cfg.effort_floor)))  # live: step, input period
        #: Set once the first frame set is done: a paced in-process file source starts its frame clock then.
        self._first_result = threading.Event()
        self._source: threading.Thread | None = None  # the in-process source's thread (parameter sources)
        #: Set by run_node (FINISH_ON_STOP): the stop request a close() honours.
        self.stop_signals: Any = None
        self._source_stop = threading.Event()
        self._latencies: collections.deque[float] = collections.deque(maxlen=200)
        self._pipeline_ms: collections.deque[float] = collections.deque(maxlen=200)
        self._published_times: collections.deque[float] = collections.deque(maxlen=200)
        self._last_result: Any = None
        self._converged: collections.deque[bool] = collections.deque(maxlen=100)
        self._rebuild: dict[str, Any] | None = None
        self._keypoints: Any = None  # pipeline.keypoint_input.TopicKeypoints with keypoint_set
        self._keypoint_problem = ''

        # Publishers (they publish the serialized bytes of pipeline.frame_messages).
        self.pub_joints = self.create_publisher(JointState, JOINT_STATES_TOPIC, 10)
        self.pub_root = self.create_publisher(PoseStamped, ROOT_POSE_TOPIC, 10)
        try:  # A real ROS 2 install has tf2_msgs: then also publish /tf for RViz and tf2 listeners.
            from tf2_msgs.msg import TFMessage
        except ImportError:
            TFMessage = None  # noqa: N806 - the message class, or None without tf2_msgs
        self.pub_tf = self.pub_real_tf = None
        if cfg.publish_tf:
            self.pub_tf = self.create_publisher(TransformStamped, cfg.tf_topic, 1000)
            self.pub_real_tf = self.create_publisher(TFMessage, TF_TOPIC, 100) if TFMessage else None
        self.pub_description = self.pub_tf_static = self.pub_real_tf_static = None
        self._description_pubs: list[Any] = []  # /mocap/model and /mocap/rig of a run without description_bag
        if cfg.publish_description:
            self.pub_description = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, DESCRIPTION_QOS)
            # Latched, one TransformStamped per camera: keep them all for late subscribers.
            self.pub_tf_static = self.create_publisher(TransformStamped, cfg.tf_static_topic, STATIC_TF_QOS)
            self.pub_real_tf_static = (self.create_publisher(TFMessage, TF_STATIC_TOPIC, DESCRIPTION_QOS)
                                       if TFMessage else None)
        self.pub_markers = self.create_publisher(MarkerArray, MARKERS_TOPIC, 5)
        self.pub_residuals = self.create_publisher(JointState, CONSTRAINT_RESIDUALS_TOPIC, 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, ROS_DIAGNOSTICS_TOPIC, 10)
        self.pub_frame_diag = self.create_publisher(String, DIAGNOSTICS_TOPIC, 100)
        self.pub_ack = self.create_publisher(Header, cfg.ack_topic, ACK_QOS) if cfg.ack_topic else None
        self._ready_sent, self._keypoint_publishers = False, KeypointPublishersWait(cfg.keypoint_timeout)
        outputs = {
            JOINT_STATES_TOPIC: self.pub_joints, ROOT_POSE_TOPIC: self.pub_root, cfg.tf_topic: self.pub_tf,
            MARKERS_TOPIC: self.pub_markers, CONSTRAINT_RESIDUALS_TOPIC: self.pub_residuals,
            ROS_DIAGNOSTICS_TOPIC: self.pub_diag, DIAGNOSTICS_TOPIC: self.pub_frame_diag,
        }
        outputs = {topic: pub for topic, pub in outputs.items() if pub is not None}
        unknown = [t for t in cfg.wait_for_outputs if t not in outputs]
        if unknown:
            self.get_logger().warning(f'wait_for_outputs: {unknown} are not tracker outputs ({sorted(outputs)})')
        self._ready_publishers = [outputs[t] for t in cfg.wait_for_outputs if t in outputs]

        # Subscriptions.
        if cfg.image_reliability == 'reliable':
            self._image_qos = QoSProfile(depth=max(10, cfg.queue_size), reliability=ReliabilityPolicy.RELIABLE)
        else:
            self._image_qos = QoSProfile(
                depth=max(qos_profile_sensor_data.depth, cfg.queue_size),
                reliability=ReliabilityPolicy.BEST_EFFORT,
                durability=qos_profile_sensor_data.durability,
                history=qos_profile_sensor_data.history,
            )
        self._image_type = 'sensor_msgs/msg/CompressedImage' if cfg.compressed else 'sensor_msgs/msg/Image'
        # With the inputs known the cameras are subscribed once the tracker is ready (_maybe_ready), so
        # a source waiting for subscribers (camera_ingest wait_for_subscribers) finds it listening.
        if self.camera_names and inputs is None and not cfg.sources:
            self._subscribe_cameras()
        if inputs is not None:
            try:
                self._build(inputs)
            except MocapError as err:
                text = str(err)
                raise NodeError(text if text.startswith('tracker') else f'tracker: {text}') from err
        else:
            from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

            for kind, topic in (('model', MODEL_TOPIC), ('rig', RIG_TOPIC)):
                if self.descriptions.values[kind] is None:
                    self.create_subscription(String, topic, self._description_callback(kind, topic), DESCRIPTION_QOS)
            self.get_logger().info(f'{self.descriptions.waiting_text()} (std_msgs/String, transient local), which '
                                   'parameters model, rig and description_bag leave open; frame sets are dropped until then')

        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Wall-clock timers: with use_sim_time the node clock stands still until /clock runs,
        # but readiness, partial-set timeouts and diagnostics must not wait for it.
        # Their own callback group, so a burst of image callbacks cannot starve them.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        timers = MutuallyExclusiveCallbackGroup()
        self.create_timer(cfg.diagnostics_period, self._publish_diagnostics, clock=steady, callback_group=timers)
        waits = [t for t in (cfg.partial_timeout, cfg.keypoint_timeout if cfg.keypoint_set else 0.0) if t > 0]
        if waits or cfg.keypoint_set:  # partial sets and sets held for their keypoints are released on time
            self.create_timer(max(0.005, min(waits, default=0.02) / 4), self._poll_sync, clock=steady, callback_group=timers)
        self.create_timer(0.05, self._maybe_ready, clock=steady, callback_group=timers)
        self.worker: SetWorker[FrameSet[str]] = SetWorker(
            self._decode_set, self._process, lambda frame_set: self._ack(frame_set.stamp_ns, 'dropped'),
            live=cfg.mode == 'live', queue_size=cfg.work_queue_size, counters=self.counters,
            log=self.get_logger(), throttle=self._throttle, running=self.context.ok)
        self.worker.start()

    # ------------------------------------------------------------------ model, rig and core
    def _subscribe_cameras(self) -> None:
        """Synchronizer, per-camera counters and subscriptions of :attr:`camera_names`."""
        from constrained_mocap_ros.bag.topics import camera_info_topic, image_topic

        cfg = self.node_cfg
        self.cam_stats = {name: diag.CameraStats() for name in self.camera_names}
        self.sync = FrameGrouper(
            self.camera_names,
            queue_size=cfg.queue_size,
            slop_ns=int(round(cfg.slop * 1e9)),
            partial_timeout_ns=int(round(cfg.partial_timeout * 1e9)) if cfg.partial_timeout > 0 else None,
            min_inputs=min(cfg.min_cameras, len(self.camera_names)),
            companion_timeout_ns=int(round(cfg.keypoint_timeout * 1e9)) if cfg.keypoint_set else None,
        )
        for name in self.camera_names:
            self.create_subscription(
                CompressedImage if cfg.compressed else Image,
                image_topic(name, compressed=cfg.compressed),
                self._image_callback(name),
                self._image_qos,
                raw=True,
            )
            self.create_subscription(CameraInfo, camera_info_topic(name), self._info_callback(name), qos_profile_sensor_data)
            if cfg.keypoint_set:  # the camera's keypoints join its images' frame sets (sync companions)
                from geometry_msgs.msg import PolygonStamped

                from constrained_mocap_ros.bag.topics import keypoints_topic
                self._keypoint_publishers.add(keypoints_topic(name), self.create_subscription(
                    PolygonStamped, keypoints_topic(name), self._keypoint_callback(name), self._image_qos, raw=True))

    def _start_source(self) -> None:
        """The in-process source (parameter ``sources``): a thread reading the cameras into the worker."""
        from constrained_mocap_ros.pipeline.video_source import InProcessSource

        cfg = self.node_cfg
        self.cam_stats = {name: diag.CameraStats() for name in self.camera_names}
        try:
            source = InProcessSource(self.camera_names, cfg.sources, fps=cfg.source_rate, loop=cfg.source_loop,
                                     sizes=[c.size for c in self._calibrated], resize=[c.size for c in self.cameras])
        except MocapError as err:
            # Reported on /diagnostics (ERROR) and logged once; the node stays up without images.
            self.descriptions.build_error = f'in-process source (parameter sources): {err}'
            self.get_logger().error(self.descriptions.build_error)
            self._source = threading.Thread(target=lambda: None, name='tracker_source_failed')
            return
        live = cfg.mode == 'live'
        if source.video_time and source.fps > 0:
            self.effort.known_period_s = 1.0 / source.fps  # the files' rate, not an estimate from stamps

        def submit(item: Any, images: dict[str, np.ndarray]) -> None:
            now = time.monotonic()
            for name in images:
                self.cam_stats[name].received += 1
                self.cam_stats[name].last_arrival = now
            for name in item.missing:
                self.cam_stats[name].missing_in_sets += 1
            self.counters['sets_complete' if item.complete else 'sets_partial'] += 1
            self.worker.submit_decoded(item, images, now)

        def read() -> None:
            try:
                sets = source.run(submit, self._source_stop, pace=live,
                                  skipped=lambda n: self.counters.update(source_sets_skipped=n),
                                  started=self._first_result, note=self.get_logger().info)
                how = 'stopped reading' if self._source_stop.is_set() else 'end of'
                behind = f' ({source.skipped} skipped unread while behind the frame rate)' if source.skipped else ''
                self.get_logger().info(f'in-process source: {how} {list(cfg.sources)} after {sets} frame sets{behind}')
            except MocapError as err:
                self.counters['processing_errors'] += 1
                self.get_logger().error(f'in-process source stopped: {err}')
            finally:
                source.close()

        self._source = threading.Thread(target=read, name='tracker_source', daemon=True)
        self._source.start()
        self.get_logger().info(
            f'in-process source: {dict(zip(self.camera_names, cfg.sources))} at {source.fps:.1f} Hz '
            f'({"paced, newest set tracked" if live else "every set tracked"}), tracked at '
            f'{", ".join(f"{c.width}x{c.height}" for c in self.cameras)} (source_scale {cfg.source_scale:g}); '
            'no image subscriptions')

    def _resolve(self, model: Any, rig: Any) -> Any:
        """The run's TrackingInputs from ``model``/``rig`` (names, files, loaded objects or None)."""
        from constrained_mocap_ros.pipeline.inputs import resolve_tracking_inputs

        cfg = self.node_cfg
        return resolve_tracking_inputs(model=model, rig=rig, bag=cfg.description_bag or None, cameras=cfg.cameras,
                                       initial_pose_file=cfg.initial_pose_file or None)

    def _build(self, inputs: Any) -> None:
        """Tracker core for ``inputs`` (pipeline.TrackingInputs); from then on frame sets are tracked.

        Raises:
            MocapError: the core rejects the inputs.
        """
        from constrained_mocap_ros.pipeline.markers import marker_geometry

        cfg = self.node_cfg
        self._calibrated = list(inputs.cameras)  # the in-process source's frames must have their sizes
        scale = cfg.source_scale if cfg.sources else 1.0
        cameras = [c.scaled(scale) for c in inputs.cameras] if scale != 1.0 else list(inputs.cameras)
        try:
            core = build_core(inputs.model, cameras, self.core_values, inputs.initial_pose)
        except MocapError as err:
            msg = f'tracker: cannot build the tracker core: {err}'
            raise NodeError(msg) from err
        self.model, self.cameras, self.initial_pose = inputs.model, cameras, inputs.initial_pose
        self._camera_by_name = {c.name: c for c in cameras}
        self._marker_cache = marker_geometry(inputs.model)
        if cfg.keypoint_set:
            from constrained_mocap_ros.bag.topics import keypoints_topic
            from constrained_mocap_ros.pipeline.keypoint_input import TopicKeypoints

            try:
                self._keypoints = TopicKeypoints(inputs.model, cameras, cfg.keypoint_set, topic_of=keypoints_topic,
                                                 keypoint_map_path=cfg.keypoint_map, reinit_frames=cfg.keypoint_reinit_frames)
            except MocapError as err:
                raise NodeError(f'tracker: {err}') from err
        self._rebuild = None  # the core was just built from the current parameters
        if self.sync is None:
            # Subscribed in _maybe_ready, once the outputs are listened to (wait_for_output_subscribers).
            self.camera_names = tuple(c.name for c in cameras)
        self.descriptions.build_error = ''
        self._publish_description(inputs)
        self._apply_effort(core)  # the ladder's step (a rebuild from descriptions keeps it)
        self.core = core  # last: from here on frame sets are tracked
        self.get_logger().info(
            f'tracking model {inputs.model.name!r} ({self.descriptions.sources["model"]}) with cameras '
            f'{list(self.camera_names)} of rig {getattr(inputs.rig, "name", "")!r} ({self.descriptions.sources["rig"]}) '
            f'(mode {cfg.mode}, slop {cfg.slop * 1e3:.1f} ms, partial_timeout {cfg.partial_timeout:.3f} s, '
            f'initial pose: {inputs.initial_pose_source})')

    def _description_callback(self, kind: str, topic: str) -> Any:
        """Callback of ``/mocap/model`` or ``/mocap/rig``: load, report a rejection, build when complete."""
        descriptions = self.descriptions

        def on_description(msg: String) -> None:
            text = str(msg.data)
            if not descriptions.is_new(kind, text):
                return  # the same description again (a looping player, a second publisher)
            if self.core is not None:
                if self._throttle(f'{topic}/ignored'):
                    self.get_logger().warning(f'{topic}: a different {kind} arrived while tracking; ignored '
                                              '(restart the node to change it)')
                return
            if not descriptions.receive(kind, text, topic):
                self.counters[f'{kind}_rejected'] += 1
                self.get_logger().error(f'{descriptions.errors[kind]}; still waiting for a valid one')
                return
            value = descriptions.values[kind]
            self.get_logger().info(f'{kind} {getattr(value, "name", "")!r} received on {topic}')
            if descriptions.complete:
                try:
                    self._build(self._resolve(descriptions.values['model'], descriptions.values['rig']))
                except MocapError as err:
                    descriptions.build_error = f'cannot track with the received model and rig: {err}'
                    self.counters['build_failures'] += 1
                    self.get_logger().error(descriptions.build_error)

        return on_description

    # ------------------------------------------------------------------ parameters
    def _declare_core_params(self) -> dict[str, Any]:
        values = declare_parameters(self, TrackerConfig)
        # Validate now: a bad value in the YAML is a start-up error naming the parameter.
        TrackerConfig.from_mapping(values, source='tracker parameters')
        return values

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self.core_values}
        node_changes = [p.name for p in params if p.name in {f.name for f in dataclasses.fields(TrackerNodeConfig)}]
        if node_changes:
            return SetParametersResult(successful=False, reason=f'{node_changes} can only be set at start-up')
        if not changes:
            return SetParametersResult(successful=True)
        values = {**self.core_values, **{k: (tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in changes.items()}}
        try:
            TrackerConfig.from_mapping(values, source='parameter change')
        except MocapError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.core_values = values
        self._rebuild = values
        self.get_logger().info(f'tracker parameters changed: {changes}; rebuilding the core')
        return SetParametersResult(successful=True)

    def _load_inputs(self) -> tuple[Any, Any, Any, dict[str, str]]:
        """What the parameters give: ``(inputs, model, rig, sources)``.

        With ``description_bag``, or both ``model`` and ``rig``, ``inputs`` is the run's
        TrackingInputs. Else it is None and ``model``/``rig`` are what their parameters load
        (None for an empty one: it comes from its topic then).
        """
        from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

        cfg = self.node_cfg
        inputs = None
        sources = {'model': MODEL_TOPIC, 'rig': RIG_TOPIC}
        for kind, value in (('model', cfg.model), ('rig', cfg.rig)):
            if value:
                sources[kind] = f'parameter {kind} {value}'
            elif cfg.description_bag:
                sources[kind] = f'description_bag {cfg.description_bag}'
        try:
            if cfg.description_bag or (cfg.model and cfg.rig):
                inputs = self._resolve(cfg.model or None, cfg.rig or None)
                return inputs, inputs.model, inputs.rig, sources
            from constrained_mocap_ros.camera import load_rig
            from constrained_mocap_ros.model.loader import load_model

            model = load_model(cfg.model) if cfg.model else None
            rig = load_rig(cfg.rig) if cfg.rig else None
        except MocapError as err:
            msg = f'tracker: {err}'
            raise NodeError(msg) from err
        return inputs, model, rig, sources

    # ------------------------------------------------------------------ callbacks (never block)
    def _image_callback(self, name: str) -> Any:
        stats = self.cam_stats[name]

        def on_image(raw: bytes) -> None:
            arrival = time.monotonic()
            stats.received += 1
            try:
                stamp = header_stamp_ns(raw)
            except MsgconvError as err:
                stats.malformed['unreadable'] += 1
                if self._throttle(f'{name}/unreadable'):
                    self.get_logger().warning(f'{name}: dropped an unreadable image message: {err}')
                return
            with self._sync_lock:
                previous = self.sync.previous_stamp_ns(name)
                order, sets = self.sync.add(name, stamp, raw, now_ns=time.monotonic_ns())
            if order == 'restart':
                # A jump back by more than sync.RESTART_JUMP_NS is a restart (bag loop, camera reset), not jitter.
                self.get_logger().info(f'{name}: stamps jumped back {(previous - stamp) / 1e9:.1f} s; restarting')
            elif order == 'late':
                stats.out_of_order += 1
                if self._throttle(f'{name}/order'):
                    self.get_logger().warning(f'{name}: image stamp {stamp} ns not after the previous {previous} ns; '
                                              f'dropped ({stats.out_of_order} so far)')
            else:
                stats.last_arrival = arrival
            self._enqueue(sets)

        return on_image

    def _keypoint_callback(self, name: str) -> Any:
        def on_keypoints(raw: bytes) -> None:
            try:
                stamp = header_stamp_ns(raw)
            except MsgconvError as err:
                self.counters['keypoint_messages_bad'] += 1
                self._keypoint_problem = f'/{name}/keypoints: unreadable message: {err}'
                if self._throttle(f'{name}/kp_unreadable'):
                    self.get_logger().warning(self._keypoint_problem)
                return
            with self._sync_lock:
                verdict, sets = self.sync.add_companion(name, stamp, raw, now_ns=time.monotonic_ns())
            if verdict in ('late', 'out_of_order') and self._throttle(f'{name}/kp_{verdict}'):
                self.get_logger().warning(f'/{name}/keypoints: stamp {stamp} came {verdict.replace("_", " ")} '
                                          f'(its frame set was tracked without it); dropped')
            self._enqueue(sets)

        return on_keypoints

    def _info_callback(self, name: str) -> Any:
        stats = self.cam_stats[name]

        def on_info(msg: CameraInfo) -> None:
            camera = self._camera_by_name.get(name)  # None until the rig is known
            problem = camera_info_problem(msg.k, msg.d, msg.p, msg.width, msg.height, camera)
            if problem:
                stats.malformed['camera_info'] += 1
                if self._throttle(f'{name}/info'):
                    self.get_logger().warning(f'{name}: {problem}; its images are not used')
            elif stats.info_problem and self._throttle(f'{name}/info_ok'):
                self.get_logger().info(f'{name}: CameraInfo ok')
            stats.info_problem = problem
            stats.info_size = (int(msg.width), int(msg.height))

        return on_info

    def _poll_sync(self) -> None:
        if self.sync is None:
            return  # no cameras yet (waiting for the rig)
        with self._sync_lock:
            sets = self.sync.poll(time.monotonic_ns())
        self._enqueue(sets)

    def _enqueue(self, sets: list[FrameSet[str]]) -> None:
        if not sets:
            return
        now = time.monotonic()
        for frame_set in sets:
            if self.core is None:
                self.counters['sets_dropped'] += 1
                self.counters['sets_dropped_waiting'] += 1
                self._ack(frame_set.stamp_ns, 'dropped')
                if self._throttle('waiting'):
                    self.get_logger().warning(f'frame set {frame_set.stamp_ns} dropped: {self.descriptions.waiting_text()} '
                                              f'({self.counters["sets_dropped_waiting"]} so far)')
                continue
            self.worker.submit(frame_set, now)

    def _maybe_ready(self) -> None:
        if self.core is None or (self._ready_sent and (self.sync is not None or self._source is not None)):
            return
        need = self.node_cfg.wait_for_output_subscribers
        if need and any(pub.get_subscription_count() < need for pub in self._ready_publishers):
            return
        if self.sync is None and self._source is None:
            # The cameras are subscribed (or the in-process source started) only now: a source
            # waiting for subscribers (camera_ingest wait_for_subscribers) starts when the core is
            # built and the outputs are listened to.
            if self.node_cfg.sources:
                self._start_source()
            else:
                self._subscribe_cameras()
        if self._ready_sent or self.pub_ack is None or self._keypoint_publishers.pending():
            return  # (a replay starts at ready: keypoints published before their topic matched would be lost)
        self._ready_sent, missing = True, self._keypoint_publishers.without_publisher()
        self.pub_ack.publish(Header(frame_id='ready'))
        self.get_logger().info('ready' + (f' (no keypoint publisher on {missing} yet)' if missing else ''))

    def _ack(self, stamp_ns: int, what: str) -> None:
        if self.pub_ack is not None:
            self.pub_ack.publish(Header(stamp=ns_to_time(stamp_ns), frame_id=what))

    # ------------------------------------------------------------------ decode and core threads
    @property
    def queue_depth(self) -> int:
        """Frame sets waiting for the decode and core threads."""
        return self.worker.queue_depth

    def _decode(self, name: str, raw: bytes) -> np.ndarray | None:
        camera = self.cameras[self.camera_names.index(name)]
        rgb, problem = decode_camera_image(raw, self._typestore, self._image_type, camera, self.cam_stats[name],
                                           topic=f'/{name}/image_raw')
        if problem and self._throttle(f'{name}/{problem.partition(":")[0]}'):
            self.get_logger().warning(f'{name}: {problem.partition(": ")[2]}')
        return rgb

    def _decode_set(self, frame_set: FrameSet[str]) -> dict[str, np.ndarray]:
        """The usable images of a frame set (decode thread), counting what is missing or partial."""
        images: dict[str, np.ndarray] = {}
        for name, raw in frame_set.messages.items():
            rgb = self._decode(name, raw)
            if rgb is not None:
                images[name] = rgb
        for name in frame_set.missing:
            self.cam_stats[name].missing_in_sets += 1
        if frame_set.complete:
            self.counters['sets_complete'] += 1
        else:
            self.counters['sets_partial'] += 1
            if self._throttle('partial'):
                self.get_logger().warning(f'frame set without {list(frame_set.missing)}: tracking with the others')
        if len(images) < len(self.camera_names):
            self.counters['sets_incomplete'] += 1
        self._skipped.set_totals({name: stats.skipped_images() for name, stats in self.cam_stats.items()})
        self._skipped_sets.append((frame_set.stamp_ns, self._skipped.take()))
        return images

    def _process(self, frame_set: FrameSet[str], queued_at: float, images: dict[str, np.ndarray]) -> None:
        try:
            self._track_set(frame_set, queued_at, images)
        finally:
            self._first_result.set()  # the in-process source's frame clock starts (tracked or failed)

    def _track_set(self, frame_set: FrameSet[str], queued_at: float, images: dict[str, np.ndarray]) -> None:
        if self._rebuild is not None:
            values, self._rebuild = self._rebuild, None
            pose = getattr(self.core, 'pose', self.initial_pose)
            old, self.core = self.core, build_core(self.model, self.cameras, values, pose)
            close_core(old)
            self._apply_effort()
        stamp = frame_set.stamp_ns
        if self.node_cfg.dry_run:
            result = self._last_result
        else:
            rows = self._keypoint_rows(frame_set) if self._keypoints is not None else None
            result = run_core(self.core, images, stamp, rows, clock_ns=getattr(frame_set, 'clock_ns', None))
            if self._keypoints is not None:
                note = self._keypoints.after(result, self.core)
                if note:
                    self.get_logger().info(note)
            self._publish(result, stamp)
        done = time.monotonic()
        self._pipeline_ms.append((done - queued_at) * 1e3)
        self._latencies.append((self.get_clock().now().nanoseconds - stamp) / 1e6)
        self._published_times.append(done)
        if result is not None:
            self._converged.append(bool(result.converged))
        self._last_result = result
        self.counters['sets_tracked'] += 1
        self._ack(stamp, 'done')
        if self.node_cfg.mode == 'live':
            self._keep_up(stamp, done - queued_at)

    def _keypoint_rows(self, frame_set: FrameSet[str]) -> Any:
        """The frame set's keypoint rows (pipeline.keypoint_input); refused messages are logged and reported."""
        rows, problems = self._keypoints.frame(frame_set.companions, frame_set.companions_missing,
                                               frame_set.stamp_ns, self.core.pose)
        for problem in problems:
            self._keypoint_problem = problem
            if self._throttle(f'kp_bad/{problem.partition(":")[0]}'):
                self.get_logger().error(f'{problem}; this camera\'s keypoints are not used for this frame set')
        return rows

    def _keep_up(self, stamp_ns: int, process_s: float) -> None:
        """Live: step the effort down when behind the input's frame period, back up when in time."""
        change = self.effort.tracked(stamp_ns, process_s, self.counters)
        if change is not None:
            self._apply_effort()
            self.get_logger().info(change.message())

    def _apply_effort(self, core: Any = None) -> None:
        """The ladder's step on ``core`` (default the node's), built from the node's parameters."""
        core = self.core if core is None else core
        if core is not None:
            self.effort.apply(core, TrackerConfig.from_mapping(self.core_values, source='tracker parameters'), len(self.cameras))

    # ------------------------------------------------------------------ outputs
    def _publish_description(self, inputs: Any) -> None:
        """Publish the URDF and the camera transforms once (latched; pipeline.description_messages), and
        the model and rig of parameters ``model``/``rig`` (no ``description_bag``: its player has them)."""
        if self.pub_description is None or inputs.rig is None:
            return
        from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

        cfg = self.node_cfg
        for topic, given, text in ((MODEL_TOPIC, cfg.model, inputs.model.yaml_text), (RIG_TOPIC, cfg.rig, inputs.rig.to_yaml())):
            if given and text and not cfg.description_bag:
                self._description_pubs.append(self.create_publisher(String, topic, DESCRIPTION_QOS))
                self._description_pubs[-1].publish(String(data=text))
        msgs = description_messages(inputs.model, inputs.rig, world_frame=self.node_cfg.world_frame,
                                    stamp_ns=self.get_clock().now().nanoseconds)
        self.pub_description.publish(serialized(msgs.robot_description))
        for transform in msgs.tf_static.transforms:
            self.pub_tf_static.publish(serialized(transform))
        if self.pub_real_tf_static is not None:
            self.pub_real_tf_static.publish(serialized(msgs.tf_static))

    def _publish(self, result: Any, stamp_ns: int) -> None:
        """Publish the serialized bytes of the frame set's output messages (pipeline.frame_messages)."""
        every = self.node_cfg.marker_every
        with_markers = bool(every) and self.counters['sets_tracked'] % every == 0
        cfg = self.node_cfg
        skipped = []  # of this set and of those decoded before it but dropped (sets go in decode order)
        while self._skipped_sets:
            decoded_stamp, taken = self._skipped_sets.popleft()
            skipped.append(taken)
            if decoded_stamp == stamp_ns:
                break
        msgs = frame_messages(result, self.model, world_frame=cfg.world_frame,
                              markers=self._marker_cache if with_markers else None, tf_mode=cfg.tf_mode,
                              publish_tf=cfg.publish_tf, skipped_images=SkippedImages.merged(skipped))
        self.pub_joints.publish(serialized(msgs.joint_states))
        self.pub_root.publish(serialized(msgs.root_pose))
        if msgs.tf is not None:
            for transform in msgs.tf.transforms:
                self.pub_tf.publish(serialized(transform))
            if self.pub_real_tf is not None:
                self.pub_real_tf.publish(serialized(msgs.tf))
        self.pub_residuals.publish(serialized(msgs.constraint_residuals))
        self.pub_frame_diag.publish(serialized(msgs.frame_diagnostics))
        if msgs.markers is not None:
            self.pub_markers.publish(serialized(msgs.markers))

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> Any:
        """The DiagnosticArray (rosbags message) of the node's current state (pipeline.diagnostics)."""
        core = self.core
        groups = getattr(core, 'group_cameras', None) if core is not None else None
        descriptions = self.descriptions
        health = diag.TrackerHealth(
            now=time.monotonic(), stale_timeout=self.node_cfg.stale_timeout,
            published_times=list(self._published_times), latencies_ms=list(self._latencies),
            pipeline_ms=list(self._pipeline_ms), converged=list(self._converged), counters=dict(self.counters),
            sync_messages_dropped=sum(self.sync.stats.dropped.values()) if self.sync is not None else 0,
            queue_depth=self.queue_depth, last_result=self._last_result, cameras=dict(self.cam_stats),
            tracking=core is not None, waiting=descriptions.waiting_text(),
            input_failed=descriptions.failed, inputs=descriptions.summary(),
            camera_groups=groups,
            worker_failures=core.counters.get('worker_failures', 0) if groups is not None else 0,
            worker_note=core.notes[-1] if groups is not None and core.notes else '',
            keypoints=keypoint_values(self.node_cfg.keypoint_set, self._keypoints, self.sync, self._keypoint_problem,
                                      unreadable=self.counters['keypoint_messages_bad']),
        )
        return diag.tracker_diagnostics(health, self.get_clock().now().nanoseconds)

    def _publish_diagnostics(self) -> None:
        try:
            array = self.diagnostics()
        except RuntimeError:  # a counter dict grew under us (worker thread): next period
            return
        self.pub_diag.publish(serialized(array))

    def close(self) -> None:
        """Finish the frame set in progress, drop the waiting ones, and log the totals.

        After a SIGINT/SIGTERM (:class:`~constrained_mocap_ros.nodes.common.StopSignals`) the
        context is still up here: the set the core thread is tracking is published and
        acknowledged (waited for up to ``stop_timeout`` s, or until a second signal).
        """
        self._source_stop.set()
        log = closing_logger(self)
        finish_on_stop(self.worker, self.stop_signals, self.node_cfg.stop_timeout, log)
        if self._source is not None and self._source.is_alive():
            self._source.join(timeout=5.0)
        close_core(self.core)
        log.info(f'tracker totals: {dict(self.counters)}')
        if self.node_cfg.keypoint_set:
            values = keypoint_values(self.node_cfg.keypoint_set, self._keypoints, self.sync, self._keypoint_problem,
                                     unreadable=self.counters['keypoint_messages_bad'])
            log.info(f'keypoint totals: {values}')
        if self.counters['processing_errors'] and not self.counters['sets_tracked']:
            log.error(f'no pose published: all {self.counters["processing_errors"]} frame sets failed (see the errors above)')
            self.exit_status = NO_OUTPUT_STATUS


def main(args: list[str] | None = None) -> None:
    """Console entry point ``tracker``."""
    exit_with(run_node(TrackerNode, args))


if __name__ == '__main__':
    main()
