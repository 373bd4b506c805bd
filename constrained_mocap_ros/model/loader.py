"""Model files: YAML description of an athlete + gear, loaded into a validated :class:`Model`.

A model file lives in ``config/models/<name>.yaml``. Metres, radians; the reference configuration
(all joint angles zero, identity root motion) is written in world-like axes: x forward (the athlete
faces +x), y left, z up, feet on z = 0. Keys (``?`` = optional, with its default)::

    name: cyclist                    # ? the file stem
    description: one line            # ? ''
    include: human.yaml              # ? base model: path relative to this file, or a shipped
    # extends: human                 #   model's name; give at most one of include / extends
    remove:                          # ? names to delete from the base: {segments, joints, constraints,
      joints: [wrist_l_dev]          #   world_objects}: lists of names
    segments:                        # any order; the loader sorts parents first
      - name: foot_l                 # unique; TF frame and URDF link name ([A-Za-z_][A-Za-z0-9_]*)
        parent: shank_l              # ? null = the root (exactly one root)
        origin: [0, 0.09, 0.08]      # ? segment frame origin (TF); default: its first joint's point,
                                     #   else the centre of its first shape, else the parent's origin
        color: [60, 60, 70]          # ? RGB 0-255, default [128, 128, 128]
        gear: false                  # ? true for sports gear
        shapes:                      # ? surface parts, each one of:
          - {type: capsule, p0: [x, y, z], p1: [x, y, z], radius: r}
          - {type: ellipsoid, center: [x, y, z], radii: [a, b, c], rpy: [r, p, y]}   # rpy ? [0, 0, 0]
          - {type: box, center: [x, y, z], size: [dx, dy, dz], rpy: [r, p, y]}        # rpy ? [0, 0, 0]
          - {type: mesh, file: part.obj, scale: 1.0, rpy: [0, 0, 0], offset: [0, 0, 0], convex: false}
            # file: .obj or .stl (ASCII or binary), relative to the YAML file; or inline
            # `vertices: [[x, y, z], ...]` and `faces: [[i, j, k], ...]` (0-based, CCW from outside)
    joints:                          # revolute; JointState order = this order
      - name: knee_l                 # unique; JointState and URDF joint name
        segment: shank_l             # the segment it moves (not the root); a segment's joints apply
                                     #   in the order listed, parent side first
        axis: [0, 1, 0]              # unit (|axis| - 1 within 1e-6), reference configuration
        point: [0, 0.09, 0.50]       # a point on the axis (m)
        limits: [-0.05, 2.5]         # [lo, hi] (rad), lo <= hi; .inf allowed (continuous joint)
    initial_pose:                    # ? a plausible start pose (same form as initial-pose files)
      root: {position: [x, y, z], rpy: [r, p, y]}   # model2world; or quaternion_xyzw: [x, y, z, w]
      joints: {knee_l: 0.3}          # rad by name; others 0; must lie within the limits
    constraints:                     # ? soft constraint sets (paper sec. 3.2)
      - name: right_foot_on_pedal    # unique
        type: point_point            # point_point | point_world; reserved (not yet supported):
                                     #   point_plane, point_circle, fixed_distance
        weight: 50.0                 # ? 1.0; > 0, relative to the image rows
        enabled: true                # ? true
        pairs:                       # point_point: points on two different segments, reference coords
          - {segment_a: foot_r, point_a: [x, y, z], segment_b: crank, point_b: [x, y, z]}
        # points:                    # point_world: a segment point held at a fixed world point
        #   - {segment: hand_l, point: [x, y, z], world: [x, y, z]}
    world_objects:                   # ? static gear in world coordinates (rendered, not tracked)
      - {name: bike_frame, color: [40, 40, 45], shapes: [...]}

Overrides with ``include``/``extends``: scalars replace the base's; list entries are matched by
``name``: an entry naming a base entry updates the fields it gives (e.g. only ``color``), a new name
is appended; ``initial_pose.root`` replaces the base's and ``initial_pose.joints`` adds to it.

Loading validates everything and raises :class:`ModelError` naming the file, the field path in that
file (e.g. ``joints[3].axis``) and the offending value. :attr:`Model.yaml_text` holds the fully
resolved document (includes merged, mesh files inlined), which :func:`load_model_text` turns back
into the same model without any other file: that is what goes into bags.
"""
from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from constrained_mocap_ros import paths
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.kinematics import Joint, KinematicTree, KinematicsError, Pose

from .errors import ModelError
from .shapes import (
    Box,
    Capsule,
    Ellipsoid,
    MeshResolution,
    Shape,
    TriangleMesh,
    mesh_from_triangles,
    mesh_shape,
    read_mesh_file,
    rpy_matrix,
    shape_center,
)
from .types import CONSTRAINT_KINDS, ConstraintSet, Mesh, Model, PointPair, Segment

