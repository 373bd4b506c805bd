"""OpenPose-format keypoint JSON: one file per frame and camera, one folder per camera.

The layout OpenPose, Pose2Sim and RTMlib write::

    DIR/<camera>_json/<video>_<frame>[_keypoints].json   (or DIR/<camera>/...)
    {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [u0, v0, c0, u1, ...]}, ...]}

``u, v`` in pixels of the camera's image, ``c`` the detector's confidence in 0..1; a keypoint not
found is written ``0, 0, 0``. The frame number is the last run of digits of the file stem (before
``_keypoints``); frame ``k`` is the ``k``-th frame set of the bag, counted from 0. Arrays here hold
people as shape (P, K, 3) with NaN ``u, v`` (and confidence 0) where a keypoint was not found.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Mapping

import numpy as np
import numpy.typing as npt

from .errors import KeypointError
from .sets import KeypointSet, people_array, set_for_count

__all__ = ['OPENPOSE_JSON_VERSION', 'KeypointDirectory', 'openpose_document', 'read_openpose_json',
           'write_keypoint_directory', 'write_openpose_json']

FloatArray = npt.NDArray[np.float64]

_FRAME_RE = re.compile(r'(\d+)(?:_keypoints)?$')


def read_openpose_json(path: str | Path) -> FloatArray:
    """People of one OpenPose JSON file, shape (P, K, 3); (0, 0, 3) when nobody was detected.

    Raises:
        KeypointError: unreadable file, not JSON, no ``people`` list, or a person whose
            ``pose_keypoints_2d`` is not a multiple of 3 numbers or differs in length from the others.
    """
    try:
        data = json.loads(Path(path).read_text(encoding='utf-8'))
    except (OSError, ValueError) as err:
        msg = f'{path}: cannot read OpenPose JSON: {err}'
        raise KeypointError(msg) from err
    people = data.get('people') if isinstance(data, dict) else None
    if not isinstance(people, list):
        msg = f'{path}: people: expected a list of persons, got {type(people).__name__}'
        raise KeypointError(msg)
    rows = []
    for i, person in enumerate(people):
        flat = person.get('pose_keypoints_2d') if isinstance(person, dict) else None
        try:
            arr = np.asarray(flat, dtype=np.float64)
        except (TypeError, ValueError) as err:
            msg = f'{path}: people[{i}].pose_keypoints_2d: not a list of numbers'
            raise KeypointError(msg) from err
        if arr.ndim != 1 or arr.size % 3 or arr.size == 0:
            msg = f'{path}: people[{i}].pose_keypoints_2d: expected 3 K numbers, got {arr.size}'
            raise KeypointError(msg)
        if rows and arr.size != rows[0].size:
            msg = f'{path}: people[{i}].pose_keypoints_2d: {arr.size // 3} keypoints, people[0] has {rows[0].size // 3}'
            raise KeypointError(msg)
        rows.append(arr)
    if not rows:
        return np.zeros((0, 0, 3))
    out = np.stack(rows).reshape(len(rows), -1, 3)
    missing = (out[:, :, 2] <= 0) | ~np.isfinite(out).all(axis=2)
    out[missing, :2] = np.nan
    out[missing, 2] = 0.0
    return out


#: The ``version`` OpenPose 1.3+ writes (and Pose2Sim, RTMlib).
OPENPOSE_JSON_VERSION = 1.3


def openpose_document(people: npt.ArrayLike, *, where: str = 'keypoints') -> dict:
    """The OpenPose JSON document (a dict) of people (P, K, 3) or one person (K, 3).

    A keypoint not found (NaN ``u, v`` or confidence <= 0) is written ``0, 0, 0`` as OpenPose does;
    a person with no keypoint found is left out (``"people": []`` when nobody was found).
    Numbers are rounded to 1e-4. The one builder of the package's OpenPose JSON
    (:func:`write_openpose_json`, ``keypoints detect``).

    Raises:
        KeypointError: not shape (P, K, 3) / (K, 3) (``where`` names the file or data).
    """
    arr, missing = people_array(people, where)
    arr[missing] = 0.0
    return {'version': OPENPOSE_JSON_VERSION, 'people': [
        {'person_id': [-1], 'pose_keypoints_2d': [round(float(v), 4) for v in person.reshape(-1)],
         'face_keypoints_2d': [], 'hand_left_keypoints_2d': [], 'hand_right_keypoints_2d': []}
        for person, gone in zip(arr, missing) if not gone.all()]}


def write_openpose_json(path: str | Path, people: npt.ArrayLike) -> None:
    """Write people (P, K, 3) or one person (K, 3) (NaN u, v: not found) as an OpenPose JSON file
    (:func:`openpose_document`)."""
    doc = openpose_document(people, where=str(path))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc), encoding='utf-8')


def write_keypoint_directory(root: str | Path, detections: Mapping[str, Mapping[int, npt.ArrayLike]]) -> None:
    """Write ``{camera: {frame index: people (P, K, 3)}}`` in the layout above (``<camera>_json/``)."""
    for cam, frames in detections.items():
        for k, people in frames.items():
            write_openpose_json(Path(root) / f'{cam}_json' / f'{cam}_{int(k):06d}_keypoints.json', people)


class KeypointDirectory:
    """Keypoint JSON folders of a rig's cameras, read lazily.

    Args:
        root: the folder holding one sub-folder per camera, named ``<camera>``, ``<camera>_json``
            or starting with the camera's name.
        camera_names: the rig's cameras; a camera without a folder has no detections.

    Raises:
        KeypointError: ``root`` is not a folder, no camera has a folder, or two frame files of a
            camera have the same number.
    """

    def __init__(self, root: str | Path, camera_names: list[str] | tuple[str, ...]) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            msg = f'keypoint folder {self.root}: not a directory'
            raise KeypointError(msg)
        subdirs = sorted(p for p in self.root.iterdir() if p.is_dir())
        self.files: dict[str, dict[int, Path]] = {}
        for cam in camera_names:
            exact = [p for p in subdirs if p.name in (cam, f'{cam}_json')]
            loose = [p for p in subdirs if p.name.startswith(cam)]
            chosen = exact or loose
            if not chosen:
                continue
            frames: dict[int, Path] = {}
            for f in sorted(chosen[0].glob('*.json')):
                m = _FRAME_RE.search(f.stem)
                if m is None:
                    continue
                k = int(m.group(1))
                if k in frames:
                    msg = f'keypoint folder {chosen[0]}: frame {k} twice ({frames[k].name}, {f.name})'
                    raise KeypointError(msg)
                frames[k] = f
            self.files[cam] = frames
        if not any(self.files.values()):
            have = ', '.join(p.name for p in subdirs) or 'none'
            msg = f'keypoint folder {self.root}: no JSON files for cameras {list(camera_names)} (sub-folders: {have})'
            raise KeypointError(msg)
        self._set: KeypointSet | None = None

    @property
    def keypoint_set(self) -> KeypointSet:
        """The set, from the number of keypoints in the first file with a person."""
        if self._set is None:
            for frames in self.files.values():
                for k in sorted(frames):
                    people = read_openpose_json(frames[k])
                    if people.shape[0]:
                        self._set = set_for_count(people.shape[1], where=str(frames[k]))
                        return self._set
            msg = f'keypoint folder {self.root}: no file has a person'
            raise KeypointError(msg)
        return self._set

    def people(self, camera: str, frame: int, stamp_ns: int = 0, image: object = None) -> FloatArray:
        """People of one camera and frame, shape (P, K, 3); P = 0 without a file (stamp, image unused)."""
        path = self.files.get(camera, {}).get(int(frame))
        k = len(self.keypoint_set)
        if path is None:
            return np.zeros((0, k, 3))
        people = read_openpose_json(path)
        if people.shape[0] and people.shape[1] != k:
            msg = f'{path}: {people.shape[1]} keypoints per person, the folder\'s set {self.keypoint_set.name} has {k}'
            raise KeypointError(msg)
        return people.reshape(-1, k, 3)
