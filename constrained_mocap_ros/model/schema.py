"""Schema of the model file format: where a value came from, the allowed keys, the value checkers.

Every checker takes the value and its :class:`FieldLocation` and either returns the value in its
checked form (``float``, a tuple of floats, ...) or raises :class:`ModelError` naming the file, the
field path inside it (e.g. ``joints[3].axis``) and the offending value. The resolver
(:mod:`.resolve`) records a location for every key it merges, and the section builders
(:mod:`.build`) read every value through these checkers, so an error always points at the file
that wrote the value, also when it came through ``include``/``extends``.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ModelError

__all__ = [
    'CONSTRAINT_KEYS',
    'JOINT_KEYS',
    'KEYPOINT_KEYS',
    'POSE_KEYS',
    'ROOT_KEYS',
    'SEGMENT_KEYS',
    'SHAPE_KEYS',
    'WORLD_OBJECT_KEYS',
    'FieldLocation',
    'LocatedEntry',
    'check_boolean',
    'check_color',
    'check_entries',
    'check_list',
    'check_mapping',
    'check_name',
    'check_number',
    'check_string',
    'check_vec3',
    'check_vector',
    'located_error',
]

# Allowed keys of one list entry per section (the required ones are given with the section in
# :data:`.sections.SECTIONS`).
SEGMENT_KEYS = frozenset({'name', 'parent', 'origin', 'color', 'gear', 'shapes'})
JOINT_KEYS = frozenset({'name', 'segment', 'axis', 'point', 'limits'})
CONSTRAINT_KEYS = frozenset({'name', 'type', 'weight', 'enabled', 'pairs', 'points'})
WORLD_OBJECT_KEYS = frozenset({'name', 'color', 'shapes'})
KEYPOINT_KEYS = frozenset({'name', 'segment', 'offset'})
POSE_KEYS = frozenset({'root', 'joints'})
ROOT_KEYS = frozenset({'position', 'rpy', 'quaternion_xyzw'})
#: Per shape type: (required keys, optional keys) besides ``type``.
SHAPE_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    'capsule': (frozenset({'p0', 'p1', 'radius'}), frozenset()),
    'ellipsoid': (frozenset({'center', 'radii'}), frozenset({'rpy'})),
    'box': (frozenset({'center', 'size'}), frozenset({'rpy'})),
    'mesh': (frozenset(), frozenset({'file', 'vertices', 'faces', 'scale', 'rpy', 'offset', 'convex'})),
}

_NAME_RE = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
_NOVALUE = object()


@dataclass(frozen=True)
class FieldLocation:
    """Where a value came from.

    Attributes:
        file: the model file (or the text source's name).
        where: field path inside it, e.g. ``joints[3].axis``; '' for the top level.
        base_dir: directory for relative file names given there (mesh files), None if unknown.
    """

    file: str
    where: str
    base_dir: Path | None

    def sub(self, key: str | int) -> FieldLocation:
        """The location of ``key`` (a mapping key or a list index) inside this value."""
        if isinstance(key, int):
            where = f'{self.where}[{key}]'
        else:
            where = f'{self.where}.{key}' if self.where else key
        return FieldLocation(self.file, where, self.base_dir)


@dataclass
class LocatedEntry:
    """One list entry of the merged document, with the location of each of its keys.

    An entry overridden through ``include``/``extends`` holds keys written in different files:
    ``locs`` keeps, per key, the entry that wrote it.
    """

    data: dict[str, Any]
    locs: dict[str, FieldLocation]
    loc: FieldLocation

    def at(self, key: str) -> FieldLocation:
        """The location of the value of ``key``."""
        return self.locs.get(key, self.loc).sub(key)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + '...'


def located_error(loc: FieldLocation, problem: str, value: Any = _NOVALUE) -> ModelError:
    """``ModelError('<file>: <field path>: <problem> (got <value>)')``, to raise."""
    got = '' if value is _NOVALUE else f' (got {_short(value)})'
    return ModelError(f'{loc.file}: {loc.where or "<top>"}: {problem}{got}')


def check_number(value: Any, loc: FieldLocation, *, positive: bool = False, allow_inf: bool = False) -> float:
    """A real number (not a bool), finite unless ``allow_inf``, > 0 if ``positive``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise located_error(loc, 'expected a number', value)
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise located_error(loc, 'expected a finite number', value)
    if positive and not v > 0:
        raise located_error(loc, 'must be > 0', value)
    return v


def check_vector(value: Any, n: int, loc: FieldLocation) -> tuple[float, ...]:
    """A list of ``n`` finite numbers."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise located_error(loc, f'expected a list of {n} numbers', value)
    return tuple(check_number(v, loc.sub(i)) for i, v in enumerate(value))


def check_vec3(value: Any, loc: FieldLocation) -> tuple[float, float, float]:
    """A list of 3 finite numbers (a point, a direction, angles)."""
    return check_vector(value, 3, loc)  # type: ignore[return-value]


def check_boolean(value: Any, loc: FieldLocation) -> bool:
    """``true`` or ``false``."""
    if not isinstance(value, bool):
        raise located_error(loc, 'expected true or false', value)
    return value


def check_string(value: Any, loc: FieldLocation) -> str:
    """A string."""
    if not isinstance(value, str):
        raise located_error(loc, 'expected a string', value)
    return value


def check_name(value: Any, loc: FieldLocation) -> str:
    """A name that can become a TF frame / URDF name: ``[A-Za-z_][A-Za-z0-9_]*``."""
    s = check_string(value, loc)
    if not _NAME_RE.match(s):
        raise located_error(loc, 'names must match [A-Za-z_][A-Za-z0-9_]* (they become TF/URDF names)', value)
    return s


def check_color(value: Any, loc: FieldLocation) -> tuple[int, int, int]:
    """``[r, g, b]`` with integers 0-255."""
    if not isinstance(value, list) or len(value) != 3:
        raise located_error(loc, 'expected [r, g, b] with integers 0-255', value)
    for i, c in enumerate(value):
        if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255:
            raise located_error(loc.sub(i), 'expected an integer 0-255', c)
    return (value[0], value[1], value[2])


def check_mapping(
    value: Any, loc: FieldLocation, keys: frozenset[str] | set[str], required: frozenset[str] | set[str] = frozenset()
) -> dict[str, Any]:
    """A mapping with only ``keys``, among them every key of ``required``."""
    if not isinstance(value, Mapping):
        raise located_error(loc, 'expected a mapping', value)
    unknown = sorted(str(k) for k in value if k not in keys)
    if unknown:
        raise located_error(loc.sub(unknown[0]), f'unknown key (allowed: {", ".join(sorted(keys))})')
    for key in sorted(required):
        if key not in value:
            raise located_error(loc.sub(key), 'missing required field')
    return dict(value)


def check_list(value: Any, loc: FieldLocation) -> list[Any]:
    """A list."""
    if not isinstance(value, list):
        raise located_error(loc, 'expected a list', value)
    return value


def check_entries(
    entries: list[LocatedEntry], label: str, keys: frozenset[str], required: frozenset[str]
) -> None:
    """Check the keys of every entry of a named list section and that names are unique.

    Args:
        entries: the section's merged entries.
        label: what one entry is, for messages (``'segment'``, ``'constraint set'``).
        keys: allowed keys of an entry.
        required: keys an entry must have (``name`` always is).
    """
    seen: dict[str, FieldLocation] = {}
    for it in entries:
        check_mapping(it.data, it.loc, keys, required)
        if 'name' not in it.data:
            raise located_error(it.loc.sub('name'), 'missing required field')
        n = check_name(it.data['name'], it.at('name'))
        if n in seen:
            other = seen[n]
            raise located_error(it.at('name'), f'duplicate {label} name (first at {other.file}: {other.where})', n)
        seen[n] = it.at('name')
