"""Where a run's 2D keypoints come from: a folder of JSON files, a detector on the images, a simulation.

Every source answers "the people camera ``c`` sees in frame set ``k`` (stamp ``t``)" with an array
of shape (P, K, 3), rows ``(u px, v px, confidence)`` in its keypoint set's order, NaN ``u, v``
where a keypoint was not found.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from .detector import KeypointDetector
from .sets import KeypointSet, keypoint_set

__all__ = ['DetectorSource', 'KeypointSource']

FloatArray = npt.NDArray[np.float64]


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
    """A :class:`~.detector.KeypointDetector` run on the frame set's images (one person per image)."""

    def __init__(self, detector: KeypointDetector) -> None:
        self.detector = detector
        self._set = keypoint_set(detector.keypoint_set)

    @property
    def keypoint_set(self) -> KeypointSet:
        return self._set

    def people(self, camera: str, frame: int, stamp_ns: int = 0,
               image: npt.NDArray[np.uint8] | None = None) -> FloatArray:
        if image is None:
            return np.zeros((0, len(self._set), 3))
        kp = np.asarray(self.detector.detect(image), dtype=np.float64).reshape(len(self._set), 3)
        return kp[None] if np.isfinite(kp[:, 0]).any() else np.zeros((0, len(self._set), 3))
