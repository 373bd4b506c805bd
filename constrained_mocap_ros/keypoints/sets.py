"""Keypoint sets of 2D pose detectors: names in the detector's output order and left/right pairs.

Names are shared between sets where the landmark is the same (``left_knee`` is the left knee in
every set), so one model map (:mod:`.mapping`) serves all of them. "Left" is the subject's left.

* ``coco17``: COCO body keypoints (OpenPose COCO order without the neck; RTMPose, ViTPose, YOLO).
* ``halpe26``: HALPE-26 = COCO-17 + head top, neck, mid hip, big/small toes, heels (RTMPose body26,
  Pose2Sim's default).
* ``body25``: OpenPose BODY_25 (OpenPose's default output).
* ``blazepose33``: MediaPipe BlazePose landmarks.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import KeypointError

__all__ = ['KEYPOINT_SETS', 'KeypointSet', 'keypoint_set', 'people_array', 'set_for_count']

_COCO17 = (
    'nose', 'left_eye', 'right_eye', 'left_ear', 'right_ear',
    'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow', 'left_wrist', 'right_wrist',
    'left_hip', 'right_hip', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle',
)
_HALPE26 = _COCO17 + (
    'head', 'neck', 'mid_hip', 'left_big_toe', 'right_big_toe', 'left_small_toe', 'right_small_toe',
    'left_heel', 'right_heel',
)
_BODY25 = (
    'nose', 'neck', 'right_shoulder', 'right_elbow', 'right_wrist', 'left_shoulder', 'left_elbow',
    'left_wrist', 'mid_hip', 'right_hip', 'right_knee', 'right_ankle', 'left_hip', 'left_knee',
    'left_ankle', 'right_eye', 'left_eye', 'right_ear', 'left_ear', 'left_big_toe', 'left_small_toe',
    'left_heel', 'right_big_toe', 'right_small_toe', 'right_heel',
)
_BLAZEPOSE33 = (
    'nose', 'left_eye_inner', 'left_eye', 'left_eye_outer', 'right_eye_inner', 'right_eye',
    'right_eye_outer', 'left_ear', 'right_ear', 'mouth_left', 'mouth_right',
    'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow', 'left_wrist', 'right_wrist',
    'left_pinky', 'right_pinky', 'left_index', 'right_index', 'left_thumb', 'right_thumb',
    'left_hip', 'right_hip', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle',
    'left_heel', 'right_heel', 'left_foot_index', 'right_foot_index',
)


def _mirror(name: str) -> str | None:
    for a, b in (('left', 'right'), ('right', 'left')):
        if name.startswith(a + '_'):
            return b + name[len(a):]
        if name.endswith('_' + a):
            return name[: -len(a)] + b
    return None


@dataclass(frozen=True)
class KeypointSet:
    """The keypoints one detector reports, in its output order.

    Attributes:
        name: set name ('coco17', 'halpe26', 'body25', 'blazepose33').
        names: keypoint names, shape (K,) in output order.
        pairs: (left index, right index) of every left/right pair.
    """

    name: str
    names: tuple[str, ...]
    pairs: tuple[tuple[int, int], ...]

    @classmethod
    def from_names(cls, name: str, names: tuple[str, ...]) -> KeypointSet:
        """Build a set; the left/right pairs follow from the names (``left_x`` / ``right_x``)."""
        index = {n: i for i, n in enumerate(names)}
        pairs = tuple((i, index[_mirror(n)]) for i, n in enumerate(names)
                      if 'left' in n.split('_') and _mirror(n) in index)
        return cls(name, tuple(names), pairs)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Output index of a keypoint by name."""
        try:
            return self.names.index(name)
        except ValueError:
            msg = f'keypoint set {self.name!r} has no keypoint {name!r}'
            raise KeypointError(msg) from None

    def swap_permutation(self) -> npt.NDArray[np.intp]:
        """Index array that swaps every left keypoint with its right one (a mirrored detection)."""
        perm = np.arange(len(self.names))
        for a, b in self.pairs:
            perm[a], perm[b] = b, a
        return perm


#: The known sets by name.
KEYPOINT_SETS: dict[str, KeypointSet] = {
    s.name: s for s in (
        KeypointSet.from_names('coco17', _COCO17),
        KeypointSet.from_names('halpe26', _HALPE26),
        KeypointSet.from_names('body25', _BODY25),
        KeypointSet.from_names('blazepose33', _BLAZEPOSE33),
    )
}


def keypoint_set(name: str) -> KeypointSet:
    """The set called ``name`` (see :data:`KEYPOINT_SETS`)."""
    try:
        return KEYPOINT_SETS[name]
    except KeyError:
        msg = f'unknown keypoint set {name!r} (known: {", ".join(KEYPOINT_SETS)})'
        raise KeypointError(msg) from None


def set_for_count(count: int, *, where: str = 'keypoints') -> KeypointSet:
    """The set with ``count`` keypoints (OpenPose JSON files do not name their set)."""
    for s in KEYPOINT_SETS.values():
        if len(s) == count:
            return s
    known = ', '.join(f'{s.name} ({len(s)})' for s in KEYPOINT_SETS.values())
    msg = f'{where}: {count} keypoints per person match no known keypoint set (known: {known})'
    raise KeypointError(msg)


def people_array(people: npt.ArrayLike, where: str) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """People (P, K, 3) ``u, v, confidence`` (one person (K, 3) becomes P = 1) as a float64 copy,
    and which keypoints were not found (P, K): a position or confidence not finite, or confidence <= 0.

    Raises:
        KeypointError: naming ``where``: not shape (P, K, 3) / (K, 3).
    """
    arr = np.array(people, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[2] != 3:
        msg = f'{where}: people must have shape (P, K, 3) or (K, 3), got {arr.shape}'
        raise KeypointError(msg)
    return arr, ~np.isfinite(arr).all(axis=2) | (arr[:, :, 2] <= 0)
