"""The keypoint_detector node's ROS-free half: which frame sets to detect, the detection, its cost.

The node groups the cameras' images into frame sets (:class:`~constrained_mocap_ros.sync.FrameGrouper`,
as the tracker does), and for every set publishes one ``/<camera>/keypoints`` message per image
(:mod:`constrained_mocap_ros.keypoints.message`): the detected people for the sets
:meth:`FrameSetDetector.due` picks (every ``every_k``-th), an empty message for the others, so the
tracker, which holds a set until its keypoints come, never waits for a frame the detector skips.
"""
from __future__ import annotations

import collections
import time
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.keypoints.errors import KeypointError

from .errors import PipelineError

__all__ = ['FrameSetDetector', 'decode_image', 'detector_source', 'source_keypoint_set']

FloatArray = npt.NDArray[np.float64]


class _Named:
    """A camera known by name only (detectors and keypoint folders need no calibration)."""

    def __init__(self, name: str) -> None:
        self.name = name


def detector_source(spec: str, camera_names: Sequence[str], *, description_bag: str = '',
                    keypoint_set: str = 'halpe26') -> Any:
    """The keypoint source of the detector node (``people(camera, frame, stamp, image)``).

    Args:
        spec: a detector name (:data:`~constrained_mocap_ros.keypoints.detector.DETECTORS`, run on the
            images), ``simulated`` (ground truth of ``description_bag`` projected, with the
            simulated detector's noise, dropouts, outliers and swaps), or an OpenPose JSON folder.
        camera_names: the cameras.
        description_bag: model, rig and ground truth of ``simulated``.
        keypoint_set: the set of ``simulated``.

    Raises:
        PipelineError: unknown spec, missing optional detector, a bag without ground truth.
    """
    from pathlib import Path

    from constrained_mocap_ros.keypoints.detector import DETECTORS, make_detector
    from constrained_mocap_ros.keypoints.openpose import KeypointDirectory
    from constrained_mocap_ros.keypoints.source import DetectorSource

    try:
        if spec == 'simulated':
            from constrained_mocap_ros.keypoints.autoinit import open_keypoint_source

            from .inputs import resolve_tracking_inputs

            inputs = resolve_tracking_inputs(bag=description_bag, cameras=camera_names)
            source, _ = open_keypoint_source('simulated', inputs.model, inputs.cameras, bag_path=description_bag,
                                             keypoint_set=keypoint_set)
            return source
        if spec in DETECTORS:
            return DetectorSource(lambda: make_detector(spec))
        if Path(spec).is_dir():
            return KeypointDirectory(spec, list(camera_names))
    except KeypointError as err:
        msg = f'keypoint_detector: source {spec!r}: {err}'
        raise PipelineError(msg) from err
    msg = (f'keypoint_detector: source {spec!r} is not "simulated", a detector ({", ".join(DETECTORS)}) '
           'or a folder of OpenPose JSON files')
    raise PipelineError(msg)


def source_keypoint_set(spec: str, camera_names: Sequence[str], *, keypoint_set: str = 'halpe26') -> str:
    """The keypoint set the source ``spec`` of :func:`detector_source` publishes, without loading a detector.

    Raises:
        PipelineError: as :func:`detector_source`.
    """
    import importlib
    from pathlib import Path

    from constrained_mocap_ros.keypoints.detector import DETECTORS
    from constrained_mocap_ros.keypoints.openpose import KeypointDirectory

    if spec == 'simulated':
        return keypoint_set
    try:
        if spec in DETECTORS:
            module, _, cls = DETECTORS[spec].partition(':')
            return str(getattr(importlib.import_module(module), cls).keypoint_set)
        if Path(spec).is_dir():
            return KeypointDirectory(spec, list(camera_names)).keypoint_set.name
    except (ImportError, AttributeError, KeypointError) as err:
        msg = f'keypoint source {spec!r}: {err}'
        raise PipelineError(msg) from err
    return detector_source(spec, camera_names).keypoint_set.name  # raises the error naming the spec


