"""Keypoint maps: which model point a detector's keypoint names (the model YAML's ``keypoints:``).

Section format (in a model file, merged over its ``include``/``extends`` base by name, or alone in
a separate YAML file, with or without the ``keypoints:`` key)::

    keypoints:
      left_knee: {segment: shank_l}                     # the segment frame's origin (its joint centre)
      nose: {segment: head, offset: [0.12, 0.0, 0.13]}  # m, in the segment's frame (axes of the
                                                        #   reference configuration, origin at the
                                                        #   segment's first joint point)
      halpe26:                                          # optional overrides for one keypoint set
        neck: {segment: torso, offset: [0.01, 0.0, 0.43]}

Keypoint names are those of :mod:`.sets`; a set uses the names it has, so one section serves
COCO-17, HALPE-26, BODY_25 and BlazePose-33. Keypoints left out are not used.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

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

_ENTRY_KEYS = {'segment', 'offset'}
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


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        msg = f'{path}: cannot read: {err}'
        raise KeypointError(msg) from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        msg = f'{path}: expected a mapping, got {type(data).__name__}'
        raise KeypointError(msg)
    return data


def _section_of_file(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict[str, Any], list[str]]:
    """The merged ``keypoints:`` section of a model file and its include chain, with the files read."""
    from constrained_mocap_ros.model.errors import ModelError
    from constrained_mocap_ros.model.loader import model_path

    if path in chain:
        msg = f'{path}: include cycle'
        raise KeypointError(msg)
    data = _read_yaml(path)
    merged: dict[str, Any] = {}
    files: list[str] = []
    for key in ('include', 'extends'):
        if key in data:
            try:
                base = model_path(str(data[key]), relative_to=path.parent)
            except ModelError as err:
                raise KeypointError(f'{path}: {key}: {err}') from err
            merged, files = _section_of_file(base, (*chain, path))
    section = data.get('keypoints') or {}
    if not isinstance(section, dict):
        msg = f'{path}: keypoints: expected a mapping keypoint name -> {{segment, offset}}, got {section!r}'
        raise KeypointError(msg)
    for name, entry in section.items():
        if name in KEYPOINT_SETS and isinstance(entry, dict) and isinstance(merged.get(name), dict):
            merged[name] = {**merged[name], **entry}
        else:
            merged[name] = entry
    return merged, [*files, str(path)]


def keypoint_section(model: Model, path: str | os.PathLike[str] | None = None) -> tuple[dict[str, Any], str]:
    """The raw ``keypoints:`` section for ``model`` and where it came from.

    Looked up in ``path`` (a separate YAML file, or a model file) if given; else in the model's
    source file with its includes; else (a model read from a bag) in the shipped model of the same
    name.

    Raises:
        KeypointError: no file to read, or the file has no section.
    """
    from constrained_mocap_ros.model.errors import ModelError
    from constrained_mocap_ros.model.loader import model_path

    if path is not None:
        p = Path(path)
        data = _read_yaml(p)
        if any(k in data for k in ('segments', 'include', 'extends')):
            section, files = _section_of_file(p.resolve())
        else:
            section, files = data.get('keypoints', data), [str(p)]
    else:
        candidates = []
        if model.source and Path(model.source).is_file():
            candidates.append(Path(model.source).resolve())
        try:
            candidates.append(model_path(model.name))
        except ModelError:
            pass
        if not candidates:
            msg = (f'model {model.name!r}: no model file to read its keypoints: section from '
                   '(pass a keypoint map file)')
            raise KeypointError(msg)
        section, files = _section_of_file(candidates[0])
    if not section:
        msg = f'{" <- ".join(reversed(files))}: no keypoints: section (model {model.name!r})'
        raise KeypointError(msg)
    return section, files[-1]


def parse_keypoint_map(section: Mapping[str, Any], model: Model, set_name: str, *, source: str = '<keypoints>') -> KeypointMap:
    """Validate a ``keypoints:`` section against ``model`` and build the map of one set.

    Raises:
        KeypointError: unknown keypoint name or key, unknown segment, malformed offset (the message
            names ``source`` and the field), or no keypoint of the set mapped.
    """
    kset = keypoint_set(set_name)
    entries: dict[str, tuple[Any, str]] = {}
    overrides: dict[str, tuple[Any, str]] = {}
    for name, entry in section.items():
        where = f'{source}: keypoints.{name}'
        if name in KEYPOINT_SETS:
            if not isinstance(entry, dict):
                raise KeypointError(f'{where}: expected a mapping of overrides, got {entry!r}')
            names = keypoint_set(name).names
            for sub, e in entry.items():
                if sub not in names:
                    raise KeypointError(f'{where}.{sub}: set {name} has no keypoint of that name')
                if name == set_name:
                    overrides[sub] = (e, f'{where}.{sub}')
        elif name in _ALL_NAMES:
            entries[name] = (entry, where)
        else:
            raise KeypointError(f'{where}: unknown keypoint name (known: the names in keypoints/sets.py)')
    entries.update(overrides)
    indices, segments, points = [], [], []
    for name, (entry, where) in entries.items():
        if name not in kset.names:
            continue
        if not isinstance(entry, dict):
            raise KeypointError(f'{where}: expected {{segment, offset}}, got {entry!r}')
        unknown = sorted(set(entry) - _ENTRY_KEYS)
        if unknown:
            raise KeypointError(f'{where}.{unknown[0]}: unknown key (allowed: offset, segment)')
        seg_name = entry.get('segment')
        if seg_name not in model.tree.segment_names:
            raise KeypointError(f'{where}.segment: model {model.name!r} has no segment {seg_name!r}')
        seg = model.tree.segment_names.index(seg_name)
        try:
            offset = np.asarray(entry.get('offset', (0.0, 0.0, 0.0)), dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise KeypointError(f'{where}.offset: expected 3 numbers (m), got {entry.get("offset")!r}') from err
        if offset.shape != (3,) or not np.isfinite(offset).all():
            raise KeypointError(f'{where}.offset: expected 3 finite numbers (m), got {entry.get("offset")!r}')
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
    """The map of ``set_name`` for ``model``, from ``path`` or the model's file (:func:`keypoint_section`)."""
    section, source = keypoint_section(model, path)
    return parse_keypoint_map(section, model, set_name, source=source)
