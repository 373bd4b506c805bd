"""Shape entries of segments and world objects: checked, turned into shape records and meshed.

``{type: capsule | ellipsoid | box | mesh, ...}`` (keys: :data:`.schema.SHAPE_KEYS`); a mesh comes
from a file (``.obj``/``.stl``, relative to the model file) or inline ``vertices``/``faces``, and
is scaled, turned (``rpy``) and shifted (``offset``) into place here.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from constrained_mocap_ros import paths
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.kinematics import matrix_from_rpy

from .errors import ModelError
from .schema import (
    SHAPE_KEYS,
    FieldLocation,
    check_boolean,
    check_mapping,
    check_number,
    check_string,
    check_vec3,
    located_error,
)
from .shapes import (Box, Capsule, Ellipsoid, MeshResolution, Shape, TriangleMesh, mesh_from_triangles, mesh_shape,
                     read_mesh_file)
from .types import Mesh

__all__ = ['MAX_SHAPE_EXTENT_M', 'build_shape']

#: Largest box size, ellipsoid radius, capsule radius or length (m). Gear is a few metres at most;
#: the bound keeps a typo (``1.0e+9``) from meshing a box face into 10^19 grid cells.
MAX_SHAPE_EXTENT_M = 100.0


def build_shape(raw: Any, loc: FieldLocation, resolution: MeshResolution) -> tuple[Shape, dict[str, Any], Mesh]:
    """Check and mesh one shape entry.

    Args:
        raw: the entry.
        loc: its location.
        resolution: primitive meshing resolution.

    Returns:
        The shape record, its resolved (self-contained: mesh files inlined) entry, its mesh.

    Raises:
        ModelError: naming the entry's field.
    """
    if not isinstance(raw, Mapping):
        raise located_error(loc, 'expected a mapping with a type', raw)
    kind = raw.get('type')
    if not isinstance(kind, str) or kind not in SHAPE_KEYS:
        raise located_error(loc.sub('type'), f'unknown shape type (known: {", ".join(SHAPE_KEYS)})', kind)
    required, optional = SHAPE_KEYS[kind]
    d = check_mapping(raw, loc, {'type', *required, *optional}, required)
    if kind == 'capsule':
        shape: Shape = Capsule(check_vec3(d['p0'], loc.sub('p0')), check_vec3(d['p1'], loc.sub('p1')),
                               check_number(d['radius'], loc.sub('radius'), positive=True))
        if not shape.radius <= MAX_SHAPE_EXTENT_M:
            raise located_error(loc.sub('radius'), f'must be <= {MAX_SHAPE_EXTENT_M} m', shape.radius)
        if not math.dist(shape.p0, shape.p1) <= MAX_SHAPE_EXTENT_M:
            raise located_error(loc.sub('p1'), f'capsule longer than {MAX_SHAPE_EXTENT_M} m', shape.p1)
        flat = {'type': kind, 'p0': list(shape.p0), 'p1': list(shape.p1), 'radius': shape.radius}
    elif kind in ('ellipsoid', 'box'):
        extent_key = 'radii' if kind == 'ellipsoid' else 'size'
        extent = check_vec3(d[extent_key], loc.sub(extent_key))
        for i, e in enumerate(extent):
            if not 0 < e <= MAX_SHAPE_EXTENT_M:
                raise located_error(loc.sub(extent_key).sub(i), f'must be > 0 and <= {MAX_SHAPE_EXTENT_M} m', e)
        rpy = check_vec3(d.get('rpy', [0.0, 0.0, 0.0]), loc.sub('rpy'))
        center = check_vec3(d['center'], loc.sub('center'))
        shape = Ellipsoid(center, extent, rpy) if kind == 'ellipsoid' else Box(center, extent, rpy)
        flat = {'type': kind, 'center': list(center), extent_key: list(extent), 'rpy': list(rpy)}
    else:
        shape, flat = _triangle_mesh(d, loc)
    try:
        mesh = mesh_shape(shape, resolution)
    except ModelError as err:
        raise located_error(loc, str(err)) from err
    return shape, flat, mesh


def _check_mesh_inside(path: Path, base_dir: Path | None, loc: FieldLocation, ref: str) -> None:
    """A mesh file must lie under the model file's directory or the package's shipped ``config/``.

    As for ``include`` (resolve.py): without this, ``file: ../../etc/x.obj`` or an absolute path in
    a model from a bag would read any file the user can read. Checked before the file is looked
    at (symlinks resolved), so the error tells nothing about what exists outside.
    """
    roots = [base_dir.resolve()] if base_dir is not None else []
    try:
        roots.append((paths.share_dir() / 'config').resolve())
    except MocapError:
        pass
    if not any(path.resolve().is_relative_to(root) for root in roots):
        where = ' or '.join(str(r) for r in roots)
        raise located_error(loc, f'mesh file lies outside {where}; copy it next to the model file', ref)


def _triangle_mesh(d: dict[str, Any], loc: FieldLocation) -> tuple[TriangleMesh, dict[str, Any]]:
    """A ``type: mesh`` entry: read or take the triangles, place them, inline them in the entry."""
    has_file = 'file' in d
    if has_file == ('vertices' in d or 'faces' in d):
        raise located_error(loc, 'a mesh needs either file, or vertices and faces')
    if has_file:
        fname = check_string(d['file'], loc.sub('file'))
        p = Path(fname)
        if not p.is_absolute() and loc.base_dir is not None:
            p = loc.base_dir / p
        _check_mesh_inside(p, loc.base_dir, loc.sub('file'), fname)
        if not p.is_file():
            raise located_error(loc.sub('file'), f'mesh file not found ({p})', fname)
        try:
            vertices, faces = read_mesh_file(p)
        except ModelError as err:
            raise located_error(loc.sub('file'), str(err), fname) from err
        source = str(p)
    else:
        for key in ('vertices', 'faces'):
            if key not in d:
                raise located_error(loc.sub(key), 'missing required field')
        try:
            vertices = np.array(d['vertices'], dtype=np.float64)
            faces = np.array(d['faces'], dtype=np.int64)
        except (TypeError, ValueError) as err:
            raise located_error(loc, f'vertices/faces must be lists of number triples: {err}') from err
        source = ''
    scale_raw = d.get('scale', 1.0)
    if isinstance(scale_raw, list):
        scale = np.array(check_vec3(scale_raw, loc.sub('scale')))
        if not np.all(scale > 0):
            raise located_error(loc.sub('scale'), 'must be > 0', scale_raw)
    else:
        scale = np.full(3, check_number(scale_raw, loc.sub('scale'), positive=True))
    rpy = check_vec3(d.get('rpy', [0.0, 0.0, 0.0]), loc.sub('rpy'))
    offset = check_vec3(d.get('offset', [0.0, 0.0, 0.0]), loc.sub('offset'))
    convex = check_boolean(d.get('convex', False), loc.sub('convex'))
    if vertices.ndim != 2 or vertices.shape[1:] != (3,):
        raise located_error(loc.sub('vertices'), f'expected shape (V, 3), got {vertices.shape}')
    placed = (vertices * scale) @ matrix_from_rpy(rpy).T + np.asarray(offset)
    try:
        mesh = mesh_from_triangles(placed, faces, convex=convex, source=source or loc.where)
    except ModelError as err:
        raise located_error(loc, str(err)) from err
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