def decode_image(raw: bytes, *, compressed: bool, topic: str) -> npt.NDArray[np.uint8]:
    """RGB uint8 (H, W, 3) of a serialized sensor_msgs/Image or CompressedImage.

    Raises:
        MocapError: bytes that are not such a message, or an encoding the package cannot read (naming ``topic``).
    """
    from constrained_mocap_ros.bag import rgb_from_msg, typestore

    msgtype = 'sensor_msgs/msg/CompressedImage' if compressed else 'sensor_msgs/msg/Image'
    try:
        msg = typestore().deserialize_cdr(bytes(raw), msgtype)
    except Exception as err:  # noqa: BLE001 - rosbags raises several kinds for bad bytes
        msg_ = f'{topic}: not a {msgtype}: {err!r}'
        raise PipelineError(msg_) from err
    return rgb_from_msg(msg, topic=topic)


class FrameSetDetector:
    """Detects the people of chosen frame sets and keeps the counts and the cost.

    Args:
        source: the keypoint source (:func:`detector_source`).
        every_k: detect every k-th frame set (the 0th, k-th, 2k-th, ...).

    Attributes:
        counters: ``sets_received``, ``sets_detected``, ``sets_skipped`` (not due), ``sets_busy``
            (due, but a newer one replaced it while the detector was busy; live mode),
            ``images_detected``, ``images_unusable``, ``detector_failures``.
        image_ms: detection time per image of the last images (ms).
    """

    def __init__(self, source: Any, every_k: int = 1) -> None:
        if int(every_k) < 1:
            msg = f'keypoint_detector: every_k must be >= 1, got {every_k!r}'
            raise PipelineError(msg)
        self.source = source
        self.every_k = int(every_k)
        self.counters: collections.Counter[str] = collections.Counter()
        self.image_ms: collections.deque[float] = collections.deque(maxlen=200)
        self._index = 0

    @property
    def keypoint_set(self) -> Any:
        """The source's :class:`~constrained_mocap_ros.keypoints.sets.KeypointSet`."""
        return self.source.keypoint_set

    def due(self) -> tuple[int, bool]:
        """Count one received frame set: ``(its index, whether it is to be detected)``."""
        index, self._index = self._index, self._index + 1
        self.counters['sets_received'] += 1
        due = index % self.every_k == 0
        if not due:
            self.counters['sets_skipped'] += 1
        return index, due

    def detect(self, index: int, stamp_ns: int, images: Mapping[str, npt.NDArray[np.uint8] | None]) -> tuple[dict[str, FloatArray], list[str]]:
        """People per camera of one frame set (None images: unusable, answered with nobody).

        Returns:
            ``(people, problems)``: camera -> (P, K, 3) for every camera of ``images``; one line per
            failed detection.
        """
        k = len(self.keypoint_set)
        out: dict[str, FloatArray] = {}
        problems: list[str] = []
        self.counters['sets_detected'] += 1
        for camera, rgb in images.items():
            out[camera] = np.zeros((0, k, 3))
            if rgb is None:
                continue
            began = time.perf_counter()
            try:
                people = np.asarray(self.source.people(camera, index, stamp_ns, rgb), dtype=np.float64)
            except Exception as err:  # noqa: BLE001 - a detector failure costs one image, not the node
                self.counters['detector_failures'] += 1
                problems.append(f'{camera}: detection failed on frame set {index}: {err!r}')
                continue
            self.image_ms.append((time.perf_counter() - began) * 1e3)
            self.counters['images_detected'] += 1
            out[camera] = people.reshape(-1, k, 3)
        return out, problems

    def values(self) -> dict[str, str]:
        """The /diagnostics values."""
        ms = list(self.image_ms)
        return {
            'keypoint_set': self.keypoint_set.name,
            'every_k': str(self.every_k),
            **{k: str(self.counters.get(k, 0)) for k in ('sets_received', 'sets_detected', 'sets_skipped', 'sets_busy',
                                                         'images_detected', 'images_unusable', 'detector_failures')},
            'ms_per_image_median': f'{np.median(ms):.2f}' if ms else 'nan',
            'ms_per_image_p95': f'{np.percentile(ms, 95):.2f}' if ms else 'nan',
        }