__all__ = [
    'RESERVED_CONSTRAINT_KINDS',
    'load_model',
    'load_model_text',
    'model_path',
    'models_dir',
    'resolve_model_document',
    'shipped_models',
]

#: Constraint kinds the file format reserves for later; loading one is a clear error.
RESERVED_CONSTRAINT_KINDS = ('point_plane', 'point_circle', 'fixed_distance')

# Tolerance on |axis| - 1 for a joint axis in a file (same as the kinematic tree's).
UNIT_AXIS_TOLERANCE = 1e-6
# Slack (rad) on joint limits when checking the initial pose (rounding in files).
LIMIT_SLACK = 1e-9

_NAME_RE = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
_LISTS = ('segments', 'joints', 'constraints', 'world_objects')
_TOP_KEYS = {'name', 'description', 'include', 'extends', 'remove', 'initial_pose', *_LISTS}
_SEGMENT_KEYS = {'name', 'parent', 'origin', 'color', 'gear', 'shapes'}
_JOINT_KEYS = {'name', 'segment', 'axis', 'point', 'limits'}
_CONSTRAINT_KEYS = {'name', 'type', 'weight', 'enabled', 'pairs', 'points'}
_WORLD_KEYS = {'name', 'color', 'shapes'}
_POSE_KEYS = {'root', 'joints'}
_ROOT_KEYS = {'position', 'rpy', 'quaternion_xyzw'}
_SHAPE_KEYS = {
    'capsule': ({'p0', 'p1', 'radius'}, set()),
    'ellipsoid': ({'center', 'radii'}, {'rpy'}),
    'box': ({'center', 'size'}, {'rpy'}),
    'mesh': (set(), {'file', 'vertices', 'faces', 'scale', 'rpy', 'offset', 'convex'}),
}
_NOVALUE = object()
# libyaml's parser when PyYAML has it (several times faster; model files are parsed often).
_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


# ------------------------------------------------------------------------------ locations
@dataclass(frozen=True)
class _Loc:
    """Where a value came from: file (or text source), field path, directory for relative files."""

    file: str
    where: str
    base_dir: Path | None

    def sub(self, key: str | int) -> _Loc:
        where = f'{self.where}[{key}]' if isinstance(key, int) else (f'{self.where}.{key}' if self.where else key)
        return _Loc(self.file, where, self.base_dir)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + '...'


def _fail(loc: _Loc, problem: str, value: Any = _NOVALUE) -> ModelError:
    got = '' if value is _NOVALUE else f' (got {_short(value)})'
    return ModelError(f'{loc.file}: {loc.where or "<top>"}: {problem}{got}')


@dataclass
class _Item:
    """One list entry of the merged document, with the location of each of its keys."""

    data: dict[str, Any]
    locs: dict[str, _Loc]
    loc: _Loc

    def at(self, key: str) -> _Loc:
        return self.locs.get(key, self.loc).sub(key)


