"""tracker: synchronised multi-camera tracking node around the pure-Python tracker core.

Data flow (callbacks never block):

* image callbacks get *raw* CDR bytes, read only the header stamp, reject out-of-order
  stamps and add the bytes to the approximate-time synchronizer
  (:mod:`constrained_mocap_ros.sync`, message_filters semantics; with
  ``partial_timeout`` > 0 a late or missing camera yields a partial set after that
  wait, tracked with the cameras present and reported);
* emitted frame sets go to a work queue: in ``mode: replay`` it is unbounded (the
  bag_player paces itself on the acks, so nothing is lost); in ``mode: live`` it holds
  ``work_queue_size`` sets and the oldest is dropped (and counted) when full;
* one worker thread decodes and validates the images (encoding, image vs CameraInfo
  size, NaN calibration), runs the core through :func:`run_core` and publishes.

Outputs: ``/joint_states`` (sensor_msgs/JointState, every model joint),
``/mocap/root_pose`` (geometry_msgs/PoseStamped, model2world), ``tf_topic``
(geometry_msgs/TransformStamped world -> each segment, one message per segment and
frame set; the recorder writes them as tf2_msgs/TFMessage on /tf, since tf2_msgs cannot
be imported here), ``/mocap/markers`` (visualization_msgs/MarkerArray of the posed
model), ``/mocap/constraint_residuals`` (sensor_msgs/JointState used as a named,
stamped vector: ``name`` = constraint set, ``position`` = mean distance in m),
``/mocap/diagnostics`` (std_msgs/String, one JSON object per tracked frame set: the core's
``FrameResult.diagnostics()``, exactly what the offline ``track`` writes to its result bag, so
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
a change rebuilds the core from the current pose) plus :class:`TrackerNodeConfig`.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import re
import threading
import time
import traceback
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState
from std_msgs.msg import ColorRGBA, Header, String
from visualization_msgs.msg import Marker, MarkerArray

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.msgconv import MsgconvError, header_stamp_ns
from constrained_mocap_ros.nodes.bag_player import ACK_QOS
from constrained_mocap_ros.nodes.common import NodeError, closing_logger, exit_with, ns_to_time, run_node
from constrained_mocap_ros.bag.topics import (
    CONSTRAINT_RESIDUALS_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    ROOT_POSE_TOPIC,
    ROS_DIAGNOSTICS_TOPIC,
    TF_TOPIC,
    TRACKER_ACK_TOPIC,
    TRACKER_TF_TOPIC,
)
from constrained_mocap_ros.sync import (
    DEFAULT_PARTIAL_TIMEOUT_S,
    DEFAULT_QUEUE_SIZE,
    DEFAULT_SLOP_S,
    FrameGrouper,
    FrameSet,
)

__all__ = ['TrackerNode', 'TrackerNodeConfig', 'build_core', 'default_parameter_files', 'main', 'parameter_yaml', 'run_core']


#: QoS of the /mocap/model and /mocap/rig subscriptions: latched (reliable, transient local, last
#: message), as bag writers record them and bag_player offers them, so a late tracker still gets them.
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ---------------------------------------------------------------------------------- core adapter
def build_core(model: Any, cameras: list[Any], values: dict[str, Any], initial_pose: Any) -> Any:
    """Build the tracker core (the one place that knows its constructor).

    Args:
        model: The model (:class:`~constrained_mocap_ros.model.types.Model`).
        cameras: The tracked cameras (rig order).
        values: TrackerConfig field values.
        initial_pose: Starting pose or None (the model's).
    """
    from constrained_mocap_ros.region import Tracker, TrackerConfig

    config = TrackerConfig.from_mapping(values, source='tracker parameters')
    return Tracker(model, cameras, config, initial_pose)


def close_core(core: Any) -> None:
    """Release the core's worker processes (a core without ``close`` or None is left alone)."""
    close = getattr(core, 'close', None)
    if close is not None:
        close()


def run_core(core: Any, images: dict[str, np.ndarray], stamp_ns: int) -> Any:
    """Track one frame set (camera -> RGB uint8 (H, W, 3)); returns the core's FrameResult."""
    return core.process(images, stamp_ns)


def core_config_fields() -> list[dataclasses.Field]:
    """The tracker core's configuration fields (TrackerConfig)."""
    from constrained_mocap_ros.region import TrackerConfig

    return list(dataclasses.fields(TrackerConfig))


def core_config_defaults() -> dict[str, Any]:
    """TrackerConfig defaults as a parameter dict."""
    from constrained_mocap_ros.region import TrackerConfig

    return TrackerConfig().to_dict()


def core_config_docs() -> dict[str, str]:
    """Per-field descriptions parsed from TrackerConfig's Google-style docstring."""
    from constrained_mocap_ros.region import TrackerConfig

    return _attribute_docs(TrackerConfig.__doc__ or '')


def _attribute_docs(doc: str) -> dict[str, str]:
    out: dict[str, str] = {}
    current = None
    in_attrs = False
    for line in doc.splitlines():
        if line.strip() == 'Attributes:':
            in_attrs = True
            continue
        if not in_attrs:
            continue
        match = re.match(r'^\s{8}(\w+):\s*(.*)$', line)
        if match:
            current = match.group(1)
            out[current] = match.group(2).strip()
        elif current and line.strip() and line.startswith(' ' * 12):
            out[current] += ' ' + line.strip()
        elif not line.strip():
            continue
        else:
            current = None
    return out


# ---------------------------------------------------------------------------------- node config
def _range(lo: float, hi: float) -> dict[str, Any]:
    return {'range': (lo, hi)}


@dataclasses.dataclass(frozen=True)
class TrackerNodeConfig:
    """Node-side parameters of the tracker (names are the ROS parameter names).

    Attributes:
        model: Model name or YAML path; '' = from ``description_bag``, or without it from
            the /mocap/model topic (latched std_msgs/String).
        rig: Rig name or YAML path; '' = from ``description_bag``, or without it from the
            /mocap/rig topic (latched std_msgs/String).
        description_bag: A bag whose /mocap/model, /mocap/rig and first ground-truth
            pose give model, rig and initial pose, as the offline ``track`` does.
        cameras: Cameras to track (rig names); empty = every rig camera (then a tracker
            waiting for /mocap/rig subscribes to the images only once the rig arrived).
        initial_pose_file: Initial-pose YAML (region/initial_pose.py); overrides the bag.
        compressed: Subscribe to ``<camera>/image_raw/compressed`` instead.
        image_reliability: ``best_effort`` (sensor-data QoS, matches every publisher)
            or ``reliable``.
        mode: ``replay`` (queue every set; the player paces on acks) or ``live``
            (bounded queue, the oldest set is dropped and counted).
        queue_size: Synchronizer queue per camera (message_filters queue_size).
        slop: Largest stamp spread inside a frame set (s).
        partial_timeout: Wait for a late camera before tracking without it (s); 0 = never.
        min_cameras: Fewest cameras a partial set needs.
        work_queue_size: Frame sets waiting for the worker in live mode.
        stale_timeout: A camera silent this long is reported stale (s).
        world_frame: Parent frame of the published poses.
        tf_topic: Topic of the TransformStamped segment poses.
        ack_topic: Flow-control acks for the player; '' = none.
        wait_for_output_subscribers: Send ``ready`` only when every topic of
            ``wait_for_outputs`` has this many subscribers (so a recorder misses nothing).
        wait_for_outputs: Output topics the ``ready`` condition looks at.
        diagnostics_period: Period of /diagnostics (s).
        marker_every: Publish the MarkerArray every N-th frame set; 0 = never.
        dry_run: Decode and validate frame sets and acknowledge them without running
            the core or publishing results (transport benchmark only).
    """

    model: str = ''
    rig: str = ''
    description_bag: str = ''
    cameras: tuple[str, ...] = ()
    initial_pose_file: str = ''
    compressed: bool = False
    image_reliability: str = dataclasses.field(default='best_effort', metadata={'choices': ('best_effort', 'reliable')})
    mode: str = dataclasses.field(default='replay', metadata={'choices': ('replay', 'live')})
    queue_size: int = dataclasses.field(default=DEFAULT_QUEUE_SIZE, metadata=_range(1, 1000))
    slop: float = dataclasses.field(default=DEFAULT_SLOP_S, metadata=_range(0.0, 10.0))
    partial_timeout: float = dataclasses.field(default=DEFAULT_PARTIAL_TIMEOUT_S, metadata=_range(0.0, 60.0))
    min_cameras: int = dataclasses.field(default=1, metadata=_range(1, 64))
    work_queue_size: int = dataclasses.field(default=2, metadata=_range(1, 1000))
    stale_timeout: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))
    world_frame: str = 'world'
    tf_topic: str = TRACKER_TF_TOPIC
    ack_topic: str = TRACKER_ACK_TOPIC
    wait_for_output_subscribers: int = dataclasses.field(default=0, metadata=_range(0, 100))
    wait_for_outputs: tuple[str, ...] = (JOINT_STATES_TOPIC,)
    diagnostics_period: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))
    marker_every: int = dataclasses.field(default=1, metadata=_range(0, 100000))
    dry_run: bool = False

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if 'choices' in f.metadata and value not in f.metadata['choices']:
                msg = f'tracker parameter {f.name} = {value!r}: expected one of {f.metadata["choices"]}'
                raise NodeError(msg)
            if 'range' in f.metadata:
                lo, hi = f.metadata['range']
                if not lo <= value <= hi:
                    msg = f'tracker parameter {f.name} = {value!r} is outside [{lo}, {hi}]'
                    raise NodeError(msg)
        object.__setattr__(self, 'cameras', tuple(self.cameras))


