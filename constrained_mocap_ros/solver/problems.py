"""Synthetic solver problems for tests and benchmarks: camera rings, surface samples, noisy rays.

Deliberately independent of :mod:`constrained_mocap_ros.camera`: a distortion-free pinhole is all
that is needed to turn model points into Plücker lines with a known pixel-noise level.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import Joint, KinematicTree, Pose, exp_se3

from .data import Correspondences
from .optimizer import resolve_model

__all__ = [
    'PinholeView',
    'random_pose',
    'ring_views',
    'surface_samples',
    'synthetic_correspondences',
    'synthetic_tree',
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PinholeView:
    """A distortion-free pinhole camera (ROS optical frame: z forward, x right, y down).

    Attributes:
        camera2world: shape (4, 4).
        focal_px: focal length (px).
        width: image width (px); the principal point is the image centre.
        height: image height (px).
    """

    camera2world: FloatArray
    focal_px: float = 600.0
    width: int = 640
    height: int = 480

    @property
    def center(self) -> FloatArray:
        """Camera centre in the world (m), shape (3,)."""
        return self.camera2world[:3, 3]

    def project(self, points_world: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Pixels (N, 2) and depths (N,) (m) of world points."""
        p = np.asarray(points_world, dtype=np.float64)
        rot, t = self.camera2world[:3, :3], self.camera2world[:3, 3]
        cam = (p - t) @ rot
        z = cam[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            uv = self.focal_px * cam[:, :2] / z[:, None] + np.array([self.width, self.height]) / 2.0
        return uv, z

    def plucker_lines(self, pixels: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """World Plücker lines ``(n, m = c x n)`` through pixels (N, 2): two (N, 3) arrays."""
        uv = np.asarray(pixels, dtype=np.float64)
        xy = (uv - np.array([self.width, self.height]) / 2.0) / self.focal_px
        d = np.column_stack([xy, np.ones(len(xy))]) @ self.camera2world[:3, :3].T
        n = d / np.linalg.norm(d, axis=1, keepdims=True)
        return n, np.cross(self.center, n)


def _look_at(position: FloatArray, target: FloatArray) -> FloatArray:
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, y, z])
    out[:3, 3] = position
    return out


def ring_views(
    count: int,
    *,
    radius: float = 4.0,
    height: float = 1.6,
    target: npt.ArrayLike = (0.0, 0.0, 1.0),
    focal_px: float = 600.0,
    phase: float = 0.3,
) -> list[PinholeView]:
    """``count`` cameras on a horizontal circle (m) about the z axis, all looking at ``target``."""
    tgt = np.asarray(target, dtype=np.float64)
    views = []
    for k in range(count):
        a = phase + 2.0 * np.pi * k / count
        pos = np.array([tgt[0] + radius * np.cos(a), tgt[1] + radius * np.sin(a), height])
        views.append(PinholeView(_look_at(pos, tgt), focal_px))
    return views


def surface_samples(model_or_tree: object, rng: np.random.Generator, count: int) -> tuple[npt.NDArray[np.intp], FloatArray]:
    """``count`` random model points: on the segments' meshes (area-weighted) if it is a Model with
    meshes, else in a 4 cm tube along each segment (reference coordinates, m).

    Returns:
        segment indices (count,), reference points (count, 3).
    """
    tree, _ = resolve_model(model_or_tree, None)
    tris, tri_seg = [], []
    for s, seg in enumerate(getattr(model_or_tree, 'segments', ())):
        for mesh in seg.parts:
            if len(mesh.faces):
                tris.append(mesh.vertices[mesh.faces])
                tri_seg.append(np.full(len(mesh.faces), s))
    if tris:
        tri = np.concatenate(tris)
        seg_of = np.concatenate(tri_seg)
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        pick = rng.choice(len(tri), size=count, p=area / area.sum())
        u, v = rng.uniform(size=(2, count))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        t = tri[pick]
        pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
        return seg_of[pick].astype(np.intp), pts
    nseg = len(tree.segment_names)
    ends = []
    for s in range(nseg):
        children = [c for c in range(nseg) if tree.parents[c] == s]
        end = tree.origins[children[0]] if children else tree.origins[s] + np.array([0.0, 0.0, -0.2])
        if np.linalg.norm(end - tree.origins[s]) < 1e-3:
            end = tree.origins[s] + np.array([0.1, 0.0, 0.0])
        ends.append(end)
    seg = rng.integers(0, nseg, size=count).astype(np.intp)
    start = tree.origins[seg]
    stop = np.array(ends)[seg]
    pts = start + rng.uniform(0.1, 0.9, size=(count, 1)) * (stop - start) + rng.normal(scale=0.04, size=(count, 3))
    return seg, pts