@dataclass
class _Doc:
    """A model document after includes are merged."""

    scalars: dict[str, tuple[Any, _Loc]] = field(default_factory=dict)
    lists: dict[str, list[_Item]] = field(default_factory=lambda: {k: [] for k in _LISTS})
    pose_root: tuple[Any, _Loc] | None = None
    pose_joints: dict[str, tuple[Any, _Loc]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------- value checkers
def _number(value: Any, loc: _Loc, *, positive: bool = False, allow_inf: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(loc, 'expected a number', value)
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise _fail(loc, 'expected a finite number', value)
    if positive and not v > 0:
        raise _fail(loc, 'must be > 0', value)
    return v


def _vec(value: Any, n: int, loc: _Loc) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise _fail(loc, f'expected a list of {n} numbers', value)
    return tuple(_number(v, loc.sub(i)) for i, v in enumerate(value))


def _vec3(value: Any, loc: _Loc) -> tuple[float, float, float]:
    return _vec(value, 3, loc)  # type: ignore[return-value]


def _bool(value: Any, loc: _Loc) -> bool:
    if not isinstance(value, bool):
        raise _fail(loc, 'expected true or false', value)
    return value


def _string(value: Any, loc: _Loc) -> str:
    if not isinstance(value, str):
        raise _fail(loc, 'expected a string', value)
    return value


def _name(value: Any, loc: _Loc) -> str:
    s = _string(value, loc)
    if not _NAME_RE.match(s):
        raise _fail(loc, 'names must match [A-Za-z_][A-Za-z0-9_]* (they become TF/URDF names)', value)
    return s


def _mapping(value: Any, loc: _Loc, keys: set[str], required: set[str] = frozenset()) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(loc, 'expected a mapping', value)
    unknown = sorted(str(k) for k in value if k not in keys)
    if unknown:
        raise _fail(loc.sub(unknown[0]), f'unknown key (allowed: {", ".join(sorted(keys))})')
    for key in sorted(required):
        if key not in value:
            raise _fail(loc.sub(key), 'missing required field')
    return dict(value)


def _list(value: Any, loc: _Loc) -> list[Any]:
    if not isinstance(value, list):
        raise _fail(loc, 'expected a list', value)
    return value


# ------------------------------------------------------------------------- model location
def models_dir() -> Path:
    """Directory of the shipped model files, ``config/models`` of the package's share data.

    The package's own lookup (:func:`constrained_mocap_ros.paths.share_dir`: source tree, colcon
    install, wheel, ``AMENT_PREFIX_PATH``) comes first, so a source checkout uses its own files;
    ``ament_index_python`` is the fallback when it is importable.

    Raises:
        ModelError: no such directory.
    """
    try:
        candidate = paths.share_dir() / 'config' / 'models'
        if candidate.is_dir():
            return candidate
    except MocapError:
        pass
    try:
        from ament_index_python.packages import get_package_share_directory

        candidate = Path(get_package_share_directory(paths.PACKAGE_NAME)) / 'config' / 'models'
        if candidate.is_dir():
            return candidate
    except Exception:  # noqa: BLE001 - ament_index missing or package not in the index
        pass
    msg = f'directory config/models of {paths.PACKAGE_NAME} not found'
    raise ModelError(msg)


def shipped_models() -> tuple[str, ...]:
    """Names of the shipped models (file stems in :func:`models_dir`), sorted."""
    return tuple(sorted(p.stem for p in models_dir().glob('*.yaml')))


def _looks_like_path(text: str) -> bool:
    return text.endswith(('.yaml', '.yml')) or '/' in text or os.sep in text


def model_path(name_or_path: str | os.PathLike[str], *, relative_to: Path | None = None) -> Path:
    """File of a model given by name (``cyclist``) or path (``my/rower.yaml``).

    Args:
        name_or_path: a shipped model's name or a file path.
        relative_to: directory for relative paths (default: the working directory); a file name
            not found there is also looked up among the shipped models.

    Raises:
        ModelError: no such model file.
    """
    text = os.fspath(name_or_path)
    if _looks_like_path(text) or isinstance(name_or_path, os.PathLike):
        p = Path(text)
        candidates = [p if p.is_absolute() or relative_to is None else relative_to / p]
        if not p.is_absolute() and len(p.parts) == 1:
            try:
                candidates.append(models_dir() / p)
            except ModelError:
                pass
        for c in candidates:
            if c.is_file():
                return c.resolve()
        msg = f'model file {text!r} not found (tried: {", ".join(str(c) for c in candidates)})'
        raise ModelError(msg)
    directory = models_dir()
    p = directory / f'{text}.yaml'
    if not p.is_file():
        known = ', '.join(shipped_models()) or 'none'
        msg = f'no model named {text!r} in {directory} (shipped models: {known})'
        raise ModelError(msg)
    return p.resolve()


# ------------------------------------------------------------------------------ documents
def _parse_yaml(text: str, source: str) -> dict[str, Any]:
    try:
        data = yaml.load(text, Loader=_YAML_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as err:
        msg = f'{source}: not valid YAML: {err}'
        raise ModelError(msg) from err
    loc = _Loc(source, '', None)
    if data is None:
        raise _fail(loc, 'empty model file')
    return _mapping(data, loc, _TOP_KEYS)


def _read_file_doc(path: Path, chain: tuple[Path, ...]) -> _Doc:
    if path in chain:
        cycle = ' -> '.join(str(p) for p in (*chain, path))
        msg = f'{path}: include cycle: {cycle}'
        raise ModelError(msg)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        msg = f'{path}: cannot read model file: {err}'
        raise ModelError(msg) from err
    return _merge_document(_parse_yaml(text, str(path)), str(path), path.parent, (*chain, path))


def _merge_document(data: dict[str, Any], source: str, base_dir: Path | None, chain: tuple[Path, ...]) -> _Doc:
    top = _Loc(source, '', base_dir)
    if 'include' in data and 'extends' in data:
        raise _fail(top.sub('extends'), 'give either include or extends, not both', data['extends'])
    doc = _Doc()
    for key in ('include', 'extends'):
        if key in data:
            ref = _string(data[key], top.sub(key))
            try:
                path = model_path(ref, relative_to=base_dir)
            except ModelError as err:
                raise _fail(top.sub(key), str(err), ref) from err
            doc = _read_file_doc(path, chain)
    doc.files.append(source)
    for key in ('name', 'description'):
        if key in data:
            doc.scalars[key] = (data[key], top.sub(key))
    if 'remove' in data:
        rm = _mapping(data['remove'], top.sub('remove'), set(_LISTS))
        for kind, names in rm.items():
            loc = top.sub('remove').sub(kind)
            for i, n in enumerate(_list(names, loc)):
                existing = [it for it in doc.lists[kind] if it.data.get('name') == n]
                if not existing:
                    raise _fail(loc.sub(i), f'no {kind[:-1].replace("_", " ")} of that name in the base model', n)
                doc.lists[kind] = [it for it in doc.lists[kind] if it.data.get('name') != n]
    for kind in _LISTS:
        if kind not in data:
            continue
        loc = top.sub(kind)
        for i, entry in enumerate(_list(data[kind], loc)):
            eloc = loc.sub(i)
            if not isinstance(entry, Mapping):
                raise _fail(eloc, 'expected a mapping', entry)
            entry = dict(entry)
            name = entry.get('name')
            base = next((it for it in doc.lists[kind] if name is not None and it.data.get('name') == name), None)
            if base is not None and base.loc.file != source:
                # Override of an included entry: the fields given here replace the base's.
                base.data.update(entry)
                base.locs.update({k: eloc for k in entry})
            else:
                doc.lists[kind].append(_Item(entry, {k: eloc for k in entry}, eloc))
    if 'initial_pose' in data:
        ploc = top.sub('initial_pose')
        pose = _mapping(data['initial_pose'] or {}, ploc, _POSE_KEYS)
        if 'root' in pose:
            doc.pose_root = (pose['root'], ploc.sub('root'))
        if 'joints' in pose:
            joints = pose['joints'] or {}
            jloc = ploc.sub('joints')
            if not isinstance(joints, Mapping):
                raise _fail(jloc, 'expected a mapping joint name -> angle (rad)', joints)
            for n, v in joints.items():
                doc.pose_joints[str(n)] = (v, jloc.sub(str(n)))
    return doc


# --------------------------------------------------------------------------------- shapes
def _shape(raw: Any, loc: _Loc, resolution: MeshResolution) -> tuple[Shape, dict[str, Any], Mesh]:
    """Parse and mesh one shape; returns it, its flattened (self-contained) dict and its mesh."""
    if not isinstance(raw, Mapping):
        raise _fail(loc, 'expected a mapping with a type', raw)
    kind = raw.get('type')
    if kind not in _SHAPE_KEYS:
        raise _fail(loc.sub('type'), f'unknown shape type (known: {", ".join(_SHAPE_KEYS)})', kind)
    required, optional = _SHAPE_KEYS[kind]
    d = _mapping(raw, loc, {'type', *required, *optional}, required)
    if kind == 'capsule':
        shape: Shape = Capsule(_vec3(d['p0'], loc.sub('p0')), _vec3(d['p1'], loc.sub('p1')),
                               _number(d['radius'], loc.sub('radius'), positive=True))
        flat = {'type': kind, 'p0': list(shape.p0), 'p1': list(shape.p1), 'radius': shape.radius}
    elif kind in ('ellipsoid', 'box'):
        extent_key = 'radii' if kind == 'ellipsoid' else 'size'
        extent = _vec3(d[extent_key], loc.sub(extent_key))
        for i, e in enumerate(extent):
            if not e > 0:
                raise _fail(loc.sub(extent_key).sub(i), 'must be > 0', e)
        rpy = _vec3(d.get('rpy', [0.0, 0.0, 0.0]), loc.sub('rpy'))
        center = _vec3(d['center'], loc.sub('center'))
        shape = Ellipsoid(center, extent, rpy) if kind == 'ellipsoid' else Box(center, extent, rpy)
        flat = {'type': kind, 'center': list(center), extent_key: list(extent), 'rpy': list(rpy)}
    else:
        shape, flat = _mesh_shape(d, loc)
    try:
        mesh = mesh_shape(shape, resolution)
    except ModelError as err:
        raise _fail(loc, str(err)) from err
    return shape, flat, mesh


def _mesh_shape(d: dict[str, Any], loc: _Loc) -> tuple[TriangleMesh, dict[str, Any]]:
    has_file = 'file' in d
    if has_file == ('vertices' in d or 'faces' in d):
        raise _fail(loc, 'a mesh needs either file, or vertices and faces')
    if has_file:
        fname = _string(d['file'], loc.sub('file'))
        p = Path(fname)
        if not p.is_absolute() and loc.base_dir is not None:
            p = loc.base_dir / p
        if not p.is_file():
            raise _fail(loc.sub('file'), f'mesh file not found ({p})', fname)
        try:
            vertices, faces = read_mesh_file(p)
        except ModelError as err:
            raise _fail(loc.sub('file'), str(err), fname) from err
        source = str(p)
    else:
        for key in ('vertices', 'faces'):
            if key not in d:
                raise _fail(loc.sub(key), 'missing required field')
        try:
            vertices = np.array(d['vertices'], dtype=np.float64)
            faces = np.array(d['faces'], dtype=np.int64)
        except (TypeError, ValueError) as err:
            raise _fail(loc, f'vertices/faces must be lists of number triples: {err}') from err
        source = ''
    scale_raw = d.get('scale', 1.0)
    if isinstance(scale_raw, list):
        scale = np.array(_vec3(scale_raw, loc.sub('scale')))
        if not np.all(scale > 0):
            raise _fail(loc.sub('scale'), 'must be > 0', scale_raw)
    else:
        scale = np.full(3, _number(scale_raw, loc.sub('scale'), positive=True))
    rpy = _vec3(d.get('rpy', [0.0, 0.0, 0.0]), loc.sub('rpy'))
    offset = _vec3(d.get('offset', [0.0, 0.0, 0.0]), loc.sub('offset'))
    convex = _bool(d.get('convex', False), loc.sub('convex'))
    if vertices.ndim != 2 or vertices.shape[1:] != (3,):
        raise _fail(loc.sub('vertices'), f'expected shape (V, 3), got {vertices.shape}')
    placed = (vertices * scale) @ rpy_matrix(rpy).T + np.asarray(offset)
    try:
        mesh = mesh_from_triangles(placed, faces, convex=convex, source=source or loc.where)
    except ModelError as err:
        raise _fail(loc, str(err)) from err
    flat = {
        'type': 'mesh',
        'vertices': vertices.tolist(),
        'faces': faces.tolist(),
        'scale': scale.tolist(),
        'rpy': list(rpy),
        'offset': list(offset),
        'convex': convex,
    }
    return TriangleMesh(mesh, source), flat


def _color(value: Any, loc: _Loc) -> tuple[int, int, int]:
    if not isinstance(value, list) or len(value) != 3:
        raise _fail(loc, 'expected [r, g, b] with integers 0-255', value)
    for i, c in enumerate(value):
        if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255:
            raise _fail(loc.sub(i), 'expected an integer 0-255', c)
    return (value[0], value[1], value[2])


# ------------------------------------------------------------------------------ building
def _check_unique(items: list[_Item], kind: str) -> None:
    seen: dict[str, _Loc] = {}
    for it in items:
        if 'name' not in it.data:
            raise _fail(it.loc.sub('name'), 'missing required field')
        n = _name(it.data['name'], it.at('name'))
        if n in seen:
            other = seen[n]
            raise _fail(it.at('name'), f'duplicate {kind} name (first at {other.file}: {other.where})', n)
        seen[n] = it.at('name')


def _sort_segments(items: list[_Item]) -> list[int]:
    """Indices of the segment items, parents first (a stable breadth-first order from the root)."""
    names = [it.data['name'] for it in items]
    parents: list[str | None] = []
    for it in items:
        parent = it.data.get('parent')
        if parent is not None:
            parent = _string(parent, it.at('parent'))
            if parent not in names:
                raise _fail(it.at('parent'), 'unknown parent segment', parent)
            if parent == it.data['name']:
                raise _fail(it.at('parent'), 'a segment cannot be its own parent', parent)
        parents.append(parent)
    roots = [i for i, p in enumerate(parents) if p is None]
    if len(roots) != 1:
        loc = items[roots[1]].at('parent') if len(roots) > 1 else items[0].loc.sub('parent')
        shown = [names[i] for i in roots]
        raise _fail(loc, 'exactly one segment must have no parent (the root)', shown)
    order = [roots[0]]
    placed = {names[roots[0]]}
    changed = True
    while changed:
        changed = False
        for i, p in enumerate(parents):
            if names[i] not in placed and p in placed:
                order.append(i)
                placed.add(names[i])
                changed = True
    if len(order) != len(items):
        stuck = [i for i in range(len(items)) if names[i] not in placed]
        # Walk up from a stuck segment until a name repeats: that is the cycle.
        path, cur = [], stuck[0]
        while names[cur] not in path:
            path.append(names[cur])
            cur = names.index(parents[cur])
        cycle = path[path.index(names[cur]):] + [names[cur]]
        raise _fail(items[stuck[0]].at('parent'), 'parent cycle: ' + ' -> '.join(cycle), parents[stuck[0]])
    return order


def _pose(doc: _Doc, tree: KinematicTree, lower: np.ndarray, upper: np.ndarray) -> tuple[Pose | None, dict]:
    if doc.pose_root is None and not doc.pose_joints:
        return None, {}
    model2world = np.eye(4)
    flat: dict[str, Any] = {}
    if doc.pose_root is not None:
        raw, loc = doc.pose_root
        root = _mapping(raw, loc, _ROOT_KEYS)
        if 'rpy' in root and 'quaternion_xyzw' in root:
            raise _fail(loc, 'give either rpy or quaternion_xyzw, not both')
        flat_root: dict[str, Any] = {}
        if 'position' in root:
            model2world[:3, 3] = _vec3(root['position'], loc.sub('position'))
            flat_root['position'] = model2world[:3, 3].tolist()
        if 'rpy' in root:
            rpy = _vec3(root['rpy'], loc.sub('rpy'))
            model2world[:3, :3] = rpy_matrix(rpy)
            flat_root['rpy'] = list(rpy)
        if 'quaternion_xyzw' in root:
            q = np.array(_vec(root['quaternion_xyzw'], 4, loc.sub('quaternion_xyzw')))
            if np.linalg.norm(q) < 1e-9:
                raise _fail(loc.sub('quaternion_xyzw'), 'zero quaternion', root['quaternion_xyzw'])
            x, y, z, w = q / np.linalg.norm(q)
            model2world[:3, :3] = [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
            flat_root['quaternion_xyzw'] = q.tolist()
        flat['root'] = flat_root
    theta = np.zeros(tree.n_joints)
    names = list(tree.joint_names)
    flat_joints = {}
    for n, (value, loc) in doc.pose_joints.items():
        if n not in names:
            raise _fail(loc, 'no joint of that name', n)
        k = names.index(n)
        v = _number(value, loc)
        if not lower[k] - LIMIT_SLACK <= v <= upper[k] + LIMIT_SLACK:
            raise _fail(loc, f'outside the joint limits [{lower[k]}, {upper[k]}]', value)
        theta[k] = v
        flat_joints[n] = v
    if flat_joints:
        flat['joints'] = flat_joints
    return Pose(model2world, theta), flat


def _build(doc: _Doc, resolution: MeshResolution, source: str) -> Model:
    top = _Loc(source, '', None)
    name_raw, name_loc = doc.scalars.get('name', (Path(source).stem if source.endswith(('.yaml', '.yml')) else '', top.sub('name')))
    name = _string(name_raw, name_loc)
    if not name:
        raise _fail(name_loc, 'missing required field (a model loaded from text needs a name)')
    desc_raw, desc_loc = doc.scalars.get('description', ('', top.sub('description')))
    description = _string(desc_raw, desc_loc)

    # Segments: fields, then tree order.
    items = doc.lists['segments']
    if not items:
        raise _fail(top.sub('segments'), 'a model needs at least one segment')
    for it in items:
        _mapping(it.data, it.loc, _SEGMENT_KEYS)
    _check_unique(items, 'segment')
    order = _sort_segments(items)
    seg_items = [items[i] for i in order]
    seg_names = [it.data['name'] for it in seg_items]
    seg_index = {n: i for i, n in enumerate(seg_names)}
    parents = [-1 if it.data.get('parent') is None else seg_index[it.data['parent']] for it in seg_items]
    shapes_per_seg: list[list[Shape]] = []
    meshes_per_seg: list[tuple[Mesh, ...]] = []
    flat_segments = []
    for it in seg_items:
        sloc = it.at('shapes')
        raw_shapes = _list(it.data.get('shapes', []), sloc)
        parsed = [_shape(s, sloc.sub(i), resolution) for i, s in enumerate(raw_shapes)]
        shapes_per_seg.append([p[0] for p in parsed])
        meshes_per_seg.append(tuple(p[2] for p in parsed))
        flat = {'name': it.data['name'], 'parent': it.data.get('parent')}
        for key in ('origin',):
            if key in it.data:
                flat[key] = list(_vec3(it.data[key], it.at(key)))
        flat['color'] = list(_color(it.data.get('color', [128, 128, 128]), it.at('color')))
        flat['gear'] = _bool(it.data.get('gear', False), it.at('gear'))
        flat['shapes'] = [p[1] for p in parsed]
        flat_segments.append(flat)

    # Joints.
    jitems = doc.lists['joints']
    for it in jitems:
        _mapping(it.data, it.loc, _JOINT_KEYS, _JOINT_KEYS)
    _check_unique(jitems, 'joint')
    joints: list[Joint] = []
    flat_joints = []
    for it in jitems:
        seg = _string(it.data['segment'], it.at('segment'))
        if seg not in seg_index:
            raise _fail(it.at('segment'), 'unknown segment', seg)
        if parents[seg_index[seg]] == -1:
            raise _fail(it.at('segment'), 'the root segment moves with the free root motion and takes no joints', seg)
        axis = np.array(_vec3(it.data['axis'], it.at('axis')))
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise _fail(it.at('axis'), 'zero joint axis', it.data['axis'])
        if abs(norm - 1.0) > UNIT_AXIS_TOLERANCE:
            unit = [round(float(a), 9) for a in axis / norm]
            raise _fail(it.at('axis'), f'joint axis must be unit length (|axis| = {norm:.9g}; normalised: {unit})',
                        it.data['axis'])
        point = _vec3(it.data['point'], it.at('point'))
        lim = it.data['limits']
        if not isinstance(lim, list) or len(lim) != 2:
            raise _fail(it.at('limits'), 'expected [lo, hi] in rad', lim)
        lo = _number(lim[0], it.at('limits').sub(0), allow_inf=True)
        hi = _number(lim[1], it.at('limits').sub(1), allow_inf=True)
        if lo > hi:
            raise _fail(it.at('limits'), 'lower limit above upper limit', lim)
        joints.append(Joint(it.data['name'], seg_index[seg], tuple(axis.tolist()), point, lo, hi))
        flat_joints.append({'name': it.data['name'], 'segment': seg, 'axis': axis.tolist(),
                            'point': list(point), 'limits': [lo, hi]})

    # Segment frame origins.
    origins = np.zeros((len(seg_items), 3))
    for s, it in enumerate(seg_items):
        own = [j for j in joints if j.segment == s]
        if 'origin' in it.data:
            origins[s] = _vec3(it.data['origin'], it.at('origin'))
        elif own:
            origins[s] = own[0].point
        elif shapes_per_seg[s]:
            origins[s] = shape_center(shapes_per_seg[s][0])
        elif parents[s] >= 0:
            origins[s] = origins[parents[s]]
    try:
        tree = KinematicTree(seg_names, parents, joints, origins=origins)
    except KinematicsError as err:
        raise _fail(top.sub('segments'), str(err)) from err

    segments = tuple(
        Segment(
            name=f['name'],
            parent=f['parent'],
            parts=meshes,
            color=tuple(f['color']),  # type: ignore[arg-type]
            gear=f['gear'],
            shapes=tuple(shapes),
        )
        for f, shapes, meshes in zip(flat_segments, shapes_per_seg, meshes_per_seg)
    )

    pose, flat_pose = _pose(doc, tree, tree.lower, tree.upper)

    # Constraint sets.
    citems = doc.lists['constraints']
    _check_unique(citems, 'constraint set')
    csets = []
    flat_csets = []
    for it in citems:
        _mapping(it.data, it.loc, _CONSTRAINT_KEYS, {'name', 'type'})
        kind = it.data['type']
        if kind in RESERVED_CONSTRAINT_KINDS:
            raise _fail(it.at('type'), f'constraint type reserved by the model format but not yet supported '
                        f'(supported: {", ".join(CONSTRAINT_KINDS)})', kind)
        if kind not in CONSTRAINT_KINDS:
            raise _fail(it.at('type'), f'unknown constraint type (supported: {", ".join(CONSTRAINT_KINDS)}; '
                        f'reserved: {", ".join(RESERVED_CONSTRAINT_KINDS)})', kind)
        weight = _number(it.data.get('weight', 1.0), it.at('weight'), positive=True)
        enabled = _bool(it.data.get('enabled', True), it.at('enabled'))
        list_key, other = ('pairs', 'points') if kind == 'point_point' else ('points', 'pairs')
        if other in it.data:
            raise _fail(it.at(other), f'a {kind} set lists its correspondences under {list_key!r}')
        if list_key not in it.data:
            raise _fail(it.at(list_key), 'missing required field')
        raw_pairs = _list(it.data[list_key], it.at(list_key))
        if not raw_pairs:
            raise _fail(it.at(list_key), 'a constraint set needs at least one point', raw_pairs)
        pairs = []
        flat_pairs = []
        for i, raw in enumerate(raw_pairs):
            ploc = it.at(list_key).sub(i)
            if kind == 'point_point':
                keys = {'segment_a', 'point_a', 'segment_b', 'point_b'}
                d = _mapping(raw, ploc, keys, keys)
                sa = _string(d['segment_a'], ploc.sub('segment_a'))
                sb = _string(d['segment_b'], ploc.sub('segment_b'))
                for key, s in (('segment_a', sa), ('segment_b', sb)):
                    if s not in seg_index:
                        raise _fail(ploc.sub(key), 'constraint on a missing segment', s)
                if sa == sb:
                    raise _fail(ploc.sub('segment_b'), 'both points are on the same segment: the pair constrains nothing', sb)
                pa, pb = _vec3(d['point_a'], ploc.sub('point_a')), _vec3(d['point_b'], ploc.sub('point_b'))
                pairs.append(PointPair(seg_index[sa], pa, seg_index[sb], pb))
                flat_pairs.append({'segment_a': sa, 'point_a': list(pa), 'segment_b': sb, 'point_b': list(pb)})
            else:
                keys = {'segment', 'point', 'world'}
                d = _mapping(raw, ploc, keys, keys)
                sa = _string(d['segment'], ploc.sub('segment'))
                if sa not in seg_index:
                    raise _fail(ploc.sub('segment'), 'constraint on a missing segment', sa)
                pa, pw = _vec3(d['point'], ploc.sub('point')), _vec3(d['world'], ploc.sub('world'))
                pairs.append(PointPair(seg_index[sa], pa, -1, pw))
                flat_pairs.append({'segment': sa, 'point': list(pa), 'world': list(pw)})
        csets.append(ConstraintSet(it.data['name'], kind, weight, tuple(pairs), enabled))
        flat_csets.append({'name': it.data['name'], 'type': kind, 'weight': weight, 'enabled': enabled,
                           list_key: flat_pairs})

    # World objects.
    witems = doc.lists['world_objects']
    _check_unique(witems, 'world object')
    world_objects = []
    flat_world = []
    for it in witems:
        _mapping(it.data, it.loc, _WORLD_KEYS, {'name'})
        if it.data['name'] in seg_index:
            raise _fail(it.at('name'), 'a world object cannot share a name with a segment', it.data['name'])
        sloc = it.at('shapes')
        parsed = [_shape(s, sloc.sub(i), resolution) for i, s in enumerate(_list(it.data.get('shapes', []), sloc))]
        color = _color(it.data.get('color', [128, 128, 128]), it.at('color'))
        world_objects.append(Segment(it.data['name'], None, tuple(p[2] for p in parsed),
                                     color, gear=True, shapes=tuple(p[0] for p in parsed)))
        flat_world.append({'name': it.data['name'], 'color': list(color), 'shapes': [p[1] for p in parsed]})

    flat_doc: dict[str, Any] = {'name': name, 'description': description, 'segments': flat_segments,
                                'joints': flat_joints}
    if flat_pose:
        flat_doc['initial_pose'] = flat_pose
    flat_doc['constraints'] = flat_csets
    flat_doc['world_objects'] = flat_world
    header = (f'# Model {name!r}, fully resolved (includes merged, mesh files inlined) from:\n'
              + ''.join(f'#   {f}\n' for f in doc.files))
    yaml_text = header + yaml.dump(flat_doc, Dumper=_YAML_DUMPER, sort_keys=False, default_flow_style=None, width=100)
    return Model(
        name=name,
        description=description,
        segments=segments,
        tree=tree,
        constraints=tuple(csets),
        initial_pose=pose,
        world_objects=tuple(world_objects),
        source=source,
        yaml_text=yaml_text,
    )


# ------------------------------------------------------------------------------ public API
def resolve_model_document(name_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The fully resolved document of a model file (what :attr:`Model.yaml_text` holds), as a dict."""
    return yaml.load(load_model(name_or_path).yaml_text, Loader=_YAML_LOADER)  # noqa: S506 - a safe loader


def load_model(name_or_path: str | os.PathLike[str], *, resolution: MeshResolution | None = None) -> Model:
    """Load and validate a model.

    Args:
        name_or_path: a shipped model's name (``human``, ``cyclist``, ...) or a YAML file path.
        resolution: primitive meshing resolution (default :class:`MeshResolution`).

    Returns:
        The model; ``source`` is the file's path, ``yaml_text`` the resolved document.

    Raises:
        ModelError: the file is missing or invalid (the message names file, field and value).
    """
    path = model_path(name_or_path)
    doc = _read_file_doc(path, ())
    return _build(doc, resolution or MeshResolution(), str(path))


def load_model_text(
    yaml_text: str,
    *,
    source: str = '<text>',
    base_dir: str | os.PathLike[str] | None = None,
    resolution: MeshResolution | None = None,
) -> Model:
    """Load and validate a model from YAML text (e.g. :attr:`Model.yaml_text` stored in a bag).

    Args:
        yaml_text: the document.
        source: name used in error messages and as :attr:`Model.source`.
        base_dir: directory for relative ``include`` and mesh ``file`` paths (default: the
            working directory; ``include`` also finds shipped models by name).
        resolution: primitive meshing resolution.

    Raises:
        ModelError: the document is invalid.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    doc = _merge_document(_parse_yaml(yaml_text, source), source, base, ())
    return _build(doc, resolution or MeshResolution(), source)
