"""Surface shapes of segments: primitive records, their triangle meshes, and OBJ/STL mesh files.

Every shape is given in the model's reference configuration (metres). Primitives are meshed with
outward unit vertex normals and counter-clockwise faces seen from outside; they are convex, so their
meshes are flagged ``convex=True`` (the projection of a convex part is the convex hull of its
projected vertices, which the silhouette renderer exploits). Rotations are roll-pitch-yaw angles
(rad) about the fixed x, y, z axes, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, as in URDF.

The tracker projects every vertex in every iteration, so the default :class:`MeshResolution` is
moderate (the whole ``human`` model has about 3.5k vertices).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import matrix_from_rpy
from constrained_mocap_ros.safe_yaml import YamlLimits, read_file_bytes

from .errors import ModelError
from .types import Mesh

__all__ = [
    'Box',
    'Capsule',
    'Ellipsoid',
    'MeshResolution',
    'Shape',
    'TriangleMesh',
    'box_mesh',
    'capsule_mesh',
    'ellipsoid_mesh',
    'mesh_from_triangles',
    'mesh_shape',
    'merge_meshes',
    'read_mesh_file',
    'read_obj',
    'read_stl',
    'shape_center',
    'write_stl',
]

FloatArray = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]

# Vertices closer than this (m) are merged when an STL file (which repeats every vertex per
# triangle) is turned into an indexed mesh.
STL_MERGE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class MeshResolution:
    """How finely primitives are meshed.

    Attributes:
        around: vertices around a capsule's or ellipsoid's axis (>= 3).
        rings: latitude rings of a capsule (split between its two caps) or ellipsoid,
            poles not counted (>= 2).
        box_step: largest edge length (m) of the grid on a box face (> 0).
    """

    around: int = 16
    rings: int = 12
    box_step: float = 0.05

    def __post_init__(self) -> None:
        if self.around < 3 or self.rings < 2 or not self.box_step > 0:
            msg = f'invalid mesh resolution {self}: needs around >= 3, rings >= 2, box_step > 0'
            raise ModelError(msg)


@dataclass(frozen=True)
class Capsule:
    """A cylinder of ``radius`` from ``p0`` to ``p1`` closed by two half spheres (m)."""

    p0: Vec3
    p1: Vec3
    radius: float


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid with semi-axes ``radii`` (m) along its own x, y, z, turned by ``rpy`` (rad)."""

    center: Vec3
    radii: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Box:
    """A box with edge lengths ``size`` (m) along its own x, y, z, turned by ``rpy`` (rad)."""

    center: Vec3
    size: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TriangleMesh:
    """A mesh from a file or given inline, already scaled, turned and shifted into place.

    Attributes:
        mesh: the mesh in reference coordinates.
        file: the file it was read from ('' if given inline).
    """

    mesh: Mesh = field(repr=False)
    file: str = ''


Shape = Union[Capsule, Ellipsoid, Box, TriangleMesh]


# ----------------------------------------------------------------------------- helpers
def _orthonormal_frame(axis: FloatArray) -> FloatArray:
    """Columns u, w, e with e = axis (unit) and u x w = e."""
    e = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, e)
    u /= np.linalg.norm(u)
    w = np.cross(e, u)
    return np.column_stack([u, w, e])


def _latlong_faces(n_rings: int, around: int) -> npt.NDArray[np.int64]:
    """Faces of a closed latitude-longitude grid: vertex 0 the bottom pole, then ``n_rings`` rings
    of ``around`` vertices from bottom to top, then the top pole. Counter-clockwise from outside
    when the grid's frame (u, w, e) is right-handed and rings go from -e to +e."""
    faces = []
    k = np.arange(around)
    k1 = (k + 1) % around
    bottom, top = 0, 1 + n_rings * around
    first = 1
    faces.append(np.column_stack([np.full(around, bottom), first + k1, first + k]))
    for i in range(n_rings - 1):
        a = 1 + i * around + k
        b = 1 + i * around + k1
        c = 1 + (i + 1) * around + k1
        d = 1 + (i + 1) * around + k
        faces.append(np.column_stack([a, b, c]))
        faces.append(np.column_stack([a, c, d]))
    last = 1 + (n_rings - 1) * around
    faces.append(np.column_stack([np.full(around, top), last + k, last + k1]))
    return np.concatenate(faces).astype(np.int64)


