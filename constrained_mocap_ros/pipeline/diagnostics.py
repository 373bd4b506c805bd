"""diagnostic_msgs/DiagnosticArray content of the nodes (rosbags messages, no rclpy).

:func:`diagnostic_array` and :func:`diagnostic_status` build any node's report;
:func:`tracker_diagnostics` is the tracker's: one ``tracker: pipeline`` status (rates, latencies,
counters, the last frame's confidence, model/rig state) and one ``tracker: camera <name>`` status
per camera, from a :class:`TrackerHealth` snapshot the node fills in.
"""
from __future__ import annotations

import collections
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    'ERROR',
    'OK',
    'WARN',
    'CameraStats',
    'TrackerHealth',
    'diagnostic_array',
    'diagnostic_status',
    'tracker_diagnostics',
]

#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2
#: Published sets within this window (s) give the reported rate.
RATE_WINDOW_S = 5.0


def _types() -> Any:
    from constrained_mocap_ros.bag import typestore

    return typestore().types


def diagnostic_status(level: int, name: str, message: str, hardware_id: str, values: Mapping[str, str]) -> Any:
    """diagnostic_msgs/DiagnosticStatus with ``values`` as KeyValue pairs (in order)."""
    t = _types()
    key_value = t['diagnostic_msgs/msg/KeyValue']
    return t['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name=name, message=message, hardware_id=hardware_id,
        values=[key_value(key=k, value=v) for k, v in values.items()],
    )


def diagnostic_array(stamp_ns: int, statuses: Sequence[Any]) -> Any:
    """diagnostic_msgs/DiagnosticArray stamped ``stamp_ns`` (ns)."""
    from constrained_mocap_ros.bag import header_to_msg

    return _types()['diagnostic_msgs/msg/DiagnosticArray'](header=header_to_msg(stamp_ns, ''), status=list(statuses))


@dataclasses.dataclass
class CameraStats:
    """What the tracker node counts per camera.

    Attributes:
        received: image messages received.
        out_of_order: images dropped for a stamp not after the previous one.
        missing_in_sets: frame sets without this camera.
        malformed: unusable images by kind (encoding, size_mismatch, camera_info, ...).
        last_arrival: monotonic time of the last accepted image (s).
        info_problem: why the CameraInfo is not usable ('' = usable).
        info_size: ``(width, height)`` of the last CameraInfo (px).
    """

    received: int = 0
    out_of_order: int = 0
    missing_in_sets: int = 0
    malformed: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    last_arrival: float | None = None
    info_problem: str = 'no CameraInfo yet'
    info_size: tuple[int, int] | None = None

    def skipped_images(self) -> dict[str, int]:
        """Images skipped so far by kind: out_of_order and the malformed kinds (not camera_info:
        those are CameraInfo messages), the per-frame ``skipped_images`` (pipeline.SkippedImages)."""
        counts = {k: v for k, v in dict(self.malformed).items() if k != 'camera_info' and v}
        if self.out_of_order:
            counts['out_of_order'] = self.out_of_order
        return counts


@dataclasses.dataclass(frozen=True)
class TrackerHealth:
    """A snapshot of the tracker node's state for :func:`tracker_diagnostics`.

    Attributes:
        now: monotonic time of the snapshot (s).
        stale_timeout: a camera silent this long is stale (s).
        published_times: monotonic times the last frame sets were done (s).
        latencies_ms: stamp -> publish latencies of the last frame sets (ms).
        pipeline_ms: receive -> publish times of the last frame sets (ms).
        converged: converged flags of the last results.
        counters: the node's counters (sets_tracked, sets_partial, ...).
        sync_messages_dropped: messages the synchronizer dropped.
        queue_depth: frame sets waiting for the worker.
        last_result: the last FrameResult, or None.
        cameras: per camera name, its :class:`CameraStats`.
        tracking: the core is built (else the node waits for model and rig).
        waiting: what the node waits for (and the rejections), when not tracking.
        input_failed: a description was rejected or the core could not be built.
        inputs: ``{'model': text, 'rig': text}``, the state of each input.
        camera_groups: the core's camera groups, or None.
        worker_failures: camera worker failures of the core.
        worker_note: the core's last note on its camera workers ('' = none).
        keypoints: the keypoint input's values (pipeline.keypoint_input.keypoint_values), None without.
    """

    now: float
    stale_timeout: float
    published_times: Sequence[float]
    latencies_ms: Sequence[float]
    pipeline_ms: Sequence[float]
    converged: Sequence[bool]
    counters: Mapping[str, int]
    sync_messages_dropped: int
    queue_depth: int
    last_result: Any
    cameras: Mapping[str, CameraStats]
    tracking: bool
    waiting: str
    input_failed: bool
    inputs: Mapping[str, str]
    camera_groups: Sequence[Sequence[str]] | None = None
    worker_failures: int = 0
    worker_note: str = ''
    keypoints: Mapping[str, str] | None = None


