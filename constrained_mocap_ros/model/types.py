"""Records of a body + gear model: segments with surface meshes, the kinematic tree, constraint sets.

All coordinates are metres in the model's reference configuration (zero joint angles, identity
root motion), except the world points of point-to-world constraints, which are in the world frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from constrained_mocap_ros.kinematics import KinematicTree, Pose

if TYPE_CHECKING:
    from .shapes import Shape

__all__ = [
    'CONSTRAINT_KINDS',
    'ConstraintSet',
    'Mesh',
    'Model',
    'PointPair',
    'Segment',
]

FloatArray = npt.NDArray[np.float64]

#: Constraint kinds the solver implements. The file format reserves 'point_plane', 'point_circle'
#: and 'fixed_distance' (unknown but fixed distance) for later; loading one of those is an error.
CONSTRAINT_KINDS = ('point_point', 'point_world')


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: shape (V, 3), metres.
        faces: shape (F, 3), vertex indices, counter-clockwise seen from outside.
        normals: shape (V, 3), unit outward vertex normals.
        convex: True if the mesh is the surface of a convex solid (its projection is the convex
            hull of its projected vertices).
    """

    vertices: FloatArray
    faces: npt.NDArray[np.int64]
    normals: FloatArray
    convex: bool = False


@dataclass(frozen=True)
class Segment:
    """A rigid body part or piece of gear.

    Attributes:
        name: unique name; also its TF frame and URDF link name.
        parent: parent segment name, None for the root.
        parts: the segment's surface, one mesh per primitive or mesh file (convex parts flagged).
        color: RGB, 0-255, for the synthetic renderer and overlays.
        gear: True for sports gear (board, pedals, crank), False for the athlete's body.
        shapes: the shape records the parts were meshed from, one per part
            (:mod:`constrained_mocap_ros.model.shapes`: Capsule, Ellipsoid, Box, TriangleMesh);
            empty for segments built in code from meshes only. Used by the URDF export.
    """

    name: str
    parent: str | None
    parts: tuple[Mesh, ...]
    color: tuple[int, int, int] = (128, 128, 128)
    gear: bool = False
    shapes: tuple[Shape, ...] = field(default=(), repr=False)


@dataclass(frozen=True)
class PointPair:
    """One point-point correspondence of a constraint set.

    Attributes:
        segment_a: index of the segment carrying ``point_a``.
        point_a: shape (3,), reference-configuration coordinates on segment_a.
        segment_b: index of the segment carrying ``point_b``, or -1 when ``point_b`` is fixed in the world.
        point_b: shape (3,), reference coordinates on segment_b, or world coordinates if segment_b is -1.
    """

    segment_a: int
    point_a: tuple[float, float, float]
    segment_b: int
    point_b: tuple[float, float, float]


@dataclass(frozen=True)
class ConstraintSet:
    """A named group of point constraints that can be switched on and off together.

    Attributes:
        name: unique name (e.g. 'right_boot_binding'), used in parameters, diagnostics and metrics.
        kind: one of :data:`CONSTRAINT_KINDS`.
        weight: weight of its rows relative to the image rows (dimensionless).
        pairs: the point pairs.
        enabled: whether the solver uses it by default.
    """

    name: str
    kind: str
    weight: float
    pairs: tuple[PointPair, ...]
    enabled: bool = True


@dataclass(frozen=True)
class Model:
    """A body + gear model.

    Attributes:
        name: model name (file stem).
        description: one line for humans.
        segments: the segments, in the tree's order (parents first).
        tree: the kinematic tree built from segments and joints.
        constraints: the constraint sets.
        initial_pose: a plausible starting pose (e.g. seated on the bike), satisfying the
            constraints only approximately.
        world_objects: static gear fixed in the world (bike frame, saddle), rendered by the
            synthesizer but not tracked; world coordinates.
        source: the file the model was loaded from, or '' if built in code.
        yaml_text: the model file's text, stored in bags so a consumer can rebuild the model.
    """

    name: str
    description: str
    segments: tuple[Segment, ...]
    tree: KinematicTree
    constraints: tuple[ConstraintSet, ...] = ()
    initial_pose: Pose | None = None
    world_objects: tuple[Segment, ...] = ()
    source: str = ''
    yaml_text: str = field(default='', repr=False)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in JointState order."""
        return self.tree.joint_names

    def constraint(self, name: str) -> ConstraintSet:
        """The constraint set called ``name``."""
        for cset in self.constraints:
            if cset.name == name:
                return cset
        msg = f'model {self.name!r} has no constraint set {name!r}'
        raise KeyError(msg)

    def constraint_points(self, pose: Pose, cset: ConstraintSet) -> tuple[FloatArray, FloatArray]:
        """World positions of both sides of every pair of ``cset`` at ``pose``: two (k, 3) arrays."""
        seg_a = np.array([p.segment_a for p in cset.pairs], dtype=np.intp)
        pts_a = np.array([p.point_a for p in cset.pairs], dtype=np.float64).reshape(-1, 3)
        world_a = self.tree.transform_points(pose, seg_a, pts_a)
        world_b = np.array([p.point_b for p in cset.pairs], dtype=np.float64).reshape(-1, 3)
        moving = np.array([p.segment_b >= 0 for p in cset.pairs], dtype=bool)
        if moving.any():
            seg_b = np.array([p.segment_b for p in cset.pairs], dtype=np.intp)[moving]
            world_b[moving] = self.tree.transform_points(pose, seg_b, world_b[moving])
        return world_a, world_b

    def constraint_distances(self, pose: Pose) -> dict[str, FloatArray]:
        """Distance (m) between the two sides of every pair, per constraint set name."""
        out = {}
        for cset in self.constraints:
            a, b = self.constraint_points(pose, cset)
            out[cset.name] = np.linalg.norm(a - b, axis=1)
        return out