# ---------------------------------------------------------------------------- primitives
def capsule_mesh(capsule: Capsule, resolution: MeshResolution | None = None) -> Mesh:
    """Triangle mesh of a capsule; a zero-length capsule becomes a sphere."""
    res = resolution or MeshResolution()
    p0 = np.asarray(capsule.p0, dtype=np.float64)
    p1 = np.asarray(capsule.p1, dtype=np.float64)
    r = float(capsule.radius)
    axis = p1 - p0
    if np.linalg.norm(axis) < 1e-12:
        # The two equators would coincide (zero-area faces): mesh a sphere instead.
        return ellipsoid_mesh(Ellipsoid(capsule.p0, (r, r, r)), res)
    frame = _orthonormal_frame(axis)
    m = max(1, res.rings // 2)
    # Latitudes of each cap's rings, the equators included; the bottom cap sits on p0, the top on p1.
    lat_bottom = -np.pi / 2 + np.arange(1, m + 1) * (np.pi / 2) / m
    lat_top = np.arange(0, m) * (np.pi / 2) / m
    lats = np.concatenate([lat_bottom, lat_top])
    centers = np.concatenate([np.repeat(p0[None], m, 0), np.repeat(p1[None], m, 0)])
    alpha = 2 * np.pi * np.arange(res.around) / res.around
    local = np.stack(
        [
            np.cos(lats)[:, None] * np.cos(alpha)[None],
            np.cos(lats)[:, None] * np.sin(alpha)[None],
            np.repeat(np.sin(lats)[:, None], res.around, 1),
        ],
        axis=-1,
    )  # (rings, around, 3) unit directions in the frame
    dirs = local.reshape(-1, 3) @ frame.T
    ring_centers = np.repeat(centers, res.around, 0)
    normals = np.concatenate([-frame[:, 2][None], dirs, frame[:, 2][None]])
    vertices = np.concatenate([(p0 - r * frame[:, 2])[None], ring_centers + r * dirs, (p1 + r * frame[:, 2])[None]])
    faces = _latlong_faces(2 * m, res.around)
    return Mesh(vertices, faces, normals, convex=True)


def ellipsoid_mesh(ellipsoid: Ellipsoid, resolution: MeshResolution | None = None) -> Mesh:
    """Triangle mesh of an ellipsoid with exact surface normals at the vertices."""
    res = resolution or MeshResolution()
    rot = matrix_from_rpy(ellipsoid.rpy)
    c = np.asarray(ellipsoid.center, dtype=np.float64)
    radii = np.asarray(ellipsoid.radii, dtype=np.float64)
    lats = -np.pi / 2 + np.arange(1, res.rings + 1) * np.pi / (res.rings + 1)
    alpha = 2 * np.pi * np.arange(res.around) / res.around
    unit = np.stack(
        [
            np.cos(lats)[:, None] * np.cos(alpha)[None],
            np.cos(lats)[:, None] * np.sin(alpha)[None],
            np.repeat(np.sin(lats)[:, None], res.around, 1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    unit = np.concatenate([[[0.0, 0.0, -1.0]], unit, [[0.0, 0.0, 1.0]]])
    vertices = c + (unit * radii) @ rot.T
    # The gradient of sum((x_i / r_i)^2) is along x_i / r_i^2 = u_i / r_i (local coordinates).
    normals = (unit / radii) @ rot.T
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Mesh(vertices, _latlong_faces(res.rings, res.around), normals, convex=True)


def box_mesh(box: Box, resolution: MeshResolution | None = None) -> Mesh:
    """Triangle mesh of a box: each face its own grid, with the face normal at its vertices
    (vertices on edges are repeated per face, so the edges stay sharp)."""
    res = resolution or MeshResolution()
    rot = matrix_from_rpy(box.rpy)
    c = np.asarray(box.center, dtype=np.float64)
    half = np.asarray(box.size, dtype=np.float64) / 2.0
    vertices, normals, faces = [], [], []
    offset = 0
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            # Tangents t1, t2 with t1 x t2 = n.
            a1, a2 = (axis + 1) % 3, (axis + 2) % 3
            t1, t2 = np.zeros(3), np.zeros(3)
            t1[a1] = 1.0
            t2[a2] = sign
            len1, len2 = 2 * half[a1], 2 * half[a2]
            n1 = max(1, math.ceil(len1 / res.box_step - 1e-9))
            n2 = max(1, math.ceil(len2 / res.box_step - 1e-9))
            s = np.linspace(-1.0, 1.0, n1 + 1)
            t = np.linspace(-1.0, 1.0, n2 + 1)
            ss, tt = np.meshgrid(s, t, indexing='ij')
            pts = (
                n * half[axis]
                + ss.reshape(-1, 1) * t1 * half[a1]
                + tt.reshape(-1, 1) * t2 * half[a2]
            )
            vertices.append(pts)
            normals.append(np.repeat(n[None], len(pts), 0))
            i, j = np.meshgrid(np.arange(n1), np.arange(n2), indexing='ij')
            i, j = i.ravel(), j.ravel()
            a = offset + i * (n2 + 1) + j
            b = offset + (i + 1) * (n2 + 1) + j
            cc = offset + (i + 1) * (n2 + 1) + j + 1
            d = offset + i * (n2 + 1) + j + 1
            faces.append(np.column_stack([a, b, cc]))
            faces.append(np.column_stack([a, cc, d]))
            offset += len(pts)
    v = np.concatenate(vertices) @ rot.T + c
    nrm = np.concatenate(normals) @ rot.T
    return Mesh(v, np.concatenate(faces).astype(np.int64), nrm, convex=True)


def mesh_from_triangles(
    vertices: npt.ArrayLike, faces: npt.ArrayLike, *, convex: bool = False, source: str = '<mesh>'
) -> Mesh:
    """Indexed mesh with area-weighted vertex normals; unused vertices and degenerate faces dropped.

    Args:
        vertices: shape (V, 3), metres.
        faces: shape (F, 3), vertex indices, counter-clockwise seen from outside.
        convex: whether the surface is convex.
        source: named in error messages.

    Raises:
        ModelError: bad shapes, indices out of range, or no non-degenerate face.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        msg = f'{source}: vertices must have shape (V, 3), got {v.shape}'
        raise ModelError(msg)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
        msg = f'{source}: faces must be integer triples, got shape {f.shape} dtype {f.dtype}'
        raise ModelError(msg)
    if f.min() < 0 or f.max() >= len(v):
        msg = f'{source}: face index out of range 0..{len(v) - 1} (got {f.min()}..{f.max()})'
        raise ModelError(msg)
    if not np.all(np.isfinite(v)):
        msg = f'{source}: vertices contain NaN or infinity'
        raise ModelError(msg)
    f = f.astype(np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    keep = area2 > 1e-18
    if not keep.any():
        msg = f'{source}: every face is degenerate (zero area)'
        raise ModelError(msg)
    f, cross = f[keep], cross[keep]
    used, f = np.unique(f, return_inverse=True)
    f = f.reshape(-1, 3)
    v = v[used]
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, f[:, k], cross)  # |cross| = 2 * area: area weighting
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return Mesh(v, f, normals, convex=convex)


# ----------------------------------------------------------------------------- mesh files
# Size bound of one OBJ/STL file: 1.3 M binary STL triangles, far more than a tracker mesh needs.
MESH_FILE_LIMITS = YamlLimits(max_bytes=64 * 1024 * 1024)


def read_obj(path: str | Path) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Vertices and triangles of a Wavefront OBJ file (``v`` and ``f`` lines; polygons are fanned).

    Returns:
        vertices (V, 3) and faces (F, 3), zero-based.

    Raises:
        ModelError: unreadable file or malformed line (named with its line number).
    """
    p = Path(path)
    lines = read_file_bytes(p, what='mesh file', error=ModelError, limits=MESH_FILE_LIMITS).decode(
        'utf-8', errors='replace').splitlines()
    vertices: list[list[float]] = []
    faces: list[list[int]] = []
    for lineno, line in enumerate(lines, start=1):
        tokens = line.split('#', 1)[0].split()
        if not tokens:
            continue
        try:
            if tokens[0] == 'v':
                vertices.append([float(x) for x in tokens[1:4]])
                if len(vertices[-1]) != 3:
                    raise ValueError('a vertex needs 3 coordinates')
            elif tokens[0] == 'f':
                idx = []
                for tok in tokens[1:]:
                    i = int(tok.split('/')[0])
                    idx.append(i - 1 if i > 0 else len(vertices) + i)  # OBJ: 1-based, negative = relative
                if len(idx) < 3:
                    raise ValueError('a face needs at least 3 vertices')
                faces.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
        except ValueError as err:
            # Neither the line nor float()'s message (which quotes the token) is echoed: a file that
            # is not a mesh (a model naming another file) must not show up in the error.
            why = str(err) if str(err).startswith(('a vertex', 'a face')) else 'expected v x y z or f i j k ...'
            msg = f'{p}:{lineno}: malformed OBJ line: {why}'
            raise ModelError(msg) from err
    if not vertices or not faces:
        msg = f'{p}: OBJ file has no vertices or no faces'
        raise ModelError(msg)
    return np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)


def read_stl(path: str | Path) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Vertices and triangles of an STL file, binary or ASCII; shared corners are merged.

    Returns:
        vertices (V, 3) and faces (F, 3), zero-based.

    Raises:
        ModelError: unreadable or malformed file.
    """
    p = Path(path)
    data = read_file_bytes(p, what='mesh file', error=ModelError, limits=MESH_FILE_LIMITS)
    # Binary STL: 80-byte header, uint32 count, 50 bytes per triangle. ASCII files may also start
    # with 'solid', so the size decides.
    if len(data) >= 84 and len(data) == 84 + 50 * struct.unpack('<I', data[80:84])[0]:
        count = struct.unpack('<I', data[80:84])[0]
        record = np.dtype([('normal', '<f4', 3), ('v', '<f4', (3, 3)), ('attr', '<u2')])
        tris = np.frombuffer(data, dtype=record, count=count, offset=84)['v'].astype(np.float64)
    else:
        text = data.decode('utf-8', errors='replace')
        coords = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            tokens = line.split()
            if tokens and tokens[0] == 'vertex':
                try:
                    coords.append([float(x) for x in tokens[1:4]])
                except ValueError as err:
                    msg = f'{p}:{lineno}: malformed STL vertex line (expected: vertex x y z)'
                    raise ModelError(msg) from err
        if not coords or len(coords) % 3:
            msg = f'{p}: neither a binary STL nor an ASCII STL with whole triangles ({len(coords)} vertices)'
            raise ModelError(msg)
        tris = np.array(coords, dtype=np.float64).reshape(-1, 3, 3)
    if len(tris) == 0:
        msg = f'{p}: STL file has no triangles'
        raise ModelError(msg)
    flat = tris.reshape(-1, 3)
    keys = np.round(flat / STL_MERGE_TOLERANCE).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return flat[first], inverse.reshape(-1, 3).astype(np.int64)


def read_mesh_file(path: str | Path) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Read an ``.obj`` or ``.stl`` file (by suffix, case-insensitive)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == '.obj':
        return read_obj(p)
    if suffix == '.stl':
        return read_stl(p)
    msg = f'{p}: unsupported mesh file type {p.suffix!r} (use .obj or .stl)'
    raise ModelError(msg)


def write_stl(path: str | Path, mesh: Mesh, *, offset: npt.ArrayLike = (0.0, 0.0, 0.0)) -> Path:
    """Write a mesh as binary STL, vertices shifted by ``-offset`` (e.g. into a link frame).

    Args:
        path: output file.
        mesh: the mesh.
        offset: shape (3,), subtracted from every vertex (m).

    Returns:
        The path written.
    """
    p = Path(path)
    v = mesh.vertices - np.asarray(offset, dtype=np.float64)
    tris = v[mesh.faces]
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    record = np.dtype([('normal', '<f4', 3), ('v', '<f4', (3, 3)), ('attr', '<u2')])
    out = np.zeros(len(tris), dtype=record)
    out['normal'] = n
    out['v'] = tris
    header = b'constrained_mocap_ros mesh'.ljust(80, b' ')
    p.write_bytes(header + struct.pack('<I', len(tris)) + out.tobytes())
    return p


# ------------------------------------------------------------------------------- dispatch
def mesh_shape(shape: Shape, resolution: MeshResolution | None = None) -> Mesh:
    """Triangle mesh of any shape."""
    if isinstance(shape, Capsule):
        return capsule_mesh(shape, resolution)
    if isinstance(shape, Ellipsoid):
        return ellipsoid_mesh(shape, resolution)
    if isinstance(shape, Box):
        return box_mesh(shape, resolution)
    if isinstance(shape, TriangleMesh):
        return shape.mesh
    msg = f'not a shape: {shape!r}'
    raise ModelError(msg)


def shape_center(shape: Shape) -> FloatArray:
    """A representative centre (m): capsule midpoint, ellipsoid/box centre, mesh vertex mean."""
    if isinstance(shape, Capsule):
        return (np.asarray(shape.p0, dtype=np.float64) + np.asarray(shape.p1, dtype=np.float64)) / 2
    if isinstance(shape, (Ellipsoid, Box)):
        return np.asarray(shape.center, dtype=np.float64)
    return shape.mesh.vertices.mean(axis=0)


def merge_meshes(meshes: tuple[Mesh, ...] | list[Mesh]) -> Mesh:
    """One mesh holding all parts (convex only if it is a single convex part)."""
    if not meshes:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)), convex=False)
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]).astype(np.int64),
        np.concatenate([m.normals for m in meshes]),
        convex=len(meshes) == 1 and meshes[0].convex,
    )
