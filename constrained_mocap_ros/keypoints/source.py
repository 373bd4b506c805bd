"""Where a run's 2D keypoints come from: a folder of JSON files, a detector on the images, a simulation.

Every source answers "the people camera ``c`` sees in frame set ``k`` (stamp ``t``)" with an array
of shape (P, K, 3), rows ``(u px, v px, confidence)`` in its keypoint set's order, NaN ``u, v``
where a keypoint was not found.
"""
from __future__ import annotations

from typing import Callable, Protocol, Sequence

import numpy as np
import numpy.typing as npt

from .detector import KeypointDetector
from .errors import KeypointError
from .sets import KeypointSet, keypoint_set

__all__ = ['DetectorSource', 'ImageGatedSource', 'KeypointSource', 'keypoint_cameras']

FloatArray = npt.NDArray[np.float64]


#: Largest distance (m) between a camera's centre in the tracked rig and in the keypoint rig.
SAME_CAMERA_M = 1e-3


def keypoint_cameras(cameras: Sequence, keypoint_rig: object | None) -> list:
    """The cameras whose pixels a keypoint source is in, for the tracked ``cameras``.

    Keypoints detected on other images of the same cameras (the full-size videos of a bag ingested
    at 1/8 size) are in the pixels of ``keypoint_rig`` (e.g. the ``calib import`` rig of the
    videos); their rays, and so their rows, are the same in the world. None: the tracked cameras.

    Raises:
        KeypointError: a tracked camera missing from ``keypoint_rig`` or placed elsewhere in it.
    """
    if keypoint_rig is None:
        return list(cameras)
    by_name = {c.name: c for c in keypoint_rig}
    out = []
    for cam in cameras:
        other = by_name.get(cam.name)
        if other is None:
            msg = f'--keypoint-rig: no camera {cam.name!r} (it has {sorted(by_name)})'
            raise KeypointError(msg)
        gap = float(np.linalg.norm(np.asarray(other.center) - np.asarray(cam.center)))
        if gap > SAME_CAMERA_M:
            msg = f'--keypoint-rig: camera {cam.name!r} is {gap:.3f} m from the tracked rig\'s (not the same camera)'
            raise KeypointError(msg)
        out.append(other)
    return out


class KeypointSource(Protocol):
    """Per-camera, per-frame-set 2D keypoints of the people in view.

    Attributes:
        keypoint_set: the set of the keypoints.
    """

    @property
    def keypoint_set(self) -> KeypointSet: ...

    def people(self, camera: str, frame: int, stamp_ns: int = 0,
               image: npt.NDArray[np.uint8] | None = None) -> FloatArray:
        """People in camera ``camera`` in frame set ``frame`` (0-based) at ``stamp_ns``: (P, K, 3)."""
        ...


class DetectorSource:
    """A :class:`~.detector.KeypointDetector` run on the frame set's images (one person per image).

    Args:
        make: makes one detector; each camera gets its own (a detector may track its person from
            frame to frame, e.g. BlazePose's crop around the previous landmarks).
    """

    def __init__(self, make: Callable[[], KeypointDetector]) -> None:
        self._make = make
        self._detectors: dict[str, KeypointDetector] = {}
        first = make()
        self._set = keypoint_set(first.keypoint_set)
        self._spare: KeypointDetector | None = first

    @property
    def keypoint_set(self) -> KeypointSet:
        return self._set

    def people(self, camera: str, frame: int, stamp_ns: int = 0,
               image: npt.NDArray[np.uint8] | None = None) -> FloatArray:
        if image is None:
            return np.zeros((0, len(self._set), 3))
        detector = self._detectors.get(camera)
        if detector is None:
            detector, self._spare = (self._spare or self._make()), None
            self._detectors[camera] = detector
        kp = np.asarray(detector.detect(image), dtype=np.float64).reshape(len(self._set), 3)
        return kp[None] if np.isfinite(kp[:, 0]).any() else np.zeros((0, len(self._set), 3))


class ImageGatedSource:
    """A source whose cameras see nobody in a frame set without their image.

    A detector runs on images: a camera whose image is missing from the frame set (a dropped
    frame, a failed camera) has no detections. The simulated detector and folders of keypoint
    files answer from elsewhere (the ground truth, the files); wrapped in this class they answer
    only where the frame set has the camera's image (``image`` not None), as a detector would.

    Args:
        source: the wrapped source.
    """

    def __init__(self, source: KeypointSource) -> None:
        self.source = source

    @property
    def keypoint_set(self) -> KeypointSet:
        return self.source.keypoint_set

    def people(self, camera: str, frame: int, stamp_ns: int = 0,
               image: npt.NDArray[np.uint8] | None = None) -> FloatArray:
        if image is None:
            return np.zeros((0, len(self.keypoint_set), 3))
        return self.source.people(camera, frame, stamp_ns, image)
