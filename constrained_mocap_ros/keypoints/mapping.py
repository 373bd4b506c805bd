"""Keypoint maps: which model point a detector's keypoint names (the model YAML's ``keypoints:``).

Section format (a list merged by name over the ``include``/``extends`` base like the other lists;
loaded and checked for segments and offsets by the model loader, and part of
:attr:`~constrained_mocap_ros.model.types.Model.yaml_text`, so it travels with the model in bags)::

    keypoints:
      - {name: left_knee, segment: shank_l}                     # the segment frame's origin (its joint centre)
      - {name: nose, segment: head, offset: [0.12, 0.0, 0.13]}  # m, in the segment's frame (axes of the
                                                                #   reference configuration, origin at the
                                                                #   segment's first joint point)

Keypoint names are those of :mod:`.sets`; a set uses the names it has, so one section serves
COCO-17, HALPE-26, BODY_25 and BlazePose-33. Keypoints left out are not used. A separate map file
(``--keypoint-map``) has the same ``keypoints:`` list.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
import yaml

from constrained_mocap_ros.kinematics import Pose
from constrained_mocap_ros.model.types import Model

from .errors import KeypointError
from .sets import KEYPOINT_SETS, KeypointSet, keypoint_set

__all__ = ['KeypointMap', 'keypoint_section', 'load_keypoint_map', 'parse_keypoint_map']

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

_ENTRY_KEYS = {'name', 'segment', 'offset'}
_ALL_NAMES = frozenset(n for s in KEYPOINT_SETS.values() for n in s.names)


@dataclass(frozen=True)
class KeypointMap:
    """The model points of one keypoint set's mapped keypoints.

    Attributes:
        keypoint_set: the detector's set.
        indices: shape (M,), output index in the set of each mapped keypoint.
        segments: shape (M,), segment index of its model point.
        points: shape (M, 3), the model point in reference-configuration coordinates (m).
        source: where the section came from (for messages).
    """

    keypoint_set: KeypointSet
    indices: IntArray
    segments: IntArray
    points: FloatArray
    source: str = ''

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the mapped keypoints, in map order."""
        return tuple(self.keypoint_set.names[i] for i in self.indices)

    def __len__(self) -> int:
        return int(self.indices.shape[0])

    def world_points(self, model: Model, pose: Pose) -> FloatArray:
        """World positions of the mapped model points at ``pose``, shape (M, 3) (m)."""
        return model.tree.transform_points(pose, self.segments, self.points)

    def swap_permutation(self) -> IntArray:
        """Index into the map's rows that swaps left and right (rows without a mapped twin stay)."""
        perm = self.keypoint_set.swap_permutation()
        row = {int(k): r for r, k in enumerate(self.indices)}
        return np.array([row.get(int(perm[k]), r) for r, k in enumerate(self.indices)], dtype=np.intp)


def keypoint_section(model: Model, path: str | os.PathLike[str] | None = None) -> tuple[list[Any], str]:
    """The ``keypoints:`` list for ``model`` and where it came from.

    From ``path`` (a YAML file with a ``keypoints:`` list, or a model file) if given, else from the
    model's resolved document (:attr:`Model.yaml_text`), else (a model stored before it had one)
    from the shipped model of the same name.

    Raises:
        KeypointError: unreadable file, or no section.
    """
    if path is not None:
        try:
            data = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
        except (OSError, yaml.YAMLError) as err:
            raise KeypointError(f'{path}: cannot read keypoint map: {err}') from err
        if isinstance(data, dict) and any(k in data for k in ('segments', 'include', 'extends')):
            from constrained_mocap_ros.model import load_model

            data = yaml.safe_load(load_model(path).yaml_text)
        source = str(path)
    else:
        data = yaml.safe_load(model.yaml_text) if model.yaml_text else {}
        source = model.source or f'model {model.name!r}'
        if isinstance(data, dict) and not data.get('keypoints'):
            # A model stored before models had keypoints (a bag written earlier): the shipped
            # model of the same name, if there is one.
            from constrained_mocap_ros.model import ModelError, load_model, model_path

            try:
                shipped = model_path(model.name)
            except ModelError:
                shipped = None
            if shipped is not None:
                data = yaml.safe_load(load_model(shipped).yaml_text)
                source = str(shipped)
    section = data.get('keypoints') if isinstance(data, dict) else None
    if not section:
        msg = f'{source}: no keypoints: section (model {model.name!r})'
        raise KeypointError(msg)
    if not isinstance(section, list):
        msg = f'{source}: keypoints: expected a list of {{name, segment, offset}}, got {type(section).__name__}'
        raise KeypointError(msg)
    return section, source


def parse_keypoint_map(section: Sequence[Any], model: Model, set_name: str, *, source: str = '<keypoints>') -> KeypointMap:
    """Validate a ``keypoints:`` list against ``model`` and build the map of one set.

    Raises:
        KeypointError: unknown keypoint name or key, unknown segment, malformed offset (the message
            names ``source`` and the entry), a name twice, or no keypoint of the set mapped.
    """
    kset = keypoint_set(set_name)
    indices, segments, points, seen = [], [], [], set()
    for i, entry in enumerate(section):
        where = f'{source}: keypoints[{i}]'
        if not isinstance(entry, dict):
            raise KeypointError(f'{where}: expected {{name, segment, offset}}, got {entry!r}')
        unknown = sorted(set(entry) - _ENTRY_KEYS)
        if unknown:
            raise KeypointError(f'{where}.{unknown[0]}: unknown key (allowed: name, offset, segment)')
        name = entry.get('name')
        if name not in _ALL_NAMES:
            raise KeypointError(f'{where}.name: unknown keypoint name {name!r} (known: the names in keypoints/sets.py)')
        if name in seen:
            raise KeypointError(f'{where}.name: keypoint {name!r} given twice')
        seen.add(name)
        seg_name = entry.get('segment')
        if seg_name not in model.tree.segment_names:
            raise KeypointError(f'{where}.segment: model {model.name!r} has no segment {seg_name!r}')
        try:
            offset = np.asarray(entry.get('offset', (0.0, 0.0, 0.0)), dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise KeypointError(f'{where}.offset: expected 3 numbers (m), got {entry.get("offset")!r}') from err
        if offset.shape != (3,) or not np.isfinite(offset).all():
            raise KeypointError(f'{where}.offset: expected 3 finite numbers (m), got {entry.get("offset")!r}')
        if name not in kset.names:
            continue
        seg = model.tree.segment_names.index(seg_name)
        indices.append(kset.index(name))
        segments.append(seg)
        points.append(model.tree.origins[seg] + offset)
    if not indices:
        msg = f'{source}: keypoints: no keypoint of set {set_name} is mapped to a model point'
        raise KeypointError(msg)
    order = np.argsort(indices)
    return KeypointMap(kset, np.array(indices, dtype=np.intp)[order], np.array(segments, dtype=np.intp)[order],
                       np.array(points, dtype=np.float64).reshape(-1, 3)[order], source)


def load_keypoint_map(model: Model, set_name: str, *, path: str | os.PathLike[str] | None = None) -> KeypointMap:
    """The map of ``set_name`` for ``model``, from ``path`` or the model's own section (:func:`keypoint_section`)."""
    section, source = keypoint_section(model, path)
    return parse_keypoint_map(section, model, set_name, source=source)
