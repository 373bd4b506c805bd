"""Parameters of the four nodes, one frozen dataclass each (field names = ROS parameter names = YAML keys).

The nodes declare their parameters from these classes (``nodes.common.declare_parameters``, with
the docstring descriptions and the metadata ranges of :mod:`.parameters`); the tracker node also
declares every :class:`~constrained_mocap_ros.region.TrackerConfig` field. ``constrained-mocap run
--write-params`` writes the tracker's parameter files from here (:func:`default_parameter_files`)
without importing rclpy.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from .errors import PipelineError
from .parameters import check_field_values, field_defaults, field_docs, parameter_file_text
from constrained_mocap_ros.sync import DEFAULT_PARTIAL_TIMEOUT_S, DEFAULT_QUEUE_SIZE, DEFAULT_SLOP_S
from constrained_mocap_ros.bag.topics import (
    JOINT_STATES_TOPIC,
    ROS_DIAGNOSTICS_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TRACKER_ACK_TOPIC,
    TRACKER_TF_STATIC_TOPIC,
    TRACKER_TF_TOPIC,
)
from .live import EFFORT_STEPS
from .results import TF_MODES

__all__ = [
    'NO_OUTPUT_STATUS',
    'BagPlayerConfig',
    'CameraIngestConfig',
    'KeypointDetectorConfig',
    'RecorderConfig',
    'TrackerNodeConfig',
    'default_parameter_files',
]

#: Exit status of the tracker node when frame sets came but every one failed (no pose was
#: published); ``constrained-mocap run`` reports it as a failed run.
NO_OUTPUT_STATUS = 3


def _range(lo: float, hi: float) -> dict[str, Any]:
    return {'range': (lo, hi)}


def _choices(*values: str) -> dict[str, Any]:
    return {'choices': values}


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
        work_queue_size: Frame sets waiting for the worker in live mode (1: only the newest;
            an older waiting set is dropped, so the tracker never works through stale ones).
        effort_floor: The lowest effort step live mode goes down to when behind
            (pipeline/live.py: ``full``, ``render_once``, ``camera_subset``, ``fewer_iterations``,
            ``no_limb_search``, ``fewest_iterations``); a higher floor keeps accuracy and tracks fewer sets.
        stale_timeout: A camera silent this long is reported stale (s).
        world_frame: Parent frame of the published poses.
        publish_tf: Publish the poses as transforms (tf_topic, and /tf where tf2_msgs is
            installed); false = /joint_states and /mocap/root_pose only.
        tf_mode: ``segments``: world -> every segment frame (a flat tree for TF viewers; do
            not run robot_state_publisher next to it); ``root``: world -> the root segment
            only, robot_state_publisher with the URDF (export-urdf or /robot_description)
            turns /joint_states into the other links.
        tf_topic: Topic of the TransformStamped poses.
        publish_description: Publish the model's URDF on /robot_description and the rig
            cameras (world -> <camera>_optical) on tf_static_topic (and /tf_static where
            tf2_msgs is installed), latched, once model and rig are known.
        tf_static_topic: Topic of the latched TransformStamped camera poses.
        ack_topic: Flow-control acks for the player; '' = none.
        wait_for_output_subscribers: Send ``ready`` only when every topic of
            ``wait_for_outputs`` has this many subscribers (so a recorder misses nothing).
        wait_for_outputs: Output topics the ``ready`` condition looks at.
        diagnostics_period: Period of /diagnostics (s).
        marker_every: Publish the MarkerArray every N-th frame set; 0 = never.
        dry_run: Decode and validate frame sets and acknowledge them without running
            the core or publishing results (transport benchmark only).
        keypoint_set: Keypoint set of ``/<camera>/keypoints`` (geometry_msgs/PolygonStamped,
            keypoints/message.py; e.g. blazepose33, halpe26); '' = no keypoint input (the
            node does not subscribe them and tracks as without keypoints). With it, each
            frame set waits up to keypoint_timeout for its cameras' keypoints, which give
            keypoint rows (weight keypoint_weight) and re-initialisation.
        keypoint_timeout: Longest wait of a frame set for its keypoint messages (s); sets
            whose keypoints do not come in time are tracked without them and counted. Also the
            longest the node's ``ready`` (which starts a flow-controlled replay) waits for every
            camera's keypoint topic to have a publisher (pipeline.keypoint_input.KeypointPublishersWait).
        keypoint_map: Keypoint map YAML (``keypoints:`` list); '' = the model's own section.
        keypoint_reinit_frames: Lost frame sets in a row whose keypoints disagree with the
            estimate before the whole body is re-initialised from the keypoints (a full
            keypoint fit on the core thread: seconds of CPU); 0 = never.
        sources: In-process source (pipeline/video_source.py): one per tracked camera, in
            camera order, a V4L2 index or device, a video file, an image folder or glob, read
            by the tracker itself (no image topics; only the results cross DDS); empty = subscribe
            to the image topics. In ``live`` mode files are played at their frame rate and the
            sets already overdue when the source is behind are skipped unread (counted
            ``source_sets_skipped``); in ``replay`` every set is tracked.
        source_rate: Frame rate of image-folder sources (Hz); videos have their own.
        source_scale: The in-process source's frames and the rig's cameras are tracked at this
            factor on the calibrated size, as ``ingest --scale`` makes a bag (the frames resized
            with ``cv2.INTER_AREA`` on the source's thread, the intrinsics with them:
            ``Camera.scaled``): e.g. 0.125 tracks 1080x1920 phone videos at 135x240. The frames
            must still have the calibrated size. 1 = as calibrated. Not with ``keypoint_set``
            (keypoint messages are pixels of the detector's images, not of the scaled ones).
        source_loop: Start the source files again at their end; else stop reading there.
        stop_timeout: On SIGINT/SIGTERM, how long the tracker waits for the frame set in progress
            to be tracked and published before it exits (s; a second signal exits at once).
            Sets still waiting are dropped and acknowledged as such.
    """

    model: str = ''
    rig: str = ''
    description_bag: str = ''
    cameras: tuple[str, ...] = ()
    initial_pose_file: str = ''
    compressed: bool = False
    image_reliability: str = dataclasses.field(default='best_effort', metadata=_choices('best_effort', 'reliable'))
    mode: str = dataclasses.field(default='replay', metadata=_choices('replay', 'live'))
    queue_size: int = dataclasses.field(default=DEFAULT_QUEUE_SIZE, metadata=_range(1, 1000))
    slop: float = dataclasses.field(default=DEFAULT_SLOP_S, metadata=_range(0.0, 10.0))
    partial_timeout: float = dataclasses.field(default=DEFAULT_PARTIAL_TIMEOUT_S, metadata=_range(0.0, 60.0))
    min_cameras: int = dataclasses.field(default=1, metadata=_range(1, 64))
    work_queue_size: int = dataclasses.field(default=1, metadata=_range(1, 1000))
    effort_floor: str = dataclasses.field(default=EFFORT_STEPS[-1], metadata=_choices(*EFFORT_STEPS))
    stale_timeout: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))
    world_frame: str = 'world'
    publish_tf: bool = True
    tf_mode: str = dataclasses.field(default='segments', metadata=_choices(*TF_MODES))
    tf_topic: str = TRACKER_TF_TOPIC
    publish_description: bool = True
    tf_static_topic: str = TRACKER_TF_STATIC_TOPIC
    ack_topic: str = TRACKER_ACK_TOPIC
    wait_for_output_subscribers: int = dataclasses.field(default=0, metadata=_range(0, 100))
    wait_for_outputs: tuple[str, ...] = (JOINT_STATES_TOPIC,)
    diagnostics_period: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))
    marker_every: int = dataclasses.field(default=1, metadata=_range(0, 100000))
    dry_run: bool = False
    keypoint_set: str = ''
    keypoint_timeout: float = dataclasses.field(default=0.3, metadata=_range(0.0, 60.0))
    keypoint_map: str = ''
    keypoint_reinit_frames: int = dataclasses.field(default=2, metadata=_range(0, 100000))
    sources: tuple[str, ...] = ()
    source_rate: float = dataclasses.field(default=30.0, metadata=_range(0.1, 10000.0))
    source_scale: float = dataclasses.field(default=1.0, metadata=_range(0.01, 1.0))
    source_loop: bool = False
    stop_timeout: float = dataclasses.field(default=10.0, metadata=_range(0.0, 3600.0))

    def __post_init__(self) -> None:
        check_field_values(self, what='tracker')
        if self.keypoint_set:
            from constrained_mocap_ros.keypoints.sets import KEYPOINT_SETS

            if self.keypoint_set not in KEYPOINT_SETS:
                msg = f'tracker: keypoint_set {self.keypoint_set!r} is not a keypoint set (known: {", ".join(KEYPOINT_SETS)})'
                raise PipelineError(msg)
            if self.source_scale != 1.0:
                msg = (f'tracker: source_scale {self.source_scale} with keypoint_set {self.keypoint_set!r}: keypoint '
                       'messages are pixels of the detector\'s images, not of the scaled ones; use source_scale 1')
                raise PipelineError(msg)
        if self.source_scale != 1.0 and not self.sources:
            msg = (f'tracker: source_scale {self.source_scale} needs the in-process source (parameter sources; '
                   '`run --in-process`): images from topics are tracked at the size they come in')
            raise PipelineError(msg)
        object.__setattr__(self, 'cameras', tuple(self.cameras))
        object.__setattr__(self, 'sources', tuple(self.sources))
        object.__setattr__(self, 'wait_for_outputs', tuple(self.wait_for_outputs))