NODE_DOCS = _attribute_docs(TrackerNodeConfig.__doc__ or '')


def _array_type(f: dataclasses.Field, default: Any) -> Parameter.Type:
    """ROS array type of a sequence field, from its elements or else its annotation.

    Declaring with the type (not the value) lets an empty default be overridden.
    """
    text = str(f.type)
    sample = default[0] if default else None
    if isinstance(sample, bool) or 'bool' in text:
        return Parameter.Type.BOOL_ARRAY
    if isinstance(sample, float) or 'float' in text:
        return Parameter.Type.DOUBLE_ARRAY
    if isinstance(sample, int) or 'int' in text:
        return Parameter.Type.INTEGER_ARRAY
    return Parameter.Type.STRING_ARRAY


def _descriptor(f: dataclasses.Field, default: Any, doc: str) -> ParameterDescriptor:
    desc = ParameterDescriptor(description=doc)
    rng = f.metadata.get('range') if f.metadata else None
    if rng is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(rng[0]), to_value=float(rng[1]))]
    elif rng is not None and isinstance(default, int) and not isinstance(default, bool):
        desc.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
    if f.metadata and 'choices' in f.metadata:
        desc.additional_constraints = f'one of {", ".join(f.metadata["choices"])}'
    return desc


# ---------------------------------------------------------------------------------- parameter files
CORE_YAML_HEADER = (
    '# Tracker core parameters (region.TrackerConfig): the ROS parameter file of the tracker node\n'
    '# (`--params-file config/tracker.yaml`) and the `--config` of the offline `constrained-mocap track`,\n'
    '# so both run the same configuration. Keys are TrackerConfig field names; the node declares them\n'
    '# from the dataclass and validates every change with it. Node-side keys: config/tracker_node.yaml.\n'
    '# Generated from the dataclass defaults: constrained-mocap run --write-params config\n'
)
NODE_YAML_HEADER = (
    '# Tracker node parameters (nodes.tracker.TrackerNodeConfig): inputs, topics, synchronisation,\n'
    '# queueing. Pass together with config/tracker.yaml:\n'
    '#   tracker --ros-args --params-file config/tracker.yaml --params-file config/tracker_node.yaml\n'
    '# slop, partial_timeout, stale_timeout, diagnostics_period in seconds.\n'
    '# Generated from the dataclass defaults: constrained-mocap run --write-params config\n'
)


