"""Fixtures of the region tests: a small three-segment model of ellipsoids and a simple renderer."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.camera import Camera, look_at
from constrained_mocap_ros.kinematics import Joint, KinematicTree, Pose
from constrained_mocap_ros.model.types import ConstraintSet, Mesh, Model, PointPair, Segment


def ellipsoid(center, radii, n_u: int = 16, n_v: int = 9) -> Mesh:
    """A UV-ellipsoid mesh (convex)."""
    center = np.asarray(center, float)
    radii = np.asarray(radii, float)
    verts = [center + radii * [0, 0, -1]]
    for i in range(1, n_v - 1):
        phi = -np.pi / 2 + np.pi * i / (n_v - 1)
        for j in range(n_u):
            lam = 2 * np.pi * j / n_u
            verts.append(center + radii * [np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)])
    verts.append(center + radii * [0, 0, 1])
    verts = np.array(verts)
    faces = []
    for j in range(n_u):
        faces.append([0, 1 + (j + 1) % n_u, 1 + j])
    for i in range(n_v - 3):
        for j in range(n_u):
            a, b = 1 + i * n_u + j, 1 + i * n_u + (j + 1) % n_u
            faces += [[a, b, b + n_u], [a, b + n_u, a + n_u]]
    top = len(verts) - 1
    base = 1 + (n_v - 3) * n_u
    for j in range(n_u):
        faces.append([top, base + j, base + (j + 1) % n_u])
    normals = (verts - center) / radii**2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Mesh(verts, np.array(faces, np.int64), normals, True)


def make_model() -> Model:
    """Torso (root) with an upper arm (two joints) and a forearm; the hand is constrained to a world point."""
    segments = (
        Segment('torso', None, (ellipsoid([0, 0, 1.0], [0.15, 0.1, 0.3]),), (200, 40, 40)),
        Segment('upper_arm', 'torso', (ellipsoid([0.3, 0, 1.2], [0.15, 0.05, 0.05]),), (40, 200, 40)),
        Segment('forearm', 'upper_arm', (ellipsoid([0.6, 0, 1.2], [0.15, 0.04, 0.04]),), (40, 40, 220)),
    )
    joints = (
        Joint('shoulder_y', 1, (0, 1, 0), (0.15, 0, 1.2)),
        Joint('shoulder_z', 1, (0, 0, 1), (0.15, 0, 1.2)),
        Joint('elbow', 2, (0, 1, 0), (0.45, 0, 1.2)),
    )
    tree = KinematicTree([s.name for s in segments], [-1, 0, 1], joints)
    hand = ConstraintSet('hand_bar', 'point_world', 50.0, (PointPair(2, (0.75, 0, 1.2), -1, (0.75, 0, 1.2)),))
    return Model('testbot', 'test fixture', segments, tree, (hand,), tree.zero_pose())


def make_cameras(width: int = 160, height: int = 120, n: int = 3) -> list[Camera]:
    cams = []
    for i in range(n):
        ang = np.pi / 2 + (i - (n - 1) / 2) * 0.9
        pos = np.array([0.3 + 3.0 * np.cos(ang), -3.0 * np.sin(ang) - 0.0, 1.4])
        pos = np.array([0.3 + 3.0 * np.cos(ang), -3.0 * np.sin(ang), 1.5])
        c2w = look_at(pos, [0.3, 0.0, 1.1])
        f = 1.1 * width
        K = [[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1]]
        cams.append(Camera(f'cam{i}', width, height, K, camera2world=c2w))
    return cams


def render(model: Model, camera: Camera, pose: Pose, rng: np.random.Generator | None = None) -> np.ndarray:
    """Filled triangles, painter's order per part, on a two-tone background; RGB uint8."""
    img = np.zeros((camera.height, camera.width, 3), np.uint8)
    img[:, :] = (90, 110, 90)
    img[:, : camera.width // 3] = (120, 120, 70)
    seg2world = model.tree.segment_transforms(pose)
    items = []
    for s, seg in enumerate(model.segments):
        for mesh in seg.parts:
            w = mesh.vertices @ seg2world[s, :3, :3].T + seg2world[s, :3, 3]
            proj = camera.project_with_depth(w)
            items.append((proj.depth.mean(), proj.pixels, mesh.faces, seg.color))
    for _, pix, faces, color in sorted(items, key=lambda t: -t[0]):
        tris = np.round(pix[faces] * 4).astype(np.int32)
        cv2.fillPoly(img, list(tris), color, cv2.LINE_8, 2)
    if rng is not None:
        img = np.clip(img + rng.normal(0, 4, img.shape), 0, 255).astype(np.uint8)
    return img


@pytest.fixture
def model() -> Model:
    return make_model()


@pytest.fixture
def cameras() -> list[Camera]:
    return make_cameras()