@dataclasses.dataclass(frozen=True)
class BagPlayerConfig:
    """Parameters of the bag_player (the ``ros2 bag play`` option each one mirrors in brackets).

    Attributes:
        bag: Bag directory (or the .mcap/.db3 file's directory) to play. Required.
        rate: Playback speed factor [--rate].
        loop: Start again at the end [--loop].
        start_offset: Skip this much of the bag's start (s) [--start-offset].
        start_paused: Wait for false on ~/pause (std_msgs/Bool) before playing
            [--start-paused]; true there pauses again.
        topics: Topics to play; empty = all [--topics].
        remap: ``from:=to`` topic remappings [--remap].
        clock: Publish rosgraph_msgs/Clock on /clock with the bag time [--clock].
        qos_overrides: YAML ``{topic: {reliability, durability, history, depth}}`` file
            [--qos-profile-overrides-path]; other topics use the bag's offered profiles.
        reliable: Offer reliable QoS on every topic, whatever the bag recorded (lossless replay).
        wait_for_subscribers: Before playing, wait until every flow topic has this many
            matched subscriptions (subscriber_timeout at most).
        clock_subscribers: With clock, also wait for this many /clock subscriptions.
        subscriber_timeout: Longest wait for subscribers and for ready (s).
        ack_topic: std_msgs/Header topic on which the consumer acknowledges each frame set by
            its stamp; '' = no flow control.
        ack_window: Frame sets in flight before the player waits for an ack.
        ack_timeout: Give up waiting for one ack after this (s).
        max_ack_timeouts: Stop playing (exit status 1) after this many ack timeouts in a row:
            the consumer is gone (0 = never stop).
        flow_topics: Topics whose header stamps define frame sets; empty = every Image and
            CompressedImage topic played.
        flow_slop: A flow stamp less than this from the first stamp of a set in flight belongs
            to that set (s); give it the tracker's slop.
        exit_when_done: Exit after the last message (and the last ack).
        progress_file: After each ack, write the count of acknowledged frame sets into this
            file (``run`` shows it as progress); '' = none.
    """

    bag: str = ''
    rate: float = dataclasses.field(default=1.0, metadata=_range(1e-3, 1e3))
    loop: bool = False
    start_offset: float = dataclasses.field(default=0.0, metadata=_range(0.0, 1e9))
    start_paused: bool = False
    topics: tuple[str, ...] = ()
    remap: tuple[str, ...] = ()
    clock: bool = False
    qos_overrides: str = ''
    reliable: bool = False
    wait_for_subscribers: int = dataclasses.field(default=0, metadata=_range(0, 100))
    clock_subscribers: int = dataclasses.field(default=0, metadata=_range(0, 100))
    subscriber_timeout: float = 10.0
    ack_topic: str = ''
    ack_window: int = dataclasses.field(default=2, metadata=_range(1, 1000))
    ack_timeout: float = 5.0
    max_ack_timeouts: int = dataclasses.field(default=3, metadata=_range(0, 1_000_000))
    flow_topics: tuple[str, ...] = ()
    flow_slop: float = dataclasses.field(default=0.0, metadata=_range(0.0, 10.0))
    exit_when_done: bool = True
    progress_file: str = ''

    def __post_init__(self) -> None:
        check_field_values(self, what='bag_player')


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Parameters of the recorder.

    Attributes:
        output: Bag directory to create (must not exist). Required.
        storage: ``mcap`` or ``sqlite3``.
        topics: Topics to record, ``name`` or ``name:pkg/msg/Type``. Required.
        tf_topics: Topics of TransformStamped written to tf_output as TFMessage instead of themselves.
        tf_output: Topic of the TFMessages in the bag.
        tf_static_topics: Topics of latched TransformStamped written to tf_static_output as
            TFMessage (latched) instead of themselves.
        tf_static_output: Topic of the static TFMessages in the bag.
        log_time: ``header``: a message's bag time is its header stamp (a message without
            one gets the stamp of the last stamped message, so a replay keeps poses and
            images in step); ``receive``: the recorder's clock at arrival (ros2 bag record).
        node_clock_topics: Topics whose header stamps are a node's clock, not the image
            time (with log_time header they get the stamp of the last stamped message).
        discovery_period: How often to look for publishers of missing topics (s).
        flush_period: Checkpoint interval of the bag (s): at most this much is lost when the
            recorder is killed (see bag.crash_safe).
        receive_log: File the recorder appends to, unbuffered (it survives a kill -9): one line
            per received message (``R receive_ns topic n crc32``, the n-th of its topic and the
            CRC-32 of its serialized bytes), one per checkpoint (``C done_ns messages_durable``) and
            one per transport loss the middleware reported (``L ns topic total_lost``); tells delivery
            (what arrived when) from recording (what was durable when). '' = none.
        diagnostics_period: Period of the recorder's /diagnostics status (s), published once messages
            were lost in transport: messages received and lost per topic.
    """

    output: str = ''
    storage: str = dataclasses.field(default='mcap', metadata=_choices('mcap', 'sqlite3'))
    topics: tuple[str, ...] = ()
    tf_topics: tuple[str, ...] = (TRACKER_TF_TOPIC,)
    tf_output: str = TF_TOPIC
    tf_static_topics: tuple[str, ...] = (TRACKER_TF_STATIC_TOPIC,)
    tf_static_output: str = TF_STATIC_TOPIC
    log_time: str = dataclasses.field(default='header', metadata=_choices('header', 'receive'))
    node_clock_topics: tuple[str, ...] = (ROS_DIAGNOSTICS_TOPIC,)
    discovery_period: float = dataclasses.field(default=0.1, metadata=_range(0.01, 10.0))
    flush_period: float = dataclasses.field(default=1.0, metadata=_range(0.05, 60.0))
    receive_log: str = ''
    diagnostics_period: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))

    def __post_init__(self) -> None:
        check_field_values(self, what='recorder')


@dataclasses.dataclass(frozen=True)
class CameraIngestConfig:
    """Parameters of camera_ingest.

    Attributes:
        cameras: Camera names. Required.
        sources: One per camera: a V4L2 index (0) or device (/dev/video0), a video file,
            an image folder (sorted *.png/*.jpg/...) or a glob pattern.
        camera_info_urls: One per camera (or empty): calibration YAML URLs; '' = no
            CameraInfo for that camera.
        frame_ids: One per camera (or empty = ``<name>_optical``).
        rate: Publishing rate, the lockstep tick (Hz).
        encoding: ``rgb8``, ``bgr8`` or ``mono8``.
        roi: ``[x, y, width, height]`` crop applied first (px); zeros = full image.
        resize: ``[width, height]`` after the crop (px); zeros = no resize.
        compressed: Also publish JPEG CompressedImage.
        jpeg_quality: JPEG quality, 1..100.
        loop: At the end of a file/folder start again; else stop.
        exit_at_eof: Exit when the sources ended (and loop is off).
        reliable: Publish images reliable instead of with sensor-data (best-effort) QoS.
        preload: Decode image-folder frames once at start (keeps file decoding out of benchmarks).
        wait_for_subscribers: Publish the first frame set only once every image topic (and the
            CameraInfo topic of every calibrated camera) has this many subscribers (0: at once); ``run --source`` waits for the tracker, so short
            sources are not played before it listens.
        subscriber_timeout: Seconds to wait for them; then publish anyway (logged).
        ack_topic: The tracker's frame-set answers (std_msgs/Header, the tracker's ``ack_topic``).
            When set, the node exits at the end of the sources only once the tracker has answered
            (``done`` or ``dropped``) the last frame set published, so a run stopped after it does
            not lose the set in progress; '' = exit at once. ``run --source`` sets it.
        drain_timeout: Seconds to wait for that answer; then exit anyway (logged).
    """

    cameras: tuple[str, ...] = ()
    sources: tuple[str, ...] = ()
    camera_info_urls: tuple[str, ...] = ()
    frame_ids: tuple[str, ...] = ()
    rate: float = dataclasses.field(default=30.0, metadata=_range(0.01, 1000.0))
    encoding: str = dataclasses.field(default='rgb8', metadata=_choices('rgb8', 'bgr8', 'mono8'))
    roi: tuple[int, ...] = (0, 0, 0, 0)
    resize: tuple[int, ...] = (0, 0)
    compressed: bool = False
    jpeg_quality: int = dataclasses.field(default=90, metadata=_range(1, 100))
    loop: bool = False
    exit_at_eof: bool = True
    reliable: bool = False
    preload: bool = False
    wait_for_subscribers: int = dataclasses.field(default=0, metadata=_range(0, 100))
    subscriber_timeout: float = dataclasses.field(default=60.0, metadata=_range(0.0, 3600.0))
    ack_topic: str = ''
    drain_timeout: float = dataclasses.field(default=10.0, metadata=_range(0.0, 3600.0))

    def __post_init__(self) -> None:
        check_field_values(self, what='camera_ingest')
        n = len(self.cameras)
        if self.cameras and len(self.sources) != n:
            msg = f'{n} cameras {list(self.cameras)} but {len(self.sources)} sources {list(self.sources)}'
            raise PipelineError(msg)
        for label in ('camera_info_urls', 'frame_ids'):
            values = getattr(self, label)
            if values and len(values) != n:
                msg = f'parameter {label} has {len(values)} entries for {n} cameras'
                raise PipelineError(msg)
        if len(self.roi) != 4 or len(self.resize) != 2 or min((*self.roi, *self.resize)) < 0:
            msg = f'roi {list(self.roi)} must be 4 and resize {list(self.resize)} 2 non-negative integers'
            raise PipelineError(msg)


CORE_YAML_HEADER = (
    '# Tracker core parameters (region.TrackerConfig): the ROS parameter file of the tracker node\n'
    '# (`--params-file config/tracker.yaml`) and the `--config` of the offline `constrained-mocap track`,\n'
    '# so both run the same configuration. Keys are TrackerConfig field names; the node declares them\n'
    '# from the dataclass and validates every change with it. Node-side keys: config/tracker_node.yaml.\n'
    '# Generated from the dataclass defaults: constrained-mocap run --write-params config\n'
)
NODE_YAML_HEADER = (
    '# Tracker node parameters (pipeline.node_configs.TrackerNodeConfig): inputs, topics, synchronisation,\n'
    '# queueing. Pass together with config/tracker.yaml:\n'
    '#   tracker --ros-args --params-file config/tracker.yaml --params-file config/tracker_node.yaml\n'
    '# slop, partial_timeout, stale_timeout, diagnostics_period in seconds.\n'
    '# Generated from the dataclass defaults: constrained-mocap run --write-params config\n'
)


def default_parameter_files() -> dict[str, str]:
    """``{'tracker.yaml': text, 'tracker_node.yaml': text}`` from the dataclass defaults."""
    from constrained_mocap_ros.region import TrackerConfig

    return {
        'tracker.yaml': parameter_file_text(TrackerConfig().to_dict(), field_docs(TrackerConfig),
                                            CORE_YAML_HEADER, 'tracker'),
        'tracker_node.yaml': parameter_file_text(field_defaults(TrackerNodeConfig), field_docs(TrackerNodeConfig),
                                                 NODE_YAML_HEADER, 'tracker'),
    }


@dataclasses.dataclass(frozen=True)
class KeypointDetectorConfig:
    """Parameters of the keypoint_detector node (2D keypoints off the tracker's hot path).

    Attributes:
        cameras: Camera names whose images are detected. Required.
        source: ``blazepose`` (or another registered detector, run on the images),
            ``simulated`` (ground-truth projections of ``description_bag``, for synthetic bags)
            or a folder of OpenPose JSON files (frame k = the k-th frame set).
        description_bag: Bag with /mocap/model, /mocap/rig and ground truth (``simulated`` only).
        keypoint_set: Set of the ``simulated`` source (the detector's own set otherwise).
        every_k: Detect every k-th frame set (1 = every one); the others are answered with an
            empty keypoint message at once, so the tracker does not wait for them.
        mode: ``replay``: every scheduled set is detected, in order (nothing dropped; the
            player paces on the tracker); ``live``: when the detector is busy only the newest
            scheduled set waits, an older waiting one is answered empty and counted.
        compressed: Subscribe to ``<camera>/image_raw/compressed`` instead.
        image_reliability: ``best_effort`` (sensor-data QoS) or ``reliable``.
        queue_size: Grouping queue per camera.
        slop: Largest stamp spread inside a frame set (s).
        partial_timeout: Wait for a late camera before detecting without it (s); 0 = never.
        diagnostics_period: Period of /diagnostics (s).
    """

    cameras: tuple[str, ...] = ()
    source: str = 'blazepose'
    description_bag: str = ''
    keypoint_set: str = 'halpe26'
    every_k: int = dataclasses.field(default=1, metadata=_range(1, 100000))
    mode: str = dataclasses.field(default='live', metadata=_choices('replay', 'live'))
    compressed: bool = False
    image_reliability: str = dataclasses.field(default='best_effort', metadata=_choices('best_effort', 'reliable'))
    queue_size: int = dataclasses.field(default=DEFAULT_QUEUE_SIZE, metadata=_range(1, 1000))
    slop: float = dataclasses.field(default=DEFAULT_SLOP_S, metadata=_range(0.0, 10.0))
    partial_timeout: float = dataclasses.field(default=DEFAULT_PARTIAL_TIMEOUT_S, metadata=_range(0.0, 60.0))
    diagnostics_period: float = dataclasses.field(default=1.0, metadata=_range(0.01, 3600.0))

    def __post_init__(self) -> None:
        check_field_values(self, what='keypoint_detector')
        object.__setattr__(self, 'cameras', tuple(self.cameras))
        if not self.cameras:
            raise PipelineError('keypoint_detector: parameter cameras is empty; name the cameras to detect')
        if self.source == 'simulated' and not self.description_bag:
            raise PipelineError('keypoint_detector: source simulated needs description_bag (a bag with ground truth)')