def parameter_yaml(defaults: dict[str, Any], docs: dict[str, str], header: str, node_name: str = 'tracker') -> str:
    """ROS 2 parameter-file text ``{node: {ros__parameters: defaults}}`` with one comment per key."""
    import yaml

    lines = [header.rstrip('\n'), f'{node_name}:', '  ros__parameters:']
    for key, value in defaults.items():
        if docs.get(key):
            lines.append(f'    # {docs[key]}')
        if isinstance(value, tuple):
            value = list(value)
        text = yaml.safe_dump({key: value}, default_flow_style=True, width=10_000).strip()
        lines.append(f'    {text[1:-1]}')
    return '\n'.join(lines) + '\n'


def default_parameter_files() -> dict[str, str]:
    """``{'tracker.yaml': text, 'tracker_node.yaml': text}`` from the dataclass defaults."""
    node_defaults = {f.name: getattr(TrackerNodeConfig(), f.name) for f in dataclasses.fields(TrackerNodeConfig)}
    return {
        'tracker.yaml': parameter_yaml(core_config_defaults(), core_config_docs(), CORE_YAML_HEADER),
        'tracker_node.yaml': parameter_yaml(node_defaults, NODE_DOCS, NODE_YAML_HEADER),
    }


# ---------------------------------------------------------------------------------- helpers
def _quaternion_xyzw(rot: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


@dataclasses.dataclass
class _CameraStats:
    received: int = 0
    out_of_order: int = 0
    missing_in_sets: int = 0
    malformed: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    last_arrival: float | None = None
    info_problem: str = 'no CameraInfo yet'
    info_size: tuple[int, int] | None = None


class _Throttle:
    """At most one log line per key and period (s)."""

    def __init__(self, period: float = 2.0) -> None:
        self.period = period
        self._last: dict[str, float] = {}

    def __call__(self, key: str) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -1e9) >= self.period:
            self._last[key] = now
            return True
        return False


