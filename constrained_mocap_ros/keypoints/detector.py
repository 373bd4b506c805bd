"""The keypoint detector protocol and the registry of detector back-ends by name.

A detector turns one RGB image into one person's keypoints of its set; back-ends live one per
module and are imported only when asked for (their dependencies are optional and heavy).
"""
from __future__ import annotations

import importlib
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .errors import KeypointError

__all__ = ['DETECTORS', 'KeypointDetector', 'make_detector']


@runtime_checkable
class KeypointDetector(Protocol):
    """What a 2D keypoint detector back-end offers.

    Attributes:
        keypoint_set: name of the set it reports (:data:`~.sets.KEYPOINT_SETS`).
    """

    keypoint_set: str

    def detect(self, rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.float64]:
        """Keypoints of the most prominent person in an image.

        Args:
            rgb: shape (H, W, 3), uint8 RGB.

        Returns:
            shape (K, 3): rows ``(u px, v px, confidence 0..1)`` in the set's order; u, v NaN where
            the keypoint was not found.
        """
        ...


#: Detector name -> ``module:Class`` (imported on first use).
DETECTORS: dict[str, str] = {
    'blazepose': 'constrained_mocap_ros.keypoints.blazepose:BlazePoseDetector',
}


def make_detector(name: str, **options: Any) -> KeypointDetector:
    """Instantiate the detector back-end called ``name`` with keyword ``options``.

    Raises:
        KeypointError: unknown name, or the back-end (or its optional dependency) cannot be imported.
    """
    try:
        target = DETECTORS[name]
    except KeyError:
        msg = f'unknown keypoint detector {name!r} (known: {", ".join(DETECTORS)})'
        raise KeypointError(msg) from None
    module_name, _, cls_name = target.partition(':')
    try:
        cls = getattr(importlib.import_module(module_name), cls_name)
    except (ImportError, AttributeError) as err:
        msg = f'keypoint detector {name!r} ({target}) is not available: {err}'
        raise KeypointError(msg) from err
    detector = cls(**options)
    if not isinstance(detector, KeypointDetector):
        msg = f'keypoint detector {name!r} ({target}) lacks keypoint_set / detect()'
        raise KeypointError(msg)
    return detector