def _pipeline_values(h: TrackerHealth) -> dict[str, str]:
    times = [t for t in h.published_times if h.now - t <= RATE_WINDOW_S]
    rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) >= 2 and times[-1] > times[0] else 0.0
    lat, pipe, res, c = list(h.latencies_ms), list(h.pipeline_ms), h.last_result, h.counters
    values = {
        'rate_hz': f'{rate:.2f}',
        'latency_stamp_to_publish_ms_mean': f'{np.mean(lat):.2f}' if lat else 'nan',
        'latency_stamp_to_publish_ms_max': f'{np.max(lat):.2f}' if lat else 'nan',
        'latency_receive_to_publish_ms_mean': f'{np.mean(pipe):.2f}' if pipe else 'nan',
        'sets_tracked': str(c.get('sets_tracked', 0)),
        'sets_complete': str(c.get('sets_complete', 0)),
        'sets_partial': str(c.get('sets_partial', 0)),
        'sets_incomplete': str(c.get('sets_incomplete', 0)),
        'sets_dropped': str(c.get('sets_dropped', 0)),
        'sets_dropped_waiting': str(c.get('sets_dropped_waiting', 0)),
        'source_sets_skipped': str(c.get('source_sets_skipped', 0)),
        'sync_messages_dropped': str(h.sync_messages_dropped),
        'processing_errors': str(c.get('processing_errors', 0)),
        'queue_depth': str(h.queue_depth),
        'converged_ratio': f'{np.mean(list(h.converged)):.3f}' if h.converged else 'nan',
        'confidence': f'{res.confidence:.3f}' if res is not None else 'nan',
        'lost': str(bool(res.lost)) if res is not None else 'unknown',
        'iterations': str(res.iterations) if res is not None else '0',
        'cameras_missing_last_set': ','.join(res.cameras_missing) if res is not None else '',
        'malformed_total': str(sum(sum(s.malformed.values()) for s in h.cameras.values())),
        'out_of_order_total': str(sum(s.out_of_order for s in h.cameras.values())),
    }
    if h.camera_groups is not None:
        values['camera_groups'] = ' | '.join(','.join(g) for g in h.camera_groups)
        values['camera_worker_failures'] = str(h.worker_failures)
        if h.worker_note:
            values['camera_workers'] = h.worker_note
    values.update(h.inputs)
    values.update(h.keypoints or {})
    if res is not None:
        for name, mm in res.constraint_distances_mm.items():
            values[f'constraint_mm/{name}'] = f'{mm:.2f}'
    return values


def _camera_status(name: str, s: CameraStats, now: float, stale_timeout: float) -> tuple[Any, bool]:
    """The camera's DiagnosticStatus and whether it is stale."""
    age = None if s.last_arrival is None else now - s.last_arrival
    problems = []
    if age is None:
        problems.append('no image received')
    elif age > stale_timeout:
        problems.append(f'no image for {age:.1f} s')
    if s.info_problem:
        problems.append(s.info_problem)
    if s.malformed:
        problems.append('malformed: ' + ', '.join(f'{k}={v}' for k, v in sorted(s.malformed.items())))
    if s.out_of_order:
        problems.append(f'out_of_order={s.out_of_order}')
    if s.missing_in_sets:
        problems.append(f'missing from {s.missing_in_sets} sets')
    values = {
        'received': str(s.received),
        'missing_in_sets': str(s.missing_in_sets),
        'out_of_order': str(s.out_of_order),
        'malformed': str(sum(s.malformed.values())),
        **{f'malformed/{k}': str(v) for k, v in sorted(s.malformed.items())},
        'last_image_age_s': 'nan' if age is None else f'{age:.3f}',
        'camera_info': s.info_problem or 'ok',
    }
    status = diagnostic_status(WARN if problems else OK, f'tracker: camera {name}',
                               '; '.join(problems) if problems else 'ok', name, values)
    return status, age is not None and age > stale_timeout


def tracker_diagnostics(health: TrackerHealth, stamp_ns: int) -> Any:
    """The tracker's DiagnosticArray (see the module docstring), stamped ``stamp_ns`` (ns)."""
    values = _pipeline_values(health)
    stale, cam_status = [], []
    for name, s in health.cameras.items():
        status, is_stale = _camera_status(name, s, health.now, health.stale_timeout)
        cam_status.append(status)
        if is_stale:
            stale.append(name)
    level = OK
    messages = []
    c = health.counters
    if not health.tracking:
        # Not tracking yet: say what is missing; a rejected description is an error.
        level = ERROR if health.input_failed else WARN
        messages.append(f'{health.waiting}; {c.get("sets_dropped_waiting", 0)} frame sets dropped')
    if stale:
        level = max(level, WARN)
        messages.append(f'cameras stale: {",".join(stale)}; tracking with the others')
    if c.get('sets_partial', 0):
        messages.append(f'{c["sets_partial"]} partial sets')
    if c.get('source_sets_skipped', 0):
        messages.append(f'in-process source behind its frame rate: {c["source_sets_skipped"]} sets skipped unread')
    kp = health.keypoints or {}
    if int(kp.get('keypoint_messages_bad', 0)):
        level = max(level, WARN)
        messages.append(f'{kp["keypoint_messages_bad"]} keypoint messages refused: {kp.get("keypoint_last_problem", "")}')
    if int(kp.get('keypoint_cameras_missing', 0)):
        messages.append(f'keypoints missing for {kp["keypoint_cameras_missing"]} camera images (keypoint_timeout)')
    res = health.last_result
    if res is not None and res.lost:
        level = max(level, WARN)
        messages.append('tracking lost')
    if health.cameras and len(stale) == len(health.cameras):
        level = ERROR
    main = diagnostic_status(level, 'tracker: pipeline', '; '.join(messages) if messages else 'ok',
                             'constrained_mocap_ros', values)
    return diagnostic_array(stamp_ns, [main, *cam_status])