# ---------------------------------------------------------------------------------- the node
class TrackerNode(Node):
    """The tracker node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__('tracker')
        self._throttle = _Throttle()
        try:
            self.node_cfg = self._declare_node_params()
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
        self.initial_pose: Any = None
        self.core: Any = None
        self._camera_by_name: dict[str, Any] = {}
        self._marker_cache: Any = None
        # Cameras come from the parameter, else from the rig: subscriptions wait for it.
        self.camera_names: tuple[str, ...] = tuple(cfg.cameras)
        self.sync: FrameGrouper[str] | None = None
        self.cam_stats: dict[str, _CameraStats] = {}
        self._sync_lock = threading.Lock()
        model, rig, sources = self._load_inputs()
        #: Per input ('model', 'rig'): the value, where it came from, the last text received on
        #: its topic and why the last rejected one was refused.
        self._inputs: dict[str, Any] = {'model': model, 'rig': rig}
        self._input_source: dict[str, str] = sources
        self._input_text: dict[str, str | None] = {'model': None, 'rig': None}
        self._input_error: dict[str, str] = {'model': '', 'rig': ''}
        self._build_error = ''
        self.counters = collections.Counter()
        self._work: collections.deque[tuple[FrameSet[str], float]] = collections.deque()
        self._work_cv = threading.Condition()
        self._latencies: collections.deque[float] = collections.deque(maxlen=200)
        self._pipeline_ms: collections.deque[float] = collections.deque(maxlen=200)
        self._published_times: collections.deque[float] = collections.deque(maxlen=200)
        self._last_result: Any = None
        self._converged: collections.deque[bool] = collections.deque(maxlen=100)
        self._rebuild: dict[str, Any] | None = None

        # Publishers.
        self.pub_joints = self.create_publisher(JointState, JOINT_STATES_TOPIC, 10)
        self.pub_root = self.create_publisher(PoseStamped, ROOT_POSE_TOPIC, 10)
        self.pub_tf = self.create_publisher(TransformStamped, cfg.tf_topic, 1000)
        try:  # A real ROS 2 install has tf2_msgs: then also publish /tf for RViz and tf2 listeners.
            from tf2_msgs.msg import TFMessage

            self._tf_message = TFMessage
            self.pub_real_tf = self.create_publisher(TFMessage, TF_TOPIC, 100)
        except ImportError:
            self._tf_message = None
            self.pub_real_tf = None
        self.pub_markers = self.create_publisher(MarkerArray, MARKERS_TOPIC, 5)
        self.pub_residuals = self.create_publisher(JointState, CONSTRAINT_RESIDUALS_TOPIC, 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, ROS_DIAGNOSTICS_TOPIC, 10)
        self.pub_frame_diag = self.create_publisher(String, DIAGNOSTICS_TOPIC, 100)
        self.pub_ack = self.create_publisher(Header, cfg.ack_topic, ACK_QOS) if cfg.ack_topic else None
        self._ready_sent = False
        outputs = {
            JOINT_STATES_TOPIC: self.pub_joints, ROOT_POSE_TOPIC: self.pub_root, cfg.tf_topic: self.pub_tf,
            MARKERS_TOPIC: self.pub_markers, CONSTRAINT_RESIDUALS_TOPIC: self.pub_residuals,
            ROS_DIAGNOSTICS_TOPIC: self.pub_diag, DIAGNOSTICS_TOPIC: self.pub_frame_diag,
        }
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
        if self.camera_names:
            self._subscribe_cameras()
        if model is not None and rig is not None:
            try:
                self._build(model, rig)
            except MocapError as err:
                text = str(err)
                raise NodeError(text if text.startswith('tracker') else f'tracker: {text}') from err
        else:
            from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

            for kind, topic in (('model', MODEL_TOPIC), ('rig', RIG_TOPIC)):
                if self._inputs[kind] is None:
                    self.create_subscription(String, topic, self._description_callback(kind, topic), DESCRIPTION_QOS)
            self.get_logger().info(
                f'{self._waiting_text()} (std_msgs/String, transient local), which parameters model, rig '
                'and description_bag leave open; frame sets are dropped until then'
            )

        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Wall-clock timers: with use_sim_time the node clock stands still until /clock runs,
        # but readiness, partial-set timeouts and diagnostics must not wait for it.
        # Their own callback group, so a burst of image callbacks cannot starve them.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        timers = MutuallyExclusiveCallbackGroup()
        self.create_timer(cfg.diagnostics_period, self._publish_diagnostics, clock=steady, callback_group=timers)
        if cfg.partial_timeout > 0:
            self.create_timer(max(0.005, cfg.partial_timeout / 4), self._poll_sync, clock=steady, callback_group=timers)
        self.create_timer(0.05, self._maybe_ready, clock=steady, callback_group=timers)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work_loop, name='tracker_worker', daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ model, rig and core
    def _subscribe_cameras(self) -> None:
        """Synchronizer, per-camera counters and subscriptions of :attr:`camera_names`."""
        from constrained_mocap_ros.bag.topics import camera_info_topic, image_topic

        cfg = self.node_cfg
        self.cam_stats = {name: _CameraStats() for name in self.camera_names}
        self.sync = FrameGrouper(
            self.camera_names,
            queue_size=cfg.queue_size,
            slop_ns=int(round(cfg.slop * 1e9)),
            partial_timeout_ns=int(round(cfg.partial_timeout * 1e9)) if cfg.partial_timeout > 0 else None,
            min_inputs=min(cfg.min_cameras, len(self.camera_names)),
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

    def _build(self, model: Any, rig: Any) -> None:
        """Initial pose, cameras and tracker core for ``model`` and ``rig``; then frame sets are tracked.

        Raises:
            MocapError: a camera of the ``cameras`` parameter is not in the rig, the initial
                pose file does not fit the model, or the core rejects the inputs.
        """
        cfg = self.node_cfg
        rig_cameras = list(rig.cameras)
        wanted = list(cfg.cameras) or [c.name for c in rig_cameras]
        by_name = {c.name: c for c in rig_cameras}
        unknown = [c for c in wanted if c not in by_name]
        if unknown:
            msg = f'tracker parameter cameras: {unknown} not in the rig (rig has {sorted(by_name)})'
            raise NodeError(msg)
        initial = None
        if cfg.description_bag:
            initial = self._truth_initial_pose(cfg.description_bag, model)
        if cfg.initial_pose_file:
            from constrained_mocap_ros.region import read_initial_pose

            initial = read_initial_pose(cfg.initial_pose_file, model)
        cameras = [by_name[c] for c in wanted]
        try:
            core = build_core(model, cameras, self.core_values, initial)
        except MocapError as err:
            msg = f'tracker: cannot build the tracker core: {err}'
            raise NodeError(msg) from err
        self.model, self.cameras, self.initial_pose = model, cameras, initial
        self._camera_by_name = {c.name: c for c in cameras}
        self._marker_cache = self._marker_geometry()
        self._rebuild = None  # the core was just built from the current parameters
        if self.sync is None:
            self.camera_names = tuple(wanted)
            self._subscribe_cameras()
        self._build_error = ''
        self.core = core  # last: from here on frame sets are tracked
        self.get_logger().info(
            f'tracking model {model.name!r} ({self._input_source["model"]}) with cameras {list(self.camera_names)} '
            f'of rig {getattr(rig, "name", "")!r} ({self._input_source["rig"]}) '
            f'(mode {cfg.mode}, slop {cfg.slop * 1e3:.1f} ms, partial_timeout {cfg.partial_timeout:.3f} s)'
        )

    def _waiting_text(self) -> str:
        """``waiting for /mocap/model and /mocap/rig`` (the inputs still missing), with rejections."""
        from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC

        missing = [t for k, t in (('model', MODEL_TOPIC), ('rig', RIG_TOPIC)) if self._inputs[k] is None]
        text = f'waiting for {" and ".join(missing)}' if missing else 'model and rig received'
        problems = [e for e in (self._input_error['model'], self._input_error['rig'], self._build_error) if e]
        return '; '.join([text, *problems])

    def _description_callback(self, kind: str, topic: str) -> Any:
        """Callback of ``/mocap/model`` or ``/mocap/rig``: load, report a rejection, build when complete."""

        def on_description(msg: String) -> None:
            text = str(msg.data)
            if text == self._input_text[kind]:
                return  # the same description again (a looping player, a second publisher)
            self._input_text[kind] = text
            if self.core is not None:
                if self._throttle(f'{topic}/ignored'):
                    self.get_logger().warning(
                        f'{topic}: a different {kind} arrived while tracking; ignored (restart the node to change it)'
                    )
                return
            try:
                if kind == 'model':
                    from constrained_mocap_ros.model.loader import load_model_text

                    value = load_model_text(text, source=topic)
                else:
                    from constrained_mocap_ros.camera import parse_rig

                    value = parse_rig(text, source=topic)
            except Exception as err:  # noqa: BLE001 - any bad message is reported, never fatal
                detail = str(err) if isinstance(err, MocapError) else repr(err)
                self._input_error[kind] = f'{kind} on {topic} rejected: {detail}'
                self.counters[f'{kind}_rejected'] += 1
                self.get_logger().error(f'{self._input_error[kind]}; still waiting for a valid one')
                return
            self._inputs[kind], self._input_source[kind], self._input_error[kind] = value, topic, ''
            self.get_logger().info(f'{kind} {getattr(value, "name", "")!r} received on {topic}')
            if self._inputs['model'] is not None and self._inputs['rig'] is not None:
                try:
                    self._build(self._inputs['model'], self._inputs['rig'])
                except MocapError as err:
                    self._build_error = f'cannot track with the received model and rig: {err}'
                    self.counters['build_failures'] += 1
                    self.get_logger().error(self._build_error)

        return on_description

    # ------------------------------------------------------------------ parameters
    def _declare_node_params(self) -> TrackerNodeConfig:
        values = {}
        for f in dataclasses.fields(TrackerNodeConfig):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
            desc = _descriptor(f, default, NODE_DOCS.get(f.name, ''))
            if isinstance(default, tuple):
                value = self.declare_parameter(f.name, _array_type(f, default), desc).value
                values[f.name] = tuple(default if value is None else value)
            else:
                values[f.name] = self.declare_parameter(f.name, default, desc).value
        return TrackerNodeConfig(**values)

    def _declare_core_params(self) -> dict[str, Any]:
        defaults = core_config_defaults()
        docs = core_config_docs()
        values = {}
        for f in core_config_fields():
            default = defaults[f.name]
            desc = _descriptor(f, default, docs.get(f.name, ''))
            if isinstance(default, (list, tuple)):
                value = self.declare_parameter(f.name, _array_type(f, default), desc).value
                values[f.name] = list(default if value is None else value)
            else:
                values[f.name] = self.declare_parameter(f.name, default, desc).value
        # Validate now: a bad value in the YAML is a start-up error naming the parameter.
        from constrained_mocap_ros.region import TrackerConfig

        TrackerConfig.from_mapping(values, source='tracker parameters')
        return values

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        core_names = {f.name for f in core_config_fields()}
        changes = {p.name: p.value for p in params if p.name in core_names}
        node_changes = [p.name for p in params if p.name in {f.name for f in dataclasses.fields(TrackerNodeConfig)}]
        if node_changes:
            return SetParametersResult(successful=False, reason=f'{node_changes} can only be set at start-up')
        if not changes:
            return SetParametersResult(successful=True)
        values = {**self.core_values, **{k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in changes.items()}}
        try:
            from constrained_mocap_ros.region import TrackerConfig

            TrackerConfig.from_mapping(values, source='parameter change')
        except MocapError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.core_values = values
        self._rebuild = values
        self.get_logger().info(f'tracker parameters changed: {changes}; rebuilding the core')
        return SetParametersResult(successful=True)

    def _load_inputs(self) -> tuple[Any, Any, dict[str, str]]:
        """Model and rig from the parameters: ``(model, rig, sources)``.

        ``model`` or ``rig`` is None when its parameter and ``description_bag`` are empty: it
        comes from its topic then. ``description_bag`` must hold what the parameters leave out.
        """
        from constrained_mocap_ros.bag.topics import MODEL_TOPIC, RIG_TOPIC
        from constrained_mocap_ros.camera import load_rig

        cfg = self.node_cfg
        model = rig = None
        sources = {'model': MODEL_TOPIC, 'rig': RIG_TOPIC}
        try:
            from constrained_mocap_ros.model.loader import load_model

            if cfg.model:
                model, sources['model'] = load_model(cfg.model), f'parameter model {cfg.model}'
            if cfg.rig:
                rig, sources['rig'] = load_rig(cfg.rig), f'parameter rig {cfg.rig}'
            if cfg.description_bag:
                from constrained_mocap_ros.bag import BagReader
                from constrained_mocap_ros.tools.track import load_model_for_bag

                with BagReader(cfg.description_bag) as bag:
                    if model is None:
                        model, sources['model'] = load_model_for_bag(bag, None), f'description_bag {cfg.description_bag}'
                    if rig is None:
                        rig, sources['rig'] = bag.rig(), f'description_bag {cfg.description_bag}'
                if rig is None:
                    msg = f'tracker: description_bag {cfg.description_bag} has no rig on {RIG_TOPIC}; set parameter rig'
                    raise NodeError(msg)
        except MocapError as err:
            msg = f'tracker: {err}'
            raise NodeError(msg) from err
        return model, rig, sources

    @staticmethod
    def _truth_initial_pose(path: str, model: Any) -> Any:
        """First ground-truth pose of a synthetic bag (the offline track's initialisation), or None."""
        from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
        from constrained_mocap_ros.eval.poses import read_pose_track

        with BagReader(path) as bag:
            has = GROUND_TRUTH_JOINT_STATES_TOPIC in bag.topics and GROUND_TRUTH_TF_TOPIC in bag.topics
        if not has:
            return None
        truth = read_pose_track(path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
        return truth[min(truth)] if truth else None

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
                    self.get_logger().warning(
                        f'{name}: image stamp {stamp} ns not after the previous {previous} ns; dropped '
                        f'({stats.out_of_order} so far)'
                    )
            else:
                stats.last_arrival = arrival
            self._enqueue(sets)

        return on_image

    def _info_callback(self, name: str) -> Any:
        stats = self.cam_stats[name]

        def on_info(msg: CameraInfo) -> None:
            camera = self._camera_by_name.get(name)  # None until the rig is known
            values = np.concatenate([np.asarray(msg.k, float), np.asarray(msg.d, float), np.asarray(msg.p, float)])
            problem = ''
            if not np.all(np.isfinite(values)):
                problem = 'CameraInfo has NaN/inf in k, d or p'
            elif msg.k[0] <= 0 or msg.k[4] <= 0:
                problem = f'CameraInfo focal lengths k[0]={msg.k[0]}, k[4]={msg.k[4]} not positive'
            elif camera is not None and (msg.width, msg.height) != (camera.width, camera.height):
                problem = f'CameraInfo size {msg.width}x{msg.height} != rig camera {camera.width}x{camera.height}'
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
        with self._work_cv:
            for frame_set in sets:
                if self.core is None:
                    self.counters['sets_dropped'] += 1
                    self.counters['sets_dropped_waiting'] += 1
                    self._ack(frame_set.stamp_ns, 'dropped')
                    if self._throttle('waiting'):
                        self.get_logger().warning(
                            f'frame set {frame_set.stamp_ns} dropped: {self._waiting_text()} '
                            f'({self.counters["sets_dropped_waiting"]} so far)'
                        )
                    continue
                if self.node_cfg.mode == 'live' and len(self._work) >= self.node_cfg.work_queue_size:
                    old, _ = self._work.popleft()
                    self.counters['sets_dropped'] += 1
                    self._ack(old.stamp_ns, 'dropped')
                    if self._throttle('drop'):
                        self.get_logger().warning(
                            f'worker behind: dropped the oldest frame set ({self.counters["sets_dropped"]} so far)'
                        )
                self._work.append((frame_set, now))
            self._work_cv.notify()

    def _maybe_ready(self) -> None:
        if self._ready_sent or self.pub_ack is None or self.core is None:
            return
        need = self.node_cfg.wait_for_output_subscribers
        if need and any(pub.get_subscription_count() < need for pub in self._ready_publishers):
            return
        self._ready_sent = True
        self.pub_ack.publish(Header(frame_id='ready'))
        self.get_logger().info('ready')

    def _ack(self, stamp_ns: int, what: str) -> None:
        if self.pub_ack is not None:
            self.pub_ack.publish(Header(stamp=ns_to_time(stamp_ns), frame_id=what))

    # ------------------------------------------------------------------ worker
    def _work_loop(self) -> None:
        while not self._stop.is_set():
            with self._work_cv:
                while not self._work and not self._stop.is_set():
                    self._work_cv.wait(timeout=0.1)
                if self._stop.is_set():
                    return
                frame_set, queued_at = self._work.popleft()
            try:
                self._process(frame_set, queued_at)
            except Exception as err:  # noqa: BLE001 - survive anything one frame set does
                if self._stop.is_set() or not self.context.ok():
                    return  # shutting down: publishing fails, nothing to report
                self.counters['processing_errors'] += 1
                detail = traceback.format_exc() if self._throttle('traceback') else ''
                self.get_logger().error(f'frame set {frame_set.stamp_ns} failed: {err!r}\n{detail}'.rstrip())
                self._ack(frame_set.stamp_ns, 'dropped')

    @property
    def queue_depth(self) -> int:
        """Frame sets waiting for the worker."""
        return len(self._work)

    def _decode(self, name: str, raw: bytes) -> np.ndarray | None:
        from constrained_mocap_ros.bag import rgb_from_msg

        stats = self.cam_stats[name]
        camera = self.cameras[self.camera_names.index(name)]
        if stats.info_problem and stats.info_problem != 'no CameraInfo yet':
            stats.malformed['bad_calibration'] += 1
            return None
        try:
            msg = self._typestore.deserialize_cdr(raw, self._image_type)
            rgb = rgb_from_msg(msg, topic=f'/{name}/image_raw')
        except Exception as err:  # noqa: BLE001 - BagError or a CDR error: count, log, go on
            kind = 'encoding' if 'encoding' in str(err) else 'undecodable'
            stats.malformed[kind] += 1
            if self._throttle(f'{name}/{kind}'):
                self.get_logger().warning(f'{name}: image not usable: {err}')
            return None
        size = (rgb.shape[1], rgb.shape[0])
        if size != (camera.width, camera.height) or (stats.info_size is not None and size != stats.info_size):
            stats.malformed['size_mismatch'] += 1
            if self._throttle(f'{name}/size'):
                self.get_logger().warning(
                    f'{name}: image {size[0]}x{size[1]} does not match CameraInfo {stats.info_size} / rig '
                    f'{camera.width}x{camera.height}; not used'
                )
            return None
        return rgb

    def _process(self, frame_set: FrameSet[str], queued_at: float) -> None:
        if self._rebuild is not None:
            values, self._rebuild = self._rebuild, None
            pose = getattr(self.core, 'pose', self.initial_pose)
            old, self.core = self.core, build_core(self.model, self.cameras, values, pose)
            close_core(old)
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
        stamp = frame_set.stamp_ns
        if self.node_cfg.dry_run:
            result = self._last_result
        else:
            result = run_core(self.core, images, stamp)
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

    # ------------------------------------------------------------------ outputs
    def _publish(self, result: Any, stamp_ns: int) -> None:
        header = Header(stamp=ns_to_time(stamp_ns), frame_id=self.node_cfg.world_frame)
        joints = JointState(header=header, name=list(result.joint_names), position=[float(a) for a in result.joint_angles])
        self.pub_joints.publish(joints)
        m2w = np.asarray(result.pose.model2world)
        pose = PoseStamped(header=header)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in m2w[:3, 3])
        q = _quaternion_xyzw(m2w[:3, :3])
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = q
        self.pub_root.publish(pose)
        transforms = []
        for name, frame in zip(self.model.tree.segment_names, result.segment_frames, strict=True):
            tf = TransformStamped(header=header, child_frame_id=name)
            tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = (
                float(v) for v in frame[:3, 3]
            )
            r = _quaternion_xyzw(frame[:3, :3])
            tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z, tf.transform.rotation.w = r
            self.pub_tf.publish(tf)
            transforms.append(tf)
        if self.pub_real_tf is not None:
            self.pub_real_tf.publish(self._tf_message(transforms=transforms))
        residuals = JointState(header=header)
        residuals.name = list(result.constraint_distances_mm)
        residuals.position = [float(v) / 1e3 for v in result.constraint_distances_mm.values()]
        self.pub_residuals.publish(residuals)
        # The per-frame JSON of the offline track (confidence, lost, reasons, ...).
        self.pub_frame_diag.publish(String(data=json.dumps(result.diagnostics())))
        every = self.node_cfg.marker_every
        if every and self.counters['sets_tracked'] % every == 0:
            self.pub_markers.publish(self._markers(result, header))

    def _marker_geometry(self) -> tuple[np.ndarray, np.ndarray, list[ColorRGBA]]:
        """A subsample of the model's surface vertices (reference configuration) per segment."""
        rng = np.random.default_rng(0)
        segs, verts, colors = [], [], []
        for index, segment in enumerate(self.model.segments):
            v = np.concatenate([part.vertices for part in segment.parts]) if segment.parts else np.zeros((0, 3))
            if v.shape[0] > 150:
                v = v[rng.choice(v.shape[0], 150, replace=False)]
            segs.append(np.full(v.shape[0], index))
            verts.append(v)
            r, g, b = (c / 255.0 for c in segment.color)
            colors.extend([ColorRGBA(r=r, g=g, b=b, a=1.0)] * v.shape[0])
        return np.concatenate(segs), np.concatenate(verts), colors

    def _markers(self, result: Any, header: Header) -> MarkerArray:
        segs, verts, colors = self._marker_cache
        world = self.model.tree.transform_points(result.pose, segs, verts)
        surface = Marker(header=header, ns='model', id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
        surface.scale.x = surface.scale.y = surface.scale.z = 0.02
        surface.pose.orientation.w = 1.0
        surface.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in world]
        surface.colors = colors
        bones = Marker(header=header, ns='skeleton', id=1, type=Marker.LINE_LIST, action=Marker.ADD)
        bones.scale.x = 0.01
        bones.pose.orientation.w = 1.0
        bones.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        origins = result.segment_frames[:, :3, 3]
        for child, parent in enumerate(getattr(self.model.tree, 'parents', [])):
            if parent >= 0:
                for p in (origins[parent], origins[child]):
                    bones.points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
        return MarkerArray(markers=[surface, bones])

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> DiagnosticArray:
        """Build the DiagnosticArray (also used by tests through /diagnostics)."""
        now = time.monotonic()
        cfg = self.node_cfg
        times = [t for t in self._published_times if now - t <= 5.0]
        rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) >= 2 and times[-1] > times[0] else 0.0
        lat = list(self._latencies)
        pipe = list(self._pipeline_ms)
        res = self._last_result
        sync = self.sync
        values = {
            'rate_hz': f'{rate:.2f}',
            'latency_stamp_to_publish_ms_mean': f'{np.mean(lat):.2f}' if lat else 'nan',
            'latency_stamp_to_publish_ms_max': f'{np.max(lat):.2f}' if lat else 'nan',
            'latency_receive_to_publish_ms_mean': f'{np.mean(pipe):.2f}' if pipe else 'nan',
            'sets_tracked': str(self.counters['sets_tracked']),
            'sets_complete': str(self.counters['sets_complete']),
            'sets_partial': str(self.counters['sets_partial']),
            'sets_incomplete': str(self.counters['sets_incomplete']),
            'sets_dropped': str(self.counters['sets_dropped']),
            'sets_dropped_waiting': str(self.counters['sets_dropped_waiting']),
            'sync_messages_dropped': str(sum(sync.stats.dropped.values())) if sync is not None else '0',
            'processing_errors': str(self.counters['processing_errors']),
            'queue_depth': str(self.queue_depth),
            'converged_ratio': f'{np.mean(self._converged):.3f}' if self._converged else 'nan',
            'confidence': f'{res.confidence:.3f}' if res is not None else 'nan',
            'lost': str(bool(res.lost)) if res is not None else 'unknown',
            'iterations': str(res.iterations) if res is not None else '0',
            'cameras_missing_last_set': ','.join(res.cameras_missing) if res is not None else '',
            'malformed_total': str(sum(sum(s.malformed.values()) for s in self.cam_stats.values())),
            'out_of_order_total': str(sum(s.out_of_order for s in self.cam_stats.values())),
        }
        core = self.core
        if core is not None and hasattr(core, 'group_cameras'):
            values['camera_groups'] = ' | '.join(','.join(g) for g in core.group_cameras)
            values['camera_worker_failures'] = str(core.counters.get('worker_failures', 0))
            if core.notes:
                values['camera_workers'] = core.notes[-1]
        for kind in ('model', 'rig'):
            if self._input_error[kind]:
                values[kind] = self._input_error[kind]
            elif self._inputs[kind] is None:
                values[kind] = f'waiting ({self._input_source[kind]})'
            else:
                values[kind] = f'{getattr(self._inputs[kind], "name", "")} ({self._input_source[kind]})'
        
        if res is not None:
            for name, mm in res.constraint_distances_mm.items():
                values[f'constraint_mm/{name}'] = f'{mm:.2f}'
        stale = []
        cam_status = []
        for name, s in self.cam_stats.items():
            age = None if s.last_arrival is None else now - s.last_arrival
            problems = []
            if age is None:
                problems.append('no image received')
            elif age > cfg.stale_timeout:
                problems.append(f'no image for {age:.1f} s')
            if s.info_problem:
                problems.append(s.info_problem)
            if s.malformed:
                problems.append('malformed: ' + ', '.join(f'{k}={v}' for k, v in sorted(s.malformed.items())))
            if s.out_of_order:
                problems.append(f'out_of_order={s.out_of_order}')
            if s.missing_in_sets:
                problems.append(f'missing from {s.missing_in_sets} sets')
            if age is not None and age > cfg.stale_timeout:
                stale.append(name)
            status = DiagnosticStatus(
                level=DiagnosticStatus.WARN if problems else DiagnosticStatus.OK,
                name=f'tracker: camera {name}',
                hardware_id=name,
                message='; '.join(problems) if problems else 'ok',
                values=[
                    KeyValue(key='received', value=str(s.received)),
                    KeyValue(key='missing_in_sets', value=str(s.missing_in_sets)),
                    KeyValue(key='out_of_order', value=str(s.out_of_order)),
                    KeyValue(key='malformed', value=str(sum(s.malformed.values()))),
                    *(KeyValue(key=f'malformed/{k}', value=str(v)) for k, v in sorted(s.malformed.items())),
                    KeyValue(key='last_image_age_s', value='nan' if age is None else f'{age:.3f}'),
                    KeyValue(key='camera_info', value=s.info_problem or 'ok'),
                ],
            )
            cam_status.append(status)
        level = DiagnosticStatus.OK
        messages = []
        if self.core is None:
            # Not tracking yet: say what is missing; a rejected description is an error.
            errors = any(self._input_error.values()) or bool(self._build_error)
            level = DiagnosticStatus.ERROR if errors else DiagnosticStatus.WARN
            messages.append(f'{self._waiting_text()}; {self.counters["sets_dropped_waiting"]} frame sets dropped')
        if stale:
            level = max(level, DiagnosticStatus.WARN)
            messages.append(f'cameras stale: {",".join(stale)}; tracking with the others')
        if self.counters['sets_partial']:
            messages.append(f'{self.counters["sets_partial"]} partial sets')
        if res is not None and res.lost:
            level = max(level, DiagnosticStatus.WARN)
            messages.append('tracking lost')
        if self.cam_stats and len(stale) == len(self.cam_stats):
            level = DiagnosticStatus.ERROR
        main = DiagnosticStatus(
            level=level,
            name='tracker: pipeline',
            hardware_id='constrained_mocap_ros',
            message='; '.join(messages) if messages else 'ok',
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        header = Header(stamp=self.get_clock().now().to_msg())
        return DiagnosticArray(header=header, status=[main, *cam_status])

    def _publish_diagnostics(self) -> None:
        try:
            array = self.diagnostics()
        except RuntimeError:  # a counter dict grew under us (worker thread): next period
            return
        self.pub_diag.publish(array)

    def close(self) -> None:
        """Stop the worker (pending frame sets are abandoned) and log the totals."""
        self._stop.set()
        with self._work_cv:
            self._work_cv.notify_all()
        self._worker.join(timeout=5.0)
        close_core(self.core)
        closing_logger(self).info(f'tracker totals: {dict(self.counters)}')


def main(args: list[str] | None = None) -> None:
    """Console entry point ``tracker``."""
    exit_with(run_node(TrackerNode, args))


if __name__ == '__main__':
    main()
