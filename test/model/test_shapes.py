"""Primitive meshing (closed, outward, right volume), mesh files (OBJ, STL ASCII/binary)."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import matrix_from_rpy
from constrained_mocap_ros.model import (
    Box,
    Capsule,
    Ellipsoid,
    MeshResolution,
    ModelError,
    load_model,
    mesh_shape,
    read_mesh_file,
    write_stl,
)
from constrained_mocap_ros.model.shapes import mesh_from_triangles

PRIMITIVES = [
    (Capsule((0.1, -0.2, 0.3), (0.4, 0.1, -0.2), 0.05), np.array([0.25, -0.05, 0.05])),
    (Capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1), np.zeros(3)),  # a sphere
    (Ellipsoid((1.0, 2.0, 3.0), (0.1, 0.2, 0.3), (0.3, -0.2, 1.0)), np.array([1.0, 2.0, 3.0])),
    (Box((0.5, 0.0, 1.0), (0.26, 0.1, 0.08), (0.2, 0.4, -0.3)), np.array([0.5, 0.0, 1.0])),
    (Box((0.0, 0.0, 0.0), (1.55, 0.25, 0.02)), np.zeros(3)),  # a snowboard
]


def _volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume by the divergence theorem: positive iff the faces wind outward."""
    t = vertices[faces]
    return float(np.einsum('ij,ij->i', t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _exact_volume(shape) -> float:
    if isinstance(shape, Capsule):
        length = np.linalg.norm(np.subtract(shape.p1, shape.p0))
        return np.pi * shape.radius**2 * length + 4.0 / 3.0 * np.pi * shape.radius**3
    if isinstance(shape, Ellipsoid):
        return 4.0 / 3.0 * np.pi * float(np.prod(shape.radii))
    return float(np.prod(shape.size))


@pytest.mark.parametrize(('shape', 'center'), PRIMITIVES)
def test_primitive_meshes_are_closed_outward_and_convex(shape, center: np.ndarray) -> None:
    mesh = mesh_shape(shape)
    v, f, n = mesh.vertices, mesh.faces, mesh.normals
    assert mesh.convex
    assert v.shape == n.shape and f.shape[1] == 3 and f.min() >= 0 and f.max() < len(v)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    # Outward: vertex normals and face normals point away from the centre of the solid.
    assert np.all(np.einsum('ij,ij->i', n, v - center) > 0)
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(np.einsum('ij,ij->i', face_n, v[f].mean(axis=1) - center) > 0)
    # Closed: the signed volume is positive and close to the solid's (inscribed polyhedron).
    vol, exact = _volume(v, f), _exact_volume(shape)
    assert 0.9 * exact < vol <= exact * (1 + 1e-9)
    # Boxes repeat their edge vertices per face (sharp edges), so only the volume shows they are closed.
    if not isinstance(shape, Box):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert np.all(counts == 2)  # watertight: each edge shared by exactly two faces


def test_ellipsoid_normals_are_surface_gradients() -> None:
    shape = Ellipsoid((0.0, 0.0, 0.0), (0.1, 0.2, 0.4), (0.5, 0.1, -0.7))
    mesh = mesh_shape(shape)
    local = mesh.vertices @ matrix_from_rpy(shape.rpy)  # rows: R^T x
    np.testing.assert_allclose(np.sum((local / shape.radii) ** 2, axis=1), 1.0, atol=1e-12)
    grad = (local / np.square(shape.radii)) @ matrix_from_rpy(shape.rpy).T
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(mesh.normals, grad, atol=1e-12)


def test_resolution_option() -> None:
    capsule = Capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.3), 0.05)
    coarse = mesh_shape(capsule, MeshResolution(around=8, rings=4))
    fine = mesh_shape(capsule, MeshResolution(around=24, rings=16))
    assert len(coarse.vertices) == 8 * 4 + 2 and len(fine.vertices) == 24 * 16 + 2
    box = Box((0.0, 0.0, 0.0), (1.0, 0.2, 0.1))
    assert len(mesh_shape(box, MeshResolution(box_step=0.5)).vertices) < len(mesh_shape(box).vertices)
    with pytest.raises(ModelError, match='around >= 3'):
        MeshResolution(around=2)
    lean = load_model('human', resolution=MeshResolution(around=8, rings=6, box_step=0.1))
    default = load_model('human')
    count = lambda m: sum(len(p.vertices) for s in m.segments for p in s.parts)  # noqa: E731
    assert count(lean) < count(default) / 2


def _cube() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    return v, faces


def test_obj_reader(tmp_path: Path) -> None:
    v, _ = _cube()
    lines = [f'v {x} {y} {z}' for x, y, z in v]
    # Quads with the v/vt/vn syntax, one with negative (relative) indices; a comment.
    lines += ['# cube', 'f 1/1/1 2/2/2 4/4/4 3/3/3', 'f 5//1 7//1 8//1 6//1', 'f -8 -4 -3 -7',
              'f 3 4 8 7', 'f 1 3 7 5', 'f 2 6 8 4']
    p = tmp_path / 'cube.obj'
    p.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    verts, faces = read_mesh_file(p)
    assert len(verts) == 8 and len(faces) == 12
    mesh = mesh_from_triangles(verts, faces)
    assert np.isclose(_volume(mesh.vertices, mesh.faces), 1.0)
    assert np.all(np.einsum('ij,ij->i', mesh.normals, mesh.vertices - 0.5) > 0)
    bad = tmp_path / 'bad.obj'
    bad.write_text('v 0 0\n', encoding='utf-8')
    with pytest.raises(ModelError, match=r'bad\.obj:1: malformed OBJ line'):
        read_mesh_file(bad)


def test_stl_binary_and_ascii_round_trip(tmp_path: Path) -> None:
    v, f = _cube()
    mesh = mesh_from_triangles(v, f, convex=True)
    binary = write_stl(tmp_path / 'cube.stl', mesh, offset=(0.5, 0.5, 0.5))
    assert binary.stat().st_size == 84 + 50 * 12
    verts, faces = read_mesh_file(binary)
    assert len(verts) == 8  # shared corners merged
    np.testing.assert_allclose(_volume(verts, faces), 1.0, rtol=1e-6)
    np.testing.assert_allclose(verts.mean(axis=0), 0.0, atol=1e-7)
    tris = (v - 0.5)[f]
    text = ['solid cube']
    for t in tris:
        text += ['facet normal 0 0 0', ' outer loop', *[f'  vertex {x} {y} {z}' for x, y, z in t], ' endloop', 'endfacet']
    text.append('endsolid cube')
    ascii_file = tmp_path / 'cube_ascii.stl'
    ascii_file.write_text('\n'.join(text) + '\n', encoding='utf-8')
    verts2, faces2 = read_mesh_file(ascii_file)
    np.testing.assert_allclose(_volume(verts2, faces2), 1.0)
    with pytest.raises(ModelError, match="unsupported mesh file type '.ply'"):
        read_mesh_file(tmp_path / 'x.ply')
    header = b'solid but binary'.ljust(80, b' ')
    odd = tmp_path / 'odd.stl'
    odd.write_bytes(header + struct.pack('<I', 5))  # claims 5 triangles, has none
    with pytest.raises(ModelError, match='neither a binary STL nor an ASCII STL'):
        read_mesh_file(odd)