def synthetic_correspondences(
    tree: KinematicTree,
    pose: Pose,
    segments: npt.ArrayLike,
    points: npt.ArrayLike,
    views: list[PinholeView],
    rng: np.random.Generator,
    *,
    pixel_noise: float = 0.0,
    outlier_fraction: float = 0.0,
    outlier_px: float = 80.0,
) -> tuple[Correspondences, npt.NDArray[np.intp]]:
    """Project the posed points into a random camera each, add pixel noise, back-project to lines.

    Args:
        tree: the tree.
        pose: the true pose.
        segments: shape (P,), segment of each point.
        points: shape (P, 3), reference coordinates (m).
        views: the cameras; each point goes to one of those it is in front of.
        rng: random generator.
        pixel_noise: Gaussian pixel noise sigma (px).
        outlier_fraction: fraction of points whose pixel is moved by a uniform +-outlier_px.
        outlier_px: outlier displacement bound (px).

    Returns:
        The correspondences and the camera index of each.
    """
    seg = np.asarray(segments, dtype=np.intp)
    pts = np.asarray(points, dtype=np.float64)
    world = tree.transform_points(pose, seg, pts)
    depths = np.stack([v.project(world)[1] for v in views], axis=1)
    score = rng.uniform(size=depths.shape) + (depths > 0.1)
    cam = np.argmax(score, axis=1)
    n = np.empty_like(world)
    m = np.empty_like(world)
    for k, view in enumerate(views):
        sel = cam == k
        if not np.any(sel):
            continue
        uv, _ = view.project(world[sel])
        uv = uv + rng.normal(scale=pixel_noise, size=uv.shape) if pixel_noise > 0 else uv
        if outlier_fraction > 0:
            out = rng.uniform(size=len(uv)) < outlier_fraction
            uv[out] += rng.uniform(-outlier_px, outlier_px, size=(int(out.sum()), 2))
        n[sel], m[sel] = view.plucker_lines(uv)
    return Correspondences(seg, pts, n, m), cam


def random_pose(
    tree: KinematicTree,
    rng: np.random.Generator,
    *,
    around: Pose | None = None,
    joint_sigma: float = 0.3,
    rotation_sigma: float = 0.2,
    translation_sigma: float = 0.1,
) -> Pose:
    """A random pose near ``around`` (default zero pose), joint angles inside their limits."""
    base = around if around is not None else tree.zero_pose()
    twist = np.concatenate([rng.normal(scale=rotation_sigma, size=3), rng.normal(scale=translation_sigma, size=3)])
    # Rotate about the model's current origin, not the world origin, so sigma means what it says.
    centre = base.model2world[:3, 3]
    twist[3:] -= np.cross(twist[:3], centre)
    theta = base.theta + rng.normal(scale=joint_sigma, size=tree.n_joints)
    margin = 1e-3
    theta = np.clip(theta, tree.lower + margin, tree.upper - margin)
    return Pose(exp_se3(twist) @ base.model2world, theta)


def synthetic_tree(n_joints: int, rng: np.random.Generator, *, branches: int = 5) -> KinematicTree:
    """A humanoid-like tree: a root and ``branches`` limbs of 2-3 segments, ``n_joints`` revolute joints.

    Joints cycle through x, y, z axes at each segment's start; segment lengths are 0.2-0.45 m.
    """
    names, parents, joints, origins = ['root'], [-1], [], [np.zeros(3)]
    directions = [np.array(d, dtype=np.float64) for d in
                  [(0, 0, 1), (0.2, 0, -1), (-0.2, 0, -1), (0.3, 1, 0.2), (0.3, -1, 0.2), (1, 0, 0), (-1, 0, 0)]]
    per_branch = [n_joints // branches + (1 if b < n_joints % branches else 0) for b in range(branches)]
    axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    for b, count in enumerate(per_branch):
        d = directions[b % len(directions)]
        d = d / np.linalg.norm(d)
        nseg = 3 if count >= 5 else 2 if count >= 2 else 1
        split = [count // nseg + (1 if s < count % nseg else 0) for s in range(nseg)]
        parent, start = 0, d * 0.15
        for s, nj in enumerate(split):
            index = len(names)
            names.append(f'b{b}s{s}')
            parents.append(parent)
            origins.append(start.copy())
            for a in range(nj):
                joints.append(Joint(f'b{b}s{s}j{a}', index, axes[a % 3], tuple(start), -2.5, 2.5))
            parent = index
            start = start + d * rng.uniform(0.2, 0.45)
    return KinematicTree(names, parents, joints, origins=np.array(origins))
