"""Section builders: one function per section of the model file, registered in :mod:`.sections`.

A builder ``build_<section>(doc, parts)`` reads its section of the merged document
(:class:`.resolve.MergedDocument`) through the :mod:`.schema` checkers, checks references to what
earlier sections built (segment names, joint limits), stores its records in :class:`ModelParts`
and returns the section's fully resolved value for :attr:`Model.yaml_text` (None: left out).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from constrained_mocap_ros.kinematics import (
    Joint,
    KinematicsError,
    KinematicTree,
    Pose,
    matrix_from_quaternion,
    matrix_from_rpy,
)

from .schema import (
    ROOT_KEYS,
    FieldLocation,
    LocatedEntry,
    check_boolean,
    check_color,
    check_list,
    check_mapping,
    check_number,
    check_string,
    check_vec3,
    check_vector,
    located_error,
)
from .shape_entries import build_shape
from .shapes import MeshResolution, shape_center
from .types import CONSTRAINT_KINDS, ConstraintSet, PointPair, Segment

if TYPE_CHECKING:
    from .resolve import MergedDocument

__all__ = [
    'LIMIT_SLACK',
    'RESERVED_CONSTRAINT_KINDS',
    'UNIT_AXIS_TOLERANCE',
    'ModelParts',
    'build_constraints',
    'build_description',
    'build_initial_pose',
    'build_joints',
    'build_name',
    'build_segments',
    'build_world_objects',
]

#: Constraint kinds the file format reserves for later; loading one is a clear error.
RESERVED_CONSTRAINT_KINDS = ('point_plane', 'point_circle', 'fixed_distance')

#: Tolerance on |axis| - 1 for a joint axis in a file (same as the kinematic tree's).
UNIT_AXIS_TOLERANCE = 1e-6
#: Slack (rad) on joint limits when checking the initial pose (rounding in files).
LIMIT_SLACK = 1e-9

_DEFAULT_COLOR = [128, 128, 128]


@dataclass
class ModelParts:
    """What the section builders have built so far (filled in :data:`.sections.SECTIONS` order).

    Attributes:
        source: the model file (or text source's name).
        resolution: primitive meshing resolution.
        name, description: from ``name``/``description``.
        segments: from ``segments``, in tree order (parents first).
        segment_index: segment name -> index in ``segments``.
        parents: per segment, its parent's index (-1: the root).
        origins: per segment, the ``origin`` given in the file, or None.
        tree: from ``joints`` (with the segments' frame origins).
        initial_pose: from ``initial_pose``, None if not given.
        constraints: from ``constraints``.
        world_objects: from ``world_objects``.
    """

    source: str
    resolution: MeshResolution
    name: str = ''
    description: str = ''
    segments: tuple[Segment, ...] = ()
    segment_index: dict[str, int] = field(default_factory=dict)
    parents: list[int] = field(default_factory=list)
    origins: list[tuple[float, float, float] | None] = field(default_factory=list)
    tree: KinematicTree | None = None
    initial_pose: Pose | None = None
    constraints: tuple[ConstraintSet, ...] = ()
    world_objects: tuple[Segment, ...] = ()

    @property
    def top(self) -> FieldLocation:
        """Location of the document's top level."""
        return FieldLocation(self.source, '', None)


# ---------------------------------------------------------------------------- name, description
def build_name(doc: MergedDocument, parts: ModelParts) -> str:
    """``name``: default the file stem; a model loaded from text must give one."""
    stem = Path(parts.source).stem if parts.source.endswith(('.yaml', '.yml')) else ''
    raw, loc = doc.scalars.get('name', (stem, parts.top.sub('name')))
    parts.name = check_string(raw, loc)
    if not parts.name:
        raise located_error(loc, 'missing required field (a model loaded from text needs a name)')
    return parts.name


def build_description(doc: MergedDocument, parts: ModelParts) -> str:
    """``description``: one line, default ''."""
    raw, loc = doc.scalars.get('description', ('', parts.top.sub('description')))
    parts.description = check_string(raw, loc)
    return parts.description


# ------------------------------------------------------------------------------------ segments
def build_segments(doc: MergedDocument, parts: ModelParts) -> list[dict[str, Any]]:
    """``segments``: sorted parents first, shapes meshed; the origins are kept for ``joints``."""
    items = doc.lists['segments']
    if not items:
        raise located_error(parts.top.sub('segments'), 'a model needs at least one segment')
    seg_items = [items[i] for i in _tree_order(items)]
    parts.segment_index = {it.data['name']: i for i, it in enumerate(seg_items)}
    parts.parents = [-1 if it.data.get('parent') is None else parts.segment_index[it.data['parent']]
                     for it in seg_items]
    segments = []
    flat_segments = []
    for it in seg_items:
        sloc = it.at('shapes')
        parsed = [build_shape(s, sloc.sub(i), parts.resolution)
                  for i, s in enumerate(check_list(it.data.get('shapes', []), sloc))]
        flat: dict[str, Any] = {'name': it.data['name'], 'parent': it.data.get('parent')}
        origin = check_vec3(it.data['origin'], it.at('origin')) if 'origin' in it.data else None
        if origin is not None:
            flat['origin'] = list(origin)
        parts.origins.append(origin)
        color = check_color(it.data.get('color', _DEFAULT_COLOR), it.at('color'))
        flat['color'] = list(color)
        flat['gear'] = check_boolean(it.data.get('gear', False), it.at('gear'))
        flat['shapes'] = [p[1] for p in parsed]
        flat_segments.append(flat)
        segments.append(Segment(name=flat['name'], parent=flat['parent'], parts=tuple(p[2] for p in parsed),
                                color=color, gear=flat['gear'], shapes=tuple(p[0] for p in parsed)))
    parts.segments = tuple(segments)
    return flat_segments


def _tree_order(items: list[LocatedEntry]) -> list[int]:
    """Indices of the segment entries, parents first (a stable breadth-first order from the root)."""
    names = [it.data['name'] for it in items]
    parents: list[str | None] = []
    for it in items:
        parent = it.data.get('parent')
        if parent is not None:
            parent = check_string(parent, it.at('parent'))
            if parent not in names:
                raise located_error(it.at('parent'), 'unknown parent segment', parent)
            if parent == it.data['name']:
                raise located_error(it.at('parent'), 'a segment cannot be its own parent', parent)
        parents.append(parent)
    roots = [i for i, p in enumerate(parents) if p is None]
    if len(roots) != 1:
        loc = items[roots[1]].at('parent') if len(roots) > 1 else items[0].loc.sub('parent')
        shown = [names[i] for i in roots]
        raise located_error(loc, 'exactly one segment must have no parent (the root)', shown)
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
        raise located_error(items[stuck[0]].at('parent'), 'parent cycle: ' + ' -> '.join(cycle), parents[stuck[0]])
    return order


# -------------------------------------------------------------------------------------- joints
def build_joints(doc: MergedDocument, parts: ModelParts) -> list[dict[str, Any]]:
    """``joints``: revolute joints on the segments; builds the kinematic tree."""
    joints: list[Joint] = []
    flat_joints = []
    for it in doc.lists['joints']:
        seg = check_string(it.data['segment'], it.at('segment'))
        if seg not in parts.segment_index:
            raise located_error(it.at('segment'), 'unknown segment', seg)
        if parts.parents[parts.segment_index[seg]] == -1:
            raise located_error(it.at('segment'),
                                'the root segment moves with the free root motion and takes no joints', seg)
        axis = np.array(check_vec3(it.data['axis'], it.at('axis')))
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise located_error(it.at('axis'), 'zero joint axis', it.data['axis'])
        if abs(norm - 1.0) > UNIT_AXIS_TOLERANCE:
            unit = [round(float(a), 9) for a in axis / norm]
            raise located_error(it.at('axis'),
                                f'joint axis must be unit length (|axis| = {norm:.9g}; normalised: {unit})',
                                it.data['axis'])
        point = check_vec3(it.data['point'], it.at('point'))
        lim = it.data['limits']
        if not isinstance(lim, list) or len(lim) != 2:
            raise located_error(it.at('limits'), 'expected [lo, hi] in rad', lim)
        lo = check_number(lim[0], it.at('limits').sub(0), allow_inf=True)
        hi = check_number(lim[1], it.at('limits').sub(1), allow_inf=True)
        if lo > hi:
            raise located_error(it.at('limits'), 'lower limit above upper limit', lim)
        joints.append(Joint(it.data['name'], parts.segment_index[seg], tuple(axis.tolist()), point, lo, hi))
        flat_joints.append({'name': it.data['name'], 'segment': seg, 'axis': axis.tolist(),
                            'point': list(point), 'limits': [lo, hi]})
    try:
        parts.tree = KinematicTree([s.name for s in parts.segments], parts.parents, joints,
                                   origins=_segment_origins(parts, joints))
    except KinematicsError as err:
        raise located_error(parts.top.sub('segments'), str(err)) from err
    return flat_joints


def _segment_origins(parts: ModelParts, joints: list[Joint]) -> np.ndarray:
    """Segment frame origins, shape (S, 3): the given ``origin``, else the segment's first joint's
    point, else the centre of its first shape, else the parent's origin."""
    origins = np.zeros((len(parts.segments), 3))
    for s, given in enumerate(parts.origins):
        own = [j for j in joints if j.segment == s]
        if given is not None:
            origins[s] = given
        elif own:
            origins[s] = own[0].point
        elif parts.segments[s].shapes:
            origins[s] = shape_center(parts.segments[s].shapes[0])
        elif parts.parents[s] >= 0:
            origins[s] = origins[parts.parents[s]]
    return origins


# -------------------------------------------------------------------------------- initial_pose
def build_initial_pose(doc: MergedDocument, parts: ModelParts) -> dict[str, Any] | None:
    """``initial_pose``: root motion (rpy or quaternion) and joint angles within the limits."""
    if doc.pose_root is None and not doc.pose_joints:
        return None
    tree = parts.tree
    assert tree is not None  # built by build_joints, registered before this section
    model2world = np.eye(4)
    flat: dict[str, Any] = {}
    if doc.pose_root is not None:
        raw, loc = doc.pose_root
        root = check_mapping(raw, loc, ROOT_KEYS)
        if 'rpy' in root and 'quaternion_xyzw' in root:
            raise located_error(loc, 'give either rpy or quaternion_xyzw, not both')
        flat_root: dict[str, Any] = {}
        if 'position' in root:
            model2world[:3, 3] = check_vec3(root['position'], loc.sub('position'))
            flat_root['position'] = model2world[:3, 3].tolist()
        if 'rpy' in root:
            rpy = check_vec3(root['rpy'], loc.sub('rpy'))
            model2world[:3, :3] = matrix_from_rpy(rpy)
            flat_root['rpy'] = list(rpy)
        if 'quaternion_xyzw' in root:
            q = np.array(check_vector(root['quaternion_xyzw'], 4, loc.sub('quaternion_xyzw')))
            if np.linalg.norm(q) < 1e-9:
                raise located_error(loc.sub('quaternion_xyzw'), 'zero quaternion', root['quaternion_xyzw'])
            model2world[:3, :3] = matrix_from_quaternion(q)
            flat_root['quaternion_xyzw'] = q.tolist()
        flat['root'] = flat_root
    theta = np.zeros(tree.n_joints)
    names = list(tree.joint_names)
    flat_joints = {}
    for n, (value, loc) in doc.pose_joints.items():
        if n not in names:
            raise located_error(loc, 'no joint of that name', n)
        k = names.index(n)
        v = check_number(value, loc)
        if not tree.lower[k] - LIMIT_SLACK <= v <= tree.upper[k] + LIMIT_SLACK:
            raise located_error(loc, f'outside the joint limits [{tree.lower[k]}, {tree.upper[k]}]', value)
        theta[k] = v
        flat_joints[n] = v
    if flat_joints:
        flat['joints'] = flat_joints
    parts.initial_pose = Pose(model2world, theta)
    return flat


# --------------------------------------------------------------------------------- constraints
def build_constraints(doc: MergedDocument, parts: ModelParts) -> list[dict[str, Any]]:
    """``constraints``: point_point pairs between segments, point_world points held in the world."""
    csets = []
    flat_csets = []
    for it in doc.lists['constraints']:
        kind = it.data['type']
        if kind in RESERVED_CONSTRAINT_KINDS:
            raise located_error(it.at('type'), f'constraint type reserved by the model format but not yet supported '
                                f'(supported: {", ".join(CONSTRAINT_KINDS)})', kind)
        if kind not in CONSTRAINT_KINDS:
            raise located_error(it.at('type'), f'unknown constraint type (supported: {", ".join(CONSTRAINT_KINDS)}; '
                                f'reserved: {", ".join(RESERVED_CONSTRAINT_KINDS)})', kind)
        weight = check_number(it.data.get('weight', 1.0), it.at('weight'), positive=True)
        enabled = check_boolean(it.data.get('enabled', True), it.at('enabled'))
        list_key, other = ('pairs', 'points') if kind == 'point_point' else ('points', 'pairs')
        if other in it.data:
            raise located_error(it.at(other), f'a {kind} set lists its correspondences under {list_key!r}')
        if list_key not in it.data:
            raise located_error(it.at(list_key), 'missing required field')
        raw_pairs = check_list(it.data[list_key], it.at(list_key))
        if not raw_pairs:
            raise located_error(it.at(list_key), 'a constraint set needs at least one point', raw_pairs)
        read_pair = _point_point_pair if kind == 'point_point' else _point_world_pair
        built = [read_pair(raw, it.at(list_key).sub(i), parts.segment_index) for i, raw in enumerate(raw_pairs)]
        csets.append(ConstraintSet(it.data['name'], kind, weight, tuple(b[0] for b in built), enabled))
        flat_csets.append({'name': it.data['name'], 'type': kind, 'weight': weight, 'enabled': enabled,
                           list_key: [b[1] for b in built]})
    parts.constraints = tuple(csets)
    return flat_csets


def _point_point_pair(raw: Any, loc: FieldLocation, segment_index: dict[str, int]) -> tuple[PointPair, dict]:
    keys = {'segment_a', 'point_a', 'segment_b', 'point_b'}
    d = check_mapping(raw, loc, keys, keys)
    sa = check_string(d['segment_a'], loc.sub('segment_a'))
    sb = check_string(d['segment_b'], loc.sub('segment_b'))
    for key, s in (('segment_a', sa), ('segment_b', sb)):
        if s not in segment_index:
            raise located_error(loc.sub(key), 'constraint on a missing segment', s)
    if sa == sb:
        raise located_error(loc.sub('segment_b'), 'both points are on the same segment: the pair constrains nothing', sb)
    pa, pb = check_vec3(d['point_a'], loc.sub('point_a')), check_vec3(d['point_b'], loc.sub('point_b'))
    flat = {'segment_a': sa, 'point_a': list(pa), 'segment_b': sb, 'point_b': list(pb)}
    return PointPair(segment_index[sa], pa, segment_index[sb], pb), flat


def _point_world_pair(raw: Any, loc: FieldLocation, segment_index: dict[str, int]) -> tuple[PointPair, dict]:
    keys = {'segment', 'point', 'world'}
    d = check_mapping(raw, loc, keys, keys)
    sa = check_string(d['segment'], loc.sub('segment'))
    if sa not in segment_index:
        raise located_error(loc.sub('segment'), 'constraint on a missing segment', sa)
    pa, pw = check_vec3(d['point'], loc.sub('point')), check_vec3(d['world'], loc.sub('world'))
    return PointPair(segment_index[sa], pa, -1, pw), {'segment': sa, 'point': list(pa), 'world': list(pw)}


# ------------------------------------------------------------------------------- world_objects
def build_keypoints(doc: MergedDocument, parts: ModelParts) -> list[dict[str, Any]]:
    """``keypoints``: detector keypoints on segments (segment + offset from its frame origin, m).

    Only the segment names and offsets are checked here; which keypoint names exist and how a
    detector's set is mapped is :mod:`constrained_mocap_ros.keypoints.mapping`'s.
    """
    out = []
    for it in doc.lists['keypoints']:
        segment = it.data['segment']
        if segment not in parts.segment_index:
            raise located_error(it.at('segment'), 'unknown segment', segment)
        offset = check_vec3(it.data.get('offset', [0.0, 0.0, 0.0]), it.at('offset'))
        out.append({'name': it.data['name'], 'segment': segment, 'offset': list(offset)})
    return out


def build_world_objects(doc: MergedDocument, parts: ModelParts) -> list[dict[str, Any]]:
    """``world_objects``: static gear in world coordinates (rendered, not tracked)."""
    world_objects = []
    flat_world = []
    for it in doc.lists['world_objects']:
        if it.data['name'] in parts.segment_index:
            raise located_error(it.at('name'), 'a world object cannot share a name with a segment', it.data['name'])
        sloc = it.at('shapes')
        parsed = [build_shape(s, sloc.sub(i), parts.resolution)
                  for i, s in enumerate(check_list(it.data.get('shapes', []), sloc))]
        color = check_color(it.data.get('color', _DEFAULT_COLOR), it.at('color'))
        world_objects.append(Segment(it.data['name'], None, tuple(p[2] for p in parsed),
                                     color, gear=True, shapes=tuple(p[0] for p in parsed)))
        flat_world.append({'name': it.data['name'], 'color': list(color), 'shapes': [p[1] for p in parsed]})
    parts.world_objects = tuple(world_objects)
    return flat_world
