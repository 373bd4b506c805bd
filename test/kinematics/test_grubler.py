"""Grübler's count (eq. 9), point-contact freedoms and the linearised coincidence rows."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import (
    Joint,
    KinematicTree,
    KinematicsError,
    Pose,
    coincidence_rows,
    exp_se3,
    grubler_dof,
    numerical_rank,
    point_contact_freedom,
)


def test_grubler_textbook_mechanisms() -> None:
    # Planar four-bar: 3 moving links, 4 revolute joints -> 1 DOF.
    assert grubler_dof(3, [1, 1, 1, 1], planar=True) == 1
    # The same four-bar counted spatially is over-constrained (Grübler's known blind spot).
    assert grubler_dof(3, [1, 1, 1, 1]) == -2
    # A free body: one 6-DOF joint to the ground.
    assert grubler_dof(1, [6]) == 6
    # Open serial chain of a free root and 4 revolute joints: 6 + 4.
    assert grubler_dof(5, [6, 1, 1, 1, 1]) == 10
    # Eq. 9's two forms agree: 6N - sum(6 - f) == 6(N - g) + sum f.
    f = [6, 3, 1, 0, 2]
    assert grubler_dof(7, f) == 6 * 7 - sum(6 - x for x in f)


def test_grubler_rejects_impossible_freedoms() -> None:
    with pytest.raises(KinematicsError, match='0..3'):
        grubler_dof(2, [1, 4], planar=True)


def test_point_contact_freedoms() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(4, 3))
    assert point_contact_freedom(p[:1]) == 3  # ball joint
    assert point_contact_freedom(p[:2]) == 1  # hinge through the two points
    assert point_contact_freedom(p[:3]) == 0  # weld
    assert point_contact_freedom(p) == 0
    # Three collinear points are still a hinge.
    line = p[0] + np.outer([0.0, 0.3, 1.1], p[1] - p[0])
    assert point_contact_freedom(line) == 1
    # Far from the origin and closely spaced (a hand 5 cm wide on a bar 1 m away) still counts.
    assert point_contact_freedom(np.array([[0.35, 0.20, 1.05], [0.35, 0.25, 1.05]])) == 1


def test_numerical_rank_relative_tolerance() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(9, 4)) @ rng.normal(size=(4, 7))
    assert numerical_rank(a) == 4
    assert numerical_rank(1e-6 * a) == 4  # relative, not absolute
    assert numerical_rank(np.zeros((3, 5))) == 0


def _chain() -> KinematicTree:
    return KinematicTree(
        ['base', 'upper', 'lower', 'side'],
        [-1, 0, 1, 0],
        [
            Joint('a', 1, (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            Joint('b', 1, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
            Joint('c', 2, (0.0, 1.0, 0.0), (0.4, 0.0, 1.0)),
            Joint('d', 3, (0.0, 0.0, 1.0), (0.0, 0.3, 0.8)),
        ],
    )


def test_coincidence_rows_are_the_derivative_of_coincident_points() -> None:
    tree = _chain()
    rng = np.random.default_rng(2)
    pose = Pose(exp_se3(rng.normal(size=6) * 0.5), rng.uniform(-1.0, 1.0, tree.n_joints))
    seg_a, seg_b = np.array([2, 3, 2]), np.array([3, -1, 0])
    pts_a = rng.normal(size=(3, 3))
    rows = coincidence_rows(tree, pose, seg_a, pts_a, seg_b)
    assert rows.shape == (9, tree.n_dof)
    # The point of segment b that coincides with X_a now, in b's reference coordinates.
    g = tree.segment_transforms(pose)
    world_a = tree.transform_points(pose, seg_a, pts_a)
    pts_b = np.array([
        np.linalg.solve(g[b][:3, :3], w - g[b][:3, 3]) if b >= 0 else w for b, w in zip(seg_b, world_a)
    ])

    def gap(chi: np.ndarray) -> np.ndarray:
        moved = tree.apply_increment(pose, chi)
        xa = tree.transform_points(moved, seg_a, pts_a)
        xb = pts_b.copy()
        on_b = seg_b >= 0
        xb[on_b] = tree.transform_points(moved, seg_b[on_b], pts_b[on_b])
        return (xa - xb).ravel()

    eps = 1e-6
    numeric = np.column_stack([
        (gap(eps * e) - gap(-eps * e)) / (2 * eps) for e in np.eye(tree.n_dof)
    ])
    np.testing.assert_allclose(rows, numeric, atol=1e-7)


def test_planar_linkage_numerical_rank_sees_what_grubler_misses() -> None:
    # Two links with parallel axes (a planar chain), tip held on a world point: the chain is
    # rigid (2 joints, 2 in-plane conditions) but Grübler counted spatially says -1.
    tree = KinematicTree(
        ['base', 'l1', 'l2'],
        [-1, 0, 1],
        [Joint('j1', 1, (0.0, 1.0, 0.0), (0.0, 0.0, 0.0)), Joint('j2', 2, (0.0, 1.0, 0.0), (0.0, 0.0, 3.0))],
    )
    base_pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    seg_a = np.array([0, 0, 0, 2])
    pts_a = np.vstack([base_pts, [[0.0, 0.0, 5.0]]])
    seg_b = np.full(4, -1)
    rng = np.random.default_rng(3)
    pose = Pose(exp_se3(rng.normal(size=6)), rng.uniform(-1, 1, 2))
    rank = numerical_rank(coincidence_rows(tree, pose, seg_a, pts_a, seg_b))
    assert tree.n_dof - rank == 0
    f_root_weld = point_contact_freedom(base_pts)
    f_tip = point_contact_freedom(pts_a[3:])
    assert grubler_dof(3, [6, 1, 1, f_root_weld, f_tip]) == -1
